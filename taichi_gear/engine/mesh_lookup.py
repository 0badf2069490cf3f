"""Mesh lookups: the stage tables of :mod:`taichi_gear.mesh.tables`, read per step.

The host samples every table at the start, middle and end of each zone-aligned step (the
RK4 stage nodes); a step's values are read here, with the branch's stiffness, friction
factor and damping picked per lane. A compile-time specialisation for piecewise-constant
tables (``k.variant.constant_tables``) reads one value per quantity per step.

Every func takes the kernel view ``k`` (contract.KernelView) for the table ``k.run.stage``.
"""

import math

import taichi as ti

from taichi_gear.conventions import BRANCH_BACK
from taichi_gear.mesh.tables import STAGE_QUANTITIES

from .lanes import f64, lanes_like

#: Rows of the stage table, named by the tables' STAGE_QUANTITIES.
(Q_COS, Q_K_DRIVE, Q_K_BACK, Q_D, Q_H_DRIVE, Q_H_BACK, Q_XI_DRIVE,
 Q_XI_BACK) = (STAGE_QUANTITIES.index(name) for name in (
     "cos", "k_drive", "k_back", "D", "h_drive", "h_back", "xi_drive", "xi_back"))
#: Nodes of a step: its start, middle and end.
NODE_START, NODE_MIDDLE, NODE_END = range(3)
STEP_ROW = len(STAGE_QUANTITIES) * 3  # values per step in the flat stage table (stage_value)
#: Rows of a mesh-values matrix (one column per lane): what mesh_node and mesh_at return.
MESH_VALUES = ("cos", "k", "D", "h", "xi")
M_COS, M_K, M_D, M_H, M_XI = range(len(MESH_VALUES))
TWO_PI = 2.0 * math.pi


@ti.func
def mesh_pack(c, k, d, h, xi):
    """A mesh-values matrix (rows M_COS … M_XI, one column per lane)."""
    return ti.Matrix.rows([c, k, d, h, xi])


@ti.func
def mesh_row(m, q: ti.template()):
    """Row q (M_COS … M_XI) of a mesh-values matrix, as a lane vector."""
    return ti.Vector([m[q, lane] for lane in ti.static(range(m.m))], dt=f64)


@ti.func
def mesh_select(mask, a, b):
    """Lane-wise choice between two mesh-values matrices: a where mask, else b."""
    return ti.select(ti.Matrix.rows([mask, mask, mask, mask, mask]), a, b)


@ti.func
def stage_value(k: ti.template(), q, j, i):
    """Quantity q (Q_COS … Q_XI_BACK) at stage node i (NODE_*) of step j.

    The table is one flat array, step-major ([j, q, i]): the index is j·STEP_ROW plus a
    constant, so a step's 24 values sit side by side and their addresses cost one multiply
    (an (8, S, 3) ndarray would cost two runtime-shape multiplies per value)."""
    return k.run.stage[j * STEP_ROW + q * 3 + i]


@ti.func
def table_value(k: ti.template(), q: ti.template(), j, i):
    """``stage_value``, reading node 0 for every node of a piecewise-constant table (all
    but the forcing cosine are constant over a zone-aligned step then)."""
    value = 0.0
    if ti.static(k.variant.constant_tables and q != Q_COS):
        value = stage_value(k, q, j, 0)
    else:
        value = stage_value(k, q, j, i)
    return value


@ti.func
def quadratic(y0, ym, y1, theta):
    """Quadratic through (0, y0), (1/2, ym), (1, y1), at theta. Written in the differences
    from y0, so that three equal values give exactly that value: then reading a constant
    table once per step (``constant_tables``) changes no bit."""
    dm, d1 = ym - y0, y1 - y0
    return y0 + theta * (4.0 * dm - d1) + theta * theta * (2.0 * d1 - 4.0 * dm)


@ti.func
def stage_nodes(k: ti.template(), q, j):
    """Quantity q at the start, middle and end of step j."""
    return stage_value(k, q, j, 0), stage_value(k, q, j, 1), stage_value(k, q, j, 2)


@ti.func
def half_backlash_at(k: ti.template(), j, theta):
    """D at fraction theta of step j, from its three stage nodes (with constant tables
    the value of the step: the quadratic through three equal values is that value, bit for
    bit)."""
    if ti.static(k.variant.constant_tables):
        return stage_value(k, Q_D, j, 0)
    d0, dm, d1 = stage_nodes(k, Q_D, j)
    return quadratic(d0, dm, d1, theta)


@ti.func
def branch_nodes(k: ti.template(), q_drive: ti.template(), q_back: ti.template(), j, back):
    """The three nodes of the drive- or back-side quantity, picked per lane (mask back)."""
    return (ti.select(back, stage_value(k, q_back, j, 0), stage_value(k, q_drive, j, 0)),
            ti.select(back, stage_value(k, q_back, j, 1), stage_value(k, q_drive, j, 1)),
            ti.select(back, stage_value(k, q_back, j, 2), stage_value(k, q_drive, j, 2)))


@ti.func
def branch_quadratic(k: ti.template(), q_drive: ti.template(), q_back: ti.template(), j,
                     back, theta):
    """The branch's quantity at fraction theta of step j (per lane)."""
    if ti.static(k.variant.constant_tables):
        return ti.select(back, stage_value(k, q_back, j, 0), stage_value(k, q_drive, j, 0))
    y0, ym, y1 = branch_nodes(k, q_drive, q_back, j, back)
    return quadratic(y0, ym, y1, theta)


@ti.func
def branch_values(k: ti.template(), j, theta, branch):
    """(k, h, ξ) of each lane's ``branch`` at fraction ``theta`` of step ``j``."""
    back = branch == BRANCH_BACK
    return (branch_quadratic(k, Q_K_DRIVE, Q_K_BACK, j, back, theta),
            branch_quadratic(k, Q_H_DRIVE, Q_H_BACK, j, back, theta),
            branch_quadratic(k, Q_XI_DRIVE, Q_XI_BACK, j, back, theta))


@ti.func
def mesh_at(k: ti.template(), step: ti.template(), theta, branch):
    """(cos ωt, k, D, h, ξ) of each lane's ``branch`` at fraction ``theta`` (a lane vector)
    of the grid step, as a mesh-values matrix.

    Tables come from the three stage samples of the step (exact for piecewise-constant
    tables, third order for smooth ones); the forcing cosine is evaluated exactly.
    """
    c = ti.cos(TWO_PI * (step.phase0 + theta * step.dphi))
    # a lane vector even where D is one number for the step (0 + D is D: D > 0)
    d = lanes_like(theta, 0.0) + half_backlash_at(k, step.j, theta)
    stiffness, h, xi = branch_values(k, step.j, theta, branch)
    return mesh_pack(c, stiffness, d, h, xi)


@ti.func
def mesh_rebranch(k: ti.template(), m, j, theta, branch):
    """The mesh values m at fraction theta of step j, for another ``branch``: the same
    cos ωt and D (the same numbers ``mesh_at`` gives), that branch's k, h, ξ."""
    stiffness, h, xi = branch_values(k, j, theta, branch)
    return mesh_pack(mesh_row(m, M_COS), stiffness, mesh_row(m, M_D), h, xi)


@ti.func
def mesh_node(k: ti.template(), j, i, branch):
    """(cos ωt, k, D, h, ξ) of each lane's ``branch`` at stage node i (NODE_*) of step j,
    as a mesh-values matrix."""
    back = branch == BRANCH_BACK
    c = lanes_like(branch, table_value(k, Q_COS, j, i))
    stiffness = ti.select(back, table_value(k, Q_K_BACK, j, i), table_value(k, Q_K_DRIVE, j, i))
    d = lanes_like(branch, table_value(k, Q_D, j, i))
    h = ti.select(back, table_value(k, Q_H_BACK, j, i), table_value(k, Q_H_DRIVE, j, i))
    xi = ti.select(back, table_value(k, Q_XI_BACK, j, i), table_value(k, Q_XI_DRIVE, j, i))
    return mesh_pack(c, stiffness, d, h, xi)


@ti.func
def half_backlash_rate(k: ti.template(), j, theta, step_dt):
    """dD/dt at fraction ``theta`` of step ``j`` (zero for piecewise-constant D)."""
    if ti.static(k.variant.constant_tables):
        return lanes_like(step_dt, 0.0)
    d0, dm, d1 = stage_nodes(k, Q_D, j)
    return ((4.0 * (dm - d0) - (d1 - d0))
            + 2.0 * theta * (2.0 * (d1 - d0) - 4.0 * (dm - d0))) / step_dt
