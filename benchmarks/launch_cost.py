"""Benchmark: the cost of one short kernel launch, the unit of Newton shooting, branch
continuation and curve tracing (each corrector iteration is one launch of one pass).

    python -m benchmarks.launch_cost [--repeat 200]

One pass (one mesh period, 512 steps) of 1 and of 64 points, launched ``--repeat``
times after a first launch that compiles; prints the median of five blocks, in ms per
launch. The fixed cost of a launch (building the argument pack, binding its arrays) is
the 1-point figure less the kernel's own run time, which is tiny for one point.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def launch_ms(points: int, repeat: int) -> float:
    from taichi_gear.engine.launch import point_array, run_passes
    from taichi_gear.mesh.presets import mesh_tables
    from taichi_gear.params import ModelParams, Numerics

    params, numerics = ModelParams(1.9, 0.13, 0.25), Numerics(steps_per_period=512)
    rows = np.repeat(point_array(1.9, 0.13, 0.25, 0.5, 0.03), points, axis=0)
    tables = mesh_tables(params)
    run_passes(rows, params, numerics, 1, tables=tables, max_hits=1)
    blocks = []
    for _ in range(5):
        began = time.perf_counter()
        for _ in range(repeat // 5):
            run_passes(rows, params, numerics, 1, tables=tables, max_hits=1)
        blocks.append((time.perf_counter() - began) / (repeat // 5) * 1e3)
    return statistics.median(blocks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    for points in (1, 64):
        print(f"one pass of {points:2d} point(s): {launch_ms(points, args.repeat):6.2f} ms "
              "per launch")


if __name__ == "__main__":
    main()
