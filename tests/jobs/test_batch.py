"""`taichi-gear batch`: spec validation, three kinds of job, kill -9 and resume, Dask."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from taichi_gear.files.map_file import code_table_in
from taichi_gear.jobs.batch import run_jobs
from taichi_gear.jobs.batch_spec import SpecError, load_spec
from taichi_gear_cli.main import main

SHORT = 'transient = 60\nrecord = 64\n'
QUIET = io.StringIO()  # progress lines of the in-process runs


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def datasets(path):
    """Every dataset of an HDF5 file, by name."""
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def assert_same_datasets(a, b):
    da, db = datasets(a), datasets(b)
    assert sorted(da) == sorted(db)
    for name in da:
        x, y = da[name], db[name]
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)  # NaN == NaN here
        else:
            assert np.array_equal(x, y), name


MAP_JOB = '''
[[job]]
name = "map"
kind = "map"
out = "{out}"
x = "omega:0.5:2.0:16"
y = "F:0.05:0.2:{rows}"
eps = 0.25
tile_points = 32
''' + SHORT


def write(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize("edit, message", [
    (("transient = 60", "trasient = 60"), "job 1 ('map'): key 'trasient': unknown for a map job"),
    (('y = "F:0.05:0.2:6"', 'y = "F:0.05:0.2:-4"'), "key 'y': y F axis needs at least 1 point"),
    (("eps = 0.25", 'eps = "a lot"'), "key 'eps': eps must be a number, got 'a lot'"),
    (("kind = \"map\"", "kind = \"mapp\""), "key 'kind': must be one of map, sweep, trajectory"),
])
def test_bad_spec_is_refused_naming_file_job_and_key(tmp_path, capsys, edit, message):
    spec = write(tmp_path, MAP_JOB.format(out=tmp_path / "m.h5", rows=6).replace(*edit))
    code, _, err = run_cli(["batch", str(spec)], capsys)
    assert code == 2 and err.count("\n") == 1
    assert str(spec) in err and message in err
    assert not (tmp_path / "m.h5").exists()


def test_unwritable_output_and_two_jobs_on_one_file_are_refused(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    spec = write(tmp_path, MAP_JOB.format(out=blocker / "m.h5", rows=6))
    code, _, err = run_cli(["batch", str(spec)], capsys)
    assert code == 2 and "key 'out'" in err and "is not a folder" in err
    twice = MAP_JOB.format(out=tmp_path / "m.h5", rows=6) * 2
    code, _, err = run_cli(["batch", str(write(tmp_path, twice))], capsys)
    assert code == 2 and "key 'out'" in err and "is written by job 1 ('map') too" in err
    assert not (tmp_path / "m.h5").exists()


@pytest.mark.parametrize("edit, message", [
    (("tile_points = 32", "tile_points = 32\nics = 4\nics_random = true\nseed = -1"),
     "key 'seed': seed must be an integer in [0, 2**63)"),
    (("tile_points = 32", 'tile_points = 32\nplot = "m.xyz"'), "key 'plot': unknown figure format"),
    (("record = 64", "record = 64\nsteps_per_period = 18446744073709551616"),
     "key 'steps_per_period': steps_per_period must be <= 1048576"),
])
def test_values_that_would_crash_later_are_refused_up_front(tmp_path, capsys, edit, message):
    spec = write(tmp_path, MAP_JOB.format(out=tmp_path / "m.h5", rows=6).replace(*edit))
    code, _, err = run_cli(["batch", str(spec)], capsys)
    assert code == 2 and err.count("\n") == 1 and message in err, err


#: The sweep of the period-doubling near ω = 0.8013 that test_bifurcations locates against
#: the reference's multiplier −1: a sweep with a bifurcation to locate.
SWEEP_JOB = '''
[[job]]
name = "sweep"
kind = "sweep"
out = "{out}"
param = "omega"
start = 0.78
stop = 0.808
num = 8
F = 0.15
{extra}
''' + SHORT


def test_a_sweep_job_takes_the_bifurcation_options_of_the_sweep_command(tmp_path, capsys):
    from taichi_gear.jobs.sweep import SweepResult

    bad = write(tmp_path, SWEEP_JOB.format(out=tmp_path / "s.h5", extra="bifurcation_tol = 0.0"))
    code, _, err = run_cli(["batch", str(bad)], capsys)
    assert code == 2 and "key 'bifurcation_tol': bifurcation_tol must be > 0, got 0.0" in err
    spec = write(tmp_path, SWEEP_JOB.format(out=tmp_path / "s.h5",
                                            extra="bifurcation_tol = 1e-7"))
    assert run_cli(["batch", str(spec)], capsys)[0] == 0
    located = SweepResult.load(tmp_path / "s.h5").bifurcations
    assert located and all(b.width <= 1e-7 for b in located)
    off = write(tmp_path, SWEEP_JOB.format(out=tmp_path / "n.h5", extra="bifurcations = false"))
    assert run_cli(["batch", str(off)], capsys)[0] == 0
    again = SweepResult.load(tmp_path / "n.h5")
    assert again.bifurcations == [] and again.branches is None


def test_an_output_the_filesystem_refuses_is_caught_by_a_probe(tmp_path, capsys):
    spec = write(tmp_path, MAP_JOB.format(out="/proc/m.h5", rows=6))  # root may "write" /proc
    code, _, err = run_cli(["batch", str(spec)], capsys)
    assert code == 2 and "key 'out': cannot write '/proc/m.h5'" in err


def test_bad_job_stops_everything_and_overwrites_nothing(tmp_path, capsys):
    """A valid job next to a broken one: nothing is computed, an existing output stays."""
    existing = tmp_path / "m.h5"
    existing.write_bytes(b"keep me")
    good = MAP_JOB.format(out=tmp_path / "other.h5", rows=6)
    bad = MAP_JOB.format(out=tmp_path / "third.h5", rows=6).replace("tile_points = 32",
                                                                    "tile_points = 0")
    code, _, err = run_cli(["batch", str(write(tmp_path, good + bad))], capsys)
    assert code == 2 and "tile_points must be >= 1" in err
    assert not (tmp_path / "other.h5").exists()
    spec = write(tmp_path, MAP_JOB.format(out=existing, rows=6), "again.toml")
    code, _, err = run_cli(["batch", str(spec)], capsys)
    assert code == 2 and "exists; run with --resume" in err
    assert existing.read_bytes() == b"keep me"


# ---------------------------------------------------------------- running


def test_example_spec_with_three_kinds_of_job_runs_end_to_end(tmp_path, capsys, monkeypatch):
    example = Path(__file__).parents[2] / "examples" / "batch.toml"
    text = example.read_text().replace('omega:0.4:2.4:64', 'omega:0.4:2.4:12').replace(
        'F:0.04:0.2:32', 'F:0.04:0.2:6').replace("num = 200", "num = 12").replace(
        'direction = "down"', 'direction = "down"\nmax_hits = 8')  # H kept by the sweep
    spec = write(tmp_path, text)
    monkeypatch.chdir(tmp_path)  # outputs are relative to the working folder
    code, out, err = run_cli(["batch", str(spec)], capsys)
    assert code == 0, err
    assert out.count("wrote") == 3 and "all jobs" in err
    files = {"map_omega_F.h5": "map", "sweep_F.h5": "sweep", "trajectory_paper.h5": "trajectory"}
    for name, kind in files.items():
        path = tmp_path / "outputs" / "batch" / name
        assert path.with_suffix(".png").stat().st_size > 10_000
        with h5py.File(path, "r") as f:
            a = f.attrs
            assert a["kind"] == kind and a["complete"] == 1
            for key in ("taichi_gear_version", "git_revision", "taichi_version", "arch",
                        "started", "finished", "transient", "record", "steps_per_period"
                        if kind == "trajectory" else "numerics_steps_per_period"):
                assert key in a, (name, key)
            assert json.loads(a["batch_spec"])["kind"] == kind
            if kind == "sweep":
                assert a["max_hits"] == 8 and f["hit"].shape == (8,)
                assert f["sections/p/v"].shape == (12, 8)
    assert (tmp_path / "outputs" / "batch" / "map_omega_F.h5").stat().st_mode & 0o044  # readable
    # run again: everything is complete and is skipped with --resume; a figure that an
    # interrupted run did not get to draw is drawn then
    lost = tmp_path / "outputs" / "batch" / "sweep_F.png"
    lost.unlink()
    code, out, _ = run_cli(["batch", str(spec), "--resume"], capsys)
    assert code == 0 and out.count("complete, skipped") == 3 and lost.stat().st_size > 10_000


def test_a_batch_killed_with_sigkill_resumes_to_the_same_file(tmp_path, monkeypatch):
    """Start a map batch in a subprocess, SIGKILL it mid-way, check the file opens, resume,
    and compare with a run that was never interrupted."""
    rows = 48  # 24 tiles of 2 rows
    killed_dir, clean_dir = tmp_path / "killed", tmp_path / "clean"
    for d in (killed_dir, clean_dir):
        d.mkdir()
        write(d, MAP_JOB.format(out="map.h5", rows=rows))
    entry = "import sys; from taichi_gear_cli.main import main; sys.exit(main())"
    cmd = [sys.executable, "-c", entry, "batch", "spec.toml"]
    proc = subprocess.Popen(cmd, cwd=killed_dir, stderr=subprocess.PIPE, text=True)
    lines = []
    while len(lines) < 3:  # a line per tenth of the map: kill after about 20-30%
        line = proc.stderr.readline()
        assert line, "the batch ended before it could be killed"
        if "all jobs" in line:
            lines.append(line)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    out = killed_dir / "map.h5"
    with h5py.File(out, "r") as f:  # never a file h5py cannot open
        done = f["tile_done"][()]
        assert f.attrs["complete"] == 0
    assert 0 < done.sum() < done.size
    # an unfinished batch map is drawn like an interrupted map: what is done, marked so
    assert main(["plot", str(out)]) == 0 and (killed_dir / "map.png").exists()
    resumed = subprocess.run(cmd + ["--resume"], cwd=killed_dir, capture_output=True,
                             text=True, check=False)
    assert resumed.returncode == 0, resumed.stderr
    # the resumed run computes the missing tiles only: its work in point-periods (16 × 2
    # points a tile, 60 + 64 periods) is theirs, and it counts up to it
    missing = int(done.size - done.sum())
    last = [line for line in resumed.stderr.splitlines() if line.startswith("all jobs")][-1]
    assert f"{missing * 32 * 124:,}/{missing * 32 * 124:,} point-periods" in last, last
    monkeypatch.chdir(clean_dir)  # the uninterrupted run: in this process
    assert main(["batch", "spec.toml"]) == 0
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] == 1
    assert_same_datasets(out, clean_dir / "map.h5")


def test_dask_local_cluster_map_equals_the_single_process_run(tmp_path):
    pytest.importorskip("dask.distributed")
    from taichi_gear.jobs.executors import DaskExecutor

    local = write(tmp_path, MAP_JOB.format(out=tmp_path / "local.h5", rows=8), "local.toml")
    dask = write(tmp_path, MAP_JOB.format(out=tmp_path / "dask.h5", rows=8), "dask.toml")
    run_jobs(load_spec(local), stream=QUIET)
    executor = DaskExecutor(workers=2)
    try:
        workers = executor.client.scheduler_info()["workers"]
        assert len(workers) == 2
        run_jobs(load_spec(dask), executor=executor, stream=QUIET)
        pids = set(executor.client.run(os.getpid).values())
        assert os.getpid() not in pids and len(pids) == 2
    finally:
        executor.close()
    assert_same_datasets(tmp_path / "local.h5", tmp_path / "dask.h5")


def test_a_batch_map_interrupted_in_a_tiles_stages_resumes_from_its_last_stage(
        tmp_path, monkeypatch):
    """Ctrl-C during the second tile's third stage (in this process): the finished stages
    of that tile are kept in the map's file, as ``map`` keeps them, --resume goes on from
    them, and the final file is an uninterrupted run's, with the launches of both runs
    together integrating the point-periods of one uninterrupted run."""
    from taichi_gear.analysis import runner, stages

    staged = MAP_JOB.replace("transient = 60", "transient = 200")
    cut, whole = tmp_path / "cut.h5", tmp_path / "whole.h5"
    launched, work = [], []

    def counted(points, params, numerics, max_hits=0, **options):
        launched.append(1)
        if len(launched) == 7:  # tile 0 ran its 3 stages and the rest; tile 1 its 2 first
            raise KeyboardInterrupt
        work.append(points.shape[0] * (numerics.transient + numerics.record))
        return runner.run_classified(points, params, numerics, max_hits=max_hits, **options)

    monkeypatch.setattr(stages, "run_classified", counted)
    spec = load_spec(write(tmp_path, staged.format(out=cut, rows=4), "cut.toml"))
    with pytest.raises(KeyboardInterrupt):
        run_jobs(spec, stream=QUIET)
    with h5py.File(cut, "r") as f:
        assert f["tile_done"][()].tolist() == [1, 0]
        assert f["stage_progress"].attrs["tile"] == 1
    assert sorted(p.name for p in tmp_path.glob("*cut*")) == ["cut.h5", "cut.toml"]
    run_jobs(spec, resume=True, stream=QUIET)
    with h5py.File(cut, "r") as f:
        assert "stage_progress" not in f
    both = sum(work)
    work.clear()
    run_jobs(load_spec(write(tmp_path, staged.format(out=whole, rows=4), "whole.toml")),
             stream=QUIET)
    assert both == sum(work)
    assert_same_datasets(cut, whole)


def test_resume_refuses_a_file_made_by_another_spec(tmp_path):
    out = tmp_path / "m.h5"
    run_jobs(load_spec(write(tmp_path, MAP_JOB.format(out=out, rows=4))),
             stream=QUIET)
    other = write(tmp_path, MAP_JOB.format(out=out, rows=6), "other.toml")
    with pytest.raises(SpecError, match="was not made by this job"):
        run_jobs(load_spec(other), resume=True)
    with h5py.File(out, "r") as f:
        assert f["F"].shape == (4,)


KILL_WRITER = r"""
import sys
import time
import numpy as np
from taichi_gear.axes import Axis
from taichi_gear.files.map_file import CodeTable, MapFile, code_table_in
from taichi_gear.jobs.maps import plan_map
from taichi_gear.files.schema import MAP_VALUE_FIELDS

plan = plan_map(Axis("omega", 0.5, 2.0, 512), Axis("F", 0.05, 0.2, 256), tile_points=512)
path = sys.argv[1]
if sys.argv[2] == "create":
    MapFile.create(path, plan.x, plan.y, {"kind": "map", "tile_rows": plan.rows},
                   plan.states, plan.tiles)
    sys.exit(0)
import h5py

with h5py.File(path, "r") as f:
    missing = [t for t, d in enumerate(f["tile_done"][()]) if not d]
    codes = CodeTable(code_table_in(f))
file = MapFile.reopen(path, codes)
print("writing", flush=True)
for tile in missing:  # as a resumed map does: the tiles not done, each with its index
    rows = plan.rows_of(tile)
    shape = (rows.stop - rows.start, plan.x.num)
    data = {f.name: np.full(shape + (2,) * ("multiplier" in f.dims), tile % 100, dtype=f.dtype)
            for f in MAP_VALUE_FIELDS}
    data["code_text"] = np.full(shape, f"code {tile}", dtype=object)  # a new code a tile
    data["ic_code_text"] = np.full(shape + (1,), f"code {tile}", dtype=object)
    file.write_tile(tile, codes.encode(data), 1.0)
"""


def test_a_kill_in_the_middle_of_a_tile_write_leaves_a_readable_file_whose_done_tiles_hold(
        tmp_path):
    """SIGKILL at random moments of a run that writes the missing tiles of a map file:
    the file always opens, every tile flagged done holds the data written for it and its
    code is in the code table (the datasets are allocated in full at creation, so a write
    changes raw data only), and a run to the end completes the file."""
    import random

    path = tmp_path / "w.h5"
    script = tmp_path / "writer.py"
    script.write_text(KILL_WRITER)
    subprocess.run([sys.executable, str(script), str(path), "create"], check=True)
    rng = random.Random(7)
    cut_short = 0
    for _ in range(6):
        proc = subprocess.Popen([sys.executable, str(script), str(path), "write"],
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "writing"
        time.sleep(rng.uniform(0.05, 0.3))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        with h5py.File(path, "r") as f:
            done = f["tile_done"][()]
            rows = int(f.attrs["tile_rows"])
            tle, code, table = f["tle"][()], f["code"][()], code_table_in(f)
        cut_short += not done.all()
        for tile in np.nonzero(done)[0]:
            block = slice(tile * rows, (tile + 1) * rows)
            assert np.all(tle[block] == tile % 100)
            assert np.all(code[block] == table.index(f"code {tile}"))
    assert cut_short >= 3  # most kills came in the middle of the writes
    subprocess.run([sys.executable, str(script), str(path), "write"], check=True,
                   capture_output=True)
    with h5py.File(path, "r") as f:
        assert f["tile_done"][()].all()
        tiles = np.arange(f["tile_done"].size) % 100
        assert np.all(f["tle"][()] == np.repeat(tiles, int(f.attrs["tile_rows"]))[:, None])
