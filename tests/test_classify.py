"""Classification into the n-p-q-r-s code (MODEL.md §5), on synthetic records."""

import numpy as np

from taichi_gear.classify import classify, detect_period, window_counts
from taichi_gear.conventions import (
    KIND_CHAOS,
    KIND_DIVERGED,
    KIND_PERIODIC,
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


def test_aperiodic_points_split_by_tle_sign_and_diverged_points_stay_apart():
    strobe = np.concatenate([orbit(1), orbit(40), orbit(40), orbit(40), orbit(1)])
    counts = np.zeros((5, 8), dtype=np.int32)
    counts[0, :4] = [M, 0, M, 0]
    counts_at = np.zeros((5, N_MAX, 8), dtype=np.int32)
    tle = np.array([-0.05, 0.08, -1e-4, np.nan, -0.05])
    status = np.array([0, 0, 0, 0, STATUS_DIVERGED])
    monodromy = np.broadcast_to(0.5 * np.eye(2), (5, N_MAX, 2, 2))
    numerics = Numerics(record=M, n_max=N_MAX)
    cls = classify(strobe, counts, counts_at, tle, monodromy, np.full(5, 1.0), status, numerics)
    np.testing.assert_array_equal(cls.kind, [KIND_PERIODIC, KIND_CHAOS, KIND_UNRESOLVED,
                                             KIND_UNRESOLVED, KIND_DIVERGED])
    assert list(cls.code) == ["1-1-0-1-0", "chaos", "quasi-periodic/unresolved",
                              "quasi-periodic/unresolved", "diverged"]
    # a periodic point's TLE is its Floquet exponent: log(0.5) per mesh period T = 2π
    assert cls.tle[0] == np.log(0.5) / (2 * np.pi)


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


def test_the_chaos_threshold_decides_between_chaos_and_unresolved():
    """Aperiodic points with TLE 5e-4, 2e-3 and 0.03: chaos only above chaos_threshold."""
    strobe = np.concatenate([orbit(40), orbit(40), orbit(40)])
    counts = np.zeros((3, 8), dtype=np.int32)
    counts_at = np.zeros((3, N_MAX, 8), dtype=np.int32)
    tle = np.array([5e-4, 2e-3, 0.03])
    monodromy = np.broadcast_to(np.eye(2), (3, N_MAX, 2, 2))
    kinds = {}
    for threshold in (0.0, 1e-3, 0.01, 0.05):
        numerics = Numerics(record=M, n_max=N_MAX, chaos_threshold=threshold)
        kinds[threshold] = list(classify(strobe, counts, counts_at, tle, monodromy,
                                         np.full(3, 1.0), np.zeros(3, np.int32), numerics).kind)
    C, U = KIND_CHAOS, KIND_UNRESOLVED
    assert kinds == {0.0: [C, C, C], 1e-3: [U, C, C], 0.01: [U, U, C], 0.05: [U, U, U]}
