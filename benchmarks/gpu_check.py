"""GPU check: a map on the GPU against the same map on the CPU, then GPU throughput by tile.

    python -m benchmarks.gpu_check [--arch cuda] [--size 64] [--max-points 1000000]

1. The size×size ω×F map of the benchmark ranges (ε = 0.25, default numerics with the
   step count per ω, Lyapunov on, piecewise preset) is computed twice, each in its own
   process (Taichi runs one arch per process): on the CPU (L = lanes.CPU_LANES points per
   thread) and on --arch (one point per thread). Pass: the same code at ≥ 99.5% of the
   points, and at the points periodic on both, strobe points within 1e-9 and TLE within
   1e-6.
2. Throughput on --arch for tiles of 1e3, 1e4, … up to --max-points points (the benchmark
   workload's numerics: 200 + 100 mesh periods, 256 steps), each tile one kernel launch,
   timed after a warm-up launch; a tile over 120 s ends the series.

Meant to finish in under 5 minutes on a machine with a CUDA GPU; exit code 1 if the
comparison fails. With --arch cpu both sides run on the CPU (a dry run of the script).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CODE_AGREEMENT = 0.995
STROBE_TOL = 1e-9
TLE_TOL = 1e-6


def compute_map(arch: str, size: int, out: str) -> None:
    """In a child process: the check map on ``arch``, saved to ``out`` (.npz)."""
    from taichi_gear.analysis.runner import run_classified
    from taichi_gear.engine.launch import point_array
    from taichi_gear.engine.runtime import current_arch, ensure_taichi
    from taichi_gear.jobs.benchmark import EPS, LOAD, OMEGA
    from taichi_gear.params import ModelParams, Numerics

    ensure_taichi(arch)
    ww, ff = np.meshgrid(np.linspace(*OMEGA, size), np.linspace(*LOAD, size))
    numerics = Numerics()
    points = point_array(ww.ravel(), ff.ravel(), EPS, numerics.x0, numerics.v0)
    t = time.perf_counter()
    classified = run_classified(points, ModelParams(omega=1.0, F=0.1, eps=EPS), numerics, max_hits=0)
    seconds = time.perf_counter() - t
    np.savez(out, code=classified.classification.code.astype(str), kind=classified.classification.kind, tle=classified.classification.tle,
             strobe=classified.raw.strobe[:, -1], seconds=seconds, arch=current_arch())


def throughput(arch: str, max_points: int) -> None:
    """In a child process: Msteps/s per tile size on ``arch``, printed as JSON lines."""
    from taichi_gear.engine.launch import run_points
    from taichi_gear.engine.runtime import ensure_taichi
    from taichi_gear.jobs.benchmark import workload

    ensure_taichi(arch)
    _, _, _, numerics, params = workload(2, 2)
    rng = np.random.default_rng(1)
    n = 1000
    while n <= max_points:
        points = np.column_stack([rng.uniform(0.2, 2.0, n), rng.uniform(0.02, 0.2, n),
                                  np.full(n, 0.25), np.full(n, numerics.x0),
                                  np.full(n, numerics.v0)])
        run_points(points[:8], params, numerics, max_hits=0)  # warm
        t = time.perf_counter()
        run_points(points, params, numerics, max_hits=0)
        seconds = time.perf_counter() - t
        steps = n * (numerics.transient + numerics.record) * numerics.steps_for(1.0)
        print(json.dumps({"points": n, "seconds": seconds, "msteps": steps / seconds / 1e6}),
              flush=True)
        if seconds > 120:
            break
        n *= 10


def child(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "benchmarks.gpu_check", *args],
                          capture_output=True, text=True, check=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arch", default="cuda", choices=("cuda", "vulkan", "cpu"))
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--max-points", type=int, default=1_000_000)
    ap.add_argument("--map", nargs=2, metavar=("ARCH", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--throughput", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.map:
        compute_map(args.map[0], args.size, args.map[1])
        return 0
    if args.throughput:
        throughput(args.arch, args.max_points)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        for arch in ("cpu", args.arch):
            out = str(Path(tmp) / f"{arch}.npz")
            done = child(["--map", arch, out, "--size", str(args.size)])
            if done.returncode != 0:
                print(f"error: the map on {arch} failed:\n{done.stderr[-3000:]}")
                return 1
            results[arch] = dict(np.load(out))
    cpu, gpu = results["cpu"], results[args.arch]
    print(f"{args.size}×{args.size} map, default numerics: CPU ({cpu['arch']}) "
          f"{float(cpu['seconds']):.1f} s, {args.arch} ({gpu['arch']}) {float(gpu['seconds']):.1f} s")
    same_code = float((cpu["code"] == gpu["code"]).mean())
    periodic = (cpu["kind"] == 0) & (gpu["kind"] == 0)
    strobe_err = float(np.abs(cpu["strobe"][periodic] - gpu["strobe"][periodic]).max(initial=0))
    tle_err = float(np.abs(cpu["tle"][periodic] - gpu["tle"][periodic]).max(initial=0))
    ok = same_code >= CODE_AGREEMENT and strobe_err <= STROBE_TOL and tle_err <= TLE_TOL
    print(f"same code at {100 * same_code:.2f}% of the points (need ≥ {100 * CODE_AGREEMENT}%);"
          f" at the {int(periodic.sum())} periodic points strobe within {strobe_err:.1e} "
          f"(need ≤ {STROBE_TOL:g}), TLE within {tle_err:.1e} (need ≤ {TLE_TOL:g}): "
          f"{'PASS' if ok else 'FAIL'}")
    print(f"\nthroughput on {args.arch}, benchmark numerics (200 + 100 periods, 256 steps):")
    print(f"{'points':>9} {'seconds':>9} {'Msteps/s':>10}")
    done = child(["--throughput", "--arch", args.arch, "--max-points", str(args.max_points)])
    for line in done.stdout.splitlines():
        row = json.loads(line)
        print(f"{row['points']:9d} {row['seconds']:9.2f} {row['msteps']:10.1f}")
    if done.returncode != 0:
        print(f"error: the throughput run failed:\n{done.stderr[-3000:]}")
        return 1
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
