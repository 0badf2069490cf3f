"""One cell record (engine.contract.KERNEL_BUFFERS, point_fields.POINT_FIELDS): how the
launches of one record join and what a settled point of a staged run holds follow each
buffer's and each point field's declaration, so that a new one needs no other edit there."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from taichi_gear.analysis import stages
from taichi_gear.analysis.stages import run_staged
from taichi_gear.conventions import N_LINES, STATUS_DIVERGED, STATUS_HIT_OVERFLOW
from taichi_gear.engine import contract as C
from taichi_gear.engine.launch import Window, join_fields, point_array
from taichi_gear.params import ModelParams, Numerics
from taichi_gear.point_fields import PointField

SIZES = C.Sizes(record=3, n_max=1, hits=3)


def _two_launches():
    """Two launches of 2 points, records of 1 and 3 periods (offsets 0 and 1), every
    buffer at its fill: what each test then sets by hand."""
    windows = [Window(5, 1, 1, offset=0, whole=4), Window(0, 3, 1, offset=1, whole=4)]
    parts = [C.allocate(2, C.Sizes(record=w.record, n_max=1, hits=3)) for w in windows]
    return list(zip(windows, parts))


def test_every_kernel_buffer_declares_a_known_join():
    assert {b.join for b in C.KERNEL_BUFFERS} <= set(C.JOINS)


def test_kept_crossings_join_in_order_their_periods_from_the_whole_records_start():
    """Line 0 of point 0: 2 kept crossings in the first launch and 2 in the second, H = 3:
    the first three of the four, the second launch's periods moved by its offset, 4
    crossings counted and the buffer said full; point 1 crossed nothing."""
    parts = _two_launches()
    (_, a), (_, b) = parts
    a["hit_phase"][0, 0, :2], a["hit_period"][0, 0, :2], a["n_hits"][0, 0] = [0.1, 0.2], 0, 2
    b["hit_phase"][0, 0, :2], b["hit_period"][0, 0, :2], b["n_hits"][0, 0] = [0.3, 0.4], [0, 2], 2
    joined = join_fields(parts)
    np.testing.assert_array_equal(joined["hit_phase"][0, 0], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(joined["hit_period"][0, 0], [0, 0, 1])
    assert joined["n_hits"][0, 0] == 4 and joined["n_hits"][1].sum() == 0
    assert np.isnan(joined["hit_phase"][1]).all() and np.isnan(joined["hit_phase"][0, 1:]).all()
    assert joined["status"][0] & STATUS_HIT_OVERFLOW and joined["status"][1] == 0


def test_each_join_of_the_declarations_by_hand():
    """Strobe points concatenated, counts summed, the counters' window starts of the first
    launch, extremes as minima and maxima, grazing distances as the smallest (the nearest
    one signed), the TLE weighted 1 : 3 by the launches' periods, the last tangent maps
    and end state, the status bits of both."""
    parts = _two_launches()
    (_, a), (_, b) = parts
    a["strobe"][:, 0] = 1.0
    b["strobe"][:, :] = 2.0
    a["counts"][:], b["counts"][:] = 1, 2
    a["counts_at"][:], b["counts_at"][:] = 7, 9
    a["extremes"][0], b["extremes"][0] = [-1, 1, -2, 2, -3, 3], [-2, 0.5, np.nan, 4, -1, 2]
    a["graze"][0], b["graze"][0] = [0.1, np.nan, 0.3, np.nan], [0.2, 0.05, np.nan, np.nan]
    a["nearest"][0], b["nearest"][0] = [-0.1, np.nan, 0.3, np.nan], [0.2, -0.05, -0.2, np.nan]
    a["tle"][:], b["tle"][:] = 0.4, 0.8
    a["final_state"][:], b["final_state"][:] = 5.0, 6.0
    a["status"][0], b["status"][1] = STATUS_DIVERGED, 0
    with np.errstate(invalid="ignore"):
        joined = join_fields(parts)
    np.testing.assert_array_equal(joined["strobe"][0, :, 0], [1, 2, 2, 2])
    np.testing.assert_array_equal(joined["counts"], 3)
    np.testing.assert_array_equal(joined["counts_at"], 7)
    np.testing.assert_array_equal(joined["extremes"][0], [-2, 1, -2, 4, -3, 3])
    np.testing.assert_array_equal(joined["graze"][0], [0.1, 0.05, 0.3, np.nan])
    np.testing.assert_array_equal(joined["nearest"][0], [-0.1, -0.05, -0.2, np.nan])
    np.testing.assert_allclose(joined["tle"], 0.25 * 0.4 + 0.75 * 0.8, rtol=1e-15)
    np.testing.assert_array_equal(joined["final_state"], 6.0)
    np.testing.assert_array_equal(joined["status"], [STATUS_DIVERGED, 0])


def test_a_planted_buffer_is_joined_by_its_declaration():
    planted = (C.Buffer("peak_force", np.float64, np.nan, (), "a new maximum", C.JOIN_RANGE),
               C.Buffer("impacts", np.int32, 0, (N_LINES,), "a new count", C.JOIN_SUM))
    windows = [Window(0, 2, 1), Window(0, 2, 1, offset=2)]
    parts = [(w, {"peak_force": np.array([[-k, 2.0 * k]]),
                  "impacts": np.full((1, N_LINES), k)}) for k, w in enumerate(windows, start=1)]
    joined = join_fields(parts, planted)
    np.testing.assert_array_equal(joined["peak_force"], [[-2.0, 4.0]])
    np.testing.assert_array_equal(joined["impacts"], np.full((1, N_LINES), 3))


@pytest.fixture(scope="module")
def staged():
    """A period-1 point (ω 2.0), which settles, and chaos (ω 1.0), which does not (the
    points of tests/analysis/test_stages.py)."""
    points = point_array([2.0, 1.0], 0.13, 0.25, 1.0, 0.0)
    return run_staged(points, ModelParams(1.0, 0.13, 0.25), Numerics())


def test_a_settled_point_holds_its_orbits_records_and_every_other_buffer_empty(staged):
    assert staged.settled.tolist() == [True, False]
    for b in C.KERNEL_BUFFERS:
        value = getattr(staged.raw, b.name)[0]
        if b.from_orbit or b.orbit_pass:
            continue
        np.testing.assert_array_equal(value, np.full_like(value, b.empty), err_msg=b.name)
    assert np.isfinite(staged.raw.strobe[0]).all() and staged.raw.counts[0].sum() > 0
    # the orbit pass's sums stand for the whole record: its M = 100 periods of T = 2π/ω
    # are spent in the five states, whatever the pass's own length
    np.testing.assert_allclose(staged.raw.state_time[0].sum(), 100 * 2 * np.pi / 2.0,
                               rtol=1e-12)
    least, greatest = staged.raw.mesh_force_range[0]
    assert least < greatest and np.isfinite([least, greatest]).all()
    # the unsettled point's own records: its crossings were counted, its TLE measured
    assert staged.raw.n_hits[1].sum() > 0 and np.isfinite(staged.raw.tle[1])


def test_a_settled_points_classification_holds_a_planted_fields_fill(monkeypatch):
    """The fields a settled point's orbit does not give hold their declared fills."""
    planted = PointField("planted_value", np.float64, -2.0, float, "a new field")
    monkeypatch.setattr(stages, "POINT_FIELDS", (*stages.POINT_FIELDS, planted))
    raw = C.RawRun(**C.allocate(3, SIZES), history=None, steps_per_period=np.full(3, 1))
    done = np.array([True, False, True])
    orbits = stages._empty_orbits(raw, Numerics(record=3, n_max=1), done)
    np.testing.assert_array_equal(orbits.classes["planted_value"], [-2.0, -2.0])
    assert orbits.classes["floquet"].shape == (2, 2) and orbits.classes["pqrs"].shape == (2, 4)
    assert orbits.raw["strobe"].shape == (2, 3, 2)


#: A new kernel buffer declared and nothing else changed: allocated, given to the kernel
#: (which does not write it), and carried to the staged run's records.
PLANTED_BUFFER = textwrap.dedent("""
    import json
    import numpy as np
    from dataclasses import make_dataclass
    from taichi_gear.engine import contract as C
    planted = C.Buffer("planted", np.float64, -7.0, (N_LINES,), "a new buffer", C.JOIN_MIN)
    C.KERNEL_BUFFERS = (*C.KERNEL_BUFFERS, planted)
    C.RawRun = make_dataclass("RawRun", [b.name for b in C.KERNEL_BUFFERS]
                              + [name for name, _ in C.HOST_FIELDS])
    from taichi_gear.analysis.stages import run_staged
    from taichi_gear.engine.launch import point_array
    from taichi_gear.params import ModelParams, Numerics
    points = point_array([2.0, 1.0], 0.13, 0.25, 1.0, 0.0)
    staged = run_staged(points, ModelParams(1.0, 0.13, 0.25), Numerics(transient=200))
    print(json.dumps({"settled": staged.settled.tolist(),
                      "planted": staged.raw.planted.tolist()}))
""").replace("N_LINES", str(N_LINES))


def test_a_planted_kernel_buffer_reaches_a_staged_runs_records_by_its_declaration():
    """Its fill where the kernel ran the record (it writes nothing there) and, its declared
    empty value, where the point settled (not the zero of a record built by hand)."""
    done = subprocess.run([sys.executable, "-c", PLANTED_BUFFER], capture_output=True,
                          text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["settled"] == [True, False]
    assert out["planted"] == [[-7.0] * N_LINES, [-7.0] * N_LINES]


#: A new map-only cell value declared (files.schema.CELL_VALUES) with its computation
#: (jobs.maps.CELL_VALUE_OF): the largest strobe x of each cell's attractor, in float64.
PLANTED_CELL_VALUE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from taichi_gear.files import schema
    planted = schema.CellValue("peak_x", "largest strobe x", (schema.Field(
        "peak_x", np.float64, np.nan, schema.MAP_DIMS, {"long_name": "largest strobe x"}),))
    schema.CELL_VALUES = (*schema.CELL_VALUES, planted)
    schema.MAP_FIELDS = (*schema.MAP_FIELDS, *planted.fields)
    schema.MAP_VALUE_FIELDS = (*schema.MAP_VALUE_FIELDS, *planted.fields)
    from taichi_gear.axes import Axis
    from taichi_gear.jobs import maps
    from taichi_gear.params import Numerics
    maps.CELL_VALUE_OF["peak_x"] = lambda run: np.nanmax(run.raw.strobe[run.pick, :, 0], axis=1)
    made = maps.behaviour_map(Axis("omega", 0.6, 2.0, 4), Axis("F", 0.05, 0.2, 3),
                              numerics=Numerics(transient=200, record=64), out=sys.argv[1])
    loaded = maps.MapResult.load(sys.argv[1])
    print(json.dumps({"made": made.peak_x.tolist(), "loaded": loaded.peak_x.tolist(),
                      "box": loaded.strobe_box[..., 1].tolist(),
                      "dataset": loaded.datasets()["peak_x"].tolist()}))
""")


def test_a_planted_cell_value_is_computed_stored_and_read_back_by_its_declaration(tmp_path):
    """MapResult, the map file and its loader carry it with no other change: the value
    made, the value read back and the strobe box's x maximum (float32) agree."""
    done = subprocess.run([sys.executable, "-c", PLANTED_CELL_VALUE, str(tmp_path / "m.h5")],
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    made, loaded, box = (np.array(out[k]) for k in ("made", "loaded", "box"))
    assert made.shape == (3, 4) and np.isfinite(made).all()
    np.testing.assert_array_equal(loaded, made)
    np.testing.assert_array_equal(np.array(out["dataset"]), made)
    np.testing.assert_allclose(loaded, box, rtol=1e-6)  # stored as float32 there


def test_every_cell_value_is_computed_by_a_tile():
    from taichi_gear.files.schema import CELL_VALUES, MAP_FIELDS
    from taichi_gear.jobs.maps import CELL_VALUE_OF

    assert set(CELL_VALUE_OF) == {v.name for v in CELL_VALUES}
    names = [f.name for f in MAP_FIELDS]
    assert all(f.name in names for v in CELL_VALUES for f in v.fields)
