"""Chaos against quasi-periodic motion: the 0-1 test on sequences of known nature, its fast
formula against the definition, and the torus the engine finds where the Floquet pair of
a period-1 orbit reaches the unit circle (ζ → 0)."""

import numpy as np
import pytest
from reference_codes import reference_code

from taichi_gear.analysis.zero_one import (
    FREQUENCIES,
    WINDOW,
    band_period,
    lag_count,
    window_count,
    without_bands,
    zero_one_k,
)
from taichi_gear.conventions import KIND_QUASI_PERIODIC


def logistic(r, n, x=0.3, burn=1000):
    out = np.empty(n)
    for i in range(burn + n):
        x = r * x * (1.0 - x)
        if i >= burn:
            out[i - burn] = x
    return out


def henon(n, a=1.4, b=0.3):
    x, y, out = 0.1, 0.1, np.empty(n)
    for i in range(1000 + n):
        x, y = 1.0 - a * x * x + y, b * x
        if i >= 1000:
            out[i - 1000] = x
    return out


def quasi_periodic(n, rng):
    """An irrational rotation seen through a smooth observable: three harmonics of one
    random turn per step, random amplitudes and phases."""
    turn, amplitude, phase = rng.uniform(0, 1), rng.uniform(0, 1, 3), rng.uniform(0, 2 * np.pi, 3)
    k = np.arange(n)
    return sum(amplitude[h] * np.cos(2 * np.pi * (h + 1) * turn * k + phase[h]) for h in range(3))


def k_by_definition(phi):
    """K straight from Gottwald & Melbourne's definition (mean removed), one c at a time."""
    phi = phi - phi.mean()
    n_total = phi.size
    lags = np.arange(1, lag_count(n_total) + 1)
    per_c = []
    for c in FREQUENCIES:
        walk = np.cumsum(phi * np.exp(1j * c * np.arange(1, n_total + 1)))
        msd = [np.mean(np.abs(walk[n:] - walk[:-n]) ** 2) for n in lags]
        per_c.append(np.corrcoef(lags, msd)[0, 1])
    return np.median(per_c)


def test_the_fast_formula_gives_the_k_of_the_definition():
    rng = np.random.default_rng(5)
    rows = np.stack([logistic(4.0, 100), quasi_periodic(100, rng), rng.normal(size=100),
                     np.cumsum(rng.normal(size=100))])
    seen = without_bands(rows)  # the test runs on the rows with their band means removed
    np.testing.assert_allclose(zero_one_k(rows), [k_by_definition(r) for r in seen],
                               atol=1e-12)


@pytest.mark.parametrize("n", [100, 1000])
def test_chaotic_maps_give_k_near_one(n):
    """The logistic map at r = 4 (λ = ln 2) and 3.7, the Hénon map at (1.4, 0.3)."""
    k = zero_one_k(np.stack([logistic(4.0, n), logistic(3.7, n), henon(n)]))
    assert np.all(k > 0.9), k


@pytest.mark.parametrize("n", [100, 1000])
def test_irrational_rotations_give_k_near_zero(n):
    """300 quasi-periodic sequences; measured at N = 100: K at most 0.25 (p99 0.19)."""
    rng = np.random.default_rng(11)
    k = zero_one_k(np.stack([quasi_periodic(n, rng) for _ in range(300)]))
    assert np.all(k < 0.35), k.max()
    assert np.median(np.abs(k)) < 0.1


def test_band_chaos_is_chaos_once_the_band_means_are_removed():
    """The logistic map at r = 3.6 visits two bands in turn and at 3.59 two (of four
    merged); over 100 values the alternation hides the diffusion from the plain test,
    which reads K < 0.7. Inside the period-3 window (r = 3.83) the orbit is periodic:
    removing band means leaves it regular."""
    chaotic = np.stack([logistic(3.6, 100), logistic(3.59, 100)])
    assert np.all(band_period(chaotic) == 2)
    plain = [k_by_definition(row) for row in chaotic]
    assert max(plain) < 0.7, plain
    assert np.all(zero_one_k(chaotic) > 0.9)
    window = logistic(3.83, 100)[None]
    assert band_period(window)[0] == 3 and zero_one_k(window)[0] < 0.2


def test_sequences_the_test_cannot_judge_give_nan():
    rows = np.stack([np.full(100, 0.5), np.r_[np.ones(99), np.nan]])
    assert np.all(np.isnan(zero_one_k(rows)))
    assert np.isnan(zero_one_k(np.ones((1, 10)) * np.arange(10))[0])  # shorter than 20


@pytest.mark.filterwarnings("ignore:zeta = 0")
def test_the_engine_finds_a_torus_where_the_floquet_pair_reaches_the_unit_circle():
    """At ω = 1.4, F = 1, ε = 0.1 the period-1 orbit is a stable focus whose complex pair
    has |μ| = sqrt(det M) = exp(−∫ contact damping dt / 2), which goes to 1 as ζ → 0
    (det M < 1 for any ζ > 0, so a smooth Neimark–Sacker bifurcation needs ζ = 0). At
    ζ = 0 a start off the orbit goes round an invariant curve that dips out of contact
    (x below Dd): quasi-periodic. Its TLE over 100 periods, 1.3e-3, is above the chaos
    threshold (the old rule called it chaos); over 16 times more periods it falls more
    than fourfold, as a zero exponent's finite-time estimate does and a positive one's
    does not."""
    import taichi_gear as tg

    moduli = []
    for zeta in (0.04, 0.02, 0.01):
        focus = tg.trajectory(1.4, 1.0, 0.1, zeta=zeta, x0=1.0, v0=0.0)
        mu = focus.floquet
        # the reference's code at ζ = 0.04 (tests/data/code_reference.json)
        assert focus.code == reference_code("omega 1.4, F 1, eps 0.1, zeta 0.04")
        assert abs(mu[0].imag) > 0.5
        det = np.exp(-focus.contact_damping * 2 * np.pi / 1.4)
        assert abs(mu[0]) ** 2 == pytest.approx(det, rel=1e-7)
        moduli.append(abs(mu[0]))
    # log |μ| is linear in ζ: |μ| → 1 at ζ = 0
    slopes = np.log(moduli) / np.array([0.04, 0.02, 0.01])
    np.testing.assert_allclose(slopes, slopes[0], rtol=1e-3)
    short = tg.trajectory(1.4, 1.0, 0.1, zeta=0.0, x0=1.0, v0=0.0, record=100)
    long = tg.trajectory(1.4, 1.0, 0.1, zeta=0.0, x0=1.0, v0=0.0, record=1600)
    for torus in (short, long):
        assert torus.kind == KIND_QUASI_PERIODIC and torus.code == "quasi-periodic"
        assert abs(torus.zero_one) < 0.1
    assert short.strobe[:, 0].min() < short.params.Dd  # the curve leaves contact
    assert short.tle > short.numerics.chaos_threshold
    assert long.tle < short.tle / 4


def test_k_is_stored_in_every_file_and_files_of_earlier_versions_still_read(tmp_path):
    """``zero_one`` beside ``tle`` in sweep and map files and the trajectory's attributes,
    NaN where the test did not run; a file without it (an earlier version) reads as NaN,
    and its old kind name "quasi-periodic/unresolved" as unresolved."""
    import h5py

    import taichi_gear as tg
    from taichi_gear.axes import Axis
    from taichi_gear.conventions import KIND_PERIODIC, KIND_UNRESOLVED
    from taichi_gear.jobs.maps import MapResult, behaviour_map
    from taichi_gear.jobs.sweep import SweepResult, sweep

    short = {"transient": 200, "record": 64}
    s = sweep(Axis("omega", 0.5, 1.2, 8), fixed={"F": 0.1}, out=tmp_path / "s.h5",
              bifurcations=False, **short)
    periodic = s.kind == KIND_PERIODIC
    assert periodic.any() and not periodic.all()
    assert np.isnan(s.zero_one[periodic]).all() and np.isfinite(s.zero_one[~periodic]).all()
    with h5py.File(tmp_path / "s.h5", "r+") as f:
        np.testing.assert_array_equal(f["zero_one"][()], s.zero_one)
        assert [list(d.keys()) for d in f["zero_one"].dims] == [["omega"]]
        del f["zero_one"]
    assert np.isnan(SweepResult.load(tmp_path / "s.h5").zero_one).all()
    m = behaviour_map(Axis("omega", 0.5, 1.2, 4), Axis("F", 0.05, 0.15, 3),
                      out=tmp_path / "m.h5", **short)
    np.testing.assert_array_equal(MapResult.load(tmp_path / "m.h5").zero_one, m.zero_one)
    assert np.isfinite(m.zero_one[m.kind != KIND_PERIODIC]).all()
    r = tg.trajectory(1.05, 0.13, 0.25, **short)  # the paper's chaos E (MODEL.md §9)
    assert r.code == "chaos" and "0-1 test K" in r.summary()
    r.save(tmp_path / "t.h5")
    assert tg.TrajectoryResult.load(tmp_path / "t.h5").zero_one == r.zero_one
    with h5py.File(tmp_path / "t.h5", "r+") as f:
        del f.attrs["zero_one"]
        f.attrs["classification"] = "quasi-periodic/unresolved"
    old = tg.TrajectoryResult.load(tmp_path / "t.h5")
    assert old.kind == KIND_UNRESOLVED and np.isnan(old.zero_one)


def test_a_long_sequence_gets_the_median_k_of_its_windows_by_the_definition():
    """Past WINDOW points the sequence is cut into equal windows that cover its end; each
    is tested as a sequence of its own (here by the definition) and K is their median."""
    rng = np.random.default_rng(7)
    n_total = 2 * WINDOW + 301  # three windows of 3433, the first 2 points left out
    rows = np.stack([logistic(4.0, n_total), quasi_periodic(n_total, rng)])
    assert window_count(n_total) == 3
    size = n_total // 3
    expected = [np.median([k_by_definition(without_bands(row[None, n_total - (w + 1) * size:
                                                                  n_total - w * size])[0])
                           for w in range(3)]) for row in rows]
    got = zero_one_k(rows)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert got[0] > 0.9 and got[1] < 0.1


def test_the_memory_of_the_test_does_not_grow_with_the_sequence():
    """The lag sums of one whole sequence take N²/10 numbers (30 GB at N = 200 000, as a
    long trajectory record gave): cut into windows, the peak stays that of one window."""
    import tracemalloc

    rng = np.random.default_rng(8)
    peaks = []
    for n_total in (WINDOW, 8 * WINDOW):
        phi = rng.normal(size=(1, n_total))
        tracemalloc.start()
        zero_one_k(phi)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < 1.2 * peaks[0] and peaks[0] < 200 * 2**20
