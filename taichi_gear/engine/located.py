"""The located search of the exact integrator: one lane's grid step with every contact
event, turning point and section crossing found on the closed form (engine.closed_form).

Two passes over the same pieces, so that what a run records never changes its motion:

* **dynamics** (``located_step``): the step is walked left to right in intervals on
  which x is provably split into at most three monotone parts (``interval_level``: the
  Hermite enclosure of x clear of the branch's contact surfaces, or the sign of v, x'' or
  x‴ kept over the interval, ``keeps_sign``); the turning points are located, and the
  first contact surface crossed ends the piece (``cross_surface``), the next starting
  there on the other branch. Only the surfaces decide, so a map, a sweep and a trajectory
  take the same steps, bit for bit.
* **records** (``record_piece``, read-only on a finished piece): in the recorded window
  the same walk with the section lines in place of the surfaces: a line is crossed in a
  monotone part exactly when x ends on its other side; crossings are counted (and located
  where hits are kept), turning points go to the grazing records; and the history's
  samples and the extremes are taken on the closed form. Where only the lines' crossings
  are counted (a map's kernel), a piece whose enclosure reaches no line but those on its
  contact surfaces records its event's crossing without the walk
  (``crosses_surface_lines_only``: only an event crosses a line on those surfaces).
"""

import taichi as ti

from taichi_gear.conventions import BRANCH_BACK, BRANCH_FREE, STATUS_EVENT_LIMIT
from taichi_gear.params import EXACT_STEPS

from .closed_form import (
    HERMITE_ERROR,
    ROUNDING_MARGIN,
    bernstein_extremes,
    bernstein_hull,
    derived_state,
    find_root,
    force_bernstein,
    hull,
    keeps_sign,
    model_acceleration,
    new_piece,
    piece_moments,
    piece_state,
    surface_crossed,
    surfaces_clear,
    tangent_times,
)
from .contract import N_LINES
from .lanes import (
    f64,
    i32,
    int_lanes_like,
    lane_value,
    lanes_like,
    lnot,
    with_lane,
)
from .model import contact_state
from .record import (
    close_state_time,
    count_state_entry,
    note_extremum,
    note_impact,
    record_crossing,
    section_level,
    side_band,
    side_of,
    with_side,
)

#: Relative distance within which a section line is the contact surface just crossed.
SURFACE_MATCH = 1e-12
#: Intervals one walk may take before it stops looking (the point is then flagged with
#: STATUS_EVENT_LIMIT), and the relative width below which an interval is decomposed
#: without the third-derivative test.
MAX_INTERVALS = 400
MIN_WIDTH = 1e-10
#: Pieces one grid step may have (contact events + 1) before the rest is taken whole.
MAX_PIECES = 9
#: History samples a mesh period, and per grid step: the exact integrator's history,
#: taken on the closed form between the grid's nodes (whatever params.EXACT_STEPS is).
HISTORY_PER_PERIOD = 256
HISTORY_SAMPLES = HISTORY_PER_PERIOD // EXACT_STEPS
#: The longest part, in radians of a piece's fastest motion max(ω, √κ, c0), over which the
#: engineering sums take one degree-7 rule (its error then below 1e-8 of the part's x²).
ENGINEERING_REACH = 1.0
#: The walks: the motion (contact surfaces decide), or the records (section lines).
DYNAMICS, RECORDS = 0, 1

#: What the located search of one lane carries through a grid step: the branch, the side
#: mask, the tangent map Φ, the status bits, and its work and damping sums.
WORK = ti.types.struct(branch=i32, sides=i32, phi00=f64, phi01=f64, phi10=f64, phi11=f64,
                       flags=i32, evaluations=i32, events=i32, damping=f64)


@ti.func
def lane_work(s: ti.template(), lane):
    """The WORK of lane ``lane`` of the block at the step's start."""
    return WORK(branch=lane_value(s.branch, lane), sides=lane_value(s.sides, lane),
                phi00=lane_value(s.phi00, lane), phi01=lane_value(s.phi01, lane),
                phi10=lane_value(s.phi10, lane), phi11=lane_value(s.phi11, lane),
                flags=0, evaluations=0, events=0, damping=0.0)


@ti.func
def x_enclosure(p: ti.template(), e0: ti.template(), e1: ti.template(), d):
    """Bounds of x over an interval of length d of piece p from STATE e0 to e1: the cubic
    Hermite interpolant's hull widened by its error bound M4 d⁴/384 and the rounding
    margin."""
    widen = p.m4 * (d * d * d * d * HERMITE_ERROR) + ROUNDING_MARGIN * p.scale
    lo, hi = hull(e0.x, e0.v, e1.x, e1.v, d)
    return lo - widen, hi + widen


@ti.func
def crosses_surface_lines_only(k: ti.template(), w: ti.template(), p: ti.template(),
                               q: ti.template(), e0: ti.template(), e1: ti.template(), d):
    """Whether a piece of length d from STATE e0 to e1 provably crosses no section line but
    those at its contact surfaces x = ±D, which only its ending event can cross (a piece
    ends at the first surface it reaches): x's enclosure stays on every other line's
    recorded side. Its records are then that event's crossing alone (record_event_line),
    what the records walk would find there with more work."""
    lo, hi = x_enclosure(p, e0, e1, d)
    clear = True
    for line in ti.static(range(N_LINES)):
        c = section_level(line, k)
        if (c != q.D) & (c != -q.D):
            clear = clear & ti.select(side_of(w.sides, line) > 0, lo >= c, hi < c)
    return clear


@ti.func
def record_event_line(s: ti.template(), k: ti.template(), step: ti.template(),
                      w: ti.template(), lane, surface, direction, t_event, v, h):
    """The section lines on the contact surface an event reaches at t_event with velocity
    v: crossed in the event's direction (as record_part_lines records them at an event)."""
    for line in range(N_LINES):  # dynamic: one copy of the record
        c = section_level(line, k)
        on_surface = ti.abs(c - surface) <= SURFACE_MATCH * (1.0 + ti.abs(c))
        if on_surface & (direction != side_of(w.sides, line)):
            record_line_crossing(s, k, step, w, lane, line, t_event, v, direction, h)


@ti.func
def interval_level(s: ti.template(), k: ti.template(), w: ti.template(), p: ti.template(),
                   q: ti.template(), e0: ti.template(), e1: ti.template(), d, h, mode):
    """What an interval of length d from STATE e0 to e1 on piece p needs: −1 nothing (the
    Hermite enclosure of x clears the branch's surfaces (DYNAMICS) or the section lines
    around x, x monotone where turning points are recorded (RECORDS)); 1: x is monotone;
    2: x'' keeps its sign (v has at most one root); 3: x‴ does (x'' at most one, v at most
    two); 0: none of these is proven, halve it (NUMERICS.md, "The exact integrator")."""
    lo, hi = x_enclosure(p, e0, e1, d)
    clear = surfaces_clear(lo, hi, w.branch, q.D)
    if mode == RECORDS:
        band_lo, band_hi = side_band(w.sides, k)
        clear = (lo >= band_lo) & (hi < band_hi)
    looked_at = not clear  # the v enclosure, only where it decides
    if ti.static(k.variant.grazing):  # every turning point recorded: monotone or not
        looked_at = looked_at | (mode == RECORDS)
    level = -1
    if looked_at:
        d4 = d * d * d * d * HERMITE_ERROR
        margin = ROUNDING_MARGIN * p.scale
        v_lo, v_hi = hull(e0.v, e0.a, e1.v, e1.a, d)
        v_margin = p.m5 * d4 + margin * (1.0 + q.w + ti.sqrt(p.kap) + q.c0)
        monotone = (v_lo - v_margin > 0.0) | (v_hi + v_margin < 0.0)
        if ti.static(k.variant.grazing):  # noqa: SIM102 - compile-time branch
            if mode == RECORDS:
                clear = clear & monotone
        level = 0
        if clear:
            level = -1
        elif monotone:
            level = 1
        elif keeps_sign(e0.a, e1.a, p.m3, d):
            level = 2
        elif keeps_sign(e0.j, e1.j, p.m4, d) | (d < MIN_WIDTH * h):
            level = 3
    return level


@ti.func
def turning_points(p: ti.template(), q: ti.template(), w: ti.template(), level, t,
                   e0: ti.template(), t1, e1: ti.template(), h):
    """The turning points of x (roots of v) in [t, t1], in order, at most two: none at
    level 1; at level 2 one where v changes sign; at level 3 one on each side of the root
    of x'' (v is monotone on each). Returns their count, times and STATEs."""
    split, e_split = t1, e1
    turn_1, turn_2, e_turn_1, e_turn_2, turns = t1, t1, e1, e1, 0
    # x'''s root, then v's on each side (none at level 1): one copy of the root finder
    for task in range(ti.select(level >= 2, 3, 0)):
        which, lo_t, hi_t, e_a, e_b = 2, t, t1, e0, e1
        go = (level == 3) & (e0.a * e1.a < 0.0)
        if task == 1:
            which, lo_t, hi_t, e_a, e_b = 1, t, split, e0, e_split
        elif task == 2:
            which, lo_t, hi_t, e_a, e_b = 1, split, t1, e_split, e1
        if task > 0:
            go = (level >= 2) & (hi_t > lo_t) & (e_a.v * e_b.v < 0.0)
        if go:
            root, e_root, n = find_root(p, q, which, 0.0, e_a, lo_t, e_b, hi_t, h)
            w.evaluations += n
            if task == 0:
                split, e_split = root, e_root
            elif turns == 0:
                turn_1, e_turn_1, turns = root, e_root, 1
            else:
                turn_2, e_turn_2, turns = root, e_root, 2
    return turns, turn_1, e_turn_1, turn_2, e_turn_2


@ti.func
def record_part_lines(s: ti.template(), k: ti.template(), step: ti.template(),
                      w: ti.template(), lane, p: ti.template(), q: ti.template(),
                      e_start: ti.template(), part_start, e_end: ti.template(), part_end,
                      x_end, event, surface, direction, h):
    """The section lines crossed in a monotone part of the record that ends at part_end
    with x = x_end (at a contact event: on the surface, whose own line the event crosses in
    its direction): counted, and where hits are kept located on the closed form."""
    for line in range(N_LINES):  # dynamic: one copy of the root finder
        c = section_level(line, k)
        side_end = ti.select(x_end >= c, 1, -1)
        on_surface = event & (ti.abs(c - surface) <= SURFACE_MATCH * (1.0 + ti.abs(c)))
        if on_surface:
            side_end = direction
        if side_end != side_of(w.sides, line):
            t_cross, v_cross = part_end, e_end.v
            if (k.run.keep_hits != 0) & lnot(on_surface):
                t_cross, e_cross, n = find_root(p, q, 0, c, e_start, part_start, e_end,
                                                part_end, h)
                v_cross = e_cross.v
                w.evaluations += n
            record_line_crossing(s, k, step, w, lane, line, t_cross, v_cross, side_end, h)


@ti.func
def record_line_crossing(s: ti.template(), k: ti.template(), step: ti.template(),
                         w: ti.template(), lane, line, t_cross, v_cross, side, h):
    """Lane ``lane``'s crossing of section line ``line`` at time t_cross of the step with
    velocity v_cross, to its ``side``: recorded (record.record_crossing) and the side mask
    moved on."""
    one = int_lanes_like(s.branch, lane) == ti.Vector([i for i in ti.static(range(s.x.n))])
    phase = step.phase0 + t_cross / h * step.dphi
    w.flags |= lane_value(record_crossing(s, k, one, line, lanes_like(s.x, phase),
                                          lanes_like(s.x, v_cross),
                                          int_lanes_like(s.branch, side)), lane)
    w.sides = with_side(w.sides, line, side)


@ti.func
def monotone_parts(s: ti.template(), k: ti.template(), step: ti.template(),
                   w: ti.template(), lane, p: ti.template(), q: ti.template(), t,
                   e0: ti.template(), t1, e1: ti.template(), level, h, mode, tb, ends_on,
                   surface_b, direction_b):
    """Walk the interval [t, t1] through its monotone parts, in order. DYNAMICS: the
    first contact surface crossed ends it (returned: whether, when, the piece's STATE
    there, the surface and the direction). RECORDS: the section lines crossed are
    recorded (at tb, the piece's end, a contact event on ``surface_b`` in ``direction_b``
    where ``ends_on``), and each turning point's x goes to the grazing records."""
    turns, turn_1, e_turn_1, turn_2, e_turn_2 = turning_points(p, q, w, level, t, e0, t1,
                                                               e1, h)
    event = False
    t_event, e_event = t1, e1
    surface, direction = 0.0, 0
    part_start, e_start = t, e0
    for part in range(turns + 1):
        part_end, e_end = t1, e1
        if part < turns:
            part_end, e_end = turn_1, e_turn_1
            if part == 1:
                part_end, e_end = turn_2, e_turn_2
        x_end = e_end.x
        if mode == DYNAMICS:
            surface, direction = surface_crossed(w.branch, x_end, q.D)
            if direction != 0:
                event = True
                t_event, e_event, n = find_root(p, q, 0, surface, e_start, part_start, e_end,
                                                part_end, h)
                w.evaluations += n
                break
        else:
            at_event = ends_on & (part_end == tb)
            record_part_lines(s, k, step, w, lane, p, q, e_start, part_start, e_end, part_end,
                              x_end, at_event, surface_b, direction_b, h)
            if ti.static(k.variant.grazing):  # noqa: SIM102 - compile-time branch
                if part < turns:  # a turning point: its x for the records
                    note_extremum(k, s.p0 + lane, x_end, x_end > e_start.x)
        part_start, e_start = part_end, e_end
    return event, t_event, e_event, surface, direction


@ti.func
def walk(s: ti.template(), k: ti.template(), step: ti.template(), w: ti.template(), lane,
         p: ti.template(), q: ti.template(), ta, e_a: ti.template(), tb, e_b: ti.template(),
         h, mode, ends_on, surface_b, direction_b):
    """The walk of piece p from ta (STATE e_a) to tb (STATE e_b) in intervals that double
    after each success and halve where nothing is proven (see the module's docstring).
    Returns, for DYNAMICS, the first contact event as monotone_parts gives it."""
    t, e0, d = ta, e_a, tb - ta
    first = True  # the first interval is the whole walk: e_b
    intervals = 0
    event = False
    t_event, e_event = tb, e_b
    surface, direction = 0.0, 0
    while t < tb:
        if intervals >= MAX_INTERVALS:  # give up looking: the rest is taken whole
            w.flags |= STATUS_EVENT_LIMIT
            break
        intervals += 1
        t1 = ti.min(t + d, tb)
        if tb - t1 < MIN_WIDTH * h:
            t1 = tb
        d = t1 - t
        e1 = e_b
        if (not first) & (t1 != tb):
            e1 = piece_state(p, q, t1)
            w.evaluations += 1
        first = False
        level = interval_level(s, k, w, p, q, e0, e1, d, h, mode)
        if level == 0:
            d *= 0.5
            continue
        if level > 0:
            event, t_event, e_event, surface, direction = monotone_parts(
                s, k, step, w, lane, p, q, t, e0, t1, e1, level, h, mode, tb, ends_on,
                surface_b, direction_b)
        if event:
            break
        t, e0 = t1, e1
        d *= 2.0
    if not event:  # the walk's end (not the last monotone interval's, which may fall short)
        t_event, e_event = tb, e_b
    return event, t_event, e_event, surface, direction


@ti.func
def record_samples(s: ti.template(), k: ti.template(), step: ti.template(), lane,
                   p: ti.template(), q: ti.template(), ta, e_a: ti.template(), tb, h):
    """The history's samples of the piece p in [ta, tb), and the extremes there, on the
    closed form (HISTORY_SAMPLES a grid step)."""
    period = s.window_period + k.run.n_transient
    keep, measure = False, False
    if ti.static(k.variant.history):
        keep = period >= k.run.history_from
    if ti.static(k.variant.diagnostics):
        measure = s.recording != 0
    if keep | measure:
        for i in range(HISTORY_SAMPLES):  # dynamic: one copy of the sample
            tau = i * h / HISTORY_SAMPLES
            if (tau >= ta) & (tau < tb):
                e = e_a
                if tau > ta:
                    e = piece_state(p, q, tau)
                force = ti.select(p.branch != BRANCH_FREE,
                                  p.kap * (e.x - p.branch * q.D) + (p.damp - q.c0) * e.v, 0.0)
                if ti.static(k.variant.history):  # noqa: SIM102 - compile-time branch
                    if keep:
                        slot = ((period - k.run.history_from) * k.run.dphi.shape[0]
                                + step.j) * HISTORY_SAMPLES + i
                        record_history_sample(k, s.p0 + lane, slot, e.x, e.v, force,
                                              contact_state(step.zone, p.branch))
                if measure:
                    track_sample(s, lane, e.x, e.v, force)


@ti.func
def record_history_sample(k: ti.template(), p, slot, x, v, force, state):
    """x, v, F_m and the meshing state of point p in history slot ``slot``."""
    k.run.history_f[p, slot, 0] = x
    k.run.history_f[p, slot, 1] = v
    k.run.history_f[p, slot, 2] = force
    k.run.history_state[p, slot] = state


@ti.func
def track_sample(s: ti.template(), lane, x, v, force):
    """The extremes of x, v and F_m, at a sample of lane ``lane`` (record.track_extremes
    adds the grid's nodes)."""
    s.x_min = with_lane(s.x_min, lane, ti.min(lane_value(s.x_min, lane), x))
    s.x_max = with_lane(s.x_max, lane, ti.max(lane_value(s.x_max, lane), x))
    s.v_min = with_lane(s.v_min, lane, ti.min(lane_value(s.v_min, lane), v))
    s.v_max = with_lane(s.v_max, lane, ti.max(lane_value(s.v_max, lane), v))
    s.fm_min = with_lane(s.fm_min, lane, ti.min(lane_value(s.fm_min, lane), force))
    s.fm_max = with_lane(s.fm_max, lane, ti.max(lane_value(s.fm_max, lane), force))


@ti.func
def piece_engineering(s: ti.template(), k: ti.template(), lane, p: ti.template(),
                      q: ti.template(), ta, e_a: ti.template(), tb, e_b: ti.template(), whole):
    """The engineering sums of lane ``lane`` over piece p from ta (STATE e_a) to tb (e_b)
    (exact.whole_step_engineering for one piece): the time in its state, the moments of x
    and F_m's extremes on degree-7 interpolants, in parts of at most ENGINEERING_REACH
    radians of its fastest motion (max(ω, √κ, c0)), each part's end on the closed form.
    Where the step was taken ``whole`` (located only for its records), only a step too
    long for one part: the others have their sums from the whole step."""
    rate = ti.max(q.w, ti.select(p.branch != BRANCH_FREE, ti.sqrt(p.kap), q.c0))
    span = tb - ta
    parts = ti.max(1, ti.cast(ti.ceil(span * rate / ENGINEERING_REACH), i32))
    if lnot(whole) | (parts > 1):
        s.state_clock = with_lane(s.state_clock, lane, lane_value(s.state_clock, lane) + span)
        e0 = e_a
        t0 = ta
        for part in range(parts):  # dynamic: one copy of the sums
            t1, e1 = tb, e_b
            if part < parts - 1:
                t1 = ta + span * (part + 1) / parts
                e1 = piece_state(p, q, t1)
            add_part_engineering(s, lane, p, q, e0, e1, t1 - t0)
            t0, e0 = t1, e1


@ti.func
def add_part_engineering(s: ti.template(), lane, p: ti.template(), q: ti.template(),
                         e0: ti.template(), e1: ti.template(), d):
    """The moments of x and F_m's extremes of one part of length d of piece p, from STATE
    e0 to e1, added to lane ``lane``'s."""
    first, second = piece_moments(e0.x, e0.v, e0.a, e0.j, e1.x, e1.v, e1.a, e1.j, d)
    s.dte_first = with_lane(s.dte_first, lane, lane_value(s.dte_first, lane) + first)
    s.dte_second = with_lane(s.dte_second, lane, lane_value(s.dte_second, lane) + second)
    b0, b1, b2, b3, b4, b5, b6, b7 = force_bernstein(
        p.kap, p.damp - q.c0, p.branch * q.D, e0.x, e0.v, e0.a, e0.j, e0.s4, e1.x, e1.v, e1.a,
        e1.j, e1.s4, d)
    lo, hi = bernstein_hull(b0, b1, b2, b3, b4, b5, b6, b7)
    fm_lo, fm_hi = lane_value(s.fm_min, lane), lane_value(s.fm_max, lane)
    if (hi > fm_hi) | (lo < fm_lo):
        least, greatest = bernstein_extremes(b0, b1, b2, b3, b4, b5, b6, b7)
        s.fm_min = with_lane(s.fm_min, lane, ti.min(fm_lo, least))
        s.fm_max = with_lane(s.fm_max, lane, ti.max(fm_hi, greatest))


@ti.func
def cross_surface(s: ti.template(), k: ti.template(), step: ti.template(), w: ti.template(),
                  lane, p: ti.template(), q: ti.template(), t_event, e_event: ti.template(),
                  surface, direction):
    """End the piece p on the contact surface at t_event: its damping and tangent map, the
    saltation S = [[1, 0], [(a⁺ − a⁻)/v, 1]] (the surface g = ±(x ∓ D), D constant in a
    zone), the branch beyond it and the state entered. Returns the new piece and its
    STATE at its start."""
    new_branch = ti.select(w.branch == BRANCH_FREE, direction, BRANCH_FREE)
    w.damping += (t_event - p.tp) * p.damp
    w.phi00, w.phi01, w.phi10, w.phi11 = tangent_times(e_event, w.phi00, w.phi01, w.phi10,
                                                       w.phi11)
    p_next = new_piece(q, surface, e_event.v, new_branch, t_event, e_event.ct, e_event.st)
    e_next = derived_state(p_next, q, surface, e_event.v, e_event.ct, e_event.st,
                           1.0, 0.0, 0.0, 1.0)
    if e_event.v != 0.0:
        a_minus = model_acceleration(surface, e_event.v, e_event.ct, w.branch, p.kap, p.damp,
                                     q.D, q.F, q.A)
        jump = (e_next.a - a_minus) / e_event.v
        w.phi10 += jump * w.phi00
        w.phi11 += jump * w.phi01
    if s.recording and (new_branch == BRANCH_BACK):  # a back-side impact
        note_impact(k, s.p0 + lane, e_event.v)
    w.branch = new_branch
    enter_state(s, k, lane, contact_state(step.zone, new_branch), step.zone)
    w.events += 1
    return p_next, e_next


@ti.func
def enter_state(s: ti.template(), k: ti.template(), lane, state, zone):
    """Lane ``lane`` enters meshing state ``state`` (record.enter_states for one lane)."""
    if s.recording and (state != lane_value(s.state, lane)):
        count_state_entry(k, s.p0 + lane, state, zone)
        close_state_time(k, s.p0 + lane, lane_value(s.state, lane),
                         lane_value(s.state_clock, lane))
        s.state_clock = with_lane(s.state_clock, lane, 0.0)
    s.state = with_lane(s.state, lane, state)


@ti.func
def located_step(s: ti.template(), k: ti.template(), step: ti.template(), lane,
                 q: ti.template(), p_first: ti.template(), start: ti.template(),
                 end: ti.template(), whole):
    """The grid step of one lane through its pieces (see the module's docstring): each
    walked for its contact events (DYNAMICS; not where ``whole``, the propagator's step
    that crosses no surface), then for its records (RECORDS, in the recorded window) and
    its history samples; at an event the next piece starts on the surface
    (``cross_surface``), the last one ends at the step's end.

    p_first: the piece from the step's start; start, end: its STATEs at the step's start
    and end; whole: the step was taken whole (only its records are left to take)."""
    h = lane_value(step.dt, lane)
    w = lane_work(s, lane)
    p = p_first
    e0 = start
    e_end = end
    t = 0.0
    for piece in range(MAX_PIECES):  # dynamic: one copy of the walk
        if piece > 0:
            e_end = piece_state(p, q, h)
            w.evaluations += 1
        event = False
        t_event, e_event, e_b = h, e_end, e_end
        surface, direction = 0.0, 0
        for mode in range(1 + s.recording):  # DYNAMICS, then RECORDS: one copy of the walk
            run = ((mode == DYNAMICS) & lnot(whole)) | (mode == RECORDS)
            # a map's records, the lines' counts: where the piece crosses only the lines at
            # its surfaces, the event's crossing without the walk (not on the last piece,
            # which an event limit takes whole, across its surfaces)
            if ti.static(not k.variant.grazing):  # noqa: SIM102 - compile-time branch
                if (mode == RECORDS) & (piece < MAX_PIECES - 1):  # noqa: SIM102 - in RECORDS only
                    if crosses_surface_lines_only(k, w, p, q, e0, e_b, t_event - t):
                        run = False
                        if event:
                            record_event_line(s, k, step, w, lane, surface, direction,
                                              t_event, e_b.v, h)
            if run:
                ev, te, ee, su, di = walk(s, k, step, w, lane, p, q, t, e0, t_event, e_b, h,
                                          mode, event, surface, direction)
                if mode == DYNAMICS:
                    event, t_event, e_event, surface, direction = ev, te, ee, su, di
                    if event & (piece == MAX_PIECES - 1):  # one too many: the rest whole
                        w.flags |= STATUS_EVENT_LIMIT
                        event, t_event, e_event = False, h, e_end
                    e_b = e_event
                    if event:
                        e_b.x = surface  # the piece ends on the surface
        if s.recording:
            piece_engineering(s, k, lane, p, q, t, e0, t_event, e_b, whole)
        if ti.static(k.variant.history or k.variant.diagnostics):
            record_samples(s, k, step, lane, p, q, t, e0, t_event, h)
        if not event:
            break
        p, e0 = cross_surface(s, k, step, w, lane, p, q, t_event, e_event, surface,
                              direction)
        t = t_event
    w.damping += (h - p.tp) * p.damp  # the last piece, to the step's end
    w.phi00, w.phi01, w.phi10, w.phi11 = tangent_times(e_end, w.phi00, w.phi01, w.phi10,
                                                       w.phi11)
    store_lane(s, k, w, lane, e_end, whole)


@ti.func
def store_lane(s: ti.template(), k: ti.template(), w: ti.template(), lane, e: ti.template(),
               whole):
    """The located step's end (STATE e of its last piece), branch, sides, tangent map,
    damping, status and work, back into lane ``lane`` of the block (in the transient the
    sides are those of x); where the step was taken ``whole``, its sides, status and work."""
    sides = w.sides
    if not s.recording:
        sides = scalar_sides(e.x, k)
    s.sides = with_lane(s.sides, lane, sides)
    s.flags = with_lane(s.flags, lane, lane_value(s.flags, lane) | w.flags)
    s.n_evaluations = with_lane(s.n_evaluations, lane,
                                lane_value(s.n_evaluations, lane) + w.evaluations)
    if not whole:
        s.x = with_lane(s.x, lane, e.x)
        s.v = with_lane(s.v, lane, e.v)
        s.branch = with_lane(s.branch, lane, w.branch)
        s.n_events = with_lane(s.n_events, lane, lane_value(s.n_events, lane) + w.events)
        if ti.static(k.variant.lyapunov):
            s.phi00 = with_lane(s.phi00, lane, w.phi00)
            s.phi01 = with_lane(s.phi01, lane, w.phi01)
            s.phi10 = with_lane(s.phi10, lane, w.phi10)
            s.phi11 = with_lane(s.phi11, lane, w.phi11)
        if ti.static(k.variant.diagnostics):  # noqa: SIM102 - compile-time branch
            if s.recording:
                s.damping = with_lane(s.damping, lane, lane_value(s.damping, lane) + w.damping)


@ti.func
def scalar_sides(x, k: ti.template()):
    """The side mask of one position x (record.sides_of for a number)."""
    sides = 0
    for line in ti.static(range(N_LINES)):
        sides = with_side(sides, line, ti.select(x >= section_level(line, k), 1, -1))
    return sides
