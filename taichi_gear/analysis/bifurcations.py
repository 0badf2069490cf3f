"""Changes along a followed sweep that only simulation sees, located by parallel bisection.

The bifurcations of periodic orbits (period-doubling, fold, Neimark–Sacker, grazing) are
located on the continued branches, on their test functions (taichi_gear.analysis.continuation,
taichi_gear.analysis.branching). What is left is a change of the simulated attractor that no
branch explains: periodic motion turning chaotic (``chaos-onset``), chaos ending
(``chaos-end``), and any other loss of the attractor (``jump``).

Each such change between neighbours of the sweep, in the order it was followed, is
placed as follows. The parameter interval between them is cut into ``PROBES + 1`` parts.
Each probe starts from the state the last point before the change ended in, so it stays
on that attractor as long as it exists. All probes of all intervals run in one kernel
launch. The first probe whose code differs closes the interval. This repeats until the
interval is shorter than the tolerance. The located value is the midpoint of the final
interval, and its ± is half that interval. The mechanism is read from the kinds of the
two sides.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

from taichi_gear.conventions import KIND_CHAOS, KIND_PERIODIC
from taichi_gear.engine.launch import point_array
from taichi_gear.point_fields import point_dataclass

from .runner import run_classified

#: Probes per interval and pass: one kernel launch shrinks every interval 8-fold.
PROBES = 7
MECHANISMS = ("period-doubling", "fold", "neimark-sacker", "grazing", "chaos-onset",
              "chaos-end", "jump")
#: The mechanisms this module names; the others come from the branches.
SIMULATED = ("chaos-onset", "chaos-end", "jump")


#: A point's classification as plain values (point_fields.POINT_FIELDS).
PointValues = point_dataclass("PointValues", "One point's classification, plain values.",
                              frozen=True)


@dataclass(frozen=True)
class Side(PointValues):
    """The classification of one side of a transition (the point fields, inherited), where
    it was found and what the next probe needs."""

    value: float
    state: np.ndarray  # the end state (where the next probe starts)
    graze: np.ndarray  # (4,) the grazing indicator of each section line


@dataclass(frozen=True)
class Bifurcation:
    """One located change along a sweep.

    Attributes:
        param: where it is; width: the final bracket (± width/2), of the test function's
            root on a branch, or of the bisection for what only simulation sees.
        kind: one of MECHANISMS; label: A, B, … in sweep order; line: the section line
            of a grazing, else ''.
        code_before, code_after: the codes on either side (of the branch, or of the
            simulated attractor).
        x: x at t = mT there (on the branch, or the last state before): where to draw it.
        branch: the id of the branch it was located on (-1: only simulation sees it).
        smooth: the test function passed through zero (False: the multipliers jumped
            across the critical value, a non-smooth bifurcation).
        mu1, mu2: the Floquet multipliers at the point (NaN for what only simulation sees).
        note: what the codes do not say (a period-doubling's after-code that is not the
            doubled orbit's, and why), else ''.
    """

    param: float
    width: float
    kind: str
    label: str
    code_before: str
    code_after: str
    line: str
    x: float = float("nan")
    branch: int = -1
    smooth: bool = True
    mu1: complex = complex(float("nan"), float("nan"))
    mu2: complex = complex(float("nan"), float("nan"))
    note: str = ""


def _side(value, classes, raw, i) -> Side:
    return Side(value=float(value), **classes.point(i), state=raw.final_state[i].copy(),
                graze=raw.graze[i].copy())


def mechanism(before: Side, after: Side) -> tuple[str, str]:
    """(mechanism, line) of a change that only simulation sees, from its two sides."""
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
           tol: float, pairs=None) -> list[Bifurcation]:
    """Changes of a followed sweep, located to ``tol`` by bisection and named from the
    kinds of their sides (chaos-onset, chaos-end, jump).

    values: the sweep's parameter values; classified: its Classified run (point order);
    order: the order in which it was followed; fixed: the other two of ω, F, ε;
    pairs: the (before, after) neighbours to locate (default every change of code)."""
    classes, raw = classified.classification, classified.raw
    if pairs is None:
        pairs = [(i, j) for i, j in itertools.pairwise(order) if classes.code[i] != classes.code[j]]
    open_ = [[_side(values[i], classes, raw, i), _side(values[j], classes, raw, j)] for i, j in pairs]
    landed = [after for _, after in open_]  # where the sweep itself went
    while True:
        wide = [k for k, (b, a) in enumerate(open_) if abs(a.value - b.value) > tol]
        if not wide:
            break
        rows = []
        for k in wide:
            b, a = open_[k]
            rows += [(b.value + (a.value - b.value) * p / (PROBES + 1), b.state)
                     for p in range(1, PROBES + 1)]
        columns = {**fixed, param: np.array([v for v, _ in rows])}
        states = np.array([s for _, s in rows])
        points = point_array(columns["omega"], columns["F"], columns["eps"], states[:, 0],
                             states[:, 1])
        probed = run_classified(points, params, numerics, max_hits=1)
        at = 0
        for k in wide:
            b, a = open_[k]
            new_before, new_after = b, a
            for p in range(PROBES):
                side = _side(rows[at + p][0], probed.classification, probed.raw, at + p)
                if side.code != b.code:
                    new_after = side
                    break
                new_before = side
            open_[k] = [new_before, new_after]
            at += PROBES
    found = []
    for index, (b, a) in enumerate(open_):
        if a.kind not in (KIND_PERIODIC, KIND_CHAOS) and landed[index].kind == KIND_PERIODIC:
            # next to a change the motion settles slowly, so a probe can end unresolved:
            # the sweep's own next point says where the attractor goes
            a = replace(landed[index], value=a.value)
        kind, line = mechanism(b, a)
        found.append(Bifurcation(0.5 * (b.value + a.value), abs(a.value - b.value), kind,
                                 label_of(index), b.code, a.code, line, float(b.state[0])))
    return found


def mechanism_text(b: Bifurcation) -> str:
    """The mechanism with its line and, where the multipliers jumped, ``non-smooth``."""
    text = b.kind + (f" ({b.line})" if b.line else "")
    return text + (" non-smooth" if not b.smooth else "")


def multiplier_text(mu: complex) -> str:
    if not np.isfinite(mu.real):
        return ""
    if abs(mu.imag) > 1e-12:
        return f"{mu.real:+.6f}{mu.imag:+.6f}i"
    return f"{mu.real:+.6f}"


def table(bifurcations: list[Bifurcation], param: str) -> str:
    """The located bifurcations as a text table, a row each: the branch they lie on
    (- for what only simulation sees) and the multipliers there."""
    if not bifurcations:
        return "no bifurcation: the code is the same along the whole sweep"
    head = (f"{'':2} {param:>12} {'± width/2':>9}  {'mechanism':26} {'before':>16} → "
            f"{'after':16} {'branch':>6}  multipliers")
    rows = []
    for b in bifurcations:
        rows.append(f"{b.label:2} {b.param:12.9f} {b.width / 2:9.1e}  {mechanism_text(b):26} "
                    f"{b.code_before:>16} → {b.code_after:16} "
                    f"{(str(b.branch) if b.branch >= 0 else '-'):>6}  "
                    f"{multiplier_text(b.mu1)} {multiplier_text(b.mu2)}".rstrip())
        if b.note:  # what the codes do not say, on a line of its own
            rows.append(f"{'':26}({b.note})")
    return "\n".join([head, *rows])
