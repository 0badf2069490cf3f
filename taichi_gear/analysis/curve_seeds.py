"""Bifurcation curves of a behaviour map: their seeds where neighbouring cells differ, and
each curve traced once (MODEL.md §10; the continuation is :mod:`.curves`).

Seeds. For each pair of neighbouring cells, along rows and along columns, whose codes
differ and one of which is periodic (if both are, the one of smaller period):

1. its parameter point is simulated as the map ran it (the map's numerics, each cell at
   its own steps per period), and kept where it reaches the cell's code (the same
   attractor);
2. its orbit is solved by Newton shooting from there, and solved again at the
   neighbour's parameters from it;
3. a test function (period-doubling, fold, the grazing of each line) that changes sign
   between the two is a seed, predicted by linear interpolation and corrected onto its
   curve on the extended system with the row's (or column's) parameter held.

Every step runs for all pairs at once. Merging: curves are traced from batches of seeds,
and a seed that lies on a curve of its kind already traced (within SAME_CURVE in the
scaled plane) is merged into it, so each curve is traced once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taichi_gear.params import ModelParams, Numerics

from .curves import CURVE_KINDS, LINES, Curve, CurveSeed, Plane, correct, trace_curves
from .orbits import solve_orbits
from .runner import run_classified

#: A seed lies on a traced curve where its parameters are within this distance of the
#: curve's polyline, in the plane scaled to the unit square.
SAME_CURVE = 2e-3
#: Curves traced together per batch (of one period), and curves per map at most.
BATCH, MAX_CURVES = 32, 256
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
              pairs: Pairs | None = None) -> list:
    """The seeds of the bifurcation curves of a map (a MapResult) from its pairs of
    differing cells (default: all of them), all pairs at once."""
    codes, n_cells = result.codes(), result.n
    pairs = differing_pairs(codes, n_cells) if pairs is None else pairs
    if pairs.ia.size == 0:
        return []
    xv, yv = result.x.values, result.y.values
    lam_a = np.column_stack([xv[pairs.ja], yv[pairs.ia]])
    lam_b = np.column_stack([xv[pairs.jb], yv[pairs.ib]])
    n_a = np.maximum(n_cells[pairs.ia, pairs.ja], 1).astype(np.int64)
    # 1. the cell A simulated as the map ran it: the same attractor?
    start = np.column_stack([np.full((lam_a.shape[0], 2), [numerics.x0, numerics.v0]),
                             lam_a])
    ran = run_classified(plane.rows(start), params, numerics, max_hits=0)  # its own S
    same = ran.classification.code == codes[pairs.ia, pairs.ja]
    # 2. its orbit, there and at the neighbour's parameters
    at_a = solve_orbits(plane.rows(np.column_stack([ran.raw.final_state, lam_a])), n_a,
                        params, plane.numerics, tables=plane.tables)
    ok = same & at_a.converged & (at_a.n == n_a)
    at_b = solve_orbits(plane.rows(np.column_stack([at_a.strobe[:, 0], lam_b])), n_a,
                        params, plane.numerics, tables=plane.tables)
    ok &= at_b.converged & (at_b.n == n_a)
    # 3. the sign changes of the test functions, corrected onto their curves
    tests_a, tests_b = _tests(at_a), _tests(at_b)
    seeds, preds, normals = [], [], []
    for p in np.nonzero(ok)[0]:
        for column in np.nonzero(tests_a[p] * tests_b[p] < 0)[0]:
            w = tests_a[p, column] / (tests_a[p, column] - tests_b[p, column])
            y_a = np.r_[at_a.strobe[p, 0], lam_a[p]]
            y_b = np.r_[at_b.strobe[p, 0], lam_b[p]]
            preds.append((1 - w) * y_a + w * y_b)
            normals.append([0, 0, 0, 1.0] if pairs.along_row[p] else [0, 0, 1.0, 0])
            kind = CURVE_KINDS[min(column, 2)]
            line = LINES[column - 2] if column >= 2 else ""
            seeds.append(CurveSeed(kind, line, int(n_a[p]), preds[-1],
                                   str(codes[pairs.ia[p], pairs.ja[p]]),
                                   str(codes[pairs.ib[p], pairs.jb[p]])))
    if not seeds:
        return []
    return _corrected_seeds(plane, seeds, np.array(preds), np.array(normals))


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
    """The seeds corrected onto their curves with the pair's fixed parameter held; those
    that converge within the pair's segment."""
    n = np.array([s.n for s in seeds], np.int64)
    kinds = np.array([CURVE_KINDS.index(s.kind) for s in seeds], np.int64)
    lines = np.array([LINES.index(s.line) if s.line else 0 for s in seeds], np.int64)
    got = correct(plane, y_pred, normal, n, kinds, lines)
    out = []
    for k, seed in enumerate(seeds):
        if got.converged[k] and plane.inside(got.y[k:k + 1])[0]:
            out.append(CurveSeed(seed.kind, seed.line, seed.n, got.y[k].copy(),
                                 seed.code_before, seed.code_after))
    return out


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


def trace_from_seeds(plane: Plane, seeds: list, *, curves: list | None = None,
                     max_curves: int = MAX_CURVES) -> list:
    """Trace each curve once: batches of seeds not yet on a traced curve of their kind,
    line and period (those given in ``curves`` included); the seeds a new curve passes
    through are merged into it. Returns every curve, the given ones first."""
    curves = list(curves or [])
    left = [s for s in seeds if not _on_any(plane, s, curves)]
    while left and len(curves) < max_curves:
        batch = _spread(left, min(BATCH, max_curves - len(curves)))
        traced = [c for c in trace_curves(plane, batch) if c.y.shape[0] > 1]
        for curve in traced:
            if not any(_same_curve(plane, curve, other) for other in curves):
                curve.id = len(curves)
                curves.append(curve)
        batch_ids = {id(s) for s in batch}
        left = [s for s in left if id(s) not in batch_ids and not _on_any(plane, s, curves)]
    return curves


def _spread(seeds: list, count: int) -> list:
    """``count`` seeds of one period (the most common among those left: one launch per
    corrector iteration serves them all), spread over their list (every k-th one: distinct
    kinds and places first)."""
    periods, counts = np.unique([s.n for s in seeds], return_counts=True)
    same = [s for s in seeds if s.n == periods[np.argmax(counts)]]
    if len(same) <= count:
        return same
    picks = np.linspace(0, len(same) - 1, count).round().astype(int)
    return [same[i] for i in np.unique(picks)]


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
            others = [c for c in curves if c is not curve]
            if not others:
                continue
            gaps = [distance_to_curve(plane, end[None], c)[0] for c in others]
            k = int(np.argmin(gaps))
            if gaps[k] <= MEETS:
                add(curve.id, others[k].id, "end", end)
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
        crossed: (P,) whether a traced curve passes between the two cells of each pair
            (the others are boundaries no curve explains: a chaos boundary, a jump between
            coexisting attractors, or a curve not found).
        meetings: where curves cross or end on one another (:func:`meetings`).
    """

    plane: Plane
    curves: list
    seeds: list
    pairs: Pairs
    crossed: np.ndarray
    meetings: dict


def _subset(pairs: Pairs, rows: np.ndarray) -> Pairs:
    return Pairs(*(getattr(pairs, f)[rows] for f in ("ia", "ja", "ib", "jb", "along_row")))


def map_curves(result, params: ModelParams, numerics: Numerics, *, progress=None,
               max_curves: int = MAX_CURVES) -> MapCurves:
    """The bifurcation curves of a behaviour map, in rounds: seeds from a spread sample of
    the pairs that no traced curve passes between yet (at most PAIRS_PER_ROUND), their
    curves traced (each once), until every pair is crossed or has been seeded."""
    x, y = result.x, result.y
    third = ({"omega", "F", "eps"} - {x.name, y.name}).pop()
    plane = Plane((x.name, y.name), ((x.start, x.stop), (y.start, y.stop)),
                  {third: getattr(params, third)}, params, numerics)
    pairs = differing_pairs(result.codes(), result.n)
    ends = _pair_ends(result, pairs)
    pending = np.ones(pairs.ia.size, bool)
    crossed = np.zeros(pairs.ia.size, bool)
    curves, seeds = [], []
    while pending.any() and len(curves) < max_curves:
        left = np.nonzero(pending)[0]
        rows = left[np.unique(np.linspace(0, left.size - 1,
                                          min(PAIRS_PER_ROUND, left.size)).round().astype(int))]
        pending[rows] = False
        found = map_seeds(result, params, numerics, plane, _subset(pairs, rows))
        seeds += found
        known = len(curves)
        curves = trace_from_seeds(plane, found, curves=curves, max_curves=max_curves)
        crossed |= crosses_any(plane, ends, curves[known:])  # the new curves only
        pending &= ~crossed
        if progress:
            progress(int((~pending).sum()), pairs.ia.size)
    return MapCurves(plane, curves, seeds, pairs, crossed, meetings(plane, curves))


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
    for curve in curves:
        c = curve.y[:, 2:] / scale
        p, q = c[:-1], c[1:]
        for lo in range(0, p.shape[0], 256):
            out |= _segments_cross(a, b, p[lo:lo + 256], q[lo:lo + 256])
    return out


def _segments_cross(a, b, p, q) -> np.ndarray:
    """(P,) whether segment a–b (P, 2) crosses any of the segments p–q (S, 2)."""
    def side(o, u, v):  # sign of the cross product (u − o) × (v − o)
        return np.sign((u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1])
                       - (u[..., 1] - o[..., 1]) * (v[..., 0] - o[..., 0]))
    A, B = a[:, None], b[:, None]
    P, Q = p[None], q[None]
    return np.any((side(A, B, P) * side(A, B, Q) <= 0) & (side(P, Q, A) * side(P, Q, B) <= 0),
                  axis=1)
