"""Closed-form pieces of the piecewise-linear model (MODEL.md §11), for one lane.

Inside one zone (k, ξ, D constant) and one branch the equation of motion is linear with a
harmonic force: x = x_p + u, x_p = x_s + R cos ωt + S sin ωt (in contact; apart, the load's
response from rest), u the damped (or free) homogeneous motion. A ``PIECE`` holds what a
piece needs from its start; ``piece_state`` gives x, its derivatives up to the fourth and
the tangent map at any time of the step, ``find_root`` a root of x − c, v or x'' to
rounding, and ``derivative_bounds`` the bounds |x⁽ⁿ⁾| ≤ M_n over the piece that the
enclosure tests of engine.exact and engine.located rest on (docs/NUMERICS.md, "The exact
integrator"). The functions work on numbers or lane vectors alike where they can.
"""

import math

import taichi as ti

from taichi_gear.conventions import BRANCH_BACK, BRANCH_DRIVE, BRANCH_FREE

from .lanes import f64, i32

#: Terms of the series of φ1, φ2 used where |z| < 1/2 (truncation below 1e-18 relative).
PHI_TERMS = 14
INVERSE_FACTORIALS = [1.0 / math.factorial(n) for n in range(PHI_TERMS + 3)]
#: The Hermite interpolation error bound: |x − H| ≤ max|x⁗| h⁴/384 on a step of length h.
HERMITE_ERROR = 1.0 / 384.0
ONE_THIRD = 1.0 / 3.0
#: Relative margin for the rounding of the closed form's evaluation in every enclosure
#: test (it only sends more steps to the located search).
ROUNDING_MARGIN = 1e-12
#: Newton iterations of a root, and its stopping width relative to the grid step.
ROOT_ITERATIONS = 60
ROOT_TOL = 4e-16
#: Newton steps on the quintic Hermite interpolant of a root's first guess, at most, and
#: the step in the bracket's fraction below which it has converged (the closed form's
#: Newton then starts within rounding of the interpolant's root).
HERMITE_ITERATIONS = 5
HERMITE_CONVERGED = 1e-12
#: The longest last Newton step taken by Taylor rather than by the closed form
#: (advanced_state), relative to the grid step.
SHORT_STEP = 1e-6



# ---------------------------------------------------------------- closed-form pieces


@ti.func
def phi_functions(z):
    """φ1(z) = (e^z − 1)/z and φ2(z) = (e^z − 1 − z)/z² (φ1(0) = 1, φ2(0) = 1/2): the free
    branch's motion under damping c0, z = −c0 τ. Their series where |z| < 1/2, so that
    c0 = 0 and small c0 τ lose no digits, else the exponential."""
    s1 = z * 0.0 + INVERSE_FACTORIALS[PHI_TERMS + 1]
    s2 = z * 0.0 + INVERSE_FACTORIALS[PHI_TERMS + 2]
    for n in ti.static(range(PHI_TERMS - 1, -1, -1)):
        s1 = s1 * z + INVERSE_FACTORIALS[n + 1]
        s2 = s2 * z + INVERSE_FACTORIALS[n + 2]
    small = ti.abs(z) < 0.5
    zs = ti.select(small, 1.0, z)
    e = ti.exp(zs)
    return ti.select(small, s1, (e - 1.0) / zs), ti.select(small, s2, (e - 1.0 - zs) / (zs * zs))


@ti.func
def trig_amplitudes(kap, damp, w, forcing):
    """R, S of the particular solution R cos ωt + S sin ωt of x'' + c x' + κ x = A cos ωt
    (MODEL.md §11: contact, and with κ = 0 the free branch)."""
    detune = kap - w * w
    den = detune * detune + damp * damp * w * w
    return forcing * detune / den, forcing * damp * w / den


@ti.func
def contact_propagator(kap, sig, beta, d):
    """The fundamental matrix of u'' + 2σ u' + κ u = 0 over time d (β = √(κ − σ²))."""
    e = ti.exp(-sig * d)
    cb = ti.cos(beta * d)
    sb = ti.sin(beta * d)
    r = sig / beta
    return e * (cb + r * sb), e * sb / beta, -e * kap * sb / beta, e * (cb - r * sb)


@ti.func
def free_propagator(c0, d):
    """The free branch over time d under damping c0: the second column (f01, f11) of its
    fundamental matrix [[1, f01], [0, f11]], and its response (g1, g2) to a unit load from
    rest."""
    z = -c0 * d
    p1, p2 = phi_functions(z)
    return d * p1, 1.0 + z * p1, d * d * p2, d * p1


@ti.func
def derivative_bounds(contact, kap, rk, c0, cm, rm, F, w):
    """Bounds M2 … M5 of |x⁽ⁿ⁾| over a piece (MODEL.md §11): the homogeneous part decays
    (|u⁽ⁿ⁾| ≤ |C| κ^(n/2) in contact, |u'(0)| c0^(n−1) apart), the load's response apart is
    at most |F| c0^(n−2), the forcing's √(R² + S²) ωⁿ. ``cm``: |C| in contact, |u'(0)| apart;
    ``rk``: √κ."""
    w2 = w * w
    c2 = c0 * c0
    fa = ti.abs(F)
    m2 = ti.select(contact, cm * kap, cm * c0 + fa) + rm * w2
    m3 = ti.select(contact, cm * kap * rk, cm * c2 + fa * c0) + rm * w2 * w
    m4 = ti.select(contact, cm * kap * kap, cm * c2 * c0 + fa * c2) + rm * w2 * w2
    m5 = ti.select(contact, cm * kap * kap * rk, cm * c2 * c2 + fa * c2 * c0) + rm * w2 * w2 * w
    return m2, m3, m4, m5


@ti.func
def hull(y0, d0, y1, d1, d):
    """Bounds of the cubic Hermite interpolant of y over a step of length d, from its
    Bernstein control points y0, y0 + d y0'/3, y1 − d y1'/3, y1."""
    p1 = y0 + d * d0 * ONE_THIRD
    p2 = y1 - d * d1 * ONE_THIRD
    return ti.min(ti.min(y0, p1), ti.min(p2, y1)), ti.max(ti.max(y0, p1), ti.max(p2, y1))


@ti.func
def surfaces_clear(lo, hi, branch, half_backlash):
    """Whether x kept inside [lo, hi] stays strictly on the branch's side of each of its
    contact surfaces: x ≥ D (drive), x ≤ −D (back), −D < x < D (apart)."""
    return ti.select(branch == BRANCH_DRIVE, lo > half_backlash,
                     ti.select(branch == BRANCH_BACK, hi < -half_backlash,
                               (lo > -half_backlash) & (hi < half_backlash)))


@ti.func
def keeps_sign(f0, f1, bound, d):
    """Whether f keeps its sign over an interval of length d, given its end values and
    |f'| ≤ bound: f ≥ (f0 + f1 − bound·d)/2 > 0 there (or the same below zero)."""
    return (f0 * f1 > 0.0) & ((ti.abs(f0) + ti.abs(f1)) * (1.0 - ROUNDING_MARGIN) > bound * d)


@ti.func
def model_acceleration(x, v, ct, branch, kap, damp, half_backlash, F, forcing):
    """x'' of MODEL.md eq. 20–30 on a piece (κ = 0 apart): F + A cos ωt − c v − κ (x − bD)."""
    return F + forcing * ct - damp * v - kap * (x - branch * half_backlash)


@ti.func
def higher_derivatives(v, a, ct, st, kap, damp, w, forcing):
    """x‴ and x⁗ on a piece (numbers or lane vectors), from x′, x″ and the forcing's cos ωt,
    sin ωt, by differentiating x″ = F + A cos ωt − c x′ − κ (x − bD)."""
    jerk = -forcing * w * st - damp * a - kap * v
    snap = -forcing * w * w * ct - damp * jerk - kap * a
    return jerk, snap


PIECE = ti.types.struct(branch=i32, kap=f64, damp=f64, sig=f64, beta=f64, xs=f64, R=f64,
                        S=f64, u0=f64, u1=f64, tp=f64, m2=f64, m3=f64, m4=f64, m5=f64,
                        scale=f64)
#: One lane's constants in a grid step: load, forcing amplitude εω², ω, the forcing's
#: phase angle at the step's start, free damping, the zone's contact damping, stiffness
#: and half-backlash.
LANE = ti.types.struct(F=f64, A=f64, w=f64, th0=f64, c0=f64, xi=f64, kz=f64, D=f64)
#: A piece evaluated at a time of the step: x and its derivatives up to the fourth, the
#: forcing's cos ωt and sin ωt there, and the piece's tangent map from its start.
STATE = ti.types.struct(x=f64, v=f64, a=f64, j=f64, s4=f64, ct=f64, st=f64, t00=f64,
                        t01=f64, t10=f64, t11=f64)


@ti.func
def new_piece(q: ti.template(), x, v, branch, tp, ct, st):
    """The piece on ``branch`` that starts from (x, v) at time tp of the step (ct, st: the
    forcing's cos ωt and sin ωt there)."""
    contact = branch != BRANCH_FREE
    kap = ti.select(contact, q.kz, 0.0)
    damp = q.c0 + ti.select(contact, q.xi, 0.0)
    R, S = trig_amplitudes(kap, damp, q.w, q.A)
    xs = ti.select(contact, q.F / ti.select(contact, kap, 1.0) + branch * q.D, 0.0)
    u0 = x - xs - (R * ct + S * st)
    u1 = v - q.w * (S * ct - R * st)
    sig = 0.5 * damp
    beta = ti.select(contact, ti.sqrt(ti.max(kap - sig * sig, 1e-300)), 1.0)
    g = (u1 + sig * u0) / beta
    cm = ti.select(contact, ti.sqrt(u0 * u0 + g * g), ti.abs(u1))
    rm = ti.sqrt(R * R + S * S)
    m2, m3, m4, m5 = derivative_bounds(contact, kap, ti.sqrt(kap), q.c0, cm, rm, q.F, q.w)
    return PIECE(branch=branch, kap=kap, damp=damp, sig=sig, beta=beta, xs=xs, R=R, S=S,
                 u0=u0, u1=u1, tp=tp, m2=m2, m3=m3, m4=m4, m5=m5,
                 scale=1.0 + ti.abs(xs) + rm + cm)


@ti.func
def derived_state(p: ti.template(), q: ti.template(), x, v, ct, st, t00, t01, t10, t11):
    """The STATE of the piece from x, v and the forcing's phase: the second, third and
    fourth derivatives of x from the equation of motion (exact, no transcendental)."""
    a = model_acceleration(x, v, ct, p.branch, p.kap, p.damp, q.D, q.F, q.A)
    jerk, snap = higher_derivatives(v, a, ct, st, p.kap, p.damp, q.w, q.A)
    return STATE(x=x, v=v, a=a, j=jerk, s4=snap, ct=ct, st=st, t00=t00, t01=t01, t10=t10,
                 t11=t11)


@ti.func
def piece_state(p: ti.template(), q: ti.template(), tau):
    """The piece at time tau of the step, in closed form (MODEL.md §11), with its tangent
    map since the piece began."""
    sd = tau - p.tp
    ang = q.th0 + q.w * tau
    ct, st = ti.cos(ang), ti.sin(ang)
    px = p.R * ct + p.S * st
    pv = q.w * (p.S * ct - p.R * st)
    x, v = 0.0, 0.0
    t00, t01, t10, t11 = 1.0, 0.0, 0.0, 1.0
    if p.branch != BRANCH_FREE:
        e = ti.exp(-p.sig * sd)
        cb, sb = ti.cos(p.beta * sd), ti.sin(p.beta * sd)
        g = (p.u1 + p.sig * p.u0) / p.beta
        x = p.xs + px + e * (p.u0 * cb + g * sb)
        v = pv + e * (p.u1 * cb - (p.u0 * p.beta + p.sig * g) * sb)
        r = p.sig / p.beta
        t00, t01 = e * (cb + r * sb), e * sb / p.beta
        t10, t11 = -e * p.kap * sb / p.beta, e * (cb - r * sb)
    else:
        z = -q.c0 * sd
        p1, p2 = phi_functions(z)
        x = p.u0 + p.u1 * sd * p1 + q.F * sd * sd * p2 + px
        v = p.u1 * (1.0 + z * p1) + q.F * sd * p1 + pv
        t01, t11 = sd * p1, 1.0 + z * p1
    return derived_state(p, q, x, v, ct, st, t00, t01, t10, t11)


@ti.func
def advanced_state(p: ti.template(), q: ti.template(), e: ti.template(), dl):
    """The piece's STATE a short time dl after STATE e (|dl| ≤ SHORT_STEP of the step),
    by the Taylor polynomial of x to its fourth derivative (the fifth's term, at most
    M5 dl⁵/120, lies far below rounding), the forcing's phase turned by ω dl, and the
    tangent map Φ + dl AΦ + dl²/2 A²Φ + dl³/6 A³Φ: a Newton root's last step without
    evaluating the closed form again."""
    d2, d3 = dl * dl / 2.0, dl * dl * dl / 6.0
    x = e.x + dl * e.v + d2 * e.a + d3 * e.j + d3 * dl / 4.0 * e.s4
    v = e.v + dl * e.a + d2 * e.j + d3 * e.s4
    z = q.w * dl
    cz, sz = 1.0 - z * z / 2.0, z - z * z * z / 6.0
    ct, st = e.ct * cz - e.st * sz, e.st * cz + e.ct * sz
    # A = [[0, 1], [−κ, −c]]: AΦ column by column
    a00, a01 = e.t10, e.t11
    a10, a11 = -p.kap * e.t00 - p.damp * e.t10, -p.kap * e.t01 - p.damp * e.t11
    b00, b01 = a10, a11
    b10, b11 = -p.kap * a00 - p.damp * a10, -p.kap * a01 - p.damp * a11
    c00, c01 = b10, b11
    c10, c11 = -p.kap * b00 - p.damp * b10, -p.kap * b01 - p.damp * b11
    return derived_state(p, q, x, v, ct, st, e.t00 + dl * a00 + d2 * b00 + d3 * c00,
                         e.t01 + dl * a01 + d2 * b01 + d3 * c01,
                         e.t10 + dl * a10 + d2 * b10 + d3 * c10,
                         e.t11 + dl * a11 + d2 * b11 + d3 * c11)


@ti.func
def root_function(e: ti.template(), which, level):
    """f, f' and f'' of the function whose root is sought: x − level (which 0), v (1) or
    x'' (2)."""
    f, df, d2f = e.x - level, e.v, e.a
    if which == 1:
        f, df, d2f = e.v, e.a, e.j
    elif which == 2:
        f, df, d2f = e.a, e.j, e.s4
    return f, df, d2f


@ti.func
def hermite_root(lo, hi, f0, d0, s0, f1, d1, s1):
    """A first guess of the root of f in [lo, hi] (f monotone there, f0 and f1 of opposite
    signs): Newton on the quintic Hermite interpolant of f from f, f' and f'' at both ends
    (its error ~ f⁽⁶⁾ d⁶, so that one Newton step on the closed form then reaches
    rounding), from the secant's root."""
    d = hi - lo
    g1, g2, h1, h2 = d * d0, d * d * s0, d * d1, d * d * s1
    c3 = -10.0 * f0 - 6.0 * g1 - 1.5 * g2 + 10.0 * f1 - 4.0 * h1 + 0.5 * h2
    c4 = 15.0 * f0 + 8.0 * g1 + 1.5 * g2 - 15.0 * f1 + 7.0 * h1 - h2
    c5 = -6.0 * f0 - 3.0 * g1 - 0.5 * g2 + 6.0 * f1 - 3.0 * h1 + 0.5 * h2
    theta = ti.min(ti.max(f0 / (f0 - f1), 0.0), 1.0)
    for _newton in range(HERMITE_ITERATIONS):  # dynamic: it stops where it has converged
        value = f0 + theta * (g1 + theta * (0.5 * g2 + theta * (c3 + theta * (c4 + theta * c5))))
        slope = g1 + theta * (g2 + theta * (3.0 * c3 + theta * (4.0 * c4 + theta * 5.0 * c5)))
        if slope == 0.0:
            break
        new = ti.min(ti.max(theta - value / slope, 0.0), 1.0)
        moved = ti.abs(new - theta)
        theta = new
        if moved <= HERMITE_CONVERGED:
            break
    return lo + theta * d


@ti.func
def find_root(p: ti.template(), q: ti.template(), which, level, e_lo: ti.template(), lo,
              e_hi: ti.template(), hi, h):
    """The root in [lo, hi] of x − level (which 0), v (1) or x'' (2), monotone there and
    changing sign (e_lo, e_hi: the piece's STATE at lo and hi): Newton on the closed form
    from the quintic Hermite guess, kept inside the bracket (bisection where a step would
    leave it), until the next step's error, |f''| Δ²/(2|f'|), is below ROOT_TOL·h.
    Returns the root, the piece's STATE there and the evaluations spent."""
    f_lo, df_lo, d2f_lo = root_function(e_lo, which, level)
    f_hi, df_hi, d2f_hi = root_function(e_hi, which, level)
    a, b, fa = lo, hi, f_lo
    t = hermite_root(lo, hi, f_lo, df_lo, d2f_lo, f_hi, df_hi, d2f_hi)
    if (t <= lo) | (t >= hi):
        t = 0.5 * (lo + hi)
    e = e_lo
    evaluations = 0
    last = False
    for _iteration in range(ROOT_ITERATIONS + 1):  # one copy of the closed form
        e = piece_state(p, q, t)
        evaluations += 1
        if last:
            break
        f, df, d2f = root_function(e, which, level)
        if f == 0.0:
            break
        if (f > 0.0) == (fa > 0.0):
            a, fa = t, f
        else:
            b = t
        tn = 0.5 * (a + b)
        done = b - a <= ROOT_TOL * h
        if df != 0.0:
            newton = t - f / df
            if (newton > a) & (newton < b):
                tn = newton
                dt = newton - t
                done = done | (ti.abs(d2f) * dt * dt <= 2.0 * ROOT_TOL * h * ti.abs(df))
        if done & (ti.abs(tn - t) <= SHORT_STEP * h):  # the last step by Taylor
            e = advanced_state(p, q, e, tn - t)
            t = tn
            break
        t = tn
        last = done
    return t, e, evaluations


# ---------------------------------------------------------------- integrals and extremes


#: The two-point Hermite rule with derivatives to the third at both ends (exact for
#: polynomials of degree 7): ∫₀ʰ f = h/2 (f₀ + f₁) + 3h²/28 (f₀′ − f₁′) + h³/84 (f₀″ + f₁″)
#: + h⁴/1680 (f₀‴ − f₁‴).
HERMITE_RULE = (0.5, 3.0 / 28.0, 1.0 / 84.0, 1.0 / 1680.0)
#: Samples of the degree-7 interpolant from which its extremes are polished, and the
#: Newton steps of each polish.
EXTREME_SAMPLES = 8
EXTREME_NEWTON = 3


@ti.func
def hermite_integral(f0, d0, s0, t0, f1, d1, s1, t1, h):
    """∫₀ʰ f dt from f and its first three derivatives at both ends (HERMITE_RULE)."""
    return h * (HERMITE_RULE[0] * (f0 + f1)
                + h * (HERMITE_RULE[1] * (d0 - d1)
                       + h * (HERMITE_RULE[2] * (s0 + s1) + h * HERMITE_RULE[3] * (t0 - t1))))


@ti.func
def piece_moments(x0, v0, a0, j0, x1, v1, a1, j1, h):
    """∫x dt and ∫x² dt over a piece of length h from x and its first three derivatives at
    its ends (numbers or lane vectors): the exact integrator's moments of the transmission
    error, whose grid steps are long (HERMITE_RULE, with (x²)′ = 2xv, (x²)″ = 2(v² + xa),
    (x²)‴ = 2(3va + xj))."""
    first = hermite_integral(x0, v0, a0, j0, x1, v1, a1, j1, h)
    second = hermite_integral(x0 * x0, 2.0 * x0 * v0, 2.0 * (v0 * v0 + x0 * a0),
                              2.0 * (3.0 * v0 * a0 + x0 * j0), x1 * x1, 2.0 * x1 * v1,
                              2.0 * (v1 * v1 + x1 * a1), 2.0 * (3.0 * v1 * a1 + x1 * j1), h)
    return first, second


@ti.func
def force_bernstein(kap, xi, bd, x0, v0, a0, j0, q0, x1, v1, a1, j1, q1, h):
    """The Bernstein control points b0 … b7 of the degree-7 Hermite interpolant, over a
    piece of length h, of the mesh force F_m = κ (x − bD) + ξ v (0 apart, where κ = ξ = 0),
    from x and its first four derivatives at both ends (F_m⁽ⁿ⁾ = κ x⁽ⁿ⁾ + ξ x⁽ⁿ⁺¹⁾). The
    interpolant is within M₈ h⁸/(2⁸·8!) of F_m (M₈ = max|F_m⁽⁸⁾| on the piece) and lies
    inside the hull of its control points."""
    f0 = kap * (x0 - bd) + xi * v0
    g0 = h * (kap * v0 + xi * a0)
    s0 = h * h * (kap * a0 + xi * j0)
    t0 = h * h * h * (kap * j0 + xi * q0)
    f1 = kap * (x1 - bd) + xi * v1
    g1 = h * (kap * v1 + xi * a1)
    s1 = h * h * (kap * a1 + xi * j1)
    t1 = h * h * h * (kap * j1 + xi * q1)
    return (f0, f0 + g0 / 7.0, f0 + 2.0 * g0 / 7.0 + s0 / 42.0,
            f0 + 3.0 * g0 / 7.0 + s0 / 14.0 + t0 / 210.0,
            f1 - 3.0 * g1 / 7.0 + s1 / 14.0 - t1 / 210.0,
            f1 - 2.0 * g1 / 7.0 + s1 / 42.0, f1 - g1 / 7.0, f1)


@ti.func
def bernstein_hull(b0, b1, b2, b3, b4, b5, b6, b7):
    """The least and the greatest of the control points b0 … b7 (numbers or lane vectors):
    a polynomial in Bernstein form lies between them."""
    return (ti.min(ti.min(ti.min(b0, b1), ti.min(b2, b3)), ti.min(ti.min(b4, b5), ti.min(b6, b7))),
            ti.max(ti.max(ti.max(b0, b1), ti.max(b2, b3)), ti.max(ti.max(b4, b5), ti.max(b6, b7))))


@ti.func
def polynomial(c0, c1, c2, c3, c4, c5, c6, c7, theta):
    """p(θ), p′(θ) and p″(θ) of the polynomial c0 + c1 θ + … + c7 θ⁷."""
    value, slope, curve = c7, 0.0 * c7, 0.0 * c7
    for c in ti.static((c6, c5, c4, c3, c2, c1, c0)):
        curve = curve * theta + 2.0 * slope
        slope = slope * theta + value
        value = value * theta + c
    return value, slope, curve


@ti.func
def newton_extremum(c0, c1, c2, c3, c4, c5, c6, c7, theta):
    """One Newton step on p′ from θ, kept in [0, 1]."""
    _value, slope, curve = polynomial(c0, c1, c2, c3, c4, c5, c6, c7, theta)
    moved = theta - slope / ti.select(curve != 0.0, curve, 1.0)
    return ti.select(curve != 0.0, ti.min(ti.max(moved, 0.0), 1.0), theta)


@ti.func
def bernstein_extremes(b0, b1, b2, b3, b4, b5, b6, b7):
    """The least and the greatest value on [0, 1] of the polynomial with Bernstein control
    points b0 … b7 (numbers or lane vectors): the best of EXTREME_SAMPLES + 1 samples, each
    polished by Newton on p′ (values the polynomial takes: never beyond its extremes)."""
    # the power basis: c_j = C(7, j) Δʲb₀
    c0 = b0
    c1 = 7.0 * (b1 - b0)
    c2 = 21.0 * (b2 - 2.0 * b1 + b0)
    c3 = 35.0 * (b3 - 3.0 * b2 + 3.0 * b1 - b0)
    c4 = 35.0 * (b4 - 4.0 * b3 + 6.0 * b2 - 4.0 * b1 + b0)
    c5 = 21.0 * (b5 - 5.0 * b4 + 10.0 * b3 - 10.0 * b2 + 5.0 * b1 - b0)
    c6 = 7.0 * (b6 - 6.0 * b5 + 15.0 * b4 - 20.0 * b3 + 15.0 * b2 - 6.0 * b1 + b0)
    c7 = b7 - 7.0 * b6 + 21.0 * b5 - 35.0 * b4 + 35.0 * b3 - 21.0 * b2 + 7.0 * b1 - b0
    lo, hi = b0, b0
    at_lo, at_hi = 0.0 * b0, 0.0 * b0
    for i in ti.static(range(1, EXTREME_SAMPLES + 1)):
        value = polynomial(c0, c1, c2, c3, c4, c5, c6, c7, i / EXTREME_SAMPLES)[0]
        at_lo = ti.select(value < lo, i / EXTREME_SAMPLES, at_lo)
        at_hi = ti.select(value > hi, i / EXTREME_SAMPLES, at_hi)
        lo = ti.min(lo, value)
        hi = ti.max(hi, value)
    for _newton in ti.static(range(EXTREME_NEWTON)):
        at_lo = newton_extremum(c0, c1, c2, c3, c4, c5, c6, c7, at_lo)
        at_hi = newton_extremum(c0, c1, c2, c3, c4, c5, c6, c7, at_hi)
    return (ti.min(lo, polynomial(c0, c1, c2, c3, c4, c5, c6, c7, at_lo)[0]),
            ti.max(hi, polynomial(c0, c1, c2, c3, c4, c5, c6, c7, at_hi)[0]))


@ti.func
def tangent_times(e: ti.template(), phi00, phi01, phi10, phi11):
    """The tangent map of STATE e, applied to Φ."""
    return (e.t00 * phi00 + e.t01 * phi10, e.t00 * phi01 + e.t01 * phi11,
            e.t10 * phi00 + e.t11 * phi10, e.t10 * phi01 + e.t11 * phi11)


@ti.func
def surface_crossed(branch, x_end, half_backlash):
    """The contact surface (its x, and the direction of x) that a monotone part ending at
    x_end has crossed, on ``branch`` (direction 0: none): the drive side's x = D going
    down, the back side's x = −D going up, or apart either of them outwards."""
    surface, direction = 0.0, 0
    if (branch == BRANCH_DRIVE) & (x_end < half_backlash):
        surface, direction = half_backlash, -1
    elif (branch == BRANCH_BACK) & (x_end > -half_backlash):
        surface, direction = -half_backlash, 1
    elif (branch == BRANCH_FREE) & (x_end >= half_backlash):
        surface, direction = half_backlash, 1
    elif (branch == BRANCH_FREE) & (x_end <= -half_backlash):
        surface, direction = -half_backlash, -1
    return surface, direction
