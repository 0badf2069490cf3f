"""Curves of codimension-one bifurcations across a plane of two of ω, F, ε (MODEL.md §10).

A curve is a one-parameter family y(s) = (x, v, λ₁, λ₂) of solutions of the extended
system

    G(y) = [ Pⁿ(z; λ) − z ;  τ(z; λ) ] = 0,

with τ the test function of the curve's kind: det(M + I) for a period-doubling (a
multiplier −1), det(M − I) for a fold (a multiplier +1), g_L = x_e − L for a grazing of
the line L (the turning point of x nearest L reaches it). It is followed by
pseudo-arclength continuation in the scaled coordinates u = y / S, S = (1, 1, span₁,
span₂), so that the two parameters weigh alike whatever their ranges:

* predictor u + h t;
* corrector: Newton's method on G(y) = 0 together with t·(u − u_pred) = 0, a 4 × 4
  system. Its Jacobian DG has M − I (the kernel's monodromy) in its first two rows and
  columns; every other entry is a forward difference, from probes at y + δ e_k of the
  four coordinates. The point and its four probes run in one launch, for every curve at
  once;
* the new tangent is the null vector of the 3 × 4 DG (scaled), along the old one;
* the step grows after easy corrections and is halved after failed ones.

A curve ends at the plane's border (its last point solved on the border exactly), where
the corrector fails at the least step, where it closes on itself, after ``max_points``,
where its orbit becomes too unstable, or at a codimension-two point of a multiplier
curve: where the other multiplier reaches the unit circle too.

Seeds come from a behaviour map (:func:`map_seeds`): where two neighbouring cells differ
in code and one of them is periodic, its orbit is solved by Newton shooting and solved
again at the neighbour's parameters; a test function that changes sign between the two
is a seed, corrected onto its curve with the row's (or column's) parameter held. Seeds on
a curve already traced are merged into it (:func:`trace_from_seeds`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from taichi_gear.conventions import COUNTER_COLUMNS, KIND_PERIODIC, SECTION_LINES, SECTIONS
from taichi_gear.params import ModelParams, Numerics, ParameterError

from .classify import code_string, sorted_eigenvalues
from .orbits import PassRecord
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
    put_rows,
)
from .period_map import correct as correct_jobs

#: The kinds of curve, by the test function that is zero on them.
CURVE_KINDS = ("period-doubling", "fold", "grazing")
#: The section lines a grazing curve may touch, by name, and their column in the kernel's
#: grazing records (Ds, −Ds, Dd, −Dd).
LINES = tuple(SECTION_LINES[s] for s in SECTIONS)
#: Forward-difference step of DG, relative to max(1, |y_k|): its truncation error ~1e-6
#: and rounding error ~1e-15/1e-7 = 1e-8 relative only slow Newton's convergence a
#: little (the residual itself is exact), at half the probes of central differences.
PROBE_STEP = 1e-7
#: Corrector iterations per step, at most.
CORRECTOR_ITERATIONS = 10
#: The corrector's tolerance on ‖Pⁿ(z) − z‖, |τ| and the arclength constraint at a seed
#: and a crossing; the points between are solved to period_map.STEP_TOL (they carry the
#: curve drawn, and a crossing is solved to CURVE_TOL from them). A corrected point
#: farther than period_map.CORRECTION steps from its prediction is refused, and a curve
#: closes where it comes back within period_map.CLOSED of the step to its first point.
CURVE_TOL = 1e-10
#: First, largest and least arclength steps in the scaled coordinates.
FIRST_STEP, MAX_STEP, MIN_STEP = 0.01, 0.06, 1e-4
#: A curve ends where its orbit's largest multiplier exceeds this in modulus.
MAX_MULTIPLIER = 100.0
#: A walk has stalled, and ends there, after this many points in a row at steps below
#: STALL_STEP: the corrector converges only at steps near the least (where Pⁿ is nearly
#: nonsmooth: an orbit about to graze), and going on would cost hundreds of launches for
#: a few cells of curve.
STALL_POINTS, STALL_STEP = 25, 10 * MIN_STEP
#: How far outside the plane (a share of its spans) a corrector iterate may go.
NEAR = 0.05
#: Points of one curve at most.
MAX_CURVE_POINTS = 400


@dataclass(frozen=True)
class CurveSeed:
    """A point of a bifurcation curve: its kind, line (grazing only), period, the point
    y = (x, v, λ₁, λ₂), the codes on either side (of the orbits just off the curve, from
    a map: curve_seeds.orbit_sides) and those of the map's two cells it was found between
    ('' where it was not found from a map)."""

    kind: str
    line: str
    n: int
    y: np.ndarray
    code_before: str
    code_after: str
    cell_before: str = ""
    cell_after: str = ""


@dataclass
class Curve:
    """A traced bifurcation curve: K points in order along it.

    Attributes:
        axes: the two parameters (λ₁, λ₂); fixed: the third of ω, F, ε.
        kind, line, n: the curve's kind (CURVE_KINDS), the line of a grazing, the period of
            its orbit. code_before, code_after: the codes either side at its seed (of the
            orbits just off the curve: the curve's orbit before; after, the same orbit, or
            past a period-doubling the doubled orbit). cell_before, cell_after: the codes
            of the map's two cells its seed was found between.
        y: (K, 4) x, v of the orbit's point at t = 0, then λ₁, λ₂.
        floquet: (K, 2) the orbit's multipliers, largest modulus first; stable: (K,)
            whether the point is a bifurcation of an attractor (a grazing's orbit stable;
            on a multiplier curve, the other multiplier inside the unit circle).
        code: (K,) the orbit's code; ends: why each end stopped (first end, last end).
        checked: (K,) int8 or None: 1 where the segment from the point to the next was
            checked within POLYLINE_TOL of the curve, 0 where not (across a corner, or the
            last point), -1 not known (analysis.polylines.refine_polylines; None: not
            refined).
    """

    axes: tuple
    fixed: dict
    kind: str
    line: str
    n: int
    code_before: str
    code_after: str
    y: np.ndarray
    floquet: np.ndarray
    stable: np.ndarray
    code: np.ndarray
    ends: tuple = ("", "")
    id: int = -1
    cell_before: str = ""
    cell_after: str = ""
    checked: np.ndarray | None = None

    def values(self, axis: str) -> np.ndarray:
        """The curve's values of ``axis`` (one of its two parameters)."""
        return self.y[:, 2 + self.axes.index(axis)]

    @property
    def label(self) -> str:
        return self.kind + (f" {self.line}" if self.line else "")


class Plane(PeriodMap):
    """The period map over a plane of two of ω, F, ε (a PeriodMap over both): its axes,
    their box, the third parameter's value, the model and numerics. Each point runs at the steps per period of
    its own ω, as the map's cells do (unless the numerics fix them): Pⁿ is smooth in ω
    between the few ω where Numerics.steps_for changes S, and jumps there by the
    integrator's error (~1e-7), which moves a curve by as much. One grid for the whole
    plane, that of its smallest ω, would make Pⁿ smooth everywhere, at up to three times
    the steps where the curves are (768 at ω = 0.2 against 256 from ω = 0.49 on)."""

    def __init__(self, axes: tuple, box: tuple, fixed: dict, params: ModelParams,
                 numerics: Numerics, tables=None):
        if len(axes) != 2 or axes[0] == axes[1] or not set(axes) <= {"omega", "F", "eps"}:
            raise ParameterError(f"a plane needs two different ones of omega, F, eps, got "
                                 f"{axes!r}")
        super().__init__(axes, fixed, params, numerics, tables)
        self.lo = np.array([min(b) for b in box], dtype=float)
        self.hi = np.array([max(b) for b in box], dtype=float)
        span = self.hi - self.lo
        self.scale = np.r_[1.0, 1.0, np.where(span > 0, span, 1.0)]

    def newton_iteration(self, y, y_pred, normal, n, tags, previous, tol) -> NewtonIteration:
        """One Newton iteration of corrector jobs on the curves' extended system (the
        module's newton_iteration)."""
        return newton_iteration(self, y, y_pred, normal, n, tags, previous, tol)

    def inside(self, y: np.ndarray) -> np.ndarray:
        """(J,) whether each point's parameters lie in the box."""
        return np.all((y[:, 2:] >= self.lo) & (y[:, 2:] <= self.hi), axis=1)

    def near(self, y: np.ndarray) -> np.ndarray:
        """(J,) whether each point lies within NEAR of the box (a share of its spans) and
        its state is finite: where a corrector iterate may go."""
        margin = NEAR * (self.hi - self.lo)
        ok = np.all((y[:, 2:] >= self.lo - margin) & (y[:, 2:] <= self.hi + margin), axis=1)
        ok &= np.all(np.isfinite(y), axis=1)
        if "omega" in self.axes:
            ok &= y[:, 2 + self.axes.index("omega")] > 0
        return ok


def curve_tags(items) -> tuple:
    """The CURVE_KINDS and LINES indices (arrays) of curves or seeds (their kind, line)."""
    return (np.array([CURVE_KINDS.index(c.kind) for c in items], np.int64),
            np.array([LINES.index(c.line) if c.line else 0 for c in items], np.int64))


def test_value(record: PassRecord, rows: np.ndarray, kinds: np.ndarray,
               lines: np.ndarray) -> np.ndarray:
    """τ of each row's curve kind (CURVE_KINDS index) from one evaluation of Pⁿ."""
    return kind_test_value(record.jacobian[rows], record.nearest[rows], kinds, lines)


def kind_test_value(monodromy: np.ndarray, grazing: np.ndarray, kinds: np.ndarray,
                    lines: np.ndarray) -> np.ndarray:
    """τ of each curve kind (CURVE_KINDS index) from the monodromy M (J, 2, 2) of Pⁿ and
    the grazing test functions (J, 4) of the lines."""
    eye = np.eye(2)
    with np.errstate(invalid="ignore"):  # NaN where the evaluation diverged
        det_plus = np.linalg.det(monodromy + eye)
        det_minus = np.linalg.det(monodromy - eye)
    graze = grazing[np.arange(len(kinds)), np.clip(lines, 0, 3)]
    return np.select([kinds == 0, kinds == 1], [det_plus, det_minus], graze)


def newton_iteration(plane: Plane, y: np.ndarray, y_pred: np.ndarray, normal: np.ndarray,
                     n: np.ndarray, tags: np.ndarray, previous: np.ndarray,
                     tol: float) -> NewtonIteration:
    """One Newton iteration on G(y) = 0 and normal·(y − y_pred) = 0 for J jobs (tags: the
    curve kind and line of each, columns of CURVE_KINDS and LINES): one launch of 5J
    orbits (each y and its probes y + δ e_k). A job fails where its residual is not
    finite or larger than ``previous`` (it is not converging), where its system is
    singular, or where its update leaves the plane's surroundings."""
    kinds, lines = tags[:, 0], tags[:, 1]
    jobs = y.shape[0]
    own = np.arange(jobs)
    delta = PROBE_STEP * np.maximum(1.0, np.abs(y))
    trial = np.tile(y, (5, 1))
    for k in range(4):
        trial[(1 + k) * jobs + own, k] += delta[:, k]
    probes = PassRecord.empty(5 * jobs, int(n.max()) if jobs else 1)
    n5, kinds5, lines5 = (np.tile(a, 5) for a in (n, kinds, lines))
    plane.evaluate(trial, n5, np.arange(5 * jobs), probes)
    tau = [test_value(probes, b * jobs + own, kinds5[own], lines5[own]) for b in range(5)]
    block = np.empty((jobs, 3, 4))
    block[:, :2, :2] = probes.jacobian[own] - np.eye(2)
    for k in range(4):
        probe = (1 + k) * jobs + own
        if k >= 2:
            block[:, :2, k] = (probes.image[probe] - probes.image[own]) / delta[:, k, None]
        block[:, 2, k] = (tau[1 + k] - tau[0]) / delta[:, k]
    residual = np.concatenate([probes.image[own] - y[:, :2], tau[0][:, None]], axis=1)
    constraint = np.einsum("ij,ij->i", normal, y - y_pred)
    size = np.max(np.abs(residual), axis=1)
    ok = (size <= tol) & (np.abs(constraint) <= tol)
    bad = ~np.all(np.isfinite(residual), axis=1) | ~np.all(np.isfinite(block), axis=(1, 2))
    bad |= ~ok & (size > previous)
    converged = ok & ~bad
    y = y.copy()
    go = np.nonzero(~ok & ~bad)[0]
    if go.size:
        update, singular = bordered_step(block[go], normal[go], residual[go], constraint[go])
        bad[go[singular]] = True
        update, go = update[~singular], go[~singular]
        if go.size:
            y[go] += update
            bad[go[~plane.near(y[go])]] = True  # it never runs far outside the plane
    return NewtonIteration(y, block, probes.subset(own), size, converged, bad)


def correct(plane: Plane, y_pred: np.ndarray, normal: np.ndarray, n: np.ndarray,
            kinds: np.ndarray, lines: np.ndarray, tol: float = CURVE_TOL) -> Corrected:
    """Newton's method on G(y) = 0 and normal·(y − y_pred) = 0 for J jobs at once, from
    y_pred: at most CORRECTOR_ITERATIONS of :func:`newton_iteration`, each one launch for
    the jobs still going (period_map.correct)."""
    return correct_jobs(plane, y_pred, normal, n, np.column_stack([kinds, lines]), tol,
                        CORRECTOR_ITERATIONS)


def scaled_tangent(plane: Plane, jacobian: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Unit null vectors (J, 4) of the 3 × 4 DG in the scaled coordinates, along
    ``previous`` (scaled too)."""
    scaled = jacobian * plane.scale[None, None, :]
    t = np.linalg.svd(scaled)[2][:, -1, :]
    flip = np.einsum("ij,ij->i", t, previous) < 0
    t[flip] *= -1.0
    return t


def _code(record: PassRecord, j: int, n: int, counting: str) -> str:
    return code_string(KIND_PERIODIC, n, record.counts[j, COUNTER_COLUMNS[counting]])


def _seen(kind: str, mu: np.ndarray) -> bool:
    """Whether a curve point is a bifurcation of an attractor, one a map can show: on a
    multiplier curve, the other multiplier inside the unit circle (the orbit is stable on
    one side); on a grazing curve, the orbit stable."""
    if kind == "grazing":
        return bool(abs(mu[0]) < 1.0)
    target = -1.0 if kind == "period-doubling" else 1.0
    return bool(abs(mu[np.argmax(np.abs(mu - target))]) < 1.0)


def _other_multiplier_crossed(kind: int, mu: np.ndarray) -> bool:
    """On a multiplier curve (one multiplier at −1 or +1), whether the other has reached
    the unit circle: a codimension-two point."""
    if kind == 2:
        return False
    target = -1.0 if kind == 0 else 1.0
    other = mu[np.argmax(np.abs(mu - target))]
    return bool(abs(other) >= 1.0 - 1e-9)


#: How a curve's step changes (period_map.StepControl): grown after a correction of at
#: most 4 iterations; refused ones halve it.
CURVE_STEPS = StepControl(iterations=CORRECTOR_ITERATIONS, grow_within=4)


class CurveTracer(Walks):
    """Walks along curves, both ways from each seed, all advanced together (the
    continuation driver, period_map.Walks, in the scaled coordinates u = y / S).

    :meth:`start` corrects seeds onto their curves (one corrector call for all of them)
    and gives each two walks; :meth:`step` takes one Newton iteration of every walk that
    goes on, whatever its seed's period, kind or start: one launch for all. Seeds may be
    started at any step, so that a caller keeps the walks' launches full
    (:mod:`.curve_seeds`). Seed k's walks are 2k (along its first tangent) and 2k + 1
    (against it); a walk's tags are its curve's kind and line (CURVE_KINDS, LINES)."""

    def __init__(self, plane: Plane, max_points: int = MAX_CURVE_POINTS):
        super().__init__(plane, CURVE_STEPS, STEP_TOL, tag_width=2)
        self.plane, self.max_points = plane, max_points
        self.seeds: list = []
        self.u = np.empty((0, 4))
        self.t = np.empty((0, 4))
        self.points: list = []  # per walk: [(y, μ, code), …]
        self.taken = np.empty(0, bool)  # per seed: its curve given out, or dropped
        self.creeping = np.empty(0, np.int64)  # points in a row at steps below STALL_STEP

    # ------------------------------------------------------------------ seeds
    def start(self, seeds: list) -> np.ndarray:
        """Correct the seeds onto their curves, with λ₂ held (λ₁ where that fails: a
        curve along λ₂ = const cannot be solved with λ₂ held), and start two walks from
        each that converged; returns (len(seeds),) the started seeds' numbers (−1 for
        those that did not converge)."""
        number = np.full(len(seeds), -1, np.int64)
        if not seeds:
            return number
        plane = self.plane
        y0 = np.array([s.y for s in seeds], dtype=float)
        n = np.array([s.n for s in seeds], np.int64)
        kinds, lines = curve_tags(seeds)
        along = np.zeros((len(seeds), 4))
        along[:, 3] = 1.0
        first = correct(plane, y0, along, n, kinds, lines)
        again = np.nonzero(~first.converged)[0]
        if again.size:
            across = np.zeros((again.size, 4))
            across[:, 2] = 1.0
            retry = correct(plane, y0[again], across, n[again], kinds[again], lines[again])
            for name in ("y", "converged", "iterations", "jacobian"):
                getattr(first, name)[again] = getattr(retry, name)
            put_rows(first.record, again, retry.record)
        keep = np.nonzero(first.converged)[0]
        if keep.size == 0:
            return number
        t0 = scaled_tangent(plane, first.jacobian[keep],
                            np.tile([0, 0, 1.0, 0], (keep.size, 1)))
        mu0 = sorted_eigenvalues(first.record.jacobian[keep])
        counting = plane.numerics.counting
        number[keep] = len(self.seeds) + np.arange(keep.size)
        for j, i in enumerate(keep):
            start = (first.y[i].copy(), mu0[j], _code(first.record, i, int(n[i]), counting))
            self.seeds.append(seeds[i])
            self.points += [[start], [start]]
        twice = np.repeat(keep, 2)
        self.u = np.concatenate([self.u, first.y[twice] / plane.scale])
        signs = np.tile([1.0, -1.0], keep.size)[:, None]
        self.t = np.concatenate([self.t, np.repeat(t0, 2, axis=0) * signs])
        self.taken = np.concatenate([self.taken, np.zeros(keep.size, bool)])
        self.creeping = np.concatenate([self.creeping, np.zeros(twice.size, np.int64)])
        self.add_walks(np.ones(twice.size, bool), FIRST_STEP, MIN_STEP, MAX_STEP, n[twice],
                       np.column_stack([kinds[twice], lines[twice]]))
        return number

    @property
    def walking(self) -> np.ndarray:
        """The numbers of the seeds with a walk that goes on."""
        return np.nonzero(self.active.reshape(-1, 2).any(axis=1))[0]

    def finished(self) -> np.ndarray:
        """The numbers of the seeds whose two walks have ended, not yet taken."""
        ended = ~self.active.reshape(-1, 2).any(axis=1)
        return np.nonzero(ended & ~self.taken)[0]

    def polyline(self, k: int) -> np.ndarray:
        """(K, 4) the points of seed k's curve so far, in order along it."""
        points = self.points[2 * k + 1][::-1] + self.points[2 * k][1:]
        return np.array([p[0] for p in points])

    def drop(self, k: int) -> None:
        """Stop seed k's walks and give out nothing for it (its curve is another's)."""
        self.active[2 * k:2 * k + 2] = False
        self.taken[k] = True

    def take(self, k: int) -> Curve:
        """Seed k's curve (its walks ended), given out once."""
        self.taken[k] = True
        seed, w = self.seeds[k], 2 * k
        points = self.points[w + 1][::-1] + self.points[w][1:]
        return Curve(axes=self.plane.axes, fixed=self.plane.fixed, kind=seed.kind,
                     line=seed.line, n=seed.n, code_before=seed.code_before,
                     code_after=seed.code_after, cell_before=seed.cell_before,
                     cell_after=seed.cell_after, y=np.array([p[0] for p in points]),
                     floquet=np.array([p[1] for p in points]),
                     stable=np.array([_seen(seed.kind, p[1]) for p in points]),
                     code=np.array([p[2] for p in points], dtype=object),
                     ends=(self.ends[w + 1], self.ends[w]))

    # ------------------------------------------------------------------ the walks
    def acceptable(self, walks: np.ndarray, it: NewtonIteration, rows: np.ndarray):
        """Which solved corrections are the next point of their walks (near their
        predictor, and turning by less than 60°), their u and tangent then set."""
        plane = self.plane
        t = scaled_tangent(plane, it.jacobian[rows], self.t[walks])
        u = it.y[rows] / plane.scale
        jump = np.linalg.norm(u - self.predicted[walks] / plane.scale, axis=1)
        ok = jump <= CORRECTION * self.h[walks]
        ok &= self.flag[walks] | (np.einsum("ij,ij->i", t, self.t[walks]) >= 0.5)
        self.u[walks[ok]], self.t[walks[ok]] = u[ok], t[ok]
        return ok

    def take_points(self, walks: np.ndarray, it: NewtonIteration, rows: np.ndarray) -> None:
        """Each walk's accepted point (y, μ, code), and how many in a row came at a step
        below STALL_STEP."""
        mu = sorted_eigenvalues(it.record.jacobian[rows])
        counting = self.plane.numerics.counting
        for m, (i, j) in enumerate(zip(walks, rows)):
            self.points[i].append((it.y[j].copy(), mu[m],
                                   _code(it.record, j, int(self.n[i]), counting)))
            self.creeping[i] = self.creeping[i] + 1 if self.h[i] < STALL_STEP else 0

    def predict(self, idx: np.ndarray):
        """Predictors (y) and arclength normals (in y) of the walks idx; a step that leaves
        the box is cut back onto its border and solved there, that parameter held (the
        flag ``border``)."""
        plane = self.plane
        here = self.u[idx] * plane.scale
        y_pred = (self.u[idx] + self.h[idx, None] * self.t[idx]) * plane.scale
        normal = self.t[idx] / plane.scale
        border = np.zeros(idx.size, bool)
        for k in range(2):
            for edge, out in ((plane.lo[k], y_pred[:, 2 + k] < plane.lo[k]),
                              (plane.hi[k], y_pred[:, 2 + k] > plane.hi[k])):
                step = y_pred[out] - here[out]
                share = (edge - here[out, 2 + k]) / step[:, 2 + k]
                y_pred[out] = here[out] + share[:, None] * step
                y_pred[out, 2 + k] = edge
                normal[out] = 0.0
                normal[out, 2 + k] = 1.0
                border |= out
        return y_pred, normal, border

    def end_reason(self, i: int) -> str:
        mu = self.points[i][-1][1]
        if self.flag[i]:
            return "border"
        if np.abs(mu[0]) > MAX_MULTIPLIER:
            return "too unstable"
        if _other_multiplier_crossed(int(self.tags[i, 0]), mu):
            return "codimension two"
        if len(self.points[i]) >= self.max_points:
            return "max points"
        if self.creeping[i] >= STALL_POINTS:
            return "stalled"
        return ""

    def close(self, idx: np.ndarray) -> None:
        """End both walks of a seed when one comes back to the seed: the curve is
        closed."""
        for i in idx:
            points = self.points[i]
            if not self.active[i] or len(points) <= 8:
                continue
            gap = np.linalg.norm((points[-1][0] - points[0][0]) / self.plane.scale)
            if gap <= max(CLOSED * self.h[i], 2 * MIN_STEP):
                twin = i ^ 1
                self.active[i] = self.active[twin] = False
                self.ends[i], self.ends[twin] = "closed", "closed"
                self.points[twin] = self.points[twin][:1]


def crossing(plane: Plane, curve: Curve, axis: str, value: float,
             tol: float = CURVE_TOL) -> np.ndarray | None:
    """The point y (4,) where ``curve`` first crosses ``axis`` = ``value`` along it, solved
    on the extended system with that parameter held (not interpolated); None if it does
    not (:func:`crossings` gives every crossing, with its error)."""
    found = crossings(plane, [curve], axis, value, tol, bracket=False)
    return found[0].y if found else None


#: Two solved crossings of one curve closer than this (scaled units) are one.
SAME_CROSSING = 1e-7


#: A crossing's bracket: the half-widths tried, in multiples of the larger of its Newton
#: estimate and BRACKET_FLOOR of the other parameter's span; the least over which the
#: curve's test function, on the orbit solved at each end, changes sign is the bracket.
BRACKET_FACTORS = (2.0, 10.0, 100.0, 1e3, 1e4)
BRACKET_FLOOR = 1e-12
#: The orbits at a bracket's ends are solved to this (Newton reaches the rounding of Pⁿ),
#: and a test function's sign counts where |τ| exceeds TAU_SIGNIFICANT: over thirty times
#: the spread of τ at a crossing over orbits solved from 20 starts (3e-14; NUMERICS.md,
#: "Where a curve crosses a value").
BRACKET_TOL = 1e-13
TAU_SIGNIFICANT = 1e-12
#: An end's orbit farther than this from the crossing's state is another orbit, and a τ
#: larger than TAU_JUMP there has jumped, not crossed zero: the nearest turning point to a
#: line switched (continuation.GRAZING_ZERO), or the monodromy jumped at a corner of the
#: flow (continuation.SMOOTH_ZERO).
SAME_BRANCH = 1e-5
TAU_JUMP = 1e-6


@dataclass(frozen=True)
class Crossing:
    """Where a curve crosses ``axis`` = ``value``: the point y = (x, v, λ₁, λ₂) of the
    curve's extended system with that parameter held; ``error``: the size of one more
    Newton step from y in the other parameter (the root's error, to first order, an
    estimate); ``bracket``: the half-width δ of an interval [λ − δ, λ + δ] of the other
    parameter at whose ends the curve's test function has opposite signs (its root lies
    inside; :func:`brackets`), NaN where none was found."""

    curve: Curve
    axis: str
    value: float
    y: np.ndarray
    error: float
    bracket: float = float("nan")

    @property
    def other(self) -> str:
        """The parameter the crossing gives (the curve's other axis)."""
        return self.curve.axes[1 - self.curve.axes.index(self.axis)]

    @property
    def at(self) -> float:
        """The other parameter's value at the crossing."""
        return float(self.y[2 + self.curve.axes.index(self.other)])


def crossings(plane: Plane, curves: list, axis: str, value: float,
              tol: float = CURVE_TOL, bracket: bool = True) -> list:
    """Every crossing of ``axis`` = ``value`` by each of ``curves`` (Crossing, in the
    curves' order and along each): each segment of a curve's polyline whose ends lie on
    either side of the value (or on it) gives a first guess, interpolated; the guesses of
    all curves are solved together on the extended system with the parameter held (one
    corrector call: a launch an iteration), to ``tol``; two that reach one point are one.
    The error of each is one more Newton step from it (one launch for all); with
    ``bracket``, each is bracketed too (:func:`brackets`)."""
    if axis not in plane.axes:
        raise ParameterError(f"a crossing of {axis} on the {plane.axes[0]} × "
                             f"{plane.axes[1]} plane: give one of {', '.join(plane.axes)}")
    k = plane.axes.index(axis)
    owners, guesses = [], []
    for c, curve in enumerate(curves):
        values = curve.y[:, 2 + k]
        for i in np.nonzero((values[:-1] - value) * (values[1:] - value) <= 0)[0]:
            span = values[i + 1] - values[i]
            w = (value - values[i]) / span if span != 0 else 0.0
            guess = (1 - w) * curve.y[i] + w * curve.y[i + 1]
            guess[2 + k] = value
            owners.append(c)
            guesses.append(guess)
    if not guesses:
        return []
    owners, y_pred = np.array(owners), np.array(guesses)
    normal = np.zeros_like(y_pred)
    normal[:, 2 + k] = 1.0
    n = np.array([curves[c].n for c in owners], np.int64)
    kinds, lines = curve_tags([curves[c] for c in owners])
    got = correct(plane, y_pred, normal, n, kinds, lines, tol)
    keep = np.nonzero(got.converged)[0]
    if keep.size == 0:
        return []
    y = got.y[keep]
    again = newton_iteration(plane, y, y, normal[keep], n[keep],
                             np.column_stack([kinds[keep], lines[keep]]),
                             np.full(keep.size, np.inf), 0.0)
    error = np.abs(again.y[:, 2 + (1 - k)] - y[:, 2 + (1 - k)])
    error[again.failed] = np.nan
    found: list = []
    for j, i in enumerate(keep):
        curve = curves[owners[i]]
        if any(f.curve is curve and np.linalg.norm((f.y - y[j]) / plane.scale) <
               SAME_CROSSING for f in found):
            continue
        found.append(Crossing(curve, axis, float(value), y[j].copy(), float(error[j])))
    if not bracket:
        return found
    width = brackets(plane, found)
    return [replace(c, bracket=float(b)) for c, b in zip(found, width)]


def brackets(plane: Plane, found: list) -> np.ndarray:
    """(C,) each crossing's bracket: the least half-width δ of BRACKET_FACTORS over which
    the curve's test function τ changes sign, the parameter held at the crossing's value
    and the other at λ ± δ, each end's orbit solved by Newton shooting (both parameters
    fixed) from the crossing's state to BRACKET_TOL; τ continuous along the orbit's
    branch, its root lies in [λ − δ, λ + δ]. A sign counts where TAU_SIGNIFICANT < |τ| <
    TAU_JUMP, both ends' orbits are the crossing's (within SAME_BRANCH, of its least
    period) and on one step grid. NaN where no δ gives one, and for a fold, whose orbits
    exist on one side only (one solve for all)."""
    from .orbits import solve_orbits

    width = np.full(len(found), np.nan)
    mine = [j for j, c in enumerate(found) if c.curve.kind != "fold"]
    if not mine:
        return width
    factors = np.array(BRACKET_FACTORS)
    columns = [2 + plane.axes.index(found[j].other) for j in mine]
    units = [max(found[j].error if np.isfinite(found[j].error) else 0.0,
                 BRACKET_FLOOR * plane.scale[col]) for j, col in zip(mine, columns)]
    ends = []
    for j, col, unit in zip(mine, columns, units):
        for delta in factors * unit:
            for side in (-1.0, 1.0):
                y = found[j].y.copy()
                y[col] += side * delta
                ends.append(y)
    count = 2 * factors.size  # the rows of each crossing
    n = np.repeat([found[j].curve.n for j in mine], count)
    kinds, lines = (np.repeat(t, count) for t in curve_tags([found[j].curve for j in mine]))
    ends = np.array(ends)
    orbits = solve_orbits(plane.rows(ends), n, plane.params, plane.numerics,
                          tol=BRACKET_TOL, tables=plane.tables)
    tau = kind_test_value(orbits.monodromy, orbits.grazing, kinds, lines)
    moved = np.linalg.norm(orbits.strobe[:, 0] - ends[:, :2], axis=1)
    with np.errstate(invalid="ignore"):
        ok = (orbits.converged & (orbits.n == n) & (moved <= SAME_BRANCH)
              & (np.abs(tau) > TAU_SIGNIFICANT) & (np.abs(tau) < TAU_JUMP))
    shape = (len(mine), factors.size, 2)
    tau, ok = tau.reshape(shape), ok.reshape(shape)
    steps = orbits.steps_per_period.reshape(shape)
    # both ends on one step grid (with RK4, Pⁿ jumps where steps_for changes S)
    changes = (ok.all(axis=2) & (steps[..., 0] == steps[..., 1])
               & (np.sign(tau[..., 0]) != np.sign(tau[..., 1])))
    for row, j in enumerate(mine):
        hit = np.nonzero(changes[row])[0]
        if hit.size:
            width[j] = factors[hit[0]] * units[row]
    return width
