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

from taichi_gear.conventions import KIND_NAMES, SECTIONS, STATUS_MEANINGS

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
        attrs: netCDF attributes of its datasets.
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
               "KIND_UNRESOLVED or KIND_DIVERGED", attrs=KIND_ATTRS),
    PointField("n", np.int32, -1, int, "period in mesh periods (0 unless periodic)",
               file_dtype=np.int16),
    PointField("pqrs", np.int32, -1, lambda v: tuple(int(c) for c in v),
               "(P, 4) p, q, r, s per n mesh periods (0 unless periodic)",
               file_dtype=np.int16, columns=SECTIONS),
    PointField("code", TEXT, "", str, "code strings, ``n-p-q-r-s`` or the kind's name",
               attrs=CODE_ATTRS),
    PointField("tle", np.float64, np.nan, float, "top Lyapunov exponent (Floquet for "
               "periodic points, finite-time otherwise)", attrs=TLE_ATTRS),
    PointField("status", np.int32, 0, int, "the kernel's status bits, with "
               "STATUS_IRREGULAR_COUNTS added", file_dtype=np.int8, attrs=STATUS_ATTRS),
    PointField("floquet", np.complex128, np.nan, _copy, "(P, 2) complex Floquet multipliers "
               "of periodic points (the eigenvalues of the n-period monodromy matrix, "
               "saltation included), largest modulus first; NaN where not periodic or "
               "without Lyapunov", extra_dims=("multiplier",), attrs=FLOQUET_ATTRS),
    PointField("zero_one", np.float64, np.nan, float, "K of the 0-1 test on the strobe x "
               "sequence of aperiodic points (near 1: chaos, near 0: regular); NaN where not "
               "run (periodic or diverged points)", attrs=ZERO_ONE_ATTRS),
)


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
