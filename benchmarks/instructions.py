"""Instructions per RK4 step of each compiled contender, counted by valgrind (cachegrind).

    python -m benchmarks.instructions [--points 128] [--only taichi_gear,c_engine,numba_engine]

Timings on a shared machine vary by 10–30% between runs; instruction counts do not. Each
contender integrates a fixed random sample of the benchmark map's points (Lyapunov off and
on) on one thread, in a process run under ``valgrind --tool=cachegrind --cache-sim=no``,
once with 8 points and once with 8 + N; the difference, divided by the N points' grid
steps, is the cost of one step with start-up, compilation and loading taken out. The small
run is made once more before it is counted, so that the JIT caches (Taichi's, Numba's) are
warm for the CPU that valgrind shows, which lacks AVX-512. The C version is therefore
built with -march=x86-64-v3 here (AVX2 and FMA, which -ffp-contract=off keeps unused), not
-march=native.

Instruction counts are not times: an RK4 step is a chain of dependent floating-point
operations, and how a compiler orders the chain matters more than the address arithmetic
and loads issued beside it (docs/PERFORMANCE.md says what the counts do not show).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys

import numpy as np

COMPILED = ("taichi_gear", "c_engine", "numba_engine")
BASE_POINTS = 8
SAMPLE_SEED = 1


def run_points(name: str, n: int, lyapunov: bool) -> None:
    """In the child process: integrate the first n points of the fixed sample."""
    from benchmarks.workload import workload

    points, grid, consts, numerics, params = workload(32, 32)
    pick = np.random.default_rng(SAMPLE_SEED).permutation(len(points))[:n]
    points = np.ascontiguousarray(points[pick])
    numerics = numerics.replace(lyapunov=lyapunov)
    if name == "taichi_gear":
        from taichi_gear.engine.launch import run_points as engine

        engine(points, params, numerics, max_hits=0)
        return
    import importlib

    module = importlib.import_module(f"benchmarks.contenders.{name}")
    module.run(points, grid, consts, numerics.transient, numerics.record, numerics.n_max,
               lyapunov)


def count(name: str, n: int, lyapunov: bool) -> int:
    """Instructions executed by a whole child process, on one thread."""
    cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null",
           sys.executable, "-m", "benchmarks.instructions", "--one", name, "--n", str(n),
           "--lyapunov", str(int(lyapunov))]
    # one thread: a waiting thread of a pool spins, and its spinning would be counted
    env = {**os.environ, "TAICHI_GEAR_BENCH_MARCH": "x86-64-v3", "OMP_NUM_THREADS": "1",
           "NUMBA_NUM_THREADS": "1", "TI_CPU_MAX_NUM_THREADS": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    found = re.search(r"I\s+refs:\s+([\d,]+)", done.stderr)
    if done.returncode != 0 or not found:
        raise RuntimeError(f"{name} under valgrind failed:\n{done.stderr[-1500:]}")
    return int(found.group(1).replace(",", ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=128, help="points whose steps are counted")
    ap.add_argument("--only", default=",".join(COMPILED), help="comma-separated contenders")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--lyapunov", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        run_points(args.one, args.n, bool(args.lyapunov))
        return 0
    names = [n for n in args.only.split(",") if n]
    unknown = sorted(set(names) - set(COMPILED))
    if unknown or not 1 <= args.points <= 1024 - BASE_POINTS:
        ap.error(f"unknown contender {unknown[0]!r}" if unknown
                 else f"--points {args.points}: need 1 … {1024 - BASE_POINTS}")
    if shutil.which("valgrind") is None:
        ap.error("valgrind is not on PATH")
    from benchmarks.workload import workload

    _, grid, _, numerics, _ = workload(2, 2)
    steps = args.points * (numerics.transient + numerics.record) * grid.steps
    print(f"instructions per RK4 step, {args.points} points of the benchmark map × "
          f"{numerics.transient + numerics.record} mesh periods × {grid.steps} steps "
          "(cachegrind; one thread; x86-64-v3 code)")
    print(f"{'contender':16} {'Lyapunov off':>13} {'Lyapunov on':>12}")
    for name in names:
        per_step = []
        for lyapunov in (False, True):
            count(name, BASE_POINTS, lyapunov)  # warm the JIT cache for valgrind's CPU
            small = count(name, BASE_POINTS, lyapunov)
            large = count(name, BASE_POINTS + args.points, lyapunov)
            per_step.append((large - small) / steps)
        print(f"{name:16} {per_step[0]:13.0f} {per_step[1]:12.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
