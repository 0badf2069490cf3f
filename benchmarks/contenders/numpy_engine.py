"""The engine's algorithm in plain NumPy, vectorised over all parameter points.

What a user without Taichi would write: the time loop (mesh periods × grid steps) is a
Python loop and everything per point is a NumPy array operation over all live points at
once. It follows the engine path of taichi_gear.engine.kernel.integrate_points with no
history and no section-hit buffers (only the counters):

* classical RK4 on the zone-aligned step grid, the branch's mesh parameters at the three
  stage nodes (``mesh_node``) or, after a cut, at fractions of the step (``mesh_at``);
* contact events as ``first_exit``: the gap g = sx·x − sd·D on the step's cubic Hermite
  interpolant, turning negative at the end or at an interior extremum (slope root by the
  kernel's bisection); for the points with an event, Illinois regula falsi (``locate_root``)
  on the interpolant, one Newton step on the RK4 solution, the step redone up to the
  crossing, then continued on the new branch (a pass over the points that still have part
  of the step left, at most MAX_EVENTS_PER_STEP events per step);
* section sides of x = Ds, −Ds, Dd, −Dd and crossings towards the back side, with the
  sub-step split at an extremum of x; state entries of the ``events`` convention;
  counts_at snapshots at the window starts; divergence;
* strobe points; with ``lyapunov`` the tangent matrix on the same RK4 stages, the saltation
  matrix at every event, the per-period tangent maps of the last n_max periods and the
  Benettin vector for the finite-time TLE (NaN without Lyapunov).

Arithmetic is written in the kernel's order so that results agree to rounding. Section
crossings are only counted, not located (their phase and velocity feed the hit buffers,
which this contender does not keep). A diverged point is dropped from the working arrays,
as the kernel's thread stops.
"""

from __future__ import annotations

import math

import numpy as np

from taichi_gear.conventions import STATUS_DIVERGED, STATUS_EVENT_LIMIT

BRANCH_BACK, BRANCH_FREE, BRANCH_DRIVE = -1, 0, 1
Q_COS, Q_K_DRIVE, Q_K_BACK, Q_D, Q_H_DRIVE, Q_H_BACK, Q_XI_DRIVE, Q_XI_BACK = range(8)
N_COUNTERS = 8
MAX_EVENTS_PER_STEP = 8
ROOT_ITERATIONS = 60
TWO_PI = 2.0 * math.pi

#: contact_state: STATE_OF[zone, branch + 1] (double drive 0, single drive 1, free 2,
#: single back 3, double back 4).
STATE_OF = np.array([[4, 2, 0], [3, 2, 1]], dtype=np.int8)
#: count_state_entry: counter column of an entry into state s in zone z, −1 for none.
ENTRY_COLUMN = np.array([[-1, -1, 6, 5, 7], [-1, -1, 4, 5, 7]])

#: unit_quadratic_root: the kernel bisects until hi − lo < 1e-15, i.e. exactly
#: BISECTIONS halvings (2^-50 < 1e-15 ≤ 2^-49). The first SKIP_LEVEL levels are taken
#: from the closed-form root and checked (fallback: the whole bisection).
BISECTIONS = 50
SKIP_LEVEL = 40
assert 2.0 ** -BISECTIONS < 1e-15 <= 2.0 ** -(BISECTIONS - 1)


# ------------------------------------------------------------------ helpers


def _take(m, e):
    """Rows e of a mesh tuple whose entries are scalars or arrays."""
    return tuple(q[e] if isinstance(q, np.ndarray) else q for q in m)


def _mix(mask, a, b):
    return tuple(np.where(mask, qa, qb) for qa, qb in zip(a, b))


def hermite(theta, ya, da, yb, db, h):
    t2 = theta * theta
    t3 = t2 * theta
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * ya + (t3 - 2.0 * t2 + theta) * h * da
            + (-2.0 * t3 + 3.0 * t2) * yb + (t3 - t2) * h * db)


def _bisect(a, b, c, lo, hi, pos_c, iterations):
    root = lo
    for _ in range(iterations):
        root = 0.5 * (lo + hi)
        f = (a * root + b) * root + c
        same = (f > 0.0) == pos_c  # f_lo always keeps the sign test of c
        lo = np.where(same, root, lo)
        hi = np.where(same, hi, root)
    return root


def unit_quadratic_root(a, b, c):
    """The kernel's bisection root in [0, 1] of a θ² + b θ + c (a sign change there).

    The bisection visits dyadic points only; its bracket after SKIP_LEVEL halvings is the
    level-SKIP_LEVEL cell holding the sign change, found here from the closed-form root and
    checked, after which the last halvings run as in the kernel."""
    pos_c = c > 0.0
    disc = np.maximum(b * b - 4.0 * a * c, 0.0)
    q = -0.5 * (b + np.copysign(np.sqrt(disc), b))
    r1 = q / a
    r2 = c / q
    r = np.where((r1 >= 0.0) & (r1 <= 1.0), r1, r2)
    r = np.where(a == 0.0, -c / b, r)
    cell = 2.0 ** -SKIP_LEVEL
    lo = np.clip(np.floor(r / cell) * cell, 0.0, 1.0 - cell)
    hi = lo + cell
    f_lo = (a * lo + b) * lo + c
    f_hi = (a * hi + b) * hi + c
    ok = (np.isfinite(lo) & ((lo == 0.0) | ((f_lo > 0.0) == pos_c))
          & ((hi == 1.0) | ((f_hi > 0.0) != pos_c)))
    lo = np.where(ok, lo, 0.0)
    hi = np.where(ok, hi, 1.0)
    root = _bisect(a, b, c, lo, hi, pos_c, BISECTIONS - SKIP_LEVEL)
    bad = np.nonzero(~ok)[0]
    if bad.size:
        root[bad] = _bisect(a[bad], b[bad], c[bad], np.zeros(bad.size), np.ones(bad.size),
                            pos_c[bad], BISECTIONS)
    return root


class _Grid:
    """The step grid as Python scalars, with the quadratic coefficients of the tables."""

    def __init__(self, grid):
        stage = np.asarray(grid.stage, dtype=np.float64)
        self.steps = stage.shape[1]
        self.dphi = [float(d) for d in grid.dphi]
        self.phase0 = [float(p) for p in grid.phase0]
        self.zone = [int(z) for z in grid.zone]
        y0, ym, y1 = stage[..., 0], stage[..., 1], stage[..., 2]
        self.node = stage.tolist()  # node[q][j][i]
        self.qa = (4.0 * (ym - y0) - (y1 - y0)).tolist()  # quadratic: y0 + θ qa + θ² qb
        self.qb = (2.0 * (y1 - y0) - 4.0 * (ym - y0)).tolist()
        self.same_sides = all(np.array_equal(stage[p], stage[q]) for p, q in
                              ((Q_K_DRIVE, Q_K_BACK), (Q_H_DRIVE, Q_H_BACK),
                               (Q_XI_DRIVE, Q_XI_BACK)))

    def quadratic(self, q, j, theta):
        a, b = self.qa[q][j], self.qb[q][j]
        y0 = self.node[q][j][0]
        if a == 0.0 and b == 0.0:  # y0 + θ·0 + θ²·0 is y0 exactly
            return y0
        return y0 + theta * a + theta * theta * b

    def d_rate(self, j, theta, step_dt):
        """half_backlash_rate: dD/dt at fraction theta of step j."""
        return (self.qa[Q_D][j] + 2.0 * theta * self.qb[Q_D][j]) / step_dt

    def node_mesh(self, j, i, back):
        """mesh_node: (cos, k, D, h, ξ) at stage node i; ``back`` marks the back branch."""
        nd = self.node
        drive = (nd[Q_COS][j][i], nd[Q_K_DRIVE][j][i], nd[Q_D][j][i], nd[Q_H_DRIVE][j][i],
                 nd[Q_XI_DRIVE][j][i])
        if self.same_sides:
            return drive
        rear = (drive[0], nd[Q_K_BACK][j][i], drive[2], nd[Q_H_BACK][j][i],
                nd[Q_XI_BACK][j][i])
        return tuple(q if q == r else np.where(back, r, q) for q, r in zip(drive, rear))

    def mesh_at(self, j, theta, back):
        """mesh_at: (cos, k, D, h, ξ) at fraction theta (array) of step j."""
        c = np.cos(TWO_PI * (self.phase0[j] + theta * self.dphi[j]))
        d = self.quadratic(Q_D, j, theta)
        drive = [self.quadratic(q, j, theta) for q in (Q_K_DRIVE, Q_H_DRIVE, Q_XI_DRIVE)]
        if not self.same_sides:
            rear = [self.quadratic(q, j, theta) for q in (Q_K_BACK, Q_H_BACK, Q_XI_BACK)]
            drive = [np.where(back, r, q) for q, r in zip(drive, rear)]
        return (c, drive[0], d, drive[1], drive[2])

    def gap(self, j, theta, sx, sd, xa, va, xb, vb, h, ta):
        """gap of the kernel on the sub-step [ta, 1] (level 0)."""
        g = sx * hermite(theta, xa, va, xb, vb, h) - 0.0
        return g - sd * self.quadratic(Q_D, j, ta + theta * (1.0 - ta))


# ------------------------------------------------------------------ the engine


class _Engine:
    def __init__(self, points, grid, consts, transient, record, n_max, lyapunov):
        self.g = _Grid(grid)
        self.fd = float(consts["free_damping"])
        ds, dd = float(consts["line_single"]), float(consts["line_double"])
        self.lines = np.array([ds, -ds, dd, -dd])
        self.line_tol = 1e-12 * (1.0 + np.abs(self.lines))
        self.limit = float(consts["divergence_limit"])
        self.transient, self.record, self.n_max = transient, record, n_max
        self.lyapunov = bool(lyapunov)

        points = np.asarray(points, dtype=np.float64)
        n = points.shape[0]
        omega = points[:, 0].copy()
        self.out_strobe = np.full((n, record, 2), np.nan)
        self.out_counts = np.zeros((n, N_COUNTERS), dtype=np.int32)
        self.out_counts_at = np.zeros((n, n_max, N_COUNTERS), dtype=np.int32)
        self.out_monodromy = np.full((n, n_max, 2, 2), np.nan)
        self.out_status = np.zeros(n, dtype=np.int32)
        self.out_tle = np.full(n, np.nan)

        # working arrays over the live points
        self.gidx = np.arange(n)
        self.load = points[:, 1].copy()
        self.amp = points[:, 2] * omega * omega
        self.period = TWO_PI / omega
        self.x = points[:, 3].copy()
        self.v = points[:, 4].copy()
        d00 = self.g.node[Q_D][0][0]
        self.br = np.where(self.x >= d00, 1.0, np.where(self.x <= -d00, -1.0, 0.0))
        self.state = STATE_OF[self.g.zone[0]][(self.br + 1).astype(np.intp)]
        self.up = self.x[:, None] >= self.lines[None, :]  # side bits: x on or above line
        self.counts = np.zeros((n, N_COUNTERS), dtype=np.int32)
        self.flags = np.zeros(n, dtype=np.int32)
        one, zero = np.ones(n), np.zeros(n)
        self.phi = [one.copy(), zero.copy(), zero.copy(), one.copy()]  # p00 p01 p10 p11
        self.u = [one.copy(), zero.copy()]
        self.log_growth = zero.copy()
        self._per_point = ("gidx", "load", "amp", "period", "x", "v", "br", "state", "up",
                           "counts", "flags", "log_growth")
        self._refresh()

    def _refresh(self):
        self.zeros = np.zeros(self.x.size)
        self.step_dt = {d: d * self.period for d in set(self.g.dphi)}

    def _drop(self, dead):
        """Points that diverged: final records, then off the working arrays."""
        gi = self.gidx[dead]
        self.out_counts[gi] = self.counts[dead]
        self.out_status[gi] = self.flags[dead] | STATUS_DIVERGED
        keep = ~dead
        for name in self._per_point:
            setattr(self, name, getattr(self, name)[keep])
        self.phi = [p[keep] for p in self.phi]
        self.u = [c[keep] for c in self.u]
        self._refresh()

    # ---- the model

    def acceleration(self, x, v, m, br, cm, load, amp):
        c, k, d, h, xi = m
        f = cm * (h * (k * (x - br * d) + xi * v))  # mesh_force; x − (−1)·D is x + D exactly
        return load + amp * c - self.fd * v - f

    def rk4(self, x, v, m0, mh, m1, h, br, cm, load, amp):
        acc = self.acceleration
        hh = 0.5 * h
        k1x = v
        k1v = acc(x, v, m0, br, cm, load, amp)
        k2x = v + hh * k1v
        k2v = acc(x + hh * k1x, k2x, mh, br, cm, load, amp)
        k3x = v + hh * k2v
        k3v = acc(x + hh * k2x, k3x, mh, br, cm, load, amp)
        k4x = v + h * k3v
        k4v = acc(x + h * k3x, k4x, m1, br, cm, load, amp)
        h6 = h / 6.0
        return (x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
                v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v), k1v)

    def jacobian(self, m, cm):
        """(−stiffness, −damping) of tangent_jacobian."""
        return -(cm * (m[3] * m[1])), -(self.fd + cm * (m[3] * m[4]))

    @staticmethod
    def rk4_tangent(phi, j0, jh, j1, h):
        p00, p01, p10, p11 = phi
        hh = 0.5 * h

        def apply(jac, y00, y01, y10, y11):  # [[0, 1], [−s, −d]] @ Y
            ns, nd = jac
            return y10, y11, ns * y00 + nd * y10, ns * y01 + nd * y11

        a = apply(j0, p00, p01, p10, p11)
        b = apply(jh, p00 + hh * a[0], p01 + hh * a[1], p10 + hh * a[2], p11 + hh * a[3])
        c = apply(jh, p00 + hh * b[0], p01 + hh * b[1], p10 + hh * b[2], p11 + hh * b[3])
        d = apply(j1, p00 + h * c[0], p01 + h * c[1], p10 + h * c[2], p11 + h * c[3])
        h6 = h / 6.0
        return [p + h6 * (ka + 2.0 * kb + 2.0 * kc + kd)
                for p, ka, kb, kc, kd in zip(phi, a, b, c, d)]

    # ---- event location

    def first_exit(self, j, sx, sd, xa, va, xb, vb, h, ta):
        """θ of the first exit from the branch side (gap ≥ 0) on [ta, 1], −1 for none."""
        g = self.g
        q = g.quadratic
        g_a = np.maximum(sx * xa - sd * q(Q_D, j, ta), 0.0)  # hermite(0) is xa exactly
        g_b = sx * xb - sd * q(Q_D, j, ta + (1.0 - ta))  # hermite(1) is xb exactly
        dx = xa - xb
        a = sx * (6.0 * dx + 3.0 * h * (va + vb))
        b = sx * (-6.0 * dx - 4.0 * h * va - 2.0 * h * vb)
        c = sx * h * va
        alpha, beta = g.qa[Q_D][j], g.qb[Q_D][j]
        if alpha != 0.0 or beta != 0.0:
            w = 1.0 - ta
            b = b - sd * 2.0 * beta * w * w
            c = c - sd * w * (alpha + 2.0 * beta * ta)
        lo = np.zeros(sx.size)
        hi = np.ones(sx.size)
        g_lo, g_hi = g_a, g_b.copy()
        found = g_b < 0.0
        e = np.nonzero(c * (a + b + c) < 0.0)[0]  # the slope changes sign: one extremum
        if e.size:
            te = unit_quadratic_root(a[e], b[e], c[e])
            g_e = g.gap(j, te, sx[e], sd[e], xa[e], va[e], xb[e], vb[e], h[e], ta[e])
            neg = g_e < 0.0
            en = e[neg]
            hi[en], g_hi[en], found[en] = te[neg], g_e[neg], True
            keep = ~neg & (g_b[e] < 0.0)
            ek = e[keep]
            lo[ek], g_lo[ek] = te[keep], g_e[keep]
        theta = np.full(sx.size, -1.0)
        f = np.nonzero(found)[0]
        if f.size:
            theta[f] = self.locate_root(j, lo[f], hi[f], g_lo[f], g_hi[f], sx[f], sd[f],
                                        xa[f], va[f], xb[f], vb[f], h[f], ta[f])
        return theta

    def locate_root(self, j, lo, hi, g_lo, g_hi, sx, sd, xa, va, xb, vb, h, ta):
        """Illinois regula falsi on the gap, per point, with the kernel's stopping rules."""
        root = np.where(g_hi == 0.0, hi, lo)
        live = np.nonzero((g_lo != 0.0) & (g_hi != 0.0))[0]
        a, b, ga, gb = lo[live], hi[live], g_lo[live], g_hi[live]
        side = np.zeros(live.size, dtype=np.int8)
        args = [sx[live], sd[live], xa[live], va[live], xb[live], vb[live], h[live], ta[live]]
        for _ in range(ROOT_ITERATIONS):
            if not live.size:
                break
            r = (a * gb - b * ga) / (gb - ga)
            r = np.where((r > a) & (r < b), r, 0.5 * (a + b))
            g = self.g.gap(j, r, *args)
            root[live] = r
            upper = (g > 0.0) == (gb > 0.0)
            ga = np.where(upper, np.where(side == -1, 0.5 * ga, ga), g)
            gb = np.where(upper, g, np.where(side == 1, 0.5 * gb, gb))
            a = np.where(upper, a, r)
            b = np.where(upper, r, b)
            side = np.where(upper, -1, 1).astype(np.int8)
            going = (g != 0.0) & ~((b - a) * args[6] < 1e-13)
            if not going.all():
                live, a, b, ga, gb, side = (q[going] for q in (live, a, b, ga, gb, side))
                args = [q[going] for q in args]
        return root

    # ---- one grid step

    def count_entries(self, where, new_state, zone, recording):
        """count_state_entry for the working points ``where`` entering ``new_state``."""
        if not recording or not where.size:
            return
        col = ENTRY_COLUMN[zone][new_state]
        ok = col >= 0
        self.counts[where[ok], col[ok]] += 1

    def grid_step(self, j, recording):
        idx = None  # first pass: every live point, from the start of the step
        ta = self.zeros
        n_events = 0
        while True:
            idx, ta, n_events = self.sub_step(j, idx, ta, n_events, recording)
            if not idx.size:
                return

    def sub_step(self, j, idx, ta, n_events, recording):
        """One pass of the kernel's event loop over the points ``idx`` (None: all)."""
        g = self.g
        zj = g.zone[j]
        first = idx is None
        take = (lambda q: q) if first else (lambda q: q[idx])
        x, v, br = take(self.x), take(self.v), take(self.br)
        load, amp = take(self.load), take(self.amp)
        step_dt = take(self.step_dt[g.dphi[j]])
        n = x.size
        back = br < 0.0
        cm = np.abs(br)
        m1 = g.node_mesh(j, 2, back)
        if first:
            m0 = g.node_mesh(j, 0, back)
            mh = g.node_mesh(j, 1, back)
            h = step_dt  # (1 − 0)·dt
        else:
            m0 = g.mesh_at(j, ta, back)
            mh = g.mesh_at(j, 0.5 * (ta + 1.0), back)
            at_start = ta <= 0.0
            if at_start.any():
                m0 = _mix(at_start, g.node_mesh(j, 0, back), m0)
                mh = _mix(at_start, g.node_mesh(j, 1, back), mh)
            h = (1.0 - ta) * step_dt
        xb, vb, _ = self.rk4(x, v, m0, mh, m1, h, br, cm, load, amp)

        # ---- contact surfaces: contact branches one (sx = branch, sd = 1), free two
        theta = np.full(n, -1.0)
        sx = np.zeros(n)
        sd = np.zeros(n)
        if first:
            det = np.arange(n)
        else:
            over = n_events >= MAX_EVENTS_PER_STEP
            det = np.nonzero(~over)[0]
            limited = np.nonzero(over & ((br != 0.0) | (g.node[Q_D][j][0] > 0.0)))[0]
            if limited.size:
                self.flags[idx[limited]] |= STATUS_EVENT_LIMIT
        if det.size:
            free_d = br[det] == 0.0
            fr = det[free_d]
            surf = np.concatenate([det, fr])
            cx = np.concatenate([np.where(free_d, -1.0, br[det]), np.ones(fr.size)])
            cd = np.concatenate([np.where(free_d, -1.0, 1.0), np.full(fr.size, -1.0)])
            t_s = self.first_exit(j, cx, cd, x[surf], v[surf], xb[surf], vb[surf], h[surf],
                                  ta[surf])
            k = det.size
            theta[det], sx[det], sd[det] = t_s[:k], cx[:k], cd[:k]
            t2 = t_s[k:]
            better = (t2 >= 0.0) & ((theta[fr] < 0.0) | (t2 < theta[fr]))
            fb = fr[better]
            theta[fb], sx[fb], sd[fb] = t2[better], 1.0, -1.0

        ev = np.nonzero(theta >= 0.0)[0]
        surface = None
        if ev.size:
            # ---- cut the step at the crossing, one Newton step on the RK4 solution
            xe, ve, bre, cme = x[ev], v[ev], br[ev], cm[ev]
            loade, ampe, dte, backe = load[ev], amp[ev], step_dt[ev], back[ev]
            sxe, sde = sx[ev], sd[ev]
            tae = ta[ev]
            m0e = _take(m0, ev)
            tb = tae + theta[ev] * (1.0 - tae)
            for newton in range(2):
                he = (tb - tae) * dte
                mhe = g.mesh_at(j, 0.5 * (tae + tb), backe)
                m1e = g.mesh_at(j, tb, backe)
                xbe, vbe, _ = self.rk4(xe, ve, m0e, mhe, m1e, he, bre, cme, loade, ampe)
                rate = sxe * vbe - sde * g.d_rate(j, tb, dte)
                if newton == 0:
                    gg = sxe * xbe - sde * m1e[2]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        moved = np.minimum(np.maximum(tb - gg / rate / dte, tae), 1.0)
                    tb = np.where(rate != 0.0, moved, tb)
            d1 = m1e[2] + np.zeros(ev.size)
            new_br = np.where(bre == 1.0, np.where(d1 > 0.0, 0.0, -1.0),
                              np.where(bre == -1.0, np.where(d1 > 0.0, 0.0, 1.0),
                                       np.where((sde < 0.0) & (sxe < 0.0), 1.0, -1.0)))
            surface = sxe * sde * d1  # x of the contact surface crossed
            direction_up = new_br > bre
            xb[ev], vb[ev] = xbe, vbe
            if first:
                h = h.copy()
            h[ev] = he

        # ---- sections on the sub-step
        up_old = take(self.up)
        up_new = xb[:, None] >= self.lines[None, :]
        if ev.size:
            on_line = np.abs(self.lines[None, :] - surface[:, None]) <= self.line_tol[None, :]
            up_new[ev] = np.where(on_line, direction_up[:, None], up_new[ev])
        if recording:
            extremum = v * vb < 0.0
            cand = np.nonzero(extremum | (up_new != up_old).any(axis=1))[0]
            if cand.size:
                old, new = up_old[cand], up_new[cand]
                mid = new.copy()
                ex = extremum[cand]
                ce = cand[ex]
                if ce.size:
                    xa_, va_, xb_, vb_, h_ = x[ce], v[ce], xb[ce], vb[ce], h[ce]
                    dx = xa_ - xb_
                    te = unit_quadratic_root(6.0 * dx + 3.0 * h_ * (va_ + vb_),
                                             -6.0 * dx - 4.0 * h_ * va_ - 2.0 * h_ * vb_,
                                             h_ * va_)
                    x_e = hermite(te, xa_, va_, xb_, vb_, h_)
                    mid[ex] = x_e[:, None] >= self.lines[None, :]
                # pieces [0, te] and [te, 1]: a side change ending below the line counts
                backwards = ((mid != old) & ~mid).astype(np.int32)
                backwards += (ex[:, None] & (new != mid) & ~new)
                rows = cand if first else idx[cand]
                self.counts[rows, :4] += backwards
        if first:
            self.up = up_new
        else:
            self.up[idx] = up_new

        # ---- tangent map with saltation
        if self.lyapunov:
            phi = [take(p) for p in self.phi]
            jac = [self.jacobian(mm, cm) for mm in (m0, mh, m1)]
            if ev.size:
                jh, j1 = [[np.broadcast_to(q, (n,)).copy() for q in jj] for jj in jac[1:]]
                for full, part in ((jh, self.jacobian(mhe, cme)), (j1, self.jacobian(m1e, cme))):
                    full[0][ev], full[1][ev] = part
                jac = [jac[0], jh, j1]
            phi = self.rk4_tangent(phi, *jac, h)
            if ev.size:
                s = np.nonzero(rate != 0.0)[0]
                if s.size:
                    a_minus = self.acceleration(xbe[s], vbe[s], _take(m1e, s), bre[s], cme[s],
                                                loade[s], ampe[s])
                    nb = new_br[s]
                    m_plus = g.mesh_at(j, tb[s], nb < 0.0)
                    a_plus = self.acceleration(xbe[s], vbe[s], m_plus, nb, np.abs(nb),
                                               loade[s], ampe[s])
                    jump = (a_plus - a_minus) * sxe[s] / rate[s]
                    es = ev[s]
                    phi[2][es] = jump * phi[0][es] + phi[2][es]
                    phi[3][es] = jump * phi[1][es] + phi[3][es]
            if first:
                self.phi = phi
            else:
                for full, new in zip(self.phi, phi):
                    full[idx] = new

        # ---- accept the sub-step
        if first:
            self.x, self.v = xb, vb
        else:
            self.x[idx], self.v[idx] = xb, vb
        if not ev.size:
            return ev, ev, 0
        rows = ev if first else idx[ev]
        self.br[rows] = new_br
        new_state = STATE_OF[zj][(new_br + 1.0).astype(np.intp)]
        changed = new_state != self.state[rows]
        self.count_entries(rows[changed], new_state[changed], zj, recording)
        self.state[rows] = new_state
        n_ev = (n_events if first else n_events[ev]) + 1
        more = tb < 1.0
        n_ev = np.broadcast_to(n_ev, tb.shape)
        return rows[more], tb[more], n_ev[more]

    # ---- the run

    def run(self):
        g = self.g
        total = self.transient + self.record
        for m in range(total):
            recording = m >= self.transient
            mr = m - self.transient
            if recording:
                for n in range(1, self.n_max + 1):  # counters at the start of window K·n
                    if mr == self.record - (self.record // n) * n:
                        self.out_counts_at[self.gidx, n - 1] = self.counts
            for j in range(g.steps):
                zj = g.zone[j]
                if j == 0 or zj != g.zone[j - 1]:
                    # zone switch: the branch follows from x and the new D; the state is
                    # re-derived here only (elsewhere it follows the branch at every event)
                    d0 = g.node[Q_D][j][0]
                    self.br = np.where(self.x >= d0, 1.0, np.where(self.x <= -d0, -1.0, 0.0))
                    new_state = STATE_OF[zj][(self.br + 1.0).astype(np.intp)]
                    changed = np.nonzero(new_state != self.state)[0]
                    self.count_entries(changed, new_state[changed], zj, recording)
                    self.state = new_state
                self.grid_step(j, recording)
                alive = (np.abs(self.x) < self.limit) & (np.abs(self.v) < self.limit)
                if not alive.all():
                    self._drop(~alive)
            if recording:
                self.out_strobe[self.gidx, mr, 0] = self.x
                self.out_strobe[self.gidx, mr, 1] = self.v
            if self.lyapunov:
                p00, p01, p10, p11 = self.phi
                u0, u1 = self.u
                u0, u1 = p00 * u0 + p01 * u1, p10 * u0 + p11 * u1
                norm = np.sqrt(u0 * u0 + u1 * u1)
                if recording:
                    # libm's log, as the kernel's ti.log (NumPy's SIMD log differs from it
                    # in the last bit for some arguments); once per period, cheap
                    self.log_growth += np.fromiter(map(math.log, norm.tolist()), np.float64,
                                                   norm.size)
                    slot = mr - (self.record - self.n_max)
                    if slot >= 0:
                        self.out_monodromy[self.gidx, slot] = np.stack(
                            [np.stack([p00, p01], 1), np.stack([p10, p11], 1)], 1)
                self.u = [u0 / norm, u1 / norm]
                one, zero = np.ones(self.x.size), np.zeros(self.x.size)
                self.phi = [one, zero, zero.copy(), one.copy()]
        self.out_counts[self.gidx] = self.counts
        self.out_status[self.gidx] = self.flags
        if self.lyapunov:
            self.out_tle[self.gidx] = self.log_growth / (self.record * self.period)
        return {"strobe": self.out_strobe, "counts": self.out_counts,
                "counts_at": self.out_counts_at, "tle": self.out_tle,
                "monodromy": self.out_monodromy, "status": self.out_status}


def run(points, grid, consts, transient, record, n_max, lyapunov):
    """The benchmark interface (benchmarks/workload.py)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _Engine(points, grid, consts, transient, record, n_max, lyapunov).run()
