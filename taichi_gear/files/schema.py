"""The datasets of each file kind (trajectory, sweep, map, tables), written once.

Every writer (the map's, crash-safe, written in place), every loader and every empty
result read these tables, so that a dataset's type, fill value, dimensions and
netCDF attributes are stated in one place. The datasets of a point's classification are
those of :data:`taichi_gear.point_fields.POINT_FIELDS` (:func:`point_field_datasets`), and
:func:`to_datasets` and :func:`from_datasets` turn a results object's point fields into
them and back. ``docs/FILES.md`` describes the same layouts for readers.

Dimensions are symbolic here and named when a file is written: ``point`` is a sweep's
parameter, ``y`` and ``x`` a map's axes; ``period_index``, ``hit``, ``ic``, ``phase`` and
``multiplier`` (the two Floquet multipliers) are dimension scales of those names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from taichi_gear.conventions import SECTION_LINES, SECTIONS
from taichi_gear.point_fields import (  # noqa: F401 (KIND_ATTRS, KIND_MEANINGS: named here too)
    ENGINEERING_DATASETS,
    FLOQUET_ATTRS,
    KIND_ATTRS,
    KIND_MEANINGS,
    N_MULTIPLIERS,
    POINT_FIELDS,
    TEXT,
)


@dataclass(frozen=True)
class Field:
    """One dataset: its path in the file, type, value where not computed, dimensions and
    netCDF attributes."""

    name: str
    dtype: object
    fill: object
    dims: tuple
    attrs: dict = field(default_factory=dict)

    def empty(self, sizes: dict) -> np.ndarray:
        """An array of this field's shape for ``sizes`` (dimension → length), filled."""
        shape = tuple(sizes[d] for d in self.dims)
        if self.dtype == TEXT:
            return np.full(shape, "", dtype=object)
        return np.full(shape, self.fill, dtype=self.dtype)

    def cast(self, values) -> np.ndarray:
        """``values`` in this field's type."""
        if self.dtype == TEXT:
            return np.asarray(values).astype(str).astype(object)
        return np.asarray(values).astype(self.dtype, copy=False)


GRAZE_ATTRS = {"long_name": "grazing indicator: the smallest distance at which an extremum "
               "of x turned short of this section line in the recorded window (NaN: none)"}


def _floquet(dims: tuple) -> tuple:
    return tuple(Field(f"floquet/{part}", np.float64, np.nan, (*dims, "multiplier"),
                       {**FLOQUET_ATTRS, "part": part}) for part in ("re", "im"))


# ---------------------------------------------------------------- the point fields


def point_field_datasets(dims: tuple, code: Field | None = None) -> tuple:
    """The datasets of the point fields (point_fields.POINT_FIELDS) along ``dims``: one
    per field, one per column of a field with columns (p, q, r, s), a real and an
    imaginary part of a complex one; ``code`` replaces the code's dataset (a map stores
    indices into its code table)."""
    out = []
    for pf in POINT_FIELDS:
        if pf.name == "code" and code is not None:
            out.append(code)
        elif pf.columns:
            out += [Field(c, pf.stored_dtype, pf.fill, dims,
                          {**pf.attrs, **(pf.column_attrs[i] if pf.column_attrs else {})})
                    for i, c in enumerate(pf.columns)]
        elif pf.is_complex:
            out += [Field(f"{pf.name}/{part}", np.float64, np.nan, (*dims, *pf.extra_dims),
                          {**pf.attrs, "part": part}) for part in ("re", "im")]
        else:
            out.append(Field(pf.name, pf.stored_dtype, pf.fill, (*dims, *pf.extra_dims),
                             pf.attrs))
    return tuple(out)


def to_datasets(values: dict) -> dict:
    """The point fields' arrays (by field name; those present) as the arrays of their
    datasets (by dataset name; see point_field_datasets)."""
    out = {}
    for pf in POINT_FIELDS:
        if pf.name not in values:
            continue
        value = np.asarray(values[pf.name])
        if pf.columns:
            out.update({c: value[..., i] for i, c in enumerate(pf.columns)})
        elif pf.is_complex:
            out[f"{pf.name}/re"], out[f"{pf.name}/im"] = value.real, value.imag
        else:
            out[pf.name] = value
    return out


def from_datasets(data: dict, exclude: tuple = ()) -> dict:
    """The point fields' arrays, in their types in memory, from their datasets' arrays
    (the inverse of to_datasets); the fields of ``exclude`` are left out."""
    out = {}
    for pf in POINT_FIELDS:
        if pf.name in exclude:
            continue
        if pf.columns:
            value = np.stack([data[c] for c in pf.columns], axis=-1)
        elif pf.is_complex:
            value = data[f"{pf.name}/re"] + 1j * data[f"{pf.name}/im"]
        else:
            value = data[pf.name]
        out[pf.name] = value if pf.dtype == TEXT else np.asarray(value).astype(pf.dtype)
    return out


# ---------------------------------------------------------------- map files

MAP_DIMS = ("y", "x")


@dataclass(frozen=True)
class CellValue:
    """One map-only value of each cell, beyond the point fields of its representative
    attractor: the MapResult attribute ``name``, what it holds, and its datasets: one, or
    one per column of the attribute's last axis (``end_state``: x_end, v_end). A tile
    computes it by jobs.maps.CELL_VALUE_OF."""

    name: str
    doc: str
    fields: tuple
    added_later: bool = True  # files of an earlier version lack it (ADDED_LATER)

    def to_datasets(self, value) -> dict:
        """The attribute's array as its datasets' arrays, by dataset name."""
        if len(self.fields) == 1:
            return {self.fields[0].name: value}
        return {f.name: value[..., i] for i, f in enumerate(self.fields)}

    def from_datasets(self, data: dict) -> np.ndarray:
        """The attribute's array from its datasets' (the inverse of to_datasets)."""
        if len(self.fields) == 1:
            return data[self.fields[0].name]
        return np.stack([data[f.name] for f in self.fields], axis=-1)


#: A map's map-only cell values, declared once: MapResult's attributes, its datasets(),
#: the map file's datasets, the loaders and a tile's values follow them.
CELL_VALUES = (
    CellValue("n_attractors", "(ny, nx) distinct attractors found from the initial "
              "conditions", (Field("n_attractors", np.int8, 0, MAP_DIMS, {
                  "long_name": "distinct attractors over the initial conditions"}),),
              added_later=False),
    CellValue("end_state", "(ny, nx, 2) x, v at the end of the run of each cell's attractor "
              "(a strobe point of it; NaN where not computed and in files of an earlier "
              "version)",
              tuple(Field(f"{c}_end", np.float64, np.nan, MAP_DIMS, {
                  "long_name": f"{c} at the end of the run of the cell's attractor (a strobe "
                  "point of it: the run ends at a whole number of mesh periods)"})
                  for c in "xv")),
    CellValue("strobe_box", "(ny, nx, 4) x_min, x_max, v_min, v_max of its recorded strobe "
              "points",
              tuple(Field(f"strobe_{c}_{end}", np.float32, np.nan, MAP_DIMS, {
                  "long_name": f"{end}imum of {c} over the recorded strobe points of the "
                  "cell's attractor"}) for c in "xv" for end in ("min", "max"))),
    CellValue("periods_run", "(ny, nx) mesh periods its run took", (
        Field("periods_run", np.int32, -1, MAP_DIMS, {
            "long_name": "mesh periods the cell's attractor's run took (staged maps stop a "
            "point that settled on a confirmed periodic orbit early; -1 not computed)"}),)),
    CellValue("settled", "(ny, nx) 1 where it stopped early on its confirmed orbit "
              "(analysis.stages), 0 where it ran them all (−1 where not computed, and in "
              "files of an earlier version)", (
                  Field("settled", np.int8, -1, MAP_DIMS, {
                      "long_name": "1: stopped early on its orbit, confirmed by Newton "
                      "shooting; 0: ran the full transient and record; -1 not computed"}),)),
    CellValue("visits", "(ny, nx) the meshing states it visited besides the drive side "
              "(analysis.basins.visits_of bits; −1 where not computed)", (
                  Field("visits", np.int8, -1, MAP_DIMS, {
                      "long_name": "meshing states besides the drive side visited in the "
                      "recorded window (bits: 1 teeth apart, 2 single-tooth back-side, 4 "
                      "double-tooth back-side; -1 not computed)"}),)),
)


def cell_value(name: str) -> CellValue:
    for v in CELL_VALUES:
        if v.name == name:
            return v
    raise KeyError(name)


#: Per point of the plane: the point fields, ``ic_code`` (only with several initial
#: conditions) and the cell values.
MAP_FIELDS = (
    *point_field_datasets(MAP_DIMS, code=Field(
        "code", np.int16, -1, MAP_DIMS, {"long_name": "n-p-q-r-s code, an index into "
                                         "code_table"})),
    Field("ic_code", np.int16, -1, (*MAP_DIMS, "ic"),
          {"long_name": "code index reached from each initial condition"}),
    *(f for v in CELL_VALUES for f in v.fields),
)
#: The strobe box of each cell (x_min, x_max, v_min, v_max), as MAP_FIELDS names them.
STROBE_BOX = tuple(f.name for f in cell_value("strobe_box").fields)
#: The fields whose values are codes: indices into the file's code_table. A computed tile
#: carries them as text (``code_text``, ``ic_code_text``) until the table is known.
MAP_CODE_FIELDS = ("code", "ic_code")
#: The fields a computed tile carries as numbers.
MAP_VALUE_FIELDS = tuple(f for f in MAP_FIELDS if f.name not in MAP_CODE_FIELDS)


def map_sizes(x_num: int, y_num: int, ics: int) -> dict:
    """The length of each dimension of a map's fields."""
    return {"y": y_num, "x": x_num, "ic": ics, "multiplier": N_MULTIPLIERS}


def map_fields(ics: int) -> tuple:
    """The per-point fields of a map with ``ics`` initial conditions per point."""
    return tuple(f for f in MAP_FIELDS if ics > 1 or "ic" not in f.dims)


def text_name(code_field: str) -> str:
    """Name of a code field in a tile that carries the codes as text."""
    return f"{code_field}_text"


# ---------------------------------------------------------------- a basin's attractors

#: A map over the initial state (both axes x0, v0) is a basin: ``attractor`` labels each
#: cell, and the ``attractors`` group describes each attractor (along ``attractor``; its
#: strobe points along ``orbit_point``). See analysis.basins.
BASIN_LABEL = Field("attractor", np.int16, -1, MAP_DIMS,
                    {"long_name": "the attractor the cell's motion reaches: an index along "
                     "attractors/attractor, -1 where none was identified"})
ATTRACTOR_FIELDS = (
    Field("code", TEXT, "", ("attractor",), {"long_name": "n-p-q-r-s code (of the confirmed "
                                             "orbit, else of a cell), or the aperiodic kind"}),
    Field("name", TEXT, "", ("attractor",),
          {"long_name": "the code, with a letter where two attractors share it"}),
    Field("kind", np.int8, -1, ("attractor",), {"long_name": "kind of motion", **KIND_ATTRS}),
    Field("n", np.int16, 0, ("attractor",), {"long_name": "period (0: aperiodic)"}),
    Field("confirmed", np.int8, 0, ("attractor",),
          {"long_name": "1: its orbit converged by Newton shooting to a stable orbit"}),
    Field("strobe_x", np.float64, np.nan, ("attractor", "orbit_point"),
          {"long_name": "x of its strobe points (aperiodic: a cell's end state; NaN-padded)"}),
    Field("strobe_v", np.float64, np.nan, ("attractor", "orbit_point"),
          {"long_name": "v of its strobe points"}),
    *_floquet(("attractor",)),
    Field("tle", np.float64, np.nan, ("attractor",),
          {"long_name": "top Lyapunov exponent (confirmed orbit: ln|mu_1|/(nT); else the "
           "median of its cells')"}),
    Field("visits", np.int8, -1, ("attractor",),
          {"long_name": "meshing states besides the drive side it visits (bits as the map's)"}),
    Field("safe", np.int8, 0, ("attractor",),
          {"long_name": "1: it visits only the safe meshing states (attribute safe_states)"}),
    Field("cells", np.int64, 0, ("attractor",), {"long_name": "cells of its basin"}),
    Field("fraction", np.float64, np.nan, ("attractor",),
          {"long_name": "basin fraction: its share of the grid of initial states"}),
    Field("fraction_error", np.float64, np.nan, ("attractor",),
          {"long_name": "binomial standard error of the basin fraction"}),
)


# ---------------------------------------------------------------- a map's curves

def _axis_values(dim: str, what: str) -> tuple:
    """The map's two axis parameters at each row (written under the axes' names)."""
    return tuple(Field(f"{axis}_value", np.float64, np.nan, (dim,),
                       {"long_name": f"the map's {axis} parameter at the {what}"})
                 for axis in "xy")


def _orbit_state(dim: str) -> tuple:
    """The orbit's strobe point at t = 0 at each row (a curve point, a crossing)."""
    return tuple(Field(f"state_{c}", np.float64, np.nan, (dim,),
                       {"long_name": f"{c} of the orbit's strobe point at t = 0"})
                 for c in "xv")


#: The bifurcation curves of a map (its ``curves`` group): a row per curve point,
#: ``curve_point``, the points of each curve in order along it; ``x_value`` and
#: ``y_value`` are written under the map's axis names.
CURVE_FIELDS = (
    Field("curve", np.int16, -1, ("curve_point",), {"long_name": "curve id"}),
    Field("kind", TEXT, "", ("curve_point",),
          {"long_name": "period-doubling, fold or grazing"}),
    Field("line", TEXT, "", ("curve_point",),
          {"long_name": "the section line of a grazing (Ds, -Ds, Dd, -Dd), else ''"}),
    Field("n", np.int16, 0, ("curve_point",), {"long_name": "period of the orbit"}),
    Field("code_before", TEXT, "", ("curve_point",),
          {"long_name": "the code of the curve's orbit on one side, just off the curve at "
           "its seed"}),
    Field("code_after", TEXT, "", ("curve_point",),
          {"long_name": "the code on the other side, just off the curve at its seed: the "
           "same orbit's, or past a period-doubling the doubled orbit's"}),
    Field("cell_before", TEXT, "", ("curve_point",),
          {"long_name": "the code of the map cell on the code_before side of the seed"}),
    Field("cell_after", TEXT, "", ("curve_point",),
          {"long_name": "the code of the map cell on the code_after side of the seed"}),
    Field("cell_note", TEXT, "", ("curve_point",),
          {"long_name": "why a cell's code differs from its side's orbit's (chaos, "
           "unresolved, another attractor or bifurcation between), else ''"}),
    *_axis_values("curve_point", "curve point"),
    *_orbit_state("curve_point"),
    Field("stable", np.int8, 0, ("curve_point",),
          {"long_name": "1: a bifurcation of an attractor (a grazing's orbit stable; on a "
           "period-doubling or fold curve, the other multiplier inside the unit circle)"}),
    Field("code", TEXT, "", ("curve_point",), {"long_name": "n-p-q-r-s code of the orbit"}),
    *_floquet(("curve_point",)),
    Field("segment_checked", np.int8, -1, ("curve_point",),
          {"long_name": "1: the segment from this point to the next lies within the curves "
           "group's polyline_tol of the curve (checked at its middle); 0: not checked (it "
           "crosses a corner of the curve, or the point is the curve's last); -1: not known",
           "flag_values": np.array([-1, 0, 1], np.int8),
           "flag_meanings": "not_known not_checked checked"}),
)

#: Where the curves of a map cross or end on one another (its ``curves/meetings`` group):
#: a row per meeting; ``x_value``, ``y_value`` under the map's axis names.
MEETING_FIELDS = (
    Field("curve_a", np.int16, -1, ("meeting",), {"long_name": "a curve's id"}),
    Field("curve_b", np.int16, -1, ("meeting",), {"long_name": "the other curve's id"}),
    Field("kind", TEXT, "", ("meeting",),
          {"long_name": "crossing, or end: curve_a ends on curve_b"}),
    *_axis_values("meeting", "meeting"),
)
#: The boundaries between two neighbouring cells that differ in code (one of them
#: periodic) with no curve across them (the ``boundaries`` group of ``curves``), and why.
BOUNDARY_FIELDS = (
    Field("reason", TEXT, "", ("boundary",),
          {"long_name": "why no curve crosses it (analysis.curve_seeds.BOUNDARY_REASONS)"}),
    Field("along", TEXT, "", ("boundary",),
          {"long_name": "the axis along which the two cells are neighbours (x or y)"}),
    *_axis_values("boundary", "midpoint between the two cells"),
)

#: Where the curves cross a value of one of the map's parameters (the ``crossings`` group
#: of ``curves``, written by ``taichi-gear curves FILE --at``): a row per crossing.
CROSSING_FIELDS = (
    Field("curve", np.int16, -1, ("crossing",), {"long_name": "the curve's id"}),
    Field("axis", TEXT, "", ("crossing",), {"long_name": "the parameter held at its value"}),
    Field("value", np.float64, np.nan, ("crossing",),
          {"long_name": "the value the curve crosses"}),
    *_axis_values("crossing", "crossing (solved on the curve's extended system)"),
    Field("error", np.float64, np.nan, ("crossing",),
          {"long_name": "the other parameter's error estimate: one more Newton step from "
           "the crossing"}),
    Field("bracket", np.float64, np.nan, ("crossing",),
          {"long_name": "half-width of the other parameter's bracket around the crossing: "
           "the curve's test function has opposite signs at its ends (NaN: none found)"}),
    *_orbit_state("crossing"),
)


# ---------------------------------------------------------------- sweep files

#: Per point of the sweep (``point`` is the swept parameter).
SWEEP_FIELDS = (
    *point_field_datasets(("point",)),
    Field("steps_per_period", np.int32, 0, ("point",),
          {"long_name": "RK4 steps per mesh period (the exact integrator's grid: 16)"}),
    Field("orbit_code", TEXT, "", ("point",),
          {"long_name": "code of the stable periodic orbit Newton's method reaches from the "
           "point's final state ('' where none)"}),
    Field("x_end", np.float64, np.nan, ("point",),
          {"long_name": "x at the end of the point's run (the next point starts there when "
           "following)"}),
    Field("v_end", np.float64, np.nan, ("point",),
          {"long_name": "v at the end of the point's run"}),
    Field("poincare/x", np.float64, np.nan, ("point", "period_index"),
          {"long_name": "x at the strobe t = mT over the record"}),
    Field("poincare/v", np.float64, np.nan, ("point", "period_index"),
          {"long_name": "v at the strobe t = mT over the record"}),
    *(Field(f"sections/{s}/{q}", np.float64, np.nan, ("point", "hit"),
            {"long_name": f"{what} at each kept crossing of x = {SECTION_LINES[s]}"})
      for s in SECTIONS for q, what in (("v", "velocity"), ("phase", "mesh phase t/T mod 1"))),
    *(Field(f"sections/{s}/direction", np.int8, 0, ("point", "hit"),
            {"long_name": f"direction of each kept crossing of x = {SECTION_LINES[s]} "
             "(+1 upwards, -1 downwards; 0: no crossing)"}) for s in SECTIONS),
    *(Field(f"sections/{s}/count", np.int32, 0, ("point",),
            {"long_name": f"crossings of x = {SECTION_LINES[s]} in the record (also those "
             "beyond the kept hits)"}) for s in SECTIONS),
    *(Field(f"sections/{s}/min_distance", np.float64, np.nan, ("point",), GRAZE_ATTRS)
      for s in SECTIONS),
)
#: The continued branches of a sweep (its ``branches`` group): a row per branch point,
#: ``branch_point``; ``value`` is written under the swept parameter's name.
BRANCH_FIELDS = (
    Field("branch", np.int16, -1, ("branch_point",), {"long_name": "branch id"}),
    Field("value", np.float64, np.nan, ("branch_point",),
          {"long_name": "the swept parameter at the branch point"}),
    Field("n", np.int16, 0, ("branch_point",), {"long_name": "period of the orbit"}),
    Field("x", np.float64, np.nan, ("branch_point",),
          {"long_name": "x of the orbit's strobe point at t = 0"}),
    Field("v", np.float64, np.nan, ("branch_point",),
          {"long_name": "v of the orbit's strobe point at t = 0"}),
    Field("stable", np.int8, 0, ("branch_point",),
          {"long_name": "1: stable (|mu_1| < 1), 0: unstable"}),
    Field("code", TEXT, "", ("branch_point",), {"long_name": "n-p-q-r-s code of the orbit"}),
    Field("strobe_x", np.float64, np.nan, ("branch_point", "orbit_point"),
          {"long_name": "x of all n strobe points of the orbit (NaN-padded)"}),
    *_floquet(("branch_point",)),
)
#: The crossing record of each section line, per point of a sweep or along a trajectory.
SECTION_RECORD = ("v", "phase", "direction")


# ---------------------------------------------------------------- trajectory files

#: The trajectory file's strobe points (1-D, without dimension scales); its sections and
#: history groups hold what the run recorded, each array under its own name.
TRAJECTORY_FIELDS = (*(Field(f"poincare/{q}", np.float64, np.nan, (),
                             {"long_name": f"{q} at the strobe points t = mT of the record"})
                       for q in "txv"),
                     *(Field(f"floquet/{part}", np.float64, np.nan, ("multiplier",),
                             {**FLOQUET_ATTRS, "part": part}) for part in ("re", "im")))
#: Datasets a file written before they existed may lack; a loader fills them with NaN.
ADDED_LATER = ("floquet/re", "floquet/im", "zero_one", "orbit_code",
               "cell_before", "cell_after", "cell_note", "segment_checked", "bracket",
               *ENGINEERING_DATASETS,
               *(f.name for v in CELL_VALUES if v.added_later for f in v.fields),
               *(f"sections/{s}/min_distance" for s in SECTIONS))


# ---------------------------------------------------------------- orbit files

#: The orbit file's datasets (taichi_gear.analysis.orbits.Orbit); the grazing test functions are
#: attributes of its sections groups.
ORBIT_FIELDS = (
    Field("strobe", np.float64, np.nan, ("period_index", "state"),
          {"long_name": "strobe points z, P(z), ..., P^(n-1)(z) of the orbit at t = mT; "
           "columns x, v"}),
    *_floquet(()),
    Field("residuals", np.float64, np.nan, ("iteration",),
          {"long_name": "|P^n(z) - z| at the start and after each Newton step"}),
)


# ---------------------------------------------------------------- tables files

#: The dimensionless mesh tables of a tables file, along ``phase`` (zone by zone).
TABLES_FIELDS = tuple(Field(name, np.float64, np.nan, ("phase",),
                            {"long_name": long_name, "units": "1"})
                      for name, long_name in (
                          ("k_drive", "mesh stiffness k(phase), drive side"),
                          ("k_back", "mesh stiffness k(phase), back side"),
                          ("D", "half-backlash D(phase)"),
                          ("h_drive", "friction factor h(phase), drive side"),
                          ("h_back", "friction factor h(phase), back side"),
                          ("xi_drive", "damping coefficient xi(phase), drive side"),
                          ("xi_back", "damping coefficient xi(phase), back side")))


# ---------------------------------------------------------------- writing and reading


def write_fields(f, fields, values: dict, dim_names: dict, **create) -> None:
    """Create each field of ``fields`` present in ``values`` as a dataset of ``f``, attach
    its dimension scales (``dim_names`` maps symbolic dimensions to dataset names) and
    write its attributes. ``create`` goes to h5py's create_dataset (chunks, fill …)."""
    import h5py

    for fd in fields:
        if fd.name not in values:
            continue
        data = fd.cast(values[fd.name])
        if fd.dtype == TEXT:
            ds = f.create_dataset(fd.name, data=data, dtype=h5py.string_dtype("utf-8"))
        else:
            ds = f.create_dataset(fd.name, data=data, **create)
        label(f, ds, fd, dim_names)


def allocate_fields(f, fields, sizes: dict, dim_names: dict, chunk: dict | None = None) -> None:
    """Create each field of ``fields`` in ``f`` at its full size, filled with its fill value
    (to be written tile by tile); ``chunk`` caps each dimension of the chunk shape."""
    for fd in fields:
        shape = tuple(sizes[d] for d in fd.dims)
        chunks = tuple(min(sizes[d], (chunk or {}).get(d, sizes[d])) for d in fd.dims)
        ds = f.create_dataset(fd.name, shape=shape, dtype=fd.dtype, fillvalue=fd.fill,
                              chunks=chunks)
        if np.issubdtype(fd.dtype, np.floating):
            ds.attrs["_FillValue"] = np.array(fd.fill, dtype=fd.dtype)
        else:  # no _FillValue, so that xarray keeps the integers as integers
            ds.attrs["comment"] = f"{fd.fill} where the tile was not computed (see tile_done)"
        label(f, ds, fd, dim_names)


def label(f, ds, fd: Field, dim_names: dict) -> None:
    """Attach ``fd``'s dimension scales to the dataset and write its attributes: a number
    without its own ``units`` is dimensionless (``1``), as the model is (MODEL.md §1)."""
    for axis, dim in enumerate(fd.dims):
        ds.dims[axis].attach_scale(f[dim_names.get(dim, dim)])
    for key, value in fd.attrs.items():
        ds.attrs[key] = value
    if fd.dtype != TEXT and "units" not in fd.attrs:
        ds.attrs["units"] = "1"


def read_fields(f, fields, sizes: dict | None = None) -> dict:
    """The datasets of ``fields``, as arrays (text decoded); a missing one raises
    KeyError (a damaged file), except those ADDED_LATER, which come filled (``sizes``
    gives their shape) as in a file of an earlier version."""
    out = {}
    for fd in fields:
        if fd.name in ADDED_LATER and fd.name not in f:
            out[fd.name] = fd.empty(sizes or {})
            continue
        data = f[fd.name][()]
        if fd.dtype == TEXT:
            data = np.array([c.decode() if isinstance(c, bytes) else str(c) for c in data],
                            dtype=object)
        out[fd.name] = data
    return out


#: What each coordinate (a dimension scale) holds, as its long_name; all are dimensionless.
COORDINATES = {
    "omega": "meshing frequency omega (mesh frequency over the natural frequency)",
    "F": "load F (mean transmitted force, dimensionless)",
    "eps": "transmission-error coefficient epsilon",
    "x0": "initial displacement x(0)",
    "v0": "initial velocity x'(0)",
    "ic": "initial condition of the point",
    "multiplier": "Floquet multiplier, largest modulus first",
    "tile": "tile of rows",
    "code_index": "code: an index into code_table",
    "period_index": "strobe point t = mT, m counted from the record's start",
    "hit": "crossing of the section line, in order",
    "phase": "mesh phase t/T in [0, 1)",
    "attractor": "attractor, by its index (in the order they were found)",
    "orbit_point": "strobe point of the orbit",
    "curve_point": "point of a curve, in order along it",
    "meeting": "meeting of two curves",
    "boundary": "boundary between two cells",
    "branch_point": "point of a continued branch",
    "bifurcation": "located bifurcation",
    "iteration": "Newton iteration (0: the start)",
    "state": "component of the state: x, v",
}


def dimension_scale(f, name: str, values) -> None:
    """A coordinate dataset ``name`` that is its own dimension scale, with its long_name
    (COORDINATES) and units."""
    ds = f.create_dataset(name, data=values)
    ds.make_scale(name)
    ds.attrs["long_name"] = COORDINATES.get(name, name)
    ds.attrs["units"] = "1"
    return ds
