"""Classification into the n-p-q-r-s code (MODEL.md §5), on synthetic records."""

import numpy as np
import pytest

from taichi_gear.analysis.classify import (
    classify,
    code_string,
    code_strings,
    converging,
    detect_period,
    window_counts,
)
from taichi_gear.conventions import (
    KIND_CHAOS,
    KIND_DIVERGED,
    KIND_PERIODIC,
    KIND_QUASI_PERIODIC,
    KIND_UNRESOLVED,
    STATUS_DIVERGED,
    STATUS_IRREGULAR_COUNTS,
)
from taichi_gear.params import Numerics

M, N_MAX = 64, 8


def orbit(period, m=M, noise=0.0, seed=0):
    """Strobe points of a period-`period` orbit, (1, m, 2)."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(period, 2))
    pts = np.tile(base, (m // period + 1, 1))[:m]
    return (pts + noise * rng.normal(size=pts.shape))[None]


def test_smallest_repeating_period_is_found():
    strobe = np.concatenate([orbit(1), orbit(2), orbit(3), orbit(8)])
    np.testing.assert_array_equal(detect_period(strobe, N_MAX, 1e-6), [1, 2, 3, 8])


def test_points_that_do_not_repeat_within_tolerance_have_no_period():
    strobe = np.concatenate([orbit(2, noise=1e-7), orbit(2, noise=1e-5), orbit(9)])
    np.testing.assert_array_equal(detect_period(strobe, N_MAX, 1e-6), [2, 0, 0])


def test_nan_strobe_points_never_count_as_repeats():
    strobe = np.full((1, M, 2), np.nan)
    assert detect_period(strobe, N_MAX, 1e-6)[0] == 0
    strobe = orbit(1)
    strobe[0, -1] = np.nan  # diverged at the very end
    assert detect_period(strobe, N_MAX, 1e-6)[0] == 0


def test_periods_are_those_of_the_definition_on_many_rows():
    """detect_period's shortcut (the last pair first) against its definition, row by row:
    the smallest n whose every pair i, i + n lies within the tolerance."""
    rng = np.random.default_rng(7)
    rows = [orbit(int(p), noise=float(e), seed=i)
            for i, (p, e) in enumerate(zip(rng.integers(1, 12, 300),
                                           rng.choice([0.0, 2e-7, 5e-7, 2e-6], 300)))]
    strobe = np.concatenate(rows)
    strobe[::17, 3] = np.nan
    strobe[::23, -1, 1] += 1e-5  # only the last pair fails
    tol = 1e-6

    def definition(points):
        for n in range(1, N_MAX + 1):
            if all(np.all(np.abs(points[i + n] - points[i]) <= tol)
                   for i in range(points.shape[0] - n)):
                return n
        return 0

    expected = [definition(points) for points in strobe]
    np.testing.assert_array_equal(detect_period(strobe, N_MAX, tol), expected)
    assert 0 < np.count_nonzero(expected) < len(expected)


def test_counts_are_taken_over_the_last_whole_periods_and_divided_by_their_number():
    # period 3, M = 64: K = 21 blocks, the window starts at period 64 - 63 = 1
    counts = np.zeros((1, 8), dtype=np.int32)
    counts_at = np.zeros((1, N_MAX, 8), dtype=np.int32)
    counts[0, :4] = [1 + 21 * 2, 1 + 21 * 1, 1 + 21 * 0, 1 + 21 * 4]  # one transient hit each
    counts_at[0, 2, :4] = 1
    pqrs = window_counts(counts, counts_at, np.array([3]), M, "sections")
    np.testing.assert_array_equal(pqrs[0], [2, 1, 0, 4])


def test_events_convention_reads_its_own_counters():
    counts = np.zeros((1, 8), dtype=np.int32)
    counts[0, 4:] = [M, 0, 2 * M, 0]
    counts_at = np.zeros((1, N_MAX, 8), dtype=np.int32)
    np.testing.assert_array_equal(window_counts(counts, counts_at, np.array([1]), M, "events")[0],
                                  [1, 0, 2, 0])
    np.testing.assert_array_equal(
        window_counts(counts, counts_at, np.array([1]), M, "sections")[0], [0, 0, 0, 0])


def chaotic(m=M):
    """Strobe points of the logistic map at r = 4 (Lyapunov exponent ln 2), (1, m, 2)."""
    x = np.empty(m + 1)
    x[0] = 0.3
    for i in range(m):
        x[i + 1] = 4.0 * x[i] * (1.0 - x[i])
    return np.stack([x[:-1], x[1:]], axis=1)[None]


GOLDEN_TURN = (np.sqrt(5) - 1) / 2


def rotation(m=M, turn=GOLDEN_TURN, decay=1.0):
    """Strobe points going round an ellipse by an irrational turn per period (a torus);
    with ``decay`` < 1 spiralling into its centre (a focus approached slowly)."""
    i = np.arange(m)
    radius = decay ** i
    angle = 2 * np.pi * turn * i
    return np.stack([1.0 + 0.5 * radius * np.cos(angle), 0.2 * radius * np.sin(angle)],
                    axis=1)[None]


def kinds_of(strobe, tle, status=None, **numerics):
    n = strobe.shape[0]
    counts = np.zeros((n, 8), dtype=np.int32)
    counts_at = np.zeros((n, N_MAX, 8), dtype=np.int32)
    monodromy = np.broadcast_to(0.5 * np.eye(2), (n, N_MAX, 2, 2))
    status = np.zeros(n, np.int32) if status is None else np.asarray(status)
    return classify(strobe, counts, counts_at, np.asarray(tle, float), monodromy, np.ones(n),
                    status, Numerics(record=M, n_max=N_MAX, **numerics))


def test_aperiodic_points_are_chaos_or_quasi_periodic_where_both_tests_agree():
    """The TLE and the 0-1 test: both chaos → chaos; both regular → quasi-periodic; they
    disagree, or the TLE is missing → unresolved. Diverged and periodic points apart."""
    strobe = np.concatenate([orbit(1), chaotic(), rotation(), chaotic(), rotation(),
                             rotation(), orbit(1)])
    tle = [-0.05, 0.08, 1e-4, 1e-4, 0.08, np.nan, -0.05]
    cls = kinds_of(strobe, tle, [0, 0, 0, 0, 0, 0, STATUS_DIVERGED])
    P, C, Q, U, D = (KIND_PERIODIC, KIND_CHAOS, KIND_QUASI_PERIODIC, KIND_UNRESOLVED,
                     KIND_DIVERGED)
    np.testing.assert_array_equal(cls.kind, [P, C, Q, U, U, U, D])
    assert list(cls.code[1:]) == ["chaos", "quasi-periodic", "unresolved", "unresolved",
                                  "unresolved", "diverged"]
    assert cls.zero_one[1] > 0.9 and abs(cls.zero_one[2]) < 0.1
    assert np.isnan(cls.zero_one[0]) and np.isnan(cls.zero_one[6])  # not run
    # a periodic point's TLE is its Floquet exponent: log(0.5) per mesh period T = 2π
    assert cls.tle[0] == np.log(0.5) / (2 * np.pi)


def test_a_torus_tle_within_its_finite_time_bias_is_not_chaos():
    """At ω = 1 and M = 64 recorded periods the band is max(chaos_threshold, 1/(M·T)) =
    2.49e-3: a torus whose TLE reads 2e-3 (above the chaos threshold 1e-3, the bias the
    issue names) is quasi-periodic; beyond the band, either side, the tests disagree."""
    assert 1.0 / (M * 2 * np.pi) == pytest.approx(2.487e-3, rel=1e-3)
    strobe = np.concatenate([rotation()] * 4)
    kinds = kinds_of(strobe, [2e-3, -2e-3, 3e-3, -3e-3]).kind
    Q, U = KIND_QUASI_PERIODIC, KIND_UNRESOLVED
    np.testing.assert_array_equal(kinds, [Q, Q, U, U])
    # a higher chaos threshold widens the band
    np.testing.assert_array_equal(kinds_of(strobe, [2e-3, -2e-3, 3e-3, -3e-3],
                                           chaos_threshold=0.01).kind, [Q, Q, Q, Q])


def test_a_slow_approach_to_a_stable_orbit_is_unresolved_not_quasi_periodic():
    """A focus approached with a multiplier of modulus 0.98 per period: the strobe points
    do not repeat within the tolerance over the record, both tests read regular (a TLE
    of −1e-3 is within the band), but the points settle (converging): not a torus."""
    settling, torus = rotation(decay=0.98), rotation()
    # and a node: a period-2 orbit approached along a multiplier of −0.99 per 2 periods
    i = np.arange(M)
    node = np.stack([np.where(i % 2, 1.0, -1.0) + 0.3 * 0.99 ** (i / 2) * (-1) ** (i // 2),
                     np.zeros(M)], axis=1)[None]
    strobe = np.concatenate([settling, node, torus])
    np.testing.assert_array_equal(converging(strobe, N_MAX), [True, True, False])
    kinds = kinds_of(strobe, [-1e-3] * 3).kind
    np.testing.assert_array_equal(kinds, [KIND_UNRESOLVED] * 2 + [KIND_QUASI_PERIODIC])


def test_counts_that_differ_between_blocks_are_flagged_irregular():
    counts = np.zeros((2, 8), dtype=np.int32)
    counts[:, 0] = [M, M - 1]  # the second point misses one crossing in one block
    counts_at = np.zeros((2, N_MAX, 8), dtype=np.int32)
    numerics = Numerics(record=M, n_max=N_MAX)
    cls = classify(np.concatenate([orbit(1), orbit(1)]), counts, counts_at,
                   np.array([-0.1, -0.1]), np.broadcast_to(0.5 * np.eye(2), (2, N_MAX, 2, 2)),
                   np.ones(2), np.zeros(2, dtype=np.int32), numerics)
    np.testing.assert_array_equal(cls.status & STATUS_IRREGULAR_COUNTS, [0, 8])
    np.testing.assert_array_equal(cls.pqrs[:, 0], [1, 1])


def test_the_chaos_threshold_is_the_floor_of_the_tle_band():
    """Chaotic strobe points with TLE 5e-4, 3e-3 and 0.03 (band floor 1/(M·T) = 2.49e-3):
    chaos only above max(chaos_threshold, 1/(M·T)); below, the 0-1 test disagrees."""
    strobe = np.concatenate([chaotic()] * 3)
    kinds = {threshold: list(kinds_of(strobe, [5e-4, 3e-3, 0.03],
                                      chaos_threshold=threshold).kind)
             for threshold in (0.0, 1e-3, 0.01, 0.05)}
    C, U = KIND_CHAOS, KIND_UNRESOLVED
    assert kinds == {0.0: [U, C, C], 1e-3: [U, C, C], 0.01: [U, U, C], 0.05: [U, U, U]}


def test_code_strings_format_every_row_as_code_string_does():
    """The codes of a map, formatted once per distinct (kind, n, p, q, r, s), are those of
    code_string row by row, for periodic and aperiodic kinds alike."""
    rng = np.random.default_rng(7)
    size = 500
    kind = rng.choice([KIND_PERIODIC, KIND_CHAOS, KIND_UNRESOLVED], size).astype(np.int8)
    period = rng.integers(0, 13, size).astype(np.int32)
    pqrs = rng.integers(0, 7, (size, 4)).astype(np.int32)
    codes = code_strings(kind, period, pqrs)
    assert list(codes) == [code_string(k, n, c) for k, n, c in zip(kind, period, pqrs)]
    assert code_strings(kind[:0], period[:0], pqrs[:0]).shape == (0,)
