"""Classification of recorded responses into the n-p-q-r-s code (MODEL.md §5).

Host-side NumPy on what the kernel recorded (:class:`taichi_gear.engine.contract.RawRun`):

* n: the smallest period n ≤ n_max for which every strobe point of the recorded window
  repeats n mesh periods later within ``period_tol`` in x and in v. A NaN strobe point
  never repeats (MODEL.md §5.2), so a diverged point cannot read as period 1.
* p, q, r, s: with K = ⌊M/n⌋, the counts over the last K·n recorded periods divided by K:
  crossings of x = Ds, −Ds, Dd, −Dd towards the back side (``sections`` convention), or
  entries into the states those lines stand for (``events`` convention, MODEL.md §5.1).
* an aperiodic response is judged by two independent tests (:func:`aperiodic_kind`): its
  top Lyapunov exponent, against a threshold that allows for the finite-time bias, and the
  0-1 test for chaos on its strobe sequence (:mod:`taichi_gear.analysis.zero_one`). Both say chaos:
  ``chaos``; both say regular: ``quasi-periodic``; they disagree, or a test cannot run:
  ``unresolved``. A diverged point is ``diverged``.

Top Lyapunov exponent (TLE), per unit dimensionless time: for a period-n orbit it is the
Floquet exponent log ρ(M)/(nT), M the product of the kernel's per-period tangent maps over
the last n periods (the monodromy matrix, saltation included), which is exact up to the
integration error; for an aperiodic response it is the finite-time growth rate of one
tangent vector over the recorded window (Benettin), whose error decays like 1/(M·T).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from taichi_gear.conventions import (
    COUNTER_COLUMNS,
    KIND_CHAOS,
    KIND_DIVERGED,
    KIND_NAMES,
    KIND_PERIODIC,
    KIND_QUASI_PERIODIC,
    KIND_UNRESOLVED,
    STATUS_DIVERGED,
    STATUS_IRREGULAR_COUNTS,
)
from taichi_gear.params import Numerics
from taichi_gear.point_fields import ENGINEERING_FIELDS, POINT_FIELDS, point_dataclass

from .engineering import engineering_fields
from .zero_one import K_CHAOS, zero_one_k

#: How many e-foldings of growth over the recorded window a tangent vector of a
#: quasi-periodic orbit may show: its exponent is 0, but its length oscillates as it goes
#: round the invariant curve, so the finite-time TLE of a torus is about ±1/(M·T), not 0.
#: A TLE within max(chaos_threshold, TORUS_GROWTH/(M·T)) of 0 is compatible with a torus.
TORUS_GROWTH = 1.0


def _point(self, i: int) -> dict:
    """Point i's fields as plain values, by name."""
    return {f.name: f.one(getattr(self, f.name)[i]) for f in POINT_FIELDS}


def _arrays(self) -> dict:
    """Every field's array, by name."""
    return {f.name: getattr(self, f.name) for f in POINT_FIELDS}


Classification = point_dataclass(
    "Classification", "Per-point classification; arrays of shape (P,).", frozen=True,
    namespace={"point": _point, "arrays": _arrays})
Classification.__module__ = __name__


def detect_period(strobe: np.ndarray, n_max: int, tol: float) -> np.ndarray:
    """Smallest n ≤ n_max with |S[i+n] − S[i]| ≤ tol for all i (both coordinates), else 0.

    strobe: (P, M, 2) strobe points; M > n_max so that every candidate has pairs.
    """
    n_points, m, _ = strobe.shape
    period = np.zeros(n_points, dtype=np.int32)
    open_ = np.arange(n_points)  # the rows whose period is not found yet
    for n in range(1, min(n_max, m - 1) + 1):
        # the last pair first: the rows that fail it (most, for each n) need no more
        last = np.all(np.abs(strobe[open_, -1] - strobe[open_, -1 - n]) <= tol, axis=1)
        rows = open_[last]
        diff = np.abs(strobe[rows, n:, :] - strobe[rows, :-n, :])
        repeats = rows[np.all(diff <= tol, axis=(1, 2))]  # NaN compares False: no repeat
        period[repeats] = n
        open_ = np.setdiff1d(open_, repeats, assume_unique=True)
    return period


def window_counts(counts: np.ndarray, counts_at: np.ndarray, period: np.ndarray,
                  n_record: int, counting: str, irregular: np.ndarray | None = None
                  ) -> np.ndarray:
    """p, q, r, s per n mesh periods over the last K·n recorded periods (K = ⌊M/n⌋).

    ``irregular``, if given, is set True where a count is not a multiple of K."""
    cols = COUNTER_COLUMNS[counting]
    out = np.zeros((counts.shape[0], 4), dtype=np.int32)
    idx = np.nonzero(period > 0)[0]
    if idx.size:
        n = period[idx]
        blocks = n_record // n
        in_window = counts[idx, cols] - counts_at[idx, n - 1, cols]
        out[idx] = np.rint(in_window / blocks[:, None]).astype(np.int32)
        if irregular is not None:
            irregular[idx] = np.any(in_window % blocks[:, None] != 0, axis=1)
    return out


def monodromy_matrix(tangent_maps: np.ndarray, n: int, first: int | None = None) -> np.ndarray:
    """(P, 2, 2) products Φ_{first+n−1} ··· Φ_first of n consecutive per-period tangent
    maps (P, K, 2, 2); by default the last n of the K: the n-period monodromy matrix."""
    first = tangent_maps.shape[1] - n if first is None else first
    prod = np.broadcast_to(np.eye(2), (tangent_maps.shape[0], 2, 2)).copy()
    for k in range(first, first + n):
        prod = tangent_maps[:, k] @ prod
    return prod


def sorted_eigenvalues(matrices: np.ndarray) -> np.ndarray:
    """(P, 2) complex eigenvalues of (P, 2, 2) matrices, the one of largest modulus first."""
    mu = np.linalg.eigvals(matrices).astype(complex)
    order = np.argsort(-np.abs(mu), axis=1, kind="stable")
    return np.take_along_axis(mu, order, axis=1)


def multipliers_text(mu, digits: int = 4) -> str:
    """Two Floquet multipliers as ``a ± bi`` (a complex pair) or ``a, b`` (real)."""
    if abs(mu[0].imag) > 1e-12:
        return (f"{mu[0].real:+.{digits}f} ± {abs(mu[0].imag):.{digits}f}i "
                f"(|μ| = {abs(mu[0]):.{digits}f})")
    return f"{mu[0].real:+.{digits}f}, {mu[1].real:+.{digits}f}"


def floquet_multipliers(monodromy: np.ndarray, period: np.ndarray) -> np.ndarray:
    """(P, 2) eigenvalues of M = Φ_{M−1} ··· Φ_{M−n} for points of period n > 0, the one
    of largest modulus first; NaN elsewhere.

    monodromy: (P, n_max, 2, 2) tangent maps of the last n_max recorded mesh periods."""
    out = np.full(period.shape + (2,), np.nan + 0j)
    for n in np.unique(period[period > 0]):
        idx = np.nonzero(period == n)[0]
        out[idx] = sorted_eigenvalues(monodromy_matrix(monodromy[idx], int(n)))
    return out


def floquet_exponent(multipliers: np.ndarray, period: np.ndarray,
                     omega: np.ndarray) -> np.ndarray:
    """log |μ_1| / (n T) of the largest Floquet multiplier, NaN where not periodic."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(period > 0, np.log(np.abs(multipliers[:, 0]))
                        / (np.maximum(period, 1) * 2.0 * np.pi / omega), np.nan)


def aperiodic_kind(tle: np.ndarray, window: np.ndarray, k: np.ndarray,
                   chaos_threshold: float) -> np.ndarray:
    """Kind of aperiodic points from their two tests of chaos.

    tle: finite-time TLE over the recorded window of length ``window`` (M·T); k: the 0-1
    test's K. The TLE says chaos above λ* = max(chaos_threshold, TORUS_GROWTH/window) and
    regular within ±λ*; the 0-1 test says chaos for K > K_CHAOS. Chaos where both say
    chaos, quasi-periodic where both say regular, unresolved otherwise: where they
    disagree (a sticky or weakly chaotic orbit too short to tell), where the TLE is below
    −λ* (a stable orbit not yet settled, or of period above n_max), and where a test
    could not run (no Lyapunov exponent, a non-finite strobe point)."""
    band = np.maximum(chaos_threshold, TORUS_GROWTH / window)
    with np.errstate(invalid="ignore"):
        chaos_by_tle, regular_by_tle = tle > band, np.abs(tle) <= band
        chaos_by_k, regular_by_k = k > K_CHAOS, k <= K_CHAOS
    kind = np.full(tle.shape, KIND_UNRESOLVED, dtype=np.int8)
    kind[chaos_by_tle & chaos_by_k] = KIND_CHAOS
    kind[regular_by_tle & regular_by_k] = KIND_QUASI_PERIODIC
    return kind


#: Share of the record over which the distance between strobe points n periods apart must
#: keep shrinking, or how far its median must fall from the record's first quarter to
#: its last, for :func:`converging` to call the motion settling.
SETTLING_SHARE = 0.9
SETTLING_RATIO = 0.5


def converging(strobe: np.ndarray, n_max: int) -> np.ndarray:
    """Whether each point's strobe points (P, M, 2) are settling onto a period-n orbit
    (n ≤ n_max) too slowly to repeat within the tolerance in the record: the gap
    g(i) = |S[i + n] − S[i]| shrinks from one block of n periods to the next,
    g(i + n) < g(i), for at least SETTLING_SHARE of the record (approaching an orbit of
    period n along a real multiplier μ, g(i + n) = |μ| g(i): it always shrinks, however
    slowly), or its median over the record's last quarter is below SETTLING_RATIO times
    that over its first (a focus, whose complex pair turns the gap round as it shrinks).
    On an invariant curve, g(i) is the chord of a turn by n times the rotation number at
    the point's place on the curve, and g(i + n) is that chord one turn further: as often
    longer as shorter, and as long at the end as at the start. Next to a bifurcation a
    stable orbit's multiplier is near the unit circle, its TLE is near 0 and its approach
    looks regular to the 0-1 test."""
    out = np.zeros(strobe.shape[0], dtype=bool)
    m = strobe.shape[1]
    if strobe.shape[0] == 0:
        return out
    for n in range(1, n_max + 1):
        if m - 2 * n < 20:  # too few comparisons to judge
            break
        gap = np.linalg.norm(strobe[:, n:] - strobe[:, :-n], axis=2)
        shrinks = np.mean(gap[:, n:] < gap[:, :-n], axis=1)
        quarter = max(gap.shape[1] // 4, 1)
        with np.errstate(invalid="ignore"):
            falls = (np.median(gap[:, -quarter:], axis=1)
                     < SETTLING_RATIO * np.median(gap[:, :quarter], axis=1))
        out |= (shrinks >= SETTLING_SHARE) | falls
    return out


def code_string(kind: int, n: int, pqrs) -> str:
    if kind == KIND_PERIODIC:
        return "-".join(str(int(c)) for c in (n, *pqrs))
    return KIND_NAMES[kind]


def code_strings(kind: np.ndarray, period: np.ndarray, pqrs: np.ndarray) -> np.ndarray:
    """code_string of every point (an object array): each distinct (kind, n, p, q, r, s)
    formatted once (a map has a few hundred of them among its points)."""
    keys = np.column_stack([kind, period, pqrs]).astype(np.int64)
    if keys.shape[0] == 0:
        return np.array([], dtype=object)
    distinct, inverse = np.unique(keys, axis=0, return_inverse=True)
    names = np.array([code_string(row[0], row[1], row[2:]) for row in distinct], dtype=object)
    return names[inverse.reshape(-1)]


def classify(strobe: np.ndarray, counts: np.ndarray, counts_at: np.ndarray, tle: np.ndarray,
             monodromy: np.ndarray, omega: np.ndarray, status: np.ndarray,
             numerics: Numerics, zero_one: bool = True) -> Classification:
    """Classify every point (MODEL.md §5) from the kernel's records.

    tle: the kernel's finite-time exponent; monodromy: its per-period tangent maps;
    omega: (P,) meshing frequency of each point; zero_one: off, the 0-1 test is not run
    (K is NaN, and the aperiodic points' kind rests on the TLE alone: a map's probe
    stages, which settle periodic points only)."""
    period = detect_period(strobe, numerics.n_max, numerics.period_tol)
    diverged = (status & STATUS_DIVERGED) != 0
    period[diverged] = 0
    kind = np.full(period.shape, KIND_UNRESOLVED, dtype=np.int8)
    kind[period > 0] = KIND_PERIODIC
    aperiodic = (period == 0) & ~diverged
    k = np.full(period.shape, np.nan)
    if zero_one:
        k[aperiodic] = zero_one_k(strobe[aperiodic, :, 0])
    tle_window = numerics.record * 2.0 * np.pi / np.broadcast_to(omega, period.shape)
    kind[aperiodic] = aperiodic_kind(tle[aperiodic], tle_window[aperiodic], k[aperiodic],
                                     numerics.chaos_threshold)
    candidates = np.nonzero(kind == KIND_QUASI_PERIODIC)[0]
    settling = converging(strobe[candidates], numerics.n_max)
    kind[candidates[settling]] = KIND_UNRESOLVED
    kind[diverged] = KIND_DIVERGED
    irregular = np.zeros(period.shape, dtype=bool)
    pqrs = window_counts(counts, counts_at, period, numerics.record, numerics.counting,
                         irregular)
    status = np.where(irregular, status | STATUS_IRREGULAR_COUNTS, status)
    codes = code_strings(kind, period, pqrs)
    top = np.array(tle, dtype=float, copy=True)
    multipliers = np.full(period.shape + (2,), np.nan + 0j)
    if numerics.lyapunov:
        periodic = kind == KIND_PERIODIC
        multipliers[periodic] = floquet_multipliers(monodromy, period)[periodic]
        top[periodic] = floquet_exponent(multipliers, period,
                                         np.broadcast_to(omega, period.shape))[periodic]
    return Classification(kind=kind, n=period, pqrs=pqrs, code=codes, tle=top, status=status,
                          floquet=multipliers, zero_one=k,
                          **{f.name: f.empty(period.shape[0]) for f in ENGINEERING_FIELDS})


def classify_run(raw, omega: np.ndarray, numerics: Numerics, zero_one: bool = True,
                 load: np.ndarray | None = None) -> Classification:
    """:func:`classify` of what one launch recorded: ``raw`` has the kernel's records as
    attributes (a contract.RawRun, or any object with strobe, counts, counts_at, tle,
    monodromy and status); with the points' loads F (``load``), and the engineering
    fields from its engineering sums (analysis.engineering)."""
    classes = classify(raw.strobe, raw.counts, raw.counts_at, raw.tle, raw.monodromy, omega,
                       raw.status, numerics, zero_one)
    if load is not None:
        classes = replace(classes, **engineering_fields(raw, omega, load, classes.kind))
    return classes


#END
