"""How long a large map or basins run will take, said before it starts.

A run of many cells gets a short calibration first: a sample of its own cells, spread
over its plane (at most CALIBRATION_SIDE × CALIBRATION_SIDE, every initial condition, the
run's numerics and stages), computed as a tile of the run is, and timed. The run's time
is that time scaled by its number of cells: the cost per cell of the sample, which is as
mixed (periodic, settling early; chaotic, running every period) as the plane it is drawn
from. The sample's cells are computed again by the run (a second or so, against the
minutes the note is for); below CALIBRATED_WORK point-periods nothing is measured or said.
"""

from __future__ import annotations

import time

from taichi_gear.axes import Axis

from .maps import MapPlan, compute_tile

#: Cells a side of the calibration sample, at most.
CALIBRATION_SIDE = 16
#: Point-periods (cells × initial conditions × mesh periods) from which a run is
#: calibrated and its time said: a few minutes' work on two cores.
CALIBRATED_WORK = 5e7
#: A run longer than this many seconds is said to be long, with what spreads it.
LONG_RUN_S = 3600.0


def duration_note(plan: MapPlan, what: str, repeats: int = 1) -> str | None:
    """One line on how long ``repeats`` maps of ``plan`` (a basins run: one per value)
    will take, from a calibration of a sample of its cells (module docstring), or None
    for a run below CALIBRATED_WORK."""
    cells = plan.x.num * plan.y.num
    periods = plan.numerics.transient + plan.numerics.record
    if cells * plan.states.shape[0] * periods * repeats < CALIBRATED_WORK:
        return None
    sample = _sample_plan(plan)
    started = time.monotonic()
    compute_tile(sample, 0)
    seconds = time.monotonic() - started
    sampled = sample.x.num * sample.y.num
    total = seconds * cells * repeats / sampled
    line = (f"{what}: about {_duration_text(total)} here (a {sample.x.num}×{sample.y.num} "
            f"sample of its cells took {seconds:.1f} s)")
    if total > LONG_RUN_S:
        line += ("; more than an hour: `taichi-gear batch --scheduler tcp://HOST:PORT` "
                 "spreads a map over a Dask cluster, and an interrupted run goes on with "
                 "--resume")
    return line


def _sample_plan(plan: MapPlan) -> MapPlan:
    """The plan of a sample of the plane: CALIBRATION_SIDE values along each axis, from
    its first to its last, as one tile."""
    import dataclasses

    x, y = (Axis(a.name, a.start, a.stop, min(a.num, CALIBRATION_SIDE)) for a in (plan.x,
                                                                               plan.y))
    return dataclasses.replace(plan, x=x, y=y, rows=y.num)


def _duration_text(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"
