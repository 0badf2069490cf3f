"""What an output may replace, and what it says when it may not: an existing file that
taichi_gear did not write is never overwritten."""

import re

import h5py
import numpy as np
import pytest

from cli.main import main

COMMANDS = {
    "trajectory": ["trajectory", "--omega", "2", "--F", "0.1", "--eps", "0.25",
                   "--transient", "20", "--record", "64"],
    "sweep": ["sweep", "--param", "omega", "--start", "1.9", "--stop", "2.0", "--num", "2",
              "--F", "0.1", "--transient", "20", "--record", "64", "--no-follow"],
    "map": ["map", "--x", "omega:1.9:2.0:2", "--y", "F:0.1:0.12:2", "--transient", "20",
            "--record", "64"],
}


def _foreign_hdf5(path):
    with h5py.File(path, "w") as f:
        f["data"] = np.arange(3)
        f.attrs["kind"] = "somebody else's"


def _png_renamed(path):
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))


@pytest.mark.parametrize("make", [_foreign_hdf5, _png_renamed], ids=["hdf5", "png"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_existing_file_that_is_not_taichi_gears_is_not_overwritten(
        command, make, tmp_path, capsys):
    out = tmp_path / "x.h5"
    make(out)
    before = out.read_bytes()
    assert main([*COMMANDS[command], "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "exists and is not a taichi_gear file: not overwritten" in err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.h5"]


def test_a_taichi_gear_file_is_replaced_by_the_next_run_of_its_kind(tmp_path, capsys):
    out = tmp_path / "x.h5"
    assert main([*COMMANDS["map"], "--out", str(out)]) == 0
    assert main([*COMMANDS["map"][:2], "omega:1.5:1.6:3", *COMMANDS["map"][3:], "--out",
                 str(out)]) == 0
    with h5py.File(out, "r") as f:
        assert f.attrs["kind"] == "map" and f["omega"].size == 3


def _file_of_kind(path, kind):
    with h5py.File(path, "w") as f:
        f["data"] = np.arange(3)
        f.attrs["kind"] = kind


#: Each writing command, cheap arguments, and the kind of file it writes.
WRITERS = {
    "trajectory": (COMMANDS["trajectory"], "trajectory"),
    "orbit": (["orbit", "--omega", "2", "--F", "0.1", "--eps", "0.25", "--n", "1"], "orbit"),
    "sweep": (COMMANDS["sweep"], "sweep"),
    "map": (COMMANDS["map"], "map"),
    "basins": (["basins", "--param", "omega", "--start", "1.9", "--stop", "2.0", "--num", "2",
                "--x0", "-1:1:3", "--v0", "-1:1:3", "--transient", "20", "--record",
                "64"], "basins"),
    "tables": (["tables"], "tables"),
}


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_a_file_of_another_kind_is_kept_unless_overwrite_is_given(command, tmp_path, capsys):
    args, kind = WRITERS[command]
    other = "orbit" if kind == "sweep" else "sweep"
    out = tmp_path / "x.h5"
    _file_of_kind(out, other)
    before = out.read_bytes()
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert f"is {'an' if other == 'orbit' else 'a'} {other} file; this run writes " in err
    assert "give --overwrite to replace it" in err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.h5"]


def test_overwrite_replaces_a_file_of_another_kind(tmp_path, capsys):
    out = tmp_path / "x.h5"
    _file_of_kind(out, "sweep")
    assert main(["tables", "--out", str(out), "--overwrite"]) == 0
    with h5py.File(out, "r") as f:
        assert f.attrs["kind"] == "tables"


# ---------------------------------------------------------------- files that cannot be read


def _truncated_map(path, tmp_path):
    main(["map", "--x", "omega:1.9:2.0:2", "--y", "F:0.1:0.12:2", "--transient", "20",
          "--record", "64", "--out", str(tmp_path / "whole.h5")])
    path.write_bytes((tmp_path / "whole.h5").read_bytes()[:3000])


@pytest.mark.parametrize("make, words", [
    (lambda p, t: p.mkdir(), "it is a directory, not a file"),
    (lambda p, t: None, "no such file"),
    (lambda p, t: p.write_text("notes"), "not an HDF5 file"),
    (_truncated_map, "the file is truncated (3,000 of "),
], ids=["directory", "missing", "text", "truncated"])
@pytest.mark.parametrize("command", ["plot", "bifurcations", "explore", "curves"])
def test_a_file_that_cannot_be_read_is_named_in_plain_words(command, make, words, tmp_path,
                                                            capsys):
    path = tmp_path / "x.h5"
    make(path, tmp_path)
    capsys.readouterr()
    assert main([command, str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err
    for hdf5_words in ("synchronously", "sblock", "buf =", "errno", "time ="):
        assert hdf5_words not in err


def test_the_explorer_calls_a_tables_file_a_tables_file(tmp_path, capsys):
    out = tmp_path / "t.h5"
    assert main(["tables", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["explore", str(out)]) == 2
    assert "is a tables file; the explorer opens a map or a sweep file" in capsys.readouterr().err


# ---------------------------------------------------------------- xarray: named dimensions


def test_every_group_of_a_sweep_file_opens_in_xarray_without_phony_dimensions(tmp_path):
    import warnings

    xr = pytest.importorskip("xarray")
    out = tmp_path / "s.h5"
    assert main(["sweep", "--param", "omega", "--start", "1.0", "--stop", "2.0", "--num",
                 "12", "--F", "0.13", "--transient", "60", "--record", "64", "--out",
                 str(out)]) == 0
    groups = []
    with h5py.File(out, "r") as f:
        f.visititems(lambda name, obj: groups.append(name)
                     if isinstance(obj, h5py.Group) else None)
    assert "bifurcations" in groups
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # h5netcdf warns where it makes phony dimensions
        for group in [None, *groups]:
            data = xr.open_dataset(out, group=group, engine="h5netcdf", phony_dims="sort")
            assert not [d for d in data.sizes if str(d).startswith("phony")], group
    bifurcations = xr.open_dataset(out, group="bifurcations", engine="h5netcdf")
    assert bifurcations["param"].dims == ("bifurcation",)


def test_a_map_file_being_written_opens_in_xarray_with_the_axes_as_coordinates(tmp_path):
    """The map file as it is while its tiles come (files.map_file.MapFile, here of a batch
    job of 3 initial conditions): every variable on named dimensions, its code table the
    fixed-length one of a map being written."""
    xr = pytest.importorskip("xarray")
    from taichi_gear.files.map_file import MapFile
    from taichi_gear.jobs.batch import map_plan
    from taichi_gear.jobs.batch_spec import load_spec

    spec = tmp_path / "spec.toml"
    spec.write_text(f'[[job]]\nkind = "map"\nout = "{tmp_path / "m.h5"}"\n'
                    'x = "omega:0.5:2.0:6"\ny = "F:0.05:0.2:4"\nics = 3\n')
    plan, _ = map_plan(load_spec(spec)[0], None)
    path = tmp_path / "working.h5"
    MapFile.create(path, plan.x, plan.y, {"kind": "map", "tile_rows": plan.rows},
                   plan.states, plan.tiles)
    data = xr.open_dataset(path, engine="h5netcdf", phony_dims="sort")
    assert not [d for d in data.sizes if str(d).startswith("phony")]
    assert data["code"].dims == ("F", "omega")
    assert data["ic_code"].dims == ("F", "omega", "ic")
    assert data["tile_done"].dims == ("tile",) and data["code_table"].dims == ("code_index",)
    assert data.sizes["code_index"] == 6 * 4 * 4  # a code a cell, one an initial condition
    np.testing.assert_array_equal(data["omega"].values, plan.x.values)
    np.testing.assert_array_equal(data["F"].values, plan.y.values)


# ---------------------------------------------------------------- temporary files, progress


def test_a_run_clears_the_temporary_files_of_a_killed_run_but_not_a_live_ones(tmp_path):
    import os
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    killed = tmp_path / f".x.h5.{dead}.k3j2.part"
    live = tmp_path / f".x.h5.{os.getpid()}.a8b1.part"  # a run still writing x.h5
    other = tmp_path / f".y.h5.{dead}.q0w9.part"  # another output's
    for path in (killed, live, other):
        path.write_bytes(b"partial")
    assert main([*COMMANDS["map"], "--out", str(tmp_path / "x.h5")]) == 0
    assert not killed.exists() and live.exists() and other.exists()


def test_progress_off_a_terminal_prints_a_line_every_30_seconds_and_small_rates(monkeypatch):
    import io

    from taichi_gear import progress

    now = [1000.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    stream = io.StringIO()
    update = progress.ProgressDisplay(stream).task("map")
    for done in range(1, 5):  # 1% of the work a minute: no tenth reached
        now[0] += 60.0
        update(done, 100)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 4 and lines[0].startswith("map [") and "1/100 points" in lines[0]
    assert "0.017 points/s" in lines[0] and "1:00 elapsed" in lines[0]
    assert progress.rate_text(0.43, "points") == "0.43 points/s"
    assert progress.rate_text(12.34, "points") == "12.3 points/s"
    assert progress.rate_text(1234.5, "points") == "1,234 points/s"


def test_the_terminal_bar_reads_elapsed_then_left(monkeypatch):
    import io

    from taichi_gear import progress

    stream = io.StringIO()
    stream.isatty = lambda: True
    display = progress.ProgressDisplay(stream)
    update = display.task("map")
    update(3, 10)
    display.close()
    text = " ".join(re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", stream.getvalue()).split())
    assert re.search(r"3/10 .*points/s \d+:\d\d:\d\d elapsed, (\d+:\d\d:\d\d|-:--:--) left", text), text


@pytest.mark.parametrize("raised", [
    OSError(28, "No space left on device"),
    OSError("Can't synchronously write data (file write failed: time = Fri Dec 25, "
            "filename = '.x.h5.1.part', file descriptor = 9, errno = 28, error message = "
            "'No space left on device', buf = 0x5581, total write size = 8192)"),
], ids=["python", "hdf5"])
def test_a_full_disk_is_one_line_naming_the_output_and_leaves_no_file(raised, tmp_path,
                                                                     capsys, monkeypatch):
    from taichi_gear.jobs import trajectories

    def full(self, path):
        raise raised

    monkeypatch.setattr(trajectories.TrajectoryResult, "save", full)
    out = tmp_path / "x.h5"
    assert main([*COMMANDS["trajectory"][:-3], "200", "--record", "64", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0] == (f"error: cannot write {str(out)!r}: no space left on "
                                        "device; nothing was written to it"), err
    assert list(tmp_path.iterdir()) == []
