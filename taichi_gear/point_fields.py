"""The fields of a classified point, declared once.

A point's classification (MODEL.md §5: its kind, period, counts, code, TLE, status, Floquet
multipliers and 0-1 statistic) is what every results object holds per point and every file
stores per point. Each field is one :class:`PointField` here: its name, type in memory,
how one point's entry reads as a plain value, its fill where nothing was computed, and its
netCDF attributes. From these declarations

* :class:`taichi_gear.analysis.classify.Classification` has one array per field;
* the results objects inherit one attribute per field (:func:`point_dataclass`): a sweep's
  arrays, a map's cells (whose code is an index into its code table), a trajectory's and a
  bifurcation side's plain values;
* the files' datasets of these fields, their writing and reading, and a map's
  ``to_xarray`` follow (:mod:`taichi_gear.files.schema`: ``point_field_datasets``,
  ``to_datasets``, ``from_datasets``).

Adding a per-point result is one declaration here plus the classification code that
computes it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, make_dataclass

import numpy as np

from taichi_gear.conventions import (
    KIND_NAMES,
    SECTION_LINES,
    SECTIONS,
    STATE_NAMES,
    STATUS_MEANINGS,
)

#: Type of a text dataset (variable-length UTF-8 strings).
TEXT = "text"

KIND_MEANINGS = " ".join(k.replace(" ", "_") for k in KIND_NAMES)
KIND_ATTRS = {"flag_values": np.arange(len(KIND_NAMES), dtype=np.int8),
              "flag_meanings": KIND_MEANINGS}
STATUS_ATTRS = {"flag_masks": np.array([1 << b for b in range(len(STATUS_MEANINGS))], np.int8),
                "flag_meanings": " ".join(STATUS_MEANINGS)}
TLE_ATTRS = {"units": "1 / dimensionless time", "long_name": "top Lyapunov exponent"}
ZERO_ONE_ATTRS = {"long_name": "K of the 0-1 test for chaos on the strobe x sequence "
                  "(near 1: chaos, near 0: regular); NaN where not run (periodic, diverged)"}
FLOQUET_ATTRS = {"long_name": "Floquet multipliers of the n-period monodromy matrix "
                 "(saltation included), largest modulus first; NaN where not periodic"}
CODE_ATTRS = {"long_name": "n-p-q-r-s code or chaos / quasi-periodic / unresolved / diverged"}
#: The two Floquet multipliers of each periodic point.
N_MULTIPLIERS = 2
#: The lengths of the point fields' extra dimensions.
EXTRA_DIMS = {"multiplier": N_MULTIPLIERS}


@dataclass(frozen=True)
class PointField:
    """One field of a point's classification.

    Attributes:
        name: the attribute of every results object and, unless ``columns`` or a complex
            type split it, the name of its dataset.
        dtype: its type in memory; TEXT for strings (an object array).
        file_dtype: its type in the files (``dtype`` if None).
        fill: its value where nothing was computed.
        one: how one point's entry becomes a plain value.
        doc: what it holds.
        columns: the datasets the last axis is stored as, one per column (``pqrs``: p, q,
            r, s); a complex field is stored as ``<name>/re`` and ``<name>/im``.
        extra_dims: dimensions of one point's entry (``multiplier`` for the Floquet pair).
        attrs: netCDF attributes of its datasets; column_attrs: those of each column's
            dataset on top (its own long_name).
        hover: what the explorer's hover shows of it: (dataset, label, number format in
            Bokeh's notation[, what a NaN there means, default "not computed"]) for each
            value shown.
    """

    name: str
    dtype: object
    fill: object
    one: Callable
    doc: str
    file_dtype: object = None
    columns: tuple = ()
    extra_dims: tuple = ()
    attrs: dict = field(default_factory=dict)
    column_attrs: tuple = ()
    hover: tuple = ()

    @property
    def stored_dtype(self):
        return self.dtype if self.file_dtype is None else self.file_dtype

    @property
    def is_complex(self) -> bool:
        return self.dtype is np.complex128

    def empty(self, points: int) -> np.ndarray:
        """This field's array for ``points`` points, in memory, holding its fill."""
        shape = (points, *((len(self.columns),) if self.columns else ()),
                 *(EXTRA_DIMS[d] for d in self.extra_dims))
        return np.full(shape, self.fill, dtype=object if self.dtype == TEXT else self.dtype)


def _copy(value):
    return np.array(value, copy=True)


POINT_FIELDS = (
    PointField("kind", np.int8, -1, int, "KIND_PERIODIC, KIND_CHAOS, KIND_QUASI_PERIODIC, "
               "KIND_UNRESOLVED or KIND_DIVERGED",
               attrs={"long_name": "kind of motion", **KIND_ATTRS}),
    PointField("n", np.int32, -1, int, "period in mesh periods (0 unless periodic)",
               file_dtype=np.int16, attrs={"long_name": "period n in mesh periods (0 unless "
                                           "periodic)", "units": "mesh period"}),
    PointField("pqrs", np.int32, -1, lambda v: tuple(int(c) for c in v),
               "(P, 4) p, q, r, s per n mesh periods (0 unless periodic)",
               file_dtype=np.int16, columns=SECTIONS,
               attrs={"units": "1 / (n mesh periods)"},
               column_attrs=tuple({"long_name": f"{s}: crossings of x = {SECTION_LINES[s]} "
                                   "towards the back side, or entries into its state (the "
                                   "file's counting), per n mesh periods (0 unless "
                                   "periodic)"} for s in SECTIONS)),
    PointField("code", TEXT, "", str, "code strings, ``n-p-q-r-s`` or the kind's name",
               attrs=CODE_ATTRS),
    PointField("tle", np.float64, np.nan, float, "top Lyapunov exponent (Floquet for "
               "periodic points, finite-time otherwise)", attrs=TLE_ATTRS),
    PointField("status", np.int32, 0, int, "the kernel's status bits, with "
               "STATUS_IRREGULAR_COUNTS added", file_dtype=np.int8,
               attrs={"long_name": "status bits of the run", **STATUS_ATTRS}),
    PointField("floquet", np.complex128, np.nan, _copy, "(P, 2) complex Floquet multipliers "
               "of periodic points (the eigenvalues of the n-period monodromy matrix, "
               "saltation included), largest modulus first; NaN where not periodic or "
               "without Lyapunov", extra_dims=("multiplier",), attrs=FLOQUET_ATTRS),
    PointField("zero_one", np.float64, np.nan, float, "K of the 0-1 test on the strobe x "
               "sequence of aperiodic points (near 1: chaos, near 0: regular); NaN where not "
               "run (periodic or diverged points)", attrs=ZERO_ONE_ATTRS),
)


#: The engineering fields (analysis.engineering): F_m's extremes, the dynamic factor, the
#: share of time per meshing state, the back-side impacts and the RMS transmission error,
#: over the recorded window (NaN where diverged).
STATE_SHARE_COLUMNS = tuple("share_" + name.replace("-tooth ", "_").replace("-side", "")
                            .replace("teeth ", "") for name in STATE_NAMES)
ENGINEERING_FIELDS = (
    PointField("fm_max", np.float64, np.nan, float, "the greatest dynamic mesh force F_m "
               "over the record", attrs={"long_name": "greatest dynamic mesh force F_m",
                                         "units": "1"},
               hover=(("fm_max", "largest F_m", "0.0000"),)),
    PointField("fm_min", np.float64, np.nan, float, "the least dynamic mesh force F_m over "
               "the record (< 0 in back-side contact, MODEL.md §2)",
               attrs={"long_name": "least dynamic mesh force F_m",
                      "units": "1"}, hover=(("fm_min", "smallest F_m", "0.0000"),)),
    PointField("dynamic_factor", np.float64, np.nan, float, "fm_max / F: the greatest mesh "
               "force over the mean load", attrs={"long_name": "dynamic factor fm_max / F",
                                                  "units": "1"},
               hover=(("dynamic_factor", "dynamic factor", "0.000"),)),
    PointField("state_share", np.float64, np.nan, lambda v: tuple(float(c) for c in v),
               "(P, 5) share of the record's time in each meshing state "
               "(conventions.STATE_NAMES order)", columns=STATE_SHARE_COLUMNS,
               attrs={"long_name": "share of time in the meshing state", "units": "1"},
               column_attrs=tuple({"long_name": f"share of time in the meshing state {s}"}
                                  for s in STATE_NAMES),
               hover=(("share_disengaged", "time disengaged", "0.0%"),)),
    PointField("impact_speed", np.float64, np.nan, float, "the largest |v| at entry into "
               "back-side contact (a contact event) over the record; NaN without impacts",
               attrs={"long_name": "largest back-side impact speed",
                      "units": "1"},
               hover=(("impact_speed", "back-side impact |v|", "0.0000", "no impact"),)),
    PointField("impact_rate", np.float64, np.nan, float, "back-side impacts per mesh period",
               attrs={"long_name": "back-side impacts per mesh period",
                      "units": "1 / mesh period"},
               hover=(("impact_rate", "impacts / period", "0.00"),)),
    PointField("dte_rms", np.float64, np.nan, float, "RMS of the dynamic transmission "
               "error x − x̄ over the record", attrs={"long_name": "RMS of the dynamic "
                                                      "transmission error x - mean(x)",
                                                      "units": "1"},
               hover=(("dte_rms", "DTE RMS", "0.0000"),)),
)
POINT_FIELDS = POINT_FIELDS + ENGINEERING_FIELDS
#: Their datasets' names (a state's share by its column), as files and ``plot --show`` name
#: them.
ENGINEERING_DATASETS = tuple(name for f in ENGINEERING_FIELDS for name in (f.columns or
                                                                          (f.name,)))


#: What the explorer's hover shows of a map's cell besides its code, TLE, attractors and
#: 0-1 test (PointField.hover), in the hover's order.
#: Each (dataset, label, number format, what a NaN there means).
HOVER_VALUES = tuple((*shown, "not computed")[:4] for f in POINT_FIELDS for shown in f.hover)


def dataset_values(result, dataset: str) -> np.ndarray:
    """The values of the dataset ``dataset`` (a field's, or one column's: ``share_disengaged``)
    of a results object with the point fields as attributes, along its points' axes."""
    for f in POINT_FIELDS:
        if dataset in f.columns:
            return np.asarray(getattr(result, f.name))[..., f.columns.index(dataset)]
        if dataset == f.name:
            return np.asarray(getattr(result, f.name))
    raise KeyError(dataset)


def point_field(name: str) -> PointField:
    for f in POINT_FIELDS:
        if f.name == name:
            return f
    raise KeyError(name)


def point_dataclass(name: str, doc: str, *, frozen: bool = False, exclude: tuple = (),
                    namespace: dict | None = None, extra: tuple = ()):
    """A dataclass with one attribute per point field (those of ``exclude`` left out), and
    one per (name, doc) of ``extra`` after them, to be a results object's base class; its
    docstring lists them after ``doc``."""
    chosen = tuple(f.name for f in POINT_FIELDS if f.name not in exclude)
    text = (doc + "\n\nAttributes (taichi_gear.point_fields.POINT_FIELDS):\n"
            + "\n".join(f"    {f.name}: {f.doc}." for f in POINT_FIELDS if f.name in chosen)
            + "".join(f"\n    {n}: {d}." for n, d in extra))

    def point_fields(self) -> dict:
        """The point fields' values, by name."""
        return {name: getattr(self, name) for name in chosen}

    cls = make_dataclass(name, [*chosen, *(n for n, _ in extra)], frozen=frozen,
                         namespace={"__doc__": text, "point_fields": point_fields,
                                    **(namespace or {})})
    cls.__module__ = __name__
    return cls
