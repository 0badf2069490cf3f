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

from dataclasses import dataclass

import numpy as np

from taichi_gear.conventions import COUNTER_COLUMNS, KIND_PERIODIC, SECTION_LINES, SECTIONS
from taichi_gear.engine.launch import point_array
from taichi_gear.params import ModelParams, Numerics, ParameterError

from .classify import code_string, sorted_eigenvalues
from .orbits import PassRecord, evaluate_passes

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
#: and a crossing; the points between are solved to STEP_TOL (they carry the curve drawn,
#: and a crossing is solved to CURVE_TOL from them).
CURVE_TOL = 1e-10
STEP_TOL = 1e-8
#: First, largest and least arclength steps in the scaled coordinates.
FIRST_STEP, MAX_STEP, MIN_STEP = 0.01, 0.06, 1e-4
#: A corrected point farther than this many steps from its prediction is refused (Newton's
#: method has jumped to another family of orbits).
CORRECTION = 0.5
#: A curve ends where its orbit's largest multiplier exceeds this in modulus.
MAX_MULTIPLIER = 100.0
#: A curve closes where it comes back within this share of the step to its first point.
CLOSED = 0.2
#: How far outside the plane (a share of its spans) a corrector iterate may go.
NEAR = 0.05
#: Points of one curve at most.
MAX_CURVE_POINTS = 400


@dataclass(frozen=True)
class CurveSeed:
    """A point of a bifurcation curve: its kind, line (grazing only), period, the point
    y = (x, v, λ₁, λ₂) and the codes on either side (from the map's cells)."""

    kind: str
    line: str
    n: int
    y: np.ndarray
    code_before: str
    code_after: str


@dataclass
class Curve:
    """A traced bifurcation curve: K points in order along it.

    Attributes:
        axes: the two parameters (λ₁, λ₂); fixed: the third of ω, F, ε.
        kind, line, n: the curve's kind (CURVE_KINDS), the line of a grazing, the period of
            its orbit. code_before, code_after: the codes either side at its seed.
        y: (K, 4) x, v of the orbit's point at t = 0, then λ₁, λ₂.
        floquet: (K, 2) the orbit's multipliers, largest modulus first; stable: (K,)
            whether the point is a bifurcation of an attractor (a grazing's orbit stable;
            on a multiplier curve, the other multiplier inside the unit circle).
        code: (K,) the orbit's code; ends: why each end stopped (first end, last end).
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

    def values(self, axis: str) -> np.ndarray:
        """The curve's values of ``axis`` (one of its two parameters)."""
        return self.y[:, 2 + self.axes.index(axis)]

    @property
    def label(self) -> str:
        return self.kind + (f" {self.line}" if self.line else "")


class Plane:
    """The period map over a plane of two of ω, F, ε: its axes, their box, the third
    parameter's value, the model and numerics (one step grid for the whole plane, that of
    its smallest ω, so that Pⁿ is smooth in ω)."""

    def __init__(self, axes: tuple, box: tuple, fixed: dict, params: ModelParams,
                 numerics: Numerics, tables=None):
        from taichi_gear.mesh.presets import mesh_tables

        if len(axes) != 2 or axes[0] == axes[1] or not set(axes) <= {"omega", "F", "eps"}:
            raise ParameterError(f"a plane needs two different ones of omega, F, eps, got "
                                 f"{axes!r}")
        self.axes, self.fixed, self.params = tuple(axes), dict(fixed), params
        self.lo = np.array([min(b) for b in box], dtype=float)
        self.hi = np.array([max(b) for b in box], dtype=float)
        span = self.hi - self.lo
        self.scale = np.r_[1.0, 1.0, np.where(span > 0, span, 1.0)]
        omega_low = (self.lo[axes.index("omega")] if "omega" in axes else fixed["omega"])
        if numerics.steps_per_period is None:
            numerics = numerics.replace(steps_per_period=numerics.steps_for(omega_low))
        self.numerics = numerics
        self.tables = tables if tables is not None else mesh_tables(params)

    def rows(self, y: np.ndarray) -> np.ndarray:
        """Kernel point rows (J, 5) of the points y (J, 4)."""
        columns = {**{k: np.full(y.shape[0], v) for k, v in self.fixed.items()},
                   self.axes[0]: y[:, 2], self.axes[1]: y[:, 3]}
        return point_array(columns["omega"], columns["F"], columns["eps"], y[:, 0], y[:, 1])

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


def test_value(record: PassRecord, rows: np.ndarray, kinds: np.ndarray,
               lines: np.ndarray) -> np.ndarray:
    """τ of each row's curve kind (CURVE_KINDS index) from one evaluation of Pⁿ."""
    jac = record.jacobian[rows]
    eye = np.eye(2)
    with np.errstate(invalid="ignore"):  # NaN where the evaluation diverged
        det_plus = np.linalg.det(jac + eye)
        det_minus = np.linalg.det(jac - eye)
    graze = record.nearest[rows, np.clip(lines, 0, 3)]
    return np.select([kinds == 0, kinds == 1], [det_plus, det_minus], graze)


@dataclass
class Corrected:
    """Jobs of the corrector: the points y (J, 4), whether each converged and in how many
    iterations, its Jacobian DG (J, 3, 4) in y, and the evaluation of Pⁿ at y."""

    y: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    jacobian: np.ndarray
    record: PassRecord


def correct(plane: Plane, y_pred: np.ndarray, normal: np.ndarray, n: np.ndarray,
            kinds: np.ndarray, lines: np.ndarray, tol: float = CURVE_TOL) -> Corrected:
    """Newton's method on G(y) = 0 and normal·(y − y_pred) = 0 for J jobs at once; each
    iteration is one launch of 5J orbits (each y and its probes y + δ e_k). A job whose
    residual grows from one iteration to the next has failed (it is not converging, and
    would only cost launches)."""
    jobs = y_pred.shape[0]
    y = y_pred.copy()
    done, failed = np.zeros(jobs, bool), np.zeros(jobs, bool)
    iterations = np.zeros(jobs, np.int64)
    jac = np.full((jobs, 3, 4), np.nan)
    longest = int(n.max()) if jobs else 1
    record = PassRecord.empty(jobs, longest)
    probes = PassRecord.empty(5 * jobs, longest)
    n5, kinds5, lines5 = (np.tile(a, 5) for a in (n, kinds, lines))
    previous = np.full(jobs, np.inf)
    for _ in range(CORRECTOR_ITERATIONS):
        live = np.nonzero(~done & ~failed)[0]
        if live.size == 0:
            break
        delta = PROBE_STEP * np.maximum(1.0, np.abs(y[live]))
        trial = np.tile(y, (5, 1))
        for k in range(4):
            trial[(1 + k) * jobs + live, k] += delta[:, k]
        rows = np.concatenate([b * jobs + live for b in range(5)])
        evaluate_passes(plane.rows(trial), n5, rows, plane.params, plane.numerics,
                        plane.tables, probes)
        tau = {b: test_value(probes, b * jobs + live, kinds5[live], lines5[live])
               for b in range(5)}
        block = np.empty((live.size, 3, 4))
        block[:, :2, :2] = probes.jacobian[live] - np.eye(2)
        for k in range(4):
            probe = (1 + k) * jobs + live
            if k >= 2:
                block[:, :2, k] = (probes.image[probe] - probes.image[live]) / delta[:, k, None]
            block[:, 2, k] = (tau[1 + k] - tau[0]) / delta[:, k]
        jac[live] = block
        record.take(probes, live)
        residual = np.concatenate([probes.image[live] - y[live, :2], tau[0][:, None]], axis=1)
        constraint = np.einsum("ij,ij->i", normal[live], y[live] - y_pred[live])
        size = np.max(np.abs(residual), axis=1)
        ok = (size <= tol) & (np.abs(constraint) <= tol)
        bad = ~np.all(np.isfinite(residual), axis=1) | ~np.all(np.isfinite(block),
                                                                 axis=(1, 2))
        bad |= ~ok & (size > previous[live])
        previous[live] = size
        done[live[ok & ~bad]] = True
        failed[live[bad]] = True
        sel = ~ok & ~bad
        go = live[sel]
        if go.size == 0:
            continue
        system = np.concatenate([block[sel], normal[go][:, None, :]], axis=1)
        rhs = -np.concatenate([residual[sel], constraint[sel][:, None]], axis=1)
        with np.errstate(all="ignore"):
            singular = ~(np.abs(np.linalg.det(system)) > 1e-300)
        failed[go[singular]] = True
        go, system, rhs = go[~singular], system[~singular], rhs[~singular]
        if go.size:
            y[go] += np.linalg.solve(system, rhs[:, :, None])[:, :, 0]
            iterations[go] += 1
            failed[go[~plane.near(y[go])]] = True  # it never runs far outside the plane
    return Corrected(y, done, iterations, jac, record)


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


@dataclass
class _Walk:
    """W walks along curves: each one's point u (scaled), tangent, step, whether it goes
    on, its points (y, multipliers, code) and why it ended."""

    u: np.ndarray
    t: np.ndarray
    h: np.ndarray
    active: np.ndarray
    points: list
    ends: list


def _predict(plane: Plane, walk: _Walk, idx: np.ndarray):
    """Predictors (y) and arclength normals (in y) of the walks idx; a step that leaves the
    box is cut back onto its border and solved there, that parameter held (``border``)."""
    u_pred = walk.u[idx] + walk.h[idx, None] * walk.t[idx]
    y_pred = u_pred * plane.scale
    normal = walk.t[idx] / plane.scale
    border = np.zeros(idx.size, bool)
    for k in range(2):
        for edge, out in ((plane.lo[k], y_pred[:, 2 + k] < plane.lo[k]),
                          (plane.hi[k], y_pred[:, 2 + k] > plane.hi[k])):
            step = y_pred[out] - walk.u[idx[out]] * plane.scale
            share = (edge - walk.u[idx[out], 2 + k] * plane.scale[2 + k]) / step[:, 2 + k]
            y_pred[out] = walk.u[idx[out]] * plane.scale + share[:, None] * step
            y_pred[out, 2 + k] = edge
            normal[out] = 0.0
            normal[out, 2 + k] = 1.0
            border |= out
    return y_pred, normal, border


def _walk_step(plane: Plane, walk: _Walk, n, kinds, lines, max_points: int) -> None:
    """One predictor–corrector step of every active walk, in one corrector call."""
    idx = np.nonzero(walk.active)[0]
    y_pred, normal, border = _predict(plane, walk, idx)
    got = correct(plane, y_pred, normal, n[idx], kinds[idx], lines[idx], STEP_TOL)
    counting = plane.numerics.counting
    for j, i in enumerate(idx):
        ok = bool(got.converged[j])
        if ok:
            t = scaled_tangent(plane, got.jacobian[j:j + 1], walk.t[i:i + 1])[0]
            u = got.y[j] / plane.scale
            far = np.linalg.norm(u - y_pred[j] / plane.scale) > CORRECTION * walk.h[i]
            ok = not far and (border[j] or float(np.dot(t, walk.t[i])) >= 0.5)
        if not ok:
            walk.h[i] *= 0.5
            if walk.h[i] < MIN_STEP:
                walk.active[i], walk.ends[i] = False, "no convergence"
            continue
        mu = sorted_eigenvalues(got.record.jacobian[j:j + 1])[0]
        walk.u[i], walk.t[i] = u, t
        walk.points[i].append((got.y[j].copy(), mu, _code(got.record, j, int(n[i]), counting)))
        if got.iterations[j] <= 4:
            walk.h[i] = min(walk.h[i] * 1.5, MAX_STEP)
        walk.ends[i] = _end_reason(walk, i, bool(border[j]), int(kinds[i]), mu, max_points)
        walk.active[i] = not walk.ends[i]


def _end_reason(walk: _Walk, i: int, border: bool, kind: int, mu, max_points: int) -> str:
    if border:
        return "border"
    if np.abs(mu[0]) > MAX_MULTIPLIER:
        return "too unstable"
    if _other_multiplier_crossed(kind, mu):
        return "codimension two"
    if len(walk.points[i]) >= max_points:
        return "max points"
    return ""


def trace_curves(plane: Plane, seeds: list, *, max_points: int = MAX_CURVE_POINTS) -> list:
    """Trace the curve through each seed, both ways from it, all curves together; returns
    one Curve per seed whose first correction converged (in the seeds' order)."""
    if not seeds:
        return []
    count = len(seeds)
    y0 = np.array([s.y for s in seeds], dtype=float)
    n = np.array([s.n for s in seeds], np.int64)
    kinds = np.array([CURVE_KINDS.index(s.kind) for s in seeds], np.int64)
    lines = np.array([LINES.index(s.line) if s.line else 0 for s in seeds], np.int64)
    # the seed itself, solved with λ₂ held (λ₁ where that fails: a curve along λ₂ = const
    # cannot be solved with λ₂ held): its Jacobian and tangent
    along = np.zeros((count, 4))
    along[:, 3] = 1.0
    first = correct(plane, y0, along, n, kinds, lines)
    again = np.nonzero(~first.converged)[0]
    if again.size:
        across = np.zeros((again.size, 4))
        across[:, 2] = 1.0
        retry = correct(plane, y0[again], across, n[again], kinds[again], lines[again])
        for name in ("y", "converged", "iterations", "jacobian"):
            getattr(first, name)[again] = getattr(retry, name)
        _put_rows(first.record, again, retry.record)
    if not first.converged.any():
        return []
    keep = np.nonzero(first.converged)[0]
    t0 = scaled_tangent(plane, first.jacobian[keep], np.tile([0, 0, 1.0, 0], (keep.size, 1)))
    walks = np.repeat(keep, 2)  # each seed's two directions
    u = np.repeat(first.y[keep] / plane.scale, 2, axis=0)
    t = np.repeat(t0, 2, axis=0) * np.tile([1.0, -1.0], keep.size)[:, None]
    mu0 = sorted_eigenvalues(first.record.jacobian[keep])
    counting = plane.numerics.counting
    start = [(first.y[i].copy(), mu0[j], _code(first.record, i, int(n[i]), counting))
             for j, i in enumerate(keep)]
    walk = _Walk(u=u, t=t, h=np.full(walks.size, FIRST_STEP),
                 active=np.ones(walks.size, bool),
                 points=[[start[j // 2]] for j in range(walks.size)],
                 ends=[""] * walks.size)
    while walk.active.any():
        _walk_step(plane, walk, n[walks], kinds[walks], lines[walks], max_points)
        _close(plane, walk)
    return [_curve(plane, seeds[i], walk, 2 * j) for j, i in enumerate(keep)]


def _put_rows(into: PassRecord, rows: np.ndarray, source: PassRecord) -> None:
    """``source``'s rows 0 … k−1 into ``into``'s rows (its per-period arrays may be
    longer: NaN beyond the source's periods)."""
    for name in into.__dataclass_fields__:
        target, values = getattr(into, name), getattr(source, name)
        if name in ("strobe", "tangent"):
            target[rows] = np.nan
            target[rows, :values.shape[1]] = values
        else:
            target[rows] = values


def _close(plane: Plane, walk: _Walk) -> None:
    """End both walks of a seed when one comes back to the seed: the curve is closed."""
    for i in np.nonzero(walk.active)[0]:
        points = walk.points[i]
        if len(points) > 8:
            gap = np.linalg.norm((points[-1][0] - points[0][0]) / plane.scale)
            if gap <= max(CLOSED * walk.h[i], 2 * MIN_STEP):
                twin = i ^ 1
                walk.active[i] = walk.active[twin] = False
                walk.ends[i], walk.ends[twin] = "closed", "closed"
                walk.points[twin] = walk.points[twin][:1]


def _curve(plane: Plane, seed: CurveSeed, walk: _Walk, w: int) -> Curve:
    """The curve of the walks w (forward) and w + 1 (backward), in order along it."""
    points = walk.points[w + 1][::-1] + walk.points[w][1:]
    return Curve(axes=plane.axes, fixed=plane.fixed, kind=seed.kind, line=seed.line,
                 n=seed.n, code_before=seed.code_before, code_after=seed.code_after,
                 y=np.array([p[0] for p in points]),
                 floquet=np.array([p[1] for p in points]),
                 stable=np.array([_seen(seed.kind, p[1]) for p in points]),
                 code=np.array([p[2] for p in points], dtype=object),
                 ends=(walk.ends[w + 1], walk.ends[w]))


def crossing(plane: Plane, curve: Curve, axis: str, value: float,
             tol: float = CURVE_TOL) -> np.ndarray | None:
    """The point y (4,) where ``curve`` crosses ``axis`` = ``value``, solved on the
    extended system with that parameter held (not interpolated); None if it does not."""
    k = plane.axes.index(axis)
    values = curve.y[:, 2 + k]
    sides = np.nonzero((values[:-1] - value) * (values[1:] - value) <= 0)[0]
    if sides.size == 0:
        return None
    i = sides[0]
    w = (value - values[i]) / (values[i + 1] - values[i]) if values[i + 1] != values[i] else 0
    y_pred = (1 - w) * curve.y[i] + w * curve.y[i + 1]
    y_pred[2 + k] = value
    normal = np.zeros((1, 4))
    normal[0, 2 + k] = 1.0
    one = lambda a: np.array([a], np.int64)
    got = correct(plane, y_pred[None], normal, one(curve.n),
                  one(CURVE_KINDS.index(curve.kind)),
                  one(LINES.index(curve.line) if curve.line else 0), tol)
    return got.y[0] if got.converged[0] else None

