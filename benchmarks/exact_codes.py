"""Codes of the exact integrator against RK4 on a default map, and who is right where they
differ.

    python -m benchmarks.exact_codes [--size 64] [--sample 10] [--periods 3000]

Runs the default map (ω ∈ [0.2, 2], F ∈ [0.02, 0.2], ε = 0.25, default numerics: staged,
Lyapunov on) with ``--integrator exact`` and ``rk4``, prints the share of cells whose code
differs, and for a sample of those cells runs the independent reference integrator
(tests/reference.py, DOP853 at rtol 1e-11) from the same initial state for ``--periods``
mesh periods, classifies its last periods and says which path it agrees with.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def reference_code(omega, F, eps, periods, record=200):
    """The code of the reference's motion after ``periods`` mesh periods from (1, 0): the
    period of its last ``record`` strobe points, and its crossings towards the back side
    per period over whole periods."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from reference import reference_orbit

    from taichi_gear.params import Numerics

    run = reference_orbit(omega, F, eps, x0=1.0, v0=0.0, n_periods=periods, rtol=1e-11,
                          atol=1e-12)
    strobe = run["strobe"][-record:]
    tol = Numerics().period_tol
    for n in range(1, 33):
        if np.all(np.abs(strobe[n:] - strobe[:-n]) < tol):
            T = 2 * np.pi / omega
            start = (periods - (record // n) * n) * T
            counts = [int(np.sum((c["t"] >= start) & (c["direction"] < 0)))
                      for c in (run["crossings"][s] for s in "pqrs")]
            windows = record // n
            return f"{n}-" + "-".join(str(round(c / windows)) for c in counts)
    return "aperiodic"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--sample", type=int, default=10)
    ap.add_argument("--periods", type=int, default=3000)
    args = ap.parse_args(argv)
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map

    maps = {}
    for integrator in ("exact", "rk4"):
        t = time.perf_counter()
        maps[integrator] = behaviour_map(Axis("omega", 0.2, 2.0, args.size),
                                         Axis("F", 0.02, 0.2, args.size),
                                         fixed={"eps": 0.25}, integrator=integrator)
        print(f"{integrator:5}: {time.perf_counter() - t:6.1f} s")
    exact, rk4 = (maps[i].codes() for i in ("exact", "rk4"))
    differ = np.argwhere(exact != rk4)
    print(f"{len(differ)} of {exact.size} cells ({100 * len(differ) / exact.size:.1f}%) differ "
          "in code between the exact and the RK4 path")
    rng = np.random.default_rng(0)
    pick = differ[rng.choice(len(differ), size=min(args.sample, len(differ)), replace=False)]
    votes = {"exact": 0, "rk4": 0, "neither": 0}
    omega, F = maps["exact"].x.values, maps["exact"].y.values
    for iy, ix in pick:
        ref = reference_code(float(omega[ix]), float(F[iy]), 0.25, args.periods)
        a, b = exact[iy, ix], rk4[iy, ix]
        who = "exact" if ref == a else "rk4" if ref == b else "neither"
        votes[who] += 1
        print(f"  ω = {omega[ix]:.4f}, F = {F[iy]:.4f}: exact {a}, rk4 {b}, "
              f"reference ({args.periods} periods) {ref} -> {who}")
    print(f"the reference agrees with: exact {votes['exact']}, rk4 {votes['rk4']}, "
          f"neither {votes['neither']} (of {len(pick)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
