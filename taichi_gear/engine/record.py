"""Recording: section crossings, state entries, strobe points, extremes, grazing, the
tangent maps, and the per-point results, written per lane into the buffers of the
kernel's argument pack (``k.run``, declared in contract.KERNEL_BUFFERS).

A block's rows are p0 … p0 + L − 1 (``s.p0``); each thread owns its rows, so writes are
plain stores, never atomics. Loops over the lanes of a mask are dynamic (``range``, not
``ti.static``): one copy of the code in the kernel, since a write is rare.
"""

import taichi as ti

from taichi_gear.conventions import (
    BRANCH_FREE,
    EVENT_P,
    EVENT_Q,
    EVENT_R,
    EVENT_S,
    N_COUNTERS,
    STATE_DISENGAGED,
    STATE_DOUBLE_BACK,
    STATE_SINGLE_BACK,
    STATUS_HIT_OVERFLOW,
    ZONE_SINGLE,
)

from .contract import (
    DTE_FIRST,
    DTE_SECOND,
    E_FM_MAX,
    E_FM_MIN,
    E_V_MAX,
    E_V_MIN,
    E_X_MAX,
    E_X_MIN,
    F_GREATEST,
    F_LEAST,
    N_LINES,
)
from .integrate import (
    gap,
    gap_slope_coefficients,
    hermite,
    locate_root,
    piece_x,
    unit_quadratic_root,
)
from .lanes import any_lane, int_lanes_like, lane_value, lanes_like, lnot, with_lane
from .mesh_lookup import M_H, M_XI, NODE_START, mesh_node, mesh_row
from .model import acceleration, mesh_force

#: The bounds of an empty band, and the start of the running minima and maxima.
UNBOUNDED = 1e300


@ti.func
def section_level(line, k: ti.template()):
    """x of section line 0..3: Ds, −Ds, Dd, −Dd."""
    c = k.run.line_single
    if line == 1:
        c = -k.run.line_single
    elif line == 2:
        c = k.run.line_double
    elif line == 3:
        c = -k.run.line_double
    return c


@ti.func
def count_one(k: ti.template(), p, c):
    """counts[p, c] += 1 as a plain read-modify-write: each thread owns its points' rows,
    and Taichi would make `+=` on an ndarray an atomic add."""
    k.run.counts[p, c] = k.run.counts[p, c] + 1


@ti.func
def record_crossing(s: ti.template(), k: ti.template(), mask, line, phase, v, direction):
    """Store one section crossing (MODEL.md §5) of line 0..3 = Ds, −Ds, Dd, −Dd for each
    lane of mask, in the block's recorded period.

    The buffer keeps the first hits; n_hits and the counters stay exact when it is full.
    Returns STATUS_HIT_OVERFLOW in the lanes whose hit could not be stored, else 0."""
    flag = int_lanes_like(mask, 0)
    keep = k.run.keep_hits
    for lane in range(mask.n):  # dynamic: one copy of the code
        if lane_value(mask, lane) != 0:
            p = s.p0 + lane
            i = k.run.n_hits[p, line]
            if i < k.run.hit_phase.shape[2] and keep != 0:
                k.run.hit_phase[p, line, i] = lane_value(phase, lane)
                k.run.hit_v[p, line, i] = lane_value(v, lane)
                k.run.hit_period[p, line, i] = s.window_period
                k.run.hit_direction[p, line, i] = lane_value(direction, lane)
            elif keep != 0:
                flag = with_lane(flag, lane, STATUS_HIT_OVERFLOW)
            k.run.n_hits[p, line] = i + 1
            if lane_value(direction, lane) < 0:  # towards the back side: what p, q, r, s count
                count_one(k, p, line)
    return flag


@ti.func
def enter_states(s: ti.template(), k: ti.template(), new_state, zone, mask):
    """Lanes of mask whose state changes to new_state: under the `events` convention
    (MODEL.md §5.1) count an entry into a state that p, q, r or s counts."""
    changed = mask & (new_state != s.state)
    if s.recording and any(changed != 0):
        for lane in range(changed.n):  # dynamic: one copy of the code
            if lane_value(changed, lane) != 0:
                count_state_entry(k, s.p0 + lane, lane_value(new_state, lane), zone)
                close_state_time(k, s.p0 + lane, lane_value(s.state, lane),
                                 lane_value(s.state_clock, lane))
        s.state_clock = ti.select(changed, 0.0, s.state_clock)
    s.state = ti.select(mask, new_state, s.state)


@ti.func
def close_state_time(k: ti.template(), p, state, clock):
    """Point p leaves meshing state ``state`` after ``clock`` in it: its time in the state
    (the ``state_time`` buffer, which starts at 0 in every launch)."""
    k.run.state_time[p, state] += clock


@ti.func
def count_state_entry(k: ti.template(), p, state, zone):
    """Point p entered ``state`` in ``zone``: the count that the events convention keeps
    for it, if any."""
    if state == STATE_DISENGAGED:  # p in the single zone, r in the double zone
        count_one(k, p, ti.select(zone == ZONE_SINGLE, EVENT_P, EVENT_R))
    elif state == STATE_SINGLE_BACK:
        count_one(k, p, EVENT_Q)
    elif state == STATE_DOUBLE_BACK:
        count_one(k, p, EVENT_S)


@ti.func
def side_of(sides, line):
    """+1 where bit ``line`` of the side mask is set (x on or above the line), else −1."""
    return ti.select(((sides >> line) & 1) != 0, 1, -1)


@ti.func
def with_side(sides, line, side):
    """The side mask with bit ``line`` set for side +1, cleared for −1."""
    return ti.select(side > 0, sides | (1 << line), sides & ~(1 << line))


@ti.func
def sides_of(x, k: ti.template()):
    """The side mask of position x: bit i set where x is on or above section line i."""
    sides = int_lanes_like(x, 0)
    for line in ti.static(range(N_LINES)):
        sides = with_side(sides, line, ti.select(x >= section_level(line, k), 1, -1))
    return sides


@ti.func
def side_band(sides, k: ti.template()):
    """(lo, hi): x may move within [lo, hi) without changing side of any section line, for
    the sides recorded in ``sides`` (an empty band if the bits disagree with each other);
    a lane vector, or a number for one lane's mask (the exact integrator's)."""
    lo = sides * 0.0 - UNBOUNDED
    hi = sides * 0.0 + UNBOUNDED
    for line in ti.static(range(N_LINES)):
        c = section_level(line, k)
        above = side_of(sides, line) > 0
        lo = ti.select(above, ti.max(lo, c), lo)
        hi = ti.select(above, hi, ti.min(hi, c))
    return lo, hi


@ti.func
def count_plain_crossings(s: ti.template(), k: ti.template(), plain, xb):
    """The section lines that quiet lanes crossed in their plain step (monotone there, so
    at most once each): counted in the record as the section search counts them, and the
    side mask and band moved on."""
    moved = plain & lnot((xb >= s.band_lo) & (xb < s.band_hi))  # left the band: new sides
    if any_lane(moved):
        sides_b = sides_of(xb, k)
        if s.recording:
            for line in range(N_LINES):  # dynamic: one copy of the code
                side_b = side_of(sides_b, line)
                crossing = moved & (side_b != side_of(s.sides, line))
                if any(crossing != 0):
                    record_crossing(s, k, crossing, line, xb, xb, side_b)
        s.sides = ti.select(moved, sides_b, s.sides)
        s.band_lo, s.band_hi = side_band(s.sides, k)


@ti.func
def record_sections(s: ti.template(), k: ti.template(), step: ti.template(),
                    piece: ti.template(), mask, aa, m1, sides_b):
    """Section crossings of the piece (from the block's x, v on its branch), in the lanes
    of mask (a line changed side, or x has an extremum): split the piece at the extremum
    into monotone pieces and locate every crossing on the Hermite interpolant.

    aa, m1: the acceleration at the piece's start and the mesh values at its end; sides_b:
    the side mask at its end."""
    x, v, xb, vb, h = piece.x, piece.v, piece.xb, piece.vb, piece.h
    ab = acceleration(xb, vb, m1, s.branch, s.F, s.eps_omega2, k.run.free_damping)
    te = lanes_like(x, 1.0)
    turning = mask & (v * vb < 0.0)
    if any(turning != 0):
        ca, cb, cc = gap_slope_coefficients(1.0, 0.0, piece, k)
        te = ti.select(turning, unit_quadratic_root(turning, ca, cb, cc), te)
    x_e = piece_x(te, piece)
    for line in range(N_LINES):
        c = section_level(line, k)
        side_b = side_of(sides_b, line)
        side_e = ti.select(te < 1.0, ti.select(x_e >= c, 1, -1), side_b)
        lo, s_lo = lanes_like(x, 0.0), side_of(s.sides, line)
        for half in range(2):
            hi, s_hi = te, side_e
            if half == 1:
                hi, s_hi = lanes_like(x, 1.0), side_b
            crossing = mask & (hi > lo) & (s_hi != s_lo)
            if any(crossing != 0):
                if k.run.keep_hits == 0:  # counted, not located
                    record_crossing(s, k, crossing, line, lo, lo, s_hi)
                else:
                    g_lo = gap(lo, 1.0, 0.0, c, piece, k)
                    g_hi = gap(hi, 1.0, 0.0, c, piece, k)
                    tc = locate_root(crossing, lo, hi, s_lo * ti.max(s_lo * g_lo, 0.0),
                                     s_hi * ti.max(s_hi * g_hi, 0.0), 1.0, 0.0, c, piece, k)
                    vc = hermite(tc, v, aa, vb, ab, h)
                    phase = step.phase0 + (piece.ta + tc * (piece.tb - piece.ta)) * step.dphi
                    s.flags |= record_crossing(s, k, crossing, line, phase, vc, s_hi)
            lo, s_lo = hi, s_hi


@ti.func
def track_grazing(s: ti.template(), k: ti.template(), piece: ti.template(), mask):
    """The grazing indicator (only in the ``grazing`` variant of the kernel, and in the
    recorded window), in the lanes of mask: where x has an extremum inside the piece
    (v changes sign), its value x_e on the piece's Hermite interpolant; for each section
    line c that it turns short of (a maximum below c, a minimum above it), the distance
    |x_e − c| lowers that line's running minimum ``graze[p, line]`` (launch fills it with
    NO_GRAZE: held in memory, not in the block's registers, since turning steps are rare).
    As a parameter moves, a count p, q, r or s that changes while this distance goes to 0
    marks a grazing bifurcation.

    The same extrema give each line's grazing test function of MODEL.md §10,
    ``nearest[p, line]``: x_e − c of the extremum nearest the line, whichever way it turns
    (signed: it changes sign where a pair of crossings appears or disappears)."""
    if ti.static(k.variant.grazing):  # compile-time: the variant for runs that keep hits
        x, v, xb, vb, h = piece.x, piece.v, piece.xb, piece.vb, piece.h
        turning = mask & (v * vb < 0.0)
        if s.recording and any_lane(turning):
            # dx/dθ = a θ² + b θ + c on the Hermite interpolant (gap_slope_coefficients with
            # sx = 1): c = h v and a + b + c = h vb have opposite signs, so it has one root in
            # (0, 1), found in closed form (x_e is insensitive to the root's last digits)
            a = 6.0 * (x - xb) + 3.0 * h * (v + vb)
            b = -6.0 * (x - xb) - 4.0 * h * v - 2.0 * h * vb
            c = h * v
            root = ti.sqrt(ti.max(b * b - 4.0 * a * c, 0.0))
            q = -0.5 * (b + ti.select(b >= 0.0, root, -root))
            r1 = ti.select(a != 0.0, q / ti.select(a != 0.0, a, 1.0), -1.0)
            r2 = ti.select(q != 0.0, c / ti.select(q != 0.0, q, 1.0), -1.0)
            te = ti.select((r1 >= 0.0) & (r1 <= 1.0), r1, ti.min(ti.max(r2, 0.0), 1.0))
            xe = piece_x(te, piece)
            top = v > 0.0  # a maximum
            for lane in range(x.n):  # dynamic: one copy of the update
                if lane_value(turning, lane) != 0:
                    note_extremum(k, s.p0 + lane, lane_value(xe, lane),
                                  lane_value(top, lane) != 0)


@ti.func
def note_extremum(k: ti.template(), p, value, is_max):
    """An extremum x_e = value of point p: the running minima ``graze`` and ``nearest``
    of each line (see track_grazing)."""
    for line in ti.static(range(N_LINES)):
        level = section_level(line, k)
        d = ti.select(is_max, level - value, value - level)
        if d > 0.0:
            k.run.graze[p, line] = ti.min(k.run.graze[p, line], d)
        g = value - level  # the test function g_L = x_e − L (MODEL.md §10)
        if ti.abs(g) < ti.abs(k.run.nearest[p, line]):
            k.run.nearest[p, line] = g


@ti.func
def add_contact_damping(s: ti.template(), k: ti.template(), mask, m0, mh, m1, h):
    """The integral of c0 + h ξ [in contact] over a (sub-)step of length h, by Simpson's
    rule on the step's mesh values, added in the lanes of mask (its time average over the
    window is minus the sum of the two Lyapunov exponents)."""
    s.damping = ti.select(mask, s.damping + h * k.run.free_damping, s.damping)
    contact = mask & (s.branch != BRANCH_FREE)
    s.damping = ti.select(
        contact, s.damping + h * (mesh_row(m0, M_H) * mesh_row(m0, M_XI)
                                  + 4.0 * mesh_row(mh, M_H) * mesh_row(mh, M_XI)
                                  + mesh_row(m1, M_H) * mesh_row(m1, M_XI)) / 6.0,
        s.damping)


@ti.func
def add_contact_damping_rate(s: ti.template(), mask, h, damping):
    """The integral of a damping coefficient constant over a step of length h (c0 + ξ [in
    contact], the exact integrator's), added in the lanes of mask (add_contact_damping)."""
    s.damping = ti.select(mask, s.damping + h * damping, s.damping)


@ti.func
def mark_window_starts(s: ti.template(), k: ti.template()):
    """Counters at the start of each window K·n of the record (K = ⌊M/n⌋, MODEL.md §5.2);
    of the whole record, where a launch records one part of it (record_offset,
    record_whole: the window starts fall in the first n_max periods, its first part)."""
    m, whole = s.window_period + k.run.record_offset, k.run.record_whole
    for n in range(1, k.run.counts_at.shape[1] + 1):
        if m == whole - (whole // n) * n:
            for lane in range(s.alive.n):  # dynamic: one copy of the code
                if lane_value(s.alive, lane) != 0:
                    for c in ti.static(range(N_COUNTERS)):
                        k.run.counts_at[s.p0 + lane, n - 1, c] = k.run.counts[s.p0 + lane, c]


@ti.func
def record_history_step(s: ti.template(), k: ti.template(), i, j):
    """x, v, F_m and the state at the start of step j, history slot i."""
    fm = mesh_force(s.x, s.v, mesh_node(k, j, NODE_START, s.branch), s.branch)
    for lane in range(s.x.n):  # dynamic: one copy of the code
        if lane_value(s.alive, lane) != 0:
            k.run.history_f[s.p0 + lane, i, 0] = lane_value(s.x, lane)
            k.run.history_f[s.p0 + lane, i, 1] = lane_value(s.v, lane)
            k.run.history_f[s.p0 + lane, i, 2] = lane_value(fm, lane)
            k.run.history_state[s.p0 + lane, i] = lane_value(s.state, lane)


@ti.func
def track_extremes(s: ti.template(), k: ti.template(), j):
    """min/max of x and v at the step ends of the recorded window (F_m's:
    track_mesh_force)."""
    live = s.alive
    s.x_min = ti.select(live, ti.min(s.x_min, s.x), s.x_min)
    s.x_max = ti.select(live, ti.max(s.x_max, s.x), s.x_max)
    s.v_min = ti.select(live, ti.min(s.v_min, s.v), s.v_min)
    s.v_max = ti.select(live, ti.max(s.v_max, s.v), s.v_max)


@ti.func
def track_mesh_force(s: ti.template(), k: ti.template(), j, node: ti.template()):
    """min/max of the dynamic mesh force F_m (MODEL.md §2) at a node of step j (NODE_END
    after each step, NODE_START after a zone switch, where F_m jumps) in the recorded
    window: the RK4 engine's extremes, to O(h²) between its steps (and at its contact
    events, events.accept_substep); the exact integrator adds each piece's own
    (engine.exact)."""
    fm = mesh_force(s.x, s.v, mesh_node(k, j, node, s.branch), s.branch)
    note_mesh_force(s, s.alive, fm, fm)


@ti.func
def note_mesh_force(s: ti.template(), mask, least, greatest):
    """F_m's running extremes, in the lanes of mask, lowered to ``least`` and raised to
    ``greatest``."""
    s.fm_min = ti.select(mask, ti.min(s.fm_min, least), s.fm_min)
    s.fm_max = ti.select(mask, ti.max(s.fm_max, greatest), s.fm_max)


@ti.func
def add_state_time(s: ti.template(), mask, d):
    """A time d spent in each lane's meshing state, in the lanes of mask: on its clock,
    which joins the state's total when the state changes (enter_states) or the block ends
    (the window's share of time per state)."""
    s.state_clock = ti.select(mask, s.state_clock + d, s.state_clock)


@ti.func
def add_dte_moments(s: ti.template(), mask, first, second):
    """∫x dt and ∫x² dt of a piece, added in the lanes of mask (the RMS of the dynamic
    transmission error x − x̄ over the window)."""
    s.dte_first = ti.select(mask, s.dte_first + first, s.dte_first)
    s.dte_second = ti.select(mask, s.dte_second + second, s.dte_second)


@ti.func
def hermite_moments(x0, v0, x1, v1, h):
    """∫x dt and ∫x² dt over a step of length h from x, v at its ends, by the two-point
    Hermite rule h/2 (f₀ + f₁) + h²/12 (f₀' − f₁') (exact for cubics; the RK4 engine's,
    whose steps are short)."""
    first = h * (0.5 * (x0 + x1) + h * (v0 - v1) / 12.0)
    second = h * (0.5 * (x0 * x0 + x1 * x1) + h * (x0 * v0 - x1 * v1) / 6.0)
    return first, second


@ti.func
def note_impacts(s: ti.template(), k: ti.template(), mask, v):
    """Back-side impacts in the lanes of mask, at speed |v|: counted in the points'
    buffers, and the largest speed kept there (rare: not block members)."""
    if any_lane(mask):
        for lane in range(mask.n):  # dynamic: one copy of the code
            if lane_value(mask, lane) != 0:
                note_impact(k, s.p0 + lane, lane_value(v, lane))


@ti.func
def note_impact(k: ti.template(), p, v):
    """One back-side impact of point p at velocity v."""
    k.run.impacts[p] += 1
    k.run.impact_speed[p] = ti.max(k.run.impact_speed[p], ti.abs(v))


@ti.func
def record_engineering(s: ti.template(), mask, x0, v0, x1, v1, h):
    """The engineering sums of the RK4 engine's accepted (sub-)step from (x0, v0) to
    (x1, v1) over time h, in the lanes of mask, in the recorded window: its time in the
    state it ran in and its moments of x (its impacts: events.accept_substep)."""
    if s.recording:
        add_state_time(s, mask, h)
        first, second = hermite_moments(x0, v0, x1, v1, h)
        add_dte_moments(s, mask, first, second)


@ti.func
def end_period(s: ti.template(), k: ti.template()):
    """End of a mesh period: the strobe point, and the tangent map's growth of the running
    tangent vector (renormalised; the map itself kept for the last n_max periods)."""
    live, m = s.alive, s.window_period
    if s.recording:
        for lane in range(s.x.n):  # dynamic: one copy of the code
            if lane_value(live, lane) != 0:
                k.run.strobe[s.p0 + lane, m, 0] = lane_value(s.x, lane)
                k.run.strobe[s.p0 + lane, m, 1] = lane_value(s.v, lane)
    if ti.static(k.variant.lyapunov):
        u0 = s.phi00 * s.u0 + s.phi01 * s.u1
        u1 = s.phi10 * s.u0 + s.phi11 * s.u1
        norm = ti.sqrt(u0 * u0 + u1 * u1)
        if s.recording:
            s.log_growth = ti.select(live, s.log_growth + ti.log(norm), s.log_growth)
            slot = m - (k.run.n_record - k.run.monodromy.shape[1])  # the last n_max periods
            if slot >= 0:
                for lane in range(s.x.n):  # dynamic: one copy of the code
                    if lane_value(live, lane) != 0:
                        p = s.p0 + lane
                        k.run.monodromy[p, slot, 0, 0] = lane_value(s.phi00, lane)
                        k.run.monodromy[p, slot, 0, 1] = lane_value(s.phi01, lane)
                        k.run.monodromy[p, slot, 1, 0] = lane_value(s.phi10, lane)
                        k.run.monodromy[p, slot, 1, 1] = lane_value(s.phi11, lane)
        s.u0 = ti.select(live, u0 / norm, s.u0)
        s.u1 = ti.select(live, u1 / norm, s.u1)
        one, zero = lanes_like(s.x, 1.0), lanes_like(s.x, 0.0)
        s.phi00 = ti.select(live, one, s.phi00)
        s.phi01 = ti.select(live, zero, s.phi01)
        s.phi10 = ti.select(live, zero, s.phi10)
        s.phi11 = ti.select(live, one, s.phi11)


@ti.func
def finish_block(s: ti.template(), k: ti.template()):
    """The per-point results of the block: TLE, final state, damping, extremes, status."""
    window = k.run.n_record * s.period
    for lane in range(s.x.n):  # dynamic: one copy of the code
        p = s.p0 + lane
        k.run.tle[p] = lane_value(s.log_growth, lane) / lane_value(window, lane)
        k.run.final_state[p, 0] = lane_value(s.x, lane)
        k.run.final_state[p, 1] = lane_value(s.v, lane)
        k.run.contact_damping[p] = lane_value(s.damping, lane) / lane_value(window, lane)
        k.run.extremes[p, E_X_MIN] = lane_value(s.x_min, lane)
        k.run.extremes[p, E_X_MAX] = lane_value(s.x_max, lane)
        k.run.extremes[p, E_V_MIN] = lane_value(s.v_min, lane)
        k.run.extremes[p, E_V_MAX] = lane_value(s.v_max, lane)
        k.run.extremes[p, E_FM_MIN] = lane_value(s.fm_min, lane)
        k.run.extremes[p, E_FM_MAX] = lane_value(s.fm_max, lane)
        k.run.status[p] = lane_value(s.flags, lane)
        close_state_time(k, p, lane_value(s.state, lane), lane_value(s.state_clock, lane))
        k.run.dte_moments[p, DTE_FIRST] = lane_value(s.dte_first, lane)
        k.run.dte_moments[p, DTE_SECOND] = lane_value(s.dte_second, lane)
        k.run.mesh_force_range[p, F_LEAST] = lane_value(s.fm_min, lane)
        k.run.mesh_force_range[p, F_GREATEST] = lane_value(s.fm_max, lane)

