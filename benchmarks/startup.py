"""Benchmark: how long a quick look takes, whole process, with the kernel cache warm.

    python -m benchmarks.startup [--repeat 5]

Each command runs ``--repeat`` times (after one run that warms Taichi's offline cache) in
its own process; prints the median and the least wall time, and, for the two quick looks,
the parts of one in-process run: importing taichi_gear and the command line, importing
Taichi, starting it, and the first run (its kernel variants' front end and code
generation, then the run). Times on a shared machine move with its other work: compare
rows of one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

POINT = ["--omega", "2", "--F", "0.1", "--eps", "0.25"]
COMMANDS = {
    "taichi-gear --help": ["--help"],
    "trajectory (1 point)": ["trajectory", *POINT],
    "map 2×2": ["map", "--x", "omega:1:2:2", "--y", "F:0.1:0.2:2", "--out", "{tmp}/m.h5"],
}


def wall(args: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "taichi_gear_cli.main", *args], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - started


PARTS = """
import time
t0 = time.perf_counter()
import taichi_gear as tg, taichi_gear_cli.main
t1 = time.perf_counter()
import taichi
t2 = time.perf_counter()
from taichi_gear.engine.runtime import ensure_taichi
ensure_taichi()
t3 = time.perf_counter()
{run}
t4 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""
RUNS = {"trajectory (1 point)": "tg.trajectory(2.0, 0.1, 0.25)",
        "map 2×2": "tg.behaviour_map(tg.Axis('omega', 1, 2, 2), tg.Axis('F', 0.1, 0.2, 2))"}


def parts(name: str) -> list[float]:
    done = subprocess.run([sys.executable, "-c", PARTS.format(run=RUNS[name])], check=True,
                          capture_output=True, text=True)
    return [float(v) for v in done.stdout.split()[-4:]]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'command':24} {'median s':>9} {'least s':>8}")
        for name, command in COMMANDS.items():
            command = [c.replace("{tmp}", tmp) for c in command]
            wall(command)  # warms the offline cache
            times = [wall(command) for _ in range(args.repeat)]
            print(f"{name:24} {statistics.median(times):9.2f} {min(times):8.2f}")
    print(f"\n{'in one process':24} {'imports':>8} {'taichi':>8} {'start':>8} {'first run':>10}")
    for name in RUNS:
        a, b, c, d = parts(name)
        print(f"{name:24} {a:8.2f} {b:8.2f} {c:8.2f} {d:10.2f}")


if __name__ == "__main__":
    main()
