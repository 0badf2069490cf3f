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
