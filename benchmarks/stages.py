"""Benchmark: a map in stages against the same map with --fixed-transient, in one run, and
the codes of both against a long fixed transient.

    python -m benchmarks.stages [--side 64] [--repeat 2] [--long 3000] [--preset piecewise]

The map is the default-numerics ω × F map of the issue (ω 0.2 … 2.0, F 0.02 … 0.2, ε =
0.25, ``--side``² points: `taichi-gear map --x omega:0.2:2.0:64 --y F:0.02:0.2:64 --eps
0.25`), run staged and fixed in alternation (``--repeat`` rounds, medians), in the
library, without files, the kernel compiled first. It prints the points per second of
each, their ratio, the mean mesh periods run per point and the share settled early; then
the agreement of each with a fixed run of ``--long`` transient periods (0: skip), the
number of unresolved points of each, and where the staged map's codes differ from the
fixed one's.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--long", type=int, default=3000)
    parser.add_argument("--preset", default="piecewise")
    args = parser.parse_args(argv)

    from taichi_gear.axes import Axis
    from taichi_gear.engine.runtime import ensure_taichi
    from taichi_gear.jobs.maps import behaviour_map
    from taichi_gear.params import Numerics

    arch = ensure_taichi()
    x, y = Axis("omega", 0.2, 2.0, args.side), Axis("F", 0.02, 0.2, args.side)
    common = {"fixed": {"eps": 0.25}, "preset": args.preset}
    small = (Axis("omega", 0.2, 2.0, 4), Axis("F", 0.02, 0.2, 2))
    for fixed in (True, False):  # compile every variant first
        behaviour_map(*small, **common, fixed_transient=fixed)
    times = {True: [], False: []}
    maps = {}
    for _ in range(args.repeat):
        for fixed in (True, False):
            began = time.perf_counter()
            maps[fixed] = behaviour_map(x, y, **common, fixed_transient=fixed)
            times[fixed].append(time.perf_counter() - began)
    points = x.num * y.num
    rate = {k: points / float(np.median(v)) for k, v in times.items()}
    staged, fixed = maps[False], maps[True]
    print(f"backend {arch}; {args.side}×{args.side} ω×F map, ε = 0.25, {args.preset} preset, "
          f"default numerics; medians of {args.repeat} rounds")
    print(f"--fixed-transient: {rate[True]:8.0f} points/s, {fixed.periods_run.mean():6.1f} "
          f"periods a point")
    print(f"staged:            {rate[False]:8.0f} points/s, {staged.periods_run.mean():6.1f} "
          f"periods a point, {100 * (staged.settled == 1).mean():.1f}% settled early")
    print(f"staged / fixed:    {rate[False] / rate[True]:8.2f}×")
    kinds = {name: m.kind for name, m in (("fixed", fixed), ("staged", staged))}
    for name, kind in kinds.items():
        shares = [f"{(kind == k).mean() * 100:.1f}% {label}"
                  for k, label in ((0, "periodic"), (1, "chaos"), (2, "unresolved"))]
        print(f"  {name:7} {', '.join(shares)}")
    same = staged.codes() == fixed.codes()
    print(f"codes staged = fixed at {100 * same.mean():.2f}% of the points "
          f"({int((~same).sum())} differ; of those settled early: "
          f"{int((~same & (staged.settled == 1)).sum())})")
    if args.long:
        long = behaviour_map(x, y, **common, fixed_transient=True,
                             numerics=Numerics(transient=args.long))
        truth = long.codes()
        print(f"against a fixed transient of {args.long} periods: fixed agrees at "
              f"{100 * (fixed.codes() == truth).mean():.2f}%, staged at "
              f"{100 * (staged.codes() == truth).mean():.2f}% "
              f"({100 * (long.kind == 2).mean():.1f}% unresolved there)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
