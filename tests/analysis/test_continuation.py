"""Continued branches of periodic orbits and their bifurcations on test functions
(taichi_gear.analysis.continuation), against the independent reference (tests/reference.py: the
reference's Newton shooting, and brentq on its own test functions)."""

import numpy as np
import pytest
from reference import (
    reference_fold,
    reference_grazing_point,
    reference_monodromy,
    reference_period_doubling,
)
from reference_codes import reference_code

from taichi_gear.analysis.continuation import continue_branches
from taichi_gear.analysis.orbits import periodic_orbit
from taichi_gear.analysis.period_map import PeriodMap
from taichi_gear.params import ModelParams, Numerics
from taichi_gear.planning import NumericsWarning

PARAMS, NUMERICS = ModelParams(1.0, 0.13, 0.25), Numerics()
AT_F = {"F": 0.13, "eps": 0.25}


def branch_from(param, start, stop, fixed, n, near):
    """The branch of period-n orbits through the orbit Newton's method reaches from
    ``near`` at ``start``, continued to ``stop``."""
    point = {**fixed, param: start}
    orbit = periodic_orbit(point["omega"], point["F"], point["eps"], n=n, x0=near[0],
                           v0=near[1])
    assert orbit.converged and orbit.n == n, orbit.summary()
    return continue_branches(np.array([[*orbit.z, start]]), n, stop,
                             PeriodMap((param,), fixed, PARAMS, NUMERICS))[0]


def only(branch, kind, line=""):
    found = [p for p in branch.special if p.kind == kind and p.line == line]
    assert len(found) == 1, branch.special
    return found[0]


def match_multipliers(mu, expected):
    if abs(expected[0].imag) > 1e-9:  # a complex pair: match up to conjugation
        expected = np.where(np.sign(expected.imag) == np.sign(mu.imag), expected,
                            expected.conj())
    np.testing.assert_allclose(mu, expected, atol=1e-7, rtol=0)


# (the period-n orbit at `start`, found from `near`; the reference's bracket of its root)
PERIOD_DOUBLINGS = {
    "period 3 at omega 1.7559": ("omega", 1.76, 1.75, AT_F, 3, (1.4786, 0.3821),
                                 (1.750, 1.759)),
    "period 1 at omega 1.9128": ("omega", 2.0, 1.85, AT_F, 1, (0.5534, 0.0315), (1.88, 1.95)),
    "period 2 at omega 1.2114": ("omega", 1.4, 1.1, AT_F, 2, (2.1425, -0.0708), (1.15, 1.30)),
}


@pytest.mark.parametrize("case", PERIOD_DOUBLINGS)
def test_period_doublings_are_located_where_the_reference_has_a_multiplier_minus_one(case):
    param, start, stop, fixed, n, near, bracket = PERIOD_DOUBLINGS[case]
    branch = branch_from(param, start, stop, fixed, n, near)
    pd = only(branch, "period-doubling")
    assert pd.smooth and pd.width <= 1e-9
    expected, mu = reference_period_doubling(param, *bracket, fixed, z=pd.z, n=n)
    assert abs(pd.param - expected) <= 1e-6, (pd.param, expected)  # measured 1.5e-10
    match_multipliers(pd.floquet, mu)
    assert abs(pd.floquet[0] + 1.0) <= 1e-7
    # the branch is stable on the side it came from and a saddle past the point
    before = branch.values[:pd.index + 1]
    after = branch.values[pd.index + 1:]
    assert branch.stable[:pd.index + 1].all() and not branch.stable[pd.index + 1:].any()
    assert before.size and after.size


GRAZINGS = {
    "Ds along F at omega 2.2": ("F", 0.03, 0.015, {"omega": 2.2, "eps": 0.25},
                                (0.3884, 0.0035), "Ds", 0.89, (0.0225, 0.0235),
                                ("omega 2.2, F 0.03",
                                 "omega 2.2, F 0.02, on the followed branch")),
    "Dd along eps at omega 2.2": ("eps", 0.25, 0.05, {"omega": 2.2, "F": 0.13},
                                  (0.5663, 0.0296), "Dd", 0.79, (0.09, 0.12),
                                  ("omega 2.2, F 0.13, eps 0.25",
                                   "omega 2.2, F 0.13, eps 0.08")),
}


@pytest.mark.parametrize("case", GRAZINGS)
def test_grazings_are_located_where_the_reference_orbit_touches_the_line(case):
    param, start, stop, fixed, near, line, level, bracket, sides = GRAZINGS[case]
    branch = branch_from(param, start, stop, fixed, 1, near)
    graze = only(branch, "grazing", line)
    # the codes either side: the reference's on the branch's orbits beyond the bracket
    assert (graze.code_before, graze.code_after) == tuple(map(reference_code, sides))
    expected, mu = reference_grazing_point(param, *bracket, fixed, z=graze.z, n=1,
                                           line=level)
    assert abs(graze.param - expected) <= 1e-6, (graze.param, expected)  # measured 1e-10
    match_multipliers(graze.floquet, mu)
    # no period-doubling, fold or Neimark–Sacker is claimed along these branches
    assert {p.kind for p in branch.special} == {"grazing"}


def test_a_fold_is_located_where_the_reference_branch_turns_and_its_unstable_side_followed():
    branch = branch_from("omega", 1.4, 1.85, AT_F, 2, (2.1425, -0.0708))
    fold = branch.special[0]
    assert fold.kind == "fold" and fold.smooth
    assert abs(fold.floquet[0] - 1.0) <= 1e-6
    expected, _x_fold, _ = reference_fold("omega", AT_F, z=fold.z, value=fold.param, n=2,
                                         x_lo=fold.z[0] - 0.05, x_hi=fold.z[0] + 0.05)
    assert abs(fold.param - expected) <= 1e-6, (fold.param, expected)  # measured 1e-8
    # the reference fixes the fold's λ to ~1e-11 but its x only to ~1e-6 (λ is quadratic
    # in x there), so the multipliers are compared at the same point: the reference's
    # period map differentiated at the located orbit
    jac = reference_monodromy(fold.param, 0.13, 0.25, x0=fold.z[0], v0=fold.z[1],
                              n_periods=2)
    mu = np.linalg.eigvals(jac).astype(complex)
    match_multipliers(fold.floquet, mu[np.argsort(-np.abs(mu))])
    # the branch turns back there: λ rises to the fold and falls after it, on the
    # unstable side (a multiplier above +1), until the next special point: a kink where
    # the multipliers jump (the orbit meets a contact line at a zone switch) and the
    # branch turns again, a non-smooth fold, whose ± is the bracket it could keep
    k = fold.index
    later = [p for p in branch.special if p.index > k]
    assert later and later[0].kind == "fold" and not later[0].smooth, branch.special
    k2 = later[0].index
    assert np.all(np.diff(branch.values[:k + 1]) > 0)
    assert np.all(np.diff(branch.values[k + 1:k2 + 1]) < 0)
    assert branch.stable[:k + 1].all() and not branch.stable[k + 1:k2 + 1].any()
    assert np.all(branch.floquet[k + 1:k2 + 1, 0].real > 1.0)
    assert branch.values.max() <= fold.param + 1e-12
    assert later[0].width > 1e-9 and later[0].width < 1e-3


def test_a_jump_of_the_multipliers_across_minus_one_is_reported_non_smooth():
    """On the 1-1-0-1-0 branch near ω = 0.675 the complex pair turns real with a
    multiplier beyond −1 from one point to the next (the monodromy is discontinuous):
    det(M + I) changes sign without passing through zero. It is located, and marked."""
    branch = branch_from("omega", 0.60, 0.74, AT_F, 1, (-0.4463, 0.1045))
    pd = only(branch, "period-doubling")
    assert not pd.smooth
    k = pd.index
    assert abs(branch.floquet[k, 0].imag) > 0.1 and branch.floquet[k + 1, 0].real < -1.5
    # the reference's own period map, differentiated at the two branch points, jumps so
    # too: a complex pair on one side, a real multiplier below −1.5 on the other
    for i, check in ((k, lambda mu: abs(mu.imag).max() > 0.1),
                     (k + 1, lambda mu: np.isreal(mu).all() and mu.real.min() < -1.5)):
        jac = reference_monodromy(branch.values[i], 0.13, 0.25, x0=branch.z[i, 0],
                                  v0=branch.z[i, 1], n_periods=1)
        assert check(np.linalg.eigvals(jac).astype(complex)), (i, np.linalg.eigvals(jac))


def test_the_neimark_sacker_test_function_vanishes_where_a_complex_pair_meets_the_unit_circle():
    """det M − 1 for a complex pair, NaN for a real one: on M = r·R(θ), whose pair
    r·e^{±iθ} has |μ|² = det M = r², it changes sign at r = 1 and only there."""
    from taichi_gear.analysis.continuation import TEST_FUNCTIONS, test_functions

    r = np.linspace(0.98, 1.02, 5)
    theta = 0.7
    rotation = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    focus = r[:, None, None] * rotation
    real_pair = np.array([np.diag([0.5, d]) for d in (0.9, 1.1)])
    monodromy = np.concatenate([focus, real_pair])
    tests = test_functions(monodromy, np.ones((7, 4)), np.ones((7, 3)))
    ns = tests[:, TEST_FUNCTIONS.index("neimark-sacker")]
    np.testing.assert_allclose(ns[:5], r**2 - 1.0, atol=1e-15)
    assert np.sign(ns[:5]).tolist() == [-1, -1, 0, 1, 1]
    assert np.isnan(ns[5:]).all()


def test_with_damping_no_neimark_sacker_is_reported_and_its_test_function_is_the_damping():
    """MODEL.md §10: with ζ > 0, det M = exp(−∫ contact damping dt) < 1, so det M − 1 never
    vanishes. Along a branch of foci (a complex pair) near ω = 0.6 the NS column equals
    that, with the integral taken by the reference along the branch's own orbits; no
    Neimark–Sacker is claimed. At ζ = 0 the flow keeps area (det M = 1): the column is
    RK4's error, and a branch of elliptic orbits claims none either."""
    from reference import reference_orbit

    from taichi_gear.analysis.continuation import TEST_FUNCTIONS

    column = TEST_FUNCTIONS.index("neimark-sacker")
    start = periodic_orbit(0.58, 0.1, 0.25, n=1, transient=300).z
    branch = branch_from("omega", 0.58, 0.62, {"F": 0.1, "eps": 0.25}, 1, start)
    assert len(branch.values) >= 3
    assert "neimark-sacker" not in {p.kind for p in branch.special}
    for k in (0, len(branch.values) // 2, len(branch.values) - 1):
        omega, (x0, v0) = branch.values[k], branch.z[k]
        assert abs(branch.floquet[k, 0].imag) > 0  # a complex pair: the column is defined
        ref = reference_orbit(omega, 0.1, 0.25, x0=x0, v0=v0, n_periods=1)
        expected = np.exp(-ref["contact_time_integral"]) - 1.0
        assert branch.tests[k, column] == pytest.approx(expected, rel=1e-6)
    with pytest.warns(NumericsWarning, match="zeta = 0"):  # as it says to a user
        undamped = periodic_orbit(1.4, 1.0, 0.1, x0=1.0, v0=0.0, zeta=0.0).z
    elliptic = continue_branches(
        np.array([[*undamped, 1.4]]), 1,
        1.6, PeriodMap(("omega",), {"F": 1.0, "eps": 0.1}, ModelParams(1.4, 1.0, 0.1, zeta=0.0),
                       NUMERICS))[0]
    assert len(elliptic.values) > 10
    assert np.nanmax(np.abs(elliptic.tests[:, column])) < 1e-9
    assert "neimark-sacker" not in {p.kind for p in elliptic.special}


def test_branches_continued_together_are_each_the_branch_continued_alone():
    """The driver advances each branch by its own corrections (period_map.Walks): the
    period-3 and period-1 branches of PERIOD_DOUBLINGS, continued in one call, are the
    branches of two calls of one seed each, bit for bit (points, tests, ends, located
    points)."""
    orbits = [periodic_orbit(start, 0.13, 0.25, n=n, x0=near[0], v0=near[1])
              for start, n, near in ((1.76, 3, (1.4786, 0.3821)), (2.0, 1, (0.5534, 0.0315)))]
    seeds = np.array([[*o.z, start] for o, start in zip(orbits, (1.76, 2.0))])
    problem = PeriodMap(("omega",), AT_F, PARAMS, NUMERICS)
    together = continue_branches(seeds, [3, 1], 1.75, problem)
    alone = [continue_branches(seeds[i:i + 1], n, 1.75, problem)[0]
             for i, n in enumerate((3, 1))]
    for a, b in zip(together, alone):
        assert a.end == b.end and len(a.special) == len(b.special) >= 1
        for name in ("values", "z", "tests", "arclength", "floquet"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert [p.param for p in a.special] == [p.param for p in b.special]
