"""What a new user hit: each defect of the new-user review, pinned by the behaviour that
fixes it (bad input → one `error:` line, exit 2, no file; nothing computed first)."""

import math
import re
import time

import pytest

from taichi_gear_cli.main import main

SHORT = ["--transient", "100", "--record", "64"]


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_error(code, out, err, *words):
    lines = err.strip().splitlines()
    assert code == 2, (code, out, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "Traceback" not in err


# ---------------------------------------------------------------- 1. memory and disk


def test_a_map_larger_than_memory_is_refused_at_once_with_its_estimate(tmp_path, capsys):
    out = tmp_path / "huge.h5"
    started = time.monotonic()
    code, stdout, err = run_cli(["map", "--x", "omega:0.2:2:100000", "--y", "F:0.02:0.2:100000",
                                 "--out", str(out)], capsys)
    one_error(code, stdout, err, "10", "GiB of memory", "--max-memory")
    # 1e10 cells × 101 bytes of the map file's datasets (FILES.md): code, n, p, q, r, s
    # (int16: 12), kind, status, n_attractors, visits, settled (int8: 5), periods_run
    # (int32: 4), tle, zero_one, x_end, v_end (float64: 32), the strobe box (4 float32: 16),
    # floquet/re, floquet/im (2 × 2 float64: 32), in GiB
    estimate = float(re.search(r"about ([\d.]+) GiB", err).group(1))
    assert abs(estimate - 1e10 * 101 / 2**30) <= 0.01 * estimate
    assert time.monotonic() - started < 5 and not out.exists()


def test_max_memory_sets_the_limit_that_a_small_map_is_checked_against(tmp_path, capsys):
    code, stdout, err = run_cli(["map", "--x", "omega:0.5:2:4", "--y", "F:0.05:0.2:3",
                                 "--out", str(tmp_path / "m.h5"), "--max-memory", "1e-6"]
                                + SHORT, capsys)
    one_error(code, stdout, err, "the --max-memory limit")
    code, _, _ = run_cli(["map", "--x", "omega:0.5:2:4", "--y", "F:0.05:0.2:3",
                          "--out", str(tmp_path / "m.h5"), "--max-memory", "1"] + SHORT, capsys)
    assert code == 0 and (tmp_path / "m.h5").exists()


def test_the_map_estimate_counts_every_dataset_of_the_map_file():
    import numpy as np

    from taichi_gear.files.schema import map_fields
    from taichi_gear.params import Numerics
    from taichi_gear.planning import TILE_MEMORY_BYTES, map_needs

    # independent count: kind 1, code 2, n p q r s 5×2, tle 8, zero_one 8, status 1,
    # n_attractors 1, x_end and v_end 2×8, the strobe box 4×4, visits 1, periods_run 4,
    # settled 1, and the two Floquet multipliers' real and imaginary parts 2×2×8
    memory, disk = map_needs(1000, 1, Numerics())
    assert disk == 1000 * (47 + 16 + 1 + 4 + 1 + 32)
    assert disk < memory <= disk + TILE_MEMORY_BYTES  # the result in memory, and one tile
    # with K initial conditions, ic_code (int16) per initial condition on top
    _, disk4 = map_needs(1000, 4, Numerics())
    assert disk4 == 1000 * (101 + 2 * 4)
    assert sum(np.dtype(f.dtype).itemsize for f in map_fields(1)) == 47 + 2 * 8 + 4 * 4 + 1 + 5


def test_a_batch_spec_with_a_map_larger_than_memory_is_refused(tmp_path, capsys):
    spec = tmp_path / "big.toml"
    spec.write_text('[[job]]\nname = "huge"\nkind = "map"\nout = "huge.h5"\n'
                    'x = "omega:0.2:2:100000"\ny = "F:0.02:0.2:100000"\n')
    code, stdout, err = run_cli(["batch", str(spec)], capsys)
    one_error(code, stdout, err, "job 1", "GiB of memory")
    assert not (tmp_path / "huge.h5").exists()


# ---------------------------------------------------------------- 3. tiny ω


@pytest.mark.parametrize("args", [
    ["trajectory", "--omega", "1e-6", "--F", "0.1", "--eps", "0.25"],
    ["map", "--x", "omega:1e-4:1:4", "--y", "F:0.05:0.2:3"],
])
def test_a_mesh_too_slow_for_the_step_ladder_is_refused_with_the_work(args, tmp_path, capsys,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    started = time.monotonic()
    code, stdout, err = run_cli(args, capsys)
    one_error(code, stdout, err, "RK4 steps per mesh period", "steps per point")
    assert time.monotonic() - started < 5
    assert not list(tmp_path.rglob("*.h5"))


# ---------------------------------------------------------------- 4. output suffixes


@pytest.mark.parametrize("extra, words", [
    (["--plot", "sw.h5"], "unknown figure format '.h5'"),
    (["--out", "sw.png"], "the results file must be HDF5"),
])
def test_a_figure_or_results_file_of_the_wrong_kind_is_refused_before_work(
        extra, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    started = time.monotonic()
    code, stdout, err = run_cli(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.02",
                                 "--num", "40"] + extra, capsys)
    one_error(code, stdout, err, words)
    assert time.monotonic() - started < 5
    assert not list(tmp_path.rglob("sw.*"))


# ---------------------------------------------------------------- 2. stable map colours


def _legend_colours(fig):
    from matplotlib.colors import to_hex

    legend = fig.axes[0].get_legend()
    return {t.get_text().split(" (")[0]: to_hex(p.get_facecolor())
            for t, p in zip(legend.get_texts(), legend.get_patches())}


def test_a_code_has_the_same_colour_in_every_map_whatever_its_rank():
    import matplotlib

    matplotlib.use("Agg")
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import InitialConditions, empty_result, plan_map
    from taichi_gear.plotting import plot_map

    colours = []
    for common in (0, 1):  # first 1-1-1-1-1 is the most frequent code, then 3-1-1-1-1
        plan = plan_map(Axis("omega", 0.5, 2.0, 4), Axis("F", 0.05, 0.2, 3), tile_points=12)
        result = empty_result(plan, InitialConditions())
        result.code_table = ["1-1-1-1-1", "3-1-1-1-1", "chaos"]
        result.code_index[:] = common
        result.code_index[0, :2] = 1 - common
        result.code_index[2, 3] = 2
        result.tile_done[:] = 1
        colours.append(_legend_colours(plot_map(result)))
    assert colours[0] == colours[1]
    assert colours[0]["1-1-1-1-1"] != colours[0]["3-1-1-1-1"]
    assert colours[0]["chaos"] == "#000000"


def test_the_colours_of_codes_stay_those_of_the_published_figures():
    """A code keeps its colour from one version to the next, as the figures in docs/ show
    them: a change of the colour scheme must be made on purpose, here."""
    from taichi_gear.plotting import code_colour

    assert code_colour("1-1-1-1-1") == "#1f77b4"  # the common codes: matplotlib's tab10
    assert code_colour("2-1-1-1-1") == "#d62728"
    assert code_colour("3-1-1-1-1") == "#2ca02c"
    # rare codes, coloured from their CRC-32: the 6-2-2-2-2 of the README's map
    assert code_colour("6-2-2-2-2") == "#6ae60b"
    assert code_colour("7-3-2-2-1") == "#46e60b"


def test_the_codes_of_one_map_never_look_alike_and_no_rare_code_looks_common():
    """CIE76 ΔE ≥ 30 (another colour, not a shade) between a rare code and every common or
    fixed colour, and at least 25 between the periodic codes of a legend (the farthest of
    256 candidates, where a crowded map leaves none at 30): no more near-identical greens
    (3-1-1-1-1, 1-2-0-1-0, 4-4-0-4-0, 6-2-2-2-2), and 2-2-2-2-2 is not pink."""
    import numpy as np

    from taichi_gear.plotting import (
        COMMON_CODES,
        KIND_COLOURS,
        RESERVED_DISTANCE,
        code_colour,
        lab,
        map_categories,
    )

    codes = ["3-1-1-1-1", "1-2-0-1-0", "4-4-0-4-0", "6-2-2-2-2", "2-2-0-1-0", "4-2-2-2-2",
             "5-3-1-2-1", "8-4-4-4-4", "2-1-0-2-0", "1-3-0-1-0", "1-3-0-2-0", "7-3-2-2-1",
             "2-2-2-2-2", "3-2-1-2-1"]
    index = np.repeat(np.arange(len(codes)), np.arange(len(codes), 0, -1))[None, :]
    _, colours, labels = map_categories(codes, index)
    shown = np.array([lab(c) for c in colours[:len(codes)]])
    gaps = np.linalg.norm(shown[:, None] - shown[None], axis=2) + 1e9 * np.eye(len(codes))
    assert gaps.min() >= 25.0, labels
    assert np.linalg.norm(lab(code_colour("2-2-2-2-2")) - lab(KIND_COLOURS["diverged"])) > 30
    fixed = [lab(c) for c in (*[code_colour(c) for c in COMMON_CODES], *KIND_COLOURS.values())]
    for code in (f"{n}-{p}-1-{r}-0" for n in range(3, 9) for p in range(4) for r in range(4)):
        if code not in COMMON_CODES:
            nearest = min(np.linalg.norm(lab(code_colour(code)) - f) for f in fixed)
            assert nearest >= RESERVED_DISTANCE, code


def test_no_periodic_code_gets_the_colour_of_a_fixed_category():
    from matplotlib.colors import to_rgb

    from taichi_gear.plotting import (
        KIND_COLOURS,
        NOT_COMPUTED_COLOUR,
        OTHER_CODES_COLOUR,
        code_colour,
    )

    fixed = [to_rgb(c) for c in (*KIND_COLOURS.values(), OTHER_CODES_COLOUR, NOT_COMPUTED_COLOUR)]
    codes = [f"{n}-{p}-{q}-{r}-{s}" for n in range(1, 9) for p in range(4) for q in range(4)
             for r in range(4) for s in range(4)]
    for code in codes:
        rgb = to_rgb(code_colour(code))
        nearest = min(sum((a - b) ** 2 for a, b in zip(rgb, f)) ** 0.5 for f in fixed)
        assert nearest > 0.15, (code, code_colour(code))


# ---------------------------------------------------------------- 5. sweep direction


def test_a_sweep_from_high_to_low_follows_down_without_being_told(tmp_path, capsys):
    out = tmp_path / "s.h5"
    code, stdout, _ = run_cli(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.05",
                               "--num", "4", "--out", str(out)] + SHORT, capsys)
    assert code == 0 and "followed down" in stdout


def test_a_direction_against_start_and_stop_is_an_error(tmp_path, capsys):
    code, stdout, err = run_cli(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.05",
                                 "--num", "4", "--direction", "up",
                                 "--out", str(tmp_path / "s.h5")] + SHORT, capsys)
    one_error(code, stdout, err, "direction 'up' contradicts start 0.2 > stop 0.05")
    assert not (tmp_path / "s.h5").exists()


# ---------------------------------------------------------------- 7. sweep progress


@pytest.mark.parametrize("num, follow", [(10, True), (23, True), (10, False)])
def test_sweep_progress_counts_the_points_asked_for_and_never_goes_back(num, follow):
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.sweep import sweep
    from taichi_gear.params import Numerics

    calls = []
    sweep(Axis("F", 0.2, 0.02, num), fixed={"omega": 1.5}, follow=follow, chunks=4,
          numerics=Numerics(transient=100, record=64), progress=lambda d, t: calls.append((d, t)))
    assert calls and {t for _, t in calls} == {num}
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == num


# ---------------------------------------------------------------- 6. long trajectories


def test_a_trajectory_cut_into_launches_gives_the_bits_of_one_launch(monkeypatch):
    import numpy as np

    from taichi_gear.jobs import trajectories
    from taichi_gear.params import ModelParams, Numerics

    params = ModelParams(omega=0.6, F=0.1, eps=0.25)
    numerics = Numerics(transient=700, record=64)
    whole = trajectories.run_trajectory(params, numerics)
    calls = []
    monkeypatch.setattr(trajectories, "CHUNK_STEPS", 130 * numerics.steps_for(0.6))
    cut = trajectories.run_trajectory(params, numerics, progress=lambda d, t: calls.append(d))
    assert len(calls) >= 5 and calls[-1] == 764 and calls == sorted(calls)
    assert cut.code == whole.code and cut.tle == whole.tle
    np.testing.assert_array_equal(cut.strobe, whole.strobe)
    np.testing.assert_array_equal(cut.history["x"], whole.history["x"])


def _interrupt_after_first_progress(args, label):
    """Run the CLI with ``args`` in a child process with Python's Ctrl-C handler, send
    SIGINT after its first progress line; returns (exit code, stderr, seconds to exit)."""
    import signal
    import subprocess
    import sys

    launcher = ("import runpy, signal, sys; signal.signal(signal.SIGINT, "
                "signal.default_int_handler); sys.argv = sys.argv[1:]; "
                "runpy.run_module('taichi_gear_cli.main', run_name='__main__')")
    proc = subprocess.Popen([sys.executable, "-c", launcher, "taichi-gear", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and not line.startswith(f"{label} ["):
        line = proc.stderr.readline()
    assert line, "no progress line"
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, time.monotonic() - sent


@pytest.mark.skipif(__import__("sys").platform == "win32", reason="POSIX signals")
def test_ctrl_c_stops_a_long_trajectory_between_launches(tmp_path):
    out = tmp_path / "t.h5"
    code, err, seconds = _interrupt_after_first_progress(
        ["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25", "--transient",
         "3000000", "--out", str(out)], "trajectory")
    assert code == 130 and "interrupted" in err and "Traceback" not in err
    assert seconds < 10 and not out.exists()


@pytest.mark.skipif(__import__("sys").platform == "win32", reason="POSIX signals")
def test_ctrl_c_stops_a_sweep_with_a_message(tmp_path):
    out = tmp_path / "s.h5"
    code, err, _ = _interrupt_after_first_progress(
        ["sweep", "--param", "F", "--start", "0.2", "--stop", "0.02", "--num", "400",
         "--transient", "20000", "--no-follow", "--out", str(out)], "sweep")
    assert code == 130 and "interrupted: nothing was written" in err
    assert "Traceback" not in err and not out.exists()


# ---------------------------------------------------------------- 8, 9. damaged, partial, tiny


def _small_map(tmp_path, capsys, name="m.h5", extra=()):
    out = tmp_path / name
    code, _, _ = run_cli(["map", "--x", "omega:0.5:2:4", "--y", "F:0.05:0.2:3", "--out",
                          str(out), *extra] + SHORT, capsys)
    assert code == 0
    return out


@pytest.mark.parametrize("kind, damage, words", [
    ("trajectory", lambda f: f.attrs.__delitem__("tle"), "attribute 'tle' is missing"),
    ("map", lambda f: f.__delitem__("tle"), "dataset 'tle' is missing"),
    ("map", lambda f: f.attrs.__delitem__("x_axis"), "attribute 'x_axis' is missing"),
])
def test_plot_of_a_damaged_file_says_what_is_missing(kind, damage, words, tmp_path, capsys):
    import h5py

    if kind == "map":
        path = _small_map(tmp_path, capsys)
    else:
        path = tmp_path / "t.h5"
        assert run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25",
                        "--out", str(path)] + SHORT, capsys)[0] == 0
    with h5py.File(path, "r+") as f:
        damage(f)
    code, stdout, err = run_cli(["plot", str(path), "--out", str(tmp_path / "fig.png")], capsys)
    one_error(code, stdout, err, f"damaged {kind} file", words)
    assert not (tmp_path / "fig.png").exists()


def test_plot_draws_an_unfinished_batch_map_as_it_draws_an_interrupted_map(tmp_path, capsys):
    from taichi_gear.jobs import batch
    from taichi_gear.jobs.batch_spec import load_spec

    spec = tmp_path / "spec.toml"
    spec.write_text('[[job]]\nname = "m"\nkind = "map"\nout = "w.h5"\nx = "omega:0.5:2:8"\n'
                    'y = "F:0.05:0.2:4"\ntile_points = 16\ntransient = 100\nrecord = 64\n')
    job = load_spec(spec)[0]
    job = type(job)(**{**job.__dict__, "out": tmp_path / "w.h5"})
    plan, ics = batch.map_plan(job, "cpu")
    assert plan.tiles == 2
    batch.create_working_file(job.out, plan, batch._map_attrs(plan, ics, job, "x64"))
    batch.write_working_tile(job.out, plan, 0, batch.map_tile_task(plan, 0)[0], 1.0)
    code, _, err = run_cli(["plot", str(job.out)], capsys)
    assert code == 0, err
    from taichi_gear.jobs.results import load

    partial = load(job.out)
    assert not partial.complete and list(partial.tile_done) == [1, 0]
    assert (partial.code_index[:2] >= 0).all() and (partial.code_index[2:] == -1).all()
    fig = partial.plot()
    assert "1 of 2 tiles computed" in fig._suptitle.get_text()
    assert "not computed" in " ".join(t.get_text() for t in fig.axes[0].get_legend().get_texts())


def test_plot_of_a_map_stopped_before_its_first_tile_says_so(tmp_path, capsys):
    import h5py

    path = _small_map(tmp_path, capsys)
    with h5py.File(path, "r+") as f:
        f["tile_done"][:] = 0
        f.attrs["complete"] = 0
    code, stdout, err = run_cli(["plot", str(path)], capsys)
    one_error(code, stdout, err, "no finished tile yet")


def test_a_one_point_map_axis_draws_its_column_without_warnings(tmp_path, capsys):
    import warnings

    from taichi_gear.jobs.results import load

    out = tmp_path / "m1.h5"
    assert run_cli(["map", "--x", "omega:1.0:1.0:1", "--y", "F:0.05:0.2:3", "--out",
                    str(out)] + SHORT, capsys)[0] == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = load(out).plot()
    left, right = fig.axes[0].get_xlim()
    assert left < 1.0 < right


def test_a_one_point_sweep_shows_its_tle():
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.sweep import sweep
    from taichi_gear.params import Numerics

    fig = sweep(Axis("F", 0.1, 0.1, 1), numerics=Numerics(transient=100, record=64)).plot()
    line = fig.axes[3].get_lines()[0]
    assert line.get_marker() not in (None, "None", "") and len(line.get_xdata()) == 1
    left, right = fig.axes[3].get_xlim()
    assert left < 0.1 < right


# ---------------------------------------------------------------- 10. messages


@pytest.mark.parametrize("args, expected", [
    (["map", "--foo", "1"], "error: no such option: --foo (--help lists the options)"),
    (["map", "--ouy", "m.h5"], "error: no such option: --ouy (did you mean --out?)"),
    (["trajectory", "--omega", "1", "--F", "0.1", "--eps", "0.2", "--preset", "bogus"],
     "error: invalid value for --preset: 'bogus' is not one of 'piecewise', 'paper'"),
])
def test_usage_errors_read_like_the_other_errors(args, expected, capsys):
    code, _, err = run_cli(args, capsys)
    assert code == 2 and err.strip() == expected


def test_cuda_without_a_driver_is_refused_in_one_line_before_taichi_speaks(capsys):
    import ctypes.util
    import subprocess
    import sys

    if ctypes.util.find_library("cuda") is not None:
        pytest.skip("a CUDA driver is installed here")
    run = subprocess.run([sys.executable, "-m", "taichi_gear_cli.main", "trajectory", "--omega",
                          "1", "--F", "0.1", "--eps", "0.2", "--arch", "cuda"],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        ("error: arch 'cuda' is not available here: no CUDA driver (libcuda) found; use "
         "--arch cpu or auto")]


# ---------------------------------------------------------------- 12, 14, 15, 16


def test_tables_offers_only_the_presets_that_have_a_gear_geometry(capsys):
    code, _, err = run_cli(["tables", "--preset", "piecewise"], capsys)
    assert code == 2 and "'piecewise' is not one of 'paper'" in err


def test_a_read_only_output_is_refused_before_work(tmp_path, capsys, monkeypatch):
    import os

    target = tmp_path / "ro.h5"
    target.write_bytes(b"")
    real_access = os.access
    # the tests may run as root, for whom every file is writable: say this one is not
    monkeypatch.setattr(os, "access", lambda p, mode: False
                        if str(p) == str(target) and mode & os.W_OK else real_access(p, mode))
    code, stdout, err = run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25",
                                 "--out", str(target)], capsys)
    one_error(code, stdout, err, "it exists and is read-only")
    assert stdout == ""


def test_a_failed_rename_names_the_output_not_the_temporary_file(tmp_path, monkeypatch):
    import os

    from taichi_gear.files.hdf5 import OutputError, atomic_h5

    def refuse(src, dst):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OutputError) as err, atomic_h5(tmp_path / "x.h5") as f:
        f["a"] = 1
    assert str(err.value) == f"cannot write {str(tmp_path / 'x.h5')!r}: Operation not permitted"
    assert not list(tmp_path.glob("*.part"))


def test_sweep_and_map_take_numerics_keywords_like_trajectory():
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map
    from taichi_gear.jobs.sweep import sweep

    s = sweep(Axis("F", 0.2, 0.1, 2), transient=100, record=64, zeta=0.07)
    assert s.numerics.transient == 100 and s.strobe.shape[1] == 64
    m = behaviour_map(Axis("omega", 0.5, 2.0, 2), Axis("F", 0.05, 0.2, 2), transient=100,
                      record=64)
    assert m.numerics.record == 64
    from taichi_gear.params import ParameterError

    with pytest.raises(ParameterError, match="unknown option"):
        sweep(Axis("F", 0.2, 0.1, 2), bogus=1)


def test_one_point_one_pass_read_in_the_singular():
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.sweep import sweep

    s = sweep(Axis("F", 0.1, 0.1, 1), transient=100, record=64)
    assert "sweep of 1 point, followed up in 1 pass (" in s.summary()


def test_a_figure_without_a_suffix_is_refused(tmp_path, capsys):
    code, stdout, err = run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25",
                                 "--plot", str(tmp_path / "name")], capsys)
    one_error(code, stdout, err, "a figure needs a suffix")
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------- 11. numerics warnings


@pytest.mark.parametrize("args, words", [
    (["--omega", "0.6", "--integrator", "rk4", "--steps-per-period", "8"],
     "steps_per_period=8 is coarse"),
    (["--omega", "1e6"], ("the transient of 500 mesh periods lasts "  # 500 T, T = 2π/ω
                          f"{500 * 2 * math.pi / 1e6:.3g} time units")),
    (["--omega", "0.6", "--zeta", "0"], "zeta = 0: nothing damps the transient"),
])
def test_numerics_that_cannot_be_trusted_are_warned_about(args, words, capsys):
    code, stdout, err = run_cli(["trajectory", "--F", "0.1", "--eps", "0.25", *args], capsys)
    assert code == 0 and stdout.strip()
    lines = [line for line in err.strip().splitlines()  # a first run's compilation notice aside
             if not line.startswith("compiling the Taichi kernel")]
    assert len(lines) == 1 and lines[0].startswith("warning: ") and words in lines[0], err


def test_the_exact_integrator_takes_any_steps_per_period_without_a_warning(capsys):
    """Its error does not depend on the grid: 8 steps a period, coarse for RK4, is no
    reason to warn, and gives the code of the default run."""
    args = ["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25"]
    code, plain, _ = run_cli(args, capsys)
    code_8, stdout, err = run_cli([*args, "--integrator", "exact", "--steps-per-period", "8"],
                                  capsys)
    assert code == code_8 == 0 and "warning" not in err
    assert stdout.split()[0] == plain.split()[0] == "1-1-1-1-1"


def test_the_default_numerics_give_no_warning(capsys):
    code, _, err = run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25"],
                           capsys)
    assert code == 0 and err == ""


def test_the_coarse_step_criterion_matches_the_convergence_it_is_drawn_from():
    """ACCURATE_STEP's comment: at ω = 0.6 the TLE is off by ~2e-4 with S = 16 (h√k = 0.70,
    warned) and by ~2e-5 with S = 24 (0.47, not warned), against the true exponent: the
    Floquet exponent log ρ(M)/T of the reference's own period map (tests/reference.py)."""
    import warnings

    import numpy as np
    from reference import reference_monodromy

    import taichi_gear as tg
    from taichi_gear.mesh.presets import piecewise_stiffness
    from taichi_gear.planning import ACCURATE_STEP, NumericsWarning

    k_max = piecewise_stiffness(1.594988, 1.5)[1]  # the double zone's k2 (MODEL.md §8)
    h_root_k = {s: 2 * math.pi / 0.6 / s * math.sqrt(k_max) for s in (16, 24)}
    assert h_root_k[16] > ACCURATE_STEP > h_root_k[24]  # 0.70 and 0.47
    x0, v0 = tg.trajectory(0.6, 0.1, 0.25).strobe[-1]
    rho = max(abs(np.linalg.eigvals(reference_monodromy(0.6, 0.1, 0.25, x0=x0, v0=v0,
                                                        n_periods=1))))
    reference = math.log(rho) / (2 * math.pi / 0.6)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        off16 = abs(tg.trajectory(0.6, 0.1, 0.25, steps_per_period=16,
                                  integrator="rk4").tle - reference)
        warned16 = any(issubclass(w.category, NumericsWarning) for w in caught)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        off24 = abs(tg.trajectory(0.6, 0.1, 0.25, steps_per_period=24,
                                  integrator="rk4").tle - reference)
        warned24 = any(issubclass(w.category, NumericsWarning) for w in caught)
    assert warned16 and not warned24
    assert 1e-4 < off16 < 1e-3 and off24 < 5e-5


# ---------------------------------------------------------------- 13. batch spec


def test_an_unknown_key_in_defaults_is_blamed_on_defaults(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[defaults]\nrecrod = 64\n\n[[job]]\nname = "t"\nkind = "trajectory"\n'
                    'out = "t.h5"\nomega = 0.6\nF = 0.1\neps = 0.25\n')
    code, stdout, err = run_cli(["batch", str(spec)], capsys)
    one_error(code, stdout, err, "[defaults]: unknown key 'recrod'")
    assert "job 1" not in err


def test_a_default_applies_only_to_the_kinds_of_job_that_have_it(tmp_path, capsys):
    from taichi_gear.jobs.batch_spec import load_spec

    spec = tmp_path / "s.toml"
    spec.write_text('[defaults]\nics = 2\nrecord = 64\n\n'
                    '[[job]]\nname = "t"\nkind = "trajectory"\nout = "t.h5"\nomega = 0.6\n'
                    'F = 0.1\neps = 0.25\n\n'
                    '[[job]]\nname = "m"\nkind = "map"\nout = "m.h5"\nx = "omega:0.5:2:4"\n'
                    'y = "F:0.05:0.2:3"\n')
    trajectory, mapping = load_spec(spec)
    assert trajectory.numerics.record == mapping.numerics.record == 64
    assert mapping.options["ics"].count == 2 and "ics" not in trajectory.options


def test_two_jobs_with_one_name_are_refused(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    job = ('[[job]]\nname = "same"\nkind = "trajectory"\nout = "{out}"\nomega = 0.6\n'
           'F = 0.1\neps = 0.25\n')
    spec.write_text(job.format(out="a.h5") + "\n" + job.format(out="b.h5"))
    code, stdout, err = run_cli(["batch", str(spec)], capsys)
    one_error(code, stdout, err, "job 2 ('same'): key 'name': 'same' is the name of job 1")
