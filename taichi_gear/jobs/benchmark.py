"""The benchmark workload, and taichi_gear's own throughput on it (``taichi-gear bench``).

Workload: a size×size ω×F map, ω ∈ [0.2, 2.0], F ∈ [0.02, 0.2], ε = 0.25, 200 transient +
100 recorded mesh periods, 256 RK4 steps per period, five-state model, piecewise preset
(the exact integrator's rows run the same map with integrator=exact).
The comparison with NumPy, Numba and C implementations of the same algorithm lives in the
repository's benchmarks/ folder (``python -m benchmarks.bench``).
"""

from __future__ import annotations

import os
import time

import numpy as np

from taichi_gear.engine.launch import point_array, run_points
from taichi_gear.mesh.presets import mesh_tables
from taichi_gear.mesh.tables import build_step_grid
from taichi_gear.params import ModelParams, Numerics
from taichi_gear.planning import bytes_per_point, check_resources

OMEGA = (0.2, 2.0)
LOAD = (0.02, 0.2)
EPS = 0.25
TRANSIENT = 200
RECORD = 100
STEPS = 256


def workload(n_omega: int = 64, n_load: int = 64, preset: str = "piecewise"):
    """(points, grid, consts, numerics, params) of the benchmark map."""
    omega = np.linspace(*OMEGA, n_omega)
    load = np.linspace(*LOAD, n_load)
    ww, ff = np.meshgrid(omega, load)
    numerics = Numerics(steps_per_period=STEPS, transient=TRANSIENT, record=RECORD,
                        integrator="rk4")
    params = ModelParams(omega=1.0, F=0.1, eps=EPS, preset=preset)
    tables = mesh_tables(params)
    grid = build_step_grid(tables, STEPS)
    consts = {"free_damping": tables.free_damping, "line_single": params.Ds,
              "line_double": params.Dd, "divergence_limit": numerics.divergence_limit}
    points = point_array(ww.ravel(), ff.ravel(), EPS, numerics.x0, numerics.v0)
    return points, grid, consts, numerics, params


def throughput(size: int = 64, arch: str | None = None,
               max_memory_gib: float | None = None) -> list[dict]:
    """Run the workload with and without Lyapunov; the rates (the comparison with bare
    stepping and the other implementations is benchmarks/bench.py's). A workload larger
    than ``max_memory_gib`` (default: half of the memory available) is refused first."""
    from taichi_gear.engine.runtime import ensure_taichi

    numerics = Numerics(steps_per_period=STEPS, transient=TRANSIENT, record=RECORD)
    # one launch of every point: its buffers, the point array and the grids, at once
    check_resources(f"the {size}×{size} benchmark map",
                    size * size * (bytes_per_point(numerics, 0) + 8 * 8), 0,
                    max_memory_gib=max_memory_gib)
    ensure_taichi(arch)

    points, _, _, numerics, params = workload(size, size)
    rows = []
    for integrator in ("rk4", "exact"):
        for lyapunov in (True, False):
            num = numerics.replace(lyapunov=lyapunov, integrator=integrator)
            run_points(points[:2], params, num, max_hits=0)  # compile, or load the cache
            t = time.perf_counter()
            raw = run_points(points, params, num, max_hits=0)
            seconds = time.perf_counter() - t
            periods = points.shape[0] * (num.transient + num.record)
            rows.append({"integrator": integrator, "lyapunov": lyapunov, "seconds": seconds,
                         "points_per_s": points.shape[0] / seconds,
                         "evaluations_per_period": float(raw.work.sum()) / periods})
    return rows


def report(rows: list[dict], size: int, arch: str) -> str:
    """The rows of :func:`throughput` as ``taichi-gear bench`` prints them."""
    lines = [(f"{size}×{size} ω×F map, {TRANSIENT} + {RECORD} mesh periods (RK4: {STEPS} "
              f"steps per period); arch {arch}, {os.cpu_count()} CPU threads")]
    for row in rows:
        work = (f"  {row['evaluations_per_period']:5.1f} closed-form evaluations a period"
                if row["integrator"] == "exact" else "")
        lines.append(f"  {row['integrator']:5}  Lyapunov {'on ' if row['lyapunov'] else 'off'}  "
                     f"{row['seconds']:7.2f} s  {row['points_per_s']:9.0f} points/s{work}")
    lines.append("for bare stepping, NumPy, Numba and C side by side: python -m benchmarks.bench "
                 "(in the repository)")
    return "\n".join(lines)
