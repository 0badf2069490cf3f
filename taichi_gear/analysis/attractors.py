"""What "the same attractor" means, decided in one place (MODEL.md §10: attractor
identity), for the three questions the tool asks:

* **the outcomes of one point** (a map's initial conditions, ``--ics``; the explorer's
  attractors of a point; the sweep's follower deciding whether a neighbour's end state
  seeds anything new): :func:`same_attractor` — the same code, and for a periodic one
  the end state on the other's orbit (:func:`on_orbit`); :func:`distinct_attractors`
  groups a point's outcomes by it;
* **the cells of a basin** (analysis.basins.identify_attractors): a cell's end state on
  a confirmed orbit (:func:`on_set`), two orbits one (:func:`same_orbit`), two aperiodic
  attractors one where their strobe boxes overlap (:func:`box_overlap` ≥ SAME_BOX);
* **an attractor from one parameter value to the next** (jobs.basin_sweep.match_attractors):
  its orbit continued onto one of the next value's (:func:`same_orbit`), else the
  nearest (:func:`hausdorff`) or the most overlapping box.

All at the one tolerance ATTRACTOR_TOL · period_tol (a basin's slowly contracting
orbits widen it, analysis.basins).
"""

from __future__ import annotations

import numpy as np

from taichi_gear.conventions import KIND_PERIODIC

#: Two end states lie on the same periodic attractor when one is a strobe point of the
#: other's orbit within this many times period_tol (the strobe points of a periodic point
#: repeat within period_tol; the margin covers the difference of two runs' transients).
ATTRACTOR_TOL = 10
#: Two aperiodic attractors of one kind are one when the intersection of their strobe
#: boxes covers at least this share of the smaller box.
SAME_BOX = 0.5


def same_attractor(code_a: str, code_b: str, periodic: bool, end: np.ndarray,
                   orbit: np.ndarray | None, tol: float) -> bool:
    """Whether an outcome (its code ``code_a`` and end state ``end``) reached the same
    attractor as another (``code_b``, the strobe points ``orbit`` of its periodic orbit):
    the same code and, for a periodic outcome, its end state on that orbit."""
    return code_a == code_b and (not periodic or on_orbit(end, orbit, tol))


def on_orbit(state: np.ndarray, orbit: np.ndarray | None, tol: float) -> bool:
    """Whether ``state`` (x, v) is one of the strobe points of a periodic ``orbit``
    (n, 2) within ``tol`` in x and in v: the test of 'the same periodic attractor'."""
    if orbit is None:
        return False
    return bool(np.any(np.all(np.abs(orbit - state) <= tol, axis=1)))


def on_set(points: np.ndarray, orbit: np.ndarray, tol: float) -> np.ndarray:
    """Which of ``points`` (P, 2) are within tol (in x and v) of a point of ``orbit``."""
    orbit = orbit[np.all(np.isfinite(orbit), axis=1)]
    if orbit.size == 0 or points.size == 0:
        return np.zeros(points.shape[0], dtype=bool)
    return np.any(np.all(np.abs(points[:, None, :] - orbit[None, :, :]) <= tol, axis=2), axis=1)


def same_orbit(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """Two strobe-point sets (N, 2), NaN-padded, are one orbit: the same number of points,
    each of one within tol of a point of the other (in any cyclic order)."""
    a = a[np.all(np.isfinite(a), axis=1)]
    b = b[np.all(np.isfinite(b), axis=1)]
    return a.shape == b.shape and bool(on_set(a, b, tol).all() and on_set(b, a, tol).all())


def box_overlap(a: np.ndarray, b: np.ndarray) -> float:
    """The share of the smaller of two boxes (x_min, x_max, v_min, v_max) that their
    intersection covers (0: disjoint; sides shorter than 1e-12 count as 1e-12)."""
    if not np.all(np.isfinite(np.concatenate([a, b]))):
        return 0.0
    lo = np.maximum(a[[0, 2]], b[[0, 2]])
    hi = np.minimum(a[[1, 3]], b[[1, 3]])
    if np.any(hi < lo):
        return 0.0
    area = lambda box: float(np.prod(np.maximum(box[[1, 3]] - box[[0, 2]], 1e-12)))
    return float(np.prod(np.maximum(hi - lo, 1e-12))) / min(area(a), area(b))


def hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """The Hausdorff distance (max norm) of two NaN-padded point sets (N, 2)."""
    a = a[np.all(np.isfinite(a), axis=1)]
    b = b[np.all(np.isfinite(b), axis=1)]
    if a.size == 0 or b.size == 0:
        return np.inf
    d = np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def distinct_attractors(kind, code, strobe, n, tol):
    """Group the K outcomes of one point into attractors (:func:`same_attractor`).

    Periodic outcomes are one attractor when they have the same code and the first one's
    end strobe point lies on the other's orbit (within tol); aperiodic outcomes with the
    same code are taken as one attractor. Returns labels (K,) 0, 1, ... in order of size.
    """
    k = len(code)
    labels = np.full(k, -1)
    reps: list[int] = []
    for i in range(k):
        for lab, r in enumerate(reps):
            if same_attractor(code[i], code[r], kind[i] == KIND_PERIODIC, strobe[i, -1],
                              strobe[r, -n[r]:], tol):
                labels[i] = lab
                break
        if labels[i] < 0:
            labels[i] = len(reps)
            reps.append(i)
    sizes = np.bincount(labels)
    rank = np.argsort(-sizes, kind="stable")
    relabel = np.empty_like(rank)
    relabel[rank] = np.arange(rank.size)
    return relabel[labels]
