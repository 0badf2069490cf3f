"""A long trajectory runs as several launches with the bits of one, and Ctrl-C stops it, or
a sweep, between them with a message.

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""

import time

import pytest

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
