"""The integrator: classical RK4 on one branch, its tangent step, and the root finding
that locates contact events and section crossings on a step's cubic Hermite interpolant.

A step (or sub-step) is a ``piece`` (lanes.piece_type): from (x, v) to (xb, vb) over the
fraction [ta, tb] of grid step j, of length h in time. A surface is g = sx·x − sd·D − level:
contact surfaces use sx, sd = ±1 so that g ≥ 0 on the side the branch belongs to; section
lines x = c use sx = 1, sd = 0, level = c.

Top Lyapunov exponent: tangent dynamics, not Benettin's two trajectories. The variational
equation is linear with the branch's constant-in-x Jacobian, so it rides along the same RK4
stages at little cost (``rk4_tangent``); at a contact event the tangent is mapped by the
exact saltation matrix (events.saltation).
"""

import taichi as ti

from .lanes import PIECE_TYPES, as_mask, int_lanes_like, lanes_like, lnot
from .mesh_lookup import Q_D, half_backlash_at, stage_nodes
from .model import acceleration, jacobian_times, tangent_jacobian

ROOT_ITERATIONS = 60
#: Width in θ at which the bisection for a slope's root stops.
ROOT_WIDTH = 1e-15
#: Width in time at which the regula falsi for an event or crossing stops.
ROOT_TIME_TOL = 1e-13
#: Relative distance from a line or surface below which a turning step's Bernstein hull
#: sends it to the full search (see hermite_hull).
HULL_MARGIN = 1e-9


@ti.func
def make_piece(x, v, xb, vb, h, ta, tb, j):
    """A piece from its members (ta, tb: lane vectors or numbers)."""
    return PIECE_TYPES[x.n](x=x, v=v, xb=xb, vb=vb, h=h, ta=lanes_like(x, 0.0) + ta,
                            tb=lanes_like(x, 0.0) + tb, j=j)


@ti.func
def rk4_sum(y, h, k1, k2, k3, k4):
    """The RK4 update y + h/6 (k1 + 2 k2 + 2 k3 + k4)."""
    return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@ti.func
def rk4_step(s: ti.template(), k: ti.template(), m0, mh, m1, h):
    """One classical RK4 step of size h from the block's (x, v) on its branch.

    m0, mh, m1: mesh values at the start, middle and end of the step.
    Returns (x, v, a0) with a0 the acceleration at the start.
    """
    x, v, branch, F, eps_omega2 = s.x, s.v, s.branch, s.F, s.eps_omega2
    free_damping = k.run.free_damping
    k1x = v
    k1v = acceleration(x, v, m0, branch, F, eps_omega2, free_damping)
    k2x = v + 0.5 * h * k1v
    k2v = acceleration(x + 0.5 * h * k1x, k2x, mh, branch, F, eps_omega2, free_damping)
    k3x = v + 0.5 * h * k2v
    k3v = acceleration(x + 0.5 * h * k2x, k3x, mh, branch, F, eps_omega2, free_damping)
    k4x = v + h * k3v
    k4v = acceleration(x + h * k3x, k4x, m1, branch, F, eps_omega2, free_damping)
    return rk4_sum(x, h, k1x, k2x, k3x, k4x), rk4_sum(v, h, k1v, k2v, k3v, k4v), k1v


@ti.func
def rk4_tangent_of(p00, p01, p10, p11, j0, jh, j1, h):
    """The RK4 step of size h for the tangent matrix Φ' = J Φ, J given at the start,
    middle and end of the step as (stiff, damp) pairs."""
    a00, a01, a10, a11 = jacobian_times(j0[0], j0[1], p00, p01, p10, p11)
    b00, b01, b10, b11 = jacobian_times(jh[0], jh[1], p00 + 0.5 * h * a00, p01 + 0.5 * h * a01,
                                        p10 + 0.5 * h * a10, p11 + 0.5 * h * a11)
    c00, c01, c10, c11 = jacobian_times(jh[0], jh[1], p00 + 0.5 * h * b00, p01 + 0.5 * h * b01,
                                        p10 + 0.5 * h * b10, p11 + 0.5 * h * b11)
    d00, d01, d10, d11 = jacobian_times(j1[0], j1[1], p00 + h * c00, p01 + h * c01,
                                        p10 + h * c10, p11 + h * c11)
    return (rk4_sum(p00, h, a00, b00, c00, d00), rk4_sum(p01, h, a01, b01, c01, d01),
            rk4_sum(p10, h, a10, b10, c10, d10), rk4_sum(p11, h, a11, b11, c11, d11))


@ti.func
def rk4_tangent(s: ti.template(), k: ti.template(), mask, m0, mh, m1, h):
    """The RK4 step of the variational equation on the block's branch, kept in the lanes of
    mask."""
    c0 = k.run.free_damping
    p00, p01, p10, p11 = rk4_tangent_of(
        s.phi00, s.phi01, s.phi10, s.phi11, tangent_jacobian(m0, s.branch, c0),
        tangent_jacobian(mh, s.branch, c0), tangent_jacobian(m1, s.branch, c0), h)
    s.phi00 = ti.select(mask, p00, s.phi00)
    s.phi01 = ti.select(mask, p01, s.phi01)
    s.phi10 = ti.select(mask, p10, s.phi10)
    s.phi11 = ti.select(mask, p11, s.phi11)


@ti.func
def hermite(theta, ya, da, yb, db, h):
    """Cubic Hermite interpolant of y on a step of size h, at fraction theta."""
    t2 = theta * theta
    t3 = t2 * theta
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * ya + (t3 - 2.0 * t2 + theta) * h * da
            + (-2.0 * t3 + 3.0 * t2) * yb + (t3 - t2) * h * db)


@ti.func
def piece_x(theta, piece: ti.template()):
    """x on the piece's interpolant at fraction theta of the piece."""
    return hermite(theta, piece.x, piece.v, piece.xb, piece.vb, piece.h)


@ti.func
def unit_quadratic_root(mask, a, b, c):
    """Per lane of mask, the root in [0, 1] of a θ² + b θ + c, given that the quadratic
    changes sign there: bisection, robust whatever the coefficients."""
    lo = lanes_like(a, 0.0)
    hi = lanes_like(a, 1.0)
    f_lo = c
    root = lanes_like(a, 0.5)
    active = as_mask(mask)
    iteration = 0
    while iteration < ROOT_ITERATIONS and any(active != 0):
        mid = 0.5 * (lo + hi)
        root = ti.select(active, mid, root)
        f = (a * mid + b) * mid + c
        same = (f > 0.0) == (f_lo > 0.0)
        lo = ti.select(active & same, mid, lo)
        f_lo = ti.select(active & same, f, f_lo)
        hi = ti.select(active & lnot(same), mid, hi)
        active = active & lnot(hi - lo < ROOT_WIDTH)
        iteration += 1
    return root


@ti.func
def gap(theta, sx, sd, level, piece: ti.template(), k: ti.template()):
    """g(θ) = sx·x(θ) − sd·D(θ) − level on the piece's Hermite interpolant (θ ∈ [0, 1]
    across the piece)."""
    g = sx * piece_x(theta, piece) - level
    tg = piece.ta + theta * (piece.tb - piece.ta)
    return ti.select(sd != 0.0, g - sd * half_backlash_at(k, piece.j, tg), g)


@ti.func
def gap_slope_coefficients(sx, sd, piece: ti.template(), k: ti.template()):
    """Coefficients (a, b, c) of dg/dθ = a θ² + b θ + c for ``gap``."""
    xa, va, xb, vb, h = piece.x, piece.v, piece.xb, piece.vb, piece.h
    a = sx * (6.0 * (xa - xb) + 3.0 * h * (va + vb))
    b = sx * (-6.0 * (xa - xb) - 4.0 * h * va - 2.0 * h * vb)
    c = sx * h * va
    d0, dm, d1 = stage_nodes(k, Q_D, piece.j)
    alpha = 4.0 * (dm - d0) - (d1 - d0)
    beta = 2.0 * (d1 - d0) - 4.0 * (dm - d0)
    w = piece.tb - piece.ta
    moving = sd != 0.0
    b = ti.select(moving, b - sd * 2.0 * beta * w * w, b)
    c = ti.select(moving, c - sd * w * (alpha + 2.0 * beta * piece.ta), c)
    return a, b, c


@ti.func
def locate_root(mask, lo, hi, g_lo, g_hi, sx, sd, level, piece: ti.template(),
                k: ti.template()):
    """Per lane of mask, the root of ``gap`` in [lo, hi], bracketed by g_lo, g_hi of
    opposite signs (or zero).

    Illinois regula falsi, at most ROOT_ITERATIONS, to ROOT_TIME_TOL in time."""
    a, b, ga, gb = lo, hi, g_lo, g_hi
    side = int_lanes_like(lo, 0)
    root = ti.select(gb == 0.0, hi, lo)
    active = as_mask(mask & (ga != 0.0) & (gb != 0.0))
    iteration = 0
    while iteration < ROOT_ITERATIONS and any(active != 0):
        r = (a * gb - b * ga) / (gb - ga)
        r = ti.select(lnot((r > a) & (r < b)), 0.5 * (a + b), r)
        root = ti.select(active, r, root)
        g = gap(r, sx, sd, level, piece, k)
        going = active & lnot(g == 0.0)
        same = (g > 0.0) == (gb > 0.0)
        to_b = going & same
        to_a = going & lnot(same)
        old_side = side
        b = ti.select(to_b, r, b)
        gb = ti.select(to_b, g, gb)
        ga = ti.select(to_b & (old_side == -1), ga * 0.5, ga)
        a = ti.select(to_a, r, a)
        ga = ti.select(to_a, g, ga)
        gb = ti.select(to_a & (old_side == 1), gb * 0.5, gb)
        side = ti.select(to_b, -1, ti.select(to_a, 1, side))
        active = going & lnot((b - a) * piece.h < ROOT_TIME_TOL)
        iteration += 1
    return root


@ti.func
def first_exit(mask, sx, sd, piece: ti.template(), k: ti.template()):
    """Per lane of mask, the first θ in [0, 1] at which ``gap`` (≥ 0 on the branch's own
    side) turns negative on the piece's interpolant, or −1 if it stays ≥ 0. A dip below
    zero and back inside the piece is caught through the interpolant's extremum."""
    theta = lanes_like(piece.x, -1.0)
    d0, dm, d1 = stage_nodes(k, Q_D, piece.j)
    # fast exit, the common case: D constant over the step, x ends on the branch's side
    # and moves monotonically (exactly the test below, without the interpolant)
    quiet = (sx * piece.xb - sd * d0 >= 0.0) & (piece.v * piece.vb >= 0.0)
    if ti.static(not k.variant.constant_tables):
        quiet = quiet & ((d0 == dm) & (dm == d1))
    need = mask & lnot(quiet)
    if any(need != 0):
        g_a = ti.max(gap(0.0, sx, sd, 0.0, piece, k), 0.0)
        g_b = gap(1.0, sx, sd, 0.0, piece, k)
        a, b, c = gap_slope_coefficients(sx, sd, piece, k)
        lo, hi, g_lo, g_hi = lanes_like(piece.x, 0.0), lanes_like(piece.x, 1.0), g_a, g_b
        found = as_mask(g_b < 0.0)
        turning = need & (c * (a + b + c) < 0.0)  # the slope changes sign: one extremum inside
        if any(turning != 0):
            te = unit_quadratic_root(turning, a, b, c)
            g_e = gap(te, sx, sd, 0.0, piece, k)
            dips = turning & (g_e < 0.0)
            rises = turning & lnot(g_e < 0.0) & (g_b < 0.0)
            hi = ti.select(dips, te, hi)
            g_hi = ti.select(dips, g_e, g_hi)
            found = found | dips
            lo = ti.select(rises, te, lo)
            g_lo = ti.select(rises, g_e, g_lo)
        crossing = need & found
        if any(crossing != 0):
            theta = ti.select(crossing, locate_root(crossing, lo, hi, g_lo, g_hi, sx, sd, 0.0,
                                                    piece, k), theta)
    return theta


@ti.func
def hermite_hull(piece: ti.template()):
    """Bounds (lo, hi) of the piece's cubic Hermite interpolant of x over the whole piece,
    from its Bernstein control points x, x + h v/3, xb − h vb/3, xb (a Bézier curve lies
    in the hull of its control points), and a margin that covers the rounding of the
    interpolant's evaluation many times over."""
    p1 = piece.x + piece.h * piece.v / 3.0
    p2 = piece.xb - piece.h * piece.vb / 3.0
    lo = ti.min(ti.min(piece.x, p1), ti.min(p2, piece.xb))
    hi = ti.max(ti.max(piece.x, p1), ti.max(p2, piece.xb))
    margin = HULL_MARGIN * (1.0 + ti.max(ti.abs(lo), ti.abs(hi)))
    return lo, hi, margin

