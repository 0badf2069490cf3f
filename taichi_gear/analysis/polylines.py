"""A curve's stored polyline, made to keep the accuracy of its points (MODEL.md §10).

The walk of :class:`~taichi_gear.analysis.curves.CurveTracer` places points for the
corrector's sake, up to 0.05 apart in the plane's scaled units, where a straight segment
between two exact points may lie far from a bending curve. :func:`refine_polylines`
inserts points until linear interpolation between neighbours stays within
:data:`POLYLINE_TOL` of the curve, and records for each segment whether it was checked
(``Curve.checked``): a segment across a corner of its curve, where its orbit grazes and
the period map is not smooth, cannot be, and is left as it is and said so.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .classify import sorted_eigenvalues
from .curves import (
    CURVE_KINDS,
    LINES,
    MAX_CURVE_POINTS,
    STEP_TOL,
    Curve,
    CurveTracer,
    Plane,
    _code,
    _seen,
    correct,
)

#: How far (in the plane's scaled units) a stored polyline may lie from its curve, at the
#: midpoint of a segment: linear interpolation between neighbours stays this close.
POLYLINE_TOL = 1e-6
#: Rounds of midpoint checks at most (each halves the segments still too far), and the
#: points of one refined curve at most.
REFINE_ROUNDS, MAX_REFINED_POINTS = 32, 20000
#: A segment at most this many times the tolerance long is not split (its midpoint's
#: distance from it is its curve's corner, or the error of its points).
SHORTEST_SEGMENT = 8


def trace_curves(plane: Plane, seeds: list, *, max_points: int = MAX_CURVE_POINTS) -> list:
    """Trace the curve through each seed, both ways from it, all curves together, their
    polylines refined to POLYLINE_TOL (:func:`refine_polylines`); returns one Curve per
    seed whose first correction converged (in the seeds' order)."""
    tracer = CurveTracer(plane, max_points)
    number = tracer.start(seeds)
    while tracer.active.any():
        tracer.step()
    curves = [tracer.take(int(k)) for k in number if k >= 0]
    refine_polylines(plane, curves)
    return curves


@dataclass
class Refinement:
    """What :func:`refine_polylines` did: the curves' points before and after, the largest
    distance of a checked midpoint from its segment once done (over the checked segments,
    in the plane's scaled units), the segments not checked within the tolerance (across a
    corner, left as they are: each curve's ``checked`` says which) and the corrector
    calls."""

    points_before: int
    points_after: int
    largest_gap: float
    unsolved: int
    rounds: int


def refine_polylines(plane: Plane, curves: list, tol: float = POLYLINE_TOL) -> Refinement:
    """Insert points into each curve's polyline until the curve's point over the middle
    of every segment lies within ``tol`` of the segment (in the plane's scaled units):
    each round solves, for every segment not yet checked, the curve's point on the
    hyperplane through the segment's midpoint normal to it (one corrector call for the
    segments of all curves); a segment whose point is farther is split there, and its two
    halves are checked in the next round.

    Where the midpoint cannot be solved, the segment crosses a corner of its curve (its
    orbit grazes there and the period map is not smooth; the hyperplanes near the middle
    miss the curve): the points a quarter of it from each end are tried once, and the
    first found is put in, so that the part across the corner is shorter; that part is
    left as it is and not checked, as is a segment at most SHORTEST_SEGMENT · tol long whose point
    is still farther than ``tol`` (a corner, or its points' own error where the curve is
    ill-conditioned), and as are the segments left when REFINE_ROUNDS or
    MAX_REFINED_POINTS run out. Each curve's ``checked`` then says, per point, whether
    the segment to the next was checked within ``tol``. The points come with their multipliers, codes
    and stability, as the walk's do."""
    before = sum(c.y.shape[0] for c in curves)
    # what to solve: (curve, segment, where along it, whether a failure there may be
    # tried nearer the ends); a segment's point in the middle, a quarter from an end after
    pending = [(c, i, 0.5, True) for c, curve in enumerate(curves)
               for i in range(curve.y.shape[0] - 1)]
    # each segment's distance from its curve when it was last checked (by its curve and
    # its two ends; NaN where its middle was not solved): what its polyline is left with
    found: dict = {}
    rounds = 0
    while rounds < REFINE_ROUNDS and pending:
        rounds += 1
        owner, seg, w, may_retry = (np.array(v) for v in zip(*pending))
        a = np.array([curves[c].y[i] for c, i, _, _ in pending])
        b = np.array([curves[c].y[i + 1] for c, i, _, _ in pending])
        chord = (b - a) / plane.scale
        length = np.linalg.norm(chord, axis=1)
        target = a + w[:, None] * (b - a)
        normal = chord / np.where(length > 0, length, 1.0)[:, None] / plane.scale
        got = correct(plane, target, normal, *_curve_tags(curves, owner), STEP_TOL)
        offset = (got.y - target) / plane.scale
        gap = np.linalg.norm(offset[:, 2:], axis=1)
        solved = got.converged & (np.linalg.norm(offset, axis=1) <= length)
        middle = w == 0.5
        # a segment shorter than SHORTEST_SEGMENT · tol is not split: its point's distance
        # is then the curve's corner, or its points' own error (an ill-conditioned curve)
        short = length <= SHORTEST_SEGMENT * tol
        # a corner's quarter points go in whatever their distance: they cut its segment
        split = solved & (((gap > tol) & ~short) | ~middle)
        failed = ~solved & middle & may_retry
        for j in np.nonzero(~split & ~failed)[0]:  # a segment left as it is (so far)
            found[_segment(owner[j], a[j], b[j])] = gap[j] if solved[j] else np.nan
        retry = [(int(owner[j]), int(seg[j]), q, False) for j in np.nonzero(failed)[0]
                 for q in (0.25, 0.75)]
        pending = _split(plane, curves, (owner, seg, w, may_retry), split, got, retry)
    gaps = []
    for c, curve in enumerate(curves):
        y = curve.y
        g = np.array([found.get(_segment(c, y[i], y[i + 1]), np.nan)
                      for i in range(y.shape[0] - 1)])
        checked = np.append(g <= tol, False)
        curves[c] = dataclasses.replace(curve, checked=checked.astype(np.int8))
        gaps.append(g[checked[:-1]])
    gaps = np.concatenate(gaps) if gaps else np.empty(0)
    return Refinement(before, sum(c.y.shape[0] for c in curves),
                      float(gaps.max(initial=0.0)),
                      sum(int(c.y.shape[0] - 1 - c.checked.sum()) for c in curves), rounds)


def _segment(curve: int, a: np.ndarray, b: np.ndarray) -> tuple:
    """A segment of a polyline, by its curve and its two ends (as inserting points moves
    a segment's index, not its ends)."""
    return int(curve), a.tobytes(), b.tobytes()


def _curve_tags(curves: list, owner: np.ndarray) -> tuple:
    """(n, kinds, lines) of the curves ``owner`` names, per job (correct's arguments)."""
    n = np.array([curves[c].n for c in owner], np.int64)
    kinds = np.array([CURVE_KINDS.index(curves[c].kind) for c in owner], np.int64)
    lines = np.array([LINES.index(curves[c].line) if curves[c].line else 0 for c in owner],
                     np.int64)
    return n, kinds, lines
def _split(plane: Plane, curves: list, jobs: tuple, split, got, retry: list) -> list:
    """Insert the solved points ``split`` of the round's ``jobs`` (curve, segment, share,
    may retry) into their curves (one a segment: a retry of a segment split meanwhile is
    dropped) and give what the next round solves: the new halves' midpoints (the half of
    a corner's segment that holds the corner not to be tried again), and the retries."""
    owner, seg, w, may_retry = jobs
    mu = sorted_eigenvalues(got.record.jacobian)
    pending = []
    for c in np.unique(owner[split]):
        rows = np.nonzero(split & (owner == c))[0]
        rows = rows[np.unique(seg[rows], return_index=True)[1]]  # a segment split once
        curves[c] = _with_points(curves[c], seg[rows], got, rows, mu, plane.numerics.counting)
        if curves[c].y.shape[0] < MAX_REFINED_POINTS:  # each new point's two segments
            at = seg[rows] + 1 + np.arange(rows.size)
            for k, j in enumerate(rows):
                corner = not may_retry[j] or w[j] != 0.5
                pending += [(int(c), int(at[k] - 1), 0.5, not (corner and w[j] > 0.5)),
                            (int(c), int(at[k]), 0.5, not (corner and w[j] < 0.5))]
        moved = set(seg[rows].tolist())  # a retry of this curve moves past its new points
        retry = [(rc, i + (sum(s < i for s in moved) if rc == c else 0), q, r)
                 for rc, i, q, r in retry if rc != c or i not in moved]
    return pending + retry


def _with_points(curve: Curve, after: np.ndarray, got, rows: np.ndarray, mu: np.ndarray,
                 counting: str) -> Curve:
    """``curve`` with the solved points ``rows`` of ``got`` inserted, each after the
    polyline's point ``after`` (ascending); its segments are checked again."""
    at = after + 1
    code = np.array([_code(got.record, j, curve.n, counting) for j in rows], dtype=object)
    return dataclasses.replace(
        curve, y=np.insert(curve.y, at, got.y[rows], axis=0),
        floquet=np.insert(curve.floquet, at, mu[rows], axis=0),
        stable=np.insert(curve.stable, at, [_seen(curve.kind, m) for m in mu[rows]]),
        code=np.insert(curve.code, at, code), checked=None)
