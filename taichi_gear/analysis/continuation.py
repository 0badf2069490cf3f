"""Branches of periodic orbits continued in one parameter, and their bifurcations located
on test functions (MODEL.md §10).

A branch is a curve y(s) = (x, v, λ) of solutions of G(y) = Pⁿ(z; λ) − z = 0, with
s its arclength and λ one of ω, F, ε. It is followed by pseudo-arclength continuation
(Keller 1977; Seydel, *Practical Bifurcation and Stability Analysis*, §4.4; the
``PALC`` of BifurcationKit.jl). From a point y with unit tangent t:

* predictor: y + h t;
* corrector: Newton's method on G(y) = 0 together with t·(y − y_pred) = 0. Its 3 × 3
  Jacobian is [[M − I, ∂Pⁿ/∂λ], tᵀ]. M is the kernel's monodromy. ∂Pⁿ/∂λ is a central
  difference, and its two probes run in the same launch as the point itself;
* the new tangent is the null vector of [M − I | ∂Pⁿ/∂λ]: the cross product of its two
  rows, oriented along the old one. A fold (where λ turns back) is passed like any other
  point, and the unstable side is followed;
* the step h grows after easy corrections and is halved after failed ones.

Every branch of a call advances together. One launch evaluates every branch's corrector
point and its finite-difference probes.

Test functions at every point of the branch (MODEL.md §10): period-doubling
det(M + I) = (1 + μ₁)(1 + μ₂), fold the λ-component of the tangent (the branch turns back
in λ), Neimark–Sacker det M − 1 (for a complex pair) and, for each section line L, the
grazing function g_L = x_e − L. At a smooth fold det(M − I) = 0 there too (a multiplier
+1); where the monodromy jumps (the orbit meets a contact line exactly at a zone switch)
the branch can turn at a kink with no multiplier at +1, a non-smooth fold. Where one changes
sign between two points, its root is located on the branch by the Illinois method in the
arclength from the first of the two. Each trial point is corrected onto the branch, and
the search stops when the bracket is narrower than ``tol`` in λ. The located value is the
last Illinois iterate. Its ± is half the final bracket. A grazing root is kept only
where |g_L| there is below GRAZING_ZERO. The nearest extremum to a line can change from
one turning point to another, and g_L then jumps sign without passing through zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from taichi_gear.conventions import COUNTER_COLUMNS, KIND_PERIODIC, SECTION_LINES, SECTIONS
from taichi_gear.params import ModelParams, Numerics, ParameterError

from .classify import code_string, monodromy_matrix, sorted_eigenvalues
from .orbits import NEWTON_TOL, PassRecord
from .period_map import (
    CLOSED,
    CORRECTION,
    STEP_TOL,
    Corrected,
    NewtonIteration,
    PeriodMap,
    StepControl,
    Walks,
    bordered_step,
    correct,
)

#: Corrector iterations per step, at most.
CORRECTOR_ITERATIONS = 8
#: Central-difference step of ∂Pⁿ/∂λ, relative to max(1, |λ|): its truncation error is
#: ~1e-12 and its rounding error ~1e-15/1e-6 = 1e-9. Newton's method only needs the
#: derivative approximately, and the tangent is renormalised at every point.
PARAM_STEP = 1e-6
#: Root-finding iterations per located point, at most.
LOCATE_ITERATIONS = 60
#: A grazing root is a grazing only where |g_L| there is below this.
GRAZING_ZERO = 1e-6
#: A multiplier's root (period-doubling, fold, Neimark–Sacker) is smooth where its test
#: function there is below this; above it the multipliers jumped across the critical value
#: (the monodromy is discontinuous where the orbit meets a contact line exactly at a zone
#: switch), and the point is kept with ``smooth = False``.
SMOOTH_ZERO = 1e-6
#: The names of the test functions, in column order: PD, fold, NS, then grazings.
TEST_FUNCTIONS = ("period-doubling", "fold", "neimark-sacker",
                  *(f"grazing {SECTION_LINES[s]}" for s in SECTIONS))


@dataclass(frozen=True)
class SpecialPoint:
    """A bifurcation located on a branch.

    Attributes:
        kind: ``period-doubling``, ``fold``, ``neimark-sacker`` or ``grazing``.
        line: the grazed line (Ds, -Ds, Dd, -Dd), else ''.
        param: λ at the root; width: the final bracket's width in λ (± width/2).
        z: (2,) the orbit's point at t = 0 there; floquet: (2,) its multipliers.
        code_before, code_after: the branch's codes on either side (in branch order).
        index: the branch point after which it lies.
        smooth: the test function passed through zero; False where it jumped across it
            (a discontinuity of the monodromy: a non-smooth bifurcation).
        note: what the codes do not say (a period-doubling's after-code that is not the
            doubled orbit's, and why; a multiplier's jump), else ''.
    """

    kind: str
    line: str
    param: float
    width: float
    z: np.ndarray
    floquet: np.ndarray
    code_before: str
    code_after: str
    index: int
    smooth: bool = True
    note: str = ""


@dataclass
class Branch:
    """A continued branch of period-n orbits: K points in arclength order.

    Attributes:
        param: the continued parameter; n: the period; fixed: the other two of ω, F, ε.
        values: (K,) λ; z: (K, 2) the orbit's point at t = 0; strobe: (K, n, 2) all its
        strobe points z, …, P^{n−1}(z); floquet: (K, 2) and
        monodromy: (K, 2, 2) the multipliers and the n-period monodromy;
        stable: (K,); code: (K,); grazing: (K, 4) g_L of Ds, −Ds, Dd, −Dd;
        tests: (K, 7) the test functions (TEST_FUNCTIONS);
        arclength: (K,) s.
        special: the located bifurcations; end: why the branch stopped.
    """

    param: str
    n: int
    fixed: dict
    values: np.ndarray
    z: np.ndarray
    strobe: np.ndarray
    floquet: np.ndarray
    monodromy: np.ndarray
    stable: np.ndarray
    code: np.ndarray
    grazing: np.ndarray
    tests: np.ndarray
    arclength: np.ndarray
    tangents: np.ndarray
    special: list = field(default_factory=list)
    end: str = ""


class _Problem(PeriodMap):
    """The period map of one continuation in ``param`` (a PeriodMap over it), with the
    bounds of λ beyond which a corrector iterate fails (it never runs there)."""

    def __init__(self, param: str, fixed: dict, params: ModelParams, numerics: Numerics,
                 tables=None, bounds: tuple = (-np.inf, np.inf)):
        super().__init__((param,), fixed, params, numerics, tables)
        self.bounds = bounds

    def correct(self, y_pred: np.ndarray, normal: np.ndarray, n: np.ndarray,
                tol: float) -> Corrected:
        """Newton's method on Pⁿ(z; λ) = z and normal·(y − y_pred) = 0, for J jobs at once
        (period_map.correct): each iteration is one launch of 3J orbits."""
        tags = np.zeros((y_pred.shape[0], 0), np.int64)
        return correct(self, y_pred, normal, n, tags, tol, CORRECTOR_ITERATIONS)

    def newton_iteration(self, y: np.ndarray, y_pred: np.ndarray, normal: np.ndarray,
                         n: np.ndarray, tags, previous, tol: float) -> NewtonIteration:
        """One Newton iteration for J jobs: one launch of 3J orbits (each y, and λ ± a
        step for ∂Pⁿ/∂λ). A job converges where ‖Pⁿ(z) − z‖ and the constraint are
        within tol, and fails where they are not finite, its system is singular or its
        update leaves the bounds (``tags`` and ``previous`` are not used)."""
        jobs = y.shape[0]
        own = np.arange(jobs)
        step = PARAM_STEP * np.maximum(1.0, np.abs(y[:, 2]))
        trial = np.concatenate([y, y, y])
        trial[jobs + own, 2] += step
        trial[2 * jobs + own, 2] -= step
        probes = PassRecord.empty(3 * jobs, int(n.max()) if jobs else 1)
        self.evaluate(trial, np.concatenate([n, n, n]), np.arange(3 * jobs), probes)
        residual = probes.image[own] - y[:, :2]
        d_param = (probes.image[jobs + own] - probes.image[2 * jobs + own]) / (
            2.0 * step[:, None])
        block = np.concatenate([probes.jacobian[own] - np.eye(2), d_param[:, :, None]],
                               axis=2)
        constraint = np.einsum("ij,ij->i", normal, y - y_pred)
        norm = np.linalg.norm(residual, axis=1)
        ok = (norm <= tol) & (np.abs(constraint) <= tol)
        bad = ~np.isfinite(norm) | ~np.all(np.isfinite(block), axis=(1, 2))
        converged = ok & ~bad
        y = y.copy()
        go = np.nonzero(~ok & ~bad)[0]
        if go.size:
            update, singular = bordered_step(block[go], normal[go], residual[go],
                                             constraint[go])
            bad[go[singular]] = True
            update, go = update[~singular], go[~singular]
            if go.size:
                y[go] += update
                lo, hi = self.bounds
                bad[go[~((y[go, 2] >= lo) & (y[go, 2] <= hi))]] = True
        return NewtonIteration(y, block, probes.subset(own), norm, converged, bad)


def tangent_of(jacobian: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Unit null vectors (J, 3) of the 2 × 3 Jacobians [M − I | ∂Pⁿ/∂λ]: the cross
    product of their rows, turned to point along ``previous``."""
    t = np.cross(jacobian[:, 0], jacobian[:, 1])
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    flip = np.einsum("ij,ij->i", t, previous) < 0
    t[flip] *= -1.0
    return t


def test_functions(monodromy: np.ndarray, grazing: np.ndarray,
                   tangent: np.ndarray) -> np.ndarray:
    """(J, 7) the test functions TEST_FUNCTIONS of orbits with these monodromies (J, 2, 2),
    grazing functions (J, 4) and branch tangents (J, 3)."""
    det_plus = np.linalg.det(monodromy + np.eye(2))
    mu = sorted_eigenvalues(monodromy)
    complex_pair = np.abs(mu[:, 0].imag) > 0
    ns = np.where(complex_pair, np.linalg.det(monodromy) - 1.0, np.nan)
    return np.column_stack([det_plus, tangent[:, 2], ns, grazing])


def smooth_value(kind: str, monodromy: np.ndarray, value: float) -> float:
    """What is zero at a smooth bifurcation of this kind: its test function, and for a
    fold det(M − I) (its test function, the tangent's λ-component, is zero at a kink's
    turning point too, and the located point lies within the tolerance of it)."""
    if kind == "fold":
        return float(np.linalg.det(monodromy - np.eye(2)))
    return value


#: How a branch's step changes (period_map.StepControl): grown after a correction of at
#: most 3 iterations, halved after one of 6 or more.
BRANCH_STEPS = StepControl(iterations=CORRECTOR_ITERATIONS, grow_within=3, shrink_from=6)


class _BranchWalks(Walks):
    """B branches continued together towards λ = ``stop`` (the continuation driver,
    period_map.Walks): each one's last point y, its unit tangent, its points and tangents
    so far; ``direction`` the sign of stop − λ₀ of each, ``lo_hi`` the range of λ."""

    def __init__(self, problem: _Problem, first: Corrected, tangent: np.ndarray, n, steps,
                 ends: tuple, direction: np.ndarray, o):
        super().__init__(problem, BRANCH_STEPS, max(o.tol, STEP_TOL))
        self.settings, self.counting = o, problem.numerics.counting
        self.stop, self.lo_hi, self.direction = ends[0], ends[1:], direction
        self.add_walks(first.converged.copy(), *steps, n)
        self.ends = ["" if ok else "seed did not converge" for ok in first.converged]
        self.y, self.tangent = first.y.copy(), tangent
        self.points = [[_point(first, i, self.counting)] for i in range(len(n))]
        self.tangents = [[tangent[i].copy()] for i in range(len(n))]

    def predict(self, idx):
        """The predictor of the branches idx, and the normal of each one's arclength
        constraint: a step that would pass stop, or leave the range, ends on its edge, λ
        held there (the flag ``past``)."""
        pred = self.y[idx] + self.h[idx, None] * self.tangent[idx]
        normal = self.tangent[idx].copy()
        past = (pred[:, 2] - self.stop) * self.direction[idx] > 0
        pred[past, 2] = self.stop
        lo, hi = self.lo_hi
        below, above = pred[:, 2] < lo, pred[:, 2] > hi
        pred[below, 2], pred[above, 2] = lo, hi
        past |= below | above
        normal[past] = [0.0, 0.0, 1.0]
        return pred, normal, past

    def acceptable(self, walks, it, rows):
        """Which corrected points are kept (their y and tangent then set): not where the
        branch turns too sharply (unless its step was cut back to the stop), nor where the
        corrector went far from its prediction (it has left the branch for another family
        of orbits)."""
        ok = np.ones(walks.size, bool)
        for m, (i, j) in enumerate(zip(walks, rows)):
            new_t = tangent_of(it.jacobian[j:j + 1], self.tangent[i:i + 1])[0]
            if np.dot(new_t, self.tangent[i]) < 0.5 and not self.flag[i]:
                ok[m] = False
            if np.linalg.norm(it.y[j] - self.predicted[i]) > CORRECTION * max(self.h[i],
                                                                            self.h_min[i]):
                ok[m] = False
            if ok[m]:
                self.y[i], self.tangent[i] = it.y[j], new_t
        return ok

    def take_points(self, walks, it, rows):
        for i, j in zip(walks, rows):
            self.points[i].append(_point(it, j, self.counting))
            self.tangents[i].append(self.tangent[i].copy())

    def end_reason(self, i: int) -> str:
        """Why branch i ends at its new point, or "" where it goes on."""
        o, y, points = self.settings, self.y[i], self.points[i]
        (lo, hi), stop = self.lo_hi, self.stop
        if self.flag[i]:
            return "stop" if abs(y[2] - stop) <= abs(stop) * 1e-15 + 1e-300 else "left the range"
        if not lo <= y[2] <= hi:
            return "left the range"
        if len(points) >= o.max_points:
            return "max points"
        if np.max(np.abs(np.linalg.eigvals(points[-1]["monodromy"]))) > o.max_multiplier:
            return "too unstable"
        if _halved(points[-1], int(self.n[i])):
            return "reached an orbit of a shorter period"
        if _closed(points, self.h[i]):
            return "closed"
        return ""


@dataclass(frozen=True)
class ContinuationSettings:
    """How :func:`continue_branches` walks its branches.

    Attributes:
        step, max_step, min_step: the first, largest and smallest arclength steps
            (defaults 1/200, 1/50 and 1e-9 of the span |stop − λ₀|).
        max_points: branch points at most.
        tol: the corrector's tolerance on ‖Pⁿ(z) − z‖ and on the arclength constraint, at
            the first point and the located ones (the points between: STEP_TOL).
        bifurcation_tol: the width in λ to which test-function roots are located.
        bounds: (lo, hi) of λ, leaving which ends a branch (default the span).
        strict: a seed on which Newton's method does not converge is a ParameterError;
            else its branch is None.
        max_multiplier: a branch ends where |μ₁| exceeds this.
        fixed_steps: in a continuation in ω, an automatic step count is fixed for the
            whole branch (that of the smallest ω it may reach), so that Pⁿ is smooth in
            ω; without it each ω takes its own (numerics.steps_for: the ladder's steps
            change Pⁿ by the integration error, ~1e-7, far cheaper over a wide range).
    """

    step: float | None = None
    max_step: float | None = None
    min_step: float | None = None
    max_points: int = 2000
    tol: float = NEWTON_TOL
    bifurcation_tol: float = 1e-9
    bounds: tuple | None = None
    strict: bool = True
    max_multiplier: float = np.inf
    fixed_steps: bool = True


def continue_branches(seeds: np.ndarray, n, stop: float, problem: PeriodMap,
                      settings: ContinuationSettings | None = None, *,
                      on_step=None) -> list[Branch | None]:
    """Continue B branches at once from converged orbits to λ = ``stop``.

    Args:
        seeds: (B, 3) x, v, λ of a point of each branch's orbit at t = 0 (converged,
            e.g. by taichi_gear.analysis.orbits.solve_orbits).
        n: the period of each branch (int or (B,)).
        stop: where to end.
        problem: the period map over the continued parameter λ (one of ω, F, ε), the
            other two fixed, with the model and numerics.
        settings: the steps, tolerances and ends (default ContinuationSettings()).
        on_step: called before each predictor-corrector step of the branches (a progress
            report; an exception it raises stops the continuation).
    """
    o = settings or ContinuationSettings()
    (param,), fixed, numerics = problem.axes, problem.fixed, problem.numerics
    if not o.bifurcation_tol > 0:
        raise ParameterError(f"bifurcation_tol must be > 0, got {o.bifurcation_tol!r}")
    seeds = np.atleast_2d(np.asarray(seeds, dtype=float))
    count = seeds.shape[0]
    n = np.broadcast_to(np.asarray(n), (count,)).astype(np.int64)
    start = seeds[:, 2]
    span = np.abs(stop - start)
    span = np.where(span > 0, span, 1.0)
    lo_hi = o.bounds or (float(min(start.min(), stop)), float(max(start.max(), stop)))
    if param == "omega" and numerics.steps_per_period is None and o.fixed_steps:
        numerics = numerics.replace(steps_per_period=numerics.steps_for(lo_hi[0]))
    margin = 0.05 * (lo_hi[1] - lo_hi[0])
    problem = _Problem(param, fixed, problem.params, numerics, problem.tables,
                       (lo_hi[0] - margin, lo_hi[1] + margin))
    h = np.asarray(o.step if o.step is not None else span / 200, dtype=float) * np.ones(count)
    h_max = np.asarray(o.max_step if o.max_step is not None else span / 50) * np.ones(count)
    h_min = np.asarray(o.min_step if o.min_step is not None else span * 1e-9) * np.ones(count)
    direction = np.sign(stop - start)
    direction[direction == 0] = 1.0
    # the first point: corrected with λ held, for its Jacobian and tangent
    along = np.zeros((count, 3))
    along[:, 2] = 1.0
    first = problem.correct(seeds, along, n, o.tol)
    if o.strict and not np.all(first.converged):
        bad = np.nonzero(~first.converged)[0][0]
        raise ParameterError(f"the seed of branch {bad} at {param} = {start[bad]:g} is not a "
                             f"period-{n[bad]} orbit (Newton's method did not converge)")
    tangent = tangent_of(first.jacobian, along * direction[:, None])
    walks = _BranchWalks(problem, first, tangent, n, (h, h_min, h_max), (stop, *lo_hi),
                         direction, o)
    while walks.active.any():
        if on_step is not None:  # e.g. a progress report, which may stop the work
            on_step()
        walks.step()
    branches = [_branch(param, int(n[i]), fixed, walks.points[i], walks.tangents[i],
                        walks.ends[i]) if first.converged[i] else None for i in range(count)]
    _locate_all(problem, [b for b in branches if b is not None], o.tol, o.bifurcation_tol)
    return branches


#: A period-n branch ends where its orbit repeats after a proper divisor d of n periods to
#: within this: it has come back to the period-doubling it was born at (d = n/2), from the
#: doubled side, or reached an orbit of period d, which it would go on tracing n/d times.
HALVED = 1e-6


def _halved(point: dict, n: int) -> bool:
    """Whether the orbit of a branch point has a period d < n that divides n (to HALVED)."""
    strobe = point["strobe"]
    return any(n % d == 0 and np.linalg.norm(strobe[d] - strobe[0]) <= HALVED
               for d in range(1, n // 2 + 1))


#: Where a branch comes back to an orbit it has passed (another of its strobe points, or
#: its first point), to within period_map.CLOSED of the step: a closed branch, which
#: would otherwise be traced round again and again.


def _closed(points: list, h: float) -> bool:
    """Whether the last point is an orbit the branch passed before: a strobe point other
    than z of a branch point at that λ (the curve of fixed points of Pⁿ joins the n
    copies of one family of orbits), or z itself some points back (the branch retraces
    its way), by interpolation between the branch points on either side; or its first
    point once the branch has moved away from it."""
    if len(points) < 4:
        return False
    last = points[-1]["y"]
    if np.linalg.norm(last - points[0]["y"]) <= CLOSED * h and len(points) > 8:
        return True
    lam = np.array([p["y"][2] for p in points[:-2]])
    lo, hi = lam[:-1], lam[1:]
    segments = np.nonzero(((lo - last[2]) * (hi - last[2]) <= 0) & (lo != hi))[0]
    for k in segments:
        a, b = points[k], points[k + 1]
        w = (last[2] - lam[k]) / (lam[k + 1] - lam[k])
        # its other strobe points; and z itself on points well behind (a branch that
        # turns back at a kink and retraces its way)
        first = 0 if k < len(points) - 6 else 1
        shifted = (1 - w) * a["strobe"][first:] + w * b["strobe"][first:]
        if shifted.size and np.min(np.linalg.norm(shifted - last[:2], axis=1)) <= CLOSED * h:
            return True
    return False


def _point(c, j: int, counting: str = "sections") -> dict:
    """One branch point from a corrected job."""
    rec = c.record
    k = int(np.sum(np.isfinite(rec.strobe[j, :, 0])))
    mono = monodromy_matrix(rec.tangent[j:j + 1, :k], k, first=0)
    pqrs = rec.counts[j, COUNTER_COLUMNS[counting]]
    return {"y": c.y[j].copy(), "monodromy": mono[0], "grazing": rec.nearest[j].copy(),
            "code": code_string(KIND_PERIODIC, k, pqrs), "counts": rec.counts[j].copy(),
            "jacobian": c.jacobian[j].copy(),
            "strobe": np.concatenate([c.y[j:j + 1, :2], rec.strobe[j, :k - 1]])}


def _branch_point(branch: Branch, k: int) -> dict:
    """Point k of a branch in the form of :func:`_point` (its monodromy rebuilt from the
    multipliers is not needed: only λ, z, the grazing values and the multipliers are)."""
    return {"y": np.r_[branch.z[k], branch.values[k]], "grazing": branch.grazing[k],
            "monodromy": branch.monodromy[k]}


def _branch(param, n, fixed, points: list, tangents: list, end: str) -> Branch:
    ys = np.array([p["y"] for p in points])
    mono = np.array([p["monodromy"] for p in points])
    grazing = np.array([p["grazing"] for p in points])
    floquet = sorted_eigenvalues(mono)
    step = np.linalg.norm(np.diff(ys, axis=0), axis=1)
    return Branch(param=param, n=n, fixed=dict(fixed), values=ys[:, 2], z=ys[:, :2],
                  strobe=np.array([p["strobe"] for p in points]), floquet=floquet,
                  monodromy=mono, stable=np.abs(floquet[:, 0]) < 1.0,
                  code=np.array([p["code"] for p in points], dtype=object), grazing=grazing,
                  tests=test_functions(mono, grazing, np.array(tangents)),
                  arclength=np.r_[0.0, np.cumsum(step)], tangents=np.array(tangents), end=end)


def _locate_all(problem: _Problem, branches: list[Branch], tol: float,
                bifurcation_tol: float) -> None:
    """Locate every sign change of every test function of every branch, all together."""
    jobs = []  # (branch, index a, column, y_a, t_a, s_b, g_a, g_b)
    for b, branch in enumerate(branches):
        tests = branch.tests
        for k in range(len(branch.values) - 1):
            for col in range(tests.shape[1]):
                ga, gb = tests[k, col], tests[k + 1, col]
                if np.isfinite(ga) and np.isfinite(gb) and ga * gb < 0:
                    ya = np.r_[branch.z[k], branch.values[k]]
                    yb = np.r_[branch.z[k + 1], branch.values[k + 1]]
                    ta = branch.tangents[k]
                    jobs.append([b, k, col, ya, ta, float(np.dot(yb - ya, ta)), ga, gb])
    if not jobs:
        return
    count = len(jobs)
    lo = np.zeros(count)
    hi = np.array([j[5] for j in jobs])
    g_lo = np.array([j[6] for j in jobs])
    g_hi = np.array([j[7] for j in jobs])
    lam_lo = np.array([j[3][2] for j in jobs])
    lam_hi = np.array([branches[j[0]].values[j[1] + 1] for j in jobs])
    side = np.zeros(count, np.int8)  # Illinois: which end was kept last time
    best = [None] * count
    open_ = np.abs(lam_hi - lam_lo) > bifurcation_tol
    ya = np.array([j[3] for j in jobs])
    ta = np.array([j[4] for j in jobs])
    cols = np.array([j[2] for j in jobs])
    n = np.array([branches[j[0]].n for j in jobs])
    for _ in range(LOCATE_ITERATIONS):
        idx = np.nonzero(open_)[0]
        if idx.size == 0:
            break
        sigma = (lo[idx] * g_hi[idx] - hi[idx] * g_lo[idx]) / (g_hi[idx] - g_lo[idx])
        pred = ya[idx] + sigma[:, None] * ta[idx]
        got = problem.correct(pred, ta[idx], n[idx], tol)
        for j, i in enumerate(idx):
            reach = max(abs(sigma[j]), abs(hi[i]), abs(lo[i]))  # the step from point a
            far = np.linalg.norm(got.y[j] - pred[j]) > CORRECTION * reach + tol
            if not got.converged[j] or far:  # at a kink of the branch: the bracket stays
                open_[i] = False
                continue
            pt = _point(got, j, problem.numerics.counting)
            pt["tangent"] = tangent_of(pt["jacobian"][None], ta[i][None])[0]
            g = test_functions(pt["monodromy"][None], pt["grazing"][None],
                               pt["tangent"][None])[0, cols[i]]
            best[i] = pt
            if g * g_lo[i] > 0:
                lo[i], g_lo[i], lam_lo[i] = sigma[j], g, pt["y"][2]
                if side[i] == -1:
                    g_hi[i] *= 0.5
                side[i] = -1
            else:
                hi[i], g_hi[i], lam_hi[i] = sigma[j], g, pt["y"][2]
                if side[i] == 1:
                    g_lo[i] *= 0.5
                side[i] = 1
            if abs(lam_hi[i] - lam_lo[i]) <= bifurcation_tol or g == 0.0:
                open_[i] = False
    for i, (b, k, col, *_rest) in enumerate(jobs):
        pt = best[i]
        if pt is None:  # no trial point converged: the bracket is the two branch points
            pt = {**_branch_point(branches[b], k), "tangent": ta[i]}
        name = TEST_FUNCTIONS[col]
        kind, line = (("grazing", name.split()[1]) if name.startswith("grazing")
                      else (name, ""))
        value = test_functions(pt["monodromy"][None], pt["grazing"][None],
                               pt["tangent"][None])[0, col]
        if kind == "grazing" and abs(value) > GRAZING_ZERO:
            continue  # the nearest extremum changed: a jump of g, not a root
        value = smooth_value(kind, pt["monodromy"], value)
        branch = branches[b]
        branch.special.append(SpecialPoint(
            kind=kind, line=line, param=float(pt["y"][2]),
            width=float(abs(lam_hi[i] - lam_lo[i])), z=pt["y"][:2].copy(),
            floquet=sorted_eigenvalues(pt["monodromy"][None])[0],
            code_before=str(branch.code[k]), code_after=str(branch.code[k + 1]), index=k,
            smooth=bool(abs(value) <= SMOOTH_ZERO)))
    for branch in branches:
        branch.special.sort(key=lambda p: (p.index, abs(p.param - branch.values[p.index])))
