"""taichi_gear: the five-state nonlinear dynamics of spur gear pairs with backlash, mapped
over many parameter points at once on Taichi.

Importing the package does not start Taichi; the first computation does.

    >>> import taichi_gear as tg                       # doctest: +SKIP
    >>> r = tg.trajectory(omega=0.6, F=0.1, eps=0.25)  # doctest: +SKIP
    >>> print(r.summary()); r.save("run.h5"); r.plot("run.png")  # doctest: +SKIP
"""

__version__ = "0.1.0"

from .params import ModelParams, Numerics, ParameterError

__all__ = [
    "ModelParams",
    "Numerics",
    "ParameterError",
    "TrajectoryResult",
    "__version__",
    "trajectory",
]


def __getattr__(name):
    # results objects pull in h5py and the engine: load them on first use
    if name in ("trajectory", "TrajectoryResult"):
        from . import single_point

        return getattr(single_point, name)
    raise AttributeError(name)
