"""Benchmark: a basin of attraction's initial states per second, beside the default map's
points per second, in one run (the basin row of the benchmark).

    python -m benchmarks.basins [--side 64] [--repeat 3]

1. Basin: ``--side``² initial states (x0, v0) in [-1.5, 1.5]² at the bistable point
   (ω, F, ε) = (2.0, 0.1, 0.2), default numerics (500 + 100 mesh periods), with its
   attractors identified (Newton shooting of each) and its measures.
2. Map: the default-numerics ω × F map of the same number of points (ω 0.2 … 2.0, F 0.02 …
   0.2, ε = 0.25), as `taichi-gear map --x omega:0.2:2.0:64 --y F:0.02:0.2:64 --eps 0.25`.

Both in the library, without files, the kernel compiled first, in alternation; the medians
of ``--repeat`` rounds. A basin's points all share ω (so a basin's blocks of lanes are
uniform, and its steps per period are those of ω = 2: 256), while the map's ω runs down
to 0.2 (up to 768 steps per period): the ratio says what that is worth, and the time its
identification of attractors takes is printed apart.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    from taichi_gear.axes import Axis
    from taichi_gear.engine.runtime import ensure_taichi
    from taichi_gear.jobs.maps import behaviour_map, map_basin

    arch = ensure_taichi()
    side = args.side
    grid = (Axis("x0", -1.5, 1.5, side), Axis("v0", -1.5, 1.5, side))
    plane = (Axis("omega", 0.2, 2.0, side), Axis("F", 0.02, 0.2, side))
    point = {"omega": 2.0, "F": 0.1, "eps": 0.2}

    def basin():
        return behaviour_map(*grid, fixed=point)

    def plane_map():
        return behaviour_map(*plane, fixed={"eps": 0.25})

    behaviour_map(Axis("x0", -1, 1, 2), Axis("v0", -1, 1, 2), fixed=point)  # compile
    times = {"basin": [], "map": [], "identify": []}
    last = None
    for _ in range(args.repeat):
        began = time.perf_counter()
        last = basin()
        times["basin"].append(time.perf_counter() - began)
        began = time.perf_counter()
        map_basin(last, last.basin.safe_states)
        times["identify"].append(time.perf_counter() - began)
        began = time.perf_counter()
        plane_map()
        times["map"].append(time.perf_counter() - began)
    points = side * side
    basin_s, map_s, ident_s = (float(np.median(times[k])) for k in ("basin", "map", "identify"))
    print(f"backend {arch}; {side}×{side} points each, default numerics, median of "
          f"{args.repeat} rounds")
    print(f"basin at (2.0, 0.1, 0.2): {points / basin_s:8.0f} initial states/s ({basin_s:.2f} s, "
          f"with the identification of its {len(last.basin.attractors)} attractors: "
          f"{ident_s:.2f} s alone)")
    print(f"ω×F map, ε = 0.25:        {points / map_s:8.0f} points/s ({map_s:.2f} s)")
    print(f"basin / map:              {map_s / basin_s:8.2f}×")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
