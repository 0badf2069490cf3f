"""Numba contender: the engine path of taichi_gear.engine.kernel.integrate_points.

A statement-by-statement port of the Taichi kernel (RK4 on the zone-aligned step grid,
contact events located on the Hermite interpolant with the slope-root extremum check,
Illinois regula falsi, one Newton correction on the RK4 solution, section counting towards
the back side, counts_at snapshots, divergence check, strobe points and, with Lyapunov on,
the tangent matrix with saltation, per-period monodromy and the Benettin vector), with:

* record_history off;
* no section-hit buffers (max_hits 0): only the counters ``counts`` and ``counts_at`` are
  kept. The crossing time and velocity of a section hit (the locate_root call and the
  Hermite velocity in the kernel's section block) feed only the hit arrays, so they are not
  computed; the side bookkeeping that decides *whether* and *in which direction* a line is
  crossed (extremum split included) is the kernel's;
* the kernel's extremes and contact-damping outputs are not part of the contender interface
  and are not computed.

The state is carried in scalars (x, v, the four entries of Φ, the two of u); mesh
parameters are 5-tuples (cos ωt, k, D, h, ξ) as the kernel's vec5. The root-finding helpers
take the step's three D samples as scalars rather than the stage array: an array argument
to a non-inlined Numba function costs an atomic refcount update per call, shared between
threads. rk4_step and first_exit are inlined at Numba IR level (inline="always"): measurably
faster than LLVM calls, at a few seconds of compile time. Results are bitwise those of the
Taichi kernel with fast_math off (taichi_gear's setting).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Branches (kernel.BRANCH_*)
BRANCH_BACK = -1
BRANCH_FREE = 0
BRANCH_DRIVE = 1

# Rows of the stage table (tables.STAGE_QUANTITIES).
Q_COS = 0
Q_K_DRIVE = 1
Q_K_BACK = 2
Q_D = 3
Q_H_DRIVE = 4
Q_H_BACK = 5
Q_XI_DRIVE = 6
Q_XI_BACK = 7

N_COUNTERS = 8
N_LINES = 4
MAX_EVENTS_PER_STEP = 8
ROOT_ITERATIONS = 60
TWO_PI = 2.0 * math.pi

# classify.STATUS_* bits
STATUS_DIVERGED = 1
STATUS_EVENT_LIMIT = 4


# ---------------------------------------------------------------- mesh lookups


@njit
def quadratic(y0, ym, y1, theta):
    dm, d1 = ym - y0, y1 - y0  # differences: exact for three equal values
    return y0 + theta * (4.0 * dm - d1) + theta * theta * (2.0 * d1 - 4.0 * dm)


@njit
def mesh_at(stage, j, theta, phase0j, dphij, branch):
    qk, qh, qxi = Q_K_DRIVE, Q_H_DRIVE, Q_XI_DRIVE
    if branch == BRANCH_BACK:
        qk, qh, qxi = Q_K_BACK, Q_H_BACK, Q_XI_BACK
    c = math.cos(TWO_PI * (phase0j + theta * dphij))
    k = quadratic(stage[qk, j, 0], stage[qk, j, 1], stage[qk, j, 2], theta)
    d = quadratic(stage[Q_D, j, 0], stage[Q_D, j, 1], stage[Q_D, j, 2], theta)
    h = quadratic(stage[qh, j, 0], stage[qh, j, 1], stage[qh, j, 2], theta)
    xi = quadratic(stage[qxi, j, 0], stage[qxi, j, 1], stage[qxi, j, 2], theta)
    return (c, k, d, h, xi)


@njit
def mesh_node(stage, j, i, branch):
    qk, qh, qxi = Q_K_DRIVE, Q_H_DRIVE, Q_XI_DRIVE
    if branch == BRANCH_BACK:
        qk, qh, qxi = Q_K_BACK, Q_H_BACK, Q_XI_BACK
    return (stage[Q_COS, j, i], stage[qk, j, i], stage[Q_D, j, i], stage[qh, j, i],
            stage[qxi, j, i])


@njit
def half_backlash_rate(d0, dm, d1, theta, step_dt):
    """dD/dt at fraction theta of the step; d0, dm, d1: D at its stage nodes."""
    return ((4.0 * (dm - d0) - (d1 - d0))
            + 2.0 * theta * (2.0 * (d1 - d0) - 4.0 * (dm - d0))) / step_dt


# ---------------------------------------------------------------- the model


@njit
def contact_branch(x, half_backlash):
    b = BRANCH_FREE
    if x >= half_backlash:
        b = BRANCH_DRIVE
    elif x <= -half_backlash:
        b = BRANCH_BACK
    return b


@njit
def contact_state(zone, branch):
    s = 2
    if branch == BRANCH_DRIVE:
        s = 1 if zone == 1 else 0
    elif branch == BRANCH_BACK:
        s = 3 if zone == 1 else 4
    return s


@njit
def mesh_force(x, v, m, branch):
    f = 0.0
    if branch == BRANCH_DRIVE:
        f = m[3] * (m[1] * (x - m[2]) + m[4] * v)
    elif branch == BRANCH_BACK:
        f = m[3] * (m[1] * (x + m[2]) + m[4] * v)
    return f


@njit
def acceleration(x, v, m, branch, load, amplitude, free_damping):
    return load + amplitude * m[0] - free_damping * v - mesh_force(x, v, m, branch)


@njit
def tangent_jacobian(m, branch, free_damping):
    """(stiff, damp) of J = [[0, 1], [−stiff, −damp]]."""
    stiff, damp = 0.0, free_damping
    if branch != BRANCH_FREE:
        stiff = m[3] * m[1]
        damp += m[3] * m[4]
    return stiff, damp


@njit(inline="always")  # inlined at Numba IR level: faster than an LLVM call
def rk4_step(x, v, m0, mh, m1, h, branch, load, amplitude, free_damping):
    k1x = v
    k1v = acceleration(x, v, m0, branch, load, amplitude, free_damping)
    k2x = v + 0.5 * h * k1v
    k2v = acceleration(x + 0.5 * h * k1x, k2x, mh, branch, load, amplitude, free_damping)
    k3x = v + 0.5 * h * k2v
    k3v = acceleration(x + 0.5 * h * k2x, k3x, mh, branch, load, amplitude, free_damping)
    k4x = v + h * k3v
    k4v = acceleration(x + h * k3x, k4x, m1, branch, load, amplitude, free_damping)
    xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
    vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return xn, vn, k1v


@njit
def rk4_tangent(p00, p01, p10, p11, m0, mh, m1, h, branch, free_damping):
    """The tangent RK4 step Φ' = J Φ. J Φ is written out: row 0 of J is (0, 1), so the
    first row of J Φ is Φ's second row (the kernel's 0·a + 1·b, equal for finite values);
    row 1 is (−s) a + (−d) b, which equals −s a − d b exactly."""
    s0, d0 = tangent_jacobian(m0, branch, free_damping)
    sh, dh = tangent_jacobian(mh, branch, free_damping)
    s1, d1 = tangent_jacobian(m1, branch, free_damping)
    # k1 = j0 @ phi
    k1_00 = p10
    k1_01 = p11
    k1_10 = -s0 * p00 - d0 * p10
    k1_11 = -s0 * p01 - d0 * p11
    # k2 = jh @ (phi + 0.5 h k1)
    c = 0.5 * h
    a00 = p00 + c * k1_00
    a01 = p01 + c * k1_01
    a10 = p10 + c * k1_10
    a11 = p11 + c * k1_11
    k2_00 = a10
    k2_01 = a11
    k2_10 = -sh * a00 - dh * a10
    k2_11 = -sh * a01 - dh * a11
    # k3 = jh @ (phi + 0.5 h k2)
    a00 = p00 + c * k2_00
    a01 = p01 + c * k2_01
    a10 = p10 + c * k2_10
    a11 = p11 + c * k2_11
    k3_00 = a10
    k3_01 = a11
    k3_10 = -sh * a00 - dh * a10
    k3_11 = -sh * a01 - dh * a11
    # k4 = j1 @ (phi + h k3)
    a00 = p00 + h * k3_00
    a01 = p01 + h * k3_01
    a10 = p10 + h * k3_10
    a11 = p11 + h * k3_11
    k4_00 = a10
    k4_01 = a11
    k4_10 = -s1 * a00 - d1 * a10
    k4_11 = -s1 * a01 - d1 * a11
    w = h / 6.0
    return (p00 + w * (k1_00 + 2.0 * k2_00 + 2.0 * k3_00 + k4_00),
            p01 + w * (k1_01 + 2.0 * k2_01 + 2.0 * k3_01 + k4_01),
            p10 + w * (k1_10 + 2.0 * k2_10 + 2.0 * k3_10 + k4_10),
            p11 + w * (k1_11 + 2.0 * k2_11 + 2.0 * k3_11 + k4_11))


# ---------------------------------------------------------------- interpolation, roots


@njit
def hermite(theta, ya, da, yb, db, h):
    t2 = theta * theta
    t3 = t2 * theta
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * ya + (t3 - 2.0 * t2 + theta) * h * da
            + (-2.0 * t3 + 3.0 * t2) * yb + (t3 - t2) * h * db)


@njit
def unit_quadratic_root(a, b, c):
    lo, hi = 0.0, 1.0
    f_lo = c
    root = 0.5
    for _ in range(ROOT_ITERATIONS):
        root = 0.5 * (lo + hi)
        f = (a * root + b) * root + c
        if (f > 0.0) == (f_lo > 0.0):
            lo, f_lo = root, f
        else:
            hi = root
        if hi - lo < 1e-15:
            break
    return root


@njit
def gap(theta, sx, sd, level, xa, va, xb, vb, h, d0, dm, d1, ta, tb):
    g = sx * hermite(theta, xa, va, xb, vb, h) - level
    if sd != 0.0:
        tg = ta + theta * (tb - ta)
        g -= sd * quadratic(d0, dm, d1, tg)
    return g


@njit
def gap_slope_coefficients(sx, sd, xa, va, xb, vb, h, d0, dm, d1, ta, tb):
    a = sx * (6.0 * (xa - xb) + 3.0 * h * (va + vb))
    b = sx * (-6.0 * (xa - xb) - 4.0 * h * va - 2.0 * h * vb)
    c = sx * h * va
    if sd != 0.0:
        alpha = 4.0 * (dm - d0) - (d1 - d0)
        beta = 2.0 * (d1 - d0) - 4.0 * (dm - d0)
        w = tb - ta
        b -= sd * 2.0 * beta * w * w
        c -= sd * w * (alpha + 2.0 * beta * ta)
    return a, b, c


@njit
def locate_root(lo, hi, g_lo, g_hi, sx, sd, level, xa, va, xb, vb, h, d0, dm, d1, ta, tb):
    a, b, ga, gb = lo, hi, g_lo, g_hi
    side = 0
    root = lo
    if gb == 0.0:
        root = hi
    if ga != 0.0 and gb != 0.0:
        for _ in range(ROOT_ITERATIONS):
            root = (a * gb - b * ga) / (gb - ga)
            if not (root > a and root < b):
                root = 0.5 * (a + b)
            g = gap(root, sx, sd, level, xa, va, xb, vb, h, d0, dm, d1, ta, tb)
            if g == 0.0:
                break
            if (g > 0.0) == (gb > 0.0):
                b, gb = root, g
                if side == -1:
                    ga *= 0.5
                side = -1
            else:
                a, ga = root, g
                if side == 1:
                    gb *= 0.5
                side = 1
            if (b - a) * h < 1e-13:
                break
    return root


@njit(inline="always")  # inlined at Numba IR level: faster than an LLVM call
def first_exit(sx, sd, xa, va, xb, vb, h, d0, dm, d1, ta, tb):
    g_a = max(gap(0.0, sx, sd, 0.0, xa, va, xb, vb, h, d0, dm, d1, ta, tb), 0.0)
    g_b = gap(1.0, sx, sd, 0.0, xa, va, xb, vb, h, d0, dm, d1, ta, tb)
    a, b, c = gap_slope_coefficients(sx, sd, xa, va, xb, vb, h, d0, dm, d1, ta, tb)
    lo, hi, g_lo, g_hi = 0.0, 1.0, g_a, g_b
    found = g_b < 0.0
    if c * (a + b + c) < 0.0:  # the slope changes sign: one extremum inside
        te = unit_quadratic_root(a, b, c)
        g_e = gap(te, sx, sd, 0.0, xa, va, xb, vb, h, d0, dm, d1, ta, tb)
        if g_e < 0.0:
            hi, g_hi, found = te, g_e, True
        elif g_b < 0.0:
            lo, g_lo = te, g_e
    theta = -1.0
    if found:
        theta = locate_root(lo, hi, g_lo, g_hi, sx, sd, 0.0, xa, va, xb, vb, h, d0, dm, d1, ta, tb)
    return theta


# ---------------------------------------------------------------- recording


@njit
def count_state_entry(counts, p, state, zone, recording):
    if recording:
        if state == 2:
            counts[p, 4 + 2 * (1 - zone)] += 1
        elif state == 3:
            counts[p, 5] += 1
        elif state == 4:
            counts[p, 7] += 1


@njit
def side_of(sides, line):
    return 1 if (sides >> line) & 1 else -1


@njit
def with_side(sides, line, side):
    return (sides | (1 << line)) if side > 0 else (sides & ~(1 << line))


@njit
def side_band(sides, line_single, line_double):
    """(lo, hi): x may move within [lo, hi) without changing side of a section line."""
    lo, hi = -1e300, 1e300
    for line in range(N_LINES):
        c = section_level(line, line_single, line_double)
        if side_of(sides, line) > 0:
            lo = max(lo, c)
        else:
            hi = min(hi, c)
    return lo, hi


@njit
def quiet_step(branch, v, xb, vb, d0, dm, d1, band_lo, band_hi):
    """The plain step needs no event and no section work (the engine's fast path)."""
    if branch == BRANCH_DRIVE:
        on_side = 1.0 * xb - 1.0 * d0 >= 0.0
    elif branch == BRANCH_BACK:
        on_side = -1.0 * xb - 1.0 * d0 >= 0.0
    else:
        on_side = -1.0 * xb - (-1.0) * d0 >= 0.0 and 1.0 * xb - (-1.0) * d0 >= 0.0
    return (d0 == dm and dm == d1 and on_side and v * vb >= 0.0 and xb >= band_lo
            and xb < band_hi)


@njit
def section_level(line, line_single, line_double):
    c = line_single
    if line == 1:
        c = -line_single
    elif line == 2:
        c = line_double
    elif line == 3:
        c = -line_double
    return c


# ---------------------------------------------------------------- the driver


@njit(parallel=True, fastmath=False, cache=True)
def integrate_points(point, stage, dphi, phase0, zone, n_transient, n_record, free_damping,
                     line_single, line_double, divergence_limit, lyapunov,
                     strobe, counts, counts_at, tle, monodromy, status):
    n_steps = dphi.shape[0]
    n_max = counts_at.shape[1]
    for p in prange(point.shape[0]):
        omega = point[p, 0]
        load = point[p, 1]
        amplitude = point[p, 2] * omega * omega
        period = TWO_PI / omega
        x = point[p, 3]
        v = point[p, 4]
        p00, p01, p10, p11 = 1.0, 0.0, 0.0, 1.0  # tangent map since the period began
        u0, u1 = 1.0, 0.0  # running tangent vector (Benettin)
        branch = contact_branch(x, stage[Q_D, 0, 0])
        state = contact_state(zone[0], branch)
        sides = 0
        for line in range(N_LINES):
            sides = with_side(sides, line,
                              1 if x >= section_level(line, line_single, line_double) else -1)
        band_lo, band_hi = side_band(sides, line_single, line_double)
        log_growth = 0.0
        flags = 0
        alive = True
        for m in range(n_transient + n_record):
            recording = m >= n_transient
            mr = m - n_transient
            if recording:
                for n in range(1, n_max + 1):  # counters at the start of each window K·n
                    if mr == n_record - (n_record // n) * n:
                        for c in range(N_COUNTERS):
                            counts_at[p, n - 1, c] = counts[p, c]
            for j in range(n_steps):
                step_dt = dphi[j] * period
                ph0 = phase0[j]
                dph = dphi[j]
                d0, dm, d1 = stage[Q_D, j, 0], stage[Q_D, j, 1], stage[Q_D, j, 2]
                zj = zone[j]
                if j == 0 or zj != zone[j - 1]:
                    branch = contact_branch(x, stage[Q_D, j, 0])
                new_state = contact_state(zj, branch)
                if new_state != state:
                    count_state_entry(counts, p, new_state, zj, recording)
                    state = new_state
                # ---- one grid step: the plain step when it needs no event and no section
                # work, else the step cut at every contact event ----
                q0 = mesh_node(stage, j, 0, branch)
                qh = mesh_node(stage, j, 1, branch)
                q1 = mesh_node(stage, j, 2, branch)
                xq, vq, _ = rk4_step(x, v, q0, qh, q1, step_dt, branch, load, amplitude,
                                     free_damping)
                quiet = quiet_step(branch, v, xq, vq, d0, dm, d1, band_lo, band_hi)
                if quiet:
                    if lyapunov:
                        p00, p01, p10, p11 = rk4_tangent(p00, p01, p10, p11, q0, qh, q1,
                                                         step_dt, branch, free_damping)
                    x, v = xq, vq
                ta = 0.0
                n_events = 0
                finished = quiet
                while not finished:
                    m0 = mesh_node(stage, j, 0, branch)
                    mh = mesh_node(stage, j, 1, branch)
                    if ta > 0.0:
                        m0 = mesh_at(stage, j, ta, ph0, dph, branch)
                        mh = mesh_at(stage, j, 0.5 * (ta + 1.0), ph0, dph, branch)
                    m1 = mesh_node(stage, j, 2, branch)
                    tb = 1.0
                    h = (1.0 - ta) * step_dt
                    xb, vb, _ = rk4_step(x, v, m0, mh, m1, h, branch, load, amplitude,
                                          free_damping)
                    theta = -1.0
                    sx, sd = 0.0, 0.0
                    new_branch = branch
                    if n_events < MAX_EVENTS_PER_STEP:
                        n_surfaces = 1 if branch != BRANCH_FREE else 2
                        for surface_index in range(n_surfaces):
                            cx, cd = 1.0 * branch, 1.0
                            if branch == BRANCH_FREE:
                                if surface_index == 0:
                                    cx, cd = -1.0, -1.0
                                else:
                                    cx, cd = 1.0, -1.0
                            t_s = first_exit(cx, cd, x, v, xb, vb, h, d0, dm, d1, ta, 1.0)
                            if t_s >= 0.0 and (theta < 0.0 or t_s < theta):
                                theta, sx, sd = t_s, cx, cd
                    elif branch != BRANCH_FREE or stage[Q_D, j, 0] > 0.0:
                        flags |= STATUS_EVENT_LIMIT
                    rate = 1.0
                    if theta >= 0.0:
                        tb = ta + theta * (1.0 - ta)
                        # newton == 0
                        h = (tb - ta) * step_dt
                        mh = mesh_at(stage, j, 0.5 * (ta + tb), ph0, dph, branch)
                        m1 = mesh_at(stage, j, tb, ph0, dph, branch)
                        xb, vb, _ = rk4_step(x, v, m0, mh, m1, h, branch, load, amplitude,
                                              free_damping)
                        rate = sx * vb - sd * half_backlash_rate(d0, dm, d1, tb, step_dt)
                        if rate != 0.0:
                            g = sx * xb - sd * m1[2]
                            tb = min(max(tb - g / rate / step_dt, ta), 1.0)
                        # newton == 1
                        h = (tb - ta) * step_dt
                        mh = mesh_at(stage, j, 0.5 * (ta + tb), ph0, dph, branch)
                        m1 = mesh_at(stage, j, tb, ph0, dph, branch)
                        xb, vb, _ = rk4_step(x, v, m0, mh, m1, h, branch, load, amplitude,
                                              free_damping)
                        rate = sx * vb - sd * half_backlash_rate(d0, dm, d1, tb, step_dt)
                        if branch == BRANCH_DRIVE:
                            new_branch = BRANCH_FREE if m1[2] > 0.0 else BRANCH_BACK
                        elif branch == BRANCH_BACK:
                            new_branch = BRANCH_FREE if m1[2] > 0.0 else BRANCH_DRIVE
                        else:
                            new_branch = BRANCH_DRIVE if sd < 0.0 and sx < 0.0 else BRANCH_BACK
                    else:
                        finished = True
                    # ---- sections on the sub-step [ta, tb] ----
                    surface = sx * sd * m1[2]
                    direction_ev = 1 if new_branch > branch else -1
                    sides_b = 0
                    for line in range(N_LINES):
                        c = section_level(line, line_single, line_double)
                        side_b = 1 if xb >= c else -1
                        if theta >= 0.0 and abs(c - surface) <= 1e-12 * (1.0 + abs(c)):
                            side_b = direction_ev
                        sides_b = with_side(sides_b, line, side_b)
                    if recording and (sides_b != sides or v * vb < 0.0):
                        # split at the extremum into monotone pieces; count every crossing
                        # towards the back side (crossing times feed only the hit arrays)
                        te = 1.0
                        if v * vb < 0.0:
                            ca, cb, cc = gap_slope_coefficients(1.0, 0.0, x, v, xb, vb, h,
                                                                d0, dm, d1, ta, tb)
                            te = unit_quadratic_root(ca, cb, cc)
                        x_e = hermite(te, x, v, xb, vb, h)
                        for line in range(N_LINES):
                            c = section_level(line, line_single, line_double)
                            side_b = side_of(sides_b, line)
                            side_e = side_b
                            if te < 1.0:
                                side_e = 1 if x_e >= c else -1
                            lo, s_lo = 0.0, side_of(sides, line)
                            for piece in range(2):
                                hi, s_hi = te, side_e
                                if piece == 1:
                                    hi, s_hi = 1.0, side_b
                                # record_crossing counts crossings towards the back side
                                if hi > lo and s_hi != s_lo and s_hi < 0:
                                    counts[p, line] += 1
                                lo, s_lo = hi, s_hi
                    sides = sides_b
                    # ---- accept the sub-step ----
                    if lyapunov:
                        p00, p01, p10, p11 = rk4_tangent(p00, p01, p10, p11, m0, mh, m1, h,
                                                         branch, free_damping)
                        if theta >= 0.0 and rate != 0.0:
                            a_minus = acceleration(xb, vb, m1, branch, load, amplitude,
                                                   free_damping)
                            m_plus = mesh_at(stage, j, tb, ph0, dph, new_branch)
                            a_plus = acceleration(xb, vb, m_plus, new_branch, load, amplitude,
                                                  free_damping)
                            jump = (a_plus - a_minus) * sx / rate
                            p10 = jump * p00 + p10
                            p11 = jump * p01 + p11
                    x, v = xb, vb
                    if theta >= 0.0:
                        branch = new_branch
                        n_events += 1
                        new_state = contact_state(zj, branch)
                        if new_state != state:
                            count_state_entry(counts, p, new_state, zj, recording)
                            state = new_state
                        ta = tb
                        if ta >= 1.0:
                            finished = True
                if not quiet:
                    band_lo, band_hi = side_band(sides, line_single, line_double)
                # ---- end of the grid step ----
                if not (abs(x) < divergence_limit and abs(v) < divergence_limit):
                    alive = False
                    break
            if not alive:
                flags |= STATUS_DIVERGED
                break
            # ---- end of mesh period m: strobe point, tangent renormalisation ----
            if recording:
                strobe[p, mr, 0] = x
                strobe[p, mr, 1] = v
            if lyapunov:
                w0 = p00 * u0 + p01 * u1
                w1 = p10 * u0 + p11 * u1
                norm = math.sqrt(w0 * w0 + w1 * w1)
                if recording:
                    log_growth += math.log(norm)
                    slot = mr - (n_record - n_max)
                    if slot >= 0:
                        monodromy[p, slot, 0, 0] = p00
                        monodromy[p, slot, 0, 1] = p01
                        monodromy[p, slot, 1, 0] = p10
                        monodromy[p, slot, 1, 1] = p11
                u0 = w0 / norm
                u1 = w1 / norm
                p00, p01, p10, p11 = 1.0, 0.0, 0.0, 1.0
        if lyapunov and alive:
            tle[p] = log_growth / (n_record * period)
        status[p] = flags


# ---------------------------------------------------------------- the contender interface


def run(points, grid, consts, transient, record, n_max, lyapunov) -> dict:
    """Integrate the points; the output arrays of the contender interface."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = points.shape[0]
    strobe = np.full((n, record, 2), np.nan)
    counts = np.zeros((n, N_COUNTERS), dtype=np.int32)
    counts_at = np.zeros((n, n_max, N_COUNTERS), dtype=np.int32)
    tle = np.full(n, np.nan)
    monodromy = np.full((n, n_max, 2, 2), np.nan)
    status = np.zeros(n, dtype=np.int32)
    integrate_points(
        points, np.ascontiguousarray(grid.stage, dtype=np.float64),
        np.ascontiguousarray(grid.dphi, dtype=np.float64),
        np.ascontiguousarray(grid.phase0, dtype=np.float64),
        np.ascontiguousarray(grid.zone, dtype=np.int32),
        int(transient), int(record), float(consts["free_damping"]),
        float(consts["line_single"]), float(consts["line_double"]),
        float(consts["divergence_limit"]), bool(lyapunov),
        strobe, counts, counts_at, tle, monodromy, status,
    )
    return {"strobe": strobe, "counts": counts, "counts_at": counts_at, "tle": tle,
            "monodromy": monodromy, "status": status}


def compile() -> None:
    """JIT-compile (or load from Numba's cache) on a tiny input."""
    from benchmarks.workload import workload

    points, grid, consts, _, _ = workload(1, 2)
    run(points, grid, consts, 1, 2, 2, True)
