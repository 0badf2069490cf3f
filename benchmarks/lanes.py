"""The lane count by measurement: the benchmark workload with L = 1, 2, 4, 8, 16 points per
kernel thread, side by side.

    python -m benchmarks.lanes [--size 32] [--lanes 1,2,4,8,16] [--lyapunov 0|1]

Each L runs in its own process with an empty Taichi cache, so the first launch includes
the cold compile of its kernel variant; the run is timed after it. The results are the same
bit for bit at every L (tests/engine/test_lanes.py); lanes.CPU_LANES is the one picked.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def run_one(lanes: int, size: int, lyapunov: bool, preset: str) -> dict:
    from taichi_gear.engine.launch import run_points
    from taichi_gear.jobs.benchmark import workload

    points, grid, _, numerics, params = workload(size, size, preset)
    numerics = numerics.replace(lyapunov=lyapunov)
    t = time.perf_counter()
    run_points(points[:lanes], params, numerics, max_hits=0, lanes=lanes)
    first_s = time.perf_counter() - t
    t = time.perf_counter()
    run_points(points, params, numerics, max_hits=0, lanes=lanes)
    run_s = time.perf_counter() - t
    steps = points.shape[0] * (numerics.transient + numerics.record) * grid.steps
    return {"lanes": lanes, "first_s": first_s, "run_s": run_s, "msteps": steps / run_s / 1e6}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=32)
    ap.add_argument("--lanes", default="1,2,4,8,16")
    ap.add_argument("--lyapunov", type=int, default=1)
    ap.add_argument("--preset", default="piecewise")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one, args.size, bool(args.lyapunov), args.preset)))
        return 0
    print(f"workload: {args.size}×{args.size} ω×F map ({args.preset}), 200 + 100 mesh periods, "
          f"256 steps per period, Lyapunov {'on' if args.lyapunov else 'off'}; "
          f"{os.cpu_count()} CPU threads")
    print(f"{'lanes':>5} {'first launch s':>15} {'run s':>8} {'Msteps/s':>9} {'vs L=1':>7}")
    base = None
    for lanes in (int(v) for v in args.lanes.split(",")):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=cache)
            done = subprocess.run([sys.executable, "-m", "benchmarks.lanes", "--one", str(lanes),
                                   "--size", str(args.size), "--lyapunov", str(args.lyapunov),
                                   "--preset", args.preset],
                                  capture_output=True, text=True, env=env, check=False)
        if done.returncode != 0:
            print(f"{lanes:5} failed: {done.stderr.strip().splitlines()[-1]}")
            continue
        row = json.loads(done.stdout.strip().splitlines()[-1])
        base = base or row["run_s"]
        print(f"{lanes:5} {row['first_s']:15.1f} {row['run_s']:8.2f} {row['msteps']:9.1f} "
              f"{base / row['run_s']:6.2f}×")
    return 0


if __name__ == "__main__":
    sys.exit(main())
