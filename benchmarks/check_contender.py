"""Check one contender against taichi_gear on a small map: python -m benchmarks.check_contender NAME"""

import importlib
import sys
import time
from types import SimpleNamespace

import numpy as np

from benchmarks.workload import workload
from taichi_gear.analysis.classify import classify_run
from taichi_gear.engine.launch import run_points


def main(name: str, n: int = 8, lyapunov: bool = True) -> None:
    points, grid, consts, numerics, params = workload(n, n)
    numerics = numerics.replace(lyapunov=lyapunov)
    module = importlib.import_module(f"benchmarks.contenders.{name}")
    t = time.perf_counter()
    out = module.run(points, grid, consts, numerics.transient, numerics.record, numerics.n_max,
                     lyapunov)
    elapsed = time.perf_counter() - t
    raw = run_points(points, params, numerics, max_hits=0)
    mine = classify_run(SimpleNamespace(**out), points[:, 0], numerics)
    ref = classify_run(raw, points[:, 0], numerics)
    periodic = ref.kind == 0
    same = (mine.code == ref.code)[periodic].mean()
    diff = np.abs(out["strobe"] - raw.strobe)
    print(f"{name}: {elapsed:.2f} s for {len(points)} points (first call, compile included)")
    print(f"  same code at {100 * same:.1f}% of {periodic.sum()} periodic points; "
          f"all points: {100 * (mine.code == ref.code).mean():.1f}%")
    print(f"  strobe |diff|: median {np.nanmedian(diff):.1e}, periodic max "
          f"{np.nanmax(diff[periodic]):.1e}")
    if lyapunov:
        print(f"  TLE |diff| at periodic points: {np.nanmax(np.abs(mine.tle - ref.tle)[periodic]):.1e}")


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:3]))
