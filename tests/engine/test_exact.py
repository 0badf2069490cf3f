"""The exact integrator (closed-form pieces, MODEL.md §11; taichi_gear.engine.exact).

Checked against independent references: the DOP853 reference integrator of
tests/reference.py at its tightest tolerance (strobe points, crossings), a monodromy built
from the reference's own pieces with scipy's matrix exponential (Floquet multipliers), the
analytic free flight near a section line (crossings 10⁻³ apart in time), and the RK4 path
(chaotic points: TLE and 0-1 test within their sampling error).
"""

import math

import numpy as np
import pytest
import scipy.linalg
from reference import k_tables, reference_orbit

from taichi_gear.analysis.zero_one import zero_one_k
from taichi_gear.conventions import STATUS_HIT_OVERFLOW
from taichi_gear.engine.contract import W_EVENTS
from taichi_gear.engine.launch import Window, point_array, resolve_integrator, run_points
from taichi_gear.mesh.presets import mesh_tables
from taichi_gear.params import ModelParams, Numerics, ParameterError

BASE = ModelParams(omega=1.0, F=0.1, eps=0.25)
ZETA = 0.07
#: Periodic points of the piecewise model at ε = 0.25 (ω, F) with their period: codes
#: 1-1-1-1-1, 3-1-1-1-1, 1-1-0-1-0, 1-1-0-0-0 and 1-0-0-0-0 (MODEL.md §9's regions).
PERIODIC = [(0.6, 0.1, 1), (1.745, 0.13, 3), (2.0, 0.13, 1), (0.5, 0.13, 1), (0.2, 0.13, 1)]
TIGHT = {"rtol": 1e-13, "atol": 1e-14}


def settled(omega, F, periods=400):
    """A state on the attractor at t = mT (from x0 = 1, v0 = 0)."""
    raw = run_points(point_array(omega, F, 0.25, 1.0, 0.0), BASE,
                     Numerics(integrator="exact", transient=periods, record=64), max_hits=0)
    return raw.final_state[0]


def passes(omega, F, z, periods, integrator="exact", params=BASE, hits=4096):
    """``periods`` recorded periods from z at t = 0, crossings kept."""
    return run_points(point_array(omega, F, 0.25, z[0], z[1]), params,
                      Numerics(integrator=integrator, transient=0, record=max(periods, 2),
                               n_max=1), max_hits=hits, window=Window(0, periods, periods))


def product(maps):
    m = np.eye(2)
    for step in maps:
        m = step @ m
    return m


@pytest.mark.parametrize("omega, F, n", PERIODIC)
def test_strobe_points_and_crossings_agree_with_the_tight_reference(omega, F, n):
    z = settled(omega, F)
    ref = reference_orbit(omega, F, 0.25, x0=z[0], v0=z[1], n_periods=10, **TIGHT)
    run = passes(omega, F, z, 10)
    assert np.abs(run.strobe[0] - ref["strobe"][1:]).max() < 1e-11
    T = 2 * math.pi / omega
    for line, name in enumerate("pqrs"):
        cross = ref["crossings"][name]
        assert run.n_hits[0, line] == len(cross["t"])
        count = len(cross["t"])
        t = (run.hit_period[0, line, :count] + run.hit_phase[0, line, :count]) * T
        assert np.abs(t - cross["t"]).max(initial=0) < 1e-9
        assert np.abs(run.hit_v[0, line, :count] - cross["v"]).max(initial=0) < 1e-9
        assert np.array_equal(run.hit_direction[0, line, :count], cross["direction"])


def monodromy_from_reference_pieces(omega, F, z, n):
    """The n-period monodromy from the reference's pieces: expm of each piece's constant
    Jacobian [[0, 1], [−κ, −c]] over its duration, and at each contact event the saltation
    [[1, 0], [c⁻ − c⁺, 1]] (the spring force is zero on the surface x = ±D, so a⁺ − a⁻ is
    −(c⁺ − c⁻) v)."""
    ref = reference_orbit(omega, F, 0.25, x0=z[0], v0=z[1], n_periods=n, **TIGHT)
    k1, k2 = k_tables()
    stiffness = {0: k2, 1: k1}

    def jacobian(zone, branch):
        kap = stiffness[zone] if branch else 0.0
        damp = 2 * ZETA * math.sqrt(stiffness[zone]) if branch else 0.0
        return np.array([[0.0, 1.0], [-kap, -damp]]), damp

    events = {t for t, *_ in ref["contact_events"]}
    log = ref["branch_log"]
    end = n * 2 * math.pi / omega
    m = np.eye(2)
    for i, (t, zone, branch) in enumerate(log):
        if i and t in events and branch != log[i - 1][2]:
            m = np.array([[1.0, 0.0], [jacobian(zone, log[i - 1][2])[1]
                                       - jacobian(zone, branch)[1], 1.0]]) @ m
        t_next = log[i + 1][0] if i + 1 < len(log) else end
        m = scipy.linalg.expm(jacobian(zone, branch)[0] * (t_next - t)) @ m
    return m


@pytest.mark.parametrize("omega, F, n", PERIODIC)
def test_floquet_multipliers_agree_with_the_reference_pieces(omega, F, n):
    z = settled(omega, F)
    run = passes(omega, F, z, n)
    exact = product(run.monodromy[0, :n])
    reference = monodromy_from_reference_pieces(omega, F, z, n)
    assert np.abs(exact - reference).max() < 1e-10
    mu, mu_ref = (np.sort_complex(np.linalg.eigvals(m)) for m in (exact, reference))
    assert np.abs(mu - mu_ref).max() < 1e-10


def free_flight(line_value, beyond, maximum):
    """A start in the single-tooth zone (D = Ds) from which the free flight x0 + v0 t + F t²/2
    (ε = 0: no forcing) turns at line_value + beyond (a maximum) or line_value − beyond (a
    minimum), the turn 0.85 time units later: (ω, F, x0, v0, t_turn, x_turn)."""
    omega = 0.2
    F = -0.8 if maximum else 0.8
    x0 = 0.5 if maximum else -0.5
    x_turn = line_value + (beyond if maximum else -beyond)
    v0 = math.copysign(math.sqrt(2 * abs(F) * abs(x_turn - x0)), -F)
    return omega, F, x0, v0, -v0 / F, x_turn


@pytest.mark.parametrize("maximum", [True, False], ids=["maximum", "minimum"])
@pytest.mark.parametrize("integrator", ["exact", "rk4"])
def test_a_turn_1e7_beyond_a_line_crosses_it_twice_and_1e7_short_not_at_all(maximum,
                                                                             integrator):
    line = 2 if maximum else 3  # the lines x = Dd, −Dd: inside the free band of D = Ds
    level = BASE.Dd if maximum else -BASE.Dd
    split = BASE.eps_m - 1.0  # the single-tooth zone starts at this phase
    for beyond, crossings in ((1e-7, 2), (-1e-7, 0)):
        omega, F, x0, v0, t_turn, _ = free_flight(level, beyond, maximum)
        T = 2 * math.pi / omega
        assert t_turn < 0.3 * T * (2.0 - BASE.eps_m)  # well inside the zone
        raw = run_points(np.array([[omega, F, 0.0, x0, v0]]), BASE,
                         Numerics(integrator=integrator, transient=0, record=2, n_max=1,
                                  phase0=split), max_hits=64, window=Window(0, 1, 1))
        t = (raw.hit_phase[0, line, :raw.n_hits[0, line]] - split) % 1.0 * T
        near = t[np.abs(t - t_turn) < 0.05]
        assert near.size == crossings
        if crossings:  # x0 + v0 t + F t²/2 = level at t_turn ± sqrt(2·1e-7/|F|)
            half = math.sqrt(2 * 1e-7 / abs(F))
            assert 2 * half == pytest.approx(1e-3)  # the two crossings 10⁻³ apart
            tolerance = 1e-9 if integrator == "exact" else 1e-5
            assert np.abs(np.sort(near) - (t_turn + np.array([-half, half]))).max() < tolerance


def contact_turn(beyond):
    """A start at phase 0 (the double-tooth zone: D = Dd, k = k2) in drive-side contact
    whose first maximum, with ε = 0, lies ``beyond`` above the line Ds (inside the contact
    region x ≥ Dd): the start's velocity solved by brentq on the maximum that scipy's
    DOP853 finds (rtol 1e-13, an event on v = 0), independently of the closed form.
    Returns (ω, F, x0, v0, t_turn)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    omega, F, x0 = 0.2, 0.1, 0.87
    k2 = k_tables()[1]
    xi = 2 * ZETA * math.sqrt(k2)

    def turn(v0):
        top = solve_ivp(lambda t, y: [y[1], F - xi * y[1] - k2 * (y[0] - BASE.Dd)], (0, 10),
                        [x0, v0], method="DOP853", rtol=1e-13, atol=1e-14,
                        events=lambda t, y: y[1], dense_output=True)
        t_turn = top.t_events[0][0]
        return top.y_events[0][0][0], t_turn

    v0 = brentq(lambda v: turn(v)[0] - BASE.Ds - beyond, 0.0, 0.3, xtol=1e-15, rtol=1e-15)
    return omega, F, x0, v0, turn(v0)[1]


@pytest.mark.parametrize("integrator", ["exact", "rk4"])
def test_a_turn_in_contact_1e7_beyond_ds_crosses_it_twice_and_1e7_short_not_at_all(integrator):
    for beyond, crossings in ((1e-7, 2), (-1e-7, 0)):
        omega, F, x0, v0, t_turn = contact_turn(beyond)
        T = 2 * math.pi / omega
        assert t_turn < 0.5 * T * (BASE.eps_m - 1.0)  # inside the double-tooth zone
        raw = run_points(np.array([[omega, F, 0.0, x0, v0]]), BASE,
                         Numerics(integrator=integrator, transient=0, record=2, n_max=1),
                         max_hits=64, window=Window(0, 1, 1))
        t = raw.hit_phase[0, 0, :raw.n_hits[0, 0]] * T  # line 0: x = Ds
        near = t[np.abs(t - t_turn) < 0.5]
        assert near.size == crossings, (beyond, t, t_turn)


def test_chaotic_points_have_the_same_tle_and_0_1_statistic_on_both_integrators():
    omega, F = 1.05, 0.13  # chaos (MODEL.md §9, point E)
    windows = 8
    points = point_array(np.full(windows, omega), F, 0.25, np.linspace(0.9, 1.1, windows), 0.0)
    stats = {}
    for integrator in ("exact", "rk4"):
        raw = run_points(points, BASE, Numerics(integrator=integrator, transient=300,
                                                record=600), max_hits=0)
        stats[integrator] = (raw.tle, zero_one_k(raw.strobe[:, :, 0]))
    for a, b in zip(stats["exact"], stats["rk4"]):
        spread = math.hypot(a.std(ddof=1), b.std(ddof=1)) / math.sqrt(windows)
        assert abs(a.mean() - b.mean()) < 4 * spread + 1e-12
    assert stats["exact"][0].min() > 0.01  # chaos on both
    assert stats["rk4"][0].min() > 0.01


RECORDS = ("strobe", "hit_phase", "hit_v", "n_hits", "counts", "counts_at", "tle",
           "monodromy", "nearest", "graze", "status", "final_state", "work")


def test_results_do_not_depend_on_the_lane_count():
    w, F = np.meshgrid(np.linspace(0.4, 2.0, 7), np.linspace(0.05, 0.2, 13))
    points = point_array(w, F, 0.25, 1.0, 0.0)
    numerics = Numerics(integrator="exact", transient=50, record=64)
    one, *others = (run_points(points, BASE, numerics, max_hits=16, lanes=lanes)
                    for lanes in (1, 4, 8))  # 4: the exact integrator's own on a CPU
    for other in others:
        for name in RECORDS:
            assert np.array_equal(getattr(one, name), getattr(other, name),
                                  equal_nan=True), name
    assert np.all(one.work[:, W_EVENTS] > 0)


def test_a_map_s_counts_without_the_records_walk_are_those_the_walk_finds():
    """A map's kernel (no hits kept, no grazing records) takes a piece that reaches no
    section line but those on its contact surfaces without the records walk, its event's
    crossing alone; the kernel that keeps hits walks every piece. Both give the same
    motion, counts and window counters, over every line, on a plane whose motions cross
    the other zone's lines in free flight and in contact."""
    w, F = np.meshgrid(np.linspace(0.3, 2.2, 12), np.linspace(0.02, 0.2, 10))
    points = point_array(w, F, 0.25, 1.0, 0.0)
    numerics = Numerics(integrator="exact", transient=40, record=64)
    counted, walked = (run_points(points, BASE, numerics, max_hits=hits) for hits in (0, 8))
    for name in ("strobe", "counts", "counts_at", "tle", "monodromy", "final_state",
                 "n_hits"):
        assert np.array_equal(getattr(counted, name), getattr(walked, name),
                              equal_nan=True), name
    # the same status bits but the full hit buffers of the kernel that keeps 8 a line
    assert np.array_equal(counted.status, walked.status & ~STATUS_HIT_OVERFLOW)
    lines = walked.n_hits.sum(axis=0)
    assert np.all(lines > 0), lines  # every line crossed somewhere on the plane
    # fewer closed-form evaluations where the walk was skipped
    assert counted.work[:, 1].sum() < walked.work[:, 1].sum()


def test_a_run_without_lyapunov_is_the_kernel_without_the_tangent_s(monkeypatch):
    """The exact integrator compiles its tangent map into every variant (one variant fewer
    a command); without Lyapunov the records are those of a kernel compiled without it."""
    from taichi_gear.engine.exact import ExactPieces

    w, F = np.meshgrid(np.linspace(0.4, 2.0, 5), np.linspace(0.05, 0.2, 7))
    points = point_array(w, F, 0.25, 1.0, 0.0)
    numerics = Numerics(integrator="exact", transient=40, record=64, lyapunov=False)
    shared = run_points(points, BASE, numerics, max_hits=8)
    monkeypatch.setattr(ExactPieces, "always_tangent", False)
    own = run_points(points, BASE, numerics, max_hits=8)
    for name in RECORDS:
        assert np.array_equal(getattr(shared, name), getattr(own, name), equal_nan=True), name
    assert np.all(np.isnan(shared.tle)) and np.all(np.isnan(shared.monodromy))


def test_passes_of_their_own_periods_compiled_always_are_the_kernel_without_the_check(
        monkeypatch):
    """The exact integrator compiles each point's own period count into every variant (a
    staged map's runs and its settling passes share one); a run of all its periods gives
    the records of a kernel compiled without the check."""
    from taichi_gear.engine.exact import ExactPieces

    w, F = np.meshgrid(np.linspace(0.4, 2.0, 5), np.linspace(0.05, 0.2, 7))
    points = point_array(w, F, 0.25, 1.0, 0.0)
    numerics = Numerics(integrator="exact", transient=40, record=64)
    shared = run_points(points, BASE, numerics, max_hits=0)
    monkeypatch.setattr(ExactPieces, "always_own_periods", False)
    own = run_points(points, BASE, numerics, max_hits=0)
    for name in RECORDS:
        assert np.array_equal(getattr(shared, name), getattr(own, name), equal_nan=True), name


def test_a_staged_exact_map_compiles_one_kernel_variant(monkeypatch):
    """Its stages, settling Newton passes and final run all launch one variant: each
    variant a command compiles or loads costs it about a second (PERFORMANCE.md)."""
    from taichi_gear.axes import parse_axis
    from taichi_gear.engine import launch
    from taichi_gear.jobs.maps import behaviour_map

    seen, variant = set(), launch._variant
    monkeypatch.setattr(launch, "_variant", lambda *a, **k: seen.add(variant(*a, **k))
                        or variant(*a, **k))
    result = behaviour_map(parse_axis("omega:1.6:2.0:6"), parse_axis("F:0.1:0.2:4"),
                           fixed={"eps": 0.25}, integrator="exact")
    assert result.settled.any() and len(seen) == 1, seen


def test_orbits_solved_without_their_grazing_functions_are_the_same_orbits():
    """A map's settling shoots without the grazing test functions (the map's kernel
    variant): the same orbits, codes and multipliers, the grazing functions NaN."""
    from taichi_gear.analysis.orbits import solve_orbits

    starts = np.array([settled(w, F) for w, F, _ in PERIODIC])
    points = point_array([w for w, _, _ in PERIODIC], [F for _, F, _ in PERIODIC], 0.25,
                         starts[:, 0], starts[:, 1])
    n = [k for _, _, k in PERIODIC]
    numerics = Numerics(integrator="exact")
    full, bare = (solve_orbits(points, n, BASE, numerics, grazing=g) for g in (True, False))
    assert full.converged.all() and bare.converged.all()
    np.testing.assert_allclose(bare.strobe[:, 0], full.strobe[:, 0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(bare.floquet, full.floquet, rtol=0, atol=1e-12)
    assert list(bare.code) == list(full.code)
    assert np.all(np.isfinite(full.grazing)) and np.all(np.isnan(bare.grazing))


def test_exact_tiles_hold_the_points_of_rk4_s_work_and_batch_tiles_stay_as_planned():
    from taichi_gear.analysis.runner import (
        CPU_TILE_STEPS,
        EXACT_PERIOD_STEPS,
        fixed_tile_size,
        tile_size,
    )

    exact, rk4 = Numerics(integrator="exact"), Numerics(integrator="rk4")
    periods = exact.transient + exact.record
    assert tile_size(exact, 0.2, 0) > 4 * tile_size(rk4, 0.2, 0)
    assert tile_size(exact, 0.2, 0) * periods * EXACT_PERIOD_STEPS <= CPU_TILE_STEPS
    # a batch's tiles are counted in RK4 steps for either integrator (resumable as planned)
    assert fixed_tile_size(exact, 0.2) == fixed_tile_size(rk4, 0.2)


def test_auto_takes_exact_on_piecewise_tables_and_rk4_on_the_paper_tables():
    auto = Numerics()
    for model in ("five-state", "traditional"):
        params = BASE.replace(model=model)
        assert resolve_integrator(auto, mesh_tables(params)) == "exact"
    for switches in ({"backlash": "constant"}, {"free_damping": "on"}):
        assert resolve_integrator(auto, mesh_tables(BASE.replace(**switches))) == "exact"
    paper = mesh_tables(BASE.replace(preset="paper"))
    assert resolve_integrator(auto, paper) == "rk4"
    assert resolve_integrator(Numerics(integrator="rk4"), mesh_tables(BASE)) == "rk4"
    with pytest.raises(ParameterError, match="integrator=exact.*vary inside a zone"):
        resolve_integrator(Numerics(integrator="exact"), paper)
    undamped = mesh_tables(BASE.replace(zeta=0.0))
    assert resolve_integrator(auto, undamped) == "rk4"


def test_exact_runs_the_traditional_model_as_the_reference_does():
    params = BASE.replace(model="traditional")
    omega, F = 1.2, 0.1
    raw = run_points(point_array(omega, F, 0.25, 1.0, 0.0), params,
                     Numerics(integrator="exact", transient=0, record=8, n_max=1),
                     max_hits=0, window=Window(0, 8, 8))
    ref = reference_orbit(omega, F, 0.25, x0=1.0, v0=0.0, n_periods=8, model="traditional",
                          **TIGHT)
    assert np.abs(raw.strobe[0] - ref["strobe"][1:]).max() < 1e-11


def test_stiffness_tables_of_the_reference_are_the_presets():
    """The reference's k1, k2 are the piecewise preset's (the monodromy test uses them)."""
    tables = mesh_tables(BASE)
    k1, k2 = k_tables()
    assert tables.k_drive[1, 0] == pytest.approx(k1, rel=1e-15)
    assert tables.k_drive[0, 0] == pytest.approx(k2, rel=1e-15)
