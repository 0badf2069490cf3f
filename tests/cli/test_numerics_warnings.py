"""Numerics that cannot be trusted are warned about (one `warning:` line), and the default
and the exact integrator's are not; the coarse-step criterion against the convergence it
is drawn from.

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""

import math

import pytest
from cli_helpers import run_cli

# ---------------------------------------------------------------- 11. numerics warnings


@pytest.mark.parametrize("args, words", [
    (["--omega", "0.6", "--integrator", "rk4", "--steps-per-period", "8"],
     "steps_per_period=8 is coarse"),
    (["--omega", "1e6"], ("the transient of 500 mesh periods lasts "  # 500 T, T = 2π/ω
                          f"{500 * 2 * math.pi / 1e6:.3g} time units")),
    (["--omega", "0.6", "--zeta", "0"], "zeta = 0: nothing damps the transient"),
])
def test_numerics_that_cannot_be_trusted_are_warned_about(args, words, capsys):
    code, stdout, err = run_cli(["trajectory", "--F", "0.1", "--eps", "0.25", *args], capsys)
    assert code == 0 and stdout.strip()
    lines = [line for line in err.strip().splitlines()  # a first run's compilation notice aside
             if not line.startswith("compiling the Taichi kernel")]
    assert len(lines) == 1 and lines[0].startswith("warning: ") and words in lines[0], err


def test_the_exact_integrator_takes_any_steps_per_period_without_a_warning(capsys):
    """Its error does not depend on the grid: 8 steps a period, coarse for RK4, is no
    reason to warn, and gives the code of the default run."""
    args = ["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25"]
    code, plain, _ = run_cli(args, capsys)
    code_8, stdout, err = run_cli([*args, "--integrator", "exact", "--steps-per-period", "8"],
                                  capsys)
    assert code == code_8 == 0 and "warning" not in err
    assert stdout.split()[0] == plain.split()[0] == "1-1-1-1-1"


def test_the_default_numerics_give_no_warning(capsys):
    code, _, err = run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25"],
                           capsys)
    assert code == 0 and err == ""


def test_the_coarse_step_criterion_matches_the_convergence_it_is_drawn_from():
    """ACCURATE_STEP's comment: at ω = 0.6 the TLE is off by ~2e-4 with S = 16 (h√k = 0.70,
    warned) and by ~2e-5 with S = 24 (0.47, not warned), against the true exponent: the
    Floquet exponent log ρ(M)/T of the reference's own period map (tests/reference.py)."""
    import warnings

    import numpy as np
    from reference import reference_monodromy

    import taichi_gear as tg
    from taichi_gear.mesh.presets import piecewise_stiffness
    from taichi_gear.planning import ACCURATE_STEP, NumericsWarning

    k_max = piecewise_stiffness(1.594988, 1.5)[1]  # the double zone's k2 (MODEL.md §8)
    h_root_k = {s: 2 * math.pi / 0.6 / s * math.sqrt(k_max) for s in (16, 24)}
    assert h_root_k[16] > ACCURATE_STEP > h_root_k[24]  # 0.70 and 0.47
    x0, v0 = tg.trajectory(0.6, 0.1, 0.25).strobe[-1]
    rho = max(abs(np.linalg.eigvals(reference_monodromy(0.6, 0.1, 0.25, x0=x0, v0=v0,
                                                        n_periods=1))))
    reference = math.log(rho) / (2 * math.pi / 0.6)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        off16 = abs(tg.trajectory(0.6, 0.1, 0.25, steps_per_period=16,
                                  integrator="rk4").tle - reference)
        warned16 = any(issubclass(w.category, NumericsWarning) for w in caught)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        off24 = abs(tg.trajectory(0.6, 0.1, 0.25, steps_per_period=24,
                                  integrator="rk4").tle - reference)
        warned24 = any(issubclass(w.category, NumericsWarning) for w in caught)
    assert warned16 and not warned24
    assert 1e-4 < off16 < 1e-3 and off24 < 5e-5
