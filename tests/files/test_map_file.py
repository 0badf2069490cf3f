"""The map file: one format and one writer (files.map_file.MapFile) for `map`, a batch's
map jobs and resumed runs; the final file the same whatever order the tiles came in, and
the files of the previous format still read."""

import io
from pathlib import Path

import h5py
import numpy as np
import pytest

from taichi_gear.axes import Axis
from taichi_gear.files.map_file import MapFile
from taichi_gear.jobs.batch import map_tile_task, run_jobs
from taichi_gear.jobs.batch_spec import load_spec
from taichi_gear.jobs.maps import (
    InitialConditions,
    MapResult,
    behaviour_map,
    map_attributes,
    plan_map,
)
from taichi_gear.params import Numerics

DATA = Path(__file__).parent.parent / "data"
#: The map of the two files of the previous format in tests/data, written by revision
#: ca16b26 (`behaviour_map` to legacy_map.h5; `batch.create_working_file` and tile 0 by
#: `write_working_tile` to legacy_batch_working_map.h5: codes as text, sorted at the end).
LEGACY_AXES = (Axis("omega", 0.6, 2.0, 8), Axis("F", 0.05, 0.2, 4))
LEGACY_NUMERICS = Numerics(transient=100, record=64)


def datasets(path, leave_out=()):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) and name not in leave_out else None)
    return out


def assert_same_datasets(a, b, leave_out=()):
    da, db = datasets(a, leave_out), datasets(b, leave_out)
    assert sorted(da) == sorted(db)
    for name in da:
        np.testing.assert_array_equal(da[name], db[name], err_msg=name)


def _same_cells(a: MapResult, b: MapResult, rows=slice(None)) -> None:
    np.testing.assert_array_equal(a.codes()[rows], b.codes()[rows])
    np.testing.assert_array_equal(np.asarray(a.code_table, object)[a.ic_code_index[rows]],
                                  np.asarray(b.code_table, object)[b.ic_code_index[rows]])
    for name in ("n", "kind", "tle", "zero_one", "floquet", "end_state", "strobe_box",
                 "visits", "periods_run", "settled", "n_attractors", "status"):
        np.testing.assert_array_equal(getattr(a, name)[rows], getattr(b, name)[rows],
                                      err_msg=name)


@pytest.fixture(scope="module")
def new_map(tmp_path_factory):
    return behaviour_map(*LEGACY_AXES, numerics=LEGACY_NUMERICS, ics=InitialConditions(2),
                         tile_points=32, out=tmp_path_factory.mktemp("new") / "m.h5")


def test_a_finished_map_of_the_previous_format_reads_as_the_same_map(new_map):
    old = MapResult.load(DATA / "legacy_map.h5")
    assert old.complete and old.tile_done.tolist() == [1, 1]
    _same_cells(old, new_map)


def test_a_batch_working_file_of_the_previous_format_reads_with_its_finished_tile(new_map):
    """Its codes were text until the batch finished; tile 0 of 2 was written."""
    old = MapResult.load(DATA / "legacy_batch_working_map.h5")
    assert not old.complete and old.tile_done.tolist() == [1, 0]
    _same_cells(old, new_map, slice(0, 2))
    assert (old.code_index[2:] == -1).all()
    old.plot()


def _tiles_in_order(path, plan, order):
    file = MapFile.create(path, plan.x, plan.y, map_attributes(plan, InitialConditions(2)),
                          plan.states, plan.tiles)
    for t in order:
        data, seconds = map_tile_task(plan, t)
        file.write_tile(t, file.codes.encode(data), seconds)
    return file.finish(1.0)


def test_the_final_file_is_the_same_whatever_order_its_tiles_came_in(tmp_path):
    """As on a Dask cluster: tiles written last first, then finished, give the file of
    tiles in order, dataset for dataset (the code table in the order its codes first
    appear tile by tile, each cell's code and those of its initial states the same)."""
    plan = plan_map(*LEGACY_AXES, numerics=LEGACY_NUMERICS, ics=InitialConditions(2),
                    tile_points=16)
    assert plan.tiles == 4
    in_order = _tiles_in_order(tmp_path / "a.h5", plan, range(4))
    reversed_ = _tiles_in_order(tmp_path / "b.h5", plan, [3, 2, 1, 0])
    assert np.array_equal(in_order, np.arange(in_order.size))  # nothing to renumber
    assert not np.array_equal(reversed_, np.arange(reversed_.size))  # the test tests it
    assert_same_datasets(tmp_path / "a.h5", tmp_path / "b.h5")
    with h5py.File(tmp_path / "a.h5") as f:
        assert "tile_seconds" not in f and f["code_table"].dtype.kind == "O"
        assert f["code"].attrs["flag_meanings"].split() == [c.decode() for c in
                                                            f["code_table"][()]]


def test_a_batch_map_job_writes_the_file_that_map_writes(tmp_path):
    """The same axes, numerics and tiles: every dataset the same (their provenance and
    times aside, which are attributes)."""
    spec = tmp_path / "spec.toml"
    spec.write_text(f'[[job]]\nkind = "map"\nout = "{tmp_path / "b.h5"}"\n'
                    'x = "omega:0.6:2.0:8"\ny = "F:0.05:0.2:4"\nics = 2\ntile_points = 32\n'
                    'transient = 100\nrecord = 64\n')
    run_jobs(load_spec(spec), stream=io.StringIO())
    behaviour_map(*LEGACY_AXES, numerics=LEGACY_NUMERICS, ics=InitialConditions(2),
                  tile_points=32, out=tmp_path / "m.h5")
    assert_same_datasets(tmp_path / "b.h5", tmp_path / "m.h5")
    with h5py.File(tmp_path / "b.h5") as b, h5py.File(tmp_path / "m.h5") as m:
        assert b.attrs["complete"] == m.attrs["complete"] == 1
        assert "batch_spec" in b.attrs and "batch_spec" not in m.attrs
