"""One grid step of the event-located engine: the plain RK4 step, kept where it is quiet,
and the full search, which cuts the step at every contact event.

Every step first takes the plain RK4 step in all lanes and keeps it where ``quiet_step``
shows that the full search would give exactly that step (the exits of both searches that
find nothing, taken before either is entered); the other lanes redo the step with the full
search (``event_step``), one lane at a time as one-lane blocks. The results are the same
bit for bit as with the full search everywhere, and the hot loop stays small.

The full search, per sub-step, in named phases: ``substep_mesh`` (the mesh values from the
sub-step's start), ``detect_exit`` (the first exit through a contact surface of the
branch, on the sub-step's cubic Hermite interpolant), ``cut_at_event`` (redo the sub-step
up to the crossing; one Newton step on the RK4 solution puts the state on the surface),
``branch_after`` (the branch on the other side), ``record_substep`` (section crossings,
grazing, contact damping), ``saltation`` (the tangent through the event) and
``accept_substep``.
"""

import taichi as ti

from taichi_gear.conventions import BRANCH_BACK, BRANCH_DRIVE, BRANCH_FREE, STATUS_EVENT_LIMIT

from .contract import N_LINES
from .integrate import (
    HULL_MARGIN,
    first_exit,
    gap,
    gap_slope_coefficients,
    hermite_hull,
    make_piece,
    rk4_step,
    rk4_tangent,
)
from .lanes import (
    BLOCK_TYPES,
    any_lane,
    as_mask,
    f64,
    int_lanes_like,
    lane_step,
    lane_value,
    lanes_like,
    lnot,
    mask_like,
    put_lane,
    take_lane,
)
from .mesh_lookup import (
    M_D,
    NODE_END,
    NODE_MIDDLE,
    NODE_START,
    Q_D,
    half_backlash_rate,
    mesh_at,
    mesh_node,
    mesh_rebranch,
    mesh_row,
    mesh_select,
    stage_nodes,
    stage_value,
)
from .model import acceleration, contact_state, mesh_force
from .record import (
    add_contact_damping,
    count_plain_crossings,
    enter_states,
    note_impacts,
    note_mesh_force,
    record_engineering,
    record_sections,
    section_level,
    side_band,
    track_grazing,
    with_side,
)

MAX_EVENTS_PER_STEP = 8
#: Relative distance within which a section line counts as the contact surface an event
#: crossed (the crossing is then the event's, in its direction).
SURFACE_MATCH = 1e-12


def substep_type(lanes: int):
    """What a sub-step carries beside its piece: the mesh values at its start, middle and
    end, the acceleration at its start, and dg/dt at its end (1 without an event)."""
    vec = ti.types.vector(lanes, f64)
    mesh = ti.types.matrix(5, lanes, f64)
    return ti.types.struct(m0=mesh, mh=mesh, m1=mesh, aa=vec, rate=vec)


SUBSTEP_TYPES = {lanes: substep_type(lanes) for lanes in BLOCK_TYPES}


# ---------------------------------------------------------------- the plain step


@ti.func
def surface_quiet(sx, sd, piece: ti.template(), k: ti.template()):
    """Per lane, whether ``first_exit`` would find no crossing of the surface (sx, sd) in
    the plain step: its fast exit (D constant, x monotone and on the branch's side at the
    end); or the gap ≥ 0 at the step's end with no extremum of the gap inside (so the
    search would not even look for one); or the gap's Bernstein bound over the step clear
    of zero (so whatever extremum the search finds lies on the branch's side)."""
    d0, dm, d1 = stage_nodes(k, Q_D, piece.j)
    quiet = as_mask((sx * piece.xb - sd * d0 >= 0.0) & (piece.v * piece.vb >= 0.0))
    if ti.static(not k.variant.constant_tables):
        quiet = quiet & ((d0 == dm) & (dm == d1))
    if any(quiet == 0):  # the costlier tests only where some lane needs them
        on_side = gap(1.0, sx, sd, 0.0, piece, k) >= 0.0
        a, b, c = gap_slope_coefficients(sx, sd, piece, k)
        quiet = quiet | (on_side & (c * (a + b + c) >= 0.0))
        if any(quiet == 0):
            lo, hi, margin = hermite_hull(piece)
            # D's Bernstein points on the step: d0, 2 dm − (d0 + d1)/2, d1
            b1 = 2.0 * dm - 0.5 * (d0 + d1)
            d_lo, d_hi = ti.min(ti.min(d0, b1), d1), ti.max(ti.max(d0, b1), d1)
            least = ti.select(sx > 0.0, lo, -hi) - ti.select(sd > 0.0, d_hi, -d_lo)
            quiet = quiet | (least >= margin + HULL_MARGIN * ti.abs(d_hi))
    return quiet


@ti.func
def quiet_step(s: ti.template(), k: ti.template(), piece: ti.template()):
    """Per lane, whether the full search (``event_step``) would give exactly the plain step
    ``piece`` on the block's branch, up to counting the section lines that x crosses on
    the way (``count_plain_crossings``): no contact surface of the branch is crossed
    (``surface_quiet``), and, in the recorded window, no crossing needs locating: x is
    monotone and stays inside the band between the section lines around it or crossings
    are only counted (keep_hits = 0), or x turns but the interpolant's hull stays inside
    the band. The same exits of ``first_exit`` and of the section search that find nothing,
    taken before either is entered."""
    monotone = piece.v * piece.vb >= 0.0
    lines_ok = mask_like(s.branch, True)
    if s.recording:
        xb = piece.xb
        lines_ok = as_mask(monotone & (((xb >= s.band_lo) & (xb < s.band_hi))
                                       | (k.run.keep_hits == 0)))
        turning = lnot(monotone)
        if any(turning != 0):
            lo, hi, margin = hermite_hull(piece)
            lines_ok = lines_ok | (turning & (lo - margin >= s.band_lo)
                                   & (hi + margin < s.band_hi))
    quiet = lines_ok
    free = s.branch == BRANCH_FREE
    # the first (or only) surface: drive x ≥ D, back −x ≥ D, free −x ≥ −D (x ≤ D)
    sx = ti.select(s.branch == BRANCH_DRIVE, 1.0, -1.0)
    sd = ti.select(free, -1.0, 1.0)
    quiet = quiet & surface_quiet(sx, sd, piece, k)
    # the free branch's second surface: x ≥ −D
    quiet = quiet & (lnot(free) | surface_quiet(1.0, -1.0, piece, k))
    return quiet


@ti.func
def keep_plain(s: ti.template(), k: ti.template(), piece: ti.template(), mask, m0, mh, m1):
    """Keep the plain step ``piece`` in the lanes of mask: its section crossings counted,
    grazing, contact damping, tangent step."""
    if ti.static(k.variant.fast_path):
        count_plain_crossings(s, k, mask, piece.xb)
        track_grazing(s, k, piece, mask)
    if ti.static(k.variant.diagnostics):  # noqa: SIM102 - compile-time branch
        if s.recording:
            add_contact_damping(s, k, mask, m0, mh, m1, piece.h)
    if ti.static(k.variant.lyapunov):
        rk4_tangent(s, k, mask, m0, mh, m1, piece.h)
    record_engineering(s, mask, piece.x, piece.v, piece.xb, piece.vb, piece.h)
    s.x = ti.select(mask, piece.xb, s.x)
    s.v = ti.select(mask, piece.vb, s.v)


@ti.func
def plain_step(s: ti.template(), k: ti.template(), step: ti.template()):
    """Grid step j of the event-located engine: the plain RK4 step in every lane, kept
    where it is quiet; the other lanes through ``event_step``."""
    j = step.j
    m0 = mesh_node(k, j, NODE_START, s.branch)
    mh = mesh_node(k, j, NODE_MIDDLE, s.branch)
    m1 = mesh_node(k, j, NODE_END, s.branch)
    x_plain, v_plain, a_plain = rk4_step(s, k, m0, mh, m1, step.dt)
    piece = make_piece(s.x, s.v, x_plain, v_plain, step.dt, 0.0, 1.0, j)
    take_plain = mask_like(s.alive, False)
    if ti.static(k.variant.fast_path):
        take_plain = as_mask(s.alive) & quiet_step(s, k, piece)
    todo = as_mask(s.alive) & lnot(take_plain)
    if not any_lane(lnot(take_plain)):
        # every lane alive and quiet, the common case, as a branch: the next step starts
        # from x_plain, v_plain without waiting for the tests (a lane mask would put them in the
        # RK4 chain)
        keep_plain(s, k, piece, mask_like(s.alive, True), m0, mh, m1)
    else:
        keep_plain(s, k, piece, take_plain, m0, mh, m1)
        # The lanes that need the full search take it one at a time, as one-lane blocks:
        # events are rare and their search is long and branchy, so masked lanes would
        # mostly wait for each other (measured: the vector form is slower than one lane).
        for lane in range(s.x.n):  # dynamic: one copy of the event search in the kernel
            if lane_value(todo, lane) != 0:
                one = BLOCK_TYPES[1](0)
                take_lane(one, s, lane)
                event_step(one, k, lane_step(step, lane), lanes_like(one.x, lane_value(x_plain, lane)),
                           lanes_like(one.x, lane_value(v_plain, lane)),
                           lanes_like(one.x, lane_value(a_plain, lane)))
                put_lane(s, lane, one)
        s.band_lo, s.band_hi = side_band(s.sides, k)


# ---------------------------------------------------------------- the full search


@ti.func
def substep_mesh(s: ti.template(), k: ti.template(), step: ti.template(), ta, m_next,
                 sub: ti.template(), act):
    """The mesh values of the sub-step from fraction ta to the step's end: the step's own
    nodes, or after an event (ta > 0) m_next at its start and the values at its middle."""
    j = step.j
    sub.m0 = mesh_node(k, j, NODE_START, s.branch)
    sub.mh = mesh_node(k, j, NODE_MIDDLE, s.branch)
    started = ta > 0.0
    if any((act & started) != 0):
        sub.m0 = mesh_select(started, m_next, sub.m0)
        sub.mh = mesh_select(started, mesh_at(k, step, 0.5 * (ta + 1.0), s.branch), sub.mh)
    sub.m1 = mesh_node(k, j, NODE_END, s.branch)


@ti.func
def detect_exit(s: ti.template(), k: ti.template(), piece: ti.template(), act, n_events):
    """The first exit of the sub-step through a contact surface of the branch, as its
    fraction θ (−1: none) and the surface (sx, sd) with gap ≥ 0 inside it: a contact branch
    has one surface, the free branch two. Lanes at the event limit look no further."""
    free = s.branch == BRANCH_FREE
    theta = lanes_like(piece.x, -1.0)
    sx, sd = lanes_like(piece.x, 0.0), lanes_like(piece.x, 0.0)
    searching = act & (n_events < MAX_EVENTS_PER_STEP)
    for surface_index in range(2):  # dynamic: one copy of the search in the kernel
        try_sx = ti.select(free, ti.select(surface_index == 0, -1.0, 1.0), 1.0 * s.branch)
        try_sd = ti.select(free, -1.0, 1.0)
        looking = searching & (free | (surface_index == 0))
        if any(looking != 0):
            t_s = first_exit(looking, try_sx, try_sd, piece, k)
            better = looking & (t_s >= 0.0) & ((theta < 0.0) | (t_s < theta))
            theta = ti.select(better, t_s, theta)
            sx = ti.select(better, try_sx, sx)
            sd = ti.select(better, try_sd, sd)
    stuck = act & lnot(searching) & (lnot(free) | (stage_value(k, Q_D, piece.j, 0) > 0.0))
    s.flags |= ti.select(stuck, STATUS_EVENT_LIMIT, 0)
    return theta, sx, sd


@ti.func
def cut_at_event(s: ti.template(), k: ti.template(), step: ti.template(),
                 piece: ti.template(), sub: ti.template(), event, theta, sx, sd):
    """In the lanes of ``event``: cut the sub-step at the crossing θ and redo it exactly up
    to there, then one Newton step on the RK4 solution puts the state on the surface; the
    piece and sub-step end there."""
    ta, dt = piece.ta, step.dt
    t_cut = ti.select(event, ta + theta * (1.0 - ta), piece.tb)
    h_cut, xb_cut, vb_cut, aa_cut = piece.h, piece.xb, piece.vb, sub.aa
    rate_cut, mh_cut, m1_cut = sub.rate, sub.mh, sub.m1
    for newton in range(2):  # dynamic: one copy of the step in the kernel
        h_cut = (t_cut - ta) * dt
        mh_cut = mesh_at(k, step, 0.5 * (ta + t_cut), s.branch)
        m1_cut = mesh_at(k, step, t_cut, s.branch)
        xb_cut, vb_cut, aa_cut = rk4_step(s, k, sub.m0, mh_cut, m1_cut, h_cut)
        rate_cut = sx * vb_cut - sd * half_backlash_rate(k, step.j, t_cut, dt)
        if newton == 0:
            g = sx * xb_cut - sd * mesh_row(m1_cut, M_D)
            t_cut = ti.select(event & (rate_cut != 0.0),
                              ti.min(ti.max(t_cut - g / rate_cut / dt, ta), 1.0), t_cut)
    piece.tb = ti.select(event, t_cut, piece.tb)
    piece.h = ti.select(event, h_cut, piece.h)
    sub.mh = mesh_select(event, mh_cut, sub.mh)
    sub.m1 = mesh_select(event, m1_cut, sub.m1)
    piece.xb = ti.select(event, xb_cut, piece.xb)
    piece.vb = ti.select(event, vb_cut, piece.vb)
    sub.aa = ti.select(event, aa_cut, sub.aa)
    sub.rate = ti.select(event, rate_cut, sub.rate)


@ti.func
def branch_after(s: ti.template(), sub: ti.template(), event, sx, sd):
    """The branch beyond the surface crossed (x = ±D, upwards or downwards): free where the
    surfaces are apart (D > 0), else the opposite contact."""
    opens = mesh_row(sub.m1, M_D) > 0.0
    return ti.select(
        event,
        ti.select(s.branch == BRANCH_DRIVE, ti.select(opens, BRANCH_FREE, BRANCH_BACK),
                  ti.select(s.branch == BRANCH_BACK,
                            ti.select(opens, BRANCH_FREE, BRANCH_DRIVE),
                            ti.select((sd < 0.0) & (sx < 0.0), BRANCH_DRIVE, BRANCH_BACK))),
        s.branch)


@ti.func
def record_substep(s: ti.template(), k: ti.template(), step: ti.template(),
                   piece: ti.template(), sub: ti.template(), act, event, sx, sd, new_branch):
    """The section crossings of the sub-step (a line on the contact surface just crossed
    is crossed by the event, in its direction), the grazing indicator and the contact
    damping; the side mask moves on."""
    surface = sx * sd * mesh_row(sub.m1, M_D)  # x of the contact surface crossed, if any
    direction_ev = ti.select(new_branch > s.branch, 1, -1)
    sides_b = int_lanes_like(act, 0)
    for line in ti.static(range(N_LINES)):
        c = section_level(line, k)
        side_b = ti.select(piece.xb >= c, 1, -1)
        on_surface = event & (ti.abs(c - surface) <= SURFACE_MATCH * (1.0 + ti.abs(c)))
        side_b = ti.select(on_surface, direction_ev, side_b)  # the crossing is the event
        sides_b = with_side(sides_b, line, side_b)
    if s.recording:
        busy = act & ((sides_b != s.sides) | (piece.v * piece.vb < 0.0))
        if any(busy != 0):
            record_sections(s, k, step, piece, busy, sub.aa, sub.m1, sides_b)
    s.sides = ti.select(act, sides_b, s.sides)
    track_grazing(s, k, piece, act)
    if ti.static(k.variant.diagnostics):  # noqa: SIM102 - compile-time branch
        if s.recording:
            add_contact_damping(s, k, act, sub.m0, sub.mh, sub.m1, piece.h)


@ti.func
def saltation(s: ti.template(), k: ti.template(), piece: ti.template(), sub: ti.template(),
              event, sx, new_branch, m_next):
    """The tangent map through a contact event, by the saltation matrix
    S = I + (f⁺ − f⁻) ∇gᵀ / (dg/dt), g = x ∓ D(φ): with ∇g = (sx, 0) this is
    δv ← δv + (a⁺ − a⁻) sx δx / (dg/dt), determinant 1. (Zone switches happen at fixed
    times, so their saltation matrix is the identity.)"""
    jumps = event & (sub.rate != 0.0)
    if any(jumps != 0):
        c0 = k.run.free_damping
        a_minus = acceleration(piece.xb, piece.vb, sub.m1, s.branch, s.F, s.eps_omega2, c0)
        a_plus = acceleration(piece.xb, piece.vb, m_next, new_branch, s.F, s.eps_omega2, c0)
        jump = (a_plus - a_minus) * sx / sub.rate
        # S·Φ for the saltation S = [[1, 0], [jump, 1]]
        s.phi10 = ti.select(jumps, jump * s.phi00 + s.phi10, s.phi10)
        s.phi11 = ti.select(jumps, jump * s.phi01 + s.phi11, s.phi11)


@ti.func
def accept_substep(s: ti.template(), k: ti.template(), step: ti.template(),
                   piece: ti.template(), sub: ti.template(), act, event, sx, new_branch,
                   m_next):
    """Accept the sub-step: the tangent step and, at an event, its saltation; the state at
    the sub-step's end, the new branch and the state entered."""
    if ti.static(k.variant.lyapunov):
        rk4_tangent(s, k, act, sub.m0, sub.mh, sub.m1, piece.h)
        saltation(s, k, piece, sub, event, sx, new_branch, m_next)
    record_engineering(s, act, piece.x, piece.v, piece.xb, piece.vb, piece.h)
    if s.recording:  # F_m where the contact ends or begins, often its extreme; the impacts
        fm = mesh_force(piece.xb, piece.vb, sub.m1, s.branch)
        note_mesh_force(s, event, fm, fm)
        note_impacts(s, k, act & event & (new_branch == BRANCH_BACK) & (s.branch != BRANCH_BACK),
                     piece.vb)
    s.x = ti.select(act, piece.xb, s.x)
    s.v = ti.select(act, piece.vb, s.v)
    s.branch = ti.select(event, new_branch, s.branch)
    enter_states(s, k, contact_state(step.zone, s.branch), step.zone, event)


@ti.func
def event_step(s: ti.template(), k: ti.template(), step: ti.template(), x_plain, v_plain, a_plain):
    """The grid step of a one-lane block, cut at every contact event: integrate to the
    step's end on the current branch, find the first exit through a contact surface, redo
    the sub-step up to it, record the section crossings of the sub-step, map the tangent
    through the saltation matrix, switch branch, and go on from there until the step ends.

    (x_plain, v_plain, a_plain): the plain RK4 step's end state and start acceleration, which is the first
    sub-step's integration to the step's end. (Masked, it would serve any L.)"""
    ta = lanes_like(step.dt, 0.0)
    n_events = int_lanes_like(s.branch, 0)
    finished = lnot(mask_like(s.branch, True))
    m_next = mesh_node(k, step.j, NODE_START, s.branch)  # mesh values at ta after an event
    first = True
    while any(finished == 0):
        act = lnot(finished)
        sub = SUBSTEP_TYPES[s.x.n](0)
        substep_mesh(s, k, step, ta, m_next, sub, act)
        piece = make_piece(s.x, s.v, x_plain, v_plain, (1.0 - ta) * step.dt, ta, 1.0, step.j)
        sub.aa = a_plain
        if not first:
            piece.xb, piece.vb, sub.aa = rk4_step(s, k, sub.m0, sub.mh, sub.m1, piece.h)
        first = False
        theta, sx, sd = detect_exit(s, k, piece, act, n_events)
        event = act & (theta >= 0.0)
        sub.rate = lanes_like(ta, 1.0)
        new_branch = s.branch
        if any(event != 0):
            cut_at_event(s, k, step, piece, sub, event, theta, sx, sd)
            new_branch = branch_after(s, sub, event, sx, sd)
            m_next = mesh_select(event, mesh_rebranch(k, sub.m1, step.j, piece.tb, new_branch),
                                 m_next)
        record_substep(s, k, step, piece, sub, act, event, sx, sd, new_branch)
        accept_substep(s, k, step, piece, sub, act, event, sx, new_branch, m_next)
        n_events += ti.select(event, 1, 0)
        ta = ti.select(event, piece.tb, ta)
        finished = finished | (act & lnot(event)) | (event & (ta >= 1.0))
