"""`taichi-gear sweep`, `map` and `plot`: outputs, errors, Ctrl-C."""

import os
import signal
import subprocess
import sys

import h5py
import pytest

from taichi_gear_cli.main import main

SHORT = ["--transient", "100", "--record", "64"]


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_sweep_follows_each_point_from_the_last_ones_end_and_draws_its_figure(tmp_path,
                                                                              capsys):
    """The file holds the points in the order followed, and each point's code is the one a
    single trajectory gives from where the previous point ended (the first: from the
    default start). The PNG, read back, is the 8 × 10 inch figure at 150 dpi, and panels
    (b) and (c) show a line's colour where that line has crossings: Ds and Dd (p, r) in
    the first colour, −Ds and −Dd (q, s) in the second."""
    import numpy as np
    from figures import colour_pixels, png_pixels

    import taichi_gear as tg
    from taichi_gear.plotting import SECTION_COLOURS

    out, fig = tmp_path / "s.h5", tmp_path / "s.png"
    code, stdout, _ = run_cli(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.05",
                               "--num", "6", "--omega", "2.0", "--direction", "down",
                               "--out", str(out), "--plot", str(fig)] + SHORT, capsys)
    assert code == 0, stdout
    assert stdout.strip().startswith("F sweep of 6 points") and str(out) in stdout
    with h5py.File(out, "r") as f:
        assert f.attrs["kind"] == "sweep" and f.attrs["direction"] == "down"
        np.testing.assert_allclose(f["F"][()], np.linspace(0.2, 0.05, 6), rtol=1e-12)
        codes = [c.decode() if isinstance(c, bytes) else c for c in f["code"][()]]
        ends = np.stack([f["x_end"][()], f["v_end"][()]], axis=1)
        crossed = [bool((f[a][()] > 0).any() or (f[b][()] > 0).any())
                   for a, b in (("p", "r"), ("q", "s"))]
    starts = [(1.0, 0.0)] + [tuple(e) for e in ends[:-1]]
    for load, (x0, v0), got in zip(np.linspace(0.2, 0.05, 6), starts, codes):
        alone = tg.trajectory(2.0, float(load), 0.25, x0=float(x0), v0=float(v0),
                              transient=100, record=64)
        assert alone.code == got, (load, alone.code, got)
    pixels = png_pixels(fig)
    assert pixels.shape == (10 * 150, 8 * 150, 3)
    assert crossed[0]
    for colour, drawn in zip(SECTION_COLOURS, crossed):
        assert (colour_pixels(pixels, colour) > 100) == drawn, (colour, drawn)


def test_map_draws_every_code_in_its_colour_and_plot_redraws_it_from_the_file(tmp_path,
                                                                              capsys):
    """Each code of the map file appears in the PNG in the colour its legend gives it, and
    `plot` draws the same picture again from the file alone, pixel for pixel."""
    import numpy as np
    from figures import colour_pixels, png_pixels

    from taichi_gear.jobs.maps import MapResult
    from taichi_gear.plotting import map_categories

    out, fig = tmp_path / "m.h5", tmp_path / "m.png"
    code, stdout, _ = run_cli(["map", "--x", "omega:0.5:2:6", "--y", "eps:0.1:0.5:3",
                               "--F", "0.1", "--ics", "2", "--out", str(out), "--plot",
                               str(fig)] + SHORT, capsys)
    assert code == 0 and "omega × eps map of 6×3 points" in stdout
    result = MapResult.load(out)
    assert result.codes().shape == (3, 6) and (result.code_index >= 0).all()
    category, colours, labels = map_categories(result.code_table, result.code_index)
    pixels = png_pixels(fig)
    for used in np.unique(category):
        assert colour_pixels(pixels, colours[used]) > 500, labels[used]
    again = tmp_path / "again.png"
    assert run_cli(["plot", str(out), "--out", str(again)], capsys)[0] == 0
    np.testing.assert_array_equal(png_pixels(again), pixels)


def test_plot_command_redraws_a_trajectory_file_as_the_run_drew_it(tmp_path, capsys):
    import numpy as np
    from figures import png_pixels

    out, first = tmp_path / "t.h5", tmp_path / "first.png"
    assert run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25", "--out",
                    str(out), "--plot", str(first)] + SHORT, capsys)[0] == 0
    code, _, _ = run_cli(["plot", str(out)], capsys)
    assert code == 0
    np.testing.assert_array_equal(png_pixels(tmp_path / "t.png"), png_pixels(first))


@pytest.mark.parametrize("args, words", [
    (["map", "--x", "omega:2:0.2:0", "--y", "F:0.02:0.2:4"], "omega axis needs at least 1"),
    (["map", "--x", "speed:0:1:4", "--y", "F:0.02:0.2:4"], "got 'speed'"),
    (["map", "--x", "F:0.02:0.2:4", "--y", "F:0.02:0.2:4"], "same parameter appears on two axes"),
    (["map", "--x", "omega:0.2:2:4", "--y", "F:0.02:0.2:4", "--F", "0.1"],
     "F is an axis; it cannot also be fixed to 0.1"),
    (["map", "--x", "omega:0.2:2:4", "--y", "F:0.02:0.2:4", "--steps-per-period", "2"],
     "steps_per_period must be >= 8, got 2"),
    (["map", "--x", "omega:0.2:2:4", "--y", "F:0.02:0.2:4", "--ics", "0"],
     "ics must be a whole number >= 1, got 0"),
    (["map", "--x", "omega:0.2:2:4", "--y", "eps:0:1:4", "--Ds", "0.1"], "Ds must be >= Dd"),
    (["sweep", "--param", "omega", "--start", "0", "--stop", "2", "--num", "4"],
     "omega axis must stay > 0"),
    (["sweep", "--param", "F", "--start", "0", "--stop", "2", "--num", "4", "--F", "0.1"],
     "F is an axis"),
    (["sweep", "--param", "eps", "--start", "0", "--stop", "1", "--num", "-3"],
     "eps axis needs at least 1 point, got -3"),
    (["sweep", "--param", "eps", "--start", "0", "--stop", "1", "--num", "4", "--record", "8"],
     "record must be >= 2*n_max"),
    (["plot", "missing.h5"], "cannot read 'missing.h5'"),
])
def test_bad_sweep_or_map_input_gives_one_line_error_and_no_file(tmp_path, capsys, monkeypatch,
                                                                 args, words):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(args, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], err
    assert out == "" and "Traceback" not in err
    assert list(tmp_path.rglob("*.h5")) == [] and list(tmp_path.rglob("*.part")) == []


def start_map_and_wait_for_progress(cmd):
    """Start a map command; return (process, its first progress line, printed after 10%)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while True:
        line = proc.stderr.readline()
        assert line, "the map ended before printing progress"
        if line.startswith("map ["):
            return proc, line


def map_command(out):
    return [sys.executable, "-m", "taichi_gear_cli.main", "map", "--x", "omega:0.5:2:64",
            "--y", "F:0.02:0.2:40", "--tile-points", "64", "--out", str(out)] + SHORT


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_stops_a_map_cleanly_and_keeps_the_finished_tiles(tmp_path):
    out = tmp_path / "big.h5"
    # a shell without job control starts background jobs with SIGINT ignored, and the
    # child would inherit that: restore Python's Ctrl-C handler, as a terminal gives it
    launcher = ("import runpy, signal, sys; signal.signal(signal.SIGINT, "
                "signal.default_int_handler); sys.argv = sys.argv[1:]; "
                "runpy.run_module('taichi_gear_cli.main', run_name='__main__')")
    cmd = [sys.executable, "-c", launcher, "taichi-gear"] + map_command(out)[3:]
    proc, first = start_map_and_wait_for_progress(cmd)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = first + err
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] == 0
        done = f["tile_done"][()]
        assert 0 < done.sum() < done.size
        rows = f.attrs["tile_rows"]
        finished = f["code"][: rows * int(done.sum())]
        assert (finished >= 0).all()
    assert not any(tmp_path.glob("*.part")) and os.path.exists(out)


def test_bench_prints_the_engine_throughput_of_both_integrators(capsys):
    code, out, _ = run_cli(["bench", "--size", "2"], capsys)
    assert code == 0
    rows = [line.split() for line in out.splitlines() if line.startswith("  ")]
    assert [(r[0], r[2]) for r in rows] == [("rk4", "on"), ("rk4", "off"), ("exact", "on"),
                                            ("exact", "off")]
    assert all("points/s" in " ".join(r) for r in rows)
    assert "closed-form evaluations a period" in out and "benchmarks.bench" in out


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigterm_stops_a_map_like_ctrl_c(tmp_path):
    out = tmp_path / "big.h5"
    proc, _ = start_map_and_wait_for_progress(map_command(out))
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] == 0 and 0 < f["tile_done"][()].sum()
    assert not any(tmp_path.glob("*.part"))
