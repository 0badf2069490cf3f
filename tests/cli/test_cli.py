"""The `taichi-gear trajectory` command: output contract, errors, determinism, start-up."""

import os
import subprocess
import sys

import h5py
import numpy as np
import pytest
from reference_codes import reference_code

from taichi_gear import TrajectoryResult
from taichi_gear.engine.located import HISTORY_SAMPLES
from taichi_gear_cli.main import main

BASE = ["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25"]


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_trajectory_prints_its_code_and_tle_then_its_engineering_values(tmp_path, capsys):
    code, out, _ = run_cli(BASE, capsys)
    assert code == 0
    lines = out.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("1-1-1-1-1  TLE = "), out
    assert lines[1].startswith("dynamic factor ") and "DTE RMS" in lines[1], out
    # a stable periodic orbit of this 2-D system: TLE < 0, and λ1 ≥ λ2 with λ1 + λ2 equal
    # to minus the mean damping (Liouville), so TLE ≥ −(mean damping)/2; here the Floquet
    # multipliers are a complex pair, and the bound holds with equality (to the 6 printed
    # decimals)
    tle = float(lines[0].split("TLE = ")[1].split()[0])
    import taichi_gear as tg

    damping = tg.trajectory(0.6, 0.1, 0.25).contact_damping
    assert -damping / 2 - 1e-6 <= tle < 0


def test_trajectory_file_follows_the_documented_schema(tmp_path, capsys):
    path = tmp_path / "run.h5"
    code, _, _ = run_cli(BASE + ["--out", str(path), "--record", "80"], capsys)
    assert code == 0
    with h5py.File(path, "r") as f:
        for key in ("omega", "F", "eps", "zeta", "eps_m", "Ds", "Dd", "model", "preset",
                    "transient", "record", "steps_per_period", "x0", "v0", "n_max",
                    "period_tol", "counting", "code", "tle", "version"):
            assert key in f.attrs, key
        assert f.attrs["code"] == reference_code("omega 0.6, F 0.1") and f.attrs["record"] == 80
        assert f["poincare/x"].shape == f["poincare/v"].shape == (80,)
        for s in "pqrs":
            assert f[f"sections/{s}/t"].shape == f[f"sections/{s}/v"].shape
            assert f[f"sections/{s}/t"].shape[0] == 2 * 80  # one crossing each way per period
        n = f["history/t"].shape[0]
        # the exact integrator's history: HISTORY_SAMPLES samples each of its grid steps,
        # 256 a period
        assert f.attrs["integrator"] == "exact"
        assert n == f.attrs["history_periods"] * f.attrs["steps_per_period"] * HISTORY_SAMPLES
        assert n == 64 * 256
        for key in ("x", "v", "Fm", "state"):
            assert f[f"history/{key}"].shape == (n,)
        assert set(np.unique(f["history/state"][()])) <= set(range(5))
    loaded = TrajectoryResult.load(path)
    assert loaded.code == reference_code("omega 0.6, F 0.1") and loaded.strobe.shape == (80, 2)


def test_same_command_twice_gives_identical_datasets(tmp_path, capsys):
    paths = [tmp_path / "a.h5", tmp_path / "b.h5"]
    for p in paths:
        assert run_cli(BASE + ["--omega", "1.0", "--out", str(p)], capsys)[0] == 0

    def contents(path):
        out = {}
        with h5py.File(path, "r") as f:
            f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                         if isinstance(obj, h5py.Dataset) else None)
            out["attrs"] = dict(f.attrs)
        return out

    a, b = contents(paths[0]), contents(paths[1])
    assert a.keys() == b.keys()
    for key in a:
        if key == "attrs":
            assert {k: str(v) for k, v in a[key].items()} == {k: str(v) for k, v in b[key].items()}
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_the_plot_draws_the_orbit_in_the_colours_of_the_states_it_visits(tmp_path, capsys):
    """Read back from the PNG's pixels: its size is the figure's 12 × 11 inches at 130
    dpi, and the meshing states' colours appear exactly for the states the file's history
    visits (the phase portrait and x(t) are coloured by state)."""
    from figures import colour_pixels, drawn_share, png_pixels

    from taichi_gear.plotting import STATE_COLOURS

    path, out = tmp_path / "run.png", tmp_path / "run.h5"
    assert run_cli(BASE + ["--plot", str(path), "--out", str(out)], capsys)[0] == 0
    pixels = png_pixels(path)
    assert pixels.shape == (11 * 130, 12 * 130, 3)
    assert 0.03 < drawn_share(pixels) < 0.6
    with h5py.File(out, "r") as f:
        visited = {int(s) for s in np.unique(f["history/state"][()])}
    assert visited and visited < set(range(5))
    for state, colour in enumerate(STATE_COLOURS):
        assert (colour_pixels(pixels, colour) > 200) == (state in visited), (state, visited)


@pytest.mark.parametrize("extra, named", [
    (["--omega", "0"], "omega must be > 0, got 0.0"),
    (["--omega", "-0.5"], "omega must be > 0, got -0.5"),
    (["--omega", "nan"], "omega must be a finite number, got nan"),
    (["--F", "abc"], "'abc' is not a number"),
    (["--steps-per-period", "4"], "steps_per_period must be >= 8, got 4"),
    (["--Ds", "0.5"], "Ds must be >= Dd = 0.79, got Ds = 0.5"),
    (["--record", "20"], "record must be >= 2*n_max = 64 periods, got 20"),
    (["--model", "classic"], "classic"),
    (["--bogus", "1"], "--bogus"),
])
def test_bad_input_gives_one_line_error_exit_2_and_no_file(tmp_path, capsys, extra, named):
    path = tmp_path / "run.h5"
    code, out, err = run_cli(BASE + ["--out", str(path)] + extra, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], err
    assert "Traceback" not in err and out == ""
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_is_refused_before_computing(tmp_path, capsys):
    target = tmp_path / "missing-folder" / "run.h5"
    code, _, err = run_cli(BASE + ["--out", str(target)], capsys)
    assert code == 2 and "missing-folder" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(BASE + ["--plot", str(tmp_path / "fig.nope")], capsys)
    assert code == 2 and "unknown figure format '.nope'" in err
    assert list(tmp_path.iterdir()) == []


def test_help_answers_without_initialising_taichi():
    script = ("import sys; from taichi_gear_cli.main import main; "
              "assert main(['--help']) == 0; assert main(['trajectory', '--help']) == 0; "
              "assert 'taichi' not in sys.modules, 'taichi imported'")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert "--steps-per-period" in done.stdout


def test_console_script_exit_code_for_bad_input():
    done = subprocess.run([sys.executable, "-m", "taichi_gear_cli.main"] + BASE[:1]
                          + ["--omega", "0", "--F", "0.1", "--eps", "0.25"],
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 2
    assert done.stderr.strip() == "error: omega must be > 0, got 0.0"


#: What an OpenBLAS build of numpy says of its threads, asked through its own library.
BLAS_THREADS = """
import ctypes, os, sys
import taichi_gear_cli, numpy
found = sorted({line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line.lower()})
library = ctypes.CDLL(found[0]) if found else None
for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_",
             "openblas_get_num_threads"):
    if library is not None and hasattr(library, name):
        print(getattr(library, name)())
        break
else:
    print("no OpenBLAS")
"""


@pytest.mark.parametrize(("asked", "expected"), [(None, "1"), ("2", "2")])
def test_the_command_line_runs_blas_on_one_thread_unless_asked(asked, expected):
    # the kernels use every core; the host's small products lose with a second BLAS thread
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS",
                                                            "MKL_NUM_THREADS")}
    if asked is not None:
        env["OPENBLAS_NUM_THREADS"] = asked
    done = subprocess.run([sys.executable, "-c", BLAS_THREADS], capture_output=True,
                          text=True, timeout=60, check=True, env=env)
    if done.stdout.strip() == "no OpenBLAS":
        pytest.skip("numpy is not built on OpenBLAS here")
    assert done.stdout.strip() == expected
