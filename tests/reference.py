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
branch, and with non-terminal events on v = 0 (every extremum of x) and on the
recording lines.  On a crossing the piece stops exactly there, x is snapped
onto the surface, the new branch is taken from the identity of the surface
(not from the sign of v, which is unreliable at grazing), and integration
restarts.  At a zone switch the branch is re-evaluated from x and the new D.

Brief excursions.  solve_ivp only sees an event whose function changes sign
between two of its own (long, rtol 1e-12) steps, so an excursion that is back
inside one step (a short contact in free flight, a short separation, a double
crossing of a recording line) is invisible to the line events; but v changes
sign in that step, so the extremum is caught.  Between consecutive extrema x is
monotone; hence
* contact: if x at an extremum lies beyond a surface of the branch (by more
  than GRAZE_DEPTH), the orbit crossed it since the previous extremum; that
  sub-interval is integrated again with dense output, the crossing is located
  with brentq, the rest of the piece is discarded and the crossing is handled
  like any contact event (so the first crossing of the piece always wins);
* recording lines (x = +-Ds, +-Dd where not a contact surface of the zone): a
  line is crossed once in a sub-interval iff x is on different sides of it at
  its ends (side: x >= line), with the solver's root if it found one and
  otherwise located on dense output as above; both crossings of a brief double
  crossing are so recorded, with direction and v.  A line that coincides with
  a contact surface of the current zone is recorded from the contact event.
Only unresolved: two extrema inside one solver step (v has a double zero there),
which needs an excursion shorter than a step of a smooth orbit at rtol 1e-12.
The contact and extremum events report, at the piece's start, the side they
start on, so that a start on a surface (snapped x, v = 0) cannot make scipy
return the start itself as a root and so hide an event of the first step (the
recording lines need no such care: their crossings follow from the sides).
Restarts take the last step size as their first step.
"""
import itertools
import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

LINES = {"p": ("Ds", 1.0), "q": ("Ds", -1.0), "r": ("Dd", 1.0), "s": ("Dd", -1.0)}
ZONE_INDEX = {"double": 0, "single": 1}

# An excursion beyond a contact surface found at the end of a piece (not by a solver event)
# is taken as a crossing only when deeper than this: below it the orbit grazes the surface
# and the effect of the missed contact (~ xi * depth) is far below the integration error.
GRAZE_DEPTH = 1e-12
_EPS = np.finfo(float).eps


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


def _make_event(value, direction=0, terminal=False, index=0, t0=None, start=None):
    """Event y[index] = value.  At the piece's start t0 it reports `start` instead, the
    sign the event function takes just after t0: a piece that starts on the surface
    (snapped x after a crossing, v = 0 at t = 0) would otherwise let scipy return t0
    itself as the root of the first step and so hide a true event later in that step."""
    def ev(t, y):
        if start is not None and t == t0:
            return start
        return y[index] - value
    ev.direction = direction
    ev.terminal = terminal
    return ev


def _root(f, a, b):
    """Root of f on [a, b] by brentq, assuming a sign change; if rounding hides the
    sign change (a root at an end point), the end point with the smaller |f|."""
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if (fa > 0.0) == (fb > 0.0):
        return a if abs(fa) <= abs(fb) else b
    return brentq(f, a, b, xtol=4 * _EPS, rtol=4 * _EPS)


def _locate(rhs, t0, y0, t1, c, method, rtol, atol):
    """Crossing of x = c on [t0, t1], where x is monotone and on different sides of c at
    the two ends: integrate the sub-interval again with dense output and find the root
    of x - c on it with brentq.  Returns (t, y) at the crossing (x un-snapped)."""
    if t1 <= t0:
        return t0, np.array(y0, dtype=float)
    dense = solve_ivp(rhs, (t0, t1), y0, method=method, rtol=rtol, atol=atol,
                      dense_output=True).sol
    tc = _root(lambda tt: dense(tt)[0] - c, t0, t1)
    return tc, dense(tc)


def _pieces(n_periods, T, a, phase0):
    """(zone, t_a, t_b, strobe at t_b) of each interval from t = phase0·T over n_periods
    mesh periods: the zones' intervals, cut at the strobe times (phase0 + m)·T."""
    if phase0 == 0:
        for m in range(n_periods):
            yield "double", m * T, (m + a) * T, False
            yield "single", (m + a) * T, (m + 1) * T, True
        return
    t0 = phase0 * T
    cuts = [t0 + m * T for m in range(n_periods + 1)]
    edges = sorted({*cuts, *(m * T for m in range(n_periods + 2)),
                    *((m + a) * T for m in range(n_periods + 2))})
    edges = [t for t in edges if cuts[0] <= t <= cuts[-1]]
    strobes = set(cuts[1:])
    for ta, tb in itertools.pairwise(edges):
        phase = (0.5 * (ta + tb) / T) % 1.0
        yield ("double" if phase < a else "single"), ta, tb, tb in strobes


def reference_orbit(omega, F, eps, *, x0, v0, n_periods, model="five-state", zeta=0.07,
                    eps_m=1.594988, Ds=0.89, Dd=0.79, ratio=1.5, b=None,
                    rtol=1e-12, atol=1e-13, method="DOP853", phase0=0.0,
                    backlash=None, free_damping=None):
    """Integrate from t = phase0·T over n_periods mesh periods; see module docstring.

    The traditional model is the five-state one with its two differences: ``backlash``
    "constant" (D = b in both zones, b by default the phase average of Dd and Ds) and
    ``free_damping`` "on" (damping 2ζ·x' at all times in place of the contact damping
    2ζ√k·x'); either can be asked for alone.

    Returns a dict with
      strobe               (n_periods+1, 2) array of (x, v) at t = (phase0 + m)*T
                           (with phase0 > 0 the intervals below are also cut at these
                           times, and zone_switches has an entry at each cut);
      crossings            {"p","q","r","s"} -> {"t", "v", "direction"} arrays, every
                           crossing of x = Ds, -Ds, Dd, -Dd (direction +1: x increasing);
      contact_events       list of (t, x, v, old_branch, new_branch) at contact-line crossings
                           (x is the located, un-snapped value);
      zone_switch_events   list of (t, x, v, old_branch, new_branch) where a zone switch
                           alone changes the branch (no line crossing);
      zone_switches        list of (t, zone) at the start of every zone interval, zone 0 =
                           double-tooth, 1 = single-tooth; t is bit-identical to the time the
                           integrator switches at (and to the t of zone_switch_events);
      branch_log           chronological list of (t, zone, branch): one entry at the start of
                           every zone interval (branch re-evaluated there) and one after every
                           contact-line crossing; the state of MODEL.md section 3 at any time
                           is the last entry at or before it (several entries may share a t);
      contact_time_integral  int_0^{nT} xi(phi) [in contact] dt (free damping on: 2*zeta*nT);
      extrema              (E, 2) array of (t, x) at every turning point of x (v = 0);
      n_pieces             number of solve_ivp pieces (diagnostics).
    """
    if model not in ("five-state", "traditional"):
        raise ValueError(f"unknown model {model!r}")
    trad = model == "traditional"
    constant = (backlash or ("constant" if trad else "time-varying")) == "constant"
    viscous = (free_damping or ("on" if trad else "off")) == "on"
    k1, k2 = k_tables(eps_m, ratio)
    if b is None:
        b = (eps_m - 1.0) * Dd + (2.0 - eps_m) * Ds
    # zone name -> (D, k); zone order within one period: double, then single.
    zones = {"double": (b if constant else Dd, k2), "single": (b if constant else Ds, k1)}
    if min(z[0] for z in zones.values()) < 0:
        raise ValueError("half-backlash must be >= 0")
    line_val = {n: sgn * (Ds if which == "Ds" else Dd) for n, (which, sgn) in LINES.items()}
    T = 2.0 * math.pi / omega
    a = eps_m - 1.0
    amp = eps * omega ** 2

    cross = {n: [] for n in LINES}          # n -> list of (t, v, direction)
    contact_events, zone_events, zone_switches, branch_log = [], [], [], []
    extrema = []                             # (t, x) where v = 0 (every turning point of x)
    strobe = [(float(x0), float(v0))]
    y = np.array([x0, v0], dtype=float)
    branch = None
    integral = 0.0
    n_pieces = 0
    h_hint = None                            # last solver step size, first step of a restart

    for zone, ta, tb, strobe_after in _pieces(n_periods, T, a, phase0):
        if tb <= ta:
            if strobe_after:
                strobe.append((y[0], y[1]))
            continue
        zi = ZONE_INDEX[zone]
        zone_switches.append((ta, zi))
        D, k = zones[zone]
        xi = 2.0 * zeta * math.sqrt(k)
        c_free, c_cont = (2.0 * zeta, 0.0) if viscous else (0.0, xi)
        new = _branch_of(y[0], D)
        if branch is not None and new != branch:
            zone_events.append((ta, y[0], y[1], branch, new))
        branch = new
        branch_log.append((ta, zi, branch))
        # lines recorded from the monotone pieces (the others are contact surfaces here)
        rec_names = [n for n in LINES if line_val[n] != D and line_val[n] != -D]
        rec = [line_val[n] for n in rec_names]
        t, n_zero = ta, 0
        while t < tb:
            surf = _surfaces(branch, D)

            def rhs(tt, yy, br=branch, D=D, k=k, c_free=c_free, c_cont=c_cont):
                acc = F + amp * math.cos(omega * tt) - c_free * yy[1]
                if br:
                    acc -= k * (yy[0] - br * D) + c_cont * yy[1]
                return [yy[1], acc]

            n_s = len(surf)
            # contact surfaces: the piece starts on the inside (-d) of each
            events = [_make_event(s * D, d, True, t0=t, start=-float(d)) for s, d, _ in surf]
            # extrema of x; sign of v just after t (from the acceleration if v = 0)
            s0 = np.sign(y[1]) if y[1] != 0.0 else np.sign(rhs(t, y)[1])
            events.append(_make_event(0.0, 0, False, index=1, t0=t,
                                      start=float(s0) if s0 else None))
            events += [_make_event(c) for c in rec]                  # recording lines
            first = None if h_hint is None else min(h_hint, tb - t)
            sol = solve_ivp(rhs, (t, tb), y, method=method, rtol=rtol, atol=atol,
                            events=events, first_step=first)
            n_pieces += 1
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp failed at t={t}: {sol.message}")
            if sol.t.size >= 3 and sol.t[-2] > sol.t[-3]:
                h_hint = sol.t[-2] - sol.t[-3]
            hits = [(sol.t_events[i][0], i) for i in range(n_s) if len(sol.t_events[i])]
            if sol.status == 1 and hits:
                t_end, hit = min(hits)
                y_end = sol.y_events[hit][0].copy()
            else:
                t_end, hit, y_end = tb, None, sol.y[:, -1].copy()
            # x is monotone between consecutive extrema: the piece's sub-intervals
            bounds = [(t, y)]
            bounds += [(te, ye) for te, ye in zip(sol.t_events[n_s], sol.y_events[n_s])
                       if t < te < t_end]
            # beyond a surface at an extremum (or at the end): a crossing the solver
            # stepped over, a brief excursion that was back within one step.  It may
            # precede a crossing the solver did see, later in the same piece.
            for i in range(1, len(bounds) + (hit is None)):
                xb = bounds[i][1][0] if i < len(bounds) else y_end[0]
                out = [j for j, (s_, d_, _) in enumerate(surf)
                       if d_ * (xb - s_ * D) > GRAZE_DEPTH]
                if out:
                    hit = out[0]
                    t0_, y0_ = bounds[i - 1]
                    t1_ = bounds[i][0] if i < len(bounds) else t_end
                    t_end, y_end = _locate(rhs, t0_, y0_, t1_, surf[hit][0] * D,
                                           method, rtol, atol)
                    del bounds[i:]
                    break
            bounds.append((t_end, y_end))
            extrema.extend((te, ye[0]) for te, ye in bounds[1:-1])
            # recording lines: one crossing per sub-interval whose ends lie on different
            # sides (side: x >= line); the solver's root if it has one, else located here
            for li, (n, c) in enumerate(zip(rec_names, rec)):
                roots = sol.t_events[n_s + 1 + li]
                for (ta_, ya_), (tb_, yb_) in itertools.pairwise(bounds):
                    above = yb_[0] >= c
                    if (ya_[0] >= c) == above:
                        continue
                    inside = [j for j, r in enumerate(roots) if ta_ <= r <= tb_]
                    if inside:
                        tc, vc = roots[inside[0]], sol.y_events[n_s + 1 + li][inside[0]][1]
                    else:
                        tc, yc = _locate(rhs, ta_, ya_, tb_, c, method, rtol, atol)
                        vc = yc[1]
                    cross[n].append((tc, vc, 1.0 if above else -1.0))
            if branch:
                integral += xi * (t_end - t)
            if hit is not None:
                s, d, new = surf[hit]
                contact_events.append((t_end, y_end[0], y_end[1], branch, new))
                branch_log.append((t_end, zi, new))
                for n in LINES:
                    if line_val[n] == s * D:
                        cross[n].append((t_end, y_end[1], float(d)))
                n_zero = n_zero + 1 if t_end <= t else 0
                if n_zero > 20:
                    raise RuntimeError(f"stuck at a contact surface at t={t}")
                t, y, branch = t_end, np.array([s * D, y_end[1]]), new
            else:
                t, y = tb, y_end
        if strobe_after:
            strobe.append((y[0], y[1]))

    out_cross = {}
    for n, lst in cross.items():
        arr = np.array(lst, dtype=float).reshape(-1, 3)
        arr = arr[np.argsort(arr[:, 0], kind="stable")]
        out_cross[n] = {"t": arr[:, 0], "v": arr[:, 1], "direction": arr[:, 2].astype(int)}
    if viscous:
        integral = 2.0 * zeta * n_periods * T
    return {"strobe": np.array(strobe), "crossings": out_cross,
            "contact_events": contact_events, "zone_switch_events": zone_events,
            "zone_switches": zone_switches, "branch_log": branch_log,
            "contact_time_integral": integral,
            "extrema": np.array(extrema, dtype=float).reshape(-1, 2),
            "n_pieces": n_pieces}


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


def reference_periodic_orbit(omega, F, eps, *, x0, v0, n, tol=1e-11, h=1e-6,
                             max_iterations=20, **kw):
    """Newton shooting on the reference's n-fold period map, its Jacobian by central
    differences (reference_monodromy): returns (z, multipliers sorted by modulus, the
    residual |P^n(z) - z|).  Stops when the residual is below tol or the step below
    tol / 10 (the reference map is exact only to about its rtol)."""
    z = np.array([x0, v0], dtype=float)
    for _ in range(max_iterations):
        image = reference_orbit(omega, F, eps, x0=z[0], v0=z[1], n_periods=n,
                                **kw)["strobe"][-1]
        r = image - z
        jac = reference_monodromy(omega, F, eps, x0=z[0], v0=z[1], n_periods=n, h=h, **kw)
        if np.linalg.norm(r) < tol:
            break
        step = np.linalg.solve(jac - np.eye(2), -r)
        z = z + step
        if np.linalg.norm(step) < tol / 10:
            break
    else:
        raise RuntimeError(f"reference shooting did not converge at omega={omega}")
    mu = np.linalg.eigvals(jac).astype(complex)
    return z, mu[np.argsort(-np.abs(mu))], float(np.linalg.norm(r))


def reference_grazing(omega, F, eps, *, z, n, line, **kw):
    """The grazing test function x_e - line of the orbit through z (MODEL.md section 10):
    the turning point of x over one pass nearest the line, signed."""
    extrema = reference_orbit(omega, F, eps, x0=z[0], v0=z[1], n_periods=n, **kw)["extrema"]
    g = extrema[:, 1] - line
    return float(g[np.argmin(np.abs(g))])


def _shoot_at(param, value, fixed, z, n, **kw):
    point = {**fixed, param: value}
    return reference_periodic_orbit(point["omega"], point["F"], point["eps"], x0=z[0],
                                    v0=z[1], n=n, **kw)


def reference_period_doubling(param, lo, hi, fixed, *, z, n, xtol=1e-10, **kw):
    """The parameter value in (lo, hi) where the reference's period-n orbit through z has
    a multiplier -1: the root of det(M + I) by brentq, each evaluation a reference Newton
    shooting warm-started from the last orbit.  Returns (value, multipliers there)."""
    state = {"z": np.array(z, dtype=float)}

    def det_plus(value):
        zz, mu, _ = _shoot_at(param, value, fixed, state["z"], n, **kw)
        state["z"], state["mu"] = zz, mu
        return float(((1.0 + mu[0]) * (1.0 + mu[1])).real)

    root = brentq(det_plus, lo, hi, xtol=xtol)
    det_plus(root)
    return root, state["mu"]


def reference_grazing_point(param, lo, hi, fixed, *, z, n, line, xtol=1e-10, **kw):
    """The parameter value in (lo, hi) where the turning point of x of the reference's
    period-n orbit nearest ``line`` reaches it (the root of reference_grazing by brentq).
    Returns (value, multipliers there)."""
    state = {"z": np.array(z, dtype=float)}

    def g(value):
        zz, mu, _ = _shoot_at(param, value, fixed, state["z"], n, **kw)
        state["z"], state["mu"] = zz, mu
        point = {**fixed, param: value}
        return reference_grazing(point["omega"], point["F"], point["eps"], z=zz, n=n,
                                 line=line)

    root = brentq(g, lo, hi, xtol=xtol)
    g(root)
    return root, state["mu"]


def reference_fold(param, fixed, *, z, value, n, x_lo, x_hi, maximum=True, h=1e-6, **kw):
    """The fold (turning point) of the reference's branch of period-n orbits through
    (z, value): with x at t = 0 as the branch's parameter, Newton on (v, lambda) for
    P^n(x, v; lambda) = (x, v) (Jacobian by central differences), and the extremum of
    lambda(x) over [x_lo, x_hi] by Brent's method (scipy.optimize.minimize_scalar; lambda
    is quadratic in x there, so its extreme value is found to far below the x tolerance).
    ``maximum``: the branch turns back at a largest lambda (else at a smallest).
    Returns (lambda at the fold, x there, the multipliers there)."""
    from scipy.optimize import minimize_scalar

    state = {"v": float(z[1]), "lam": float(value)}

    def image(x, v, lam):
        point = {**fixed, param: lam}
        return reference_orbit(point["omega"], point["F"], point["eps"], x0=x, v0=v,
                               n_periods=n, **kw)["strobe"][-1]

    def lam_of(x):
        v, lam = state["v"], state["lam"]
        for _ in range(30):
            r = image(x, v, lam) - np.array([x, v])
            if np.linalg.norm(r) < 1e-11:
                break
            jv = (image(x, v + h, lam) - image(x, v - h, lam)) / (2 * h)
            jl = (image(x, v, lam + h) - image(x, v, lam - h)) / (2 * h)
            jac = np.column_stack([jv - np.array([0.0, 1.0]), jl])
            dv, dl = np.linalg.solve(jac, -r)
            v, lam = v + dv, lam + dl
        else:
            raise RuntimeError(f"reference fold: no orbit at x = {x}")
        state["v"], state["lam"] = v, lam
        return lam

    sign = 1.0 if maximum else -1.0
    best = minimize_scalar(lambda x: -sign * lam_of(x), bounds=(x_lo, x_hi),
                           method="bounded", options={"xatol": 1e-7})
    lam = lam_of(best.x)
    point = {**fixed, param: lam}
    _, mu, _ = reference_periodic_orbit(point["omega"], point["F"], point["eps"], x0=best.x,
                                        v0=state["v"], n=n, **kw)
    return lam, best.x, mu
