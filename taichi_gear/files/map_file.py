"""The map file, written in place: the one format and the one writer of ``map``, of a
batch's map jobs (here or on Dask workers), of basins (maps over x0, v0) and of every
resumed run (layout: :data:`taichi_gear.files.schema.MAP_FIELDS`, docs/FILES.md).

A map file is made whole before its first tile: it appears at its path at once
(atomically) with every dataset allocated and written with its fill value, chunks
included, so that a tile's write changes raw data only and no HDF5 metadata. A run
killed at any moment (SIGKILL, a power cut) leaves a file that opens, whose tiles
flagged in ``tile_done`` hold what was written for them, and that ``--resume`` goes on
with. The writer opens the file for each tile and shuts it after, so that a reader (the
explorer, ``plot``) sees the tiles as they come.

The codes are indices into ``code_table``. While the map is written that is a table of
fixed-length entries, as many as the map can need (:func:`code_capacity`), filled as new
codes come (an unused entry is empty); the codes of a tile are in the table before the
tile is. ``finish`` writes the final file beside it, compact: its code table holds the
codes in the order they first appear tile by tile (whatever order the tiles came in:
a batch's on Dask is any), the basin and the curves join it, and it is renamed into
place. A graceful stop (Ctrl-C) stores the stages of the tile under way in the file.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np

from taichi_gear.axes import Axis

from .hdf5 import COPY_BLOCK, PendingFile, atomic_h5, copy_compact, write_attributes
from .schema import (
    ATTRACTOR_FIELDS,
    BASIN_LABEL,
    MAP_CODE_FIELDS,
    MAP_VALUE_FIELDS,
    N_MULTIPLIERS,
    allocate_fields,
    dimension_scale,
    label,
    map_fields,
    map_sizes,
    read_fields,
    text_name,
    write_fields,
)

#: The group of a basin's attractors (schema.ATTRACTOR_FIELDS).
ATTRACTORS = "attractors"

#: The group that holds an interrupted tile's progress through its stages
#: (analysis.stages.StageProgress.arrays), its ``tile`` an attribute.
STAGE_PROGRESS = "stage_progress"

#: Chunk shape of the map's datasets, at most (rows, columns; the rows no more than a
#: tile's).
CHUNK = {"y": 64, "x": 512}

#: Bytes of a code in the code table while the map is written (a code is n-p-q-r-s or a
#: kind: "12-4-4-4-6", "chaotic"; far shorter).
CODE_BYTES = 32

#: What only a map being written holds, left out of the final file: the time each tile
#: took (their sum is the final file's elapsed_s) and an interrupted tile's stages. The
#: code table is written anew, of the codes' own length.
WORKING_ONLY = ("tile_seconds", STAGE_PROGRESS, "code_table", "code_index")


def code_capacity(cells: int, ics: int) -> int:
    """Entries of the code table while a map of ``cells`` cells and ``ics`` initial
    conditions each is written: one code a cell and one per initial condition at most,
    and no more than int16 indices can name."""
    return int(min(np.iinfo(np.int16).max, cells * (1 + (ics if ics > 1 else 0))))


class CodeTable:
    """The codes of a map in the order they first came (``codes``, the list a MapResult
    holds as its ``code_table``), and the index of each."""

    def __init__(self, codes: list | None = None):
        self.codes = codes if codes is not None else []
        self.index = {c: i for i, c in enumerate(self.codes)}

    def encode(self, data: dict) -> dict:
        """A computed tile's datasets with its code strings (``code_text``, ``ic_code_text``)
        replaced by indices into the table, extended with the codes met for the first time:
        the tile as the map file stores it."""
        def index_of(text):
            if text not in self.index:
                self.index[text] = len(self.codes)
                self.codes.append(text)
            return self.index[text]

        encoded = {f.name: data[f.name] for f in MAP_VALUE_FIELDS}
        to_index = np.vectorize(index_of, otypes=[np.int16])
        for name in MAP_CODE_FIELDS:
            text = data[text_name(name)]
            if name == "code" or text.shape[-1] > 1:  # ic_code only with several ics
                encoded[name] = to_index(text)
        return encoded


class MapFile:
    """A map file being written in place: :meth:`create` (or :meth:`reopen`, to go on
    with one), ``write_tile`` per finished tile, then ``finish``, ``interrupted`` (kept,
    to resume) or ``abandon`` (deleted, when made by this run)."""

    def __init__(self, path, tile_rows: int, y_num: int, codes: CodeTable, written: int,
                 made_here: bool):
        self.path = Path(path)
        self.tile_rows, self.y_num = tile_rows, y_num
        self.codes = codes
        self.written = written  # entries of the code table in the file
        self.made_here = made_here

    @classmethod
    def create(cls, path, x: Axis, y: Axis, attrs: dict, ics: np.ndarray,
               tiles: int) -> MapFile:
        """The file of a new map, every dataset allocated and filled: ``attrs`` its root
        attributes (``tile_rows`` among them), ``ics`` its initial states (K, 2)."""
        k = ics.shape[0]
        rows = int(attrs["tile_rows"])
        sizes = map_sizes(x.num, y.num, k)
        with atomic_h5(path) as f:
            write_attributes(f, {**attrs, "complete": np.int8(0)})
            for axis in (x, y):
                dimension_scale(f, axis.name, axis.values)
            if k > 1:
                ic = dimension_scale(f, "ic", np.arange(k, dtype=np.int32))
                for j, name in enumerate(("ic_x0", "ic_v0")):
                    ds = f.create_dataset(name, data=ics[:, j])
                    ds.dims[0].attach_scale(ic)
                    ds.attrs.update(long_name=f"{name[3:]} of each initial condition",
                                    units="1")
            dimension_scale(f, "multiplier", np.arange(1, N_MULTIPLIERS + 1, dtype=np.int8))
            fields = map_fields(k)
            # chunks of no more rows than a tile: a tile's write then rewrites no chunk
            # that other tiles share (a chunk is read and written whole)
            chunk = {**CHUNK, "y": max(1, min(CHUNK["y"], rows))}
            allocate_fields(f, fields, sizes, {"y": y.name, "x": x.name}, chunk=chunk)
            for fd in fields:  # every chunk written now: a tile's write allocates none
                ds = f[fd.name]
                row_bytes = ds.dtype.itemsize * int(np.prod(ds.shape[1:]))
                step = max(chunk["y"], COPY_BLOCK // max(1, row_bytes) // chunk["y"] * chunk["y"])
                for start in range(0, y.num, step):  # in blocks of whole chunks' rows
                    block = slice(start, min(start + step, y.num))
                    ds[block] = np.full((block.stop - block.start,) + ds.shape[1:], fd.fill,
                                        ds.dtype)
            tile = dimension_scale(f, "tile", np.arange(tiles, dtype=np.int32))
            for name, data, what in (
                    ("tile_done", np.zeros(tiles, np.int8), "1: the tile's rows are computed"),
                    ("tile_seconds", np.zeros(tiles), "seconds the tile took")):
                ds = f.create_dataset(name, data=data)
                ds.dims[0].attach_scale(tile)
                ds.attrs.update(long_name=what, units="s" if name == "tile_seconds" else "1")
            capacity = code_capacity(x.num * y.num, k)
            index = dimension_scale(f, "code_index", np.arange(capacity, dtype=np.int16))
            table = f.create_dataset("code_table", data=np.zeros(capacity, f"S{CODE_BYTES}"))
            table.dims[0].attach_scale(index)
            table.attrs["long_name"] = ("the n-p-q-r-s codes (and kinds) that code and "
                                        "ic_code index; empty: not used yet")
        return cls(path, rows, y.num, CodeTable(), 0, made_here=True)

    @classmethod
    def reopen(cls, path, codes: CodeTable) -> MapFile:
        """The interrupted map file at ``path``, to go on with; ``codes``: its code table
        as read (MapResult.load)."""
        import h5py

        with h5py.File(path, "r") as f:
            rows, y_num = int(f.attrs["tile_rows"]), int(f["kind"].shape[0])
        return cls(path, rows, y_num, codes, len(codes.codes), made_here=False)

    def rows_of(self, tile: int) -> slice:
        return slice(tile * self.tile_rows, min((tile + 1) * self.tile_rows, self.y_num))

    def write_tile(self, tile: int, data: dict, seconds: float = 0.0) -> None:
        """Tile ``tile``'s encoded datasets (CodeTable.encode), the codes new to the table
        first, then the tile flagged done; flushed at each step."""
        import h5py

        codes = self.codes.codes
        with h5py.File(self.path, "r+") as f:
            if len(codes) > self.written:
                table = f["code_table"]
                if len(codes) > table.size:
                    raise ValueError(f"a map of more than {table.size} codes")
                new = codes[self.written:]
                too_long = [c for c in new if len(c.encode()) > CODE_BYTES]
                if too_long:
                    raise ValueError(f"the code {too_long[0]!r} is longer than {CODE_BYTES} "
                                     "bytes")
                table[self.written:len(codes)] = np.array([c.encode() for c in new],
                                                          f"S{CODE_BYTES}")
                f.flush()
            rows = self.rows_of(tile)
            for name, values in data.items():
                f[name][rows] = values
            f["tile_seconds"][tile] = seconds
            f.flush()
            f["tile_done"][tile] = 1
        self.written = len(codes)

    def interrupted(self, elapsed: float | None, tile: int | None = None,
                    stages: dict | None = None) -> None:
        """A graceful stop: the seconds spent so far (None: only the tiles' own, which
        ``tile_seconds`` holds) and, where a tile was under way, the progress of its stages
        (named arrays, analysis.stages.StageProgress.arrays) kept in the file for a
        resumed run (stored_stage_progress)."""
        import h5py

        with h5py.File(self.path, "r+") as f:
            if elapsed is not None:
                f.attrs["elapsed_s"] = float(elapsed)
            if stages is not None:
                if STAGE_PROGRESS in f:
                    del f[STAGE_PROGRESS]
                write_stage_progress(f, tile, stages)

    def abandon(self) -> None:
        """After a failure: a file this run made is deleted (a failed run leaves nothing);
        one it went on with keeps its finished tiles."""
        if self.made_here:
            with contextlib.suppress(OSError):
                self.path.unlink()

    def finish(self, elapsed: float, basin=None, attrs: dict | None = None,
               groups: tuple = ()) -> np.ndarray:
        """The final file, written beside this one and renamed into place: compact,
        without what only a map being written holds (WORKING_ONLY), its codes renumbered
        in the order they first appear tile by tile, its basin (analysis.basins.Basin),
        what each of ``groups`` writes into it (a function of the open file: the curves,
        curve_table.write_curves_group), ``attrs`` and ``complete``. Returns each old code
        index's new one."""
        import h5py

        pending = PendingFile(self.path)
        try:
            with h5py.File(self.path, "r") as src, h5py.File(pending.tmp, "w") as dst:
                copy_compact(src, dst, exclude=WORKING_ONLY)
                renumbered = self._renumber_codes(dst)
                write_code_table(dst, [self.codes.codes[i] for i in
                                       np.argsort(renumbered[:len(self.codes.codes)])])
                if basin is not None:
                    write_basin(dst, basin, {"y": dst.attrs["y_axis"], "x": dst.attrs["x_axis"]})
                for write in groups:
                    write(dst)
                write_attributes(dst, {**(attrs or {}), "complete": np.int8(1),
                                       "elapsed_s": float(elapsed)})
        except BaseException:
            pending.discard()
            raise
        pending.commit()
        return renumbered

    def _renumber_codes(self, f) -> np.ndarray:
        """Renumber the code fields of the open final file ``f`` in place, in the order
        the codes first appear tile by tile (each tile: ``code``, then ``ic_code``, each
        row by row, as CodeTable.encode met them); returns the new index of each old one."""
        names = [name for name in MAP_CODE_FIELDS if name in f]
        order: dict = {}
        tiles = f["tile_done"].size
        for t in range(tiles):
            rows = self.rows_of(t)
            for name in names:
                block = f[name][rows].ravel()
                found, first = np.unique(block, return_index=True)
                for old in found[np.argsort(first)]:
                    if old >= 0 and int(old) not in order:
                        order[int(old)] = len(order)
        for old in range(len(self.codes.codes)):  # a code no cell holds: after the rest
            order.setdefault(old, len(order))
        new_of_old = np.zeros(len(self.codes.codes), dtype=np.int16)
        for old, new in order.items():
            new_of_old[old] = new
        if not np.array_equal(new_of_old, np.arange(new_of_old.size)):
            lookup = np.concatenate([new_of_old, [-1]]).astype(np.int16)  # -1 stays -1
            for t in range(tiles):
                rows = self.rows_of(t)
                for name in names:
                    f[name][rows] = lookup[f[name][rows]]
        return new_of_old


def write_code_table(f, code_table: list) -> None:
    """The final file's code_table (along code_index): the code strings, named in the flag
    attributes of the code fields."""
    import h5py

    index = dimension_scale(f, "code_index", np.arange(len(code_table), dtype=np.int16))
    table = f.create_dataset("code_table", data=np.array(code_table, dtype=object),
                             dtype=h5py.string_dtype("utf-8"))
    table.dims[0].attach_scale(index)
    table.attrs["long_name"] = "the n-p-q-r-s codes (and kinds) that code and ic_code index"
    for name in MAP_CODE_FIELDS:
        if name in f and code_table:
            f[name].attrs["flag_values"] = np.arange(len(code_table), dtype=np.int16)
            f[name].attrs["flag_meanings"] = " ".join(code_table)


def code_table_in(f) -> list:
    """A map file's code strings (of a map being written: the entries used so far)."""
    return [c.decode() if isinstance(c, bytes) else str(c) for c in f["code_table"][()]
            if len(c)]


def write_map(path, result, attrs: dict) -> None:
    """A whole map file from a map's results object (jobs.maps.MapResult) and its root
    ``attrs``: its finished tiles written as a map writes them, then finished with its
    basin."""
    from .locks import holding

    with holding(path):  # one writer, from the file's creation to its finish
        _write_map(path, result, attrs)


def _write_map(path, result, attrs: dict) -> None:
    k = result.ics.count
    file = MapFile.create(path, result.x, result.y, attrs, result.ics.states(result.numerics),
                          result.tile_done.size)
    try:
        names = [f.name for f in map_fields(k)]
        data = {name: values for name, values in result.datasets().items() if name in names}
        file.codes = CodeTable(list(result.code_table))
        for t in np.nonzero(result.tile_done)[0]:
            rows = file.rows_of(int(t))
            file.write_tile(int(t), {n: v[rows] for n, v in data.items()})
        if result.complete:
            file.finish(result.elapsed, result.basin)
        else:
            file.interrupted(result.elapsed)
    except BaseException:
        file.abandon()
        raise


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
    """(tile, named arrays) of an interrupted map's tile progress (MapFile.interrupted,
    write_stage_progress); None where the file has none."""
    import h5py

    if STAGE_PROGRESS not in f:
        return None
    g = f[STAGE_PROGRESS]
    arrays = {}
    g.visititems(lambda name, obj: arrays.__setitem__(name, obj[()])
                 if isinstance(obj, h5py.Dataset) else None)
    return int(g.attrs["tile"]), arrays
