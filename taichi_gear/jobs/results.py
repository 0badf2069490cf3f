"""Open any taichi_gear file by its ``kind`` attribute, and draw its figure again."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from taichi_gear.errors import UserError
from taichi_gear.point_fields import ENGINEERING_DATASETS


class UnreadableFile(ValueError, UserError):
    """A file that is not a readable taichi_gear file; the message names it."""


def read_sweep(path):
    """The SweepResult in ``path``; any other file is an UnreadableFile error."""
    from taichi_gear.files.hdf5 import read_problem
    from taichi_gear.jobs.sweep import SweepResult

    try:
        return SweepResult.load(path)
    except (OSError, ValueError) as err:
        raise UnreadableFile(f"cannot read {str(path)!r}: {read_problem(path, err)}") from None


#: What ``plot --show`` draws of a map file besides its figure: the periods run, or one
#: engineering value of each point (point_fields.ENGINEERING_DATASETS: a state's share by
#: its dataset's name), of a map or a sweep.
MAP_SHOWS = ("figure", "periods", *ENGINEERING_DATASETS)


def replot(path, out=None, show: str = "figure") -> Path:
    """Draw the figure of the file at ``path`` to ``out`` (default: ``path`` with .png);
    ``show="periods"`` draws a map's periods run per point instead. Returns the figure's
    path."""
    from taichi_gear.files.hdf5 import check_outputs, read_problem

    path = Path(path)
    target = Path(out) if out is not None else path.with_suffix(".png")
    try:
        result = load(path)
    except (OSError, ValueError) as err:
        raise UnreadableFile(f"cannot read {str(path)!r}: {read_problem(path, err)}") from None
    if getattr(result, "plot", None) is None:  # an orbit file: numbers, no figure
        z = result.strobe[0] if getattr(result, "converged", False) else result.start
        raise UnreadableFile(
            f"{str(path)!r} is an orbit file, which has no figure of its own; its motion is "
            f"drawn by taichi-gear trajectory --omega {result.params.omega:g} --F "
            f"{result.params.F:g} --eps {result.params.eps:g} --x0 {z[0]:.12g} --v0 "
            f"{z[1]:.12g} --transient 0 --plot FILE.png")
    if getattr(result, "tile_done", None) is not None and not result.tile_done.any():
        raise UnreadableFile(f"{str(path)!r} holds no finished tile yet: nothing to draw "
                             "(the map was stopped before its first tile)")
    if show not in MAP_SHOWS:
        raise UnreadableFile(f"--show must be one of {', '.join(MAP_SHOWS)}, got {show!r}")
    if show == "periods":
        if getattr(result, "periods_run", None) is None:
            raise UnreadableFile(f"--show periods draws a map file; {str(path)!r} is not one")
        if not (result.periods_run >= 0).any():
            raise UnreadableFile(f"{str(path)!r} has no periods run per point (a map file of "
                                 "an earlier version)")
        from taichi_gear.map_plots import plot_periods

        check_outputs(plot=target)
        plot_periods(result, target)
        return target
    if show in ENGINEERING_DATASETS:
        from taichi_gear.jobs.maps import MapResult
        from taichi_gear.jobs.sweep import SweepResult
        from taichi_gear.map_plots import plot_point_value

        if not isinstance(result, (MapResult, SweepResult)):
            raise UnreadableFile(f"--show {show} draws a map or sweep file; {str(path)!r} is "
                                 "neither")
        values, label = point_value(result, show)
        if not np.isfinite(values).any():
            raise UnreadableFile(f"{str(path)!r} has no {show} (a file of an earlier "
                                 "version, or no point where it is defined)")
        check_outputs(plot=target)
        plot_point_value(result, values, label, show == "dynamic_factor", target)
        return target
    check_outputs(plot=target)
    result.plot(target)
    return target


def point_value(result, name: str) -> tuple[np.ndarray, str]:
    """One engineering value of every point of a map or sweep (a field of
    point_fields.ENGINEERING_FIELDS, or a state's share by its dataset's name) and its
    label (the dataset's long name and units)."""
    from taichi_gear.conventions import STATE_NAMES
    from taichi_gear.point_fields import ENGINEERING_FIELDS, dataset_values

    values = np.asarray(dataset_values(result, name), dtype=float)
    f = next(f for f in ENGINEERING_FIELDS if name == f.name or name in f.columns)
    if name in f.columns:
        return values, f"share of time: {STATE_NAMES[f.columns.index(name)]}"
    units = f.attrs.get("units", "1")
    return values, f.attrs["long_name"] + ("" if units == "1" else f" ({units})")


def load(path):
    """TrajectoryResult, SweepResult, MapResult, BasinSweep, MeshCycle or Orbit, whichever
    ``path`` holds."""
    import h5py

    with h5py.File(path, "r") as f:
        file_kind = f.attrs.get("kind")
    if isinstance(file_kind, bytes):
        file_kind = file_kind.decode()
    if file_kind == "trajectory":
        from taichi_gear.jobs.trajectories import TrajectoryResult

        return TrajectoryResult.load(path)
    if file_kind == "sweep":
        from taichi_gear.jobs.sweep import SweepResult

        return SweepResult.load(path)
    if file_kind == "map":
        from taichi_gear.jobs.maps import MapResult

        return MapResult.load(path)
    if file_kind == "basins":
        from taichi_gear.jobs.basin_sweep import BasinSweep

        return BasinSweep.load(path)
    if file_kind == "tables":
        from taichi_gear.mesh.files import load_cycle

        return load_cycle(path)
    if file_kind == "orbit":
        from taichi_gear.analysis.orbits import Orbit

        return Orbit.load(path)
    raise ValueError(f"not a taichi_gear file (kind={file_kind!r})")
