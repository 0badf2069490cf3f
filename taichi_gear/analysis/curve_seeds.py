"""Bifurcation curves of a behaviour map: their seeds where neighbouring cells differ, and
each curve traced once (MODEL.md §10; the continuation is :mod:`.curves`).

Seeds. For each pair of neighbouring cells, along rows and along columns, whose codes
differ and one of which is periodic (if both are, the one of smaller period):

1. its orbit is solved by Newton shooting from the state the map's run of the cell ended
   in (a map file of an earlier version does not hold it: the cell is then simulated
   again as the map ran it, and kept where it reaches the cell's code), and solved again
   at the neighbour's parameters from it;
2. a test function (period-doubling, fold, the grazing of each line) that changes sign
   between the two is a seed, predicted by linear interpolation and corrected onto its
   curve on the extended system with the row's (or column's) parameter held.

Every step runs for all pairs at once. Curves are traced in a pool (CurvePool) whose
walks all advance in one launch per Newton iteration, fed with new seeds as walks end;
a seed that lies on a curve of its kind, traced or being traced (within SAME_CURVE in the
scaled plane), is merged into it, so each curve is traced once.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from taichi_gear.params import ModelParams, Numerics

from .curves import (
    CURVE_KINDS,
    LINES,
    Curve,
    CurveSeed,
    CurveTracer,
    Plane,
    correct,
)
from .orbits import solve_orbits
from .period_map import SWITCH_AMPLITUDES, doubling_direction
from .polylines import Refinement, refine_polylines
from .runner import run_classified

#: A seed lies on a traced curve where its parameters are within this distance of the
#: curve's polyline, in the plane scaled to the unit square.
SAME_CURVE = 2e-3
#: Seeds whose curves are traced at once (CurvePool), and curves per map at most.
POOL_WIDTH, MAX_CURVES = 64, 256
#: Newton steps for a periodic cell's orbit from the state its run ended in, on the orbit
#: but for what settling was left: more would be another orbit's.
CELL_ITERATIONS = 12
#: Newton steps for a pair's orbit at the neighbour's parameters, from its orbit one cell
#: away: it converges in a few where the orbit goes on there; a solve that needs more has
#: wandered to another orbit, or there is none (past a fold), and would only cost
#: launches...
NEIGHBOUR_ITERATIONS = 8
#: ... and its line search gives up below this damping (a step that must be cut 16-fold
#: to descend is not heading for a nearby orbit).
NEIGHBOUR_DAMPING = 2.0**-4
#: Why a boundary between two differing cells (a pair, its periodic cell A first) has no
#: curve across it: the outcomes of its seeding (map_seeds), and of the tracing after.
BOUNDARY_REASONS = {
    "coexisting attractors": "A's orbit is still stable at the neighbour, whose run went "
                             "to another attractor: a jump between coexisting attractors "
                             "(a crisis, where the other is chaotic)",
    "orbit ends": "A's orbit has no continuation at the neighbour: a fold of an unstable "
                  "orbit, or a border collision no test function sees",
    "unseen instability": "A's orbit is unstable at the neighbour with no test function "
                          "changing sign: a Neimark-Sacker bifurcation (a complex pair "
                          "of multipliers), or a nonsmooth loss of stability",
    "orbit not found": "Newton shooting did not converge from the end state of A's run "
                       "(a cell still settling)",
    "seed not corrected": "a test function changes sign, but its seed did not converge "
                          "onto the curve",
    "curve ends short": "a curve was seeded there, but the curve traced does not pass "
                        "between the two cells (it ended, or was merged into another)",
    "not examined": "not seeded: the map reached its largest number of curves",
}
#: Pairs of differing cells seeded per round (a spread sample of those no curve crosses).
PAIRS_PER_ROUND = 128


@dataclass(frozen=True)
class Pairs:
    """Pairs of neighbouring cells: (P,) row and column of the periodic cell A and of its
    neighbour B, and whether the pair lies along a row (λ₂ the same)."""

    ia: np.ndarray
    ja: np.ndarray
    ib: np.ndarray
    jb: np.ndarray
    along_row: np.ndarray


def differing_pairs(codes: np.ndarray, n: np.ndarray) -> Pairs:
    """The neighbouring cells whose codes differ, both computed, with a periodic cell A
    (the one of smaller period where both are periodic)."""
    rows, cols = codes.shape
    found = []
    for di, dj, row in ((0, 1, True), (1, 0, False)):
        i, j = np.meshgrid(np.arange(rows - di), np.arange(cols - dj), indexing="ij")
        i, j = i.ravel(), j.ravel()
        a, b = codes[i, j], codes[i + di, j + dj]
        na, nb = n[i, j], n[i + di, j + dj]
        keep = (a != b) & (a != "") & (b != "") & ((na > 0) | (nb > 0))
        swap = (na <= 0) | ((nb > 0) & (nb < na))
        i, j, swap = i[keep], j[keep], swap[keep]
        ia, ja = np.where(swap, i + di, i), np.where(swap, j + dj, j)
        ib, jb = np.where(swap, i, i + di), np.where(swap, j, j + dj)
        found.append((ia, ja, ib, jb, np.full(ia.size, row)))
    return Pairs(*(np.concatenate(parts) for parts in zip(*found)))


def map_seeds(result, params: ModelParams, numerics: Numerics, plane: Plane,
              pairs: Pairs | None = None) -> tuple[list, np.ndarray]:
    """The seeds of the bifurcation curves of a map (a MapResult) from its pairs of
    differing cells (default: all of them), all pairs at once; and (P,) why each pair
    gave none (a key of BOUNDARY_REASONS; '' where it gave a seed)."""
    codes, n_cells = result.codes(), result.n
    pairs = differing_pairs(codes, n_cells) if pairs is None else pairs
    if pairs.ia.size == 0:
        return [], np.empty(0, dtype=object)
    xv, yv = result.x.values, result.y.values
    lam_a = np.column_stack([xv[pairs.ja], yv[pairs.ia]])
    lam_b = np.column_stack([xv[pairs.jb], yv[pairs.ib]])
    n_a = np.maximum(n_cells[pairs.ia, pairs.ja], 1).astype(np.int64)
    # 1. the state cell A's run ended in (a point of its attractor), stored in the map;
    # where the map does not hold it (a file of an earlier version), cell A simulated as
    # the map ran it, and kept where it reaches the cell's code
    state = result.end_state[pairs.ia, pairs.ja].copy()
    same = np.all(np.isfinite(state), axis=1)
    again = np.nonzero(~same)[0]
    if again.size:
        start = np.column_stack([np.full((again.size, 2), [numerics.x0, numerics.v0]),
                                 lam_a[again]])
        ran = run_classified(plane.rows(start), params, numerics, max_hits=0)  # its own S
        state[again] = ran.raw.final_state
        same[again] = ran.classification.code == codes[pairs.ia[again], pairs.ja[again]]
    # 2. its orbit, there and at the neighbour's parameters
    at_a = solve_orbits(plane.rows(np.column_stack([state, lam_a])), n_a, params,
                        plane.numerics, tables=plane.tables, max_iterations=CELL_ITERATIONS)
    ok = same & at_a.converged & (at_a.n == n_a)
    at_b = solve_orbits(plane.rows(np.column_stack([at_a.strobe[:, 0], lam_b])), n_a,
                        params, plane.numerics, tables=plane.tables,
                        max_iterations=NEIGHBOUR_ITERATIONS, min_damping=NEIGHBOUR_DAMPING)
    ok &= at_b.converged & (at_b.n == n_a)
    # 3. the sign changes of the test functions, corrected onto their curves
    tests_a, tests_b = _tests(at_a), _tests(at_b)
    changes = np.any(tests_a * tests_b < 0, axis=1)
    reasons = np.select(
        [~same | ~at_a.converged | (at_a.n != n_a), ~at_b.converged | (at_b.n != n_a),
         ~changes & at_b.stable, ~changes],
        ["orbit not found", "orbit ends", "coexisting attractors", "unseen instability"],
        "seed not corrected").astype(object)
    seeds, preds, normals, owner = [], [], [], []
    for p in np.nonzero(ok)[0]:
        for column in np.nonzero(tests_a[p] * tests_b[p] < 0)[0]:
            w = tests_a[p, column] / (tests_a[p, column] - tests_b[p, column])
            y_a = np.r_[at_a.strobe[p, 0], lam_a[p]]
            y_b = np.r_[at_b.strobe[p, 0], lam_b[p]]
            preds.append((1 - w) * y_a + w * y_b)
            normals.append([0, 0, 0, 1.0] if pairs.along_row[p] else [0, 0, 1.0, 0])
            kind = CURVE_KINDS[min(column, 2)]
            line = LINES[column - 2] if column >= 2 else ""
            cells = (str(codes[pairs.ia[p], pairs.ja[p]]), str(codes[pairs.ib[p], pairs.jb[p]]))
            seeds.append(CurveSeed(kind, line, int(n_a[p]), preds[-1], *cells, *cells))
            owner.append(p)
    if not seeds:
        return [], reasons
    corrected = _corrected_seeds(plane, seeds, np.array(preds), np.array(normals))
    kept = [(seed, p) for p, seed in zip(owner, corrected) if seed is not None]
    reasons[[p for _, p in kept]] = ""
    if not kept:
        return [], reasons
    toward = np.array([lam_b[p] - lam_a[p] for _, p in kept])
    return orbit_sides(plane, params, [seed for seed, _ in kept], toward), reasons


#: How far off its curve (a share of the plane's spans) a seed's side orbits are solved.
SIDE_STEP = 1e-4


def orbit_sides(plane: Plane, params: ModelParams, seeds: list, toward: np.ndarray) -> list:
    """The seeds with the codes of the orbits on either side of their curves: solved
    SIDE_STEP off the curve, away from and toward each seed's second cell (``toward``:
    (S, 2) the step from its first cell's parameters to the second's), from the seed's
    orbit: before, the curve's orbit; after, the same orbit continued, but past a
    period-doubling the doubled orbit (shot from the continued orbit pushed along the
    eigenvector of μ = −1), where found. Where an orbit is not found, the cell's code
    stays in its place."""
    count = len(seeds)
    y = np.array([s.y for s in seeds])
    n = np.array([s.n for s in seeds], np.int64)
    d = toward / plane.scale[2:]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    off = np.concatenate([y, y])
    off[:count, 2:] -= SIDE_STEP * d * plane.scale[2:]
    off[count:, 2:] += SIDE_STEP * d * plane.scale[2:]
    found = solve_orbits(plane.rows(off), np.r_[n, n], params, plane.numerics,
                         tables=plane.tables, max_iterations=CELL_ITERATIONS)
    ok = found.converged & (found.n == np.r_[n, n])
    codes = np.where(ok, found.code, "").astype(object)
    before, after = codes[:count], codes[count:].copy()
    doubling = [i for i, s in enumerate(seeds) if s.kind == "period-doubling"
                and ok[count + i] and 2 * s.n <= plane.numerics.n_max]
    if doubling:
        which = [i for i in doubling for _ in SWITCH_AMPLITUDES for _ in (1, -1)]
        starts = [found.strobe[count + i, 0] + sign * amp * doubling_direction(
            found.monodromy[count + i]) for i in doubling for amp in SWITCH_AMPLITUDES
            for sign in (1, -1)]
        twice = solve_orbits(plane.rows(np.column_stack([starts, off[count + np.array(which), 2:]])),
                             2 * n[which], params, plane.numerics, tables=plane.tables,
                             max_iterations=CELL_ITERATIONS)
        done = set()
        for j, i in enumerate(which):  # the smallest push that reaches the doubled orbit
            if i not in done and twice.converged[j] and twice.n[j] == 2 * n[i]:
                after[i] = twice.code[j]
                done.add(i)
    return [replace(s, code_before=str(before[i] or s.cell_before),
                    code_after=str(after[i] or s.cell_after)) for i, s in enumerate(seeds)]


def _tests(orbits) -> np.ndarray:
    """(P, 6) the test functions of solved orbits: det(M + I), det(M − I), g_L of the four
    lines (NaN where not converged)."""
    eye = np.eye(2)
    mono = orbits.monodromy
    with np.errstate(invalid="ignore"):  # NaN where the orbit was not found
        return np.column_stack([np.linalg.det(mono + eye), np.linalg.det(mono - eye),
                                orbits.grazing])


def _corrected_seeds(plane: Plane, seeds: list, y_pred: np.ndarray,
                     normal: np.ndarray) -> list:
    """The seeds corrected onto their curves with the pair's fixed parameter held (None
    for those that do not converge within the plane)."""
    n = np.array([s.n for s in seeds], np.int64)
    kinds = np.array([CURVE_KINDS.index(s.kind) for s in seeds], np.int64)
    lines = np.array([LINES.index(s.line) if s.line else 0 for s in seeds], np.int64)
    got = correct(plane, y_pred, normal, n, kinds, lines)
    inside = plane.inside(got.y)
    return [replace(seed, y=got.y[k].copy()) if got.converged[k] and inside[k] else None
            for k, seed in enumerate(seeds)]


def distance_to_curve(plane: Plane, points: np.ndarray, curve: Curve) -> np.ndarray:
    """(S,) distance of parameter points (S, 2) to the curve's polyline, in the plane
    scaled to the unit square."""
    scale = plane.scale[2:]
    p = points / scale
    c = curve.y[:, 2:] / scale
    if c.shape[0] == 1:
        return np.linalg.norm(p - c[0], axis=1)
    a, b = c[:-1], c[1:]
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    w = np.clip(np.einsum("sij,ij->si", p[:, None, :] - a[None], ab) / length2, 0.0, 1.0)
    nearest = a[None] + w[..., None] * ab[None]
    return np.min(np.linalg.norm(p[:, None, :] - nearest, axis=2), axis=1)


class CurvePool:
    """Curves traced from seeds that arrive over time, each curve once.

    Up to ``width`` seeds walk at once (:class:`~.curves.CurveTracer`: one launch per
    Newton iteration for all their walks); a seed waits while the pool is full, and
    starts when walks end and free at least a quarter of it. A seed that lies on a curve
    of its kind, line and period, traced or being traced, is merged into it: when it is
    added, when it would start, and while it walks (on a curve started before it). Curves
    are numbered in the order they are finished."""

    def __init__(self, plane: Plane, *, curves: list | None = None,
                 max_curves: int = MAX_CURVES, width: int = POOL_WIDTH):
        self.plane, self.max_curves, self.width = plane, max_curves, width
        self.tracer = CurveTracer(plane)
        self.curves = list(curves or [])
        self.waiting: list = []

    @property
    def busy(self) -> bool:
        return bool(self.waiting) or self.tracer.walking.size > 0

    @property
    def room(self) -> int:
        """Seeds that could start now."""
        return min(self.width - self.tracer.walking.size,
                   self.max_curves - len(self.curves) - self.tracer.walking.size)

    def partial(self) -> list:
        """The curves being traced, as Curve-like (kind, line, n, y) of their points so
        far."""
        return [_Partial(self.tracer.seeds[k], self.tracer.polyline(int(k)))
                for k in self.tracer.walking]

    def add(self, seeds: list) -> None:
        """Seeds to trace, less those on a curve traced or being traced."""
        known = self.curves + self.partial()
        self.waiting += [s for s in seeds if not _on_any(self.plane, s, known)]

    def advance(self) -> None:
        """Start waiting seeds where there is room, take one step of every walk, and
        collect the curves whose walks have ended."""
        if self.waiting and self.room >= max(1, min(self.width // 4, len(self.waiting))):
            known = self.curves + self.partial()
            self.waiting = [s for s in self.waiting if not _on_any(self.plane, s, known)]
            picked = _spread(self.waiting, self.room)
            chosen = {id(s) for s in picked}
            self.waiting = [s for s in self.waiting if id(s) not in chosen]
            self.tracer.start(picked)
        self.tracer.step()
        self._merge_walking()
        for k in self.tracer.finished():
            curve = self.tracer.take(int(k))
            if curve.y.shape[0] > 1 and not any(_same_curve(self.plane, curve, other)
                                                for other in self.curves):
                curve.id = len(self.curves)
                self.curves.append(curve)

    def _merge_walking(self) -> None:
        """Stop a walking seed whose seed point lies on a curve of its kind, line and
        period started before it."""
        groups: dict = {}
        for k in self.tracer.walking:  # in the order they were started
            seed = self.tracer.seeds[k]
            groups.setdefault((seed.kind, seed.line, seed.n), []).append(int(k))
        for group in groups.values():
            if len(group) < 2:
                continue
            partial = [_Partial(self.tracer.seeds[k], self.tracer.polyline(k)) for k in group]
            for i, later in enumerate(group[1:], start=1):
                point = self.tracer.seeds[later].y[None, 2:]
                if any(distance_to_curve(self.plane, point, earlier)[0] <= SAME_CURVE
                       for earlier in partial[:i]):
                    self.tracer.drop(later)


class _Partial:
    """A curve being traced, as far as merging needs it: its kind, line, period and
    points so far."""

    __slots__ = ("kind", "line", "n", "y")

    def __init__(self, seed: CurveSeed, y: np.ndarray):
        self.kind, self.line, self.n, self.y = seed.kind, seed.line, seed.n, y


def trace_from_seeds(plane: Plane, seeds: list, *, curves: list | None = None,
                     max_curves: int = MAX_CURVES) -> list:
    """Trace each curve once from the seeds (those on one of ``curves`` merged into it);
    returns every curve, the given ones first."""
    pool = CurvePool(plane, curves=curves, max_curves=max_curves)
    pool.add(seeds)
    while pool.busy and len(pool.curves) < max_curves:
        pool.advance()
    return pool.curves


def _spread(seeds: list, count: int) -> list:
    """``count`` of the seeds spread over their list (every k-th one: distinct kinds and
    places first)."""
    if len(seeds) <= count:
        return list(seeds)
    picks = np.linspace(0, len(seeds) - 1, count).round().astype(int)
    return [seeds[i] for i in np.unique(picks)]


def _same_kind(seed_or_curve, curve: Curve) -> bool:
    return (seed_or_curve.kind, seed_or_curve.line, seed_or_curve.n) == (
        curve.kind, curve.line, curve.n)


def _on_any(plane: Plane, seed: CurveSeed, curves: list) -> bool:
    return any(_same_kind(seed, c) and distance_to_curve(plane, seed.y[None, 2:], c)[0]
               <= SAME_CURVE for c in curves)


def _same_curve(plane: Plane, curve: Curve, other: Curve) -> bool:
    """Whether two traced curves are one: of one kind, and each point of the shorter on
    the longer."""
    if not _same_kind(curve, other):
        return False
    short, long_ = (curve, other) if curve.y.shape[0] <= other.y.shape[0] else (other, curve)
    return bool(np.all(distance_to_curve(plane, short.y[:, 2:], long_) <= SAME_CURVE))


#: A curve's end (other than at the border or where it closes) meets another curve where
#: it lies within this distance of it, in the plane scaled to the unit square.
MEETS = 1e-2


def meetings(plane: Plane, curves: list) -> dict:
    """Where curves cross or end on one another: arrays ``curve_a``, ``curve_b`` (ids),
    ``kind`` (``crossing``, or ``end``: curve_a ends on curve_b), ``x_value``,
    ``y_value`` (the point, in the plane's parameters)."""
    scale = plane.scale[2:]
    found = {"curve_a": [], "curve_b": [], "kind": [], "x_value": [], "y_value": []}

    def add(a, b, kind, point):
        for key, value in zip(found, (a, b, kind, point[0], point[1])):
            found[key].append(value)

    polylines = [c.y[:, 2:] / scale for c in curves]
    boxes = np.array([[p.min(0), p.max(0)] for p in polylines]) if curves else np.empty((0, 2, 2))
    for i, a in enumerate(polylines):
        for j in range(i + 1, len(curves)):
            if np.any(boxes[i, 1] < boxes[j, 0]) or np.any(boxes[j, 1] < boxes[i, 0]):
                continue
            for point in _crossings(a, polylines[j]):
                add(curves[i].id, curves[j].id, "crossing", point * scale)
    for i, curve in enumerate(curves):
        for end, reason in zip((curve.y[0, 2:], curve.y[-1, 2:]), curve.ends):
            if reason in ("border", "closed"):
                continue
            scaled = end / scale  # the other curves whose box comes within MEETS of it
            inside = (np.all(scaled >= boxes[:, 0] - MEETS, axis=1)
                      & np.all(scaled <= boxes[:, 1] + MEETS, axis=1))
            inside[i] = False
            near = np.nonzero(inside)[0]
            if near.size == 0:
                continue
            gaps = [distance_to_curve(plane, end[None], curves[j])[0] for j in near]
            k = int(np.argmin(gaps))
            if gaps[k] <= MEETS:
                add(curve.id, curves[near[k]].id, "end", end)
    out = {key: np.array(values, dtype=object if key == "kind" else None)
           for key, values in found.items()}
    return _without_crossings_at_ends(out, scale)


def _without_crossings_at_ends(found: dict, scale: np.ndarray) -> dict:
    """The meetings less the crossings of two curves where one of them ends on the other
    (listed once, as the end)."""
    point = np.column_stack([found["x_value"], found["y_value"]]).reshape(-1, 2) / scale
    pair = [frozenset((a, b)) for a, b in zip(found["curve_a"], found["curve_b"])]
    keep = np.ones(len(pair), bool)
    for i in np.nonzero(found["kind"] == "end")[0]:
        near = np.linalg.norm(point - point[i], axis=1) <= MEETS
        same = np.array([p == pair[i] for p in pair])
        keep &= ~(near & same & (found["kind"] == "crossing"))
    return {key: values[keep] for key, values in found.items()}


def _crossings(a: np.ndarray, b: np.ndarray) -> list:
    """The points where polyline a (K, 2) crosses polyline b (L, 2)."""
    p, r = a[:-1, None], (a[1:] - a[:-1])[:, None]
    q, s = b[None, :-1], (b[1:] - b[:-1])[None]
    denom = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((q - p)[..., 0] * s[..., 1] - (q - p)[..., 1] * s[..., 0]) / denom
        u = ((q - p)[..., 0] * r[..., 1] - (q - p)[..., 1] * r[..., 0]) / denom
    hit = (denom != 0) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)
    ia, ib = np.nonzero(hit)
    return [a[k] + t[k, m] * (a[k + 1] - a[k]) for k, m in zip(ia, ib)]


@dataclass
class MapCurves:
    """The curves of a map and how they were found.

    Attributes:
        plane: the map's plane; curves: the traced curves, each once; seeds: every seed.
        pairs: the map's pairs of neighbouring cells that differ (with a periodic one);
        crossed: (P,) whether a traced curve passes between the two cells of each pair.
        reasons: (P,) why no curve does (a key of BOUNDARY_REASONS; '' where one does).
        meetings: where curves cross or end on one another (:func:`meetings`).
        refinement: how the curves' polylines were refined (analysis.curves.Refinement).
    """

    plane: Plane
    curves: list
    seeds: list
    pairs: Pairs
    crossed: np.ndarray
    reasons: np.ndarray
    meetings: dict
    refinement: Refinement | None = None

    def reason_counts(self) -> dict:
        """How many boundaries have no curve, by reason (most frequent first)."""
        from taichi_gear.files.curve_table import counted

        return counted(self.reasons[~self.crossed])


def _subset(pairs: Pairs, rows: np.ndarray) -> Pairs:
    return Pairs(*(getattr(pairs, f)[rows] for f in ("ia", "ja", "ib", "jb", "along_row")))


def map_plane(result, params: ModelParams, numerics: Numerics) -> Plane:
    """The period map over the plane of a behaviour map (a MapResult): its axes and box,
    the third of ω, F, ε at the map's value."""
    x, y = result.x, result.y
    third = ({"omega", "F", "eps"} - {x.name, y.name}).pop()
    return Plane((x.name, y.name), ((x.start, x.stop), (y.start, y.stop)),
                 {third: getattr(params, third)}, params, numerics)


def map_curves(result, params: ModelParams, numerics: Numerics, *, progress=None,
               max_curves: int = MAX_CURVES) -> MapCurves:
    """The bifurcation curves of a behaviour map. Seeds come from spread samples of the
    pairs of differing cells that no curve, traced or being traced, passes between yet
    (at most PAIRS_PER_ROUND at a time), taken whenever the pool of curves being traced
    has room; their curves are traced each once (CurvePool), until every pair is crossed
    or has been seeded."""
    plane = map_plane(result, params, numerics)
    pairs = differing_pairs(result.codes(), result.n)
    ends = _pair_ends(result, pairs)
    pending = np.ones(pairs.ia.size, bool)
    reasons = np.full(pairs.ia.size, "not examined", dtype=object)
    pool = CurvePool(plane, max_curves=max_curves)
    seeds, checked, ticks = [], 0, 0
    while len(pool.curves) < max_curves:
        if pending.any() and not pool.waiting and (pool.room >= pool.width // 2
                                                   or not pool.busy):
            pending &= ~crosses_any(plane, ends, pool.curves[checked:])
            checked = len(pool.curves)
            left = np.nonzero(pending)[0]
            left = left[~crosses_any(plane, ends[left], pool.partial())]
            if left.size:  # else: every pair left lies across a curve being traced
                rows = left[np.unique(np.linspace(0, left.size - 1, min(
                    PAIRS_PER_ROUND, left.size)).round().astype(int))]
                pending[rows] = False
                found, reasons[rows] = map_seeds(result, params, numerics, plane,
                                                 _subset(pairs, rows))
                seeds += found
                pool.add(found)
                continue
        if not pool.busy:
            break
        pool.advance()
        ticks += 1
        if progress and ticks % PROGRESS_TICKS == 0:
            progress(_settled(plane, ends, pending, pool), pairs.ia.size)
    crossed = crosses_any(plane, ends, pool.curves)
    reasons[reasons == ""] = "curve ends short"
    reasons[crossed] = ""
    met = meetings(plane, pool.curves)
    # the polylines refined last: which boundaries a curve crosses and where curves meet
    # are read on the walks' points (their cost grows with the points)
    refined = refine_polylines(plane, pool.curves)
    if progress:
        progress(pairs.ia.size, pairs.ia.size)
    return MapCurves(plane, pool.curves, seeds, pairs, crossed, reasons, met, refined)


#: Steps of the curve pool between two progress reports.
PROGRESS_TICKS = 25


def _settled(plane: Plane, ends: np.ndarray, pending: np.ndarray, pool: CurvePool) -> int:
    """Pairs whose outcome is known: examined, or crossed by a finished curve, and not
    crossed by a curve still being traced (what they wait for)."""
    done = np.nonzero(~pending)[0]
    return int(done.size - crosses_any(plane, ends[done], pool.partial()).sum())


def _pair_ends(result, pairs: Pairs) -> np.ndarray:
    """(P, 2, 2) the parameters of the two cells of each pair."""
    xv, yv = result.x.values, result.y.values
    return np.stack([np.column_stack([xv[pairs.ja], yv[pairs.ia]]),
                     np.column_stack([xv[pairs.jb], yv[pairs.ib]])], axis=1)


def crosses_any(plane: Plane, ends: np.ndarray, curves: list) -> np.ndarray:
    """(P,) whether some curve's polyline crosses the segment between each pair's cells."""
    out = np.zeros(ends.shape[0], bool)
    scale = plane.scale[2:]
    a, b = ends[:, 0] / scale, ends[:, 1] / scale
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    for curve in curves:
        c = curve.y[:, 2:] / scale
        near = np.nonzero(np.all((hi >= c.min(axis=0)) & (lo <= c.max(axis=0)), axis=1)
                          & ~out)[0]  # the pairs in the curve's box, not crossed yet
        if near.size == 0:
            continue
        p, q = c[:-1], c[1:]
        for first in range(0, p.shape[0], 256):
            out[near] |= _segments_cross(a[near], b[near], p[first:first + 256],
                                         q[first:first + 256])
    return out


def _segments_cross(a, b, p, q) -> np.ndarray:
    """(P,) whether segment a–b (P, 2) crosses or touches any of the segments p–q (S, 2);
    segments on one line touch only where they overlap (a pair along the plane's border
    and a curve ending on it elsewhere do not)."""
    def side(o, u, v):  # sign of the cross product (u − o) × (v − o)
        return np.sign((u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1])
                       - (u[..., 1] - o[..., 1]) * (v[..., 0] - o[..., 0]))
    A, B = a[:, None], b[:, None]
    P, Q = p[None], q[None]
    s_p, s_q = side(A, B, P), side(A, B, Q)
    touch = (s_p * s_q <= 0) & (side(P, Q, A) * side(P, Q, B) <= 0)
    on_line = (s_p == 0) & (s_q == 0)
    overlap = np.all((np.maximum(A, B) >= np.minimum(P, Q))
                     & (np.minimum(A, B) <= np.maximum(P, Q)), axis=-1)
    return np.any(touch & (~on_line | overlap), axis=1)
