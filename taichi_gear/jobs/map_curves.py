"""The bifurcation curves of a behaviour map, traced and written into its file.

:func:`traced_curves` traces the curves of a complete map
(:func:`taichi_gear.analysis.curve_seeds.map_curves`) and gives the writer of its file's
``curves`` group (:mod:`taichi_gear.files.curve_table`): a map traced with its curves
writes them into its final file as it finishes (``behaviour_map(finishing=…)``, the
batch). :func:`map_file_curves` does the same for a finished map file, whose group is
written through a copy that replaces the file only when complete, so an interrupted or
failed run leaves it as it was. :func:`curve_lines` gives one line per curve;
:func:`curve_crossings` solves where the stored curves cross a value of a parameter
(``curves FILE --at``) and adds them to the file's table.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from taichi_gear.conventions import STATE_AXES
from taichi_gear.errors import UserError
from taichi_gear.files.curve_table import (
    CurveTable,
    write_crossings,
    write_curves,
    write_curves_group,
)
from taichi_gear.files.hdf5 import writability_problem
from taichi_gear.files.locks import writes


class CurveFileError(ValueError, UserError):
    """A file whose curves cannot be traced or read; the message names it and why."""


def curve_lines(table: CurveTable) -> list[str]:
    """One line per curve: its id, kind, period, codes, end points, points and ends; one
    per meeting, and one per reason why boundaries have no curve."""
    from taichi_gear.analysis.curve_seeds import BOUNDARY_REASONS

    lines = []
    x_name, y_name = table.axes
    for c in range(table.count):
        rows = table.rows(c)
        d = {k: v[rows] for k, v in table.data.items()}
        label = d["kind"][0] + (f" {d['line'][0]}" if d["line"][0] else "")
        first = f"({x_name} {d['x_value'][0]:.6g}, {y_name} {d['y_value'][0]:.6g})"
        last = f"({x_name} {d['x_value'][-1]:.6g}, {y_name} {d['y_value'][-1]:.6g})"
        ends = table.ends[c] if c < len(table.ends) else ""
        note = d["cell_note"][0]
        lines.append(f"curve {c}: {label}, period {int(d['n'][0])}, {d['code_before'][0]} | "
                     f"{d['code_after'][0]}, from {first} to {last}, {rows.size} points"
                     + (f" (ends: {ends})" if ends else "") + (f"; {note}" if note else ""))
    m = table.meetings
    for k in range(0 if m is None else len(m["curve_a"])):
        where = f"({x_name} {m['x_value'][k]:.6g}, {y_name} {m['y_value'][k]:.6g})"
        a, b = int(m["curve_a"][k]), int(m["curve_b"][k])
        lines.append(f"meeting: curves {a} and {b} cross at {where}" if m["kind"][k] ==
                     "crossing" else f"meeting: curve {a} ends on curve {b} at {where}")
    for reason, count in table.reason_counts().items():
        lines.append(f"boundaries with no curve across them: {count} {reason} "
                     f"({BOUNDARY_REASONS[reason]})")
    return lines


def curves_problem(x, y, subject: str = "this is a") -> str | None:
    """Why a map over the axes ``x``, ``y`` can have no curves (a plane of initial
    states, or fewer than 2 points along an axis), in one line starting with ``subject``;
    None where it can. Asked before a map with --curves is computed, and of a map file."""
    on_states = [a.name for a in (x, y) if a.name in STATE_AXES]
    if on_states:
        return (f"{subject} map over the initial state ({', '.join(on_states)}): "
                "bifurcation curves need a plane of two of omega, F, eps")
    if x.num < 2 or y.num < 2:
        return (f"{subject} {x.num}×{y.num} map: its curves need at least 2 points along "
                "each axis")
    return None


def check_map_file(path, writable: bool = True):
    """The map file at ``path`` as a MapResult, if it can have curves: a finished map of at
    least 2 × 2 points (that can be rewritten, if ``writable``); else a CurveFileError
    naming the problem."""
    from taichi_gear.files.hdf5 import read_problem

    from .maps import MapResult

    path = Path(path)
    try:
        result = MapResult.load(path)
    except (OSError, ValueError, KeyError) as err:
        raise CurveFileError(f"cannot read {str(path)!r} as a map file: "
                             f"{read_problem(path, err)}") from None
    if not result.complete:
        raise CurveFileError(f"{str(path)!r} is an unfinished map: finish it first "
                             "(run the map again, or the batch with --resume)")
    problem = curves_problem(result.x, result.y, f"{str(path)!r} is a")
    problem = problem or (writability_problem(path) if writable else None)
    if problem:
        raise CurveFileError(problem)
    return result


def stored_curves(path) -> CurveTable:
    """The curves the map file at ``path`` holds (read with the map); a CurveFileError if
    it is not a map that can have curves, or holds none yet."""
    table = check_map_file(path, writable=False).curves
    if table is None:
        raise CurveFileError(f"{str(path)!r} holds no curves yet: run taichi-gear curves "
                             f"{path}")
    return table


@writes("path")
def map_file_curves(path, *, progress=None) -> tuple:
    """Trace the curves of the map file at ``path`` and write them into it; returns (what
    was found: analysis.curve_seeds.MapCurves, seconds taken). The file's lock is held
    from the start (files.locks): no other run writes it meanwhile."""
    result = check_map_file(path)
    found, elapsed, group = _trace(result, progress)
    write_curves(path, **group)
    return found, elapsed


def traced_curves(result, *, progress=None) -> tuple:
    """Trace the curves of the complete map ``result`` (a MapResult of at least 2 × 2
    points over two parameters); returns (what was found: analysis.curve_seeds.MapCurves,
    seconds taken, a function that writes them as the ``curves`` group of an open map
    file: what MapFile.finish takes)."""
    found, elapsed, group = _trace(result, progress)
    return found, elapsed, lambda f: write_curves_group(f, **group)


def _trace(result, progress) -> tuple:
    """(found, seconds, the curves group's contents by write_curves' keywords)."""
    from taichi_gear.analysis.curve_seeds import map_curves

    started = time.monotonic()
    found = map_curves(result, result.params, result.numerics, progress=progress)
    elapsed = time.monotonic() - started
    group = {"curves": found.curves, "axes": (result.x.name, result.y.name),
             "elapsed": elapsed, "crossed": (int(found.crossed.sum()), int(found.crossed.size)),
             "meetings": found.meetings, "boundaries": uncrossed_boundaries(result, found),
             "polyline": _polyline(found.refinement)}
    return found, elapsed, group


def _polyline(refined) -> tuple:
    """The curves group's polyline attributes (analysis.curves.Refinement)."""
    from taichi_gear.analysis.polylines import POLYLINE_TOL

    return (POLYLINE_TOL, float(refined.largest_gap), int(refined.unsolved))


def curves(path, *, progress=None) -> CurveTable:
    """Trace the period-doubling, fold and grazing curves across the finished map file at
    ``path`` (what ``taichi-gear curves FILE`` does), write them into it, and return them
    as the file now holds them (``taichi_gear.curves``). ``progress`` is called with
    (boundaries done, boundaries in all)."""
    map_file_curves(path, progress=progress)
    return stored_curves(path)


def uncrossed_boundaries(result, found) -> dict:
    """The rows of the curves group's ``boundaries`` (schema.BOUNDARY_FIELDS): each pair
    of differing cells no curve crosses, at the midpoint between its cells, with why."""
    pairs, rows = found.pairs, np.nonzero(~found.crossed)[0]
    xv, yv = result.x.values, result.y.values
    return {"reason": found.reasons[rows].astype(object),
            "along": np.where(pairs.along_row[rows], "x", "y").astype(object),
            "x_value": 0.5 * (xv[pairs.ja[rows]] + xv[pairs.jb[rows]]),
            "y_value": 0.5 * (yv[pairs.ia[rows]] + yv[pairs.ib[rows]])}


#: The tolerance of a crossing on the curve's extended system (analysis.curves.CURVE_TOL).
CROSSING_TOL = 1e-10


def parse_at(text: str) -> tuple:
    """``F=0.1`` → ("F", 0.1): a parameter of the map's plane held at a value."""
    name, sep, value = str(text).partition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not sep or not name.strip() or not np.isfinite(number):
        raise CurveFileError(f"--at {text!r}: give a parameter and its value, e.g. F=0.1 or "
                             "omega=1.9")
    return name.strip(), number


@writes("path")
def curve_crossings(path, at, *, tol: float = CROSSING_TOL) -> list:
    """Where each curve of the map file at ``path`` crosses each value of ``at`` (pairs
    (parameter, value), or texts ``F=0.1``): solved on the curve's extended system with
    that parameter held, to ``tol``, each with its error (analysis.curves.Crossing).
    They are added to the file's ``curves/crossings`` table, replacing any of the same
    parameter and value (what ``taichi-gear curves FILE --at`` does;
    ``taichi_gear.crossings``)."""
    from taichi_gear.analysis.curve_seeds import map_plane
    from taichi_gear.analysis.curves import crossings

    at = [parse_at(a) if isinstance(a, str) else (str(a[0]), float(a[1])) for a in at]
    if not (tol > 0):
        raise CurveFileError(f"--tol must be > 0, got {tol!r}")
    result = check_map_file(path)
    table = result.curves
    if table is None:
        raise CurveFileError(f"{str(path)!r} holds no curves yet: run taichi-gear curves "
                             f"{path}")
    plane = map_plane(result, result.params, result.numerics)
    for name, _ in at:
        if name not in plane.axes:
            raise CurveFileError(f"--at {name}: the map's plane is {plane.axes[0]} × "
                                 f"{plane.axes[1]}; hold one of those")
    curves = stored_curve_objects(table, plane)
    found = [c for name, value in at for c in crossings(plane, curves, name, value, tol)]
    write_crossings(path, _crossing_rows(table, found, at), table.axes)
    return found


def stored_curve_objects(table: CurveTable, plane) -> list:
    """The curves of a map file's table as analysis.curves.Curve objects, their ids kept."""
    from taichi_gear.analysis.curves import Curve

    out = []
    for c in range(table.count):
        d = {k: v[table.rows(c)] for k, v in table.data.items()}
        out.append(Curve(
            axes=plane.axes, fixed=plane.fixed, kind=str(d["kind"][0]), line=str(d["line"][0]),
            n=int(d["n"][0]), code_before=str(d["code_before"][0]),
            code_after=str(d["code_after"][0]), cell_before=str(d["cell_before"][0]),
            cell_after=str(d["cell_after"][0]),
            y=np.column_stack([d["state_x"], d["state_v"], d["x_value"], d["y_value"]]),
            floquet=d["floquet/re"] + 1j * d["floquet/im"], stable=d["stable"].astype(bool),
            code=d["code"], checked=d["segment_checked"], ends=tuple((table.ends[c] if c < len(table.ends) else " / ")
                                       .split(" / ", 1)), id=c))
    return out


def _crossing_rows(table: CurveTable, found: list, at: list) -> dict:
    """The crossings table: the rows already stored but those of the values asked now,
    then the new ones (schema.CROSSING_FIELDS)."""
    old = table.crossings
    asked = {(name, value) for name, value in at}
    keep = ([] if old is None else
            [i for i in range(len(old["curve"]))
             if (str(old["axis"][i]), float(old["value"][i])) not in asked])
    rows = {name: list(np.asarray(values)[keep]) for name, values in (old or {}).items()}
    new = {"curve": [c.curve.id for c in found], "axis": [c.axis for c in found],
           "value": [c.value for c in found], "x_value": [c.y[2] for c in found],
           "y_value": [c.y[3] for c in found], "error": [c.error for c in found],
           "bracket": [c.bracket for c in found],
           "state_x": [c.y[0] for c in found], "state_v": [c.y[1] for c in found]}
    return {name: np.array(rows.get(name, []) + values,
                           dtype=object if name == "axis" else None)
            for name, values in new.items()}


def crossing_lines(found: list, at: list) -> list:
    """One line per crossing (the curve, the value it crosses, where, ± its bracket's
    half-width, or the Newton estimate where it has none, said so), in the order of
    ``at``; one for a value that no curve crosses."""
    lines = []
    for name, value in (parse_at(a) if isinstance(a, str) else a for a in at):
        mine = [c for c in found if c.axis == name and c.value == value]
        for c in mine:
            curve = c.curve
            label = curve.kind + (f" {curve.line}" if curve.line else "")
            width = (f"± {c.bracket:.1e} (bracket)" if np.isfinite(c.bracket) else
                     f"± {c.error:.1e} (estimate, no bracket)" if np.isfinite(c.error) else
                     "(no bracket, no estimate)")
            # to 15 digits: rounding moves it by far less than its narrowest bracket
            lines.append(f"curve {curve.id} ({label}, period {curve.n}) crosses {name} = "
                         f"{value:.10g} at {c.other} = {c.at:.15g} {width}")
        if not mine:
            lines.append(f"no curve crosses {name} = {value:.10g}")
    return lines
