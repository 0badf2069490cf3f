"""One writer per output (taichi_gear.files.locks): a second run that wants an output
another run is writing is refused at once, naming it; a killed run's lock and temporary
file do not stand in the way of the next run."""

import os
import signal
import subprocess
import sys
import time

import pytest

from taichi_gear.files import locks
from tests.cli_helpers import one_error, run_cli

#: A process that holds the lock of argv[1] until it is killed.
HOLDER = ("import sys, time; from taichi_gear.files.locks import claim; claim(sys.argv[1]); "
          "print('held', flush=True); time.sleep(600)")


@pytest.fixture
def holder():
    """Start a process holding the lock of a path; yields the function that starts it."""
    started = []

    def start(path):
        process = subprocess.Popen([sys.executable, "-c", HOLDER, str(path)],
                                   stdout=subprocess.PIPE, text=True)
        assert process.stdout.readline().strip() == "held"
        started.append(process)
        return process

    yield start
    for process in started:
        process.kill()
        process.wait()


def _map(out, x="omega:1.9:2.0:2"):
    return ["map", "--x", x, "--y", "F:0.1:0.12:2", "--transient", "20", "--record", "64",
            "--out", str(out)]


def _batch_spec(tmp_path):
    spec = tmp_path / "b.toml"
    spec.write_text(f'[[job]]\nkind = "map"\nout = "{tmp_path / "x.h5"}"\n'
                    'x = "omega:1.9:2.0:2"\ny = "F:0.1:0.12:2"\ntransient = 200\n'
                    'record = 64\n')
    return spec


#: Each command that writes x.h5 in the test's folder.
WRITERS = {
    "map": lambda t: _map(t / "x.h5"),
    "map --resume": lambda t: [*_map(t / "x.h5"), "--resume"],
    "sweep": lambda t: ["sweep", "--param", "omega", "--start", "1.9", "--stop", "2.0",
                        "--num", "2", "--transient", "20", "--record", "64", "--out",
                        str(t / "x.h5")],
    "basins": lambda t: ["basins", "--param", "omega", "--start", "1.9", "--stop", "2.0",
                         "--num", "2", "--x0", "-1:1:3", "--v0", "-1:1:3", "--transient",
                         "20", "--record", "64", "--out", str(t / "x.h5")],
    "trajectory": lambda t: ["trajectory", "--omega", "2", "--F", "0.1", "--eps", "0.25",
                             "--out", str(t / "x.h5")],
    "orbit": lambda t: ["orbit", "--omega", "2", "--F", "0.1", "--eps", "0.25", "--n", "1",
                        "--out", str(t / "x.h5")],
    "tables": lambda t: ["tables", "--out", str(t / "x.h5")],
    "batch": lambda t: ["batch", str(_batch_spec(t))],
    "batch --resume": lambda t: ["batch", str(_batch_spec(t)), "--resume"],
    "curves": lambda t: ["curves", str(t / "x.h5")],
}


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_a_second_run_at_an_output_being_written_is_refused_at_once_naming_the_first(
        command, holder, tmp_path, capsys):
    out = tmp_path / "x.h5"
    if command == "curves":  # a finished map to trace into
        assert run_cli(_map(out), capsys)[0] == 0
    process = holder(out)
    before = out.read_bytes() if out.exists() else None
    started = time.monotonic()
    code, stdout, err = run_cli(WRITERS[command](tmp_path), capsys)
    one_error(code, stdout, err, "x.h5' is being written by another run",
              f"pid {process.pid}: -c", "wait for it to end, or choose another --out")
    assert time.monotonic() - started < 20  # before the work: no kernel compiled, no tile
    assert "[" not in stdout + err.split("error:")[0]  # no progress bar began
    assert (out.read_bytes() if out.exists() else None) == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".part") == []


def test_two_maps_at_one_output_keep_the_first_whole(tmp_path, capsys):
    """The issue's case: a map writing cc.h5 and a map of other axes at cc.h5 started
    meanwhile. The second is refused; the first's file is its own."""
    out = tmp_path / "cc.h5"
    first = subprocess.Popen([sys.executable, "-m", "taichi_gear_cli.main",
                              *_map(out, "omega:1.9:2.0:24")], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    lock = locks.lock_path(out)
    deadline = time.monotonic() + 60
    while not lock.exists() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert lock.exists(), first.communicate()
    code, stdout, err = run_cli(_map(out, "omega:1.0:1.5:3"), capsys)
    one_error(code, stdout, err, "is being written by another run", f"pid {first.pid}:")
    assert first.wait(120) == 0, first.communicate()
    import h5py

    with h5py.File(out, "r") as f:
        assert f["omega"].size == 24 and f.attrs["complete"] == 1
    assert not lock.exists()  # let go, and removed, when the run ends


def test_a_killed_runs_lock_is_taken_over_and_removed(holder, tmp_path):
    out = tmp_path / "x.h5"
    process = holder(out)
    with pytest.raises(locks.OutputBusy):
        locks.claim(out)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert locks.lock_path(out).exists()  # what the killed run left
    locks.claim(out)
    locks.claim(out)  # a second claim of this process: counted, not refused
    locks.release(out)
    assert locks.lock_path(out).exists()
    locks.release(out)
    assert not locks.lock_path(out).exists()


def test_one_output_is_one_lock_whatever_the_path_spelling(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    os.symlink(tmp_path / "sub", tmp_path / "link")
    monkeypatch.chdir(tmp_path)
    assert locks.lock_path("sub/x.h5") == locks.lock_path(tmp_path / "link" / "x.h5")
    assert locks.lock_path("x.h5") == tmp_path.resolve() / ".x.h5.lock"


def test_the_temporary_file_of_a_killed_run_not_yet_reaped_is_cleared(tmp_path):
    """A run killed by SIGKILL whose parent has not waited for it is a zombie: it holds no
    file, so its ``.part`` is stale (os.kill(pid, 0) alone calls it running)."""
    from taichi_gear.files.hdf5 import PendingFile

    out = tmp_path / "x.h5"
    writer = subprocess.Popen(
        [sys.executable, "-c", ("import sys, time; from taichi_gear.files.hdf5 import "
         "PendingFile; PendingFile(sys.argv[1]); print('part', flush=True); time.sleep(600)"),
         str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout.readline().strip() == "part"
        parts = list(tmp_path.glob(".x.h5.*.part"))
        assert len(parts) == 1
        writer.send_signal(signal.SIGKILL)
        deadline = time.monotonic() + 10
        while _state(writer.pid) != "Z" and time.monotonic() < deadline:
            time.sleep(0.01)
        assert _state(writer.pid) == "Z"  # killed, not reaped
        pending = PendingFile(out)
        assert not parts[0].exists()
        pending.discard()
    finally:
        writer.kill()
        writer.wait()


def _state(pid):
    with open(f"/proc/{pid}/stat") as stat:
        return stat.read().rsplit(")", 1)[1].split()[0]
