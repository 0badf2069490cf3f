"""The engineering outputs (taichi_gear.analysis.engineering): the time in each meshing
state, the back-side impacts, the moments of the transmission error and the extremes of
the mesh force over a record, against the DOP853 reference of tests/reference.py (its
branch log and contact events; the force and the moments on its own dense solution, zone by
zone and branch by branch), for both integrators, and from one pass round a settled orbit.
"""

import math

import numpy as np
import pytest
from reference import k_tables, reference_orbit
from scipy.integrate import quad, solve_ivp
from scipy.optimize import minimize_scalar

from taichi_gear.analysis.engineering import engineering_fields
from taichi_gear.conventions import KIND_PERIODIC
from taichi_gear.engine.launch import Window, point_array, run_points
from taichi_gear.params import ModelParams, Numerics

BASE = ModelParams(omega=1.0, F=0.1, eps=0.25)
ZETA, EPS_M, DS, DD = 0.07, 1.594988, 0.89, 0.79
PERIODS = 12
#: (ω, F): a period-1 orbit with back-side impacts, and a chaotic point.
POINTS = [(0.6, 0.1), (1.2, 0.1)]
TIGHT = {"rtol": 1e-13, "atol": 1e-14}


def settled(omega, F):
    raw = run_points(point_array(omega, F, 0.25, 1.0, 0.0), BASE,
                     Numerics(integrator="exact", transient=300, record=64), max_hits=0)
    return raw.final_state[0]


def recorded(omega, F, z, integrator):
    return run_points(point_array(omega, F, 0.25, z[0], z[1]), BASE,
                      Numerics(integrator=integrator, transient=0, record=PERIODS, n_max=1),
                      max_hits=0, window=Window(0, PERIODS, PERIODS))


def state_of(zone, branch):
    """MODEL.md §3's state of a zone (0 double, 1 single) and branch."""
    if branch == 0:
        return 2
    return (0 if zone == 0 else 1) if branch > 0 else (4 if zone == 0 else 3)


def reference_engineering(omega, F, z):
    """The engineering sums over PERIODS periods from z, on the reference: state times
    and impacts from its branch log and events; F_m's extremes and ∫x, ∫x² on a dense
    DOP853 solution of each of its intervals (one zone, one branch)."""
    ref = reference_orbit(omega, F, 0.25, x0=z[0], v0=z[1], n_periods=PERIODS, **TIGHT)
    T = PERIODS * 2 * math.pi / omega
    log = ref["branch_log"]
    k1, k2 = k_tables(EPS_M, 1.5)
    zone_values = {0: (DD, k2), 1: (DS, k1)}
    times = np.zeros(5)
    events = {round(t, 12): (x, v, new) for t, x, v, _old, new in ref["contact_events"]}
    y = np.array(z, dtype=float)
    least, greatest, first, second = np.inf, -np.inf, 0.0, 0.0
    for (t0, zone, branch), nxt in zip(log, [*log[1:], (T, None, None)]):
        t1 = nxt[0]
        if t1 <= t0:
            continue
        times[state_of(zone, branch)] += t1 - t0
        D, k = zone_values[zone]
        xi = 2 * ZETA * math.sqrt(k)

        def rhs(t, s, branch=branch, D=D, k=k, xi=xi):
            acc = F + 0.25 * omega**2 * math.cos(omega * t)
            if branch:
                acc -= k * (s[0] - branch * D) + xi * s[1]
            return [s[1], acc]

        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", dense_output=True, **TIGHT)
        if branch:
            def force(t, sol=sol, branch=branch, D=D, k=k, xi=xi):
                x, v = sol.sol(t)
                return k * (x - branch * D) + xi * v
            grid = np.linspace(t0, t1, 401)
            values = force(grid)
            for sign in (1, -1):
                i = int(np.argmax(sign * values))
                lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, 400)]
                best = minimize_scalar(lambda t, s=sign: -s * force(t), bounds=(lo, hi),
                                       method="bounded", options={"xatol": 1e-12})
                value = max(sign * values[i], -best.fun) * sign
                least, greatest = min(least, value), max(greatest, value)
        else:
            least, greatest = min(least, 0.0), max(greatest, 0.0)
        dense = sol.sol
        first += quad(lambda t, dense=dense: dense(t)[0], t0, t1, epsabs=1e-14, limit=200)[0]
        second += quad(lambda t, dense=dense: dense(t)[0] ** 2, t0, t1, epsabs=1e-14,
                       limit=200)[0]
        y = sol.y[:, -1]
        if round(t1, 12) in events:
            y = np.array([events[round(t1, 12)][0], events[round(t1, 12)][1]])
    impacts = [abs(v) for t, x, v, old, new in ref["contact_events"] if new == -1 and old != -1]
    return times, len(impacts), max(impacts, default=0.0), (least, greatest), (first, second)


@pytest.mark.parametrize("omega, F", POINTS)
@pytest.mark.parametrize("integrator, tol", [("exact", 1e-9), ("rk4", 1e-5)])
def test_engineering_sums_agree_with_the_reference(omega, F, integrator, tol):
    z = settled(omega, F)
    times, impacts, speed, (least, greatest), (first, second) = reference_engineering(omega, F, z)
    run = recorded(omega, F, z, integrator)
    assert impacts > 0 and run.impacts[0] == impacts
    np.testing.assert_allclose(run.state_time[0], times, rtol=0, atol=tol * times.sum())
    assert run.impact_speed[0] == pytest.approx(speed, rel=tol)
    # the moments to 1e-7 (exact: the degree-7 rule on parts of at most one radian,
    # located.ENGINEERING_REACH) or tol of the record's length (x and x² are of order 1)
    moment_tol = max(tol, 1e-7) * times.sum()
    assert run.dte_moments[0, 0] == pytest.approx(first, abs=moment_tol)
    assert run.dte_moments[0, 1] == pytest.approx(second, abs=moment_tol)
    # F_m: the exact path's degree-7 interpolants (NUMERICS.md's bound, 1e-7 of the swing
    # at worst); RK4 at its steps (O(h²) between them)
    force_tol = 1e-8 if integrator == "exact" else 2e-4
    assert run.mesh_force_range[0, 0] == pytest.approx(least, abs=force_tol)
    assert run.mesh_force_range[0, 1] == pytest.approx(greatest, abs=force_tol)


def test_the_fields_are_the_shares_rates_and_rms_of_the_sums():
    """engineering_fields on records whose values are known by hand."""
    class Raw:
        state_time = np.array([[1.0, 1.0, 2.0, 0.0, 0.0]])
        impacts = np.array([3])
        impact_speed = np.array([0.5])
        dte_moments = np.array([[4.0 * 1.5, 4.0 * (1.5**2 + 0.2**2)]])  # mean 1.5, RMS 0.2
        mesh_force_range = np.array([[-0.1, 0.3]])
    out = engineering_fields(Raw, np.array([math.pi]), np.array([0.1]), np.array([KIND_PERIODIC]))
    np.testing.assert_allclose(out["state_share"][0], [0.25, 0.25, 0.5, 0, 0])
    assert out["impact_rate"][0] == pytest.approx(3 / (4.0 / 2.0))  # T = 2: two periods
    assert out["dte_rms"][0] == pytest.approx(0.2)
    assert out["dynamic_factor"][0] == pytest.approx(3.0)
    assert out["impact_speed"][0] == 0.5


def test_a_settled_point_gets_its_orbits_values_from_one_pass():
    """A staged map's settled point (it stops early) against the same point run fixed:
    the same shares, impact rate, RMS and force extremes, to the settling's tolerance."""
    from taichi_gear.analysis.runner import run_classified
    from taichi_gear.analysis.stages import run_staged
    points = point_array(np.array([0.6, 0.6]), np.array([0.1, 0.1]), 0.25, 1.0, 0.0)
    numerics = Numerics(integrator="exact")
    staged = run_staged(points, BASE, numerics)
    fixed = run_classified(points, BASE, numerics)
    assert staged.settled.all()
    for name in ("fm_max", "fm_min", "dte_rms", "impact_rate", "impact_speed", "state_share"):
        np.testing.assert_allclose(getattr(staged.classification, name),
                                   getattr(fixed.classification, name), rtol=1e-6, atol=1e-9)
