"""The per-point result fields are declared once (point_fields.POINT_FIELDS): the
classification has exactly them, every results object that holds a point's classification
holds all of them, every file stores them and reads them back, and a point's values come
out as plain Python values; likewise the kernel's buffers (contract.KERNEL_BUFFERS) are
exactly RawRun's fields beside the host's."""

from dataclasses import fields

import numpy as np

from taichi_gear.analysis.bifurcations import Side
from taichi_gear.analysis.classify import Classification
from taichi_gear.axes import Axis
from taichi_gear.engine.contract import HOST_FIELDS, KERNEL_BUFFERS, RawRun, Sizes, bytes_per_point
from taichi_gear.files import schema
from taichi_gear.jobs.maps import MapResult, behaviour_map
from taichi_gear.jobs.sweep import SweepResult, sweep
from taichi_gear.jobs.trajectories import TrajectoryResult, trajectory
from taichi_gear.params import Numerics
from taichi_gear.point_fields import POINT_FIELDS, TEXT, PointField

SHORT = Numerics(transient=200, record=64)

NAMES = [f.name for f in POINT_FIELDS]


def _names(cls) -> set:
    return {f.name for f in fields(cls)}


def test_the_classification_has_exactly_the_declared_fields():
    assert [f.name for f in fields(Classification)] == NAMES


def test_every_results_object_of_a_point_holds_every_declared_field():
    for holder in (Side, SweepResult, TrajectoryResult):
        assert set(NAMES) <= _names(holder), holder.__name__
    # a map holds its codes as indices into its code table
    assert set(NAMES) - {"code"} <= _names(MapResult) and "code_index" in _names(MapResult)
    for holder in (Side, SweepResult, TrajectoryResult, MapResult):
        assert callable(holder.point_fields)


def _same(a, b, name):
    if isinstance(a, np.ndarray) and a.dtype == object:
        assert list(a.ravel()) == list(np.asarray(b).ravel()), name
    else:
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_every_file_stores_every_point_field_and_reads_it_back(tmp_path):
    run = sweep(Axis("omega", 1.0, 1.6, 3), fixed={"F": 0.1, "eps": 0.25}, numerics=SHORT,
                bifurcations=False, out=tmp_path / "s.h5")
    back = SweepResult.load(tmp_path / "s.h5")
    one = trajectory(1.3, 0.1, 0.25, numerics=SHORT)
    one.save(tmp_path / "t.h5")
    again = TrajectoryResult.load(tmp_path / "t.h5")
    plane = behaviour_map(Axis("omega", 1.0, 1.6, 3), Axis("F", 0.05, 0.1, 2),
                          fixed={"eps": 0.25}, numerics=SHORT, out=tmp_path / "m.h5")
    read = MapResult.load(tmp_path / "m.h5")
    assert np.isfinite(run.floquet).any() and np.isfinite(plane.floquet).any()
    for name in NAMES:
        _same(getattr(run, name), getattr(back, name), f"sweep {name}")
        _same(getattr(one, name), getattr(again, name), f"trajectory {name}")
        assert type(getattr(again, name)) is type(getattr(one, name)), name
        if name != "code":
            _same(getattr(plane, name), getattr(read, name), f"map {name}")
    np.testing.assert_array_equal(read.codes(), plane.codes())


def test_a_new_point_field_is_stored_read_and_given_to_xarray_by_its_declaration(
        monkeypatch):
    """What adding a field takes: its declaration; the file layer follows it."""
    extra = PointField("margin", np.float64, np.nan, float, "a test field",
                       attrs={"long_name": "margin"})
    ratios = PointField("ratios", np.int32, -1, tuple, "a field with columns",
                        file_dtype=np.int16, columns=("a", "b"))
    monkeypatch.setattr(schema, "POINT_FIELDS", (*POINT_FIELDS, extra, ratios))
    names = [f.name for f in schema.point_field_datasets(("point",))]
    assert {"margin", "a", "b", "floquet/re", "floquet/im", "p", "code"} <= set(names)
    values = {"margin": np.array([0.5, np.nan]), "ratios": np.array([[1, 2], [3, 4]]),
              "floquet": np.array([[0.5 + 0.1j, 0.2], [np.nan, np.nan]]),
              "pqrs": np.array([[1, 0, 1, 0], [0, 0, 0, 0]]), "code": np.array(["1-1-0-1-0",
                                                                                  "chaos"], object),
              **{f.name: np.zeros((2, *((len(f.columns),) if f.columns else ())))
                 for f in POINT_FIELDS if f.name not in ("floquet", "pqrs", "code")}}
    stored = schema.to_datasets(values)
    assert list(stored["b"]) == [2, 4] and list(stored["floquet/im"][0]) == [0.1, 0.0]
    back = schema.from_datasets(stored)
    for name, value in values.items():
        _same(value, back[name], name)
    assert back["ratios"].dtype == np.int32 and back["code"].dtype == object


def test_text_fields_are_stored_as_text_and_numbers_in_their_file_type():
    by_name = {f.name: f for f in schema.SWEEP_FIELDS}
    assert by_name["code"].dtype == TEXT and by_name["n"].dtype == np.int16
    assert by_name["status"].dtype == np.int8 and by_name["floquet/re"].dims == ("point",
                                                                                  "multiplier")
    assert {f.name: f for f in schema.MAP_FIELDS}["code"].dtype == np.int16  # an index


def test_raw_run_has_one_field_per_kernel_buffer_and_the_memory_follows_them():
    assert [f.name for f in fields(RawRun)] == ([b.name for b in KERNEL_BUFFERS]
                                                 + [name for name, _ in HOST_FIELDS])
    small, large = Sizes(record=64, n_max=32, hits=1), Sizes(record=128, n_max=32, hits=1)
    # one more recorded period costs the strobe point's 2 float64
    assert bytes_per_point(large) - bytes_per_point(small) == 64 * 2 * 8
