"""The kernel against the independent event-located reference integrator (tests/reference.py).

Both start from the same initial state; the reference integrates only smooth pieces with
scipy's DOP853 at rtol 1e-12 and stops exactly at every contact line and zone switch, also
at contacts, separations and line crossings shorter than its own solver steps.
"""

import numpy as np
import pytest
from kernel_runs import run
from reference import reference_orbit
from scipy.optimize import brentq

from taichi_gear.conventions import KIND_PERIODIC

# (ω, F, ε, mesh periods): periodic attractors spread over ω ∈ [0.1, 3] with several codes
PERIODIC_CASES = [
    (0.1, 0.1, 0.25, 80),
    (0.25, 0.15, 0.25, 100),
    (0.5, 0.1, 0.25, 150),
    (0.8, 0.15, 0.25, 200),
    (1.2, 0.2, 0.1, 200),
    (1.8, 0.1, 0.25, 200),
    (2.4, 0.1, 0.25, 200),
    (3.0, 0.1, 0.25, 200),
]


def back_side_crossings(ref, section, t_from, t_to):
    c = ref["crossings"][section]
    keep = (c["direction"] < 0) & (c["t"] >= t_from) & (c["t"] < t_to)
    return int(np.count_nonzero(keep))


@pytest.mark.parametrize("omega, F, eps, periods", PERIODIC_CASES)
def test_strobe_points_of_periodic_orbits_agree_with_reference_to_1e6(omega, F, eps, periods):
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods)
    raw, _, _ = run(omega, F, eps, transient=0, record=periods, lyapunov=False)
    error = np.abs(raw.strobe[0] - ref["strobe"][1:]).max(axis=1)
    # the last 20 strobe points lie on the attractor (checked periodic below)
    assert error[-20:].max() < 1e-6, error[-20:].max()
    _, cls, _ = run(omega, F, eps, lyapunov=False)  # default numerics: 500 + 100 periods
    assert cls.kind[0] == KIND_PERIODIC, cls.code[0]


@pytest.mark.parametrize("omega, F, eps, periods", PERIODIC_CASES[1::2])
def test_code_matches_crossings_counted_on_reference_orbit(omega, F, eps, periods):
    """p, q, r, s of the kernel's code equal the reference's back-side crossings of
    Ds, −Ds, Dd, −Dd per n periods, counted over the last 60 periods of its orbit."""
    _, cls, _ = run(omega, F, eps, lyapunov=False)
    n = int(cls.n[0])
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods)
    blocks = 60 // n
    t_to = periods * 2 * np.pi / omega
    t_from = period_start(ref, periods - blocks * n)
    counted = [back_side_crossings(ref, s, t_from, t_to) / blocks for s in "pqrs"]
    assert list(cls.pqrs[0]) == counted, (cls.code[0], counted)


def test_section_crossings_agree_with_reference_in_time_and_velocity():
    omega, F, eps, periods = 1.8, 0.1, 0.25, 60
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods)
    raw, _, _ = run(omega, F, eps, transient=0, record=periods, lyapunov=False, n_max=8)
    T = 2 * np.pi / omega
    for i, section in enumerate("pqrs"):
        k = raw.n_hits[0, i]
        rc = ref["crossings"][section]
        assert k == rc["t"].size > 0
        t = (raw.hit_period[0, i, :k] + raw.hit_phase[0, i, :k]) * T
        np.testing.assert_allclose(t, rc["t"], atol=1e-6, rtol=0)
        np.testing.assert_allclose(raw.hit_v[0, i, :k], rc["v"], atol=1e-6, rtol=0)
        np.testing.assert_array_equal(raw.hit_direction[0, i, :k], rc["direction"])


def period_start(ref, m):
    """Start time of mesh period m exactly as the reference switched zones there."""
    return [t for t, zone in ref["zone_switches"] if zone == 0][m]


def state_entries(ref, t_from, t_to=np.inf, only_at_zone_switches=False):
    """Entries into the states p, q, r, s count under the events convention (MODEL.md §5.1)
    in [t_from, t_to), from the reference's chronological branch log: an entry at the start
    of every zone interval (at the reference's own switch times, where a back-side contact
    also moves between the single- and double-tooth states with no branch change) and one
    after every contact-line crossing.  Log entries sharing a time stamp (a zone switch and
    the branch change it causes, a zero-length contact) are applied together before the
    state is evaluated: a state that lasts no time is never entered.  Optionally count only
    the entries made at a zone switch."""
    switches = {t for t, _ in ref["zone_switches"]}
    at = {}  # time stamp -> (zone, branch) after all entries with that stamp (log is sorted)
    for t, zone, branch in ref["branch_log"]:
        at[t] = (zone, branch)

    def state(zone, branch):  # the five states of MODEL.md §3; "disengaged" is one state
        if branch == 0:
            return "disengaged"
        return ("single" if zone == 1 else "double") + ("-drive" if branch == 1 else "-back")

    counter = {"single-back": "q", "double-back": "s"}
    counts = dict.fromkeys("pqrs", 0)
    current = None
    for t, (zone, branch) in at.items():
        new = state(zone, branch)
        counted = not only_at_zone_switches or t in switches
        if current is not None and new != current and t_from <= t < t_to and counted:
            if new == "disengaged":
                counts["p" if zone == 1 else "r"] += 1
            elif new in counter:
                counts[counter[new]] += 1
        current = new
    return np.array([counts[k] for k in "pqrs"])


@pytest.mark.parametrize("omega, F, eps, model_kw, periods", [
    (2.2, 0.02, 0.1, {}, 200),
    (1.8, 0.02, 0.25, {}, 200),
    # Dd = 0: no free band in the double zone, so the single→double switch itself puts a
    # free orbit into double-tooth contact (s) and the double→single switch frees it (p)
    (0.6, 0.1, 0.25, {"Ds": 0.5, "Dd": 0.0}, 100),
    # ... and here the single→double switch moves a back-side contact into the double-tooth
    # state (s) at the first instant of the counting window
    (1.0, 0.05, 0.5, {"Ds": 0.5, "Dd": 0.0}, 120),
])
def test_events_convention_counts_state_entries_like_reference(omega, F, eps, model_kw,
                                                               periods):
    """Under the events convention the teeth also disengage at the double→single zone
    switch with no line crossed, and a crossing of Ds in the double zone is no
    disengagement; the counts equal the reference's state entries per n periods."""
    _, cls, _ = run(omega, F, eps, lyapunov=False, counting="events", model_kw=model_kw)
    n = int(cls.n[0])
    assert n > 0, cls.code[0]
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods, **model_kw)
    blocks = 60 // n
    t_from = period_start(ref, periods - blocks * n)
    assert state_entries(ref, t_from, only_at_zone_switches=True).sum() > 0
    expected = state_entries(ref, t_from) / blocks
    np.testing.assert_array_equal(cls.pqrs[0], expected)
    _, by_sections, _ = run(omega, F, eps, lyapunov=False, model_kw=model_kw)
    assert list(by_sections.pqrs[0]) != list(cls.pqrs[0])  # the conventions differ here


@pytest.mark.parametrize("omega, F, eps, model_kw, periods", [
    (2.2, 0.02, 0.1, {}, 20),      # back-side contact freed at the double→single switch
    (2.7, 0.15, 0.8, {}, 40),
    (1.0, 0.05, 0.5, {"Ds": 0.5, "Dd": 0.0}, 40),
    (1.2, 0.1, 0.25, {"Ds": 0.5, "Dd": 0.0}, 40),
])
def test_state_entry_and_crossing_counters_over_a_transient_equal_reference(
        omega, F, eps, model_kw, periods):
    """The kernel's raw counters over a whole run from t = 0 (transient included): state
    entries (events convention) and back-side crossings of each line, against the
    reference orbit's.  At these points zone switches change the contact state, also on
    the back side, where a helper that looked at the state between a switch and the branch
    change it causes would count a single-tooth back-side entry that never happens."""
    raw, _, _ = run(omega, F, eps, transient=0, record=periods, n_max=1, lyapunov=False,
                    history_periods=0, model_kw=model_kw)
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods, **model_kw)
    assert np.abs(raw.strobe[0] - ref["strobe"][1:]).max() < 1e-5
    assert any(old == -1 for _, _, _, old, _ in ref["zone_switch_events"])  # back side freed
    np.testing.assert_array_equal(raw.counts[0, 4:], state_entries(ref, 0.0))
    t_end = periods * 2 * np.pi / omega
    crossings = [back_side_crossings(ref, s, 0.0, t_end) for s in "pqrs"]
    np.testing.assert_array_equal(raw.counts[0, :4], crossings)


def test_reference_catches_a_contact_shorter_than_its_solver_steps():
    """ω = 2.4, F = 0.05, ε = 0.6: at t ≈ 137.45 free flight touches x = Dd for 0.025,
    inside one step of the reference's solver; missing it (as a reference that sees events
    only between its own steps does) moves the strobe points by ~1e-5."""
    omega, F, eps, periods = 2.4, 0.05, 0.6, 150
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods)
    brief = [(t, new) for t, _, _, _, new in ref["contact_events"] if 137.44 < t < 137.48]
    assert [new for _, new in brief] == [1, 0]
    assert brief[1][0] - brief[0][0] == pytest.approx(0.0247, abs=5e-4)  # measured 2.9e-5
    raw, _, _ = run(omega, F, eps, transient=0, record=periods, lyapunov=False, n_max=8)
    assert np.abs(raw.strobe[0] - ref["strobe"][1:]).max() < 1e-6
    assert list(raw.n_hits[0]) == [ref["crossings"][s]["t"].size for s in "pqrs"]


def _free_flight(omega, F, eps, t_peak, x_peak):
    """Free motion x'' = F + ε ω² cos ωt with its maximum x_peak at t_peak: (x0, v0, x(t))."""
    def x_of(t):
        return F * t ** 2 / 2 + eps * (1 - np.cos(omega * t))
    v0 = -(F * t_peak + eps * omega * np.sin(omega * t_peak))
    x0 = x_peak - v0 * t_peak - x_of(t_peak)
    return x0, v0, lambda t: x0 + v0 * t + x_of(t)


@pytest.mark.parametrize("depth", [1e-8, 1e-6, 1e-4])
def test_reference_catches_brief_excursions_inside_one_solver_step(depth):
    """Free flight with a maximum just beyond a line, from an analytic solution: the
    excursion lasts ~sqrt(8·depth/|x''|) (down to 1e-3), far shorter than the solver's
    steps, yet both crossings are found where the analytic motion has them.
    (a) x = Dd in the single-tooth zone, a recording line there: two r crossings, no
    contact; (b) x = Dd in the double-tooth zone, a contact line: a brief contact."""
    omega, F, eps, Dd = 1.0, 0.05, 0.25, 0.79
    for t_peak, zone in ((4.2, "single"), (3.0, "double")):
        x0, v0, x = _free_flight(omega, F, eps, t_peak, Dd + depth)
        ref = reference_orbit(omega, F, eps, x0=x0, v0=v0, n_periods=1)
        c = ref["crossings"]["r"]
        near = np.abs(c["t"] - t_peak) < 0.2
        assert list(c["direction"][near]) == [1, -1], zone
        # where the analytic motion is on the line (|v| ~ sqrt(2·depth·|x''|) there, so the
        # crossing time is known to ~1e-13/|v| only)
        assert abs(x(c["t"][near][0]) - Dd) < 5e-12  # measured 4.7e-13
        t_in = brentq(lambda t, x=x: x(t) - Dd, t_peak - 0.2, t_peak)
        assert c["t"][near][0] == pytest.approx(t_in, abs=1e-7)
        contacts = [e for e in ref["contact_events"] if abs(e[0] - t_peak) < 0.2]
        if zone == "single":
            assert abs(x(c["t"][near][1]) - Dd) < 5e-12  # measured 3.6e-13
            assert contacts == []
        else:
            assert [(old, new) for _, _, _, old, new in contacts] == [(0, 1), (1, 0)]


def test_traditional_model_agrees_with_reference():
    omega, F, eps, periods = 0.8, 0.1, 0.25, 150
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods, model="traditional")
    raw, _, _ = run(omega, F, eps, transient=0, record=periods, lyapunov=False,
                    model_kw={"model": "traditional"})
    error = np.abs(raw.strobe[0] - ref["strobe"][1:]).max(axis=1)
    assert error.max() < 1e-6


@pytest.mark.parametrize("omega, F, eps, steps", [
    (0.6, 0.1, 0.25, (256, 512, 1024)),
    (1.8, 0.1, 0.25, (64, 128, 256)),
])
def test_doubling_steps_per_period_converges_at_fourth_order(omega, F, eps, steps):
    """Located contact events keep classical RK4 at order 4 despite the kinks at ±D."""
    periods = 30
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods)
    errors = []
    for s in steps:
        raw, _, _ = run(omega, F, eps, transient=0, record=periods, lyapunov=False,
                        steps_per_period=s, n_max=8, integrator="rk4")
        errors.append(np.abs(raw.strobe[0] - ref["strobe"][1:]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.6), (errors, orders)


def test_the_reference_code_table_is_the_one_its_generator_writes():
    """tests/data/code_reference.json holds every point of make_code_reference.POINTS with
    its parameters, and recomputing one of them (the quickest) gives its stored code."""
    import json

    import make_code_reference as make

    stored = json.loads(make.OUT.read_text())
    assert (stored["record"], stored["n_max"], stored["tol"]) == (make.RECORD, make.N_MAX,
                                                                  make.TOL)
    assert list(stored["points"]) == list(make.POINTS)
    for name, point in make.POINTS.items():
        entry = stored["points"][name]
        for key, value in point.items():
            assert entry[key] == value, (name, key)
    name = "omega 3.0, F 0.1"
    assert make.reference_code((name, make.POINTS[name]))[1] == stored["points"][name]
