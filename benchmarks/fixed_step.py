"""Fixed-step RK4 schemes, for comparison with the engine (benchmarks only).

Two replacements for the engine's grid step (``contract.Variant.scheme``), run by the
engine's own kernel loop, buffers and recording:

* ``FixedStep``: RK4 as most studies do it: the branch taken from each stage's own x, no
  event location, section crossings counted at the grid points;
* ``BareStepping``: the same RK4 steps without any recording: the limit proxy that prices
  event location and recording.

Both step in all lanes of a block at once, with the lane masks of the engine.
``run_fixed_step`` runs them through ``launch.run_points``.
"""


import numpy as np
import taichi as ti

from taichi_gear.engine.contract import N_LINES
from taichi_gear.engine.integrate import rk4_sum
from taichi_gear.engine.lanes import lanes_like
from taichi_gear.engine.launch import RawRun, run_points
from taichi_gear.engine.mesh_lookup import (
    NODE_END,
    NODE_MIDDLE,
    NODE_START,
    Q_D,
    mesh_node,
    table_value,
)
from taichi_gear.engine.model import (
    acceleration,
    contact_branch,
    contact_state,
    jacobian_times,
    tangent_jacobian,
)
from taichi_gear.engine.record import (
    enter_states,
    record_crossing,
    section_level,
    side_of,
    with_side,
)


@ti.func
def stage_branch_mesh(k: ti.template(), x, j, node):
    """The branch of x at stage node ``node`` of step j, and the mesh values there."""
    b = contact_branch(x, table_value(k, Q_D, j, node))
    return b, mesh_node(k, j, node, b)


@ti.func
def stage_acceleration(s: ti.template(), k: ti.template(), x, v, j, node):
    b, m = stage_branch_mesh(k, x, j, node)
    return acceleration(x, v, m, b, s.F, s.eps_omega2, k.run.free_damping)


@ti.func
def fixed_step(s: ti.template(), k: ti.template(), j, h):
    """RK4 step from the block's (x, v) with the branch taken from each stage's own x.

    Returns (x, v) at the step end and the positions x of stages 2, 3, 4."""
    x, v = s.x, s.v
    k1x = v
    k1v = stage_acceleration(s, k, x, v, j, NODE_START)
    x2 = x + 0.5 * h * k1x
    k2x = v + 0.5 * h * k1v
    k2v = stage_acceleration(s, k, x2, k2x, j, NODE_MIDDLE)
    x3 = x + 0.5 * h * k2x
    k3x = v + 0.5 * h * k2v
    k3v = stage_acceleration(s, k, x3, k3x, j, NODE_MIDDLE)
    x4 = x + h * k3x
    k4x = v + h * k3v
    k4v = stage_acceleration(s, k, x4, k4x, j, NODE_END)
    return rk4_sum(x, h, k1x, k2x, k3x, k4x), rk4_sum(v, h, k1v, k2v, k3v, k4v), x2, x3, x4


@ti.func
def stage_jacobian(k: ti.template(), x, j, node):
    b, m = stage_branch_mesh(k, x, j, node)
    return tangent_jacobian(m, b, k.run.free_damping)


@ti.func
def fixed_step_tangent(s: ti.template(), k: ti.template(), mask, x2, x3, x4, j, h):
    """The tangent RK4 step of ``fixed_step`` from its stage positions: the Jacobians of
    the stage branches, no saltation (what a fixed-step code linearises)."""
    p00, p01, p10, p11 = s.phi00, s.phi01, s.phi10, s.phi11
    j0 = stage_jacobian(k, s.x, j, NODE_START)
    a00, a01, a10, a11 = jacobian_times(j0[0], j0[1], p00, p01, p10, p11)
    j2 = stage_jacobian(k, x2, j, NODE_MIDDLE)
    b00, b01, b10, b11 = jacobian_times(j2[0], j2[1], p00 + 0.5 * h * a00, p01 + 0.5 * h * a01,
                                        p10 + 0.5 * h * a10, p11 + 0.5 * h * a11)
    j3 = stage_jacobian(k, x3, j, NODE_MIDDLE)
    c00, c01, c10, c11 = jacobian_times(j3[0], j3[1], p00 + 0.5 * h * b00, p01 + 0.5 * h * b01,
                                        p10 + 0.5 * h * b10, p11 + 0.5 * h * b11)
    j4 = stage_jacobian(k, x4, j, NODE_END)
    d00, d01, d10, d11 = jacobian_times(j4[0], j4[1], p00 + h * c00, p01 + h * c01,
                                        p10 + h * c10, p11 + h * c11)
    s.phi00 = ti.select(mask, rk4_sum(p00, h, a00, b00, c00, d00), p00)
    s.phi01 = ti.select(mask, rk4_sum(p01, h, a01, b01, c01, d01), p01)
    s.phi10 = ti.select(mask, rk4_sum(p10, h, a10, b10, c10, d10), p10)
    s.phi11 = ti.select(mask, rk4_sum(p11, h, a11, b11, c11, d11), p11)


@ti.func
def record_grid_crossings(s: ti.template(), k: ti.template(), step: ti.template(), xb, vb,
                          live):
    """The fixed-step scheme's sections: the branch and state at the step's end, and the
    section lines whose side changed between grid points, at the step end's phase."""
    j = step.j
    s.branch = ti.select(live, contact_branch(xb, table_value(k, Q_D, j, NODE_END)), s.branch)
    enter_states(s, k, contact_state(step.zone, s.branch), step.zone, live)
    for line in range(N_LINES):
        side_b = ti.select(xb >= section_level(line, k), 1, -1)
        crossing = live & (side_b != side_of(s.sides, line))
        if s.recording and any(crossing != 0):
            s.flags |= record_crossing(s, k, crossing, line,
                                       lanes_like(xb, step.phase0 + step.dphi), vb, side_b)
        s.sides = ti.select(live, with_side(s.sides, line, side_b), s.sides)


@ti.func
def grid_fixed_step(s: ti.template(), k: ti.template(), step: ti.template(),
                    recording: ti.template()):
    live = s.alive
    xb, vb, x2, x3, x4 = fixed_step(s, k, step.j, step.dt)
    if ti.static(k.variant.lyapunov):
        fixed_step_tangent(s, k, live, x2, x3, x4, step.j, step.dt)
    if ti.static(recording):
        record_grid_crossings(s, k, step, xb, vb, live)
    s.x = ti.select(live, xb, s.x)
    s.v = ti.select(live, vb, s.v)


@ti.func
def any_alive(s: ti.template()):
    """Taichi's ``any``: for the bare stepping 4× as fast as the engine's ``any_lane``
    (0.76 → 0.19 s on the 32×32 benchmark map with Lyapunov on)."""
    return any(s.alive != 0)


class FixedStep:
    """Fixed-step RK4, sections at grid points."""

    @staticmethod
    @ti.func
    def grid_step(s: ti.template(), k: ti.template(), step: ti.template()):
        grid_fixed_step(s, k, step, True)

    any_alive = staticmethod(any_alive)


class BareStepping:
    """Fixed-step RK4, nothing recorded."""

    @staticmethod
    @ti.func
    def grid_step(s: ti.template(), k: ti.template(), step: ti.template()):
        grid_fixed_step(s, k, step, False)

    any_alive = staticmethod(any_alive)


def run_fixed_step(points: np.ndarray, params, numerics, *, max_hits: int = 0,
                   bare: bool = False, lanes: int | None = None) -> RawRun:
    """``run_points`` with a fixed-step scheme in place of the engine's grid step."""
    return run_points(points, params, numerics, max_hits=max_hits, lanes=lanes,
                      scheme=BareStepping if bare else FixedStep)
