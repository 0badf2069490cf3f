"""The basins file (``taichi-gear basins``), written value by value: the one writer of
the layout that :mod:`taichi_gear.jobs.basin_sweep` describes and docs/FILES.md restates."""

from __future__ import annotations

import numpy as np

from .hdf5 import PendingH5, write_attributes
from .schema import COORDINATES, KIND_ATTRS, dimension_scale

FILE_KIND = "basins"
#: What each dataset of a basins file holds (its long_name; all are dimensionless).
LONG_NAMES = {
    "attractor_name": "the attractor's name: its code, with a letter where two share it",
    "attractor_kind": "kind of motion of the attractor",
    "fraction": "basin fraction of the attractor at the value",
    "fraction_error": "binomial standard error of the basin fraction",
    "code": "n-p-q-r-s code of the attractor at the value ('' where absent)",
    "strobe_x": "x of the attractor's strobe points at the value (NaN-padded)",
    "strobe_v": "v of the attractor's strobe points at the value (NaN-padded)",
    "strobe_box": "box of the attractor's strobe points: x_min, x_max, v_min, v_max",
    "basin_entropy": "basin entropy S_b of the grid of initial states",
    "boundary_basin_entropy": "boundary basin entropy S_bb",
    "safe_fraction": "share of initial states whose attractor visits only safe states",
    "unidentified_fraction": "share of initial states of no identified attractor",
    "value_done": "1: the value is computed",
    "attractor_map": "the attractor each initial state reaches (-1: none identified)",
}


class BasinsFile(PendingH5):
    """The basins file being written value by value (under a temporary name, renamed into
    place by ``finish``); the attractor dimension grows as attractors appear. With
    ``resume_from``, it goes on from a copy of that interrupted file."""

    def __init__(self, path, param, grid: tuple, attrs: dict, n_max: int, resume_from=None):
        import h5py

        super().__init__(path, copy_from=resume_from)
        if resume_from is not None:
            return
        f = self.f
        write_attributes(f, attrs)
        v = param.num
        scales = {param.name: param.values, "x0": grid[0].values, "v0": grid[1].values,
                  "orbit_point": np.arange(n_max, dtype=np.int16)}
        scales["box_edge"] = np.arange(4, dtype=np.int8)
        for name, values in scales.items():
            dimension_scale(f, name, values)
        f["box_edge"].attrs["long_name"] = "x_min, x_max, v_min, v_max"
        attractor = f.create_dataset("attractor", shape=(0,), maxshape=(None,),
                                     dtype=np.int16, chunks=(16,))
        attractor.make_scale("attractor")
        attractor.attrs.update(long_name=COORDINATES["attractor"], units="1")
        text = h5py.string_dtype("utf-8")
        self._make("attractor_name", (0,), (None,), text, ("attractor",), None)
        self._make("attractor_kind", (0,), (None,), np.int8, ("attractor",), -1)
        for name, dtype, fill in (("fraction", np.float64, 0.0),
                                  ("fraction_error", np.float64, 0.0),
                                  ("code", text, None)):
            self._make(name, (v, 0), (v, None), dtype, (param.name, "attractor"), fill)
        for name in ("strobe_x", "strobe_v"):
            self._make(name, (v, 0, n_max), (v, None, n_max), np.float64,
                       (param.name, "attractor", "orbit_point"), np.nan)
        self._make("strobe_box", (v, 0, 4), (v, None, 4), np.float64,
                   (param.name, "attractor", "box_edge"), np.nan)
        for name in ("basin_entropy", "boundary_basin_entropy", "safe_fraction",
                     "unidentified_fraction"):
            self._make(name, (v,), (v,), np.float64, (param.name,), np.nan)
        self._make("value_done", (v,), (v,), np.int8, (param.name,), 0)
        self._make("attractor_map", (v, grid[1].num, grid[0].num), None, np.int16,
                   (param.name, "v0", "x0"), -1)
        f.flush()

    def _make(self, name, shape, maxshape, dtype, dims, fill):
        """A dataset along ``dims`` (their scales attached); ``fill`` None: text."""
        chunks = tuple(max(1, min(s or 16, 64)) for s in shape)
        kwargs = {} if fill is None else {"fillvalue": fill}
        ds = self.f.create_dataset(name, shape=shape, maxshape=maxshape, dtype=dtype,
                                   chunks=chunks, **kwargs)
        for axis, dim in enumerate(dims):
            ds.dims[axis].attach_scale(self.f[dim])
        if np.issubdtype(np.dtype(dtype), np.floating):
            ds.attrs["_FillValue"] = np.array(fill, dtype=dtype)
        ds.attrs["long_name"] = LONG_NAMES[name]
        if fill is not None:  # a number
            ds.attrs["units"] = "1"
        if name == "attractor_kind":
            ds.attrs.update(KIND_ATTRS)

    def write_value(self, index: int, ids: np.ndarray, names: list, kinds: list, basin,
                    global_label: np.ndarray) -> None:
        f = self.f
        count = len(names)
        if f["attractor"].shape[0] < count:
            old = f["attractor"].shape[0]
            for name in ("attractor", "attractor_name", "attractor_kind"):
                f[name].resize((count,))
            f["attractor"][old:] = np.arange(old, count)
            for name in ("fraction", "fraction_error", "code", "strobe_x", "strobe_v",
                         "strobe_box"):
                f[name].resize(count, axis=1)
            f["fraction"][:, old:] = 0.0
            f["fraction_error"][:, old:] = 0.0
            f["strobe_x"][:, old:] = np.nan
            f["strobe_v"][:, old:] = np.nan
            f["strobe_box"][:, old:] = np.nan
        f["attractor_name"][:count] = np.array(names, dtype=object)
        f["attractor_kind"][:count] = np.array(kinds, dtype=np.int8)
        row = value_row(ids, basin.attractors, count, f["orbit_point"].shape[0])
        for name in ("fraction", "fraction_error", "code", "strobe_box"):
            f[name][index] = row[name]
        f["strobe_x"][index] = row["strobe"][..., 0]
        f["strobe_v"][index] = row["strobe"][..., 1]
        f["basin_entropy"][index] = basin.entropy
        f["boundary_basin_entropy"][index] = basin.boundary_entropy
        f["safe_fraction"][index] = basin.safe_fraction
        f["unidentified_fraction"][index] = basin.unidentified
        f["attractor_map"][index] = global_label
        f["value_done"][index] = 1
        f.flush()


def value_row(ids, attractors, count: int, n_max: int) -> dict:
    """One value's arrays along the sweep's ``count`` attractors: ``fraction``,
    ``fraction_error`` (0 where absent), ``code`` ('' where absent), ``strobe`` (count,
    n_max, 2) and ``strobe_box`` (count, 4), NaN where absent; ``ids`` gives the global id
    of each of this value's attractors (analysis.basins.Attractors)."""
    a = attractors
    row = {"fraction": np.zeros(count), "fraction_error": np.zeros(count),
           "code": np.full(count, "", dtype=object), "strobe": np.full((count, n_max, 2), np.nan),
           "strobe_box": np.full((count, 4), np.nan)}
    k = min(a.strobe.shape[1], n_max)
    for i, g in enumerate(ids):
        row["fraction"][g], row["fraction_error"][g] = a.fraction[i], a.fraction_error[i]
        row["code"][g], row["strobe_box"][g] = a.code[i], a.box[i]
        row["strobe"][g, :k] = a.strobe[i, :k]
    return row
