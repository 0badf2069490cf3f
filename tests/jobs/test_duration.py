"""A large run says how long it will take before it starts, from a calibration of a
sample of its own cells, and that more than an hour is best spread over a cluster.

(From the third new-user review, item 6: a 10000×10000 map, or basins of 100000 values,
started without a word.)"""

import pytest
from cli_helpers import SHORT, run_cli

from taichi_gear.jobs import duration


def test_a_large_map_is_timed_on_a_sample_of_its_cells_before_it_starts(monkeypatch, capsys,
                                                                          tmp_path):
    sampled = []
    real = duration.compute_tile

    def counted(plan, tile, resume_from=None):
        sampled.append((plan.x.num, plan.y.num, plan.x.start, plan.x.stop))
        return real(plan, tile, resume_from)

    monkeypatch.setattr(duration, "compute_tile", counted)
    monkeypatch.setattr(duration, "CALIBRATED_WORK", 1.0)  # this small map counts as large
    monkeypatch.setattr(duration, "CALIBRATION_SIDE", 4)
    code, _out, err = run_cli(["map", "--x", "omega:1.0:2.0:12", "--y", "F:0.1:0.2:6",
                              *SHORT, "--out", str(tmp_path / "m.h5")], capsys)
    assert code == 0, err
    note = [line for line in err.splitlines() if line.startswith("note: ")]
    assert len(note) == 1 and note[0].startswith("note: the 12×6 map: about ")
    assert "(a 4×4 sample of its cells took " in note[0] and "Dask" not in note[0]
    assert err.index("note: ") < err.index("map [")  # before the work
    assert sampled == [(4, 4, 1.0, 2.0)]  # the sample spans the plane


def test_more_than_an_hour_is_said_with_what_spreads_it(monkeypatch):
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import plan_map
    from taichi_gear.params import Numerics

    plan = plan_map(Axis("omega", 1.0, 2.0, 10000), Axis("F", 0.02, 0.2, 10000),
                    numerics=Numerics(transient=100, record=64))
    monkeypatch.setattr(duration, "compute_tile", lambda plan, tile: None)
    clock = iter([0.0, 2.0])  # the 16×16 sample takes 2 s
    monkeypatch.setattr(duration.time, "monotonic", lambda: next(clock))
    note = duration.duration_note(plan, "the 10000×10000 map")
    # 2 s for 256 cells → 1e8 cells in 7.8e5 s = 9.0 days
    assert note.startswith("the 10000×10000 map: about 9.0 days here")
    assert "taichi-gear batch --scheduler" in note and "--resume" in note


def test_a_small_run_is_not_calibrated(monkeypatch):
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import plan_map
    from taichi_gear.params import Numerics

    def never(plan, tile):
        raise AssertionError("calibrated")

    monkeypatch.setattr(duration, "compute_tile", never)
    plan = plan_map(Axis("omega", 1.0, 2.0, 64), Axis("F", 0.02, 0.2, 64),
                    numerics=Numerics(transient=100, record=64))
    assert duration.duration_note(plan, "a map") is None


@pytest.mark.parametrize("seconds, text", [(42, "42 s"), (600, "10 min"), (7200, "2.0 h"),
                                           (3 * 86400, "3.0 days")])
def test_durations_read_in_the_unit_that_suits_them(seconds, text):
    assert duration._duration_text(seconds) == text


def test_a_large_basins_run_is_timed_on_its_first_values_grid(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(duration, "CALIBRATED_WORK", 1.0)
    monkeypatch.setattr(duration, "CALIBRATION_SIDE", 3)
    code, _out, err = run_cli(["basins", "--param", "F", "--start", "0.1", "--stop", "0.12",
                              "--num", "3", "--x0", "-1:1:6", "--v0", "-1:1:6", *SHORT,
                              "--out", str(tmp_path / "b.h5")], capsys)
    assert code == 0, err
    assert "note: the basins of 3 values: about " in err
    assert "(a 3×3 sample of its cells took " in err


def test_a_batchs_large_map_job_is_timed_before_the_work(monkeypatch, tmp_path):
    import io

    from taichi_gear.jobs.batch import run_jobs
    from taichi_gear.jobs.batch_spec import load_spec

    monkeypatch.setattr(duration, "CALIBRATED_WORK", 1.0)
    monkeypatch.setattr(duration, "CALIBRATION_SIDE", 3)
    spec = tmp_path / "b.toml"
    spec.write_text(f'[[job]]\nname = "plane"\nkind = "map"\nout = "{tmp_path / "m.h5"}"\n'
                    'x = "omega:1.0:2.0:6"\ny = "F:0.1:0.2:4"\ntransient = 200\nrecord = 64\n')
    stream = io.StringIO()
    run_jobs(load_spec(spec), stream=stream)
    text = stream.getvalue()
    assert "note: job 1 ('plane'): the 6×4 map: about " in text, text
    assert text.index("note: ") < text.index("[")  # before its progress
