"""The files of the commands before and after a change, side by side in one run.

    python -m benchmarks.files_before_after REV [--after REV2] [--jobs map,batch,...]

REV is checked out in a temporary git worktree (and REV2 if given, else "after" is this
checkout); each job runs through the command line from both trees, each tree with its own
Taichi cache, "before" first. Printed for each job: the wall times, whether every dataset
the "before" file has is identical in the "after" file (NaN equal to NaN; a map's code
fields also as the codes they name, so that a code table only put in another order is
reported as renumbered, not as different), and the datasets only "after" has. The jobs: a staged map, a --fixed-transient map, a map with
--ics, a sweep, a batch run locally, on two Dask workers, and killed with SIGKILL at
about a third and resumed.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from benchmarks.before_after import _worktree

ROOT = Path(__file__).resolve().parents[1]
PLANE = ["--x", "omega:0.2:2.0:40", "--y", "F:0.02:0.2:30", "--eps", "0.25"]
SPEC = """
[defaults]
transient = 200
record = 64
[[job]]
name = "map"
kind = "map"
out = "map.h5"
x = "omega:0.4:2.4:32"
y = "F:0.04:0.2:24"
eps = 0.25
tile_points = 32
[[job]]
name = "sweep"
kind = "sweep"
out = "sweep.h5"
param = "F"
start = 0.2
stop = 0.02
num = 60
omega = 2.0
eps = 0.25
direction = "down"
[[job]]
name = "trajectory"
kind = "trajectory"
out = "trajectory.h5"
omega = 0.6
F = 0.1
eps = 0.25
"""
#: job name: (command-line arguments after the program, the files it writes, killed)
JOBS = {
    "map": (["map", *PLANE, "--out", "map.h5"], ["map.h5"], False),
    "map_fixed": (["map", *PLANE, "--fixed-transient", "--out", "map.h5"], ["map.h5"], False),
    "map_ics": (["map", "--x", "omega:0.5:1.5:16", "--y", "F:0.05:0.2:12", "--ics", "3",
                 "--out", "map.h5"], ["map.h5"], False),
    "sweep": (["sweep", "--param", "omega", "--start", "0.3", "--stop", "2.0", "--num", "120",
               "--F", "0.1", "--eps", "0.25", "--out", "sweep.h5"], ["sweep.h5"], False),
    "batch": (["batch", "spec.toml"], ["map.h5", "sweep.h5", "trajectory.h5"], False),
    "batch_dask": (["batch", "spec.toml", "--workers", "2"],
                   ["map.h5", "sweep.h5", "trajectory.h5"], False),
    "batch_killed": (["batch", "spec.toml"], ["map.h5", "sweep.h5", "trajectory.h5"], True),
}
ENTRY = "import sys; from taichi_gear_cli.main import main; sys.exit(main())"


def _command(tree: Path, work: Path, args: list[str], cache: Path, killed: bool) -> float:
    """Run one job from ``tree`` in the folder ``work``: its wall time in seconds."""
    # the tree's cli/ as the package taichi_gear_cli, as the installed one is (pyproject)
    link = cache.parent / f"cli-of-{tree.name}" / "taichi_gear_cli"
    if not link.exists():
        link.parent.mkdir(parents=True)
        link.symlink_to(tree / "cli", target_is_directory=True)
    env = dict(os.environ, PYTHONPATH=f"{link.parent}{os.pathsep}{tree}",
               TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    cmd = [sys.executable, "-c", ENTRY, *args]
    started = time.perf_counter()
    if killed:
        proc = subprocess.Popen(cmd, cwd=work, env=env, stderr=subprocess.PIPE, text=True)
        seen = 0
        while seen < 3:  # a progress line per tenth of the batch: kill at about a third
            line = proc.stderr.readline()
            if not line:
                raise RuntimeError(f"{tree.name}: the batch ended before it could be killed")
            seen += "all jobs" in line
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        cmd = [*cmd, "--resume"]
    done = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{tree.name}: {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return time.perf_counter() - started


#: A map's code fields: indices into its code_table, compared as the codes they name too.
CODE_FIELDS = ("code", "ic_code")


def _datasets(path: Path) -> dict[str, np.ndarray]:
    """Every dataset of the file by name, and a map's code fields as text (``code as
    text``: what each index names in the code table)."""
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    if "code_table" in out:
        table = np.array([c.decode() if isinstance(c, bytes) else str(c)
                          for c in out["code_table"]] + [""], dtype=object)
        for name in CODE_FIELDS:
            if name in out:
                out[f"{name} as text"] = table[out[name]]
    return out


def _compare(before: Path, after: Path) -> tuple[list[str], list[str], list[str]]:
    """The datasets of ``before`` that differ in (or are missing from) ``after``, those
    only ``after`` has, and a map's code fields and code table that are only renumbered
    (each cell's codes as text the same, the table in another order)."""
    old, new = _datasets(before), _datasets(after)
    differ = [name for name, value in old.items()
              if name not in new or value.shape != new[name].shape
              or not (np.array_equal(value, new[name], equal_nan=value.dtype.kind in "fc")
                      if value.dtype.kind in "fciub" else np.array_equal(value, new[name]))]
    renumbered = []
    texts = [f"{name} as text" for name in CODE_FIELDS if f"{name} as text" in old]
    if texts and not set(texts) & set(differ) and "code_table" in differ:
        renumbered = [n for n in differ if n in (*CODE_FIELDS, "code_table")]
        if sorted(map(str, old["code_table"])) == sorted(map(str, new["code_table"])):
            differ = [n for n in differ if n not in renumbered]
    return differ, sorted(set(new) - set(old)), renumbered


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rev", help="the revision to compare with (e.g. HEAD~1)")
    parser.add_argument("--after", default=None, help="a revision for 'after' (default: this "
                        "checkout)")
    parser.add_argument("--jobs", default=",".join(JOBS), help="jobs to run, comma-separated")
    args = parser.parse_args(argv)
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        trees = {"before": _worktree(args.rev, tmp, "before"),
                 "after": _worktree(args.after, tmp, "after") if args.after else ROOT}
        print(f"before = {args.rev}, after = {args.after or 'this checkout'}; "
              f"{os.cpu_count()} CPU threads", flush=True)
        try:
            for job in args.jobs.split(","):
                command, outputs, killed = JOBS[job]
                times, folders = {}, {}
                for side, tree in trees.items():
                    folders[side] = tmp / f"{job}-{side}"
                    folders[side].mkdir()
                    (folders[side] / "spec.toml").write_text(SPEC)
                    times[side] = _command(tree, folders[side], command, tmp / f"cache-{side}",
                                           killed)
                for name in outputs:
                    differ, added, renumbered = _compare(folders["before"] / name,
                                                         folders["after"] / name)
                    failed |= bool(differ)
                    moved = (f" (codes renumbered: {', '.join(renumbered)}; each cell's "
                             "codes as text identical)" if renumbered else "")
                    print(f"  {job:13} {name:15} before {times['before']:6.1f} s  after "
                          f"{times['after']:6.1f} s  existing datasets "
                          f"{'identical' if not differ else 'DIFFER: ' + ', '.join(differ)}"
                          f"{moved}; added: {', '.join(added) or 'none'}", flush=True)
        finally:
            for tree in set(trees.values()) - {ROOT}:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(tree)], check=False)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
