"""The per-point result fields are declared once (classify.POINT_FIELDS): the
classification has exactly them, every results object that holds a point's classification
holds all of them, and a point's values come out as plain Python values; likewise the
kernel's buffers (contract.KERNEL_BUFFERS) are exactly RawRun's fields beside the host's."""

from dataclasses import fields

import numpy as np

from taichi_gear.analysis.bifurcations import Side
from taichi_gear.analysis.classify import POINT_FIELDS, Classification
from taichi_gear.engine.contract import HOST_FIELDS, KERNEL_BUFFERS, RawRun, Sizes, bytes_per_point
from taichi_gear.jobs.sweep import SweepResult
from taichi_gear.jobs.trajectories import TrajectoryResult

NAMES = [f.name for f in POINT_FIELDS]


def _names(cls) -> set:
    return {f.name for f in fields(cls)}


def test_the_classification_has_exactly_the_declared_fields():
    assert [f.name for f in fields(Classification)] == NAMES


def test_every_results_object_of_a_point_holds_every_declared_field():
    for holder in (Side, SweepResult, TrajectoryResult):
        assert set(NAMES) <= _names(holder), holder.__name__


def test_a_points_fields_are_plain_values():
    c = Classification(kind=np.array([0, 1], np.int8), n=np.array([2, 0], np.int32),
                       pqrs=np.array([[1, 0, 1, 0], [0, 0, 0, 0]], np.int32),
                       code=np.array(["2-1-0-1-0", "chaos"], object),
                       tle=np.array([-0.1, 0.05]), status=np.array([0, 8], np.int32),
                       floquet=np.full((2, 2), np.nan + 0j), zero_one=np.array([np.nan, 0.9]))
    point = c.point(0)
    assert point["pqrs"] == (1, 0, 1, 0) and point["code"] == "2-1-0-1-0"
    assert type(point["kind"]) is int and type(point["tle"]) is float
    point["floquet"][0] = 1.0  # a copy, not a view
    assert np.isnan(c.floquet[0, 0])
    assert list(c.arrays()) == NAMES


def test_raw_run_has_one_field_per_kernel_buffer_and_the_memory_follows_them():
    assert [f.name for f in fields(RawRun)] == ([b.name for b in KERNEL_BUFFERS]
                                                 + [name for name, _ in HOST_FIELDS])
    small, large = Sizes(record=64, n_max=32, hits=1), Sizes(record=128, n_max=32, hits=1)
    # one more recorded period costs the strobe point's 2 float64
    assert bytes_per_point(large) - bytes_per_point(small) == 64 * 2 * 8
