"""Top Lyapunov exponent: tangent dynamics with saltation matrices at the contact lines."""

import numpy as np
import pytest
from kernel_runs import run
from reference import reference_monodromy, reference_orbit
from reference_codes import point_name, reference_code, reference_period

from taichi_gear.conventions import KIND_CHAOS, KIND_PERIODIC, KIND_UNRESOLVED


@pytest.mark.parametrize("omega, F, eps, n", [
    (0.6, 0.1, 0.25, 1),    # complex Floquet multipliers
    (0.8, 0.15, 0.25, 2),
    (1.8, 0.1, 0.25, 3),
    (3.0, 0.1, 0.25, 1),
])
def test_tle_of_periodic_orbit_equals_floquet_exponent_of_reference_monodromy(omega, F, eps, n):
    """The reference differentiates its own n-period stroboscopic map by finite differences
    at a point of the orbit; log ρ(M)/(nT) must match the kernel's TLE."""
    assert reference_period(point_name(omega, F)) == n  # the reference's own period
    raw, cls, _ = run(omega, F, eps)
    assert cls.kind[0] == KIND_PERIODIC and cls.n[0] == n, cls.code[0]
    x0, v0 = raw.strobe[0, -1]
    monodromy = reference_monodromy(omega, F, eps, x0=x0, v0=v0, n_periods=n)
    T = 2 * np.pi / omega
    expected = np.log(np.max(np.abs(np.linalg.eigvals(monodromy)))) / (n * T)
    assert cls.tle[0] == pytest.approx(expected, abs=1e-7)  # measured 6.3e-9


@pytest.mark.parametrize("omega, F, eps", [(0.6, 0.1, 0.25), (1.8, 0.1, 0.25)])
def test_exponents_sum_to_minus_mean_contact_damping(omega, F, eps):
    """Saltation matrices have determinant 1, so det M = exp(−∫ h ξ dt over contact): the
    kernel's monodromy determinant against the reference's own contact-time integral.
    (96 recorded periods: a whole number of periods 1 and 3, so the window average of the
    contact damping is the orbit's.)"""
    raw, cls, _ = run(omega, F, eps, record=96)
    n = int(cls.n[0])
    T = 2 * np.pi / omega
    product = np.eye(2)
    for k in range(raw.monodromy.shape[1] - n, raw.monodromy.shape[1]):
        product = raw.monodromy[0, k] @ product
    x0, v0 = raw.strobe[0, -1]
    ref = reference_orbit(omega, F, eps, x0=x0, v0=v0, n_periods=n)
    mean_damping = ref["contact_time_integral"] / (n * T)
    assert np.log(abs(np.linalg.det(product))) / (n * T) == pytest.approx(-mean_damping, rel=1e-6)
    assert raw.contact_damping[0] == pytest.approx(mean_damping, rel=5e-7)  # measured 2.3e-8


def test_chaotic_point_has_positive_tle_that_survives_step_refinement():
    """ω = 1, F = 0.1, ε = 0.25 is aperiodic: the reference integrator finds no period up
    to 16 (tests/data/code_reference.json), and in the reference's own flow a perturbation
    of 1e-10 of the kernel's end state grows at a rate λ_ref over 80 periods. The kernel's
    finite-time TLE over 400 periods is positive, within a factor 1.5 of λ_ref, and does
    not depend on the step size beyond its statistical scatter."""
    assert reference_code(point_name(1.0, 0.1)) == "aperiodic"
    tles = []
    for steps in (256, 512):
        raw, cls, _ = run(1.0, 0.1, 0.25, record=400, steps_per_period=steps)
        assert cls.kind[0] == KIND_CHAOS, cls.code[0]
        tles.append(cls.tle[0])
    # the reference's own growth rate: 8 blocks of 10 periods, the separation renormalised
    # to delta after each (Benettin's method, on the reference's flow)
    z, delta, blocks, growth = raw.strobe[0, -1], 1e-10, 8, 0.0
    for _ in range(blocks):
        a = reference_orbit(1.0, 0.1, 0.25, x0=z[0], v0=z[1], n_periods=10)["strobe"][-1]
        b = reference_orbit(1.0, 0.1, 0.25, x0=z[0] + delta, v0=z[1], n_periods=10)
        separation = np.linalg.norm(a - b["strobe"][-1])
        assert separation < 1e-5  # still small: the linear growth
        growth += np.log(separation / delta)
        z = a
    rate = growth / (blocks * 10 * 2 * np.pi)
    assert rate > 0.03
    assert 0.5 * rate < min(tles) and max(tles) < 1.5 * rate
    assert abs(tles[0] - tles[1]) < 0.2 * max(tles)


def test_aperiodic_point_without_lyapunov_is_unresolved_not_chaos():
    _, cls, _ = run(1.0, 0.1, 0.25, lyapunov=False)
    assert np.isnan(cls.tle[0])
    assert cls.kind[0] == KIND_UNRESOLVED
    assert cls.code[0] == "unresolved"


@pytest.mark.parametrize("omega, F, eps, n", [(1.8, 0.1, 0.25, 2), (3.0, 0.1, 0.25, 1)])
def test_the_traditional_models_tle_equals_the_floquet_exponent_of_its_reference(omega, F,
                                                                                eps, n):
    """The traditional model (MODEL.md §7: one backlash, damping also in free flight) by
    the same check: the reference's own period map, differentiated at a point of the
    kernel's orbit."""
    assert reference_period(point_name(omega, F, "traditional")) == n
    raw, cls, _ = run(omega, F, eps, model_kw={"model": "traditional"})
    assert cls.kind[0] == KIND_PERIODIC and cls.n[0] == n, cls.code[0]
    x0, v0 = raw.strobe[0, -1]
    monodromy = reference_monodromy(omega, F, eps, x0=x0, v0=v0, n_periods=n,
                                    model="traditional")
    expected = np.log(np.max(np.abs(np.linalg.eigvals(monodromy)))) / (n * 2 * np.pi / omega)
    assert cls.tle[0] == pytest.approx(expected, abs=1e-7)
