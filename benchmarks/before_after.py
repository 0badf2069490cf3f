"""The engine before and after a change, side by side in one run.

    python -m benchmarks.before_after REV [--after REV2] [--size 64] [--repeat 3]
                                      [--rows taichi_gear,...]

REV (a commit, branch or tag) is checked out in a temporary git worktree, and so is REV2
if given (else "after" is this checkout). For each row of
benchmarks/bench.py (default: taichi_gear, the engine at the arch's lanes, with Lyapunov on
and off), the row runs in its own process from that worktree ("before") and from this
checkout ("after"), in interleaved rounds, each process with its own Taichi cache so that
neither reads the other's compiled kernels. Printed: the median run times, the median and
range of the per-round ratio after/before, and whether the arrays the two give are
identical.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.bench import LABELS, spawn

ROOT = Path(__file__).resolve().parents[1]


def _worktree(rev: str, where: Path, name: str) -> Path:
    tree = where / name
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree), rev],
                   check=True)
    return tree


def _run(tree: Path, name: str, size: int, lyapunov: bool, cache: Path):
    """One row in its own process from ``tree``: (timings, arrays)."""
    here = os.getcwd()
    saved = {k: os.environ.get(k) for k in ("PYTHONPATH", "TI_OFFLINE_CACHE_FILE_PATH")}
    os.environ["PYTHONPATH"] = str(tree)
    os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = str(cache)
    try:
        os.chdir(tree)
        return spawn(name, size, lyapunov)
    finally:
        os.chdir(here)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rev", help="the revision to compare with (e.g. HEAD~1)")
    parser.add_argument("--after", default=None, help="a revision for 'after' (default: this "
                        "checkout)")
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--rows", default="taichi_gear")
    args = parser.parse_args(argv)
    rows = args.rows.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        before = _worktree(args.rev, tmp, "before")
        after = _worktree(args.after, tmp, "after") if args.after else ROOT
        try:
            trees = {"before": before, "after": after}
            caches = {side: tmp / f"cache-{side}" for side in trees}
            print(f"{args.size}×{args.size} benchmark map; before = {args.rev}, after = "
                  f"{args.after or 'this checkout'}; {args.repeat} interleaved rounds; "
                  f"{os.cpu_count()} CPU threads")
            for name in rows:
                for lyapunov in (True, False):
                    times = {side: [] for side in trees}
                    arrays = {}
                    for k in range(args.repeat):
                        for side in (("before", "after") if k % 2 == 0 else ("after", "before")):
                            info, out = _run(trees[side], name, args.size, lyapunov,
                                             caches[side])
                            times[side].append(info["run_s"])
                            arrays.setdefault(side, out)
                    ratios = [a / b for a, b in zip(times["after"], times["before"])]
                    same = all(np.array_equal(arrays["before"][key], arrays["after"][key],
                                              equal_nan=True) for key in arrays["before"])
                    print(f"  {LABELS.get(name, name):34} Lyapunov {'on ' if lyapunov else 'off'}"
                          f"  before {statistics.median(times['before']):6.2f} s"
                          f"  after {statistics.median(times['after']):6.2f} s"
                          f"  after/before {statistics.median(ratios):.3f}"
                          f" ({min(ratios):.3f}–{max(ratios):.3f})"
                          f"  arrays {'identical' if same else 'DIFFER'}", flush=True)
        finally:
            for tree in {before, after} - {ROOT}:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(tree)], check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
