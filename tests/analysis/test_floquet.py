"""Floquet multipliers (issue: bifurcation analysis, step 1): both eigenvalues of the
n-period monodromy, against an independent computation, and in every kind of file."""

import h5py
import numpy as np
import pytest
from kernel_runs import run
from reference import reference_monodromy, reference_orbit
from reference_codes import point_name, reference_period

from taichi_gear.conventions import KIND_PERIODIC


@pytest.mark.parametrize("omega, F, eps, n", [
    (0.6, 0.1, 0.25, 1),    # a complex pair
    (0.8, 0.15, 0.25, 2),   # real, one near −1: close to a period-doubling
    (1.8, 0.1, 0.25, 3),
])
def test_both_multipliers_match_the_reference_period_map(omega, F, eps, n):
    """The reference (scipy DOP853, event-located, tests/reference.py) differentiates its
    own n-period stroboscopic map by central differences at a point of the orbit; both of
    its eigenvalues against the kernel's multipliers."""
    assert reference_period(point_name(omega, F)) == n  # the reference's own period
    raw, cls, _ = run(omega, F, eps)
    assert cls.kind[0] == KIND_PERIODIC and cls.n[0] == n, cls.code[0]
    x0, v0 = raw.strobe[0, -1]
    expected = np.linalg.eigvals(reference_monodromy(omega, F, eps, x0=x0, v0=v0,
                                                     n_periods=n))
    expected = expected[np.argsort(-np.abs(expected), kind="stable")]
    mu = cls.floquet[0]
    if abs(mu[0].imag) > 1e-9:  # a complex pair: match up to conjugation
        expected = np.where(np.sign(expected.imag) == np.sign(mu.imag), expected,
                            expected.conj())
    np.testing.assert_allclose(mu, expected, atol=1e-5, rtol=0)


@pytest.mark.parametrize("omega, F, eps", [(0.6, 0.1, 0.25), (1.8, 0.1, 0.25)])
def test_the_multipliers_product_is_the_contact_damping_integral(omega, F, eps):
    """μ1 μ2 = det M = exp(−∫ (c0 + h ξ [in contact]) dt) over the n periods (saltation
    matrices have determinant 1), with the integral from the reference orbit."""
    raw, cls, _ = run(omega, F, eps, record=96)
    n = int(cls.n[0])
    x0, v0 = raw.strobe[0, -1]
    ref = reference_orbit(omega, F, eps, x0=x0, v0=v0, n_periods=n)
    product = cls.floquet[0, 0] * cls.floquet[0, 1]
    assert abs(product.imag) < 1e-12
    assert product.real == pytest.approx(np.exp(-ref["contact_time_integral"]), rel=1e-6)


def test_aperiodic_points_have_no_multipliers():
    assert reference_period(point_name(1.0, 0.1)) == 0  # the reference finds no period
    _, cls, _ = run(1.0, 0.1, 0.25, record=100)
    assert cls.kind[0] != KIND_PERIODIC and np.all(np.isnan(cls.floquet[0]))


def test_sweep_map_and_trajectory_files_carry_the_multipliers(tmp_path):
    import taichi_gear as tg
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import MapResult, behaviour_map
    from taichi_gear.jobs.sweep import SweepResult, sweep

    short = {"transient": 200, "record": 64}
    s = sweep(Axis("omega", 0.5, 1.2, 8), fixed={"F": 0.1}, out=tmp_path / "s.h5", **short)
    with h5py.File(tmp_path / "s.h5", "r") as f:
        re, im = f["floquet/re"][()], f["floquet/im"][()]
        assert re.shape == im.shape == (8, 2)
        assert [list(d.keys()) for d in f["floquet/re"].dims] == [["omega"], ["multiplier"]]
    periodic = s.kind == KIND_PERIODIC
    assert periodic.any() and not periodic.all()
    assert np.isfinite(re[periodic]).all() and np.isnan(re[~periodic]).all()
    np.testing.assert_array_equal(SweepResult.load(tmp_path / "s.h5").floquet, s.floquet)
    m = behaviour_map(Axis("omega", 0.5, 1.2, 4), Axis("F", 0.05, 0.15, 3),
                      out=tmp_path / "m.h5", **short)
    with h5py.File(tmp_path / "m.h5", "r") as f:
        assert f["floquet/re"].shape == (3, 4, 2)
    loaded = MapResult.load(tmp_path / "m.h5")
    np.testing.assert_array_equal(loaded.floquet, m.floquet)
    assert np.isfinite(m.floquet[m.kind == KIND_PERIODIC]).all()
    r = tg.trajectory(0.6, 0.1, 0.25, **short)
    r.save(tmp_path / "t.h5")
    np.testing.assert_array_equal(tg.TrajectoryResult.load(tmp_path / "t.h5").floquet, r.floquet)
    assert "Floquet multipliers" in r.summary()
