"""The continued branches of a sweep, and its bifurcation table.

A followed sweep simulates every point (the bifurcation diagram of the paper). On top of
that simulation, :func:`sweep_branches` does four things:

1. **Seeds.** Where the simulation meets a periodic attractor (the first point of each
   run of periodic points of one code, in the order followed), Newton shooting polishes
   its last strobe point into the exact orbit (taichi_gear.analysis.orbits).
2. **Continuation.** Every seed is continued to the end of the sweep, all together
   (taichi_gear.analysis.continuation). A branch is kept through its loss of stability, and its
   bifurcations are located on test functions.
3. **Switching.** At a smooth period-doubling, the doubled orbit is sought at a small
   step past the point. The start is the branch's orbit pushed along the eigenvector of
   μ = −1, with amplitudes SWITCH_AMPLITUDES. The doubled branch is then continued in its
   turn, down a cascade of at most MAX_DEPTH doublings. A seed whose orbit is one that an
   earlier branch already passes through at that parameter (the same n and the same
   strobe points, MODEL.md §10) is dropped.
4. **The attractor of each simulated point.** From each point's final state, Newton's
   method is tried for the period simulation found and for each branch's period. The
   first stable orbit it reaches is the attractor the point settles on (``orbit_code``).
   Next to a bifurcation the simulation has not settled yet and reads another period, or
   ``unresolved``, but the exact orbit is there.

The bifurcation table (:func:`bifurcation_table`) lists every located point of every
branch. It adds only what simulation alone sees: ``chaos-onset``, ``chaos-end`` and
``jump``, where the attractor changes between two neighbours (by ``orbit_code`` where there
is one) and no branch has a located point between them. Those are placed by the parallel
bisection of taichi_gear.analysis.bifurcations.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

from taichi_gear.conventions import KIND_CHAOS, KIND_PERIODIC
from taichi_gear.params import ModelParams, Numerics

from .bifurcations import Bifurcation, label_of, locate
from .classify import sorted_eigenvalues
from .continuation import Branch, ContinuationSettings, continue_branches
from .orbits import solve_orbits
from .period_map import SWITCH_AMPLITUDES, PeriodMap, doubling_direction, parameter_rows

#: Period-doublings followed down a cascade from each simulated branch, at most.
MAX_DEPTH = 2
#: A branch stops where |μ₁| exceeds this: so unstable an orbit is no longer worth
#: following in a sweep, and Newton's method on it loses its basin of convergence.
MAX_MULTIPLIER = 100.0
#: Points per branch in a sweep, at most.
MAX_BRANCH_POINTS = 400
#: The longest period a sweep continues (seeds and doubled orbits): the windows of
#: longer periods inside chaotic bands are simulated, not continued. Their branches cost
#: the most (n periods a launch) and turn too unstable within a few steps.
MAX_BRANCH_PERIOD = 16
#: Branches a sweep continues, at most (simulated seeds first, then doubled ones).
MAX_BRANCHES = 64
#: The parameter step past a period-doubling at which the doubled orbit is sought, as a
#: share of the sweep's span (the pushes along the eigenvector of μ = −1 tried there:
#: period_map.SWITCH_AMPLITUDES).
SWITCH_STEP = 1e-4
#: Newton steps for a doubled orbit, a simulated point's orbit or a check that a seed is
#: on a branch: each starts close to its orbit, or there is none worth waiting for.
NEAR_ITERATIONS = 15
#: Two orbits are the same when their strobe points coincide within this (MODEL.md §10).
SAME_ORBIT = 1e-6
#: Two seeds are the same when their parameters and their strobe points coincide within
#: this: doubled orbits found past the same period-doubling located on two branches.
SAME_SEED = 1e-5
#: A simulated point has settled onto a stable orbit when its final state is this close to
#: one of the orbit's strobe points (Newton's method from far away may reach another).
SETTLED = 1e-2
#: A change between simulated neighbours is explained by a located point of a branch
#: within this many grid steps of it (the simulation lags behind where it settles slowly).
EXPLAINED_STEPS = 2


@dataclass
class SweepBranches:
    """The continued branches of a sweep and the attractor of each of its points.

    Attributes:
        branches: the branches, in the order they were seeded (ids 0, 1, …).
        orbit_code: (N,) per sweep point, the code of the stable periodic orbit Newton's
            method reaches from the point's final state ('' where none).
    """

    branches: list
    orbit_code: np.ndarray


#: The stages :func:`sweep_branches` reports to its progress callable.
STAGES = ("seeds", *(f"continuation {k}" for k in range(MAX_DEPTH + 1)), "merging",
          "settled orbits")


def sweep_branches(values, classified, order, fixed: dict, param: str, params: ModelParams,
                   numerics: Numerics, *, bifurcation_tol: float,
                   progress=None) -> SweepBranches:
    """Seeds, continuation, switching and the attractor of each point (module docstring).

    values: the sweep's parameter values (point order); classified: its simulation;
    order: the order it was followed in; fixed: the other two of ω, F, ε; progress:
    called with (stages done, len(STAGES)) as each stage ends."""

    def report(stage: str) -> None:
        if progress:
            progress(STAGES.index(stage) + 1, len(STAGES))

    def stepped() -> None:  # the stages done so far, again: a stop asked for is answered
        if progress:
            progress(STAGES.index(f"continuation {depth}"), len(STAGES))

    classes, raw = classified.classification, classified.raw
    stop = float(values[order[-1]])
    span = float(np.ptp(values)) or 1.0
    bounds = (float(values.min()), float(values.max()))
    settings = ContinuationSettings(
        step=span / 200, max_step=span / 50, min_step=span * 1e-9,
        bifurcation_tol=bifurcation_tol, bounds=bounds, strict=False,
        max_points=MAX_BRANCH_POINTS, max_multiplier=MAX_MULTIPLIER, fixed_steps=False)
    problem = PeriodMap((param,), fixed, params, numerics)

    def continued(seeds):  # seeds: list of (z, n, λ)
        if not seeds:
            return []
        array = np.array([[*strobe[0], lam] for strobe, _, lam in seeds])
        return continue_branches(array, np.array([n for _, n, _ in seeds]), stop, problem,
                                 settings, on_step=stepped)

    seeds, chained = _simulated_seeds(values, classes, raw, order, fixed, param, params, numerics)
    report("seeds")
    kept: list[tuple] = []  # (seed, branch)
    wave = seeds
    for depth in range(MAX_DEPTH + 1):
        wave = _new_seeds(wave, kept, fixed, param, params, numerics)
        if depth == 1:  # the seeds left out as likely on a first wave's branch, if not
            wave += _new_seeds(chained, kept, fixed, param, params, numerics)
        room = MAX_BRANCHES - len(kept)
        wave = wave[:max(room, 0)]
        if not wave:
            break
        added = []
        for seed, branch in zip(wave, continued(wave)):
            # a later seed of the same wave on a branch continued from an earlier one
            if branch is None or any(_on_branch(seed, b, fixed, param, params, numerics)
                                     for b in added):
                continue
            kept.append((seed, branch))
            added.append(branch)
        report(f"continuation {depth}")
        if depth == MAX_DEPTH:  # no doubled orbit is followed past these
            for branch in added:
                for p in [p for p in branch.special if p.kind == "period-doubling"]:
                    _note_doubling(branch, p, _unfollowed(branch, p, min(
                        numerics.n_max, MAX_BRANCH_PERIOD), depth))
            break
        wave = _doubled_seeds(added, fixed, param, params, numerics,
                              span * SWITCH_STEP * np.sign(stop - values[order[0]]))
    branches = _distinct(kept, np.sign(stop - values[order[0]]) or 1.0, fixed, param, params,
                         numerics)
    report("merging")
    orbit_code = _settled_orbits(values, classes, raw, branches, fixed, param, params, numerics)
    report("settled orbits")
    return SweepBranches(branches, orbit_code)


def _simulated_seeds(values, classes, raw, order, fixed, param, params,
                     numerics) -> tuple[list, list]:
    """(strobe, n, λ) of the exact orbit at the first point of each run of periodic points
    of one code, in the order followed (those Newton's method does not reach dropped):
    the runs that follow a run of the same period with no other point between (likely a
    grazing of the same branch, to be checked once it is continued) apart."""
    firsts, chained, previous = [], [], None
    for i in order:
        periodic = classes.kind[i] == KIND_PERIODIC and classes.n[i] <= min(numerics.n_max,
                                                                    MAX_BRANCH_PERIOD)
        code = classes.code[i] if periodic else None
        if code is not None and code != previous:
            same_n = previous is not None and previous.split("-")[0] == code.split("-")[0]
            (chained if same_n else firsts).append(i)
        previous = code
    out = []
    for group in (firsts, chained):
        if not group:
            out.append([])
            continue
        idx = np.array(group)
        found = solve_orbits(parameter_rows(fixed, param, values[idx], raw.strobe[idx, -1]),
                             classes.n[idx], params, numerics)
        out.append([(found.strobe[k, :found.n[k]].copy(), int(found.n[k]), float(values[i]))
                    for k, i in enumerate(idx) if found.converged[k]])
    return out[0], out[1]


def _doubled_seeds(branches: list[Branch], fixed, param, params, numerics,
                   step: float) -> list:
    """(strobe, 2n, λ) of the doubled orbit past each smooth period-doubling of the
    branches (in the sweep's direction, ``step`` past the point), where it is found; its
    code is the point's after-code. Where there is none to follow (a non-smooth one, a
    doubled period beyond n_max, none found), the point's note says so."""
    trials, owners = [], []  # (z, eigenvector, λ past the point); (branch, point)
    longest = min(numerics.n_max, MAX_BRANCH_PERIOD)
    for b, branch in enumerate(branches):
        for p in branch.special:
            if p.kind != "period-doubling":
                continue
            if not p.smooth or 2 * branch.n > longest:
                _note_doubling(branch, p, _unfollowed(branch, p, longest))
                continue
            trials.append((p.z, doubling_direction(branch.monodromy[p.index]),
                           p.param + step))
            owners.append((b, p.param))
    seeds, done = [], set()
    for amp in SWITCH_AMPLITUDES:  # the smallest push first; a larger one where it fails
        left = [k for k, owner in enumerate(owners) if owner not in done]
        if not left:
            break
        starts = [trials[k][0] + sign * amp * trials[k][1] for k in left for sign in (1, -1)]
        lams = [trials[k][2] for k in left for _ in (1, -1)]
        which = [k for k in left for _ in (1, -1)]
        n = np.array([2 * branches[owners[k][0]].n for k in which])
        found = solve_orbits(parameter_rows(fixed, param, lams, starts), n, params, numerics,
                             max_iterations=NEAR_ITERATIONS)
        for j, k in enumerate(which):
            owner = owners[k]
            if owner in done or not found.converged[j] or found.n[j] != n[j]:
                continue
            done.add(owner)
            seeds.append((found.strobe[j, :n[j]].copy(), int(n[j]), float(lams[j])))
            _name_doubled(branches[owner[0]], owner[1], str(found.code[j]))
    for b, at in set(owners) - done:
        branch = branches[b]
        for p in [p for p in branch.special if p.kind == "period-doubling" and p.param == at]:
            _note_doubling(branch, p, f"no period-{2 * branch.n} orbit found past it: the "
                           f"code after is the period-{branch.n} orbit's, unstable there")
    return seeds


def _name_doubled(branch: Branch, at: float, code: str) -> None:
    """The code after a period-doubling is that of the doubled orbit found past it."""
    branch.special = [replace(p, code_after=code) if p.kind == "period-doubling"
                      and p.param == at else p for p in branch.special]


def _note_doubling(branch: Branch, point, note: str) -> None:
    """A period-doubling whose after-code is not a doubled orbit's says why."""
    branch.special = [replace(p, note=note) if p is point else p for p in branch.special]


def _unfollowed(branch: Branch, p, longest: int, depth: int | None = None) -> str:
    """Why no doubled orbit is followed past the period-doubling ``p`` of ``branch``: a
    non-smooth one (the multiplier nearest −1 on the branch's points either side, which
    jumps across it), one whose doubled period is beyond ``longest``, or one on a branch
    ``depth`` switches deep (MAX_DEPTH: branches are switched no deeper)."""
    if not p.smooth:
        mu = [sorted_eigenvalues(branch.monodromy[k][None])[0] for k in (p.index, p.index + 1)]
        near = [m[np.argmin(np.abs(m + 1.0))] for m in mu]
        return (f"non-smooth: a multiplier jumps from {near[0].real:+.4f} to "
                f"{near[1].real:+.4f} across -1 (a corner collision); the code after is "
                f"the period-{branch.n} orbit's")
    if depth is not None and 2 * branch.n <= longest:
        return (f"the doubled orbit (period {2 * branch.n}) is not followed: branches are "
                f"switched {depth} period-doublings deep at most; the code after is the "
                f"period-{branch.n} orbit's, unstable there")
    return (f"the doubled orbit (period {2 * branch.n}) is longer than branches follow "
            f"({longest} periods at most): the code after is the period-{branch.n} "
            "orbit's, unstable there")


def _new_seeds(seeds: list, kept: list, fixed, param, params, numerics) -> list:
    """The seeds whose orbit no kept branch, nor an earlier seed of the list, passes
    through at the seed's parameter value."""
    fresh = []
    for seed in seeds:
        strobe, _n, lam = seed
        if any(_same_orbit(strobe, other[0], SAME_SEED) for other in fresh
               if abs(other[2] - lam) <= SAME_SEED):
            continue
        if any(_on_branch(seed, branch, fixed, param, params, numerics) for _, branch in kept):
            continue
        fresh.append(seed)
    return fresh


def _distinct(kept: list, direction: float, fixed, param, params, numerics) -> list:
    """The branches in the order they start along the sweep, without those whose seed
    lies on a branch that starts before them (the same family of orbits, reached first
    from another seed)."""
    ordered = sorted(kept, key=lambda sb: direction * sb[0][2])
    out = []
    for seed, branch in ordered:
        if any(_on_branch(seed, other, fixed, param, params, numerics) for other in out):
            continue
        cut = min((_joins(branch, other) for other in out if other.n == branch.n),
                  default=branch.values.size)
        if cut < 2:
            continue
        out.append(_cut(branch, cut) if cut < branch.values.size else branch)
    return out


#: A branch point lies on another branch when one of that branch's strobe points,
#: interpolated between its two points on either side in λ, is this close to it: two
#: branches that reach the same family of orbits from different seeds (through folds and
#: kinks) share their points from there on.
JOINED = 1e-3


def _joins(branch: Branch, other: Branch) -> int:
    """The index of the first point of ``branch`` (after its first) that lies on
    ``other`` (JOINED), or its length if none does."""
    v, w = branch.values, other.values
    lo, hi = np.minimum(w[:-1], w[1:]), np.maximum(w[:-1], w[1:])
    inside = (v[1:, None] >= lo[None, :]) & (v[1:, None] <= hi[None, :]) & (hi > lo)[None, :]
    for i, k in zip(*np.nonzero(inside)):
        t = (v[i + 1] - w[k]) / (w[k + 1] - w[k])
        strobe = (1 - t) * other.strobe[k] + t * other.strobe[k + 1]
        if np.min(np.linalg.norm(strobe - branch.z[i + 1], axis=1)) <= JOINED:
            return int(i + 1)
    return int(v.size)


def _cut(branch: Branch, size: int) -> Branch:
    """The branch up to its point ``size`` (where it joins another), with the located
    points before it, and its end saying so."""
    keep = slice(0, size + 1)  # the joining point too, so that the lines meet
    arrays = {name: getattr(branch, name)[keep] for name in
              ("values", "z", "strobe", "floquet", "monodromy", "stable", "code", "grazing",
               "tests", "arclength", "tangents")}
    return replace(branch, **arrays, special=[p for p in branch.special if p.index < size],
                   end="joined another branch")


def _same_orbit(a: np.ndarray, b: np.ndarray, tol: float = SAME_ORBIT) -> bool:
    """Same period and the same strobe points in any cyclic order (MODEL.md §10)."""
    if a.shape != b.shape:
        return False
    return all(np.any(np.all(np.abs(b - point) <= tol, axis=1)) for point in a)


def _on_branch(seed, branch: Branch, fixed, param, params, numerics) -> bool:
    """Whether the seed's orbit is an orbit of the branch at the seed's parameter: the
    branch's orbit there, from its points on either side, polished by Newton's method."""
    strobe, n, lam = seed
    if n != branch.n:
        return False
    v = branch.values
    cross = np.nonzero((v[:-1] - lam) * (v[1:] - lam) <= 0)[0]
    if cross.size == 0:
        return False
    starts = []
    for k in cross:
        w = 0.0 if v[k + 1] == v[k] else (lam - v[k]) / (v[k + 1] - v[k])
        starts.append((1 - w) * branch.z[k] + w * branch.z[k + 1])
    found = solve_orbits(parameter_rows(fixed, param, np.full(len(starts), lam), starts), n, params,
                         numerics, max_iterations=NEAR_ITERATIONS)
    return any(found.converged[k] and _same_orbit(found.strobe[k, :n], strobe)
               for k in range(len(starts)))


def _settled_orbits(values, classes, raw, branches, fixed, param, params, numerics) -> np.ndarray:
    """Per point, the code of the stable orbit that Newton's method reaches from its final
    state and that passes within SETTLED of that state: trying the period simulation
    found first, then the period of each branch that is stable there, smallest first."""
    size = values.size
    out = np.full(size, "", dtype=object)
    candidates = [{int(classes.n[i])} - {0} for i in range(size)]
    for b in branches:
        stable = b.stable
        for k in np.nonzero(stable[:-1] | stable[1:])[0]:
            lo, hi = sorted((b.values[k], b.values[k + 1]))
            for i in np.nonzero((values >= lo) & (values <= hi))[0]:
                candidates[i].add(b.n)
    pairs = [(i, n) for i in range(size) for n in sorted(candidates[i])
             if n <= numerics.n_max and np.all(np.isfinite(raw.final_state[i]))]
    if not pairs:
        return out
    rows = np.array([i for i, _ in pairs])
    n = np.array([k for _, k in pairs])
    found = solve_orbits(parameter_rows(fixed, param, values[rows], raw.final_state[rows]), n,
                         params, numerics, max_iterations=NEAR_ITERATIONS)
    first = np.where(n == classes.n[rows], 0, 1)  # the simulated period first
    for k in np.lexsort((n, first)):
        i = rows[k]
        if out[i] != "" or not (found.converged[k] and found.stable[k]):
            continue
        orbit = found.strobe[k, :found.n[k]]
        if np.min(np.linalg.norm(orbit - raw.final_state[i], axis=1)) <= SETTLED:
            out[i] = found.code[k]
    return out


def bifurcation_table(values, classified, order, fixed: dict, param: str,
                      params: ModelParams, numerics: Numerics, found: SweepBranches,
                      tol: float) -> list[Bifurcation]:
    """The located points of every branch, and the changes that only simulation sees
    (module docstring), in the sweep's order, labelled A, B, …"""
    classes = classified.classification
    entries = []
    for b, branch in enumerate(found.branches):
        for p in branch.special:
            entries.append(Bifurcation(
                param=p.param, width=p.width, kind=p.kind, label="",
                code_before=p.code_before, code_after=p.code_after, line=p.line,
                x=float(p.z[0]), branch=b, smooth=p.smooth,
                mu1=complex(p.floquet[0]), mu2=complex(p.floquet[1]), note=p.note))
    entries = _once(entries, tol)
    located = np.array([e.param for e in entries])
    grid = float(np.min(np.abs(np.diff(np.sort(values))))) if values.size > 1 else 0.0
    reach = EXPLAINED_STEPS * grid
    attractor = np.array([found.orbit_code[i] or classes.code[i] for i in range(values.size)],
                         dtype=object)
    pairs = []
    for i, j in itertools.pairwise(order):
        if attractor[i] == attractor[j]:
            continue
        lo, hi = sorted((values[i], values[j]))
        chaos = KIND_CHAOS in (classes.kind[i], classes.kind[j])
        if not chaos and located.size and np.any((located >= lo - reach)
                                                 & (located <= hi + reach)):
            continue  # a branch's located point explains it (a side that reads unresolved
            # or quasi-periodic there has not settled yet)
        pairs.append((i, j))
    entries += locate(values, classified, order, fixed, param, params, numerics, tol,
                      pairs=pairs)
    sign = 1.0 if values[order[-1]] >= values[order[0]] else -1.0
    entries.sort(key=lambda e: sign * e.param)
    return [_labelled(e, label_of(k)) for k, e in enumerate(entries)]


def _once(entries: list, tol: float) -> list:
    """Each located point once: a branch that passes the same orbit again (through a kink
    or a loop the closing test did not catch) locates its points again."""
    out = []
    for e in entries:
        if not any(o.branch == e.branch and o.kind == e.kind and o.line == e.line
                   and abs(o.param - e.param) <= max(10 * tol, o.width + e.width)
                   for o in out):
            out.append(e)
    return out


def _labelled(entry: Bifurcation, label: str) -> Bifurcation:
    return replace(entry, label=label)
