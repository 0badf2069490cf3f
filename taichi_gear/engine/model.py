"""The model: the right-hand side of MODEL.md eq. 20–30 on one smooth branch, per lane.

``m`` is a mesh-values matrix of :mod:`.mesh_lookup` (cos ωt, k, D, h, ξ per lane).
"""

import taichi as ti

from taichi_gear.conventions import (
    BRANCH_BACK,
    BRANCH_DRIVE,
    BRANCH_FREE,
    STATE_DISENGAGED,
    STATE_DOUBLE_BACK,
    STATE_DOUBLE_DRIVE,
    STATE_SINGLE_BACK,
    STATE_SINGLE_DRIVE,
    ZONE_SINGLE,
)

from .mesh_lookup import M_COS, M_D, M_H, M_K, M_XI, mesh_row


@ti.func
def contact_branch(x, half_backlash):
    """Branch of MODEL.md §2 for displacement x: drive (x ≥ D), back (x ≤ −D), else free."""
    return ti.select(x >= half_backlash, BRANCH_DRIVE,
                     ti.select(x <= -half_backlash, BRANCH_BACK, BRANCH_FREE))


@ti.func
def contact_state(zone, branch):
    """The meshing state of MODEL.md §3 (conventions.STATE_*) on ``branch`` in ``zone``."""
    drive_state = ti.select(zone == ZONE_SINGLE, STATE_SINGLE_DRIVE, STATE_DOUBLE_DRIVE)
    back_state = ti.select(zone == ZONE_SINGLE, STATE_SINGLE_BACK, STATE_DOUBLE_BACK)
    return ti.select(branch == BRANCH_DRIVE, drive_state,
                     ti.select(branch == BRANCH_BACK, back_state, STATE_DISENGAGED))


@ti.func
def mesh_force(x, v, m, branch):
    """Dynamic meshing force F_m = h·f of MODEL.md §2 on ``branch``."""
    k, d, h, xi = mesh_row(m, M_K), mesh_row(m, M_D), mesh_row(m, M_H), mesh_row(m, M_XI)
    surface = ti.select(branch == BRANCH_BACK, -d, d)  # x − (−D) is x + D, bit for bit
    return ti.select(branch != BRANCH_FREE, h * (k * (x - surface) + xi * v), 0.0)


@ti.func
def acceleration(x, v, m, branch, F, eps_omega2, free_damping):
    """x'' = F + ε ω² cos ωt − c0 v − h f (MODEL.md eq. 20–30; c0 > 0 only in §7)."""
    return F + eps_omega2 * mesh_row(m, M_COS) - free_damping * v - mesh_force(x, v, m, branch)


@ti.func
def tangent_jacobian(m, branch, free_damping):
    """Jacobian J of (x, v)' on ``branch``: [[0, 1], [−h k, −(c0 + h ξ)]] in contact,
    [[0, 1], [0, −c0]] when disengaged. It does not depend on x or v. Returned as its
    second row's negated entries (stiff, damp); ``jacobian_times`` applies it."""
    contact = branch != BRANCH_FREE
    h = mesh_row(m, M_H)
    stiff = ti.select(contact, h * mesh_row(m, M_K), 0.0)
    damp = ti.select(contact, free_damping + h * mesh_row(m, M_XI), free_damping)
    return stiff, damp


@ti.func
def jacobian_times(stiff, damp, a00, a01, a10, a11):
    """J·A for J = [[0, 1], [−stiff, −damp]] (``tangent_jacobian``), written out: the first
    row of J·A is A's second row, and the second is −stiff·A₀ − damp·A₁. A full 2×2 product
    would also form 0·a + 1·b: the same value for finite a, but an extra dependent add
    on the tangent's critical path in every RK4 stage."""
    return a10, a11, -stiff * a00 - damp * a10, -stiff * a01 - damp * a11
