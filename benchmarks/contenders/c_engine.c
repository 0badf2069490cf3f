/* The engine's algorithm in plain C99 + OpenMP: a benchmark contender.
 *
 * A statement-by-statement port of taichi_gear/engine/ `kernel.integrate_points`, path
 * the engine's grid step, history off, no section-hit buffers: RK4 on the
 * zone-aligned step grid, contact events located on the cubic Hermite interpolant
 * (first_exit, Illinois locate_root) and refined by one Newton step on the RK4 solution,
 * section crossings counted towards the back side, `events` counters, counts_at
 * snapshots, strobe points, and (lyapunov != 0) the tangent matrix with saltation,
 * per-period monodromy of the last n_max periods and the Benettin vector for the TLE.
 *
 * The section crossings are located exactly as in the kernel (phase, v of each hit), but
 * with no hit buffer their results are not stored, only the counters are, so the compiler
 * may drop that work; -DC_ENGINE_KEEP_HITS keeps it (a volatile sink), for comparison.
 * Extremes and the contact-damping average (kernel outputs that the benchmark does not
 * read) are not computed.
 *
 * Compiled by benchmarks/contenders/c_engine.py; no -ffast-math, -std=c99 (so
 * -ffp-contract=off: no FMA contraction).
 */

#include <math.h>
#include <stddef.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#if defined(__GNUC__)
#define ALWAYS_INLINE static inline __attribute__((always_inline))
#else
#define ALWAYS_INLINE static inline
#endif

/* Branches (kernel.BRANCH_*). */
#define BRANCH_BACK (-1)
#define BRANCH_FREE 0
#define BRANCH_DRIVE 1

/* Rows of the stage table (kernel.Q_*). */
#define Q_COS 0
#define Q_K_DRIVE 1
#define Q_K_BACK 2
#define Q_D 3
#define Q_H_DRIVE 4
#define Q_H_BACK 5
#define Q_XI_DRIVE 6
#define Q_XI_BACK 7

#define P_OMEGA 0
#define P_LOAD 1
#define P_EPS 2
#define P_X0 3
#define P_V0 4
#define N_POINT_PARAMS 5

#define N_COUNTERS 8
#define N_LINES 4

#define MAX_EVENTS_PER_STEP 8
#define ROOT_ITERATIONS 60
#define TWO_PI 6.283185307179586 /* 2.0 * math.pi */

/* Status bits (classify.STATUS_*). */
#define STATUS_DIVERGED 1
#define STATUS_HIT_OVERFLOW 2
#define STATUS_EVENT_LIMIT 4

/* The stage table (8, S, 3), contiguous. */
typedef struct {
    const double *stage;
    const double *dphi;
    const double *phase0;
    const int *zone;
    int n_steps;
} Grid;

#define STAGE(g, q, j, i) ((g)->stage[((size_t)(q) * (size_t)(g)->n_steps + (size_t)(j)) * 3 + (i)])

/* (cos ωt, k, D, h, ξ) of a branch at one position: kernel's vec5 m[0..4]. */
typedef struct {
    double c, k, d, h, xi;
} Mesh;

ALWAYS_INLINE double maxd(double a, double b) { return a > b ? a : b; }
ALWAYS_INLINE double mind(double a, double b) { return a < b ? a : b; }

/* ---------------------------------------------------------------- mesh lookups */

ALWAYS_INLINE double quadratic(double y0, double ym, double y1, double theta)
{
    double dm = ym - y0, d1 = y1 - y0; /* differences: exact for three equal values */
    return y0 + theta * (4.0 * dm - d1) + theta * theta * (2.0 * d1 - 4.0 * dm);
}

ALWAYS_INLINE Mesh mesh_at(const Grid *g, int j, double theta, double phase0, double dphi,
                           int branch)
{
    int qk = Q_K_DRIVE, qh = Q_H_DRIVE, qxi = Q_XI_DRIVE;
    Mesh m;
    if (branch == BRANCH_BACK) {
        qk = Q_K_BACK;
        qh = Q_H_BACK;
        qxi = Q_XI_BACK;
    }
    m.c = cos(TWO_PI * (phase0 + theta * dphi));
    m.k = quadratic(STAGE(g, qk, j, 0), STAGE(g, qk, j, 1), STAGE(g, qk, j, 2), theta);
    m.d = quadratic(STAGE(g, Q_D, j, 0), STAGE(g, Q_D, j, 1), STAGE(g, Q_D, j, 2), theta);
    m.h = quadratic(STAGE(g, qh, j, 0), STAGE(g, qh, j, 1), STAGE(g, qh, j, 2), theta);
    m.xi = quadratic(STAGE(g, qxi, j, 0), STAGE(g, qxi, j, 1), STAGE(g, qxi, j, 2), theta);
    return m;
}

ALWAYS_INLINE Mesh mesh_node(const Grid *g, int j, int i, int branch)
{
    int qk = Q_K_DRIVE, qh = Q_H_DRIVE, qxi = Q_XI_DRIVE;
    Mesh m;
    if (branch == BRANCH_BACK) {
        qk = Q_K_BACK;
        qh = Q_H_BACK;
        qxi = Q_XI_BACK;
    }
    m.c = STAGE(g, Q_COS, j, i);
    m.k = STAGE(g, qk, j, i);
    m.d = STAGE(g, Q_D, j, i);
    m.h = STAGE(g, qh, j, i);
    m.xi = STAGE(g, qxi, j, i);
    return m;
}

ALWAYS_INLINE double half_backlash_rate(const Grid *g, int j, double theta, double step_dt)
{
    double d0 = STAGE(g, Q_D, j, 0), dm = STAGE(g, Q_D, j, 1), d1 = STAGE(g, Q_D, j, 2);
    return ((4.0 * (dm - d0) - (d1 - d0))
            + 2.0 * theta * (2.0 * (d1 - d0) - 4.0 * (dm - d0))) / step_dt;
}

/* ---------------------------------------------------------------- the model */

ALWAYS_INLINE int contact_branch(double x, double half_backlash)
{
    int b = BRANCH_FREE;
    if (x >= half_backlash)
        b = BRANCH_DRIVE;
    else if (x <= -half_backlash)
        b = BRANCH_BACK;
    return b;
}

ALWAYS_INLINE int contact_state(int zone, int branch)
{
    int s = 2;
    if (branch == BRANCH_DRIVE)
        s = zone == 1 ? 1 : 0;
    else if (branch == BRANCH_BACK)
        s = zone == 1 ? 3 : 4;
    return s;
}

ALWAYS_INLINE double mesh_force(double x, double v, Mesh m, int branch)
{
    double f = 0.0;
    if (branch == BRANCH_DRIVE)
        f = m.h * (m.k * (x - m.d) + m.xi * v);
    else if (branch == BRANCH_BACK)
        f = m.h * (m.k * (x + m.d) + m.xi * v);
    return f;
}

ALWAYS_INLINE double acceleration(double x, double v, Mesh m, int branch, double load,
                                  double amplitude, double free_damping)
{
    return load + amplitude * m.c - free_damping * v - mesh_force(x, v, m, branch);
}

/* Jacobian [[0, 1], [-stiff, -damp]] of the branch. */
ALWAYS_INLINE void tangent_jacobian(Mesh m, int branch, double free_damping, double *stiff,
                                    double *damp)
{
    double s = 0.0, d = free_damping;
    if (branch != BRANCH_FREE) {
        s = m.h * m.k;
        d += m.h * m.xi;
    }
    *stiff = s;
    *damp = d;
}

ALWAYS_INLINE void rk4_step(double x, double v, Mesh m0, Mesh mh, Mesh m1, double h, int branch,
                            double load, double amplitude, double free_damping, double *xn,
                            double *vn, double *a0)
{
    double k1x = v;
    double k1v = acceleration(x, v, m0, branch, load, amplitude, free_damping);
    double k2x = v + 0.5 * h * k1v;
    double k2v = acceleration(x + 0.5 * h * k1x, k2x, mh, branch, load, amplitude, free_damping);
    double k3x = v + 0.5 * h * k2v;
    double k3v = acceleration(x + 0.5 * h * k2x, k3x, mh, branch, load, amplitude, free_damping);
    double k4x = v + h * k3v;
    double k4v = acceleration(x + h * k3x, k4x, m1, branch, load, amplitude, free_damping);
    *xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    *vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    *a0 = k1v;
}

/* (J @ P) for J = [[0, 1], [-s, -d]]: row 0 is P's row 1. */
#define JMUL(s, d, p00, p01, p10, p11, r00, r01, r10, r11) \
    do {                                                   \
        r00 = (p10);                                       \
        r01 = (p11);                                       \
        r10 = -(s) * (p00) - (d) * (p10);                  \
        r11 = -(s) * (p01) - (d) * (p11);                  \
    } while (0)

/* The same RK4 step for the tangent matrix phi = [[p00, p01], [p10, p11]]. */
ALWAYS_INLINE void rk4_tangent(double *p00, double *p01, double *p10, double *p11, Mesh m0,
                               Mesh mh, Mesh m1, double h, int branch, double free_damping)
{
    double s0, d0, sh, dh, s1, d1;
    double a00, a01, a10, a11, b00, b01, b10, b11, c00, c01, c10, c11, e00, e01, e10, e11;
    double q00, q01, q10, q11;
    double hh = 0.5 * h, h6 = h / 6.0;
    tangent_jacobian(m0, branch, free_damping, &s0, &d0);
    tangent_jacobian(mh, branch, free_damping, &sh, &dh);
    tangent_jacobian(m1, branch, free_damping, &s1, &d1);
    JMUL(s0, d0, *p00, *p01, *p10, *p11, a00, a01, a10, a11);
    q00 = *p00 + hh * a00; q01 = *p01 + hh * a01; q10 = *p10 + hh * a10; q11 = *p11 + hh * a11;
    JMUL(sh, dh, q00, q01, q10, q11, b00, b01, b10, b11);
    q00 = *p00 + hh * b00; q01 = *p01 + hh * b01; q10 = *p10 + hh * b10; q11 = *p11 + hh * b11;
    JMUL(sh, dh, q00, q01, q10, q11, c00, c01, c10, c11);
    q00 = *p00 + h * c00; q01 = *p01 + h * c01; q10 = *p10 + h * c10; q11 = *p11 + h * c11;
    JMUL(s1, d1, q00, q01, q10, q11, e00, e01, e10, e11);
    *p00 = *p00 + h6 * (a00 + 2.0 * b00 + 2.0 * c00 + e00);
    *p01 = *p01 + h6 * (a01 + 2.0 * b01 + 2.0 * c01 + e01);
    *p10 = *p10 + h6 * (a10 + 2.0 * b10 + 2.0 * c10 + e10);
    *p11 = *p11 + h6 * (a11 + 2.0 * b11 + 2.0 * c11 + e11);
}

/* ---------------------------------------------------------------- interpolation, roots */

ALWAYS_INLINE double hermite(double theta, double ya, double da, double yb, double db, double h)
{
    double t2 = theta * theta;
    double t3 = t2 * theta;
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * ya + (t3 - 2.0 * t2 + theta) * h * da
            + (-2.0 * t3 + 3.0 * t2) * yb + (t3 - t2) * h * db);
}

static inline double unit_quadratic_root(double a, double b, double c)
{
    double lo = 0.0, hi = 1.0;
    double f_lo = c;
    double root = 0.5;
    int it;
    for (it = 0; it < ROOT_ITERATIONS; ++it) { /* bisection */
        double f;
        root = 0.5 * (lo + hi);
        f = (a * root + b) * root + c;
        if ((f > 0.0) == (f_lo > 0.0)) {
            lo = root;
            f_lo = f;
        } else {
            hi = root;
        }
        if (hi - lo < 1e-15)
            break;
    }
    return root;
}

/* The sub-step's data shared by gap, gap_slope_coefficients, locate_root. */
typedef struct {
    double xa, va, xb, vb, h, ta, tb;
    double d0, dm, d1; /* stage D of step j */
} Sub;

ALWAYS_INLINE double gap(double theta, double sx, double sd, double level, const Sub *s)
{
    double g = sx * hermite(theta, s->xa, s->va, s->xb, s->vb, s->h) - level;
    if (sd != 0.0) {
        double tg = s->ta + theta * (s->tb - s->ta);
        g -= sd * quadratic(s->d0, s->dm, s->d1, tg);
    }
    return g;
}

ALWAYS_INLINE void gap_slope_coefficients(double sx, double sd, const Sub *s, double *ca,
                                          double *cb, double *cc)
{
    double xa = s->xa, va = s->va, xb = s->xb, vb = s->vb, h = s->h;
    double a = sx * (6.0 * (xa - xb) + 3.0 * h * (va + vb));
    double b = sx * (-6.0 * (xa - xb) - 4.0 * h * va - 2.0 * h * vb);
    double c = sx * h * va;
    if (sd != 0.0) {
        double d0 = s->d0, dm = s->dm, d1 = s->d1;
        double alpha = 4.0 * (dm - d0) - (d1 - d0);
        double beta = 2.0 * (d1 - d0) - 4.0 * (dm - d0);
        double w = s->tb - s->ta;
        b -= sd * 2.0 * beta * w * w;
        c -= sd * w * (alpha + 2.0 * beta * s->ta);
    }
    *ca = a;
    *cb = b;
    *cc = c;
}

static inline double locate_root(double lo, double hi, double g_lo, double g_hi, double sx,
                                 double sd, double level, const Sub *s)
{
    double a = lo, b = hi, ga = g_lo, gb = g_hi;
    int side = 0;
    double root = lo;
    int it;
    if (gb == 0.0)
        root = hi;
    if (ga != 0.0 && gb != 0.0) {
        for (it = 0; it < ROOT_ITERATIONS; ++it) {
            double g;
            root = (a * gb - b * ga) / (gb - ga);
            if (!(root > a && root < b))
                root = 0.5 * (a + b);
            g = gap(root, sx, sd, level, s);
            if (g == 0.0)
                break;
            if ((g > 0.0) == (gb > 0.0)) {
                b = root;
                gb = g;
                if (side == -1)
                    ga *= 0.5;
                side = -1;
            } else {
                a = root;
                ga = g;
                if (side == 1)
                    gb *= 0.5;
                side = 1;
            }
            if ((b - a) * s->h < 1e-13)
                break;
        }
    }
    return root;
}

static inline double first_exit(double sx, double sd, const Sub *s)
{
    double g_a = maxd(gap(0.0, sx, sd, 0.0, s), 0.0);
    double g_b = gap(1.0, sx, sd, 0.0, s);
    double a, b, c;
    double lo = 0.0, hi = 1.0, g_lo = g_a, g_hi = g_b;
    int found = g_b < 0.0;
    double theta = -1.0;
    gap_slope_coefficients(sx, sd, s, &a, &b, &c);
    if (c * (a + b + c) < 0.0) { /* the slope changes sign: one extremum inside */
        double te = unit_quadratic_root(a, b, c);
        double g_e = gap(te, sx, sd, 0.0, s);
        if (g_e < 0.0) {
            hi = te;
            g_hi = g_e;
            found = 1;
        } else if (g_b < 0.0) {
            lo = te;
            g_lo = g_e;
        }
    }
    if (found)
        theta = locate_root(lo, hi, g_lo, g_hi, sx, sd, 0.0, s);
    return theta;
}

/* ---------------------------------------------------------------- recording */

/* No hit buffer: only the counter (the phase and v of the hit are computed by the caller). */
ALWAYS_INLINE void record_crossing(int line, int direction, int *counts)
{
    if (direction < 0)
        counts[line] += 1;
}

ALWAYS_INLINE void count_state_entry(int state, int zone, int recording, int *counts)
{
    if (recording) {
        if (state == 2)
            counts[4 + 2 * (1 - zone)] += 1;
        else if (state == 3)
            counts[5] += 1;
        else if (state == 4)
            counts[7] += 1;
    }
}

ALWAYS_INLINE int side_of(int sides, int line) { return ((sides >> line) & 1) ? 1 : -1; }

ALWAYS_INLINE int with_side(int sides, int line, int side)
{
    return side > 0 ? (sides | (1 << line)) : (sides & ~(1 << line));
}

ALWAYS_INLINE double section_level(int line, double line_single, double line_double)
{
    double c = line_single;
    if (line == 1)
        c = -line_single;
    else if (line == 2)
        c = line_double;
    else if (line == 3)
        c = -line_double;
    return c;
}

/* (lo, hi): x may move within [lo, hi) without changing side of a section line */
ALWAYS_INLINE void side_band(int sides, double line_single, double line_double, double *lo,
                             double *hi)
{
    int line;
    *lo = -1e300;
    *hi = 1e300;
    for (line = 0; line < N_LINES; ++line) {
        double c = section_level(line, line_single, line_double);
        if (side_of(sides, line) > 0) {
            if (c > *lo)
                *lo = c;
        } else if (c < *hi) {
            *hi = c;
        }
    }
}

/* the plain step needs no event and no section work (the engine's fast path) */
ALWAYS_INLINE int quiet_step(int branch, double v, double xb, double vb, const Sub *s,
                             double band_lo, double band_hi)
{
    int on_side;
    if (branch == BRANCH_DRIVE)
        on_side = 1.0 * xb - 1.0 * s->d0 >= 0.0;
    else if (branch == BRANCH_BACK)
        on_side = -1.0 * xb - 1.0 * s->d0 >= 0.0;
    else
        on_side = -1.0 * xb - (-1.0) * s->d0 >= 0.0 && 1.0 * xb - (-1.0) * s->d0 >= 0.0;
    return s->d0 == s->dm && s->dm == s->d1 && on_side && v * vb >= 0.0 && xb >= band_lo
           && xb < band_hi;
}

/* ---------------------------------------------------------------- one point */

typedef struct {
    int n_transient, n_record, n_max;
    double free_damping, line_single, line_double, divergence_limit;
} Settings;

ALWAYS_INLINE void integrate_point(const double *pt, const Grid *g, const Settings *cfg,
                                   double *strobe, int *counts_out, int *counts_at,
                                   double *tle_out, double *monodromy, int *status_out,
                                   const int lyapunov)
{
    const int n_steps = g->n_steps;
    const int n_max = cfg->n_max;
    const int n_transient = cfg->n_transient, n_record = cfg->n_record;
    const double free_damping = cfg->free_damping;
    const double line_single = cfg->line_single, line_double = cfg->line_double;
    const double divergence_limit = cfg->divergence_limit;
    const double *dphi = g->dphi, *phase0 = g->phase0;
    const int *zone = g->zone;

    double omega = pt[P_OMEGA];
    double load = pt[P_LOAD];
    double amplitude = pt[P_EPS] * omega * omega;
    double period = TWO_PI / omega;
    double x = pt[P_X0];
    double v = pt[P_V0];
    double p00 = 1.0, p01 = 0.0, p10 = 0.0, p11 = 1.0; /* tangent map since the period began */
    double u0 = 1.0, u1 = 0.0;                          /* running tangent vector (Benettin) */
    int branch = contact_branch(x, STAGE(g, Q_D, 0, 0));
    int state = contact_state(zone[0], branch);
    int sides = 0; /* bit i set: x is on or above section line i */
    int counts[N_COUNTERS] = {0, 0, 0, 0, 0, 0, 0, 0};
    double log_growth = 0.0;
    int flags = 0;
    int alive = 1;
    int line, m, c_i;

    double band_lo, band_hi;
    for (line = 0; line < N_LINES; ++line)
        sides = with_side(sides, line, x >= section_level(line, line_single, line_double) ? 1 : -1);
    side_band(sides, line_single, line_double, &band_lo, &band_hi);

    for (m = 0; m < n_transient + n_record; ++m) {
        int recording = m >= n_transient;
        int mr = m - n_transient;
        int j;
        if (recording) {
            int n;
            for (n = 1; n <= n_max; ++n) /* counters at the start of each window K·n */
                if (mr == n_record - (n_record / n) * n)
                    for (c_i = 0; c_i < N_COUNTERS; ++c_i)
                        counts_at[(size_t)(n - 1) * N_COUNTERS + c_i] = counts[c_i];
        }
        for (j = 0; j < n_steps; ++j) {
            double step_dt = dphi[j] * period;
            int zj = zone[j];
            int new_state;
            double ta;
            int n_events;
            int finished, quiet;
            Sub sub;
            sub.d0 = STAGE(g, Q_D, j, 0);
            sub.dm = STAGE(g, Q_D, j, 1);
            sub.d1 = STAGE(g, Q_D, j, 2);
            if (j == 0 || zj != zone[j - 1])
                /* zone switch at a fixed time: the branch follows from x and the new D */
                branch = contact_branch(x, STAGE(g, Q_D, j, 0));
            new_state = contact_state(zj, branch);
            if (new_state != state) {
                count_state_entry(new_state, zj, recording, counts);
                state = new_state;
            }
            /* ---- one grid step: the plain step when it needs no event and no section
               work, else the step cut at every contact event ---- */
            {
                Mesh q0 = mesh_node(g, j, 0, branch);
                Mesh qh = mesh_node(g, j, 1, branch);
                Mesh q1 = mesh_node(g, j, 2, branch);
                double xq, vq, aq;
                rk4_step(x, v, q0, qh, q1, step_dt, branch, load, amplitude, free_damping, &xq,
                         &vq, &aq);
                quiet = quiet_step(branch, v, xq, vq, &sub, band_lo, band_hi);
                if (quiet) {
                    if (lyapunov)
                        rk4_tangent(&p00, &p01, &p10, &p11, q0, qh, q1, step_dt, branch,
                                    free_damping);
                    x = xq;
                    v = vq;
                }
            }
            ta = 0.0;
            n_events = 0;
            finished = quiet;
            while (!finished) {
                Mesh m0 = mesh_node(g, j, 0, branch);
                Mesh mh = mesh_node(g, j, 1, branch);
                Mesh m1;
                double tb, h, xb, vb, aa;
                double theta, sx, sd;
                int new_branch;
                double rate;
                double surface;
                int direction_ev, sides_b;
                if (ta > 0.0) {
                    m0 = mesh_at(g, j, ta, phase0[j], dphi[j], branch);
                    mh = mesh_at(g, j, 0.5 * (ta + 1.0), phase0[j], dphi[j], branch);
                }
                m1 = mesh_node(g, j, 2, branch);
                tb = 1.0;
                h = (1.0 - ta) * step_dt;
                rk4_step(x, v, m0, mh, m1, h, branch, load, amplitude, free_damping, &xb, &vb,
                         &aa);
                /* contact surfaces of this branch, as (sx, sd) with gap >= 0 inside it */
                theta = -1.0;
                sx = 0.0;
                sd = 0.0;
                new_branch = branch;
                if (n_events < MAX_EVENTS_PER_STEP) {
                    int surface_index;
                    int n_surfaces = branch != BRANCH_FREE ? 1 : 2;
                    sub.xa = x; sub.va = v; sub.xb = xb; sub.vb = vb; sub.h = h;
                    sub.ta = ta; sub.tb = 1.0;
                    for (surface_index = 0; surface_index < n_surfaces; ++surface_index) {
                        double cx = 1.0 * branch, cd = 1.0;
                        double t_s;
                        if (branch == BRANCH_FREE) {
                            if (surface_index == 0) {
                                cx = -1.0;
                                cd = -1.0;
                            } else {
                                cx = 1.0;
                                cd = -1.0;
                            }
                        }
                        t_s = first_exit(cx, cd, &sub);
                        if (t_s >= 0.0 && (theta < 0.0 || t_s < theta)) {
                            theta = t_s;
                            sx = cx;
                            sd = cd;
                        }
                    }
                } else if (branch != BRANCH_FREE || STAGE(g, Q_D, j, 0) > 0.0) {
                    flags |= STATUS_EVENT_LIMIT;
                }
                rate = 1.0;
                if (theta >= 0.0) {
                    /* cut the step at the crossing and redo it up to there, then one Newton
                       step on the RK4 solution puts the state on the surface */
                    int newton;
                    tb = ta + theta * (1.0 - ta);
                    for (newton = 0; newton < 2; ++newton) {
                        h = (tb - ta) * step_dt;
                        mh = mesh_at(g, j, 0.5 * (ta + tb), phase0[j], dphi[j], branch);
                        m1 = mesh_at(g, j, tb, phase0[j], dphi[j], branch);
                        rk4_step(x, v, m0, mh, m1, h, branch, load, amplitude, free_damping,
                                 &xb, &vb, &aa);
                        rate = sx * vb - sd * half_backlash_rate(g, j, tb, step_dt);
                        if (newton == 0 && rate != 0.0) {
                            double gg = sx * xb - sd * m1.d;
                            tb = mind(maxd(tb - gg / rate / step_dt, ta), 1.0);
                        }
                    }
                    /* the surface is x = level_sign·D, crossed upwards or downwards */
                    if (branch == BRANCH_DRIVE)
                        new_branch = m1.d > 0.0 ? BRANCH_FREE : BRANCH_BACK;
                    else if (branch == BRANCH_BACK)
                        new_branch = m1.d > 0.0 ? BRANCH_FREE : BRANCH_DRIVE;
                    else
                        new_branch = (sd < 0.0 && sx < 0.0) ? BRANCH_DRIVE : BRANCH_BACK;
                } else {
                    finished = 1;
                }
                /* ---- sections on the sub-step [ta, tb] ---- */
                surface = sx * sd * m1.d; /* x of the contact surface crossed, if any */
                direction_ev = new_branch > branch ? 1 : -1;
                sides_b = 0;
                for (line = 0; line < N_LINES; ++line) {
                    double c = section_level(line, line_single, line_double);
                    int side_b = xb >= c ? 1 : -1;
                    if (theta >= 0.0 && fabs(c - surface) <= 1e-12 * (1.0 + fabs(c)))
                        side_b = direction_ev; /* the crossing is the contact event */
                    sides_b = with_side(sides_b, line, side_b);
                }
                if (recording && (sides_b != sides || v * vb < 0.0)) {
                    /* a line changed side, or x has an extremum: split the sub-step at the
                       extremum into monotone pieces and locate every crossing */
                    double ab = acceleration(xb, vb, m1, branch, load, amplitude, free_damping);
                    double te = 1.0;
                    double x_e;
                    sub.xa = x; sub.va = v; sub.xb = xb; sub.vb = vb; sub.h = h;
                    sub.ta = ta; sub.tb = tb;
                    if (v * vb < 0.0) {
                        double ca, cb, cc;
                        gap_slope_coefficients(1.0, 0.0, &sub, &ca, &cb, &cc);
                        te = unit_quadratic_root(ca, cb, cc);
                    }
                    x_e = hermite(te, x, v, xb, vb, h);
                    for (line = 0; line < N_LINES; ++line) {
                        double c = section_level(line, line_single, line_double);
                        int side_b = side_of(sides_b, line);
                        int side_e = side_b;
                        double lo = 0.0;
                        int s_lo = side_of(sides, line);
                        int piece;
                        if (te < 1.0)
                            side_e = x_e >= c ? 1 : -1;
                        for (piece = 0; piece < 2; ++piece) {
                            double hi = te;
                            int s_hi = side_e;
                            if (piece == 1) {
                                hi = 1.0;
                                s_hi = side_b;
                            }
                            if (hi > lo && s_hi != s_lo) {
                                double g_lo = gap(lo, 1.0, 0.0, c, &sub);
                                double g_hi = gap(hi, 1.0, 0.0, c, &sub);
                                double tc = locate_root(lo, hi, s_lo * maxd(s_lo * g_lo, 0.0),
                                                        s_hi * maxd(s_hi * g_hi, 0.0), 1.0, 0.0,
                                                        c, &sub);
                                double vc = hermite(tc, v, aa, vb, ab, h);
                                double phase = phase0[j] + (ta + tc * (tb - ta)) * dphi[j];
#ifdef C_ENGINE_KEEP_HITS
                                { /* diagnostic: force the hit location to be computed */
                                    volatile double sink = phase + vc;
                                    (void)sink;
                                }
#else
                                (void)vc; /* the hit's phase and v: no buffer to keep them */
                                (void)phase;
#endif
                                record_crossing(line, s_hi, counts);
                            }
                            lo = hi;
                            s_lo = s_hi;
                        }
                    }
                }
                sides = sides_b;
                /* ---- accept the sub-step ---- */
                if (lyapunov) {
                    rk4_tangent(&p00, &p01, &p10, &p11, m0, mh, m1, h, branch, free_damping);
                    if (theta >= 0.0 && rate != 0.0) {
                        /* saltation S = I + (f+ - f-) grad(g)^T / (dg/dt), determinant 1 */
                        double a_minus = acceleration(xb, vb, m1, branch, load, amplitude,
                                                      free_damping);
                        Mesh m_plus = mesh_at(g, j, tb, phase0[j], dphi[j], new_branch);
                        double a_plus = acceleration(xb, vb, m_plus, new_branch, load,
                                                     amplitude, free_damping);
                        double jump = (a_plus - a_minus) * sx / rate;
                        /* S P for the saltation S = [[1, 0], [jump, 1]]: row 0 stays */
                        p10 = jump * p00 + p10;
                        p11 = jump * p01 + p11;
                    }
                }
                x = xb;
                v = vb;
                if (theta >= 0.0) {
                    branch = new_branch;
                    n_events += 1;
                    new_state = contact_state(zj, branch);
                    if (new_state != state) {
                        count_state_entry(new_state, zj, recording, counts);
                        state = new_state;
                    }
                    ta = tb;
                    if (ta >= 1.0)
                        finished = 1;
                }
            }
            if (!quiet)
                side_band(sides, line_single, line_double, &band_lo, &band_hi);
            /* ---- end of the grid step ---- */
            if (!(fabs(x) < divergence_limit && fabs(v) < divergence_limit)) {
                alive = 0;
                break;
            }
        }
        if (!alive) {
            flags |= STATUS_DIVERGED;
            break;
        }
        /* ---- end of mesh period m: strobe point, tangent renormalisation ---- */
        if (recording) {
            strobe[(size_t)mr * 2 + 0] = x;
            strobe[(size_t)mr * 2 + 1] = v;
        }
        if (lyapunov) {
            double w0 = p00 * u0 + p01 * u1;
            double w1 = p10 * u0 + p11 * u1;
            double norm = sqrt(w0 * w0 + w1 * w1);
            u0 = w0;
            u1 = w1;
            if (recording) {
                int slot = mr - (n_record - n_max); /* the last n_max periods' tangent maps */
                log_growth += log(norm);
                if (slot >= 0) {
                    double *dst = monodromy + (size_t)slot * 4;
                    dst[0] = p00;
                    dst[1] = p01;
                    dst[2] = p10;
                    dst[3] = p11;
                }
            }
            u0 /= norm;
            u1 /= norm;
            p00 = 1.0; p01 = 0.0; p10 = 0.0; p11 = 1.0;
        }
    }
    {
        double window = n_record * period;
        *tle_out = log_growth / window;
    }
    for (c_i = 0; c_i < N_COUNTERS; ++c_i)
        counts_out[c_i] = counts[c_i];
    *status_out = flags;
}

/* ---------------------------------------------------------------- entry points */

int c_engine_threads(void)
{
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}

/* Outputs: strobe (P, record, 2), counts (P, 8), counts_at (P, n_max, 8), tle (P,),
   monodromy (P, n_max, 4), status (P,); strobe and monodromy are pre-filled (NaN) by the
   caller and written only where the kernel writes them. */
void c_engine_run(int n_points, const double *points, int n_steps, const double *stage,
                  const double *dphi, const double *phase0, const int *zone, int n_transient,
                  int n_record, int n_max, double free_damping, double line_single,
                  double line_double, double divergence_limit, int lyapunov, double *strobe,
                  int *counts, int *counts_at, double *tle, double *monodromy, int *status)
{
    Grid grid;
    Settings cfg;
    int p;
    grid.stage = stage;
    grid.dphi = dphi;
    grid.phase0 = phase0;
    grid.zone = zone;
    grid.n_steps = n_steps;
    cfg.n_transient = n_transient;
    cfg.n_record = n_record;
    cfg.n_max = n_max;
    cfg.free_damping = free_damping;
    cfg.line_single = line_single;
    cfg.line_double = line_double;
    cfg.divergence_limit = divergence_limit;
#pragma omp parallel for schedule(dynamic, 1)
    for (p = 0; p < n_points; ++p) {
        const double *pt = points + (size_t)p * N_POINT_PARAMS;
        double *st = strobe + (size_t)p * n_record * 2;
        int *cn = counts + (size_t)p * N_COUNTERS;
        int *ca = counts_at + (size_t)p * n_max * N_COUNTERS;
        double *mo = monodromy + (size_t)p * n_max * 4;
        if (lyapunov)
            integrate_point(pt, &grid, &cfg, st, cn, ca, tle + p, mo, status + p, 1);
        else
            integrate_point(pt, &grid, &cfg, st, cn, ca, tle + p, mo, status + p, 0);
    }
}
