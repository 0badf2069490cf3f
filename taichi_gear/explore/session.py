"""What the explorer serves, apart from the page: the file it was started on, the requests a
page may make, and the work they start. Nothing here imports Bokeh.

Every request is checked before any work: its numbers must be finite and inside the
file's parameter ranges, and a sweep along a row or column has at most MAX_SWEEP_POINTS
points. The work itself runs through the library's own entry points (``run_trajectory``,
``sweep``) with the file's model and numerics, so a point inspected here gives what
``taichi-gear trajectory`` gives for it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from taichi_gear.conventions import KIND_UNRESOLVED, STATE_AXES
from taichi_gear.errors import UserError
from taichi_gear.plotting import cell_edges

#: Cells per axis sent to the browser; a larger map is shown at every k-th cell (the
#: values of real cells, never blends), and clicks still resolve the full grid.
MAX_DISPLAY = 1024
#: Points of a sweep along a row or column, at most.
MAX_SWEEP_POINTS = 1001
#: Plain-text names of the parameters on the page.
NAMES = {"omega": "ω", "F": "F", "eps": "ε", "x0": "x0", "v0": "v0"}
#: The file kinds the explorer opens.
KINDS = ("map", "sweep")


class RequestError(ValueError, UserError):
    """A request the explorer refuses; its message is shown on the page."""


@dataclass(frozen=True)
class Source:
    """The file the explorer serves: its path, its kind (``map`` or ``sweep``), and its
    results object (MapResult or SweepResult)."""

    path: Path
    kind: str
    result: object
    file_time: tuple | None = None  # (mtime, size) when it was read (file_time)


def open_source(path) -> Source:
    """The map or sweep file at ``path``; anything else is a UserError naming it."""
    from taichi_gear.files.hdf5 import file_kind, read_problem
    from taichi_gear.jobs.results import UnreadableFile, load

    path = Path(path)
    read_at = file_time(path)
    try:
        result = load(path)
    except (OSError, ValueError, KeyError) as err:
        raise UnreadableFile(f"cannot read {str(path)!r}: {read_problem(path, err)}") from None
    kind = file_kind(path)  # as the file and FILES.md name it
    if kind not in KINDS:
        raise UnreadableFile(f"{str(path)!r} is a {kind} file; the explorer opens a map "
                             "or a sweep file")
    if kind == "map" and not result.tile_done.any():
        raise UnreadableFile(f"{str(path)!r} holds no finished tile yet: nothing to explore")
    return Source(path, kind, result, read_at)


def display_indices(values: np.ndarray, most: int = MAX_DISPLAY) -> np.ndarray:
    """Indices of the cells shown along an axis with ``values``, in increasing order of
    the values (an axis may run downwards): all of them, or ``most`` evenly spread ones,
    first and last included."""
    order = np.argsort(values, kind="stable")
    if values.size <= most:
        return order
    return order[np.unique(np.round(np.linspace(0, values.size - 1, most)).astype(int))]


def _finite(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise RequestError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise RequestError(f"{name} must be finite, got {value!r}")
    return number


def cell_range(values: np.ndarray) -> tuple[float, float]:
    """(low, high) of an axis's cells' outer edges (an axis may run downwards; a window
    round a single value)."""
    return tuple(float(v) for v in sorted(cell_edges(values)))


def nearest_cell(values: np.ndarray, name: str, value) -> int:
    """Index of the cell of axis ``values`` that holds ``value``; a value outside the
    axis's cells is refused."""
    number = _finite(name, value)
    lo, hi = cell_range(values)
    if not lo <= number <= hi:
        raise RequestError(f"{name} = {number:.6g} is outside the file's range "
                           f"[{lo:.6g}, {hi:.6g}]")
    return int(np.argmin(np.abs(values - number)))


@dataclass(frozen=True)
class Point:
    """A point of the file a request names: its parameters (ω, F, ε), where it is in the
    file (``index``: (row, column) of a map, the point of a sweep), the code the file
    holds there, and the initial state the inspection starts from."""

    params: dict
    index: tuple
    code: str
    start: tuple


def point_of(source: Source, x, y=None) -> Point:
    """The point of the map cell or sweep point at (x, y) in the file's coordinates (y is
    ignored for a sweep, whose x is the swept parameter)."""
    result = source.result
    base = {k: getattr(result.params, k) for k in ("omega", "F", "eps")}
    if source.kind == "map":
        if result.numerics.phase0 != 0:
            raise RequestError(f"this map starts at mesh phase {result.numerics.phase0:g}, and "
                               "a trajectory starts at phase 0: its cells cannot be inspected")
        column = nearest_cell(result.x.values, result.x.name, x)
        row = nearest_cell(result.y.values, result.y.name, y)
        if result.code_index[row, column] < 0:
            raise RequestError("that cell was not computed (the map is incomplete)")
        at = {result.x.name: float(result.x.values[column]),
              result.y.name: float(result.y.values[row])}
        params = {**base, **{k: v for k, v in at.items() if k in base}}
        code_index = result.code_index[row, column]
        start = start_of(result, row, column, code_index)
        start = tuple(at.get(name, s) for name, s in zip(STATE_AXES, start))  # a basin's
        return Point(params, (row, column), result.code_table[code_index], start)
    i = nearest_cell(np.sort(result.values), result.param, x)
    i = int(np.argsort(result.values)[i])
    params = {**base, result.param: float(result.values[i])}
    state = tuple(float(s) for s in result.final_state[i])
    if not all(math.isfinite(s) for s in state):
        state = (result.numerics.x0, result.numerics.v0)
    return Point(params, (i,), str(result.code[i]), state)


def start_of(result, row: int, column: int, code_index: int) -> tuple:
    """The initial state of a map cell's inspection: (x0, v0) of the numerics, or with
    several initial conditions the first one that reached the attractor the map shows
    there (its ``ic_code``), so that the click finds that attractor again."""
    numerics = result.numerics
    if result.ics.count > 1:
        reached = np.nonzero(result.ic_code_index[row, column] == code_index)[0]
        if reached.size:
            x0, v0 = result.ics.states(numerics)[reached[0]]
            return float(x0), float(v0)
    return numerics.x0, numerics.v0


def model_options(source: Source) -> dict:
    """The file's model parameters other than ω, F, ε (preset, model, ζ, …)."""
    return {k: v for k, v in asdict(source.result.params).items()
            if k not in ("omega", "F", "eps")}


#: The model and numerics fields a trajectory command line takes; each one's option is
#: its name with dashes (cli.main's MODEL_OPTIONS and NUMERICS_OPTIONS: --Ds, --n-max).
COMMAND_FIELDS = ("model", "preset", "backlash", "backlash_value", "free_damping", "zeta",
                  "Ds", "Dd", "transient", "record", "steps_per_period", "n_max",
                  "period_tol", "counting", "max_hits")


def command_of(source: Source, point: Point) -> str:
    """The `taichi-gear trajectory` command that computes what inspecting ``point`` does:
    its ω, F, ε and start, and every model and numerics setting of the file that differs
    from the command's default (for the model's own settings: that model's)."""
    from taichi_gear.params import ModelParams, Numerics

    params, numerics = source.result.params, source.result.numerics
    defaults = {**asdict(ModelParams(1.0, 0.1, 0.25, model=params.model)),
                **asdict(Numerics()), "model": "five-state"}
    ours = {**asdict(params), **asdict(numerics)}
    words = ["taichi-gear", "trajectory"]
    words += [f"--{k} {float(v)!r}" for k, v in point.params.items()]  # shortest exact
    words += [f"--x0 {float(point.start[0])!r}", f"--v0 {float(point.start[1])!r}"]
    for name in COMMAND_FIELDS:
        if ours[name] != defaults[name]:
            value = ours[name]
            words.append(f"--{name.replace('_', '-')} "
                         + (repr(value) if isinstance(value, float) else str(value)))
    if not numerics.lyapunov:
        words.append("--no-lyapunov")
    return " ".join(words)


def context(source: Source) -> str:
    """What a page says of its file before any click: the fixed parameters, the model,
    the numerics and, for a map, whether it is complete."""
    r = source.result
    shown = {r.x.name, r.y.name} if source.kind == "map" else {r.param}
    fixed = [f"{NAMES[k]} = {getattr(r.params, k):.6g}" for k in ("omega", "F", "eps")
             if k not in shown]
    n = r.numerics
    steps = ("exact integrator" if n.integrator == "exact" else
             f"RK4, S = {n.steps_per_period} steps a period" if n.steps_per_period else
             "RK4, S auto (the steps a period chosen from ω)")
    words = [", ".join(fixed), r.params.label(),
             f"{n.transient} + {n.record} mesh periods, {steps}, {n.counting} counting"]
    if source.kind == "map":
        done = int(r.tile_done.sum())
        words.append("complete" if r.complete else
                     f"incomplete: {done} of {r.tile_done.size} tiles computed")
    return "; ".join(w for w in words if w)


def inspect(source: Source, point: Point):
    """The TrajectoryResult of ``point``, with the file's model and numerics, started from
    the point's initial state (a sweep point's end state: the attractor the sweep was on)."""
    from taichi_gear.jobs.trajectories import run_trajectory
    from taichi_gear.params import ModelParams

    params = ModelParams(**point.params, **model_options(source))
    numerics = replace(source.result.numerics, x0=point.start[0], v0=point.start[1])
    return run_trajectory(params, numerics)


@dataclass(frozen=True)
class Line:
    """A sweep along a row (``along`` = the map's x axis) or a column (its y axis): the
    axis to sweep and the fixed values of the other two parameters."""

    axis: object
    fixed: dict
    direction: str = "up"  # up, down, or both (up, then down: hysteresis)

    def describe(self) -> str:
        fixed = ", ".join(f"{NAMES[k]} = {v:.6g}" for k, v in self.fixed.items())
        back = " and back" if self.direction == "both" else ""
        return (f"{NAMES[self.axis.name]} from {self.axis.start:.6g} to "
                f"{self.axis.stop:.6g}{back} ({self.axis.num} points) at {fixed}")

    def axes(self) -> list:
        """The axis of each sweep to run, in order: one, or up then down for both."""
        from taichi_gear.axes import Axis

        a = self.axis
        down = Axis(a.name, a.stop, a.start, a.num)
        return [a, down] if self.direction == "both" else [a]


def state_axes(source: Source) -> list[str]:
    """The axes of a map file that are initial states (x0, v0: a basin map), if any."""
    r = source.result
    return ([a.name for a in (r.x, r.y) if a.name in STATE_AXES] if source.kind == "map"
            else [])


#: The directions a line sweep may go.
LINE_DIRECTIONS = ("up", "down", "both")


def line_of(source: Source, along: str, x, y, direction: str = "up") -> Line:
    """The sweep along the row (``along = "row"``) or column (``"column"``) through the
    map cell at (x, y), over the map's whole axis, at most MAX_SWEEP_POINTS points."""
    from taichi_gear.axes import Axis

    if source.kind != "map":
        raise RequestError("a line sweep needs a map file")
    if along not in ("row", "column"):
        raise RequestError(f"along must be row or column, got {along!r}")
    result = source.result
    point = point_of(source, x, y)
    swept = result.x if along == "row" else result.y
    if swept.num < 2:
        raise RequestError(f"the map has one {swept.name} value: nothing to sweep")
    states = state_axes(source)
    if states:  # a sweep starts from the numerics' (x0, v0), not from a map's row of them
        raise RequestError(f"a sweep runs along a parameter from the numerics' initial "
                           f"state; this map's {states[0]} axis is an initial state")
    if direction not in LINE_DIRECTIONS:
        raise RequestError(f"a sweep goes up, down or both, got {direction!r}")
    lo, hi = float(np.min(swept.values)), float(np.max(swept.values))
    if direction == "down":
        lo, hi = hi, lo
    axis = Axis(swept.name, lo, hi, min(swept.num, MAX_SWEEP_POINTS))
    fixed = {k: v for k, v in point.params.items() if k != swept.name}
    return Line(axis, fixed, direction)


def line_sweep(source: Source, line: Line, progress=None, stages=None, axis=None,
               start: tuple | None = None):
    """The followed SweepResult along ``line`` (or along ``axis``, one of its ``axes()``),
    with the file's model and numerics, from the numerics' (x0, v0) or ``start``;
    ``progress`` gets (points done, points), ``stages`` (stages done, stages) of the
    continuation of its orbits that follows (jobs.sweep.sweep)."""
    from taichi_gear.jobs.sweep import sweep

    numerics = source.result.numerics
    if start is not None:
        numerics = replace(numerics, x0=float(start[0]), v0=float(start[1]))
    return sweep(axis or line.axis, fixed=line.fixed, numerics=numerics,
                 progress=progress, branch_progress=stages, **model_options(source))


def line_sweeps(source: Source, line: Line, progress=None, stages=None) -> list:
    """The sweeps of ``line``: one, or for both ways up and then back down, the way back
    from the state in which the way up ended (a hysteresis loop)."""
    results = []
    for axis in line.axes():
        start = None
        if results:  # the way back starts where the way up ended, at the top
            up = results[-1]
            start = tuple(up.final_state[int(np.argmax(up.values))])
            if not all(math.isfinite(s) for s in start):
                start = None
        results.append(line_sweep(source, line, progress, stages, axis, start))
    return results


#: Attractors of one cell shown (each with its trajectory), at most.
MAX_ATTRACTORS = 8
#: Cells a side of the basin of a clicked point ("basin of this point").
BASIN_CELLS = 48
#: The tiles it is computed in (progress is reported after each).
BASIN_TILES = 8


@dataclass(frozen=True)
class Attractor:
    """One attractor the initial states of a cell reached: its name (its code, lettered
    where two share one), the first initial state that reached it, how many of the
    cell's initial states did, and its trajectory from that state (TrajectoryResult)."""

    name: str
    start: tuple
    reached: int
    trajectory: object
    settled: bool = True  # False: the map's run from these states did not settle


def attractors_at(source: Source, point: Point) -> list[Attractor]:
    """Every attractor the file's initial states reach at ``point``, most reached first,
    each with its trajectory, at most MAX_ATTRACTORS: the map's own rule for a cell
    (jobs.maps.cell_outcomes: staged, or the whole transient and record where the file
    says so, its outcomes grouped into attractors), with the file's model and numerics. A
    point of a file with one initial state has the one attractor of ``inspect``."""
    from taichi_gear.analysis.basins import lettered
    from taichi_gear.engine.launch import point_array
    from taichi_gear.jobs.maps import cell_outcomes
    from taichi_gear.params import ModelParams

    r = source.result
    if source.kind != "map" or r.ics.count == 1:
        one = inspect(source, point)
        return [Attractor(one.code, point.start, 1, one)]
    n = r.numerics
    states = r.ics.states(n)
    p = point.params
    run = cell_outcomes(point_array(p["omega"], p["F"], p["eps"], states[:, 0], states[:, 1]),
                        states.shape[0], ModelParams(**p, **model_options(source)), n,
                        r.fixed_transient)  # as the map ran
    labels = run.labels[0]
    found = []
    for label in range(min(int(labels.max()) + 1, MAX_ATTRACTORS)):
        first = int(np.argmax(labels == label))
        start = (float(states[first, 0]), float(states[first, 1]))
        found.append((start, int((labels == label).sum()),
                      inspect(source, replace(point, start=start)),
                      run.classified.classification.kind[first] != KIND_UNRESOLVED))
    names = lettered([t.code for _, _, t, _ in found])
    return [Attractor(name, start, k, t, settled)
            for name, (start, k, t, settled) in zip(names, found)]


def basin_of(source: Source, point: Point, progress=None):
    """The basin of attraction at ``point``'s ω, F, ε: a BASIN_CELLS² map over the file's
    box of initial states (x0, v0), with the file's model and numerics (MapResult, its
    ``basin`` the attractors and their measures)."""
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map
    from taichi_gear.params import IC_BOX

    box = source.result.ics.box if source.kind == "map" else IC_BOX
    x = Axis("x0", box[0], box[1], BASIN_CELLS)
    y = Axis("v0", box[2], box[3], BASIN_CELLS)
    # in BASIN_TILES tiles, so that its progress shows as it goes (a map reports it after
    # each tile, and its cells are the same in any tiling)
    return behaviour_map(x, y, fixed=dict(point.params), numerics=source.result.numerics,
                         progress=progress, tile_points=BASIN_CELLS ** 2 // BASIN_TILES,
                         **model_options(source))


def file_time(path) -> tuple | None:
    """(modification time, size) of ``path``: a file a batch writes changes both; None
    while it is missing (renamed into place)."""
    try:
        stat = Path(path).stat()
    except OSError:
        return None
    return stat.st_mtime_ns, stat.st_size
