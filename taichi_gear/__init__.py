"""taichi_gear: the five-state nonlinear dynamics of spur gear pairs with backlash, mapped
over many parameter points at once on Taichi.

Importing the package does not start Taichi; the first computation does.

    >>> import taichi_gear as tg                       # doctest: +SKIP
    >>> r = tg.trajectory(omega=0.6, F=0.1, eps=0.25)  # doctest: +SKIP
    >>> print(r.summary()); r.save("run.h5"); r.plot("run.png")  # doctest: +SKIP
"""

from taichi_gear._version import __version__
from taichi_gear.params import ModelParams, Numerics, ParameterError

__all__ = [
    "ModelParams",
    "Numerics",
    "Orbit",
    "ParameterError",
    "TrajectoryResult",
    "__version__",
    "periodic_orbit",
    "trajectory",
]


def __getattr__(name):
    # results objects pull in h5py and the engine: load them on first use
    if name in ("trajectory", "TrajectoryResult"):
        from taichi_gear.jobs import trajectories

        return getattr(trajectories, name)
    if name in ("periodic_orbit", "Orbit"):
        from taichi_gear.analysis import orbits

        return getattr(orbits, name)
    raise AttributeError(name)
