"""Benchmark: periodic orbits solved per second by Newton shooting, and a sweep with and
without its continued branches, side by side in one run.

    python -m benchmarks.orbits [--orbits 10000] [--sweep 561] [--repeat 2]

1. Orbits: ``--orbits`` solves of the period-1 orbit (ω spread over [1.95, 2.05]) and of
   the period-3 orbit (ω over [1.757, 1.77]) at F = 0.13, ε = 0.25, each started 1e-3 off
   the orbit, all in one taichi_gear.analysis.orbits.solve_orbits call. It prints the orbits
   solved per second, the share converged and the Newton steps. (The exact starts are found
   first by a short solve at each ω, which is not timed.)
2. Sweep: the README's ω sweep (0.2 … 3, ``--sweep`` points, F = 0.13, ε = 0.25, followed
   up, default numerics), with --no-bifurcations and with its continued branches and
   located bifurcations, in alternation; the median wall times and the table's size.

The kernel is compiled before anything is timed. Times are wall seconds on this machine,
which may be noisy: the ratios within a round are the figures to read.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def orbit_rate(count: int, n: int, omegas: tuple, near: tuple) -> dict:
    from taichi_gear.analysis.orbits import solve_orbits
    from taichi_gear.engine.launch import point_array
    from taichi_gear.params import ModelParams, Numerics

    params, numerics = ModelParams(1.0, 0.13, 0.25), Numerics()
    omega = np.linspace(*omegas, count)
    exact = solve_orbits(point_array(omega, 0.13, 0.25, *near), n, params, numerics)
    ok = exact.converged & (exact.n == n)
    omega, z = omega[ok], exact.strobe[ok, 0]
    starts = z + np.array([1e-3, -1e-3])
    points = point_array(omega, 0.13, 0.25, starts[:, 0], starts[:, 1])
    began = time.perf_counter()
    found = solve_orbits(points, n, params, numerics)
    seconds = time.perf_counter() - began
    return {"n": n, "orbits": int(ok.sum()), "seconds": seconds,
            "per_second": ok.sum() / seconds, "converged": float(found.converged.mean()),
            "iterations": float(found.iterations.mean()),
            "launches": int(found.launches.max())}


def sweep_seconds(points: int, bifurcations: bool) -> tuple[float, int]:
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.sweep import sweep

    began = time.perf_counter()
    s = sweep(Axis("omega", 0.2, 3.0, points), fixed={"F": 0.13, "eps": 0.25},
              bifurcations=bifurcations)
    branches = 0 if s.branches is None else int(np.unique(s.branches["branch"]).size)
    return time.perf_counter() - began, len(s.bifurcations), branches


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orbits", type=int, default=10_000)
    parser.add_argument("--sweep", type=int, default=561)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)

    from taichi_gear.engine.runtime import ensure_taichi

    arch = ensure_taichi("cpu")
    orbit_rate(64, 1, (1.95, 2.05), (0.5534, 0.0315))  # compile, warm the caches
    print(f"Newton shooting, arch {arch}, {os.cpu_count()} CPU threads, "
          f"{args.orbits} orbits each, started 1e-3 off")
    print(f"{'n':>3} {'orbits':>7} {'seconds':>8} {'orbits/s':>9} {'converged':>10} "
          f"{'Newton steps':>13} {'launches':>9}")
    for n, omegas, near in ((1, (1.95, 2.05), (0.5534, 0.0315)),
                            (3, (1.757, 1.77), (1.4786, 0.3821))):
        r = orbit_rate(args.orbits, n, omegas, near)
        print(f"{r['n']:>3} {r['orbits']:>7} {r['seconds']:>8.2f} {r['per_second']:>9.0f} "
              f"{100 * r['converged']:>9.1f}% {r['iterations']:>13.2f} {r['launches']:>9}")
    print(f"\nthe README's omega sweep, {args.sweep} points, followed up, default numerics; "
          f"{args.repeat} rounds")
    rows = {False: [], True: []}
    for _ in range(args.repeat):
        for on in (False, True):
            rows[on].append(sweep_seconds(args.sweep, on))
    for on in (False, True):
        seconds = float(np.median([r[0] for r in rows[on]]))
        what = ("with branches and located bifurcations" if on
                else "simulation only (--no-bifurcations)")
        print(f"  {what:44} {seconds:7.1f} s   {rows[on][-1][1]:4} bifurcations on "
              f"{rows[on][-1][2]} branches")
    ratio = np.median([b[0] / a[0] for a, b in zip(rows[False], rows[True])])
    print(f"  with its branches a sweep takes {ratio:.1f}x as long as its simulation alone")


if __name__ == "__main__":
    main()
