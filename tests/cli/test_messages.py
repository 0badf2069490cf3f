"""Messages read like the others: usage errors, CUDA without a driver, the presets with a
geometry, read-only outputs, failed renames, the singular, keywords like trajectory's.

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""

import pytest
from cli_helpers import one_error, run_cli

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


# ---------------------------------------------------------------- third review, item 14


def test_counts_of_one_are_singular_and_large_counts_stay_short():
    from taichi_gear.wording import big_number, plural

    assert plural(1, "attractor") == "1 attractor" and plural(2, "value") == "2 values"
    assert plural(0, "attractor") == "0 attractors" and plural(1200, "value") == "1,200 values"
    assert big_number(1234567) == "1,234,567" and big_number(1.25663706e302) == "1.26e+302"


def test_a_basins_summary_of_one_value_and_one_attractor_reads_in_the_singular(tmp_path,
                                                                             capsys):
    code, out, err = run_cli(["basins", "--param", "F", "--start", "0.1", "--stop", "0.1",
                              "--num", "1", "--x0", "-1:1:3", "--v0", "-1:1:3",
                              "--transient", "200", "--record", "64", "--out",
                              str(tmp_path / "b.h5")], capsys)
    assert code == 0, err
    assert "at 1 value of F" in out and " 1 attractor (" in out, out


def test_a_tle_near_zero_is_not_printed_as_a_signed_zero():
    from taichi_gear.wording import tle_text

    assert tle_text(-3.1e-8) == "-3.10e-08" and tle_text(0.0) == "+0.000000"
    assert tle_text(-0.0434891) == "-0.043489"  # the README's trajectory


def test_a_very_slow_mesh_is_refused_without_a_300_digit_number(capsys):
    code, out, err = run_cli(["trajectory", "--omega", "1e-300", "--F", "0.1", "--eps",
                              "0.25", "--integrator", "rk4"], capsys)
    one_error(code, out, err, "omega=1e-300 needs 1.26e+302 RK4 steps per mesh period")
    assert len(err) < 400


def test_a_batch_warns_once_of_a_short_transient(tmp_path, capsys):
    spec = tmp_path / "b.toml"
    spec.write_text(f'[[job]]\nkind = "sweep"\nout = "{tmp_path / "s.h5"}"\nparam = "omega"\n'
                    'start = 1.9\nstop = 2.0\nnum = 2\ntransient = 20\nrecord = 64\n')
    code, _out, err = run_cli(["batch", str(spec)], capsys)
    assert code == 0 and err.count("warning: the transient of 20 mesh periods") == 1, err


def test_the_explorer_names_a_basins_file_as_its_kind(tmp_path, capsys):
    out = tmp_path / "b.h5"
    assert run_cli(["basins", "--param", "F", "--start", "0.1", "--stop", "0.12", "--num",
                    "2", "--x0", "-1:1:2", "--v0", "-1:1:2", "--transient", "200",
                    "--record", "64", "--out", str(out)], capsys)[0] == 0
    code, stdout, err = run_cli(["explore", str(out)], capsys)
    one_error(code, stdout, err, "is a basins file; the explorer opens a map or a sweep file")


def test_a_missing_extra_is_named_with_the_bootstrap_command(monkeypatch, tmp_path):
    import sys

    from taichi_gear.explore import server
    from taichi_gear.jobs.executors import DaskExecutor, ExecutorError

    monkeypatch.setitem(sys.modules, "bokeh.application", None)  # import fails
    with pytest.raises(server.ServerError, match=r"needs Bokeh: \./bootstrap explore"):
        server._serve(tmp_path / "m.h5", "127.0.0.1", None, False, print)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ExecutorError, match=r"Dask is not installed: \./bootstrap dask"):
        DaskExecutor(workers=1)


def test_usage_names_every_command_and_their_number():
    import re
    from pathlib import Path

    import typer.main

    from taichi_gear_cli.main import app

    commands = set(typer.main.get_command(app).commands)
    text = (Path(__file__).parents[2] / "docs" / "USAGE.md").read_text()
    sentence = text.split("`taichi-gear` has ", 1)[1].split(". ", 1)[0]
    words = {"ten": 10, "eleven": 11, "twelve": 12, "thirteen": 13, "fourteen": 14}
    assert words[sentence.split()[0]] == len(commands)
    assert set(re.findall(r"`([a-z]+)`", sentence)) == commands


def test_taichis_getdefaultlocale_warning_never_shows():
    """Even with every warning shown (-W default), Taichi's own deprecation warning of
    locale.getdefaultlocale stays out of our runs (third review, item 15)."""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-W", "default", "-c",
                          ("from taichi_gear.engine.runtime import ensure_taichi; "
                          "ensure_taichi('cpu')")], capture_output=True, text=True, check=True)
    assert "getdefaultlocale" not in run.stderr, run.stderr
