"""Basins of attraction: the attractors of a grid of initial states, identified by their
orbits, and the measures of their basins (MODEL.md §10, "Attractor identity", "Basin").

A basin is a map over (x0, v0) at fixed (ω, F, ε): each cell has run from its own start
and ended, after the transient and the record, on an attractor. :func:`identify_attractors`
names the attractors and labels every cell with one:

- **Periodic cells** are matched by their strobe points, not by their code: two cells reach
  the same attractor when the end state of one is a strobe point of the other's orbit.
  The orbit of each new attractor is confirmed by Newton shooting
  (:func:`taichi_gear.analysis.orbits.solve_orbits`) of Pⁿ from a cell's end state, which
  gives its strobe points, its code from one pass round it, and its multipliers; its least
  period d may divide the cell's n (a cell still spiralling onto a period-1 orbit can
  repeat after n periods within the tolerance), and the cell is then of the period-d
  orbit. Where shooting does
  not converge to a stable orbit, the n strobe points of one pass from the cell's end state
  stand in for them, and the attractor says it is not confirmed.
- **Aperiodic cells** (chaos, quasi-periodic) of one kind are one attractor when the boxes
  of their recorded strobe points overlap: the intersection covers at least
  :data:`SAME_BOX` of the smaller box. (A record of 100 strobe points samples a chaotic
  attractor too sparsely for its box, let alone its finite-time TLE, to be more than a
  coarse identity: two records of one attractor differ by tens of percent in both.)
- Unresolved, diverged and uncomputed cells get no attractor (label −1).

The measures (:func:`basin_measures`): basin fractions with their sampling error; the basin
entropy S_b and the boundary basin entropy S_bb of Daza et al. (Sci. Rep. 6, 31416, 2016),
whose S_bb > log 2 is a sufficient condition for a fractal boundary (with two basins
S_bb ≤ log 2 always: the test needs three or more; cells with no attractor are left out
of the boxes' shares); and the safe-basin fraction, the share
of initial states whose attractor visits only the meshing states named safe.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from taichi_gear.conventions import (
    KIND_CHAOS,
    KIND_NAMES,
    KIND_PERIODIC,
    KIND_QUASI_PERIODIC,
    VISIT_DISENGAGED,
    VISIT_DOUBLE_BACK,
    VISIT_SINGLE_BACK,
)
from taichi_gear.params import ModelParams, Numerics, ParameterError
from taichi_gear.wording import fraction_text

from .attractors import ATTRACTOR_TOL, SAME_BOX, box_overlap, on_set, same_orbit

#: Kinds of cells that reach an attractor the basin names (the others get −1).
ATTRACTOR_KINDS = (KIND_PERIODIC, KIND_CHAOS, KIND_QUASI_PERIODIC)
#: Representatives shot at once in one round of periodic identification.
ROUND = 64
#: The widest match to a confirmed orbit (see _identify_periodic).
LINEAR_MATCH = 1e-3
#: Side of the boxes of cells the basin entropy is computed on (Daza et al. 2016).
ENTROPY_BOX = 5

#: The meshing states a code can tell apart (MODEL.md §3, §5): the drive side (both
#: zones: every motion that meshes visits it), the teeth apart (a crossing of Ds or Dd, p or
#: r > 0), single-tooth back-side contact (q > 0) and double-tooth back-side contact
#: (s > 0). With the ``events`` counting the counts are entries into those states; with
#: ``sections``, crossings of their lines (MODEL.md §5.1).
SAFE_STATES = ("drive", "disengaged", "single-back", "double-back")
#: Shorthands of sets of states.
STATE_GROUPS = {"back": ("single-back", "double-back"), "all": SAFE_STATES}


def parse_safe_states(text: str) -> tuple:
    """The set of safe meshing states from a comma-separated list of SAFE_STATES (or
    STATE_GROUPS); ``drive`` is always in it."""
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    if not names:
        raise ParameterError("--safe must name at least one meshing state, got ''")
    out = {"drive"}
    for name in names:
        if name in STATE_GROUPS:
            out |= set(STATE_GROUPS[name])
        elif name in SAFE_STATES:
            out.add(name)
        else:
            raise ParameterError(f"--safe: unknown meshing state {name!r} (one of "
                                 f"{', '.join(SAFE_STATES + tuple(STATE_GROUPS))})")
    return tuple(s for s in SAFE_STATES if s in out)


def visits_of(pqrs) -> np.ndarray:
    """The meshing states other than the drive side that motions with counts (…, 4)
    (p, q, r, s, over any window) visit, as bits: 1 teeth apart (p or r > 0), 2
    single-tooth back-side (q > 0), 4 double-tooth back-side (s > 0); the map file's
    ``visits``."""
    c = np.asarray(pqrs) > 0
    return (np.where(c[..., 0] | c[..., 2], VISIT_DISENGAGED, 0)
            | np.where(c[..., 1], VISIT_SINGLE_BACK, 0)
            | np.where(c[..., 3], VISIT_DOUBLE_BACK, 0)).astype(np.int8)


def visited_states(visits: int) -> tuple:
    """The meshing states of a ``visits`` bit set (visits_of), the drive side first."""
    return ("drive", *(name for bit, name in enumerate(SAFE_STATES[1:]) if int(visits) >> bit & 1))


@dataclass
class Attractors:
    """The attractors of one basin, arrays along the attractor (id = index).

    Attributes:
        kind: (A,) KIND_* of each; n: (A,) period (0: aperiodic); code: (A,) its code
            (of the confirmed orbit, else of a cell); confirmed: (A,) its orbit converged by
            Newton shooting to a stable orbit (aperiodic: False).
        strobe: (A, N, 2) its strobe points (NaN-padded; aperiodic: a cell's end state).
        box: (A, 4) x_min, x_max, v_min, v_max of its strobe points (of a cell's record).
        floquet: (A, 2) complex multipliers of the orbit (NaN: aperiodic, unconfirmed).
        tle: (A,) top Lyapunov exponent (periodic and confirmed: ln|μ₁|/(nT); else the
            median of its cells').
        pqrs: (A, 4) counts per n periods (aperiodic: 0, as in a map's cells).
        visits: (A,) the meshing states it visits (visits_of bits; aperiodic: of all its
            cells' records).
        cells: (A,) cells of its basin; fraction, fraction_error: (A,) its share of the
            grid and the binomial standard error of that share.
        safe: (A,) it visits only safe meshing states (Basin.safe_states).
    """

    kind: np.ndarray
    n: np.ndarray
    code: np.ndarray
    confirmed: np.ndarray
    strobe: np.ndarray
    box: np.ndarray
    floquet: np.ndarray
    tle: np.ndarray
    pqrs: np.ndarray
    visits: np.ndarray
    cells: np.ndarray
    fraction: np.ndarray
    fraction_error: np.ndarray
    safe: np.ndarray

    def __len__(self) -> int:
        return int(self.kind.size)

    def names(self) -> list[str]:
        """A label per attractor: its code, told apart (``a``, ``b`` …) where two share one."""
        return lettered(self.code)


def lettered(codes) -> list[str]:
    """Each code as a label, told apart (``a``, ``b`` …) where two share one."""
    codes = [str(c) for c in codes]
    out = []
    for i, c in enumerate(codes):
        same = [j for j, d in enumerate(codes) if d == c]
        out.append(c if len(same) == 1 else f"{c} ({chr(ord('a') + same.index(i) % 26)})")
    return out


@dataclass
class Basin:
    """Attractor labels of a grid of initial states and the measures of the basins.

    Attributes:
        label: (ny, nx) attractor id of each cell, −1 where none was identified.
        attractors: the Attractors.
        unidentified: share of cells with no attractor (unresolved, diverged, uncomputed).
        entropy, boundary_entropy: S_b and S_bb (nats) on boxes of entropy_box² cells;
            boundary_boxes: boxes with more than one label.
        safe_states: the meshing states called safe; safe_fraction: share of the grid
            whose attractor visits only those.
    """

    label: np.ndarray
    attractors: Attractors
    unidentified: float
    entropy: float
    boundary_entropy: float
    boundary_boxes: int
    entropy_box: int
    safe_states: tuple
    safe_fraction: float

    @property
    def fractal(self) -> bool:
        """S_bb > log 2: a sufficient condition for a fractal boundary (Daza 2016)."""
        return bool(self.boundary_entropy > np.log(2.0))

    def summary(self) -> str:
        a = self.attractors
        parts = [f"{name} {fraction_text(f, e, c)}"
                 for name, f, e, c in zip(a.names(), a.fraction, a.fraction_error, a.cells)]
        if self.unidentified > 0:
            parts.append(f"none {100 * self.unidentified:.1f}%")
        return (f"{len(a)} attractor{'s' if len(a) != 1 else ''}: {', '.join(parts)}; "
                f"{self.entropy_text()}; safe ({'+'.join(self.safe_states)}) "
                f"{100 * self.safe_fraction:.1f}%")

    def entropy_text(self) -> str:
        """S_b and S_bb with the verdict of the ln 2 test."""
        if not np.isfinite(self.entropy):
            return (f"no basin entropy (the grid is smaller than one box of "
                    f"{self.entropy_box}×{self.entropy_box} cells)")
        verdict = ("> ln 2: a fractal boundary" if self.fractal else "≤ ln 2: no proof of a "
                   "fractal boundary")
        return f"S_b = {self.entropy:.3f}, S_bb = {self.boundary_entropy:.3f} ({verdict})"


# ---------------------------------------------------------------- identification


class BasinCells(NamedTuple):
    """The cells' classification that identification reads (ny, nx, …): kind, period,
    code string, counts (…, 4), the states visited (visits_of bits), end state (…, 2),
    strobe box (…, 4) and TLE."""

    kind: np.ndarray
    n: np.ndarray
    code: np.ndarray
    pqrs: np.ndarray
    visits: np.ndarray
    end_state: np.ndarray
    box: np.ndarray
    tle: np.ndarray

    def flat(self) -> BasinCells:
        """The same cells in one row (kind … tle of shape (C,) or (C, …))."""
        return BasinCells(self.kind.ravel(), self.n.ravel(),
                          np.asarray(self.code, dtype=object).ravel(),
                          self.pqrs.reshape(-1, 4), np.asarray(self.visits).ravel(),
                          self.end_state.reshape(-1, 2), self.box.reshape(-1, 4),
                          self.tle.ravel())


class _Shooting(NamedTuple):
    """Where a basin's orbits are shot: (ω, F, ε), the model, numerics and tables."""

    point: tuple
    params: ModelParams
    numerics: Numerics
    tables: object


def identify_attractors(cells: BasinCells, point: tuple, params: ModelParams,
                        numerics: Numerics, *, safe_states: tuple = ("drive",), tables=None,
                        entropy_box: int = ENTROPY_BOX) -> Basin:
    """The attractors of a basin and the label of every cell (see the module docstring).

    Args:
        cells: the cells' classification (BasinCells).
        point: (ω, F, ε) of the basin; params, numerics: the model and the numerics the
            cells ran with (steps per period, counting and period_tol for the matching).
        safe_states: the meshing states called safe (parse_safe_states).
    """
    shape = cells.kind.shape
    flat = cells.flat()
    label = np.full(flat.kind.size, -1, dtype=np.int64)
    tol = ATTRACTOR_TOL * numerics.period_tol
    found: list[dict] = []
    _identify_periodic(flat, _Shooting(point, params, numerics, tables), tol, label, found)
    _identify_aperiodic(flat.kind, flat.visits, flat.end_state, flat.box, flat.tle, label,
                        found)
    attractors = _attractor_table(found, label, safe_states)
    label = label.reshape(shape)
    entropy, boundary, boxes = basin_entropy(label, entropy_box)
    return Basin(label=label, attractors=attractors,
                 unidentified=float(np.mean(label < 0)) if label.size else 0.0,
                 entropy=entropy, boundary_entropy=boundary, boundary_boxes=boxes,
                 entropy_box=entropy_box, safe_states=tuple(safe_states),
                 safe_fraction=float(attractors.fraction[attractors.safe].sum()))


def _identify_periodic(cells: BasinCells, at: _Shooting, tol: float, label: np.ndarray,
                       found: list) -> None:
    """Label the periodic cells (``cells`` flat), shooting the orbit of a representative
    of each group of unlabelled cells (same n and code) in rounds, until every one is
    labelled."""
    from taichi_gear.engine.launch import point_array

    from .orbits import solve_orbits

    kind, n, code, pqrs, visits, end, tle = (cells.kind, cells.n, cells.code, cells.pqrs,
                                             cells.visits, cells.end_state, cells.tle)
    point, params, numerics, tables = at

    periodic = (kind == KIND_PERIODIC) & (n > 0) & np.all(np.isfinite(end), axis=1)
    omega = point[0]
    while True:
        left = np.nonzero(periodic & (label < 0))[0]
        if left.size == 0:
            return
        groups: dict = {}
        for i in left:  # unlabelled cells of each (n, code), up to ROUND in all
            groups.setdefault((int(n[i]), code[i]), []).append(i)
        share = max(1, ROUND // len(groups))
        reps = np.array([i for cells in groups.values() for i in cells[:share]][:ROUND])
        starts = point_array(*point, end[reps, 0], end[reps, 1])
        orbits = solve_orbits(starts, n[reps], params, numerics, tables=tables)
        for j, i in enumerate(reps):
            # a stable orbit of P^n whose least period d divides n (a cell still settling
            # onto a period-d orbit can repeat after n periods within the tolerance)
            confirmed = bool(orbits.converged[j] and orbits.stable[j])
            if confirmed:
                d = int(orbits.n[j])
                strobe = orbits.strobe[j, :d]
                entry = {"kind": KIND_PERIODIC, "n": d, "code": str(orbits.code[j]),
                         "confirmed": True, "strobe": strobe, "floquet": orbits.floquet[j],
                         "tle": float(np.log(np.abs(orbits.floquet[j, 0]))
                                      / (d * 2 * np.pi / omega)),
                         "pqrs": orbits.pqrs[j].astype(float),
                         "visits": int(visits_of(orbits.pqrs[j]))}
            else:
                strobe = _one_pass(end[i], int(n[i]), point, params, numerics, tables)
                entry = {"kind": KIND_PERIODIC, "n": int(n[i]), "code": str(code[i]),
                         "confirmed": False, "strobe": strobe,
                         "floquet": np.full(2, np.nan + 0j), "tle": float(tle[i]),
                         "pqrs": pqrs[i].astype(float), "visits": int(visits[i])}
            entry["box"] = np.array([strobe[:, 0].min(), strobe[:, 0].max(),
                                     strobe[:, 1].min(), strobe[:, 1].max()])
            # a cell whose strobe points repeat within period_tol lies up to about
            # period_tol / (1 − |μ₁|) from its orbit: a slowly contracting orbit's cells
            # are matched that far from it (at most LINEAR_MATCH)
            mu = float(np.abs(entry["floquet"][0])) if confirmed else np.nan
            entry["tol"] = (min(tol / max(1.0 - mu, 1e-3), LINEAR_MATCH) if np.isfinite(mu)
                            else tol)
            known = next((a for a, f in enumerate(found) if f["kind"] == KIND_PERIODIC
                          and f["n"] == entry["n"]
                          and same_orbit(f["strobe"], strobe, max(f["tol"], entry["tol"]))),
                         None)
            if known is None:
                known = len(found)
                found.append(entry)
            label[i] = known
            mine = np.nonzero(periodic & (label < 0) & (n % found[known]["n"] == 0))[0]
            label[mine[on_set(end[mine], found[known]["strobe"], found[known]["tol"])]] = known


def _one_pass(z, n: int, point, params, numerics, tables) -> np.ndarray:
    """The n strobe points z, P(z), …, Pⁿ⁻¹(z) of one pass from z (the recorded strobe
    points that stand in for an orbit shooting did not confirm)."""
    from taichi_gear.engine.launch import point_array

    from .orbits import PassRecord, evaluate_passes

    record = PassRecord.empty(1, n)
    evaluate_passes(point_array(*point, z[0], z[1]), np.array([n]), np.array([0]), params,
                    numerics, tables, record)
    return np.concatenate([np.asarray(z, float)[None], record.strobe[0, :n - 1]])


def _identify_aperiodic(kind, visits, end, box, tle, label, found) -> None:
    """Label the chaotic and quasi-periodic cells: one attractor per kind and cluster of
    overlapping strobe boxes (no TLE test: see the module docstring)."""
    for k in (KIND_CHAOS, KIND_QUASI_PERIODIC):
        cells = np.nonzero((kind == k) & (label < 0) & np.all(np.isfinite(box), axis=1))[0]
        reps: list[int] = []
        for i in cells:
            for r in reps:
                if box_overlap(box[i], found[label[r]]["box"]) >= SAME_BOX:
                    label[i] = label[r]
                    break
            else:
                label[i] = len(found)
                reps.append(i)
                found.append({"kind": k, "n": 0, "code": KIND_NAMES[k], "confirmed": False,
                              "strobe": end[i][None], "floquet": np.full(2, np.nan + 0j),
                              "box": box[i].astype(float), "tle": np.nan,
                              "pqrs": np.zeros(4), "visits": 0})
        for a in {int(label[r]) for r in reps}:  # their TLE, states, box: of all their cells
            mine = label == a
            found[a]["box"] = np.array([box[mine, 0].min(), box[mine, 1].max(),
                                        box[mine, 2].min(), box[mine, 3].max()])
            found[a]["tle"] = float(np.nanmedian(tle[mine]))
            found[a]["visits"] = int(np.bitwise_or.reduce(visits[mine].astype(np.int64)))


def _attractor_table(found: list[dict], label: np.ndarray, safe_states: tuple) -> Attractors:
    """The Attractors from the identified entries, with their basins' fractions."""
    count = len(found)
    longest = max([f["strobe"].shape[0] for f in found] + [1])
    strobe = np.full((count, longest, 2), np.nan)
    for a, f in enumerate(found):
        strobe[a, :f["strobe"].shape[0]] = f["strobe"]
    cells = np.bincount(label[label >= 0], minlength=count)[:count] if count else np.zeros(0, int)
    total = max(label.size, 1)
    fraction = cells / total
    safe = np.array([set(visited_states(f["visits"])) <= set(safe_states) for f in found], bool)
    column = lambda key, dtype: np.array([f[key] for f in found], dtype=dtype)
    return Attractors(
        kind=column("kind", np.int8).reshape(count), n=column("n", np.int16).reshape(count),
        code=np.array([f["code"] for f in found], dtype=object),
        confirmed=column("confirmed", bool).reshape(count), strobe=strobe,
        box=np.array([f["box"] for f in found], float).reshape(count, 4),
        floquet=np.array([f["floquet"] for f in found], complex).reshape(count, 2),
        tle=column("tle", float).reshape(count),
        pqrs=np.array([f["pqrs"] for f in found], float).reshape(count, 4),
        visits=column("visits", np.int8).reshape(count),
        cells=cells.astype(np.int64), fraction=fraction,
        fraction_error=np.sqrt(fraction * (1.0 - fraction) / total), safe=safe)


# ---------------------------------------------------------------- measures


def basin_entropy(label: np.ndarray, side: int = ENTROPY_BOX) -> tuple[float, float, int]:
    """(S_b, S_bb, boundary boxes) of a labelled grid (Daza et al., Sci. Rep. 6, 31416,
    2016): the grid is cut into boxes of side × side cells (a partial box at the far edges
    is left out); in each box the Gibbs entropy S_i = −Σ_j p_ij ln p_ij of the shares p_ij
    of the attractors among its identified cells (label −1, no attractor, is left out: an
    unresolved cell is not a basin, and would make a box of one basin a boundary box);
    S_b is the mean of S_i over the boxes with an identified cell, S_bb the mean over the
    boxes with more than one attractor. NaN where no whole box fits or none has one."""
    if side < 1:
        raise ParameterError(f"the entropy box must be >= 1 cell, got {side}")
    ny, nx = label.shape
    by, bx = ny // side, nx // side
    if by == 0 or bx == 0:
        return float("nan"), float("nan"), 0
    boxes = (label[:by * side, :bx * side].reshape(by, side, bx, side)
             .transpose(0, 2, 1, 3).reshape(by * bx, side * side))
    identified = (boxes >= 0).sum(axis=1)
    boxes = boxes[identified > 0]
    if boxes.size == 0:
        return float("nan"), float("nan"), 0
    values = np.unique(boxes[boxes >= 0])
    shares = np.stack([(boxes == v).sum(axis=1) for v in values], axis=1) / identified[
        identified > 0, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(shares > 0, -shares * np.log(shares), 0.0)
    entropy = terms.sum(axis=1)
    boundary = (shares > 0).sum(axis=1) > 1
    s_bb = float(entropy[boundary].mean()) if boundary.any() else 0.0
    return float(entropy.mean()), s_bb, int(boundary.sum())
