"""Periodic orbits by Newton shooting (MODEL.md §10), many at once.

A period-n orbit is a fixed point of the n-fold period map: Pⁿ(z) = z, with z = (x, v) at
t = 0 (mesh phase 0). :func:`solve_orbits` solves it for many (parameters, start, n) at
once by Newton's method on the kernel's own derivative. One launch of n mesh periods from
z, with no transient (:func:`taichi_gear.launch.run_passes`), gives Pⁿ(z) and the n
per-period tangent maps. Their product is the monodromy M = DPⁿ(z), with the saltation
matrix at every contact event. The Newton step δ solves (M − I) δ = z − Pⁿ(z). Every
orbit of a solve advances in the same launches, one launch per iteration (and one for the
next halvings of a step the line search rejected, SPECULATIVE).

Globalisation: a backtracking line search on r(z) = ‖Pⁿ(z) − z‖₂. A trial z + λδ is
accepted when r falls by the Armijo factor 1 − 1e-4 λ. Otherwise λ is halved, down to
MIN_DAMPING. The Newton direction descends r whatever the stability of the orbit, so
saddles (|μ| > 1) converge like stable orbits (Seydel, *Practical Bifurcation and
Stability Analysis*, 3rd ed., §7.3; Deuflhard, *Newton Methods for Nonlinear Problems*,
§3.1). Near a solution the steps are full and convergence is quadratic: P is smooth
between events, and the saltation makes its derivative exact.

An orbit is ``converged`` only where r ≤ tol at an evaluated point, never by guess. The
orbit's results come from that same launch:

* its least period d: the smallest divisor of n with ‖P^d(z) − z‖ ≤ SAME_POINT (a period-n
  solve may land on an orbit of period n/2, …), and its d strobe points z, …, P^{d−1}(z);
* both Floquet multipliers, the eigenvalues of the d-period monodromy, largest modulus
  first; stable when |μ₁| < 1;
* its code n-p-q-r-s from the crossings of the pass (MODEL.md §5, §10), per d periods;
* for each section line L the grazing test function g_L = x_e − L of the orbit's extremum
  of x nearest to L (MODEL.md §10; record.track_grazing).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from taichi_gear.conventions import (
    COUNTER_COLUMNS,
    KIND_PERIODIC,
    N_COUNTERS,
    N_LINES,
    SECTION_LINES,
    SECTIONS,
    STATUS_DIVERGED,
    section_levels,
)
from taichi_gear.engine.launch import Window, point_array, run_passes, run_points
from taichi_gear.files.hdf5 import (
    atomic_h5,
    check_outputs,
    model_and_numerics,
    open_results,
    parameter_attributes,
    write_attributes,
)
from taichi_gear.files.locks import writes
from taichi_gear.files.schema import (
    N_MULTIPLIERS,
    ORBIT_FIELDS,
    dimension_scale,
    read_fields,
    write_fields,
)
from taichi_gear.params import ModelParams, Numerics, ParameterError, split_options
from taichi_gear.planning import check_point, with_integrator

from .classify import code_string, monodromy_matrix, multipliers_text, sorted_eigenvalues

#: Newton's method stops when ‖Pⁿ(z) − z‖₂ is at most this.
NEWTON_TOL = 1e-10
#: Newton iterations (accepted steps) per orbit, at most.
MAX_ITERATIONS = 40
#: A trial step is accepted when the residual falls by the factor 1 − ARMIJO·λ.
ARMIJO = 1e-4
#: The line search halves λ down to this, then gives up (outcome ``no-descent``).
MIN_DAMPING = 2.0**-12
#: Dampings a rejected step tries in one launch: λ/2, λ/4, … (this many, down to the least
#: damping), the line search's next halvings evaluated together, so that an orbit whose
#: search backtracks costs a launch an iteration rather than one a halving. The step
#: taken is the first of them that passes, as one halving a launch would take it: the
#: same orbits bit for bit (tests/analysis/test_orbits.py), a few evaluations more.
SPECULATIVE = 4
#: Strobe points of a converged orbit that are closer than this are the same point (the
#: least-period test). Far above the convergence tolerance, far below the distance of a
#: doubled orbit's points unless it is within ~1e-16 of its period-doubling.
SAME_POINT = 1e-8
#: |det(M − I)| below this: a multiplier at +1 to rounding, no Newton step (``singular``).
SINGULAR = 1e-14
#: Crossings kept per line and orbit in a pass (only their counts are used).
PASS_HITS = 1


@dataclass
class OrbitSet:
    """Newton shooting of P orbits; arrays indexed by orbit first.

    Attributes:
        points: (P, 5) ω, F, ε and the start (x0, v0) of each solve.
        n_requested: (P,) the period n each solve was asked for.
        converged: (P,) ‖Pⁿ(z) − z‖₂ ≤ tol at the last evaluated point z.
        outcome: (P,) ``converged``, ``max-iterations``, ``no-descent`` (the line search
            found no decrease), ``singular`` (M − I singular) or ``diverged``.
        iterations: (P,) Newton steps taken; launches: (P,) evaluations of Pⁿ (steps
            and backtracks, the halvings tried together counted each).
        residuals: (P, MAX+1) ‖Pⁿ(z) − z‖₂ at the start and after each Newton step (NaN
            after the last): the convergence history.
        n: (P,) least period of the converged orbit (a divisor of n_requested; 0 if not
            converged).
        strobe: (P, N, 2) its strobe points z, P(z), …, P^{n−1}(z) (NaN-padded to the
            largest n requested; for an unconverged solve, the last iterate).
        floquet: (P, 2) complex multipliers of the n-period monodromy, largest modulus
            first; monodromy: (P, 2, 2) that matrix.
        stable: (P,) converged and |μ₁| < 1.
        pqrs: (P, 4) counts per n periods; code: (P,) ``n-p-q-r-s`` ('' if not converged).
        grazing: (P, 4) test function g_L = x_e − L of the lines Ds, −Ds, Dd, −Dd.
        status: (P,) the kernel's status bits of the last evaluation.
        steps_per_period: (P,) S of each orbit.
    """

    points: np.ndarray
    n_requested: np.ndarray
    converged: np.ndarray
    outcome: np.ndarray
    iterations: np.ndarray
    launches: np.ndarray
    residuals: np.ndarray
    n: np.ndarray
    strobe: np.ndarray
    floquet: np.ndarray
    monodromy: np.ndarray
    stable: np.ndarray
    pqrs: np.ndarray
    code: np.ndarray
    grazing: np.ndarray
    status: np.ndarray
    steps_per_period: np.ndarray

    def __len__(self) -> int:
        return self.points.shape[0]


@dataclass
class PassRecord:
    """What one evaluation of Pⁿ recorded, for the orbits evaluated (full-size arrays)."""

    image: np.ndarray  # (P, 2) Pⁿ(z)
    jacobian: np.ndarray  # (P, 2, 2) M = DPⁿ(z)
    strobe: np.ndarray  # (P, N, 2) P(z), …, Pⁿ(z)
    tangent: np.ndarray  # (P, N, 2, 2) per-period tangent maps
    counts: np.ndarray  # (P, N_COUNTERS) the kernel's counters over the pass
    nearest: np.ndarray  # (P, N_LINES) the grazing test functions
    status: np.ndarray  # (P,)
    steps: np.ndarray  # (P,)

    @classmethod
    def empty(cls, size: int, longest: int) -> PassRecord:
        return cls(np.full((size, 2), np.nan), np.full((size, 2, 2), np.nan),
                   np.full((size, longest, 2), np.nan), np.full((size, longest, 2, 2), np.nan),
                   np.zeros((size, N_COUNTERS), np.int32), np.full((size, N_LINES), np.nan),
                   np.zeros(size, np.int32), np.zeros(size, np.int64))

    def take(self, other: PassRecord, rows: np.ndarray, source: np.ndarray | None = None
             ) -> None:
        """Copy ``other``'s rows (``source``, default the same rows) into these rows."""
        source = rows if source is None else source
        for name in self.__dataclass_fields__:
            getattr(self, name)[rows] = getattr(other, name)[source]

    def subset(self, rows) -> PassRecord:
        """The record of the given rows only."""
        return PassRecord(*(getattr(self, name)[rows] for name in self.__dataclass_fields__))


def evaluate_passes(points: np.ndarray, n: np.ndarray, rows: np.ndarray, params: ModelParams,
              numerics: Numerics, tables, into: PassRecord, grazing: bool = True) -> None:
    """Evaluate Pⁿ at the rows of ``points``, each its own n, in one launch (sorted by n,
    so that a block of lanes runs no longer than its longest; each point's records are
    those of a pass of its own n)."""
    if rows.size == 0:
        return
    idx = rows[np.argsort(n[rows], kind="stable")]
    periods = n[idx]
    raw = run_passes(points[idx], params, numerics, periods, tables=tables,
                     max_hits=PASS_HITS, grazing=grazing)
    for period in np.unique(periods):
        mine = periods == period
        at, k = idx[mine], int(period)
        into.image[at] = raw.strobe[mine, k - 1]
        into.jacobian[at] = monodromy_matrix(raw.monodromy[mine], k, first=0)
        into.strobe[at] = np.nan
        into.strobe[at, :k] = raw.strobe[mine, :k]
        into.tangent[at] = np.nan
        into.tangent[at, :k] = raw.monodromy[mine, :k]
    into.counts[idx] = raw.counts
    into.nearest[idx] = raw.nearest
    into.status[idx] = raw.status
    into.steps[idx] = raw.steps_per_period


def _newton_direction(jacobian: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """δ solving (M − I) δ = −r for each orbit, written out for 2 × 2 systems, and where
    M − I is too near singular to solve."""
    a = jacobian[:, 0, 0] - 1.0
    b = jacobian[:, 0, 1]
    c = jacobian[:, 1, 0]
    d = jacobian[:, 1, 1] - 1.0
    det = a * d - b * c
    singular = ~(np.abs(det) > SINGULAR)
    safe = np.where(singular, 1.0, det)
    step = np.stack([(-d * residual[:, 0] + b * residual[:, 1]) / safe,
                     (c * residual[:, 0] - a * residual[:, 1]) / safe], axis=1)
    return step, singular


def solve_orbits(points: np.ndarray, n, params: ModelParams, numerics: Numerics, *,
                 tol: float = NEWTON_TOL, max_iterations: int = MAX_ITERATIONS,
                 tables=None, min_damping: float = MIN_DAMPING,
                 grazing: bool = True) -> OrbitSet:
    """Newton shooting for many periodic orbits at once (see the module docstring).

    Args:
        points: (P, 5) rows ω, F, ε, x0, v0: the parameters and the start of each solve
            (launch.point_array).
        n: the period sought, in mesh periods: one int or (P,) ints, each ≥ 1.
        params: the other model parameters (its ω, F, ε are ignored).
        numerics: steps per period, counting convention and divergence limit; its
            transient and record do not apply.
        tol: convergence tolerance on ‖Pⁿ(z) − z‖₂ (> 0).
        max_iterations: Newton steps per orbit, at most (≥ 1).
        tables: the mesh tables (default those of ``params.preset``).
        min_damping: the line search gives up ("no-descent") below this damping.
        grazing: off, the orbits' grazing test functions are not computed (NaN), and
            the passes run in a map's kernel variant (launch.run_passes).
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    size = points.shape[0]
    n = np.broadcast_to(np.asarray(n), (size,)).astype(np.int64)
    check_shooting(n, tol, max_iterations, points[:, 3:5])
    longest = int(n.max()) if size else 1
    z = points[:, 3:5].copy()
    accepted = PassRecord.empty(size, longest)
    residuals = np.full((size, max_iterations + 1), np.nan)
    iterations = np.zeros(size, np.int64)
    launches = np.ones(size, np.int64)
    outcome = np.full(size, "", dtype=object)
    everyone = np.arange(size)
    evaluate_passes(points, n, everyone, params, numerics, tables, accepted, grazing)
    norm = np.linalg.norm(accepted.image - z, axis=1)
    residuals[:, 0] = norm
    outcome[~np.isfinite(norm)] = "diverged"
    outcome[np.isfinite(norm) & (norm <= tol)] = "converged"
    damping = np.ones(size)
    step, singular = _newton_direction(accepted.jacobian, accepted.image - z)
    outcome[(outcome == "") & singular] = "singular"
    while True:
        rows = np.nonzero(outcome == "")[0]
        if rows.size == 0:
            break
        tries, starts, of, lam = _trial_dampings(damping[rows], min_damping)
        trial_points = points[rows[of]].copy()
        trial_points[:, 3:5] = z[rows[of]] + lam[:, None] * step[rows[of]]
        trial = PassRecord.empty(of.size, longest)
        evaluate_passes(trial_points, n[rows[of]], np.arange(of.size), params, numerics,
                        tables, trial, grazing)
        launches[rows] += tries
        new_norm = np.linalg.norm(trial.image - trial_points[:, 3:5], axis=1)
        with np.errstate(invalid="ignore"):
            passes = np.isfinite(new_norm) & (
                (new_norm <= (1.0 - ARMIJO * lam) * norm[rows[of]]) | (new_norm <= tol))
        # each row's first trial that passes (its largest λ), else none
        first = np.minimum.reduceat(np.where(passes, np.arange(of.size), of.size), starts)
        better = first < of.size
        good, bad = rows[better], rows[~better]
        # accepted: the trial becomes the iterate
        z[good] = trial_points[first[better], 3:5]
        accepted.take(trial, good, first[better])
        norm[good] = new_norm[first[better]]
        iterations[good] += 1
        residuals[good, iterations[good]] = norm[good]
        damping[good] = 1.0
        step[good], singular_now = _newton_direction(accepted.jacobian[good],
                                                     accepted.image[good] - z[good])
        outcome[good[norm[good] <= tol]] = "converged"
        left = good[(norm[good] > tol)]
        outcome[left[singular_now[norm[good] > tol]]] = "singular"
        outcome[left[(iterations[left] >= max_iterations) & (outcome[left] == "")]] = (
            "max-iterations")
        # rejected at every λ tried: backtrack beyond the last
        damping[bad] = lam[(starts + tries - 1)[~better]] * 0.5
        outcome[bad[damping[bad] < min_damping]] = "no-descent"
    diverged = (accepted.status & STATUS_DIVERGED) != 0
    outcome[diverged & (outcome != "converged")] = "diverged"
    return _orbit_set(points, n, z, accepted, outcome, iterations, launches, residuals,
                      numerics.counting)


def _trial_dampings(damping: np.ndarray, min_damping: float):
    """The λ each open orbit tries in this launch: 1 for a fresh step; after a rejection
    its next halvings, SPECULATIVE of them, none below ``min_damping``. Returns the count
    per orbit, where each orbit's trials start, each trial's orbit (in order) and its λ."""
    tries = np.where(damping < 1.0, SPECULATIVE, 1)
    tries = np.minimum(tries, 1 + np.floor(np.log2(damping / min_damping)).astype(np.int64))
    starts = np.cumsum(tries) - tries
    of = np.repeat(np.arange(damping.size), tries)
    lam = damping[of] * 0.5 ** (np.arange(of.size) - starts[of])  # halvings: exact
    return tries, starts, of, lam


def check_shooting(n: np.ndarray, tol: float, max_iterations: int, starts: np.ndarray,
                   n_max: int | None = None) -> None:
    """Refuse, naming the value, a period n < 1 (or above ``n_max`` where given), a
    non-finite start, a tolerance ≤ 0 or fewer than one iteration."""
    bad = n[n < 1] if n_max is None else n[(n < 1) | (n > n_max)]
    if bad.size:
        limit = "" if n_max is None else f" and <= n_max = {n_max}"
        raise ParameterError(f"the period n must be >= 1{limit}, got {int(bad[0])}")
    if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a finite number > 0, got {tol!r}")
    if not isinstance(max_iterations, int) or max_iterations < 1:
        raise ParameterError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    if not np.all(np.isfinite(starts)):
        x, v = starts[~np.all(np.isfinite(starts), axis=1)][0]
        raise ParameterError(f"the start must be finite, got x0 = {x!r}, v0 = {v!r}")


def _orbit_set(points, n, z, evaluated: PassRecord, outcome, iterations, launches, residuals,
               counting: str) -> OrbitSet:
    """The results of each orbit from the launch at its last iterate."""
    size, longest = points.shape[0], evaluated.strobe.shape[1]
    converged = outcome == "converged"
    least = np.zeros(size, np.int64)  # the least d dividing n with P^d(z) = z
    for d in range(1, int(n[converged].max(initial=0)) + 1):
        rows = np.nonzero(converged & (least == 0) & (n % d == 0))[0]
        back = (n[rows] == d) | (np.linalg.norm(evaluated.strobe[rows, d - 1] - z[rows],
                                                axis=1) <= SAME_POINT)
        least[rows[back]] = d
    strobe = np.full((size, longest, 2), np.nan)
    strobe[:, 0] = z
    strobe[:, 1:] = evaluated.strobe[:, :-1]
    monodromy = np.full((size, 2, 2), np.nan)
    floquet = np.full((size, N_MULTIPLIERS), np.nan + 0j)
    pqrs = np.zeros((size, 4), np.int32)
    code = np.full(size, "", dtype=object)
    for d in np.unique(least[converged]):
        idx = np.nonzero(converged & (least == d))[0]
        strobe[idx, d:] = np.nan
        monodromy[idx] = monodromy_matrix(evaluated.tangent[idx], int(d), first=0)
        floquet[idx] = sorted_eigenvalues(monodromy[idx])
        repeats = (n[idx] // d)[:, None]
        pqrs[idx] = np.rint(evaluated.counts[idx, COUNTER_COLUMNS[counting]] / repeats)
        code[idx] = [code_string(KIND_PERIODIC, int(d), c) for c in pqrs[idx]]
    unconverged = ~converged
    strobe[unconverged] = np.nan
    strobe[unconverged, 0] = z[unconverged]
    stable = converged & (np.abs(floquet[:, 0]) < 1.0)
    return OrbitSet(points=points, n_requested=n, converged=converged, outcome=outcome,
                    iterations=iterations, launches=launches, residuals=residuals, n=least,
                    strobe=strobe, floquet=floquet, monodromy=monodromy, stable=stable,
                    pqrs=pqrs, code=code,
                    grazing=np.where(converged[:, None], evaluated.nearest, np.nan),
                    status=evaluated.status, steps_per_period=evaluated.steps)


# ---------------------------------------------------------------- one orbit


@dataclass
class Orbit:
    """One periodic orbit found by Newton shooting (:func:`periodic_orbit`).

    Attributes:
        params: the model; numerics: the numerics (x0, v0 and transient: where the
            simulation before Newton's method started and how long it ran).
        start: (2,) where Newton's method started (x0, v0 when transient = 0).
        n_requested: the period sought; n: the orbit's least period (0 if not converged).
        converged, outcome, iterations, residuals: see :class:`OrbitSet`; tol: the
            tolerance it was solved to.
        strobe: (n, 2) the strobe points z, P(z), …, P^{n−1}(z) (x, v at t = 0, T, …).
        floquet: (2,) complex Floquet multipliers, largest modulus first; stable:
            |μ₁| < 1 (a saddle has a real |μ| > 1).
        code, pqrs: n-p-q-r-s from one pass round the orbit ('' if not converged).
        grazing: per section p, q, r, s the test function x_e − L of its line (MODEL.md
            §10): the signed distance of the orbit's extremum of x nearest the line.
    """

    params: ModelParams
    numerics: Numerics
    steps_per_period: int
    n_requested: int
    n: int
    converged: bool
    outcome: str
    iterations: int
    residuals: np.ndarray
    tol: float
    strobe: np.ndarray
    floquet: np.ndarray
    stable: bool
    code: str
    pqrs: tuple
    grazing: dict
    status: int
    start: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    arch: str = field(default="cpu")

    @property
    def residual(self) -> float:
        """‖Pⁿ(z) − z‖₂ at the orbit's point z."""
        return float(self.residuals[self.iterations])

    @property
    def z(self) -> np.ndarray:
        """The strobe point at t = 0."""
        return self.strobe[0]

    def summary(self) -> str:
        """One line: code, multipliers, stable or saddle, iterations."""
        tries = f"{self.iterations} iteration" + ("s" if self.iterations != 1 else "")
        if not self.converged:
            return (f"no period-{self.n_requested} orbit: {self.outcome} after {tries} "
                    f"(|P^{self.n_requested}(z) - z| = {self.residual:.2g}, tol {self.tol:g})")
        kind = "stable" if self.stable else "saddle"
        note = (f" (a period-{self.n} orbit, asked for period {self.n_requested})"
                if self.n != self.n_requested else "")
        return (f"{self.code}  {kind}  Floquet multipliers {multipliers_text(self.floquet, 8)}"
                f"  converged in {tries} (|P^{self.n}(z) - z| = {self.residual:.1e}){note}")

    # ------------------------------------------------------------------ I/O

    def save(self, path) -> None:
        """The orbit file of docs/FILES.md, written atomically."""
        with atomic_h5(path) as f:
            attrs = parameter_attributes(self.params, self.numerics, self.steps_per_period)
            attrs.update(kind="orbit", converged=np.int8(self.converged),
                         stable=np.int8(self.stable), code=self.code, n=np.int32(self.n),
                         n_requested=np.int32(self.n_requested), outcome=self.outcome,
                         iterations=np.int32(self.iterations), residual=self.residual,
                         tol=float(self.tol), status=np.int32(self.status),
                         newton_x0=float(self.start[0]), newton_v0=float(self.start[1]),
                         arch=self.arch)
            for name, value in zip(SECTIONS, self.pqrs):
                attrs[name] = np.int32(value)
            write_attributes(f, attrs)
            dimension_scale(f, "period_index", np.arange(self.strobe.shape[0], dtype=np.int32))
            state = dimension_scale(f, "state", np.arange(2, dtype=np.int8))
            state.attrs["flag_values"] = np.arange(2, dtype=np.int8)
            state.attrs["flag_meanings"] = "x v"
            dimension_scale(f, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
            dimension_scale(f, "iteration", np.arange(self.iterations + 1, dtype=np.int32))
            write_fields(f, ORBIT_FIELDS, {
                "strobe": self.strobe, "floquet/re": self.floquet.real,
                "floquet/im": self.floquet.imag,
                "residuals": self.residuals[:self.iterations + 1]}, {})
            levels = section_levels(self.params.Ds, self.params.Dd)
            sections = f.create_group("sections")
            for name in SECTIONS:
                g = sections.create_group(name)
                g.attrs["line"] = SECTION_LINES[name]
                g.attrs["level"] = levels[name]
                g.attrs["grazing"] = float(self.grazing[name])

    @classmethod
    def load(cls, path) -> Orbit:
        """Read a file written by :meth:`save`."""
        with open_results(path, "orbit") as (f, a):
            params, numerics = model_and_numerics(a)
            d = read_fields(f, ORBIT_FIELDS)
            return cls(
                params=params, numerics=numerics, steps_per_period=int(a["steps_per_period"]),
                n_requested=int(a["n_requested"]), n=int(a["n"]),
                converged=bool(a["converged"]), outcome=str(a["outcome"]),
                iterations=int(a["iterations"]), residuals=d["residuals"],
                tol=float(a["tol"]), strobe=d["strobe"],
                floquet=d["floquet/re"] + 1j * d["floquet/im"], stable=bool(a["stable"]),
                code=str(a["code"]), pqrs=tuple(int(a[s]) for s in SECTIONS),
                grazing={s: float(f["sections"][s].attrs["grazing"]) for s in SECTIONS},
                status=int(a["status"]),
                start=np.array([float(a["newton_x0"]), float(a["newton_v0"])]),
                arch=str(a["arch"]))


def periodic_orbit(omega: float, F: float, eps: float, n: int = 1, *,
                   x0: float | None = None, v0: float | None = None, transient: int = 0,
                   tol: float = NEWTON_TOL, max_iterations: int = MAX_ITERATIONS,
                   numerics: Numerics | None = None, arch: str | None = None,
                   out=None, overwrite: bool = False, **options) -> Orbit:
    """The period-n orbit Newton's method reaches from (x0, v0), after ``transient``
    mesh periods of simulation if given.

    Args:
        omega, F, eps: the parameter point (MODEL.md §2).
        n: the period sought, 1 ≤ n ≤ numerics.n_max.
        x0, v0: the start (default numerics.x0, numerics.v0).
        transient: mesh periods simulated from (x0, v0) first; Newton starts where they end.
        tol: on ‖Pⁿ(z) − z‖₂ (default NEWTON_TOL = 1e-10); max_iterations: Newton steps.
        numerics, arch, **options: as for :func:`taichi_gear.trajectory`.
        out: write the orbit file (checked before any work).

    Example:
        >>> o = periodic_orbit(1.745, 0.13, 0.25, n=3, transient=500)  # doctest: +SKIP
        >>> o.code, o.stable, o.floquet                                # doctest: +SKIP
    """
    model_opts, numerics = split_options(options, numerics)
    params = ModelParams(omega=omega, F=F, eps=eps, **model_opts)
    start = numerics.replace(x0=numerics.x0 if x0 is None else x0,
                             v0=numerics.v0 if v0 is None else v0)
    return run_orbit(params, start, n, transient=transient, tol=tol,
                     max_iterations=max_iterations, arch=arch, out=out,
                     overwrite=overwrite)


@writes("out")
def run_orbit(params: ModelParams, numerics: Numerics, n: int, *, transient: int = 0,
              tol: float = NEWTON_TOL, max_iterations: int = MAX_ITERATIONS,
              arch: str | None = None, out=None, overwrite: bool = False) -> Orbit:
    """:func:`periodic_orbit` for validated parameter objects (what the CLI calls); the
    start is numerics.x0, numerics.v0. ``out`` is refused while another run writes it, and
    if it holds another kind of our files, unless ``overwrite``."""
    from taichi_gear.engine.runtime import ensure_taichi, use_arch

    if not isinstance(n, (int, np.integer)) or isinstance(n, bool):
        raise ParameterError(f"the period n must be an integer, got {n!r}")
    if not isinstance(transient, (int, np.integer)) or transient < 0:
        raise ParameterError(f"transient must be an integer >= 0, got {transient!r}")
    check_shooting(np.array([n]), tol, max_iterations, np.array([[numerics.x0, numerics.v0]]),
                   numerics.n_max)
    check_outputs(out, kind="orbit", overwrite=overwrite)
    check_point(params, numerics)
    numerics = with_integrator(params, numerics)
    if arch is not None:
        use_arch(arch)
    x0, v0 = numerics.x0, numerics.v0
    if transient:
        raw = run_points(point_array(params.omega, params.F, params.eps, x0, v0), params,
                         numerics, max_hits=1, window=Window(int(transient), 1, 1))
        x0, v0 = (float(c) for c in raw.final_state[0])
        if not np.isfinite(x0 + v0):
            raise ParameterError(f"the motion diverged within the transient of {transient} "
                                 "periods: no start for Newton's method")
    found = solve_orbits(point_array(params.omega, params.F, params.eps, x0, v0), n, params,
                         numerics, tol=tol, max_iterations=max_iterations)
    orbit = _orbit_from(found, 0, params, numerics.replace(transient=int(transient)), tol,
                        ensure_taichi())
    if out is not None:
        orbit.save(out)
    return orbit


def _orbit_from(found: OrbitSet, i: int, params: ModelParams, numerics: Numerics, tol: float,
                arch: str) -> Orbit:
    n = int(found.n[i]) if found.converged[i] else 1
    return Orbit(
        params=params, numerics=numerics, steps_per_period=int(found.steps_per_period[i]),
        n_requested=int(found.n_requested[i]), n=int(found.n[i]),
        converged=bool(found.converged[i]), outcome=str(found.outcome[i]),
        iterations=int(found.iterations[i]), residuals=found.residuals[i].copy(), tol=tol,
        strobe=found.strobe[i, :n].copy(), floquet=found.floquet[i].copy(),
        stable=bool(found.stable[i]), code=str(found.code[i]),
        pqrs=tuple(int(c) for c in found.pqrs[i]),
        grazing={s: float(found.grazing[i, k]) for k, s in enumerate(SECTIONS)},
        status=int(found.status[i]), start=found.points[i, 3:5].copy(), arch=arch)
