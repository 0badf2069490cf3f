"""Independent reference integrator for the five-state spur-gear model (tests only).

Implements the model specification (MODEL.md) sections 1, 2, 3, 7, 8 with friction off (h = 1),
using only numpy and scipy; it deliberately shares no code with ``taichi_gear``.

Five-state model (dimensionless)::

    x'' + f(phi, x, v) = F + eps*omega**2*cos(omega*t)
    f = k*(x - D) + xi*v   (x >= D,  branch +1),   0 (|x| < D, branch 0),
        k*(x + D) + xi*v   (x <= -D, branch -1),   xi = 2*zeta*sqrt(k)

with D = Dd, k = k2 in the double-tooth zone 0 <= phi < eps_m - 1 and D = Ds,
k = k1 in the single-tooth zone (phi = frac(t/T), T = 2*pi/omega).

Traditional model (MODEL.md section 7)::

    x'' + 2*zeta*x' + k(phi)*g(x) = F + eps*omega**2*cos(omega*t),  g with constant b.

Method: time is split at every zone switch (t = mT and t = (m + eps_m - 1)T).
Inside a zone D and k are constant, and each branch has a smooth right-hand
side; solve_ivp integrates it with *terminal* events on the branch's own
boundary surfaces, oriented so that they only fire when the orbit leaves the
branch.  On a crossing the piece stops exactly there, x is snapped onto the
surface, the new branch is taken from the identity of the event (not from the
sign of v, which is unreliable at grazing), and integration restarts.  At a zone
switch the branch is re-evaluated from x and the new D.  The recording lines
x = +-Ds, +-Dd are non-terminal events, except where a line coincides with a
contact surface of the current zone: then its crossing is the terminal contact
event and is recorded from it (exactly once).
"""
import math

import numpy as np
from scipy.integrate import solve_ivp

LINES = {"p": ("Ds", 1.0), "q": ("Ds", -1.0), "r": ("Dd", 1.0), "s": ("Dd", -1.0)}


def k_tables(eps_m=1.594988, ratio=1.5):
    """Piecewise stiffness (k1 single zone, k2 double zone), k2/k1 = ratio, phase mean 1."""
    k1 = 1.0 / ((eps_m - 1.0) * ratio + (2.0 - eps_m))
    return k1, ratio * k1


def _branch_of(x, D):
    """Branch implied by the position alone (used at t = 0 and at zone switches)."""
    if x >= D:
        return 1
    if x <= -D:
        return -1
    return 0


def _surfaces(branch, D):
    """Boundary surfaces of a branch: (sign s of the surface x = s*D, event direction,
    branch entered when the event fires).  Directions only fire when leaving."""
    below, above = (0, 0) if D > 0 else (-1, 1)   # D = 0: no free band, jump +1 <-> -1
    if branch == 1:
        return [(1.0, -1, below)]
    if branch == -1:
        return [(-1.0, 1, above)]
    return [(1.0, 1, 1), (-1.0, -1, -1)]


def _make_event(value, direction=0, terminal=False):
    def ev(t, y):
        return y[0] - value
    ev.direction = direction
    ev.terminal = terminal
    return ev


def reference_orbit(omega, F, eps, *, x0, v0, n_periods, model="five-state", zeta=0.07,
                    eps_m=1.594988, Ds=0.89, Dd=0.79, ratio=1.5, b=None,
                    rtol=1e-12, atol=1e-13, method="DOP853"):
    """Integrate from t = 0 over n_periods mesh periods; see module docstring.

    Returns a dict with
      strobe               (n_periods+1, 2) array of (x, v) at t = m*T;
      crossings            {"p","q","r","s"} -> {"t", "v", "direction"} arrays, every
                           crossing of x = Ds, -Ds, Dd, -Dd (direction +1: x increasing);
      contact_events       list of (t, x, v, old_branch, new_branch) at contact-line crossings
                           (x is the located, un-snapped value);
      zone_switch_events   list of (t, x, v, old_branch, new_branch) where a zone switch
                           alone changes the branch (no line crossing);
      contact_time_integral  int_0^{nT} xi(phi) [in contact] dt (traditional: 2*zeta*nT).
    """
    if model not in ("five-state", "traditional"):
        raise ValueError(f"unknown model {model!r}")
    trad = model == "traditional"
    k1, k2 = k_tables(eps_m, ratio)
    if b is None:
        b = (eps_m - 1.0) * Dd + (2.0 - eps_m) * Ds
    # zone name -> (D, k); zone order within one period: double, then single.
    zones = {"double": (b if trad else Dd, k2), "single": (b if trad else Ds, k1)}
    if min(z[0] for z in zones.values()) < 0:
        raise ValueError("half-backlash must be >= 0")
    line_val = {n: sgn * (Ds if which == "Ds" else Dd) for n, (which, sgn) in LINES.items()}
    T = 2.0 * math.pi / omega
    a = eps_m - 1.0
    amp = eps * omega ** 2

    cross = {n: [] for n in LINES}          # n -> list of (t, v, direction)
    contact_events, zone_events = [], []
    strobe = [(float(x0), float(v0))]
    y = np.array([x0, v0], dtype=float)
    branch = None
    integral = 0.0

    for m in range(n_periods):
        t_lo, t_mid, t_hi = m * T, (m + a) * T, (m + 1) * T
        for zone, (ta, tb) in (("double", (t_lo, t_mid)), ("single", (t_mid, t_hi))):
            if tb <= ta:
                continue
            D, k = zones[zone]
            xi = 2.0 * zeta * math.sqrt(k)
            c_free, c_cont = (2.0 * zeta, 0.0) if trad else (0.0, xi)
            new = _branch_of(y[0], D)
            if branch is not None and new != branch:
                zone_events.append((ta, y[0], y[1], branch, new))
            branch = new
            # lines recorded by non-terminal events (the others are contact surfaces here)
            rec = [n for n in LINES if line_val[n] != D and line_val[n] != -D]
            rec_events = [_make_event(line_val[n]) for n in rec]
            t, n_zero = ta, 0
            while t < tb:
                surf = _surfaces(branch, D)
                term_events = [_make_event(s * D, d, True) for s, d, _ in surf]

                def rhs(tt, yy, br=branch, D=D, k=k, c_free=c_free, c_cont=c_cont):
                    acc = F + amp * math.cos(omega * tt) - c_free * yy[1]
                    if br:
                        acc -= k * (yy[0] - br * D) + c_cont * yy[1]
                    return [yy[1], acc]

                sol = solve_ivp(rhs, (t, tb), y, method=method, rtol=rtol, atol=atol,
                                events=term_events + rec_events)
                if sol.status < 0:
                    raise RuntimeError(f"solve_ivp failed at t={t}: {sol.message}")
                for n, te, ye in zip(rec, sol.t_events[len(surf):], sol.y_events[len(surf):]):
                    for tc, yc in zip(te, ye):
                        cross[n].append((tc, yc[1], float(np.sign(yc[1]))))
                hits = [(sol.t_events[i][0], i) for i in range(len(surf)) if len(sol.t_events[i])]
                if sol.status == 1 and hits:
                    t_ev, i = min(hits)
                    x_ev, v_ev = sol.y_events[i][0]
                    s, d, new = surf[i]
                    if branch:
                        integral += xi * (t_ev - t)
                    contact_events.append((t_ev, x_ev, v_ev, branch, new))
                    for n in LINES:
                        if line_val[n] == s * D:
                            cross[n].append((t_ev, v_ev, float(d)))
                    n_zero = n_zero + 1 if t_ev <= t else 0
                    if n_zero > 20:
                        raise RuntimeError(f"stuck at a contact surface at t={t}")
                    t, y, branch = t_ev, np.array([s * D, v_ev]), new
                else:
                    if branch:
                        integral += xi * (tb - t)
                    t, y = tb, sol.y[:, -1].copy()
        strobe.append((y[0], y[1]))

    out_cross = {}
    for n, lst in cross.items():
        arr = np.array(lst, dtype=float).reshape(-1, 3)
        arr = arr[np.argsort(arr[:, 0], kind="stable")]
        out_cross[n] = {"t": arr[:, 0], "v": arr[:, 1], "direction": arr[:, 2].astype(int)}
    if trad:
        integral = 2.0 * zeta * n_periods * T
    return {"strobe": np.array(strobe), "crossings": out_cross,
            "contact_events": contact_events, "zone_switch_events": zone_events,
            "contact_time_integral": integral}


def reference_monodromy(omega, F, eps, *, x0, v0, n_periods, h=1e-6, **kw):
    """Jacobian d strobe[-1] / d(x0, v0) of the n_periods-fold stroboscopic map,
    by central finite differences of reference_orbit (step h in each coordinate)."""
    J = np.empty((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        plus = reference_orbit(omega, F, eps, x0=x0 + e[0], v0=v0 + e[1],
                               n_periods=n_periods, **kw)["strobe"][-1]
        minus = reference_orbit(omega, F, eps, x0=x0 - e[0], v0=v0 - e[1],
                                n_periods=n_periods, **kw)["strobe"][-1]
        J[:, j] = (plus - minus) / (2.0 * h)
    return J
