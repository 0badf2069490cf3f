"""Host side of the engine: parameters → step grid → kernel → raw per-point arrays.

:func:`run_points` allocates the output buffers of one batch (a tile) of parameter points,
launches :func:`taichi_gear.kernel.integrate_points` once and returns a :class:`RawRun`
with plain NumPy arrays. Classification and results objects build on it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from . import buffers as B
from .params import ModelParams, Numerics
from .presets import mesh_tables
from .tables import MeshTables, StepGrid, build_step_grid, check_step_stability


@dataclass
class RawRun:
    """What the kernel recorded for P points (arrays indexed by point first).

    Attributes:
        strobe: (P, M, 2) x, v at the ends of the M recorded mesh periods (NaN after
            divergence).
        hit_phase, hit_v: (P, 4, H) mesh phase and velocity of the first H crossings of
            each section line; hit_period, hit_direction: (P, 4, H) recorded period index
            (0-based) and +1 (x increasing) / −1 (towards the back side).
        n_hits: (P, 4) number of crossings of each line (exact, even beyond H).
        counts: (P, 8) crossings towards the back side of each line (0–3) and state entries
            of the events convention (4–7) over the recorded window.
        counts_at: (P, n_max, 8) the same counters at the start of the window K·n, K = ⌊M/n⌋.
        extremes: (P, 6) min/max of x, v and F_m over the recorded window.
        graze: (P, 4) grazing indicator of each section line (x = Ds, −Ds, Dd, −Dd): the
            smallest distance at which an extremum of x turned short of the line in the
            recorded window (NaN if none did, and when no hits are kept: max_hits = 0, as
            in maps, which compile without it); kernel.track_grazing.
        nearest: (P, 4) the grazing test function of each section line (MODEL.md §10):
            x_e − L of the extremum of x in the recorded window nearest to the line L,
            signed (NaN where no extremum, and when no hits are kept).
        tle: (P,) finite-time top Lyapunov exponent over the recorded window: the growth
            rate of one tangent vector (NaN when not computed or diverged).
        monodromy: (P, n_max, 2, 2) tangent maps of each of the last n_max recorded mesh
            periods (saltation included); their product over n periods is the monodromy
            matrix of a period-n orbit.
        contact_damping: (P,) time average of c0 + h ξ [in contact] over the window; minus
            the sum of the two Lyapunov exponents.
        final_state: (P, 2) x, v at the end of the run.
        status: (P,) status bits (kernel.STATUS_*).
        history: dict of (P_h, L) arrays t, x, v, Fm, state (when requested).
        steps_per_period: (P,) S used for each point.
    """

    strobe: np.ndarray
    hit_phase: np.ndarray
    hit_v: np.ndarray
    hit_period: np.ndarray
    hit_direction: np.ndarray
    n_hits: np.ndarray
    counts: np.ndarray
    counts_at: np.ndarray
    extremes: np.ndarray
    tle: np.ndarray
    monodromy: np.ndarray
    contact_damping: np.ndarray
    final_state: np.ndarray
    status: np.ndarray
    history: dict | None
    steps_per_period: np.ndarray
    graze: np.ndarray = None
    nearest: np.ndarray = None


@dataclass(frozen=True)
class Window:
    """The mesh periods of one launch: ``transient`` discarded, then ``record`` recorded,
    of which the last ``n_max`` keep their tangent maps."""

    transient: int
    record: int
    n_max: int


def _found(values: np.ndarray) -> np.ndarray:
    """A running minimum of the kernel (NO_GRAZE where nothing was found) with NaN there."""
    return np.where(np.abs(values) >= B.NO_GRAZE, np.nan, values)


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
    scheme: int = 0,
    diagnostics: bool = False,
    lanes: int | None = None,
    window: Window | None = None,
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
        scheme: kernel.SCHEME_EVENTS (the engine), or for comparisons SCHEME_FIXED_STEP
            (the branch from each stage's x, sections at grid points), SCHEME_BARE, or
            SCHEME_EVENTS_FULL_SEARCH (the engine without its fast path).
        diagnostics: also record the extremes of x, v, F_m and the contact-damping
            average (NaN otherwise); single trajectories need them, maps do not.
        lanes: points per kernel thread (kernel.LANE_CHOICES); default from the arch in
            use (kernel.lanes_for), one for a history. The results do not depend on it.
        window: the transient, recorded periods and tangent maps kept; default those of
            ``numerics`` (a Window need not satisfy Numerics' record >= 2·n_max).
    """
    from .runtime import ensure_taichi

    points = np.ascontiguousarray(points, dtype=np.float64)
    tables = tables or mesh_tables(base)
    steps = np.array([numerics.steps_for(w) for w in points[:, 0]], dtype=np.int64)
    groups = np.unique(steps)
    for s in groups:  # the smallest ω of each group has the largest time step
        check_step_stability(tables, int(s), float(points[steps == s, 0].min()), numerics)
    if history and groups.size > 1:
        raise ValueError("history needs one step count for all points")
    ensure_taichi()  # on the arch of runtime.use_arch
    hits = numerics.max_hits if max_hits is None else max_hits
    window = window or Window(numerics.transient, numerics.record, numerics.n_max)
    if groups.size == 1:
        return _launch(points, int(groups[0]), base, numerics, tables, history, hits, scheme,
                       diagnostics, lanes, window)
    parts = [(np.nonzero(steps == s)[0], _launch(points[steps == s], int(s), base, numerics,
                                                 tables, False, hits, scheme, diagnostics,
                                                 lanes, window))
             for s in groups]
    return merge_runs(parts, points.shape[0])


def run_passes(points: np.ndarray, base: ModelParams, numerics: Numerics, periods: int, *,
               tables: MeshTables | None = None, max_hits: int = 1) -> RawRun:
    """One pass of ``periods`` mesh periods from each point's (x0, v0) at t = 0, all
    recorded, with no transient: the period map P^periods, its per-period tangent maps
    (``monodromy`` holds all ``periods`` of them, with the Lyapunov tangent forced on), the
    counts of the pass and the grazing test functions (``nearest``). What Newton shooting
    evaluates (taichi_gear.orbits); the kernel variant is a sweep's."""
    if not isinstance(periods, int) or periods < 1:
        raise ValueError(f"periods must be a positive integer, got {periods!r}")
    return run_points(points, base, numerics.replace(lyapunov=True), tables=tables,
                      max_hits=max(1, max_hits), window=Window(0, periods, periods))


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


#: The step grids built last, by (tables, steps): Newton shooting and continuation launch
#: thousands of short runs on one grid. The tables are kept with their grid, so that an
#: id is never that of another, later tables object.
_GRIDS: dict = {}
_GRIDS_KEPT = 8


def _step_grid(tables: MeshTables, steps: int) -> tuple[StepGrid, np.ndarray]:
    """The step grid of ``steps`` steps per period and its flat stage table (built once
    for the last few tables and steps)."""
    key = (id(tables), steps)
    if key not in _GRIDS:
        if len(_GRIDS) >= _GRIDS_KEPT:
            _GRIDS.pop(next(iter(_GRIDS)))
        grid = build_step_grid(tables, steps)
        _GRIDS[key] = (tables, (grid, flat_stage_table(grid)))
    return _GRIDS[key][1]


def flat_stage_table(grid: StepGrid) -> np.ndarray:
    """The grid's (8, S, 3) stage table as the kernel reads it: flat, step-major [j, q, i]."""
    return np.ascontiguousarray(grid.stage.transpose(1, 0, 2)).ravel()


def constant_within_steps(grid: StepGrid) -> bool:
    """Whether every table but the forcing cosine is constant over each step (the
    piecewise preset on its zone-aligned grid): the kernel then reads one value per
    quantity per step (its ``constant_tables`` specialisation, the same results)."""
    return bool(np.all(grid.stage[1:, :, 1:] == grid.stage[1:, :, :1]))


def _launch(points: np.ndarray, steps: int, base: ModelParams, numerics: Numerics,
            tables: MeshTables, history: bool, hits: int, scheme: int = 0,
            diagnostics: bool = False, lanes: int | None = None,
            window: Window | None = None) -> RawRun:
    """One kernel launch for points that share the step count ``steps``.

    The points run in blocks of L lanes (L from the arch in use unless given); the last
    block is padded with copies of the last point, whose results are dropped."""
    from . import kernel as K
    from .runtime import announce_compilation, current_arch, mark_compiled

    n = points.shape[0]
    arch_lanes, stride = K.lanes_for(current_arch())
    lanes = lanes or (1 if history else arch_lanes)  # a single trajectory needs one lane
    if lanes not in K.LANE_CHOICES:
        raise ValueError(f"lanes must be one of {K.LANE_CHOICES}, got {lanes}")
    limit = K.max_points_per_launch(lanes, stride)
    if n > limit:
        raise ValueError(f"{n} points in one launch; at most {limit}")
    padded = -(-n // lanes) * lanes
    if padded != n:
        points = np.concatenate([points, np.repeat(points[-1:], padded - n, axis=0)])
    grid, flat_stage = _step_grid(tables, steps)
    constant = constant_within_steps(grid)
    window = window or Window(numerics.transient, numerics.record, numerics.n_max)
    m, n_max = window.record, window.n_max
    hist_periods = numerics.history_periods if history else 0
    hist_len = max(hist_periods * steps, 1)
    n_hist_points = padded if history else 1

    buffers = B.allocate(padded, B.Sizes(record=m, n_max=n_max, hits=max(hits, 1)))
    history_f = np.full((n_hist_points, hist_len, 3), np.nan)
    history_state = np.full((n_hist_points, hist_len), -1, dtype=np.int32)
    total = window.transient + window.record

    variant = (f"lyapunov={'on' if numerics.lyapunov else 'off'}, "
               f"history={'on' if history else 'off'}"
               + (", diagnostics" if diagnostics else "")
               + ("" if scheme == 0 else f", scheme={scheme}")
               + f", lanes={lanes}" + (", constant tables" if constant else "")
               + (", grazing" if hits > 0 else ""))
    marker = announce_compilation(variant)
    K.integrate_points(
        points, flat_stage, grid.dphi, grid.phase0, grid.zone,
        window.transient, window.record, total - hist_periods,
        float(tables.free_damping), float(base.Ds), float(base.Dd),
        float(numerics.divergence_limit), int(hits > 0), stride,
        *buffers.values(), history_f, history_state, bool(numerics.lyapunov), bool(history), scheme,
        bool(diagnostics), lanes, constant, hits > 0,
    )
    mark_compiled(marker)
    if padded != n:
        buffers = {name: a[:n] for name, a in buffers.items()}
        history_f, history_state = history_f[:n], history_state[:n]
        points = points[:n]
    strobe, hit_f, hit_i, out, extremes = (buffers[k] for k in ("strobe", "hit_f", "hit_i",
                                                                  "out", "extremes"))
    tle = out[:, B.O_TLE] if numerics.lyapunov else np.full(n, np.nan)
    diverged = (buffers["status"] & K.STATUS_DIVERGED) != 0
    tle = np.where(diverged, np.nan, tle)
    hist = None
    if history:
        period = 2.0 * np.pi / points[:, 0]
        phase = np.r_[[grid.phase0] * hist_periods].ravel()
        cycle = np.repeat(np.arange(total - hist_periods, total), steps)
        hist = {
            "t": (cycle + phase)[None, :] * period[:, None],
            "x": history_f[:, :, 0], "v": history_f[:, :, 1], "Fm": history_f[:, :, 2],
            "state": history_state.astype(np.int8),
        }
    return RawRun(
        strobe=strobe, hit_phase=hit_f[..., 0], hit_v=hit_f[..., 1],
        hit_period=hit_i[..., 0], hit_direction=hit_i[..., 1], n_hits=buffers["n_hits"],
        counts=buffers["counts"], counts_at=buffers["counts_at"],
        extremes=(extremes[:, :B.E_GRAZE] if diagnostics
                  else np.full((n, B.E_GRAZE), np.nan)), tle=tle,
        graze=_found(extremes[:, B.E_GRAZE:B.E_NEAREST]),
        nearest=_found(extremes[:, B.E_NEAREST:]),
        monodromy=buffers["monodromy"].reshape(n, n_max, 2, 2),
        contact_damping=out[:, B.O_CONTACT_DAMPING] if diagnostics else np.full(n, np.nan),
        final_state=np.ascontiguousarray(out[:, [B.O_X_END, B.O_V_END]]),
        status=buffers["status"], history=hist, steps_per_period=np.full(n, steps),
    )
