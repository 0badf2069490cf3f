"""The exact integrator for piecewise tables: closed-form pieces (MODEL.md §11).

Where every table is constant in each zone (k_d = k_k, ξ, D per zone, h = 1: the
``piecewise`` preset with every model switch), the motion between two events is a damped
oscillator under a harmonic force (contact) or a free mass under it (teeth apart), known in
closed form. This scheme replaces the engine's RK4 grid step (``contract.Variant.scheme``);
the kernel loop, zone switches, strobe points, history and records are the engine's own.

A grid step of length h in one zone, per lane:

* **Whole, by the propagator.** With u = x − x_p (x_p the particular solution),
  (u, u')(h) = Φ(h) (u, u')(0), Φ the fundamental matrix of the branch, cached per lane and
  zone (its exponential, cosine and sine are computed once per run). The step is taken
  whole where no contact surface can be crossed in it: the cubic Hermite interpolant of
  the exact end values, widened by its error bound max|x⁗| h⁴/384, stays clear of the
  branch's surfaces; in the recorded window the same enclosure between the section lines
  (or x provably monotone where crossings are only counted) leaves its records to the
  plain count; see NUMERICS.md, "The exact integrator".
* **Located, one lane at a time** (engine.located). Where a contact surface may be
  crossed, the step is cut left to right into intervals on which x is provably split into
  at most three monotone parts (the sign tests of ``keeps_sign`` on v, x'' and x‴ with
  the closed form's derivative bounds), every turning point and crossing located on the
  closed form by safeguarded Newton, to rounding. The first crossing of a contact surface
  ends the piece: the state is put on the surface, the tangent map goes through the
  saltation matrix, and a new piece starts on the other branch. Only the surfaces decide
  the motion; the section lines, turning points, history samples and extremes are taken
  afterwards, read-only, on the pieces (also of a step taken whole), so that a map, a
  sweep and a trajectory of one point give the same motion bit for bit.

The tangent map of each piece is Φ itself, so the monodromy and the TLE are exact too.
"""

import taichi as ti

from taichi_gear.conventions import BRANCH_FREE

from .closed_form import (
    HERMITE_ERROR,
    LANE,
    ROUNDING_MARGIN,
    bernstein_extremes,
    bernstein_hull,
    contact_propagator,
    derivative_bounds,
    derived_state,
    force_bernstein,
    free_propagator,
    higher_derivatives,
    hull,
    model_acceleration,
    new_piece,
    piece_moments,
    surfaces_clear,
    trig_amplitudes,
)
from .contract import W_EVALUATIONS, W_EVENTS, W_WHOLE
from .lanes import (
    LANE_CHOICES,
    any_lane,
    block_type,
    lane_value,
    lanes_like,
    lnot,
    mask_like,
)
from .located import ENGINEERING_REACH, HISTORY_SAMPLES, located_step
from .mesh_lookup import Q_D, Q_K_DRIVE, Q_XI_DRIVE, TWO_PI, stage_value
from .record import (
    add_contact_damping_rate,
    add_dte_moments,
    add_state_time,
    count_plain_crossings,
    note_mesh_force,
    side_band,
)

#: The cache of a lane, per zone z (0 double, 1 single): the contact branch's fundamental
#: matrix over the zone's grid step (c00 … c11), the free branch's (f01, f11; its first
#: column is (1, 0)), and the free branch's response to a unit load from rest (g1:
#: displacement, g2: velocity); the constants of the zone's pieces, which stay as they are
#: in a run: the forcing's particular solution R, S in contact (rc, sc) and apart (rf, sf)
#: with their amplitudes √(R² + S²) (mc, mf), F/κ (fk), 1/β (ib) and √κ (rk).
PROPAGATOR_NAMES = ("c00", "c01", "c10", "c11", "f01", "f11", "g1", "g2")
CONSTANT_NAMES = ("rc", "sc", "mc", "rf", "sf", "mf", "fk", "ib", "rk")
CACHE_NAMES = PROPAGATOR_NAMES + CONSTANT_NAMES
EXACT_F64 = tuple(f"{name}_{z}" for z in (0, 1) for name in CACHE_NAMES)
#: The step width each zone's cache was computed for (shared by the block's lanes).
EXACT_SCALARS = ("cache_dphi_0", "cache_dphi_1")
#: Work counters per lane (contract.W_* columns of the ``work`` buffer).
EXACT_I32 = ("n_whole", "n_evaluations", "n_events")

EXACT_BLOCK_TYPES = {lanes: block_type(lanes, EXACT_F64, EXACT_I32, EXACT_SCALARS)
                     for lanes in LANE_CHOICES}


# ---------------------------------------------------------------- the grid step


@ti.func
def zone_cache_values(s: ti.template(), step: ti.template(), kz, xi, c0):
    """The cache of the step's zone over its width, in every lane, in CACHE_NAMES order
    (the exponentials, cosines, sines, divisions and roots once per run and zone, not per
    step; the same numbers as new_piece's)."""
    sig = 0.5 * (c0 + xi)
    beta = ti.sqrt(kz - sig * sig)
    c00, c01, c10, c11 = contact_propagator(kz, sig, beta, step.dt)
    f01, f11, g1, g2 = free_propagator(c0, step.dt)
    rc, sc = trig_amplitudes(kz, c0 + xi, s.omega, s.eps_omega2)
    rf, sf = trig_amplitudes(0.0, c0 + 0.0, s.omega, s.eps_omega2)
    return (c00, c01, c10, c11, f01, f11, g1, g2, rc, sc, ti.sqrt(rc * rc + sc * sc), rf, sf,
            ti.sqrt(rf * rf + sf * sf), s.F / kz, lanes_like(s.x, 1.0 / beta),
            lanes_like(s.x, ti.sqrt(kz)))


@ti.func
def zone_cache(s: ti.template(), step: ti.template(), kz, xi, c0):
    """The cache of the step's zone (filled where its width is new), in CACHE_NAMES
    order."""
    if step.zone == 0:
        if s.cache_dphi_0 != step.dphi:
            values = zone_cache_values(s, step, kz, xi, c0)
            (s.c00_0, s.c01_0, s.c10_0, s.c11_0, s.f01_0, s.f11_0, s.g1_0, s.g2_0, s.rc_0,
             s.sc_0, s.mc_0, s.rf_0, s.sf_0, s.mf_0, s.fk_0, s.ib_0, s.rk_0) = values
            s.cache_dphi_0 = step.dphi
    elif s.cache_dphi_1 != step.dphi:
        values = zone_cache_values(s, step, kz, xi, c0)
        (s.c00_1, s.c01_1, s.c10_1, s.c11_1, s.f01_1, s.f11_1, s.g1_1, s.g2_1, s.rc_1,
         s.sc_1, s.mc_1, s.rf_1, s.sf_1, s.mf_1, s.fk_1, s.ib_1, s.rk_1) = values
        s.cache_dphi_1 = step.dphi
    single = step.zone != 0
    return (ti.select(single, s.c00_1, s.c00_0), ti.select(single, s.c01_1, s.c01_0),
            ti.select(single, s.c10_1, s.c10_0), ti.select(single, s.c11_1, s.c11_0),
            ti.select(single, s.f01_1, s.f01_0), ti.select(single, s.f11_1, s.f11_0),
            ti.select(single, s.g1_1, s.g1_0), ti.select(single, s.g2_1, s.g2_0),
            ti.select(single, s.rc_1, s.rc_0), ti.select(single, s.sc_1, s.sc_0),
            ti.select(single, s.mc_1, s.mc_0), ti.select(single, s.rf_1, s.rf_0),
            ti.select(single, s.sf_1, s.sf_0), ti.select(single, s.mf_1, s.mf_0),
            ti.select(single, s.fk_1, s.fk_0), ti.select(single, s.ib_1, s.ib_0),
            ti.select(single, s.rk_1, s.rk_0))


@ti.func
def lines_clear(s: ti.template(), k: ti.template(), lo, hi, monotone):
    """Per lane, whether a whole step whose x stays in [lo, hi] needs no records beyond
    the plain count (record.count_plain_crossings): x stays between the section lines
    around it, or moves monotonically where crossings are only counted (maps); and, where
    every turning point's x is recorded (``grazing``), x is monotone; and no extremes are
    taken between the nodes (``diagnostics``)."""
    clear = ((lo >= s.band_lo) & (hi < s.band_hi)) | (monotone & (k.run.keep_hits == 0))
    if ti.static(k.variant.grazing):
        clear = clear & monotone
    if ti.static(k.variant.diagnostics):
        clear = lnot(mask_like(s.alive, True))
    return clear


@ti.func
def propagate_tangent(s: ti.template(), mask, p00, p01, p10, p11):
    """The tangent matrix Φ ← P Φ in the lanes of mask, P the step's propagator (the
    monodromy of a whole step is the propagator itself: the motion is linear in x, v)."""
    n00 = p00 * s.phi00 + p01 * s.phi10
    n01 = p00 * s.phi01 + p01 * s.phi11
    n10 = p10 * s.phi00 + p11 * s.phi10
    n11 = p10 * s.phi01 + p11 * s.phi11
    s.phi00 = ti.select(mask, n00, s.phi00)
    s.phi01 = ti.select(mask, n01, s.phi01)
    s.phi10 = ti.select(mask, n10, s.phi10)
    s.phi11 = ti.select(mask, n11, s.phi11)


@ti.func
def grid_step(s: ti.template(), k: ti.template(), step: ti.template()):
    """One grid step of the exact integrator: whole by the propagator in the lanes where
    nothing can happen in it, located one lane at a time in the others."""
    j = step.j
    kz = stage_value(k, Q_K_DRIVE, j, 0)
    xi = stage_value(k, Q_XI_DRIVE, j, 0)
    half_backlash = stage_value(k, Q_D, j, 0)
    c0 = k.run.free_damping
    (c00, c01, c10, c11, f01, f11, g1, g2, rc, sc, mc, rf, sf, mf, fk, ib,
     rk) = zone_cache(s, step, kz, xi, c0)  # CACHE_NAMES
    contact = s.branch != BRANCH_FREE
    kap = ti.select(contact, kz, 0.0)
    damp = c0 + ti.select(contact, xi, 0.0)
    w, forcing, F = s.omega, s.eps_omega2, s.F
    R = ti.select(contact, rc, rf)
    S = ti.select(contact, sc, sf)
    rm = ti.select(contact, mc, mf)
    th0 = TWO_PI * step.phase0
    ct0, st0 = k.run.forcing[4 * j], k.run.forcing[4 * j + 1]
    ct1, st1 = k.run.forcing[4 * j + 2], k.run.forcing[4 * j + 3]
    xs = ti.select(contact, fk + s.branch * half_backlash, 0.0)
    u0 = s.x - xs - (R * ct0 + S * st0)
    u1 = s.v - w * (S * ct0 - R * st0)
    p00 = ti.select(contact, c00, 1.0)
    p01 = ti.select(contact, c01, f01)
    p10 = ti.select(contact, c10, 0.0)
    p11 = ti.select(contact, c11, f11)
    xb = p00 * u0 + p01 * u1 + ti.select(contact, xs, F * g1) + R * ct1 + S * st1
    vb = p10 * u0 + p11 * u1 + ti.select(contact, 0.0, F * g2) + w * (S * ct1 - R * st1)
    # whether anything can happen in the step: the Hermite enclosure of x (and of v)
    g = (u1 + 0.5 * damp * u0) * ti.select(contact, ib, 1.0)
    cm = ti.select(contact, ti.sqrt(u0 * u0 + g * g), ti.abs(u1))
    m4, m5 = derivative_bounds(contact, kap, ti.select(contact, rk, 0.0), c0, cm, rm,
                               F, w)[2:]
    h = step.dt
    h4 = h * h * h * h * HERMITE_ERROR
    margin = ROUNDING_MARGIN * (1.0 + ti.abs(xs) + rm + cm)
    lo, hi = hull(s.x, s.v, xb, vb, h)
    lo -= m4 * h4 + margin
    hi += m4 * h4 + margin
    whole = s.alive & surfaces_clear(lo, hi, s.branch, half_backlash)  # no contact event
    records = lnot(mask_like(s.alive, True))  # the lanes whose records need the closed form
    if s.recording:
        a0 = model_acceleration(s.x, s.v, ct0, s.branch, kap, damp, half_backlash, F, forcing)
        a1 = model_acceleration(xb, vb, ct1, s.branch, kap, damp, half_backlash, F, forcing)
        v_lo, v_hi = hull(s.v, a0, vb, a1, h)
        v_margin = m5 * h4 + margin * (1.0 + w + ti.sqrt(kap) + c0)
        records = lnot(lines_clear(s, k, lo, hi, (v_lo - v_margin > 0.0)
                                   | (v_hi + v_margin < 0.0)))
        # a step too long for the degree-7 rules takes the located search's cut pieces
        long = h * ti.max(w, ti.select(contact, rk, c0)) > ENGINEERING_REACH
        records = records | (whole & long)
        whole_step_engineering(s, whole & lnot(long), xb, vb, a0, a1, ct0, st0, ct1, st1,
                               kap, damp, ti.select(contact, xi, 0.0),
                               s.branch * half_backlash, h)
    if ti.static(k.variant.history):  # noqa: SIM102 - compile-time branch
        if s.window_period + k.run.n_transient >= k.run.history_from:
            records = mask_like(s.alive, True)
    count_plain_crossings(s, k, whole & lnot(records), xb)
    x_start, v_start = s.x, s.v
    if ti.static(k.variant.lyapunov):
        propagate_tangent(s, whole, p00, p01, p10, p11)
    if ti.static(k.variant.diagnostics):  # noqa: SIM102 - compile-time branch
        if s.recording:
            add_contact_damping_rate(s, whole, h, damp)
    s.x = ti.select(whole, xb, s.x)
    s.v = ti.select(whole, vb, s.v)
    s.n_whole += ti.select(whole, 1, 0)
    busy = s.alive & (lnot(whole) | records)
    if any_lane(busy):
        for lane in range(s.x.n):  # dynamic: one copy of the located search
            if lane_value(busy, lane) != 0:
                q = LANE(F=lane_value(F, lane), A=lane_value(forcing, lane),
                         w=lane_value(w, lane), th0=th0, c0=c0, xi=xi, kz=kz,
                         D=half_backlash)
                branch = lane_value(s.branch, lane)
                p = new_piece(q, lane_value(x_start, lane), lane_value(v_start, lane), branch,
                              0.0, ct0, st0)
                # the whole step's end, which the propagator gave
                end = derived_state(p, q, lane_value(xb, lane), lane_value(vb, lane), ct1, st1,
                                    lane_value(p00, lane), lane_value(p01, lane),
                                    lane_value(p10, lane), lane_value(p11, lane))
                start = derived_state(p, q, lane_value(x_start, lane),
                                      lane_value(v_start, lane), ct0, st0, 1.0, 0.0, 0.0, 1.0)
                located_step(s, k, step, lane, q, p, start, end, lane_value(whole, lane) != 0)
        s.band_lo, s.band_hi = side_band(s.sides, k)


@ti.func
def whole_step_engineering(s: ti.template(), whole, xb, vb, a0, a1, ct0, st0, ct1, st1, kap,
                           damp, xi, bd, h):
    """The engineering sums of the lanes of ``whole`` over their step (from the block's x,
    v to xb, vb; accelerations a0, a1; the forcing's cos, sin at both ends; κ, c and ξ of
    the branch, bD its surface): the time in its state, the moments of x (piece_moments)
    and F_m's extremes on the step's degree-7 interpolant, sought where the hull of its
    control points reaches beyond the running ones (closed_form.force_bernstein)."""
    j0, q0 = higher_derivatives(s.v, a0, ct0, st0, kap, damp, s.omega, s.eps_omega2)
    j1, q1 = higher_derivatives(vb, a1, ct1, st1, kap, damp, s.omega, s.eps_omega2)
    add_state_time(s, whole, h)
    first, second = piece_moments(s.x, s.v, a0, j0, xb, vb, a1, j1, h)
    add_dte_moments(s, whole, first, second)
    b0, b1, b2, b3, b4, b5, b6, b7 = force_bernstein(kap, xi, bd, s.x, s.v, a0, j0, q0, xb,
                                                     vb, a1, j1, q1, h)
    lo, hi = bernstein_hull(b0, b1, b2, b3, b4, b5, b6, b7)
    wider = whole & ((hi > s.fm_max) | (lo < s.fm_min))
    if any_lane(wider):
        least, greatest = bernstein_extremes(b0, b1, b2, b3, b4, b5, b6, b7)
        note_mesh_force(s, wider, least, greatest)


@ti.func
def any_alive(s: ti.template()):
    """Whether any lane of the block is still integrating."""
    return any_lane(s.alive)


@ti.func
def finish_block(s: ti.template(), k: ti.template()):
    """The work counters of each lane (contract.W_* columns of ``work``)."""
    for lane in range(s.x.n):  # dynamic: one copy of the code
        p = s.p0 + lane
        k.run.work[p, W_WHOLE] = lane_value(s.n_whole, lane)
        k.run.work[p, W_EVALUATIONS] = lane_value(s.n_evaluations, lane)
        k.run.work[p, W_EVENTS] = lane_value(s.n_events, lane)


class ExactPieces:
    """The exact integrator as the kernel's grid step (contract.Variant.scheme)."""

    block_types = EXACT_BLOCK_TYPES
    #: lanes a block on a CPU: the located search takes one lane at a time, and its reads
    #: and writes of a lane cost more the longer the vectors; 4 ran the benchmark map
    #: 1.2× as fast as 8 (and as 2), whole steps and all (PERFORMANCE.md)
    cpu_lanes = 4
    #: the tangent map in every variant: a whole step's Φ is the propagator at hand (the
    #: benchmark map ran 1.1× as long with it), and each variant that a command does not
    #: compile saves it 1.4 s of Taichi's front end (a map's stages and final runs share one)
    always_tangent = True
    #: each point's own period count in every variant (contract.Variant.own_periods): the
    #: check is one comparison a period here, and a staged map's runs and its settling
    #: Newton passes (analysis.stages.settle) then share one compiled variant
    always_own_periods = True
    #: the history: HISTORY_SAMPLES samples a grid step, on the closed form (the kernel's
    #: own one a step is not taken)
    history_samples = HISTORY_SAMPLES
    grid_step = staticmethod(grid_step)
    any_alive = staticmethod(any_alive)
    finish_block = staticmethod(finish_block)
