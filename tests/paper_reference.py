"""Independent reference for the `paper` preset (tests only): the five-state model of
MODEL.md §2 with the preset's smooth, phase-dependent tables, where the contact surfaces
x = ±D(φ) move with the mesh phase.

It shares only the table samples with ``taichi_gear``: the splines through them are built
here with scipy, and each zone is integrated with DOP853 (rtol 1e-12) with terminal events
on the branch's own surfaces, g = x ∓ D(φ(t)), whose time dependence the event function
carries by itself. On an event x is put on the surface and the branch switched; at a zone
switch (where D jumps) the branch is taken again from x and the new D. The Floquet
multipliers are those of the n-period map differentiated by central differences, so no
saltation matrix is written here: the −sd·dD/dt term of the engine's is checked against
the flow itself.
"""

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from taichi_gear.mesh.cycle import paper_cycle

TABLES = ("k_drive", "k_back", "D", "h_drive", "h_back", "xi_drive", "xi_back")
#: Steps of the integrator, at most, per mesh period: a contact or a separation shorter
#: than about one of them could pass unseen between two event checks.
STEPS_PER_PERIOD = 200


def zone_splines():
    """(split, [(lo, hi, {name: spline of φ})] for the two zones) of the paper preset."""
    t = paper_cycle().tables
    split = t.eps_m - 1.0
    zones = []
    for zone, (lo, hi) in enumerate(((0.0, split), (split, 1.0))):
        knots = np.linspace(lo, hi, t.D.shape[1])
        zones.append((lo, hi, {n: CubicSpline(knots, getattr(t, n)[zone]) for n in TABLES}))
    return split, zones


def _branch_at(x, d):
    return 1 if x >= d else (-1 if x <= -d else 0)


def paper_period_map(omega, F, eps, z, n_periods, events=None):
    """Pⁿ(z) of the paper preset's five-state model, from t = 0 (mesh phase 0); each
    contact event's (φ, dD/dφ there, the branch entered: 1 drive, −1 back, 0 free) is
    appended to ``events`` if given."""
    _, zones = zone_splines()
    period = 2 * math.pi / omega
    y = np.array(z, float)
    for m in range(n_periods):
        for lo, hi, s in zones:
            t0, t1 = (m + lo) * period, (m + hi) * period
            branch = _branch_at(y[0], float(s["D"](lo)))
            while t0 < t1:
                y, t0, branch = _piece(omega, F, eps, s, m, period, branch, y, t0, t1)
                if events is not None and t0 < t1:
                    p = t0 / period - m
                    events.append((p, float(s["D"].derivative()(p)), branch))
    return y


def _piece(omega, F, eps, s, m, period, branch, y, t0, t1):
    """Integrate one branch from t0 until it is left or t1 is reached."""

    def phase(t):
        return t / period - m

    def rhs(t, yy):
        p = phase(t)
        if branch == 1:
            force = s["h_drive"](p) * (s["k_drive"](p) * (yy[0] - s["D"](p))
                                       + s["xi_drive"](p) * yy[1])
        elif branch == -1:
            force = s["h_back"](p) * (s["k_back"](p) * (yy[0] + s["D"](p))
                                      + s["xi_back"](p) * yy[1])
        else:
            force = 0.0
        return [yy[1], F + eps * omega**2 * math.cos(omega * t) - force]

    # the surfaces this branch can leave by, and the branch entered through each
    exits = {1: [(1.0, -1, 0)], -1: [(-1.0, 1, 0)], 0: [(1.0, 1, 1), (-1.0, -1, -1)]}[branch]
    events = []
    for sign, direction, _ in exits:
        def g(t, yy, sign=sign):
            return yy[0] - sign * float(s["D"](phase(t)))
        g.terminal, g.direction = True, direction
        events.append(g)
    sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-13,
                    events=events, max_step=period / STEPS_PER_PERIOD)
    if sol.status != 1:
        return sol.y[:, -1], t1, branch
    which = next(i for i, times in enumerate(sol.t_events) if len(times))
    t_event = float(sol.t_events[which][0])
    sign, _, entered = exits[which]
    y = sol.y_events[which][0].copy()
    y[0] = sign * float(s["D"](phase(t_event)))  # on the surface
    return y, t_event, entered


def paper_monodromy(omega, F, eps, z, n_periods, h=1e-6):
    """DPⁿ(z) by central differences of :func:`paper_period_map`."""
    columns = []
    for j in range(2):
        step = np.zeros(2)
        step[j] = h
        columns.append((paper_period_map(omega, F, eps, np.add(z, step), n_periods)
                        - paper_period_map(omega, F, eps, np.subtract(z, step), n_periods))
                       / (2 * h))
    return np.column_stack(columns)
