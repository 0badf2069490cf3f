"""Basin fractions along a parameter: a basin of attraction at each value of ω, F or ε,
its attractors matched from one value to the next (``taichi-gear basins``).

At each value the basin is a map over (x0, v0) (:func:`taichi_gear.jobs.maps.compute_tile`,
its attractors identified by :func:`taichi_gear.analysis.basins.identify_attractors`).
An attractor of the previous value is the same attractor at this one when
(:func:`match_attractors`):

1. its orbit, continued by Newton shooting from its strobe point at the new value, is the
   orbit of one of this value's attractors (same n, the same strobe points within
   ATTRACTOR_TOL · period_tol, analysis.attractors); else
2. one of this value's periodic attractors of the same n lies nearest to it (the
   Hausdorff distance of their strobe points, at most :data:`MATCH_DISTANCE`); an aperiodic
   attractor is matched to the one of its kind whose strobe box overlaps it most (at
   least analysis.basins.SAME_BOX of the smaller box).

An attractor matched to none is new. Ids are global along the sweep, in order of first
appearance; the fractions of an attractor not present at a value are 0.

File layout (``kind = "basins"``; netCDF-compatible HDF5, opens with xarray): coordinates
``<param>``, ``x0``, ``v0``, ``attractor`` and ``orbit_point``; ``fraction`` and
``fraction_error`` (param, attractor); ``code`` (param, attractor: '' where absent);
``strobe_x``, ``strobe_v`` (param, attractor, orbit_point); ``strobe_box`` (param,
attractor, box_edge: x_min, x_max, v_min, v_max); ``attractor_name`` and
``attractor_kind`` (attractor); ``basin_entropy``, ``boundary_basin_entropy``,
``safe_fraction``, ``unidentified_fraction``, ``value_done`` (param); ``attractor_map``
(param, v0, x0) the global id of each cell (−1: none). Each value is written and flushed
as it finishes, so an interrupted run keeps them and ``--resume`` goes on from there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from taichi_gear.analysis.attractors import (
    ATTRACTOR_TOL,
    SAME_BOX,
    box_overlap,
    hausdorff,
    same_orbit,
)
from taichi_gear.analysis.basins import lettered
from taichi_gear.analysis.runner import Progress
from taichi_gear.axes import Axis
from taichi_gear.conventions import KIND_PERIODIC, STATE_AXES
from taichi_gear.files.basins_file import FILE_KIND, BasinsFile, value_row
from taichi_gear.files.hdf5 import (
    check_outputs,
    model_and_numerics,
    open_results,
    parameter_attributes,
    resumable,
)
from taichi_gear.files.locks import writes
from taichi_gear.params import InitialConditions, ModelParams, Numerics, ParameterError
from taichi_gear.wording import plural

from .options import BASINS

#: Largest Hausdorff distance (in x and v) at which an attractor is matched to the nearest
#: of the previous value's when shooting did not continue it.
MATCH_DISTANCE = 0.25


@dataclass
class BasinSweep:
    """Basins along a parameter: arrays (V, …) along ``param``, (…, A) along the
    attractors (global ids, in order of first appearance).

    Attributes:
        param: the swept axis; grid: the (x0, v0) axes of each basin; params: the model
            (``param`` at its first value); numerics; safe_states.
        names: (A,) a label per attractor (its first code, lettered where two share one);
            kinds: (A,) KIND_*.
        fraction, fraction_error: (V, A) basin fraction and its binomial standard error
            (0 where the attractor is absent); code: (V, A) its code there ('' absent).
        strobe: (V, A, N, 2) its strobe points there (NaN absent).
        entropy, boundary_entropy, safe_fraction, unidentified: (V,) of each basin.
        label: (V, ny, nx) global attractor id of each cell (−1: none).
        value_done: (V,) 1 where the value's basin is finished; complete: all are.
    """

    param: Axis
    grid: tuple
    params: ModelParams
    numerics: Numerics
    safe_states: tuple
    names: list
    kinds: np.ndarray
    fraction: np.ndarray
    fraction_error: np.ndarray
    code: np.ndarray
    strobe: np.ndarray
    entropy: np.ndarray
    boundary_entropy: np.ndarray
    safe_fraction: np.ndarray
    unidentified: np.ndarray
    label: np.ndarray
    value_done: np.ndarray
    complete: bool = False
    elapsed: float = 0.0
    fixed: dict = field(default_factory=dict)

    def summary(self) -> str:
        done = int(self.value_done.sum())
        state = "" if self.complete else f" [incomplete: {done}/{self.param.num} values]"
        most = self.fraction.max(axis=0) if self.fraction.size else np.zeros(0)
        parts = ", ".join(f"{n} (up to {100 * m:.0f}%)" for n, m in zip(self.names, most))
        nx, ny = (a.num for a in self.grid)
        return (f"basins of {nx}×{ny} initial states at {plural(self.param.num, 'value')} "
                f"of {self.param.name} in {self.elapsed:.1f} s: "
                f"{plural(len(self.names), 'attractor')} ({parts}){state}")

    def plot(self, path=None):
        from taichi_gear.map_plots import plot_basin_fractions

        return plot_basin_fractions(self, path)

    @classmethod
    def load(cls, path) -> BasinSweep:
        with open_results(path, FILE_KIND) as (f, a):
            param = Axis(str(a["param"]), *_numbers(f[str(a["param"])][()]))
            grid = tuple(Axis(name, *_numbers(f[name][()])) for name in STATE_AXES)
            a = dict(a)
            a[param.name] = param.start
            params, numerics = model_and_numerics(a)
            return cls(param=param, grid=grid, params=params, numerics=numerics,
                       safe_states=tuple(str(a["safe_states"]).split(",")),
                       fixed={k: float(a[f"fixed_{k}"]) for k in ("omega", "F", "eps")
                              if f"fixed_{k}" in a},
                       names=[_text(c) for c in f["attractor_name"][()]],
                       kinds=f["attractor_kind"][()],
                       fraction=f["fraction"][()], fraction_error=f["fraction_error"][()],
                       code=np.array([[_text(c) for c in row] for row in f["code"][()]],
                                     dtype=object).reshape(f["code"].shape),
                       strobe=np.stack([f["strobe_x"][()], f["strobe_v"][()]], axis=-1),
                       entropy=f["basin_entropy"][()],
                       boundary_entropy=f["boundary_basin_entropy"][()],
                       safe_fraction=f["safe_fraction"][()],
                       unidentified=f["unidentified_fraction"][()],
                       label=f["attractor_map"][()], value_done=f["value_done"][()],
                       complete=bool(a["complete"]), elapsed=float(a["elapsed_s"]))

    def to_xarray(self):
        import xarray as xr

        p = self.param.name
        return xr.Dataset(
            {"fraction": ((p, "attractor"), self.fraction),
             "fraction_error": ((p, "attractor"), self.fraction_error),
             "code": ((p, "attractor"), self.code.astype(str)),
             "basin_entropy": ((p,), self.entropy),
             "boundary_basin_entropy": ((p,), self.boundary_entropy),
             "safe_fraction": ((p,), self.safe_fraction),
             "attractor_map": ((p, "v0", "x0"), self.label)},
            coords={p: self.param.values, "x0": self.grid[0].values,
                    "v0": self.grid[1].values, "attractor": np.arange(len(self.names)),
                    "attractor_name": ("attractor", np.array(self.names, dtype=object))})


def _numbers(values) -> tuple:
    return float(values[0]), float(values[-1]), int(values.size)


def _text(c) -> str:
    return c.decode() if isinstance(c, bytes) else str(c)


# ---------------------------------------------------------------- matching


@dataclass
class Track:
    """An attractor followed along the sweep: its global id, kind, period, strobe points
    and strobe box at the last value where it was seen."""

    id: int
    kind: int
    n: int
    strobe: np.ndarray
    box: np.ndarray
    seen: int


def match_attractors(tracks: list, attractors, point: tuple, params: ModelParams,
                     numerics: Numerics, value_index: int) -> np.ndarray:
    """The global id of each of this value's attractors (see the module docstring);
    ``tracks`` (the attractors of the sweep so far) is updated in place."""
    from taichi_gear.analysis.orbits import solve_orbits
    from taichi_gear.engine.launch import point_array

    count = len(attractors)
    ids = np.full(count, -1, dtype=np.int64)
    live = [t for t in tracks if t.seen == value_index - 1]
    tol = ATTRACTOR_TOL * numerics.period_tol
    periodic = [t for t in live if t.kind == KIND_PERIODIC and t.n > 0]
    taken: set = set()
    if periodic and count:
        starts = np.array([t.strobe[0] for t in periodic])
        orbits = solve_orbits(point_array(*point, starts[:, 0], starts[:, 1]),
                              np.array([t.n for t in periodic]), params, numerics)
        for j, t in enumerate(periodic):
            if not (orbits.converged[j] and orbits.stable[j] and orbits.n[j] == t.n):
                continue
            for i in range(count):
                if (ids[i] < 0 and attractors.n[i] == t.n and attractors.kind[i] == t.kind
                        and same_orbit(attractors.strobe[i], orbits.strobe[j], tol)):
                    ids[i] = t.id
                    taken.add(t.id)
                    break
    def distance(i, t):  # periodic: Hausdorff; aperiodic: 1 − overlap of the boxes
        if t.kind == KIND_PERIODIC:
            d = hausdorff(attractors.strobe[i], t.strobe)
            return d if d <= MATCH_DISTANCE else np.inf
        overlap = box_overlap(attractors.box[i], t.box)
        return 1.0 - overlap if overlap >= SAME_BOX else np.inf

    pairs = sorted((distance(i, t), i, t.id) for i in range(count) if ids[i] < 0
                   for t in live if t.id not in taken and t.kind == attractors.kind[i]
                   and t.n == attractors.n[i])
    for d, i, tid in pairs:
        if np.isfinite(d) and ids[i] < 0 and tid not in taken:
            ids[i] = tid
            taken.add(tid)
    by_id = {t.id: t for t in tracks}
    for i in range(count):
        if ids[i] < 0:
            ids[i] = len(tracks)
            tracks.append(Track(int(ids[i]), int(attractors.kind[i]), int(attractors.n[i]),
                                attractors.strobe[i], attractors.box[i], value_index))
            by_id[int(ids[i])] = tracks[-1]
        t = by_id[int(ids[i])]
        t.strobe, t.box, t.seen = attractors.strobe[i], attractors.box[i], value_index
    return ids


def _names(tracks: list, first_codes: dict) -> list:
    """A label per global attractor: its first code, lettered where two share one."""
    return lettered(first_codes[t.id] for t in tracks)


# ---------------------------------------------------------------- the job


def check_basins(param: Axis, grid: tuple, fixed: dict, **plan_options):
    """Refuse, before any work, a basins run that cannot go (naming the bad value): the
    plans of its first and last values are made. Returns the first's MapPlan."""
    from .maps import plan_map

    if param.name not in ("omega", "F", "eps"):
        raise ParameterError(f"basins run along one of omega, F, eps, got {param.name!r}")
    x0, v0 = grid
    if (x0.name, v0.name) != STATE_AXES:
        raise ParameterError(f"a basin's grid is x0 then v0, got {x0.name}, {v0.name}")
    if param.name in fixed:
        raise ParameterError(f"{param.name} is the swept parameter: it takes no fixed value")
    plans = [plan_map(x0, v0, fixed={**fixed, param.name: float(value)}, **plan_options)
             for value in (param.start, param.stop)]
    return plans[0]


def file_attributes(param: Axis, grid: tuple, plan) -> dict:
    """Root attributes of a basins file (see the module docstring)."""
    attrs = {**parameter_attributes(plan.base, plan.numerics), "kind": FILE_KIND,
             "param": param.name, "param_spec": param.spec(), "x0_spec": grid[0].spec(),
             "v0_spec": grid[1].spec(), "safe_states": ",".join(plan.safe),
             **{f"fixed_{k}": v for k, v in plan.fixed.items() if k != param.name},
             "complete": np.int8(0), "elapsed_s": 0.0}
    attrs[param.name] = np.nan
    return attrs


def basin_of_plan(plan):
    """The basin of a planned map over (x0, v0), computed tile by tile in memory, its
    attractors identified (analysis.basins.Basin)."""
    from taichi_gear.files.map_file import CodeTable

    from .maps import compute_tile, empty_result, map_basin, store_tile

    result = empty_result(plan, InitialConditions())
    codes = CodeTable(result.code_table)
    for t in range(plan.tiles):
        store_tile(result, plan.rows_of(t), codes.encode(compute_tile(plan, t)))
    return map_basin(result, plan.safe)


@BASINS.takes
@writes("out")
def basin_fractions(param: Axis, grid: tuple, *, fixed: dict | None = None,
                    numerics: Numerics | None = None, out=None, plot=None,
                    progress: Progress | None = None, safe: str = "drive",
                    resume: bool = False, tile_points: int | None = None,
                    arch: str | None = None, fixed_transient: bool = False,
                    overwrite: bool = False, announce=None, **model_options) -> BasinSweep:
    """A basin over ``grid`` (the x0 and v0 axes) at each value of ``param`` (one of ω, F,
    ε; the other two in ``fixed``), its attractors matched along the values.

    Args:
        out: the HDF5 file, written value by value; ``resume``: go on with an interrupted
            file of the same run at ``out`` (its finished values are kept). Refused while
            another run writes it, and if it holds another kind of our files, unless
            ``overwrite``.
        plot: the figure (the stacked basin fractions and the entropies).
        progress: called with (initial states done, in all) after each value.
        safe: the meshing states called safe (analysis.basins.parse_safe_states).
        numerics, tile_points, arch, fixed_transient, announce, model_options: as for
            maps.behaviour_map (``announce`` gets the first value's MapPlan).
    """
    from .maps import plan_map

    x0, v0 = grid
    fixed = dict(fixed or {})
    check_outputs(out, plot, kind="basins", overwrite=overwrite)
    options = {"numerics": numerics, "tile_points": tile_points, "arch": arch, "safe": safe,
               "fixed_transient": fixed_transient, **model_options}
    first = check_basins(param, grid, fixed, **options)
    if announce is not None:  # every check passed: e.g. how long it will take
        announce(first)
    attrs = file_attributes(param, grid, first)
    values = param.values
    tracks: list[Track] = []
    first_codes: dict = {}
    done = np.zeros(param.num, dtype=np.int8)
    kept: dict = {}  # index → (ids, basin, global labels), for a run without a file
    previous = None
    if resume:
        previous = resumable(out, FILE_KIND, attrs)
    writer = None
    started = time.monotonic()
    elapsed_before = 0.0
    try:
        if out is not None:
            writer = BasinsFile(out, param, grid, attrs, first.numerics.n_max,
                                resume_from=previous)
        if previous is not None:
            elapsed_before, done = _restore(writer.f, tracks, first_codes)
        for index, value in enumerate(values):
            if done[index]:
                continue
            plan = plan_map(x0, v0, fixed={**fixed, param.name: float(value)}, **options)
            basin = basin_of_plan(plan)
            p = plan.base.replace(**{param.name: float(value)})
            ids = match_attractors(tracks, basin.attractors,
                                   (p.omega, p.F, p.eps), p, plan.numerics, index)
            for i, g in enumerate(ids):
                first_codes.setdefault(int(g), str(basin.attractors.code[i]))
            global_label = np.where(basin.label >= 0, ids[np.maximum(basin.label, 0)], -1)
            if writer is not None:
                writer.write_value(index, ids, _names(tracks, first_codes),
                                   [t.kind for t in tracks], basin, global_label)
            done[index] = 1
            kept[index] = (ids, basin, global_label)
            if progress:
                progress(int(done.sum()) * x0.num * v0.num, param.num * x0.num * v0.num)
    except KeyboardInterrupt:
        if writer is not None:
            writer.finish(False, elapsed_before + time.monotonic() - started)
        raise
    except BaseException:
        if writer is not None:
            writer.abandon()
        raise
    elapsed = elapsed_before + time.monotonic() - started
    if writer is not None:
        writer.finish(True, elapsed)
        result = BasinSweep.load(out)
    else:
        result = _from_memory(param, grid, first, tracks, first_codes, done, kept)
    result.elapsed = elapsed
    if plot is not None:
        result.plot(plot)
    return result


def _from_memory(param, grid, plan, tracks, first_codes, done, kept: dict) -> BasinSweep:
    """The BasinSweep of a run without a file, from the values it kept."""
    count, v = len(tracks), param.num
    n_max = plan.numerics.n_max
    out = BasinSweep(param=param, grid=grid, params=plan.base, numerics=plan.numerics,
                     safe_states=plan.safe, names=_names(tracks, first_codes),
                     kinds=np.array([t.kind for t in tracks], np.int8),
                     fraction=np.zeros((v, count)), fraction_error=np.zeros((v, count)),
                     code=np.full((v, count), "", dtype=object),
                     strobe=np.full((v, count, n_max, 2), np.nan),
                     entropy=np.full(v, np.nan), boundary_entropy=np.full(v, np.nan),
                     safe_fraction=np.full(v, np.nan), unidentified=np.full(v, np.nan),
                     label=np.full((v, grid[1].num, grid[0].num), -1, np.int16),
                     value_done=done.copy(), complete=bool(done.all()),
                     fixed={k: v for k, v in plan.fixed.items() if k != param.name})
    for index, (ids, basin, global_label) in kept.items():
        row = value_row(ids, basin.attractors, count, n_max)
        out.fraction[index], out.fraction_error[index] = row["fraction"], row["fraction_error"]
        out.code[index], out.strobe[index] = row["code"], row["strobe"]
        out.entropy[index] = basin.entropy
        out.boundary_entropy[index] = basin.boundary_entropy
        out.safe_fraction[index] = basin.safe_fraction
        out.unidentified[index] = basin.unidentified
        out.label[index] = global_label
    return out


def _restore(f, tracks: list, first_codes: dict) -> tuple[float, np.ndarray]:
    """The tracks, first codes and finished values of an interrupted file."""
    done = f["value_done"][()].astype(np.int8)
    code = f["code"][()]
    seen_ids = [g for g in range(code.shape[1])
                if any(done[i] and _text(code[i, g]) for i in range(done.size))]
    count = max(seen_ids) + 1 if seen_ids else 0  # ids are in order of first appearance
    if count < code.shape[1]:  # attractors of a value interrupted while it was written
        for name in ("attractor", "attractor_name", "attractor_kind"):
            f[name].resize((count,))
        for name in ("fraction", "fraction_error", "code", "strobe_x", "strobe_v",
                     "strobe_box"):
            f[name].resize(count, axis=1)
    names = [_text(c) for c in f["attractor_name"][()]]
    kinds = f["attractor_kind"][()]
    code = f["code"][()]
    strobe = np.stack([f["strobe_x"][()], f["strobe_v"][()]], axis=-1)
    box = f["strobe_box"][()]
    for g in range(len(names)):
        seen = [i for i in range(done.size) if done[i] and _text(code[i, g])]
        at = seen[-1] if seen else -1
        n = int(np.sum(np.all(np.isfinite(strobe[at, g]), axis=1))) if at >= 0 else 0
        tracks.append(Track(g, int(kinds[g]), n if kinds[g] == KIND_PERIODIC else 0,
                            strobe[at, g] if at >= 0 else np.full((1, 2), np.nan),
                            box[at, g] if at >= 0 else np.full(4, np.nan), at))
        first_codes[g] = _text(code[seen[0], g]) if seen else names[g]
    return float(f.attrs["elapsed_s"]), done

