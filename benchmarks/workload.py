"""The benchmark workload and the interface every contender implements.

Workload: a 64×64 ω×F map, ω ∈ [0.2, 2.0], F ∈ [0.02, 0.2], ε = 0.25,
200 transient + 100 recorded mesh periods, 256 RK4 steps per period, five-state model,
piecewise preset; Lyapunov on and off.

A contender is a function

    run(points, grid, consts, transient, record, n_max, lyapunov) -> dict

implementing the algorithm of taichi_gear/engine/ (`kernel.integrate_points`) exactly: the same
zone-aligned step grid (given), the same contact-event location (Hermite interpolant,
Illinois regula falsi, one Newton step on the RK4 solution), the same section counting and
the same tangent dynamics with saltation. Inputs:

    points  (P, 5) float64: ω, F, ε, x0, v0
    grid    taichi_gear.mesh.tables.StepGrid: stage (8, S, 3), dphi (S,), phase0 (S,), zone (S,)
    consts  dict: free_damping, line_single (Ds), line_double (Dd), divergence_limit

Output dict of NumPy arrays (what taichi_gear.analysis.classify.classify reads):

    strobe     (P, record, 2)  x, v at the ends of the recorded periods
    counts     (P, 8) int32    counters (kernel.N_COUNTERS)
    counts_at  (P, n_max, 8)   counters at the window starts
    tle        (P,)            finite-time TLE (NaN without Lyapunov)
    monodromy  (P, n_max, 2, 2) per-period tangent maps of the last n_max periods
    status     (P,) int32
"""

from taichi_gear.jobs.benchmark import workload  # noqa: F401  (the single definition)
