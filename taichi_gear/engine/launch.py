"""Host side of the engine: parameters → step grid → kernel → raw per-point arrays.

:func:`run_points` allocates the output buffers of one batch (a tile) of parameter points
from the contract's declarations, launches :func:`taichi_gear.engine.kernel.integrate_points`
once per step count and returns a :class:`~taichi_gear.engine.contract.RawRun` with plain
NumPy arrays. Classification and results objects build on it.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import warnings
from dataclasses import dataclass, fields

import numpy as np

from taichi_gear.conventions import STATUS_DIVERGED, STATUS_HIT_OVERFLOW, mesh_period
from taichi_gear.mesh.presets import mesh_tables
from taichi_gear.mesh.tables import MeshTables, StepGrid, build_step_grid, check_step_stability
from taichi_gear.params import EXACT_STEPS, ModelParams, Numerics, ParameterError

from . import contract as C
from .contract import RawRun

__all__ = ["RawRun", "Window", "join_fields", "join_records", "merge_runs", "point_array",
           "resolve_integrator", "run_passes", "run_points"]


@dataclass(frozen=True)
class Window:
    """The mesh periods of one launch: ``transient`` discarded, then ``record`` recorded,
    of which the last ``n_max`` keep their tangent maps. A record cut into launches: this
    one records its periods ``offset`` … ``offset + record − 1`` of ``whole`` (the counters'
    windows K·n are the whole record's; the first part must hold its first n_max periods)."""

    transient: int
    record: int
    n_max: int
    offset: int = 0
    whole: int | None = None


def point_array(omega, F, eps, x0, v0) -> np.ndarray:
    """(P, 5) kernel input from broadcastable ω, F, ε, x0, v0."""
    cols = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (omega, F, eps, x0, v0)))
    return np.ascontiguousarray(np.stack([c.ravel() for c in cols], axis=1))


def run_points(
    points: np.ndarray,
    base: ModelParams,
    numerics: Numerics,
    *,
    tables: MeshTables | None = None,
    history: bool = False,
    max_hits: int | None = None,
    diagnostics: bool = False,
    lanes: int | None = None,
    window: Window | None = None,
    fast_path: bool = True,
    scheme: object = None,
    periods: np.ndarray | None = None,
) -> RawRun:
    """Integrate the points (rows ω, F, ε, x0, v0) with the other parameters of ``base``.

    Each point runs with S = numerics.steps_for(its ω); points sharing an S share one
    kernel launch, so a point gives the same result alone or in any batch.

    Args:
        points: (P, 5) array, see :func:`point_array`.
        base: the model parameters shared by all points (its ω, F, ε are ignored).
        numerics: numerical settings.
        tables: mesh tables; default those of ``base.preset``.
        history: keep x, v, F_m and the state at every step of the last
            numerics.history_periods mesh periods (all points must share one S).
        max_hits: section buffer size per line; default numerics.max_hits (0: keep no
            crossings, only their counts).
        diagnostics: also record the extremes of x, v, F_m and the contact-damping
            average (NaN otherwise); single trajectories need them, maps do not.
        lanes: points per kernel thread (lanes.LANE_CHOICES); default from the arch in
            use (lanes.lanes_for), one for a history. The results do not depend on it.
        window: the transient, recorded periods and tangent maps kept; default those of
            ``numerics`` (a Window need not satisfy Numerics' record >= 2·n_max).
        fast_path: off, every step takes the full event and section search (the same
            results, bit for bit: what the fast path's test compares).
        scheme: a replacement grid step for comparisons (contract.Variant.scheme; the
            fixed-step schemes of the repository's benchmarks/).
        periods: (P,) mesh periods each point runs, each at most the window's transient +
            record (default all of them, and the kernel compiled without the check): a
            point stops after its own, its state and records kept as they were then (its
            TLE and damping average are then not its own).
    """
    from .runtime import ensure_taichi

    points = np.ascontiguousarray(points, dtype=np.float64)
    tables = tables or mesh_tables(base)
    exact = scheme is None and resolve_integrator(numerics, tables) == "exact"
    steps = np.array([EXACT_STEPS if exact else numerics.steps_for(w) for w in points[:, 0]],
                     dtype=np.int64)
    groups = np.unique(steps)
    if exact:  # no step error, nothing to check
        from .exact import ExactPieces

        scheme = ExactPieces
    else:
        for s in groups:  # the smallest ω of each group has the largest time step
            check_step_stability(tables, int(s), float(points[steps == s, 0].min()), numerics)
    if history and groups.size > 1:
        raise ValueError("history needs one step count for all points")
    ensure_taichi()  # on the arch of runtime.use_arch
    hits = numerics.max_hits if max_hits is None else max_hits
    window = window or Window(numerics.transient, numerics.record, numerics.n_max)
    total = window.transient + window.record
    own_periods = periods is not None
    periods = (np.full(points.shape[0], total, np.int32) if periods is None
               else np.asarray(periods, dtype=np.int32))
    if periods.shape != (points.shape[0],) or np.any((periods < 1) | (periods > total)):
        raise ValueError(f"periods must be one count per point in 1 … {total}")
    options = _LaunchOptions(history=history, hits=hits, diagnostics=diagnostics, lanes=lanes,
                             window=window, fast_path=fast_path, scheme=scheme,
                             own_periods=own_periods)
    if groups.size == 1:
        return _launch(points, periods, int(groups[0]), base, numerics, tables, options)
    parts = [(np.nonzero(steps == s)[0],
              _launch(points[steps == s], periods[steps == s], int(s), base, numerics,
                      tables, options))
             for s in groups]
    return merge_runs(parts, points.shape[0])


def resolve_integrator(numerics: Numerics, tables: MeshTables) -> str:
    """The integrator that runs: ``exact`` or ``rk4`` (numerics.integrator; ``auto`` takes
    exact where the tables allow it, tables.exact_problem). Asked for on tables it cannot
    run on, ``exact`` is a ParameterError that says why."""
    if numerics.integrator == "rk4":
        return "rk4"
    problem = tables.exact_problem
    if problem is None:
        return "exact"
    if numerics.integrator == "exact":
        raise ParameterError(f"integrator=exact needs tables constant in each zone (MODEL.md "
                             f"§11), and these cannot: {problem}; use integrator=rk4 or auto")
    return "rk4"


def run_passes(points: np.ndarray, base: ModelParams, numerics: Numerics, periods, *,
               tables: MeshTables | None = None, max_hits: int = 1,
               grazing: bool = True) -> RawRun:
    """One pass of ``periods`` mesh periods (one count, or one per point) from each point's
    (x0, v0) at t = phase0·T (numerics.phase0; 0 by default), all recorded, with no transient: the period map P^periods, its
    per-period tangent maps (``monodromy`` holds the first ``periods`` of them, with the
    Lyapunov tangent forced on), the counts of the pass and the grazing test functions
    (``nearest``). What Newton shooting evaluates (taichi_gear.analysis.orbits); the
    kernel variant is a sweep's. Points of mixed periods run in one launch (sort them by
    their periods, so that a block of lanes runs no longer than its longest); each stops
    after its own, so that its records are those of a launch of its periods alone.
    ``grazing`` off: no crossings kept and no grazing test functions (``nearest`` NaN), the
    kernel variant of a map's runs (what settling a map's points needs)."""
    counts = np.broadcast_to(np.asarray(periods), (points.shape[0],))
    if counts.size and not (np.issubdtype(counts.dtype, np.integer) and counts.min() >= 1):
        raise ValueError(f"periods must be positive integers, got {periods!r}")
    longest = int(counts.max()) if counts.size else 1
    return run_points(points, base, numerics.replace(lyapunov=True), tables=tables,
                      max_hits=max(1, max_hits) if grazing else 0,
                      window=Window(0, longest, longest),
                      periods=counts)


def merge_runs(parts: list[tuple[np.ndarray, RawRun]], n: int) -> RawRun:
    """One RawRun of n points from parts (indices, RawRun of those points); no history."""
    merged = {}
    for f in fields(RawRun):
        if f.name == "history":
            merged[f.name] = None
            continue
        first = getattr(parts[0][1], f.name)
        full = np.empty((n,) + first.shape[1:], dtype=first.dtype)
        for idx, part in parts:
            full[idx] = getattr(part, f.name)
        merged[f.name] = full
    return RawRun(**merged)



def join_records(parts: list[tuple[Window, RawRun]]) -> RawRun:
    """One RawRun of a record cut into consecutive launches of the same points (windows
    with offsets 0, M₁, M₁ + M₂, … of one whole record, the first launch's transient
    before it), each buffer joined as it declares (contract.Buffer.join): strobe points
    and kept crossings in order (crossing periods counted from the whole record's start,
    the first H of all kept), counts and crossing numbers summed, the counters' window
    starts of the first part (they fall in its first n_max periods), the extremes and
    grazing distances of all, the TLE and the damping average weighted by each part's
    periods, and the tangent maps, end state and history of the last. (Each launch starts
    its tangent vector afresh: the TLE differs from one launch's by that vector's
    alignment once per part, a relative 1e-5 for parts of 10⁵ periods.)"""
    if len(parts) == 1:
        return parts[0][1]
    joined = join_fields([(w, vars(r)) for w, r in parts])
    joined.update({name: getattr(parts[-1][1], name) for name, _ in C.HOST_FIELDS})
    return RawRun(**joined)


def join_fields(parts: list[tuple[Window, dict]], buffers: tuple | None = None) -> dict:
    """The buffers (default contract.KERNEL_BUFFERS) of consecutive launches (windows,
    arrays by name), joined as each declares (join_records)."""
    buffers = C.KERNEL_BUFFERS if buffers is None else buffers
    windows = [w for w, _ in parts]
    total = sum(w.record for w in windows)
    shares = [w.record / total for w in windows]
    return {b.name: _JOINS[b.join](b, [r[b.name] for _, r in parts], windows, shares,
                                   [r for _, r in parts])
            for b in buffers}


def _join_hits(b: C.Buffer, values, windows, shares, records) -> np.ndarray:
    """Each part's kept crossings of each line in order, the first H of all (periods
    counted from the whole record's start)."""
    out = np.full_like(values[0], b.fill)
    hits = out.shape[2]
    for p, line in np.ndindex(out.shape[:2]):
        row = np.concatenate([
            value[p, line, :min(r["n_hits"][p, line], hits)]
            + (w.offset if b.join == C.JOIN_HIT_PERIODS else 0)
            for w, value, r in zip(windows, values, records)])
        out[p, line, :min(row.size, hits)] = row[:hits]
    return out


def _join_range(b, values, *_) -> np.ndarray:
    stacked = np.stack(values)
    with warnings.catch_warnings():  # the extremes of a run without diagnostics: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.where(np.arange(stacked.shape[2]) % 2 == 0,
                        np.nanmin(stacked, axis=0), np.nanmax(stacked, axis=0))


def _join_min(b, values, *_) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.fmin.reduce(values)


def _join_nearest(b, values, *_) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        near = np.stack(values)
        pick = np.nanargmin(np.where(np.isnan(near), np.inf, np.abs(near)), axis=0)
        return np.take_along_axis(near, pick[None], axis=0)[0]


def _join_bits(b, values, windows, shares, records) -> np.ndarray:
    """The bits of all parts, with STATUS_HIT_OVERFLOW where the joined crossings of a line
    outnumber the kept ones."""
    bits = np.bitwise_or.reduce(values)
    overflow = np.any(sum(r["n_hits"] for r in records) > records[0]["hit_phase"].shape[2],
                      axis=1)
    return np.where(overflow, bits | STATUS_HIT_OVERFLOW, bits)


#: How each join of contract.JOINS is done: (buffer, its values in each part, the parts'
#: windows, their shares of the record, their arrays by name) → the joined values.
_JOINS = {
    C.JOIN_CONCAT: lambda b, values, *_: np.concatenate(values, axis=1 + b.dims.index("record")),
    C.JOIN_HITS: _join_hits,
    C.JOIN_HIT_PERIODS: _join_hits,
    C.JOIN_SUM: lambda b, values, *_: sum(values),
    C.JOIN_FIRST: lambda b, values, *_: values[0],
    C.JOIN_RANGE: _join_range,
    C.JOIN_MIN: _join_min,
    C.JOIN_NEAREST: _join_nearest,
    C.JOIN_MEAN: lambda b, values, w, shares, r: sum(s * v for s, v in zip(shares, values)),
    C.JOIN_LAST: lambda b, values, *_: values[-1],
    C.JOIN_BITS: _join_bits,
    C.JOIN_MAX: lambda b, values, *_: np.fmax.reduce(values),
}


#: The step grids built last, by (tables, steps): Newton shooting and continuation launch
#: thousands of short runs on one grid. The tables are kept with their grid, so that an
#: id is never that of another, later tables object.
_GRIDS: dict = {}
_GRIDS_KEPT = 8


def _step_grid(tables: MeshTables, steps: int, phase0: float = 0.0
               ) -> tuple[StepGrid, np.ndarray]:
    """The step grid of ``steps`` steps per period from mesh phase ``phase0`` and its flat
    stage table (built once for the last few tables, steps and phases)."""
    key = (id(tables), steps, phase0)
    if key not in _GRIDS:
        if len(_GRIDS) >= _GRIDS_KEPT:
            _GRIDS.pop(next(iter(_GRIDS)))
        grid = build_step_grid(tables, steps, phase0)
        _GRIDS[key] = (tables, (grid, flat_stage_table(grid)))
    return _GRIDS[key][1]


def flat_stage_table(grid: StepGrid) -> np.ndarray:
    """The grid's (8, S, 3) stage table as the kernel reads it: flat, step-major [j, q, i]."""
    return np.ascontiguousarray(grid.stage.transpose(1, 0, 2)).ravel()


def forcing_table(grid: StepGrid) -> np.ndarray:
    """cos 2πφ and sin 2πφ at each step's start and end, flat and step-major (the
    contract's ``forcing``)."""
    ends = [2.0 * np.pi * grid.phase0, 2.0 * np.pi * (grid.phase0 + grid.dphi)]
    return np.ascontiguousarray(np.stack([f(a) for a in ends for f in (np.cos, np.sin)],
                                         axis=1)).ravel()


def constant_within_steps(grid: StepGrid) -> bool:
    """Whether every table but the forcing cosine is constant over each step (the
    piecewise preset on its zone-aligned grid): the kernel then reads one value per
    quantity per step (its ``constant_tables`` specialisation, the same results)."""
    return bool(np.all(grid.stage[1:, :, 1:] == grid.stage[1:, :, :1]))


@dataclass(frozen=True)
class _LaunchOptions:
    """What run_points asks of each launch (see its arguments): a history, the crossings
    kept per line, the diagnostics, the lanes, the window, the fast path, a replacement
    scheme, and whether each point runs its own periods."""

    history: bool
    hits: int
    diagnostics: bool
    lanes: int | None
    window: Window
    fast_path: bool = True
    scheme: object = None
    own_periods: bool = False


def _variant(numerics: Numerics, grid: StepGrid, lanes: int, o: _LaunchOptions) -> C.Variant:
    # a scheme whose tangent map costs little may compile it always: one variant fewer to
    # build in each process (the records without Lyapunov are then dropped, _raw_run)
    lyapunov = bool(numerics.lyapunov) or getattr(o.scheme, "always_tangent", False)
    own_periods = bool(o.own_periods) or getattr(o.scheme, "always_own_periods", False)
    return C.Variant(lanes=lanes, lyapunov=lyapunov, history=bool(o.history),
                     diagnostics=bool(o.diagnostics),
                     constant_tables=constant_within_steps(grid), grazing=o.hits > 0,
                     fast_path=bool(o.fast_path), scheme=o.scheme, own_periods=own_periods)


def _launch(points: np.ndarray, periods: np.ndarray, steps: int, base: ModelParams,
            numerics: Numerics, tables: MeshTables, o: _LaunchOptions) -> RawRun:
    """One kernel launch for points that share the step count ``steps``.

    The points run in blocks of L lanes (L from the arch in use unless given); the last
    block is padded with copies of the last point, whose results are dropped."""
    from . import kernel
    from .lanes import LANE_CHOICES, lanes_for, max_points_per_launch
    from .runtime import announce_compilation, current_arch, mark_compiled

    history, hits, diagnostics, window, scheme = (o.history, o.hits, o.diagnostics, o.window,
                                                  o.scheme)
    n = points.shape[0]
    arch_lanes, stride = lanes_for(current_arch(), scheme)
    lanes = o.lanes or (1 if history else arch_lanes)  # a single trajectory needs one lane
    if lanes not in LANE_CHOICES:
        raise ValueError(f"lanes must be one of {LANE_CHOICES}, got {lanes}")
    limit = max_points_per_launch(lanes, stride)
    if n > limit:
        raise ValueError(f"{n} points in one launch; at most {limit}")
    padded = -(-n // lanes) * lanes
    if padded != n:
        points = np.concatenate([points, np.repeat(points[-1:], padded - n, axis=0)])
        periods = np.concatenate([periods, np.repeat(periods[-1:], padded - n)])
    grid, flat_stage = _step_grid(tables, steps, numerics.phase0)
    variant = _variant(numerics, grid, lanes, o)
    hist_periods = numerics.history_periods if history else 0
    samples = getattr(scheme, "history_samples", 1)  # history samples a grid step
    total = window.transient + window.record
    buffers = C.allocate(padded, C.Sizes(record=window.record, n_max=window.n_max,
                                         hits=max(hits, 1)))
    trace = _history_buffers(padded if history else 1,
                             max(hist_periods * grid.steps * samples, 1))
    settings = {"n_transient": window.transient, "n_record": window.record,
                "record_offset": window.offset,
                "record_whole": window.record if window.whole is None else window.whole,
                "history_from": total - hist_periods, "free_damping": float(tables.free_damping),
                "line_single": float(base.Ds), "line_double": float(base.Dd),
                "divergence_limit": float(numerics.divergence_limit),
                "keep_hits": int(hits > 0), "block_stride": stride}
    inputs = {"point": points, "stage": flat_stage, "dphi": grid.dphi, "phase0": grid.phase0,
              "zone": grid.zone, "periods": np.ascontiguousarray(periods, dtype=np.int32),
              "forcing": forcing_table(grid)}
    marker = announce_compilation(variant.describe())
    with _interrupts_held():
        pack = kernel.run_pack({**inputs, **buffers, **trace, **settings})
    kernel.integrate_points(pack, variant)
    mark_compiled(marker)
    if padded != n:
        buffers = {name: a[:n] for name, a in buffers.items()}
        trace = {name: a[:n] for name, a in trace.items()}
        points = points[:n]
    history_arrays = None
    if history:
        history_arrays = _history(trace, points, grid, hist_periods, total, samples)
    return _raw_run(buffers, numerics, diagnostics, history_arrays, np.full(n, steps))


@contextlib.contextmanager
def _interrupts_held():
    """Ctrl-C and SIGTERM held back while Taichi builds the argument pack, then raised: an
    interrupt inside the pack's constructor leaves a half-built pack whose ``__del__``
    prints a traceback (Taichi 1.7.4). Only the main thread receives signals."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, lambda *args: caught.append(args)) for sig in held}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if caught:
            sig, frame = caught[0]
            handler = previous[sig]
            if callable(handler):
                handler(sig, frame)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(sig)


def _history_buffers(points: int, length: int) -> dict[str, np.ndarray]:
    return {"history_f": np.full((points, length, 3), np.nan),
            "history_state": np.full((points, length), -1, dtype=np.int32)}


def _history(trace, points, grid, periods, total, samples) -> dict[str, np.ndarray]:
    """The history arrays t, x, v, Fm, state of the points (one row each): ``samples``
    a grid step (1: at each step's start)."""
    period = mesh_period(points[:, 0])
    starts = grid.phase0 if samples == 1 else (
        grid.phase0[:, None] + np.arange(samples)[None, :] / samples * grid.dphi[:, None]).ravel()
    phase = np.r_[[starts] * periods].ravel()
    cycle = np.repeat(np.arange(total - periods, total), grid.steps * samples)
    f = trace["history_f"]
    return {"t": (cycle + phase)[None, :] * period[:, None],
            "x": f[:, :, 0], "v": f[:, :, 1], "Fm": f[:, :, 2],
            "state": trace["history_state"].astype(np.int8)}


def _raw_run(buffers: dict, numerics: Numerics, diagnostics: bool, history, steps) -> RawRun:
    """The RawRun of the kernel's buffers: NaN where a quantity was not computed or not
    asked for (the TLE and the tangent maps without Lyapunov, the TLE after divergence, the
    diagnostics without them) and where no extremum came near a line."""
    out = dict(buffers)
    diverged = (out["status"] & STATUS_DIVERGED) != 0
    out["tle"] = np.where(diverged, np.nan, out["tle"])
    # a kernel that computes the tangent always (_variant): not asked for, NaN
    computed = {C.NEEDS_LYAPUNOV: numerics.lyapunov, C.NEEDS_DIAGNOSTICS: diagnostics}
    for b in C.KERNEL_BUFFERS:
        if b.needs is not None and not computed[b.needs]:
            out[b.name] = np.full_like(out[b.name], np.nan)
        elif b.running_minimum:  # still at its start value: nothing came near
            out[b.name] = np.where(np.abs(out[b.name]) >= C.NO_GRAZE, np.nan, out[b.name])
    return RawRun(**out, history=history, steps_per_period=steps)
