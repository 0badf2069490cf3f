"""The map file, written tile by tile: the one writer that ``map`` and the batch's finisher
share (layout: :data:`taichi_gear.files.schema.MAP_FIELDS`, described in docs/FILES.md).

The file is written under a temporary name in the target folder and renamed into place
by ``finish``: an interrupted map leaves a readable file that holds every finished tile
and says which are done (``tile_done``), a failed one leaves nothing.
"""

from __future__ import annotations

import contextlib

import numpy as np

from taichi_gear.axes import Axis

from .hdf5 import PendingFile, write_attributes
from .schema import (
    MAP_CODE_FIELDS,
    N_MULTIPLIERS,
    allocate_fields,
    dimension_scale,
    map_fields,
    map_sizes,
)

#: Chunk shape of the map's datasets, at most (rows, columns).
CHUNK = {"y": 64, "x": 512}


class MapWriter:
    """A map file being written: ``write_tile`` per finished tile, then ``finish`` (renamed
    into place) or ``abandon`` (deleted)."""

    def __init__(self, path, x: Axis, y: Axis, attrs: dict, ics: np.ndarray, tiles: int):
        import h5py

        self.pending = PendingFile(path)
        self.f = f = h5py.File(self.pending.tmp, "w")
        write_attributes(f, attrs)
        for axis in (x, y):
            dimension_scale(f, axis.name, axis.values).attrs["long_name"] = axis.name
        k = ics.shape[0]
        if k > 1:
            ic = dimension_scale(f, "ic", np.arange(k, dtype=np.int32))
            for j, name in enumerate(("ic_x0", "ic_v0")):
                f.create_dataset(name, data=ics[:, j]).dims[0].attach_scale(ic)
        dimension_scale(f, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
        allocate_fields(f, map_fields(k), map_sizes(x.num, y.num, k),
                        {"y": y.name, "x": x.name}, chunk=CHUNK)
        tile = dimension_scale(f, "tile", np.arange(tiles, dtype=np.int32))
        f.create_dataset("tile_done", data=np.zeros(tiles, dtype=np.int8)).dims[0].attach_scale(tile)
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
        for name in MAP_CODE_FIELDS:
            if name in f and code_table:
                f[name].attrs["flag_values"] = np.arange(len(code_table), dtype=np.int16)
                f[name].attrs["flag_meanings"] = " ".join(code_table)

    def finish(self, complete: bool, elapsed: float) -> None:
        self.f.attrs["complete"] = np.int8(complete)
        self.f.attrs["elapsed_s"] = float(elapsed)
        if "code_table" not in self.f:
            self._write_code_table([])
        self.f.close()
        self.pending.commit()

    def abandon(self) -> None:
        with contextlib.suppress(Exception):
            self.f.close()
        self.pending.discard()
