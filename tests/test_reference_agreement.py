"""The kernel against the independent event-located reference integrator (tests/reference.py).

Both start from the same initial state; the reference integrates only smooth pieces with
scipy's DOP853 at rtol 1e-12 and stops exactly at every contact line and zone switch.
"""

import numpy as np
import pytest
from engine import run
from reference import reference_orbit

from taichi_gear.classify import KIND_PERIODIC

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
    T = 2 * np.pi / omega
    blocks = 60 // n
    t_to = periods * T
    t_from = t_to - blocks * n * T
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


def state_entries(ref, omega, eps_m, periods, t_from, t_to):
    """Entries into the states p, q, r, s count under the events convention (MODEL.md §5.1)
    in [t_from, t_to), from the reference's branch changes (contact events and zone-switch
    changes) and its zone switches (which move a back-side contact between the single- and
    double-tooth states with no branch change)."""
    T = 2 * np.pi / omega
    items = [(m * T, 0, 0) for m in range(periods + 1)]                # → double zone
    items += [((m + eps_m - 1) * T, 0, 1) for m in range(periods)]      # → single zone
    items += [(t, 1, new) for t, _, _, _, new in ref["contact_events"]]
    items += [(e[0], 1, e[-1]) for e in ref["zone_switch_events"]]
    zone, branch = 0, 1  # x0 = 1 ≥ Dd: double-tooth drive-side contact at t = 0

    def state():  # the five states of MODEL.md §3; "disengaged" is one state in both zones
        if branch == 0:
            return "disengaged"
        return ("single" if zone == 1 else "double") + ("-drive" if branch == 1 else "-back")

    counter = {"single-back": "q", "double-back": "s"}
    counts = dict.fromkeys("pqrs", 0)
    current = state()
    for t, kind, value in sorted(items):
        if kind == 0:
            zone = value
        else:
            branch = value
        new = state()
        if new != current and t_from <= t < t_to:
            if new == "disengaged":
                counts["p" if zone == 1 else "r"] += 1
            elif new in counter:
                counts[counter[new]] += 1
        current = new
    return np.array([counts[k] for k in "pqrs"])


@pytest.mark.parametrize("omega, F, eps", [(2.2, 0.02, 0.1), (1.8, 0.02, 0.25)])
def test_events_convention_counts_state_entries_like_reference(omega, F, eps):
    """Under the events convention the teeth also disengage at the double→single zone
    switch with no line crossed, and a crossing of Ds in the double zone is no
    disengagement; the counts equal the reference's state entries per n periods."""
    _, cls, _ = run(omega, F, eps, lyapunov=False, counting="events")
    n = int(cls.n[0])
    assert n > 0, cls.code[0]
    periods = 200
    ref = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods)
    T = 2 * np.pi / omega
    blocks = 60 // n
    t_to = periods * T
    t_from = t_to - blocks * n * T
    assert any(t_from <= e[0] < t_to for e in ref["zone_switch_events"])
    expected = state_entries(ref, omega, 1.594988, periods, t_from, t_to) / blocks
    np.testing.assert_array_equal(cls.pqrs[0], expected)
    _, by_sections, _ = run(omega, F, eps, lyapunov=False)
    assert list(by_sections.pqrs[0]) != list(cls.pqrs[0])  # the conventions differ here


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
                        steps_per_period=s, n_max=8)
        errors.append(np.abs(raw.strobe[0] - ref["strobe"][1:]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.6), (errors, orders)
