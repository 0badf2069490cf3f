"""Bifurcations along a followed sweep: located by parallel bisection, named by mechanism.

Wherever the code changes between neighbours of a sweep (in the order it was followed),
the parameter interval between them is cut into ``PROBES + 1`` parts; each probe starts
from the state the last point before the change ended in (so it stays on that branch as
long as the branch exists), all probes of all intervals in one kernel launch. The first
probe whose code differs closes the interval; this repeats until the interval is shorter
than the tolerance. The mechanism is read from the two sides of the located interval
(the last point with the old code, the first with the new one):

* ``period-doubling``: a real Floquet multiplier near −1 on either side;
* ``fold``: a real multiplier near +1 (or a jump to another attractor where a multiplier
  nears +1: the branch ends);
* ``neimark-sacker``: a complex pair of modulus near 1;
* ``grazing``: the period is the same on both sides but a count p, q, r or s changes, and
  the grazing indicator of that line (the distance at which an extremum of x turns short
  of it) is below GRAZING_NEAR on one side: the extremum reaches the line; ``line``
  names it;
* ``chaos-onset`` / ``chaos-end``: the TLE changes sign between periodic and chaos;
* ``jump``: none of these.

"Near" is within CRITICAL of the critical value: at the located point, within the
tolerance of the bifurcation, a smooth multiplier is that close. Next to a bifurcation the
motion settles slowly, so a probe on the new side may end unresolved; the side after is
then the sweep's own next point (its code, kind and multipliers), at the located value.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

from .conventions import KIND_CHAOS, KIND_PERIODIC, SECTION_LINES, SECTIONS
from .launch import point_array
from .runner import run_classified

#: Probes per interval and pass: one kernel launch shrinks every interval 8-fold.
PROBES = 7
#: How close to its critical value a multiplier must be to name the mechanism.
CRITICAL = 0.2
#: How close an extremum of x must come to a section line (the grazing indicator, on one
#: side of the located transition) to name a change of its count a grazing.
GRAZING_NEAR = 0.02
MECHANISMS = ("period-doubling", "fold", "neimark-sacker", "grazing", "chaos-onset",
              "chaos-end", "jump")


@dataclass(frozen=True)
class Side:
    """The classification of one side of a transition."""

    value: float
    code: str
    kind: int
    n: int
    pqrs: tuple
    tle: float
    floquet: np.ndarray
    state: np.ndarray  # the end state (where the next probe starts)
    graze: np.ndarray  # (4,) the grazing indicator of each section line


@dataclass(frozen=True)
class Bifurcation:
    """One located transition: the parameter (for a period-doubling, fold or
    Neimark–Sacker, where the old branch's multiplier reaches its critical value; else the
    midpoint of the final interval) and the width of the final interval, the mechanism, its label (A, B, … in sweep order), the codes on
    both sides, and the section line of a grazing (else empty)."""

    param: float
    width: float
    kind: str
    label: str
    code_before: str
    code_after: str
    line: str
    x: float = float("nan")  # x at t = mT on the old branch at the point: where to draw it


def _side(value, cls, raw, i) -> Side:
    return Side(float(value), str(cls.code[i]), int(cls.kind[i]), int(cls.n[i]),
                tuple(int(c) for c in cls.pqrs[i]), float(cls.tle[i]), cls.floquet[i].copy(),
                raw.final_state[i].copy(), raw.graze[i].copy())


def mechanism(before: Side, after: Side) -> tuple[str, str]:
    """(mechanism, line) of a transition from its two sides (see the module docstring)."""
    for side in (before, after):
        mu = side.floquet
        if side.kind != KIND_PERIODIC or not np.all(np.isfinite(mu)):
            continue
        real = abs(mu[0].imag) < 1e-9
        if real and np.min(np.abs(mu.real + 1.0)) < CRITICAL:
            return "period-doubling", ""
        if real and np.min(np.abs(mu.real - 1.0)) < CRITICAL:
            return "fold", ""
        if not real and abs(abs(mu[0]) - 1.0) < CRITICAL:
            return "neimark-sacker", ""
    if (before.kind == after.kind == KIND_PERIODIC and before.n == after.n
            and before.pqrs != after.pqrs):
        changed = next(i for i, (a, b) in enumerate(zip(before.pqrs, after.pqrs)) if a != b)
        near = np.nanmin([before.graze[changed], after.graze[changed], np.inf])
        if near < GRAZING_NEAR:  # an extremum of x at the line: it grazes
            return "grazing", SECTION_LINES[SECTIONS[changed]]
    if before.kind != KIND_CHAOS and after.kind == KIND_CHAOS:
        return "chaos-onset", ""
    if before.kind == KIND_CHAOS and after.kind != KIND_CHAOS:
        return "chaos-end", ""
    return "jump", ""


def label_of(index: int) -> str:
    """A, B, …, Z, AA, AB, …"""
    text = ""
    index += 1
    while index:
        index, rest = divmod(index - 1, 26)
        text = chr(ord("A") + rest) + text
    return text


def locate(values, classified, order, fixed: dict, param: str, params, numerics,
           tol: float) -> list[Bifurcation]:
    """The transitions of a followed sweep, located to ``tol`` and named.

    values: the sweep's parameter values; classified: its Classified run (point order);
    order: the order in which it was followed; fixed: the other two of ω, F, ε."""
    cls, raw = classified.cls, classified.raw
    open_ = []  # [before, after] per transition, in sweep order
    for i, j in itertools.pairwise(order):
        if cls.code[i] != cls.code[j]:
            open_.append([_side(values[i], cls, raw, i), _side(values[j], cls, raw, j)])
    landed = [after for _, after in open_]  # where the sweep itself went
    branch = [[before] for before, _ in open_]  # the old branch's points, nearest last
    while True:
        wide = [k for k, (b, a) in enumerate(open_) if abs(a.value - b.value) > tol]
        if not wide:
            break
        rows, owners = [], []
        for k in wide:
            b, a = open_[k]
            for p in range(1, PROBES + 1):
                v = b.value + (a.value - b.value) * p / (PROBES + 1)
                rows.append((v, b.state))
                owners.append(k)
        columns = {**fixed, param: np.array([v for v, _ in rows])}
        states = np.array([s for _, s in rows])
        points = point_array(columns["omega"], columns["F"], columns["eps"], states[:, 0],
                             states[:, 1])
        # one hit kept per line: the kernel then tracks the grazing indicator
        probed = run_classified(points, params, numerics, max_hits=1)
        at = 0
        for k in wide:
            b, a = open_[k]
            new_before, new_after = b, a
            for p in range(PROBES):
                side = _side(rows[at + p][0], probed.cls, probed.raw, at + p)
                if side.code != b.code:
                    new_after = side
                    break
                new_before = side
                branch[k].append(side)
            open_[k] = [new_before, new_after]
            at += PROBES
    found = []
    for index, (b, a) in enumerate(open_):
        if a.kind != KIND_PERIODIC and a.kind != KIND_CHAOS and landed[index].kind == KIND_PERIODIC:
            # next to a bifurcation the motion settles slowly (its multiplier is near the
            # unit circle), so a probe can end unresolved: the sweep's own next point says
            # where the branch goes
            a = replace(landed[index], value=a.value)
        kind, line = mechanism(b, a)
        where = _by_multiplier(kind, branch[index], landed[index].value)
        found.append(Bifurcation(where if where is not None else 0.5 * (b.value + a.value),
                                 abs(a.value - b.value), kind, label_of(index), b.code,
                                 a.code, line, float(b.state[0])))
    return found


def _by_multiplier(kind: str, branch: list, limit: float) -> float | None:
    """Where the old branch's multiplier reaches its critical value (−1, +1 or modulus 1),
    by linear interpolation through its two points nearest the transition, kept within
    the sweep's own interval of the change (up to ``limit``); None if the
    mechanism has no multiplier or the branch gives no two. Next to a bifurcation the
    motion settles slowly, so the code changes a little before the multiplier reaches the
    critical value: the multiplier places the bifurcation better than the code."""
    metric = {"period-doubling": lambda mu: np.min(mu.real) + 1.0,
              "fold": lambda mu: np.max(mu.real) - 1.0,
              "neimark-sacker": lambda mu: np.abs(mu[0]) - 1.0}.get(kind)
    points = [s for s in branch if s.kind == KIND_PERIODIC and np.all(np.isfinite(s.floquet))]
    if metric is None or len(points) < 2:
        return None
    (v0, f0), (v1, f1) = ((s.value, metric(s.floquet)) for s in points[-2:])
    if f1 == f0:
        return None
    root = v1 - f1 * (v1 - v0) / (f1 - f0)
    lo, hi = sorted((v1, limit))
    return float(min(max(root, lo), hi))  # within the sweep's interval of the change


def table(bifurcations: list[Bifurcation], param: str) -> str:
    """The located bifurcations as a text table, a row each."""
    if not bifurcations:
        return "no bifurcation: the code is the same along the whole sweep"
    head = f"{'':2} {param:>10} {'± width/2':>10}  {'mechanism':16} {'before':>18} → after"
    rows = [f"{b.label:2} {b.param:10.6f} {b.width / 2:10.2g}  "
            f"{b.kind + (f' ({b.line})' if b.line else ''):16} {b.code_before:>18} → "
            f"{b.code_after}" for b in bifurcations]
    return "\n".join([head, *rows])
