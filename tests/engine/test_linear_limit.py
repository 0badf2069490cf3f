"""With D = 0, one stiffness and h = 1 the five-state model is the forced linear oscillator
x'' + 2ζ x' + x = F + ε ω² cos ωt, whose steady state is known in closed form."""

import numpy as np
import pytest
from kernel_runs import run

ZETA = 0.07
LINEAR = {"Ds": 0.0, "Dd": 0.0, "stiffness_ratio": 1.0}


def steady_state_strobe(omega, F, eps, zeta=ZETA):
    """(x, v) at t = mT of x = F + A cos(ωt − θ), A = εω²/sqrt((1−ω²)² + (2ζω)²),
    tan θ = 2ζω/(1 − ω²) (any textbook on forced vibration, e.g. Rao, §3.4)."""
    amplitude = eps * omega**2 / np.hypot(1 - omega**2, 2 * zeta * omega)
    theta = np.arctan2(2 * zeta * omega, 1 - omega**2)
    return F + amplitude * np.cos(theta), amplitude * omega * np.sin(theta)


@pytest.mark.parametrize("omega", [0.3, 0.9, 1.0, 2.5])
def test_linear_limit_matches_closed_form_steady_state(omega):
    F, eps = 0.1, 0.25
    raw, cls, _ = run(omega, F, eps, transient=300, model_kw=LINEAR)
    x, v = steady_state_strobe(omega, F, eps)
    np.testing.assert_allclose(raw.strobe[0, :, 0], x, atol=1e-6, rtol=0)
    np.testing.assert_allclose(raw.strobe[0, :, 1], v, atol=5e-7, rtol=0)  # measured 2.2e-8
    assert cls.n[0] == 1


def test_linear_limit_error_falls_sixteenfold_per_step_doubling():
    omega, F, eps = 1.0, 0.1, 0.25  # at resonance, amplitude 1.8
    x, v = steady_state_strobe(omega, F, eps)
    errors = []
    for steps in (64, 128, 256):
        raw, _, _ = run(omega, F, eps, transient=300, steps_per_period=steps, model_kw=LINEAR)
        errors.append(np.abs(raw.strobe[0, -1] - (x, v)).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 14) & (ratios < 18)), (errors, ratios)


@pytest.mark.parametrize("omega", [0.3, 1.0, 2.5])
def test_linear_limit_lyapunov_exponents_are_minus_zeta(omega):
    """The free oscillator's eigenvalues are −ζ ± i sqrt(1 − ζ²): both exponents equal −ζ,
    and the contact damping averages to 2ζ (contact all the time)."""
    raw, cls, _ = run(omega, 0.1, 0.25, transient=100, model_kw=LINEAR)
    assert cls.tle[0] == pytest.approx(-ZETA, abs=1e-7)  # RK4 error at the default steps
    assert raw.contact_damping[0] == pytest.approx(2 * ZETA, rel=1e-12)
