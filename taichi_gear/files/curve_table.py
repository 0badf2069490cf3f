"""A map file's ``curves`` group (schema.CURVE_FIELDS): written from traced curves, read
back as a :class:`CurveTable`.

A map traced with its curves (``map --curves``, a batch's ``curves = true``) gets the
group in its final file as that is written (files.map_file.MapFile.finish). Into a
finished file (``taichi-gear curves FILE``) the group is written through a complete copy
beside it, which then replaces the file (``os.replace``), so a run that fails or is
interrupted leaves the file as it was.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .schema import (
    BOUNDARY_FIELDS,
    CROSSING_FIELDS,
    CURVE_FIELDS,
    MEETING_FIELDS,
    N_MULTIPLIERS,
    dimension_scale,
    read_fields,
    write_fields,
)

#: The curves group of a map file.
GROUP = "curves"


@dataclass(frozen=True)
class CurveTable:
    """A map file's curves: the ``curves`` group's datasets (by field name, the map's axis
    parameters as ``x_value``, ``y_value``), the axis names, why each curve ended, and
    where curves meet (the ``meetings`` group's datasets, likewise), and the boundaries
    between differing cells that no curve crosses, with why (``boundaries``, likewise;
    None in a file written before they were), and the crossings of values asked for
    (``crossings``, likewise: ``curves FILE --at``; None where none were)."""

    data: dict
    axes: tuple
    ends: list
    meetings: dict | None = None
    boundaries: dict | None = None
    crossings: dict | None = None

    def reason_counts(self) -> dict:
        """How many boundaries have no curve across them, by reason."""
        return {} if self.boundaries is None else counted(self.boundaries["reason"])

    @property
    def count(self) -> int:
        return int(self.data["curve"].max()) + 1 if self.data["curve"].size else 0

    def rows(self, curve: int) -> np.ndarray:
        return np.nonzero(self.data["curve"] == curve)[0]


def counted(reasons) -> dict:
    """How often each reason occurs, the most frequent first."""
    names, counts = np.unique(np.asarray(reasons).astype(str), return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return {str(names[i]): int(counts[i]) for i in order}


def cell_note(curve) -> str:
    """Why the map cells a curve's seed lies between read otherwise than the orbits on
    either side of it ('' where they agree, or the curve has no cells)."""
    notes = []
    for side, orbit, cell in (("before", curve.code_before, curve.cell_before),
                              ("after", curve.code_after, curve.cell_after)):
        if not cell or cell == orbit:
            continue
        why = (cell if cell in ("chaos", "unresolved", "quasi-periodic", "diverged")
               else "another attractor, or another bifurcation between it and the curve")
        notes.append(f"the cell {side} reads {cell} ({why})" if why != cell
                     else f"the cell {side} is {cell}")
    return "; ".join(notes)


def curves_table(curves: list) -> dict:
    """The rows of the curves group from traced curves (analysis.curves.Curve: id, kind,
    line, n, codes, y, stable, code, floquet)."""
    columns = {f.name: [] for f in CURVE_FIELDS}
    for c in curves:
        k = c.y.shape[0]
        for name, value in (("curve", c.id), ("kind", c.kind), ("line", c.line), ("n", c.n),
                            ("code_before", c.code_before), ("code_after", c.code_after),
                            ("cell_before", c.cell_before), ("cell_after", c.cell_after),
                            ("cell_note", cell_note(c))):
            columns[name].append(np.full(k, value, dtype=object if isinstance(value, str)
                                         else None))
        columns["x_value"].append(c.y[:, 2])
        columns["y_value"].append(c.y[:, 3])
        columns["state_x"].append(c.y[:, 0])
        columns["state_v"].append(c.y[:, 1])
        columns["stable"].append(c.stable.astype(np.int8))
        columns["code"].append(c.code)
        columns["floquet/re"].append(c.floquet.real)
        columns["floquet/im"].append(c.floquet.imag)
        columns["segment_checked"].append(np.full(k, -1, np.int8) if c.checked is None
                                          else c.checked.astype(np.int8))
    empty = {"floquet/re": np.empty((0, N_MULTIPLIERS)), "floquet/im": np.empty((0, 2))}
    return {name: (np.concatenate(parts) if parts else empty.get(name, np.empty(0)))
            for name, parts in columns.items()}


def write_curves(path, curves: list, axes: tuple, elapsed: float,
                 crossed: tuple = (0, 0), meetings: dict | None = None,
                 boundaries: dict | None = None, polyline: tuple | None = None) -> None:
    """Write the curves into the finished map file at ``path`` (replacing any there),
    through a complete copy that replaces the file, so that a run killed meanwhile leaves
    the file as it was (a map being finished gets its curves in its final file instead:
    files.map_file.MapFile.finish and :func:`write_curves_group`)."""
    _through_copy(path, lambda f: write_curves_group(f, curves, axes, elapsed, crossed,
                                                    meetings, boundaries, polyline))


def _through_copy(path, write) -> None:
    """``write`` (a function of the open file) into a copy of the finished file at
    ``path``, which then replaces it: a run killed meanwhile leaves the file as it was."""
    import h5py

    path = Path(path)
    tmp = path.with_name(f".{path.name}.curves-{os.getpid()}.tmp")
    shutil.copy2(path, tmp)
    try:
        with h5py.File(tmp, "r+") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_curves_group(f, curves: list, axes: tuple, elapsed: float,
                       crossed: tuple = (0, 0), meetings: dict | None = None,
                       boundaries: dict | None = None, polyline: tuple | None = None) -> None:
    """The ``curves`` group in the open map file ``f`` (replacing any there); ``crossed``:
    how many of the map's pairs of differing cells a curve passes between, of how many;
    ``meetings`` and ``boundaries``: their groups' rows (schema.MEETING_FIELDS,
    BOUNDARY_FIELDS); ``polyline``: (the tolerance its polylines were refined to, the
    largest midpoint distance found, the segments whose midpoint was not solved)."""
    if GROUP in f:
        del f[GROUP]
    g = f.create_group(GROUP)
    g.attrs["long_name"] = ("bifurcation curves of the map's plane, traced by "
                            "pseudo-arclength continuation of the extended system "
                            "(taichi_gear.analysis.curves)")
    table = curves_table(curves)
    dimension_scale(g, "curve_point", np.arange(table["curve"].size, dtype=np.int32))
    dimension_scale(g, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
    write_fields(g, CURVE_FIELDS, table, {})
    g.move("x_value", axes[0])
    g.move("y_value", axes[1])
    g.attrs["ends"] = "; ".join(f"{c.ends[0]} / {c.ends[1]}" for c in curves)
    g.attrs["count"] = len(curves)
    g.attrs["elapsed_s"] = float(elapsed)
    g.attrs["pairs_crossed"], g.attrs["pairs"] = crossed
    if polyline is not None:
        (g.attrs["polyline_tol"], g.attrs["polyline_largest_gap"],
         g.attrs["polyline_unsolved"]) = polyline
    _write_rows(g.create_group("meetings"), "meeting", MEETING_FIELDS, meetings, axes,
                "where the curves cross or end on one another")
    _write_rows(g.create_group("boundaries"), "boundary", BOUNDARY_FIELDS,
                boundaries, axes, "the boundaries between neighbouring cells that "
                "differ in code (one of them periodic) with no curve across them, "
                "and why")


def _write_rows(m, dim: str, fields: tuple, data: dict | None, axes: tuple,
               long_name: str) -> None:
    """A subgroup of the curves group: one row per entry along ``dim`` (its own dimension
    scale), the map's axis parameters under their names."""
    m.attrs["long_name"] = long_name
    rows = 0 if data is None else len(data[fields[0].name])
    dimension_scale(m, dim, np.arange(rows, dtype=np.int32))
    data = data if rows else {f.name: np.empty(0, dtype=object if f.dtype == "text" else
                                               f.dtype) for f in fields}
    write_fields(m, fields, data, {})
    m.move("x_value", axes[0])
    m.move("y_value", axes[1])


def curves_in(f) -> CurveTable | None:
    """The curves group of an open map file, or None if it has none."""
    if GROUP not in f:
        return None
    g = f[GROUP]
    axes = (str(f.attrs["x_axis"]), str(f.attrs["y_axis"]))
    renamed = {axes[0]: "x_value", axes[1]: "y_value"}
    # a file of an earlier version lacks the columns added since (cell_before, ...)
    data = read_fields(_Renamed(g, renamed), CURVE_FIELDS,
                       {"curve_point": g["curve"].shape[0]})
    ends = str(g.attrs.get("ends", "")).split("; ") if g.attrs.get("count", 0) else []
    meetings, boundaries, crossings = (
        read_fields(_Renamed(g[name], renamed), fields) if name in g else None
        for name, fields in (("meetings", MEETING_FIELDS), ("boundaries", BOUNDARY_FIELDS),
                             (CROSSINGS, CROSSING_FIELDS)))
    return CurveTable(data, axes, ends, meetings, boundaries, crossings)


#: The subgroup of the curves group that holds the crossings asked for.
CROSSINGS = "crossings"


def write_crossings(path, rows: dict, axes: tuple) -> None:
    """The ``crossings`` subgroup (schema.CROSSING_FIELDS: ``x_value``, ``y_value`` under
    the axes' names) of the finished map file at ``path``, replacing any there, through a
    complete copy that replaces the file (as :func:`write_curves`)."""
    _through_copy(path, lambda f: _replace_crossings(f, rows, axes))


def _replace_crossings(f, rows: dict, axes: tuple) -> None:
    g = f[GROUP]
    if CROSSINGS in g:
        del g[CROSSINGS]
    _write_rows(g.create_group(CROSSINGS), "crossing", CROSSING_FIELDS, rows, axes,
                "where the curves cross values of the map's parameters, asked for with "
                "taichi-gear curves FILE --at")


class _Renamed:
    """A group whose datasets are read under other names (the axis parameters')."""

    def __init__(self, group, renamed: dict):
        self.group, self.by_field = group, {v: k for k, v in renamed.items()}

    def __contains__(self, name):
        return self.by_field.get(name, name) in self.group

    def __getitem__(self, name):
        return self.group[self.by_field.get(name, name)]
