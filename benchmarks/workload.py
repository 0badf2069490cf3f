"""The benchmark workload and the interface every contender implements.

Workload (issue: performance): a 64×64 ω×F map, ω ∈ [0.2, 2.0], F ∈ [0.02, 0.2], ε = 0.25,
200 transient + 100 recorded mesh periods, 256 RK4 steps per period, five-state model,
piecewise preset; Lyapunov on and off.

A contender is a function

    run(points, grid, consts, transient, record, n_max, lyapunov) -> dict

implementing the algorithm of taichi_gear/kernel.py (`integrate_points`) exactly: the same
zone-aligned step grid (given), the same contact-event location (Hermite interpolant,
Illinois regula falsi, one Newton step on the RK4 solution), the same section counting and
the same tangent dynamics with saltation. Inputs:

    points  (P, 5) float64: ω, F, ε, x0, v0
    grid    taichi_gear.tables.StepGrid: stage (8, S, 3), dphi (S,), phase0 (S,), zone (S,)
    consts  dict: free_damping, line_single (Ds), line_double (Dd), divergence_limit

Output dict of NumPy arrays (what taichi_gear.classify.classify reads):

    strobe     (P, record, 2)  x, v at the ends of the recorded periods
    counts     (P, 8) int32    counters (kernel.N_COUNTERS)
    counts_at  (P, n_max, 8)   counters at the window starts
    tle        (P,)            finite-time TLE (NaN without Lyapunov)
    monodromy  (P, n_max, 2, 2) per-period tangent maps of the last n_max periods
    status     (P,) int32
"""

from __future__ import annotations

import numpy as np

from taichi_gear.integrate import point_array
from taichi_gear.params import ModelParams, Numerics
from taichi_gear.tables import build_step_grid, mesh_tables

OMEGA = (0.2, 2.0)
LOAD = (0.02, 0.2)
EPS = 0.25
TRANSIENT = 200
RECORD = 100
STEPS = 256
N_MAX = 32


def workload(n_omega: int = 64, n_load: int = 64):
    """(points, grid, consts, numerics) of the benchmark map."""
    omega = np.linspace(*OMEGA, n_omega)
    load = np.linspace(*LOAD, n_load)
    ww, ff = np.meshgrid(omega, load)
    numerics = Numerics(steps_per_period=STEPS, transient=TRANSIENT, record=RECORD, n_max=N_MAX)
    params = ModelParams(omega=1.0, F=0.1, eps=EPS)
    tables = mesh_tables(params)
    grid = build_step_grid(tables, STEPS)
    consts = {"free_damping": tables.free_damping, "line_single": params.Ds,
              "line_double": params.Dd, "divergence_limit": numerics.divergence_limit}
    points = point_array(ww.ravel(), ff.ravel(), EPS, numerics.x0, numerics.v0)
    return points, grid, consts, numerics, params
