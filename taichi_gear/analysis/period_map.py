"""The problem that continuation solves, shared by branches in one parameter
(analysis.continuation) and bifurcation curves across a plane of two (analysis.curves):
the period map Pⁿ(z; λ) over one or two of ω, F, ε (MODEL.md §10), and the parts of the
pseudo-arclength predictor–corrector that both use.

A point of a continuation is y = (x, v, λ₁[, λ₂]): the orbit's state z at t = 0 and the
continued parameters. :class:`PeriodMap` turns such points into kernel rows and evaluates
Pⁿ on them (its image, monodromy, counts and grazing functions: an orbits.PassRecord); a
problem built on it gives ``newton_iteration``, one Newton iteration of its extended
system for many jobs in one launch. On that:

* :func:`bordered_step`: one Newton step of the corrector's bordered system, the extended
  system's Jacobian with the arclength constraint's normal as its last row;
* :func:`correct`: Newton's method for many jobs at once, to convergence or failure;
* :class:`Walks`: the continuation driver, pseudo-arclength walks advanced together one
  Newton iteration a launch, their steps changed by a :class:`StepControl`. A branch in
  one parameter (analysis.continuation) and a curve across a plane (analysis.curves) are
  its two uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taichi_gear.engine.launch import point_array
from taichi_gear.params import ModelParams, Numerics, ParameterError

from .orbits import PassRecord, evaluate_passes

#: The column of each continuation parameter in a kernel point row (launch.point_array).
PARAM_COLUMN = {"omega": 0, "F": 1, "eps": 2}
#: The corrector's tolerance at the points of a branch or curve between its first point
#: and its located points, which are solved to a tighter one: these only carry the test
#: functions' signs (wrong only within ~1e-8 of a root, which the location then finds)
#: and the curve drawn, and one Newton step fewer per point makes continuation a third
#: faster.
STEP_TOL = 1e-8
#: A corrected point farther than this many steps from its prediction is refused (the
#: step is halved): Newton's method has jumped to another family of orbits.
CORRECTION = 0.5
#: A branch or curve closes where it comes back to within this share of the step to an
#: orbit it has passed.
CLOSED = 0.2
#: A bordered system whose determinant is below this in modulus is singular.
SINGULAR_DET = 1e-300


#: Past a period-doubling the doubled orbit is shot from the orbit pushed along the
#: eigenvector of μ = −1 by these amplitudes, both ways, the smallest first (the doubled
#: orbit's distance grows like the square root of the distance to the point).
SWITCH_AMPLITUDES = (1e-2, 3e-2, 1e-1)


def doubling_direction(monodromy: np.ndarray) -> np.ndarray:
    """The unit eigenvector (2,) of the monodromy's multiplier nearest −1 (real part):
    the direction in which the doubled orbit leaves a period-doubling."""
    mu, vec = np.linalg.eig(monodromy)
    e = np.real(vec[:, np.argmin(np.abs(mu + 1.0))])
    return e / np.linalg.norm(e)


def parameter_rows(fixed: dict, param: str, values, z) -> np.ndarray:
    """Kernel point rows (launch.point_array) with ``param`` at ``values``, the other two
    of ω, F, ε from ``fixed``, and the starts z (J, 2)."""
    columns = {**fixed, param: np.asarray(values, dtype=float)}
    z = np.asarray(z, dtype=float).reshape(-1, 2)
    return point_array(columns["omega"], columns["F"], columns["eps"], z[:, 0], z[:, 1])


class PeriodMap:
    """Pⁿ over the parameters ``axes`` (one or two of ω, F, ε), the others at ``fixed``,
    with the model ``params``, the ``numerics`` and the mesh ``tables`` (default those
    of params.preset)."""

    def __init__(self, axes: tuple, fixed: dict, params: ModelParams, numerics: Numerics,
                 tables=None):
        from taichi_gear.mesh.presets import mesh_tables

        for axis in axes:
            if axis not in PARAM_COLUMN:
                raise ParameterError(f"param must be one of omega, F, eps, got {axis!r}")
        self.axes, self.fixed = tuple(axes), dict(fixed)
        self.params, self.numerics = params, numerics
        self.tables = tables if tables is not None else mesh_tables(params)

    def rows(self, y: np.ndarray) -> np.ndarray:
        """Kernel point rows (J, 5) of the points y (J, 2 + len(axes))."""
        columns = {**self.fixed, **{a: y[:, 2 + k] for k, a in enumerate(self.axes)}}
        return point_array(columns["omega"], columns["F"], columns["eps"], y[:, 0], y[:, 1])

    def evaluate(self, y: np.ndarray, n: np.ndarray, rows: np.ndarray,
                 into: PassRecord) -> None:
        """Pⁿ at the rows ``rows`` of the points y, each its own n, in one launch, recorded
        into those rows of ``into`` (orbits.evaluate_passes)."""
        evaluate_passes(self.rows(y), n, rows, self.params, self.numerics, self.tables, into)


def bordered_step(block: np.ndarray, normal: np.ndarray, residual: np.ndarray,
                  constraint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One Newton step of J bordered systems [DG; normalᵀ] Δ = −[G; c]: DG (J, d − 1, d),
    normal (J, d), G (J, d − 1) and c (J,). Returns the updates Δ (J, d), zero where the
    system is singular, and which are (J,)."""
    system = np.concatenate([block, normal[:, None, :]], axis=1)
    rhs = -np.concatenate([residual, constraint[:, None]], axis=1)
    with np.errstate(all="ignore"):
        singular = ~(np.abs(np.linalg.det(system)) > SINGULAR_DET)
    update = np.zeros(rhs.shape)
    if (~singular).any():
        update[~singular] = np.linalg.solve(system[~singular],
                                            rhs[~singular][:, :, None])[:, :, 0]
    return update, singular


@dataclass
class NewtonIteration:
    """One Newton iteration of J corrector jobs (a problem's ``newton_iteration``): the
    Jacobian DG (J, d − 1, d) and the record of Pⁿ at their iterates, the residual's size
    there, and where each job goes: ``converged`` (its iterate solves the system),
    ``failed``, or on to the updated iterate ``y``."""

    y: np.ndarray
    jacobian: np.ndarray
    record: PassRecord
    size: np.ndarray
    converged: np.ndarray
    failed: np.ndarray


@dataclass
class Corrected:
    """Jobs of the corrector: the points y (J, d), whether each converged and in how many
    iterations, its Jacobian DG (J, d − 1, d) in y, and the evaluation of Pⁿ at y."""

    y: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    jacobian: np.ndarray
    record: PassRecord


def put_rows(into: PassRecord, rows: np.ndarray, source: PassRecord) -> None:
    """``source``'s rows 0 … k−1 into ``into``'s rows (its per-period arrays may be
    longer: NaN beyond the source's periods)."""
    for name in into.__dataclass_fields__:
        target, values = getattr(into, name), getattr(source, name)
        if name in ("strobe", "tangent"):
            target[rows] = np.nan
            target[rows, :values.shape[1]] = values
        else:
            target[rows] = values


def correct(problem, y_pred: np.ndarray, normal: np.ndarray, n: np.ndarray,
            tags: np.ndarray, tol: float, iterations: int) -> Corrected:
    """Newton's method on the problem's extended system and normal·(y − y_pred) = 0 for J
    jobs at once, from y_pred: at most ``iterations`` of ``problem.newton_iteration``
    (y, y_pred, normal, n, tags, previous residual sizes, tol), each one launch for the
    jobs still going. tags: (J, …) what the problem needs of each job beyond its period
    (a curve's kind and line)."""
    jobs, d = y_pred.shape
    y = y_pred.copy()
    done, failed = np.zeros(jobs, bool), np.zeros(jobs, bool)
    done_in = np.zeros(jobs, np.int64)
    jac = np.full((jobs, d - 1, d), np.nan)
    record = PassRecord.empty(jobs, int(n.max()) if jobs else 1)
    previous = np.full(jobs, np.inf)
    for _ in range(iterations):
        live = np.nonzero(~done & ~failed)[0]
        if live.size == 0:
            break
        it = problem.newton_iteration(y[live], y_pred[live], normal[live], n[live],
                                      tags[live], previous[live], tol)
        jac[live] = it.jacobian
        put_rows(record, live, it.record)
        previous[live] = it.size
        done[live[it.converged]] = True
        failed[live[it.failed]] = True
        moved = live[~it.converged & ~it.failed]
        y[live] = it.y
        done_in[moved] += 1
    return Corrected(y, done, done_in, jac, record)


@dataclass(frozen=True)
class StepControl:
    """How a walk's arclength step changes (Walks): × ``grow`` after a correction of at
    most ``grow_within`` iterations (capped at the walk's largest), halved after one of
    at least ``shrink_from`` (None: never) and after a refused one, the walk ending
    where it falls below its least; a correction gives up after ``iterations``."""

    iterations: int
    grow_within: int
    shrink_from: int | None = None
    grow: float = 1.5


class Walks:
    """The continuation driver: pseudo-arclength walks on a problem's solution curves,
    all advanced together, one Newton iteration of every walk per :meth:`step` (one
    launch for all): a walk whose correction has ended starts its next predictor–corrector
    step with the next, so that no walk waits for another's correction.

    What a walk is (a branch in one parameter, a curve across a plane) is the subclass's:
    ``predict`` (the predictors and arclength normals of walks, and a flag of each: its
    step was cut back to an end of the range), ``acceptable`` (which solved corrections
    are the walks' next points, their state then set), ``take_points`` (record the
    walks' accepted points, the rows of the iteration), ``end_reason`` (why a walk ends
    at its new point, "" if it goes on; after its step has grown) and ``close``.

    Per walk: active, its step h and least and largest steps, period n and tags (the
    problem's per-job needs); the correction under way: whether, its iterate, predictor,
    normal, flag, last residual size and iterations; ends (why each walk stopped)."""

    def __init__(self, problem, control: StepControl, step_tol: float, tag_width: int = 0):
        d = 2 + len(problem.axes)
        self.problem, self.control, self.step_tol = problem, control, step_tol
        self.active = np.empty(0, bool)
        self.h, self.h_min, self.h_max = np.empty(0), np.empty(0), np.empty(0)
        self.n = np.empty(0, np.int64)
        self.tags = np.empty((0, tag_width), np.int64)
        self.correcting = np.empty(0, bool)
        self.iterate, self.predicted, self.normal = (np.empty((0, d)) for _ in range(3))
        self.flag = np.empty(0, bool)
        self.previous = np.empty(0)
        self.iterations = np.empty(0, np.int64)
        self.ends: list = []

    def add_walks(self, active: np.ndarray, h, h_min, h_max, n: np.ndarray,
                  tags: np.ndarray | None = None) -> None:
        """Append walks (their correction not begun), each with its steps and period."""
        count = active.size
        grow = lambda name, values: setattr(self, name, np.concatenate(
            [getattr(self, name), values]))
        grow("active", active)
        for name, value in (("h", h), ("h_min", h_min), ("h_max", h_max)):
            grow(name, np.broadcast_to(np.asarray(value, dtype=float), (count,)))
        grow("n", n)
        grow("tags", np.zeros((count, self.tags.shape[1]), np.int64) if tags is None else tags)
        grow("correcting", np.zeros(count, bool))
        for name in ("iterate", "predicted", "normal"):
            grow(name, np.zeros((count, self.iterate.shape[1])))
        grow("flag", np.zeros(count, bool))
        grow("previous", np.full(count, np.inf))
        grow("iterations", np.zeros(count, np.int64))
        self.ends += [""] * count

    def step(self) -> None:
        """One Newton iteration of every active walk, in one launch (one per step count
        among them)."""
        fresh = np.nonzero(self.active & ~self.correcting)[0]
        if fresh.size:
            y_pred, normal, flag = self.predict(fresh)
            self.iterate[fresh], self.predicted[fresh] = y_pred, y_pred
            self.normal[fresh], self.flag[fresh] = normal, flag
            self.previous[fresh], self.iterations[fresh] = np.inf, 0
            self.correcting[fresh] = True
        idx = np.nonzero(self.active)[0]
        if idx.size == 0:
            return
        it = self.problem.newton_iteration(self.iterate[idx], self.predicted[idx],
                                           self.normal[idx], self.n[idx], self.tags[idx],
                                           self.previous[idx], self.step_tol)
        self.previous[idx] = it.size
        going = ~it.converged & ~it.failed
        self.iterate[idx[going]] = it.y[going]
        self.iterations[idx[going]] += 1
        failed = it.failed | (going & (self.iterations[idx] >= self.control.iterations))
        solved = np.nonzero(it.converged)[0]
        accepted = np.zeros(idx.size, bool)
        if solved.size:
            accepted[solved] = self.acceptable(idx[solved], it, solved)
        self.correcting[idx[failed | it.converged]] = False
        self.refuse(idx[failed | (it.converged & ~accepted)])
        good = np.nonzero(accepted)[0]
        if good.size:
            self.take_points(idx[good], it, good)
        for i in idx[good]:
            self.grow_step(i)
            self.ends[i] = self.end_reason(i)
            self.active[i] = not self.ends[i]
        self.close(idx[good])

    def grow_step(self, i: int) -> None:
        """Walk i's step after an accepted correction of ``iterations[i]`` iterations."""
        c = self.control
        if self.iterations[i] <= c.grow_within:
            self.h[i] = min(self.h[i] * c.grow, self.h_max[i])
        elif c.shrink_from is not None and self.iterations[i] >= c.shrink_from:
            self.h[i] *= 0.5

    def refuse(self, walks: np.ndarray) -> None:
        """Halve the step of walks whose correction failed or was refused; a walk whose
        step falls below its least ends there."""
        self.h[walks] *= 0.5
        for i in walks[self.h[walks] < self.h_min[walks]]:
            self.active[i], self.ends[i] = False, "no convergence"

    def predict(self, idx: np.ndarray):
        raise NotImplementedError

    def acceptable(self, walks: np.ndarray, it: NewtonIteration, rows: np.ndarray):
        raise NotImplementedError

    def take_points(self, walks: np.ndarray, it: NewtonIteration, rows: np.ndarray) -> None:
        raise NotImplementedError

    def end_reason(self, i: int) -> str:
        raise NotImplementedError

    def close(self, walks: np.ndarray) -> None:
        """End walks that have come back to where they passed (none, unless a subclass
        says so)."""
