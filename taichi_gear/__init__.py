"""taichi_gear: the five-state nonlinear dynamics of spur gear pairs with backlash, mapped
over many parameter points at once on Taichi.

Importing the package does not start Taichi; the first computation does. What a notebook
needs is here at the top level (each loaded on first use):

    >>> import taichi_gear as tg                                    # doctest: +SKIP
    >>> r = tg.trajectory(0.6, 0.1, 0.25)                           # doctest: +SKIP
    >>> o = tg.periodic_orbit(1.745, 0.13, 0.25, n=3, transient=300)  # doctest: +SKIP
    >>> s = tg.sweep(tg.Axis("F", 0.2, 0.02, 400), fixed={"omega": 1.5}, direction="down")
    ...                                                             # doctest: +SKIP
    >>> m = tg.behaviour_map(tg.Axis("omega", 0.2, 2.0, 256), tg.Axis("F", 0.02, 0.2, 256),
    ...                      out="map.h5")                          # doctest: +SKIP
    >>> c = tg.curves("map.h5")                                     # doctest: +SKIP
    >>> tg.crossings("map.h5", ["F=0.11", ("omega", 1.9)])          # doctest: +SKIP
    >>> b = tg.basins(tg.Axis("F", 0.05, 0.15, 3), (tg.Axis("x0", -1.5, 1.5, 64),
    ...               tg.Axis("v0", -1.5, 1.5, 64)))                # doctest: +SKIP
    >>> tg.open("map.h5")                                           # doctest: +SKIP

``help(tg.sweep)`` and the others give each signature and its arguments.
"""

from taichi_gear._version import __version__
from taichi_gear.params import InitialConditions, ModelParams, Numerics, ParameterError

#: The lazily loaded names: {name: (module, attribute)}. Results objects and jobs pull in
#: h5py and the engine, so they load on first use.
_LAZY = {
    "trajectory": ("taichi_gear.jobs.trajectories", "trajectory"),
    "TrajectoryResult": ("taichi_gear.jobs.trajectories", "TrajectoryResult"),
    "periodic_orbit": ("taichi_gear.analysis.orbits", "periodic_orbit"),
    "Orbit": ("taichi_gear.analysis.orbits", "Orbit"),
    "sweep": ("taichi_gear.jobs.sweep", "sweep"),
    "SweepResult": ("taichi_gear.jobs.sweep", "SweepResult"),
    "behaviour_map": ("taichi_gear.jobs.maps", "behaviour_map"),
    "MapResult": ("taichi_gear.jobs.maps", "MapResult"),
    "basins": ("taichi_gear.jobs.basin_sweep", "basin_fractions"),
    "BasinSweep": ("taichi_gear.jobs.basin_sweep", "BasinSweep"),
    "curves": ("taichi_gear.jobs.map_curves", "curves"),
    "crossings": ("taichi_gear.jobs.map_curves", "curve_crossings"),
    "open": ("taichi_gear.jobs.results", "load"),
    "Axis": ("taichi_gear.axes", "Axis"),
}

__all__ = [
    "Axis",
    "BasinSweep",
    "InitialConditions",
    "MapResult",
    "ModelParams",
    "Numerics",
    "Orbit",
    "ParameterError",
    "SweepResult",
    "TrajectoryResult",
    "__version__",
    "basins",
    "behaviour_map",
    "crossings",
    "curves",
    "open",
    "periodic_orbit",
    "sweep",
    "trajectory",
]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value  # loaded once
        return value
    raise AttributeError(f"module 'taichi_gear' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
