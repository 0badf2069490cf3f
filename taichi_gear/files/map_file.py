"""The map file, written tile by tile: the one writer that ``map`` and the batch's finisher
share (layout: :data:`taichi_gear.files.schema.MAP_FIELDS`, described in docs/FILES.md).

The file is written under a temporary name in the target folder and renamed into place
by ``finish``: an interrupted map leaves a readable file that holds every finished tile
and says which are done (``tile_done``), a failed one leaves nothing.
"""

from __future__ import annotations

import numpy as np

from taichi_gear.axes import Axis

from .hdf5 import PendingH5, write_attributes
from .schema import (
    ATTRACTOR_FIELDS,
    BASIN_LABEL,
    MAP_CODE_FIELDS,
    N_MULTIPLIERS,
    allocate_fields,
    dimension_scale,
    label,
    map_fields,
    map_sizes,
    read_fields,
    write_fields,
)

#: The group of a basin's attractors (schema.ATTRACTOR_FIELDS).
ATTRACTORS = "attractors"

#: The group that holds an interrupted tile's progress through its stages
#: (analysis.stages.StageProgress.arrays), its ``tile`` an attribute.
STAGE_PROGRESS = "stage_progress"

#: Chunk shape of the map's datasets, at most (rows, columns).
CHUNK = {"y": 64, "x": 512}


class MapWriter(PendingH5):
    """A map file being written: ``write_tile`` per finished tile, then ``finish`` (renamed
    into place) or ``abandon`` (deleted)."""

    def __init__(self, path, x: Axis, y: Axis, attrs: dict, ics: np.ndarray, tiles: int,
                 resume_from=None):
        super().__init__(path, copy_from=resume_from)
        f = self.f
        self.x_name, self.y_name = x.name, y.name
        self.resumed = resume_from is not None
        if resume_from is not None:  # an interrupted map of this run: all is allocated
            self.table_written = f["code_table"].size if "code_table" in f else -1
            return
        write_attributes(f, attrs)
        for axis in (x, y):
            dimension_scale(f, axis.name, axis.values)
        k = ics.shape[0]
        if k > 1:
            ic = dimension_scale(f, "ic", np.arange(k, dtype=np.int32))
            for j, name in enumerate(("ic_x0", "ic_v0")):
                ds = f.create_dataset(name, data=ics[:, j])
                ds.dims[0].attach_scale(ic)
                ds.attrs.update(long_name=f"{name[3:]} of each initial condition", units="1")
        dimension_scale(f, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
        allocate_fields(f, map_fields(k), map_sizes(x.num, y.num, k),
                        {"y": y.name, "x": x.name}, chunk=CHUNK)
        tile = dimension_scale(f, "tile", np.arange(tiles, dtype=np.int32))
        done = f.create_dataset("tile_done", data=np.zeros(tiles, dtype=np.int8))
        done.dims[0].attach_scale(tile)
        done.attrs.update(long_name="1: the tile's rows are computed", units="1")
        self.table_written = -1

    def write_tile(self, index: int, rows: slice, data: dict, code_table: list) -> None:
        """The encoded datasets of tile ``index`` (its rows), flushed, and the tile done."""
        f = self.f
        for name, values in data.items():
            f[name][rows] = values
        if len(code_table) != self.table_written:
            self._write_code_table(code_table)
            self.table_written = len(code_table)
        f["tile_done"][index] = 1
        f.flush()

    def _write_code_table(self, code_table: list) -> None:
        """code_table (along code_index): the code strings; rewritten whenever one is new,
        and named in the flag attributes of the code fields."""
        import h5py

        f = self.f
        for name in ("code_table", "code_index"):
            if name in f:
                del f[name]
        index = dimension_scale(f, "code_index", np.arange(len(code_table), dtype=np.int16))
        table = f.create_dataset("code_table", data=np.array(code_table, dtype=object),
                                 dtype=h5py.string_dtype("utf-8"))
        table.dims[0].attach_scale(index)
        table.attrs["long_name"] = "the n-p-q-r-s codes (and kinds) that code and ic_code index"
        for name in MAP_CODE_FIELDS:
            if name in f and code_table:
                f[name].attrs["flag_values"] = np.arange(len(code_table), dtype=np.int16)
                f[name].attrs["flag_meanings"] = " ".join(code_table)

    def write_stage_progress(self, tile: int, arrays: dict) -> None:
        """Where the interrupted tile ``tile`` stands in its stages (named arrays), for a
        resumed run to go on from (stage_progress_in)."""
        self.clear_stage_progress()
        write_stage_progress(self.f, tile, arrays)
        self.f.flush()

    def clear_stage_progress(self) -> None:
        if STAGE_PROGRESS in self.f:
            del self.f[STAGE_PROGRESS]

    def write_basin(self, basin) -> None:
        """A basin's ``attractor`` labels and ``attractors`` group (analysis.basins.Basin),
        with its measures as the group's attributes."""
        write_basin(self.f, basin, {"y": self.y_name, "x": self.x_name})

    def finish(self, complete: bool, elapsed: float) -> None:
        """Close the file and rename it into place. A resumed map, once complete, is
        rewritten without the space its interrupted run's stage progress held, so that
        it has the size of the map run without a break."""
        if "code_table" not in self.f:
            self._write_code_table([])
        super().finish(complete, elapsed, compact=self.resumed and complete)


def write_map(path, result, attrs: dict) -> None:
    """A whole map file from a map's results object (jobs.maps.MapResult) and its root
    ``attrs``: the finished tiles written as a map writes them, then its basin."""
    k = result.ics.count
    writer = MapWriter(path, result.x, result.y, attrs, result.ics.states(result.numerics),
                       result.tile_done.size)
    try:
        names = [f.name for f in map_fields(k)]
        data = {name: values for name, values in result.datasets().items() if name in names}
        for t in np.nonzero(result.tile_done)[0]:
            rows = slice(t * result.tile_rows, min((t + 1) * result.tile_rows, result.y.num))
            writer.write_tile(int(t), rows, {n: v[rows] for n, v in data.items()},
                              list(result.code_table))
        if result.basin is not None:
            writer.write_basin(result.basin)
    except BaseException:
        writer.abandon()
        raise
    writer.finish(result.complete, result.elapsed)


def write_basin(f, basin, dim_names: dict) -> None:
    """Write a Basin into an open map file: the ``attractor`` dataset (y, x) and the
    ``attractors`` group (see schema.ATTRACTOR_FIELDS), its measures as attributes."""
    ds = f.create_dataset(BASIN_LABEL.name, data=BASIN_LABEL.cast(basin.label))
    ds.attrs["comment"] = "-1: unresolved, diverged or not computed"
    label(f, ds, BASIN_LABEL, dim_names)
    a = basin.attractors
    g = f.create_group(ATTRACTORS)
    count, longest = len(a), a.strobe.shape[1]
    dimension_scale(g, "attractor", np.arange(count, dtype=np.int16))
    dimension_scale(g, "orbit_point", np.arange(longest, dtype=np.int16))
    dimension_scale(g, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
    values = {"code": a.code, "name": np.array(a.names(), dtype=object), "kind": a.kind,
              "n": a.n, "confirmed": a.confirmed, "strobe_x": a.strobe[..., 0],
              "strobe_v": a.strobe[..., 1], "floquet/re": a.floquet.real,
              "floquet/im": a.floquet.imag, "tle": a.tle, "visits": a.visits,
              "safe": a.safe, "cells": a.cells, "fraction": a.fraction,
              "fraction_error": a.fraction_error}
    write_fields(g, ATTRACTOR_FIELDS, values, {})
    g.attrs.update({"unidentified_fraction": basin.unidentified,
                    "basin_entropy": basin.entropy,
                    "boundary_basin_entropy": basin.boundary_entropy,
                    "boundary_boxes": basin.boundary_boxes,
                    "entropy_box": basin.entropy_box,
                    "fractal_boundary": np.int8(basin.fractal),
                    "safe_states": ",".join(basin.safe_states),
                    "safe_fraction": basin.safe_fraction})


def basin_in(f) -> dict | None:
    """A map file's basin as stored (None where it has none): ``label`` (y, x), the
    ``attractors`` group's datasets by name and its attributes (``measures``)."""
    if BASIN_LABEL.name not in f or ATTRACTORS not in f:
        return None
    g = f[ATTRACTORS]
    return {"label": f[BASIN_LABEL.name][()].astype(np.int64),
            "attractors": read_fields(g, ATTRACTOR_FIELDS), "measures": dict(g.attrs)}


def write_stage_progress(f, tile: int, arrays: dict, **attrs) -> None:
    """The STAGE_PROGRESS group in the open file ``f``: the tile, ``attrs`` and the named
    arrays (analysis.stages.StageProgress.arrays)."""
    import h5py

    g = f.create_group(STAGE_PROGRESS)
    g.attrs["tile"] = np.int64(tile)
    g.attrs.update(attrs)
    for name, value in arrays.items():
        value = np.asarray(value)
        if value.dtype == object:
            g.create_dataset(name, data=value.astype(str).astype(object),
                             dtype=h5py.string_dtype("utf-8"))
        else:
            g.create_dataset(name, data=value)


def stage_progress_in(f) -> tuple[int, dict] | None:
    """(tile, named arrays) of an interrupted map's tile progress (MapWriter.
    write_stage_progress); None where the file has none."""
    import h5py

    if STAGE_PROGRESS not in f:
        return None
    g = f[STAGE_PROGRESS]
    arrays = {}
    g.visititems(lambda name, obj: arrays.__setitem__(name, obj[()])
                 if isinstance(obj, h5py.Dataset) else None)
    return int(g.attrs["tile"]), arrays
