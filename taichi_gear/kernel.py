"""The Taichi engine: RK4 with located contact events, L parameter points per thread.

Every thread carries a *block* of L points in the lanes of its vector registers: each
quantity of the state (x, v, branch, tangent map, flags, …) is a ``ti.Vector`` of L lanes,
and every branch of the algorithm is written as a lane mask and ``ti.select``. The points
of one block share the step grid (steps per period and the zone-aligned step phases), so
the mesh tables are read once per block; ω, F, ε and the time step are per lane. L is a
compile-time constant: L = 1 is the GPU form (one point per thread) and the same source;
on the CPU, L = ``CPU_LANES`` lets LLVM keep the lanes in SIMD registers. A lane computes
exactly what it would compute alone, so the results do not depend on L or on the other
points of the block, bit for bit.

Layers, from the physics up:

* mesh lookups (``table_value``, ``mesh_node``, ``mesh_at``): the stage tables of
  :mod:`taichi_gear.tables`, read per step, with the branch's stiffness, friction factor and
  damping picked per lane; a compile-time specialisation for piecewise-constant tables
  reads one value per quantity per step;
* the model (``contact_branch``, ``contact_state``, ``mesh_force``, ``acceleration``):
  the right-hand side of MODEL.md eq. 20–30 on one smooth branch;
* the integrator (``rk4_step``, Hermite interpolants, ``locate_root``, ``first_exit``):
  classical RK4 on a zone-aligned grid; a step in which x crosses a contact line ±D is cut
  at the crossing, which is located on the step's cubic Hermite interpolant, refined by one
  Newton step on the RK4 solution itself, and the step is continued on the new branch.
  Every step first takes the plain RK4 step in all lanes and keeps it where ``quiet_step``
  shows that the full search would give exactly that step (the exits of both searches
  that find nothing, taken before either is entered); the other lanes redo the step with
  the full search (``event_step``), one lane at a time as one-lane blocks. The results are
  the same bit for bit as with the full search everywhere, and the hot loop stays small;
* recording (``record_sections``, ``record_crossing``): section hits, strobe points,
  counts, extremes, written per lane;
* the kernel ``integrate_points``: a dozen named steps per grid step and mesh period.

Top Lyapunov exponent: tangent dynamics, not Benettin's two trajectories. The variational
equation is linear with the branch's constant-in-x Jacobian, so it rides along the same RK4
stages at little cost, and at a contact event the tangent vector is mapped by the exact
saltation matrix S = I + (f⁺ − f⁻) ∇gᵀ / (dg/dt), g = x ∓ D(φ). With ∇g = (1, 0) this is
δv ← δv + (a⁺ − a⁻) δx / (v ∓ dD/dt): determinant 1. Zone switches happen at fixed times,
so their saltation matrix is the identity. A second trajectory would need its own event
location and a finite perturbation whose size biases the estimate near the contact lines;
the tangent map has neither problem.

Masks are boolean lane vectors (LLVM keeps them in mask registers); a test is negated as
``lnot(a < b)``, never rewritten as ``a >= b``, so that a NaN lane takes the same way as in
the scalar algorithm.
"""


import math

import taichi as ti

from .buffers import (
    E_FM_MAX,
    E_FM_MIN,
    E_GRAZE,
    E_NEAREST,
    E_V_MAX,
    E_V_MIN,
    E_X_MAX,
    E_X_MIN,
    N_LINES,
    O_CONTACT_DAMPING,
    O_TLE,
    O_V_END,
    O_X_END,
)
from .conventions import (
    BRANCH_BACK,
    BRANCH_DRIVE,
    BRANCH_FREE,
    N_COUNTERS,
    STATUS_DIVERGED,
    STATUS_EVENT_LIMIT,
    STATUS_HIT_OVERFLOW,
)

# Rows of the stage table (tables.STAGE_QUANTITIES).
Q_COS, Q_K_DRIVE, Q_K_BACK, Q_D, Q_H_DRIVE, Q_H_BACK, Q_XI_DRIVE, Q_XI_BACK = range(8)
STEP_ROW = 8 * 3  # values per step in the flat stage table (see stage_value)
# Rows of a mesh-values matrix (5 × L): what mesh_node and mesh_at return per lane.
M_COS, M_K, M_D, M_H, M_XI = range(5)

# Columns of the per-point input array, and the column layouts of the output buffers
# (taichi_gear.buffers, the one declaration of the buffers).
P_OMEGA, P_LOAD, P_EPS, P_X0, P_V0 = range(5)
# Counters (conventions.COUNTER_COLUMNS): 0..3 crossings of Ds, -Ds, Dd, -Dd towards the
# back side (MODEL.md §5); 4..7 entries into the states that p, q, r, s count under the
# `events` convention (§5.1).

# Integration schemes (template argument of the kernel). SCHEME_EVENTS is the engine;
# the two fixed-step schemes exist for comparison (benchmarks): with section counting at
# the grid points as published codes do, and bare stepping without any recording.
SCHEME_EVENTS = 0
SCHEME_FIXED_STEP = 1
SCHEME_BARE = 2
# The engine without its fast path (every step through the full event and section search):
# for the test that the fast path changes no bit.
SCHEME_EVENTS_FULL_SEARCH = 3

#: Points per thread on the CPU backends: the lanes of one block (see the module docstring).
#: Chosen by measurement (``python -m benchmarks.lanes``, 2-core AVX-512 machine): L = 8
#: runs 2.0–2.3× as fast as L = 1, L = 16 as fast as L = 8 but twice as long to compile,
#: L = 32 slower (registers spill). 8 float64 lanes fill one AVX-512 register.
CPU_LANES = 8
#: Points per thread on the GPU backends: one.
GPU_LANES = 1
#: Taichi's CPU backend hands out the iterations of a parallel loop in tasks of up to 512,
#: so a loop over a few hundred blocks would run on one thread. Spreading the blocks 512
#: iterations apart puts each block in a task of its own: every core gets work, and blocks
#: of unequal cost balance out. On a GPU every iteration is a thread: stride 1.
CPU_BLOCK_STRIDE = 512
GPU_BLOCK_STRIDE = 1

MAX_EVENTS_PER_STEP = 8
#: Relative distance from a line or surface below which a turning step's Bernstein hull
#: sends it to the full search (see hermite_hull).
HULL_MARGIN = 1e-9
ROOT_ITERATIONS = 60
TWO_PI = 2.0 * math.pi

f64 = ti.f64
i32 = ti.i32


def lanes_for(arch: str) -> tuple[int, int]:
    """(lanes per thread, block stride) for the Taichi arch in use ("x64", "cuda", …)."""
    if arch in ("x64", "arm64"):
        return CPU_LANES, CPU_BLOCK_STRIDE
    return GPU_LANES, GPU_BLOCK_STRIDE


def max_points_per_launch(lanes: int, stride: int) -> int:
    """Points one launch can take: the parallel loop's index is an i32."""
    return (2**31 - 1) // stride * lanes


def block_type(lanes: int):
    """The Taichi struct of one block's per-lane state (each member a vector of L lanes)."""
    vec = ti.types.vector(lanes, f64)
    ivec = ti.types.vector(lanes, i32)
    return ti.types.struct(
        omega=vec, load=vec, amplitude=vec, period=vec,  # per-lane parameters
        x=vec, v=vec, branch=ivec, state=ivec,
        sides=ivec,  # bit i set: x is on or above section line i
        band_lo=vec, band_hi=vec,  # x may move in [lo, hi) and stay on its sides
        # tangent map since the period began, and the running tangent vector (Benettin)
        phi00=vec, phi01=vec, phi10=vec, phi11=vec, u0=vec, u1=vec,
        log_growth=vec, damping=vec,
        x_min=vec, x_max=vec, v_min=vec, v_max=vec, fm_min=vec, fm_max=vec,
        flags=ivec, alive=ti.types.vector(lanes, ti.u1),  # alive: a boolean mask
    )


#: The lane counts a kernel can be compiled for, and their block structs.
LANE_CHOICES = (1, 2, 4, 8, 16, 32)
BLOCK_TYPES = {lanes: block_type(lanes) for lanes in LANE_CHOICES}


# ---------------------------------------------------------------- lanes


@ti.func
def lanes_like(like, value):
    """A float64 lane vector as long as ``like``, every lane ``value``."""
    return ti.Vector([value for _ in ti.static(range(like.n))], dt=f64)


@ti.func
def int_lanes_like(like, value):
    """An i32 lane vector as long as ``like``, every lane ``value``."""
    return ti.Vector([value for _ in ti.static(range(like.n))], dt=i32)


@ti.func
def any_lane(mask):
    """Whether any lane of the mask is set, as a max over its 0/1 lanes. Taichi's ``any``
    tests and branches lane by lane; for the fast path's branch decisions (all quiet, any
    alive, any line crossed) this form made the benchmark map's Lyapunov run 12% faster
    (elsewhere it made it slower, so the rest keeps ``any``)."""
    return ti.select(mask != 0, 1, 0).max() != 0


@ti.func
def any_alive(s: ti.template(), scheme: ti.template()):
    """Whether any lane of the block is still integrating: through ``any_lane`` for the
    engine, through Taichi's ``any`` for the fixed-step schemes. Measured on the 32×32
    benchmark map with Lyapunov on: the engine 0.56 -> 0.47 s with ``any_lane``, the bare
    stepping 0.19 -> 0.76 s (so each gets the form that is fastest for it)."""
    alive = False
    if ti.static(scheme in (SCHEME_FIXED_STEP, SCHEME_BARE)):
        alive = any(s.alive != 0)
    else:
        alive = any_lane(s.alive)
    return alive


@ti.func
def lnot(mask):
    """Lane-wise logical not of a mask."""
    return mask == 0


@ti.func
def as_mask(condition):
    """A lane-wise condition as a boolean mask, the type every mask variable has."""
    return condition != 0


@ti.func
def mask_like(like, value: ti.template()):
    """A boolean mask as long as the lane vector ``like``, every lane ``value`` (masks are
    booleans, so that LLVM keeps them in mask registers: as i32 lanes, the fast path ran a
    quarter slower)."""
    return int_lanes_like(like, 1 if ti.static(value) else 0) != 0


@ti.func
def lane_value(vec, lane):
    """Lane ``lane`` (a run-time index) of a lane vector, through selects: a run-time
    subscript would move the whole vector from registers to memory, in the hot loop too."""
    value = vec[0]
    for k in ti.static(range(1, vec.n)):
        value = ti.select(lane == k, vec[k], value)
    return value


@ti.func
def with_lane(vec, lane, value):
    """The lane vector with lane ``lane`` (a run-time index) set to value: one masked blend
    against the lane numbers (a select per element would let LLVM's vectoriser hold some
    lane vectors in reversed order, with a permute in the RK4 chain)."""
    numbers = ti.Vector([k for k in ti.static(range(vec.n))], dt=i32)
    return ti.select(numbers == lane, value, vec)


@ti.func
def take_lane(one: ti.template(), s: ti.template(), lane):
    """Copy what ``event_step`` reads of lane ``lane`` of block s into the one-lane block."""
    one.load[0] = lane_value(s.load, lane)
    one.amplitude[0] = lane_value(s.amplitude, lane)
    one.x[0] = lane_value(s.x, lane)
    one.v[0] = lane_value(s.v, lane)
    one.branch[0] = lane_value(s.branch, lane)
    one.state[0] = lane_value(s.state, lane)
    one.sides[0] = lane_value(s.sides, lane)
    one.phi00[0] = lane_value(s.phi00, lane)
    one.phi01[0] = lane_value(s.phi01, lane)
    one.phi10[0] = lane_value(s.phi10, lane)
    one.phi11[0] = lane_value(s.phi11, lane)
    one.damping[0] = lane_value(s.damping, lane)
    one.flags[0] = lane_value(s.flags, lane)


@ti.func
def put_lane(s: ti.template(), lane, one: ti.template()):
    """Copy what ``event_step`` changes back from the one-lane block into lane ``lane``."""
    s.x = with_lane(s.x, lane, one.x[0])
    s.v = with_lane(s.v, lane, one.v[0])
    s.branch = with_lane(s.branch, lane, one.branch[0])
    s.state = with_lane(s.state, lane, one.state[0])
    s.sides = with_lane(s.sides, lane, one.sides[0])
    s.phi00 = with_lane(s.phi00, lane, one.phi00[0])
    s.phi01 = with_lane(s.phi01, lane, one.phi01[0])
    s.phi10 = with_lane(s.phi10, lane, one.phi10[0])
    s.phi11 = with_lane(s.phi11, lane, one.phi11[0])
    s.damping = with_lane(s.damping, lane, one.damping[0])
    s.flags = with_lane(s.flags, lane, one.flags[0])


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


# ---------------------------------------------------------------- mesh lookups


@ti.func
def stage_value(stage: ti.template(), q, j, i):
    """Quantity q (Q_COS … Q_XI_BACK) at stage node i (0 start, 1 middle, 2 end) of step j.

    The table is one flat array, step-major ([j, q, i]): the index is j·STEP_ROW plus a
    constant, so a step's 24 values sit side by side and their addresses cost one multiply
    (an (8, S, 3) ndarray would cost two runtime-shape multiplies per value)."""
    return stage[j * STEP_ROW + q * 3 + i]


@ti.func
def table_value(stage: ti.template(), q: ti.template(), j, i, constant: ti.template()):
    """``stage_value``, reading node 0 for every node of a piecewise-constant table (all
    but the forcing cosine are constant over a zone-aligned step then)."""
    value = 0.0
    if ti.static(constant and q != Q_COS):
        value = stage_value(stage, q, j, 0)
    else:
        value = stage_value(stage, q, j, i)
    return value


@ti.func
def quadratic(y0, ym, y1, theta):
    """Quadratic through (0, y0), (1/2, ym), (1, y1), at theta. Written in the differences
    from y0, so that three equal values give exactly that value: then reading a constant
    table once per step (``constant_tables``) changes no bit."""
    dm, d1 = ym - y0, y1 - y0
    return y0 + theta * (4.0 * dm - d1) + theta * theta * (2.0 * d1 - 4.0 * dm)


@ti.func
def stage_nodes(stage: ti.template(), q, j):
    """Quantity q at the start, middle and end of step j."""
    return stage_value(stage, q, j, 0), stage_value(stage, q, j, 1), stage_value(stage, q, j, 2)


@ti.func
def half_backlash_at(stage: ti.template(), j, theta, constant: ti.template()):
    """D at fraction theta of step j, from its three stage nodes (with constant tables
    the value of the step: the quadratic through three equal values is that value, bit for
    bit)."""
    if ti.static(constant):
        return stage_value(stage, Q_D, j, 0)
    d0, dm, d1 = stage_nodes(stage, Q_D, j)
    return quadratic(d0, dm, d1, theta)


@ti.func
def branch_nodes(stage: ti.template(), q_drive: ti.template(), q_back: ti.template(), j,
                 back):
    """The three nodes of the drive- or back-side quantity, picked per lane (mask back)."""
    return (ti.select(back, stage_value(stage, q_back, j, 0), stage_value(stage, q_drive, j, 0)),
            ti.select(back, stage_value(stage, q_back, j, 1), stage_value(stage, q_drive, j, 1)),
            ti.select(back, stage_value(stage, q_back, j, 2), stage_value(stage, q_drive, j, 2)))


@ti.func
def branch_quadratic(stage: ti.template(), q_drive: ti.template(), q_back: ti.template(), j,
                     back, theta, constant: ti.template()):
    """The branch's quantity at fraction theta of step j (per lane)."""
    if ti.static(constant):
        return ti.select(back, stage_value(stage, q_back, j, 0), stage_value(stage, q_drive, j, 0))
    y0, ym, y1 = branch_nodes(stage, q_drive, q_back, j, back)
    return quadratic(y0, ym, y1, theta)


@ti.func
def branch_values(stage: ti.template(), j, theta, branch, constant: ti.template()):
    """(k, h, ξ) of each lane's ``branch`` at fraction ``theta`` of step ``j``."""
    back = branch == BRANCH_BACK
    return (branch_quadratic(stage, Q_K_DRIVE, Q_K_BACK, j, back, theta, constant),
            branch_quadratic(stage, Q_H_DRIVE, Q_H_BACK, j, back, theta, constant),
            branch_quadratic(stage, Q_XI_DRIVE, Q_XI_BACK, j, back, theta, constant))


@ti.func
def mesh_at(stage: ti.template(), j, theta, phase0, dphi, branch, constant: ti.template()):
    """(cos ωt, k, D, h, ξ) of each lane's ``branch`` at fraction ``theta`` (a lane vector)
    of step ``j``, as a mesh-values matrix.

    Tables come from the three stage samples of the step (exact for piecewise-constant
    tables, third order for smooth ones); the forcing cosine is evaluated exactly.
    """
    c = ti.cos(TWO_PI * (phase0 + theta * dphi))
    # a lane vector even where D is one number for the step (0 + D is D: D > 0)
    d = lanes_like(theta, 0.0) + half_backlash_at(stage, j, theta, constant)
    k, h, xi = branch_values(stage, j, theta, branch, constant)
    return mesh_pack(c, k, d, h, xi)


@ti.func
def mesh_rebranch(m, stage: ti.template(), j, theta, branch, constant: ti.template()):
    """The mesh values m at fraction theta of step j, for another ``branch``: the same
    cos ωt and D (the same numbers ``mesh_at`` gives), that branch's k, h, ξ."""
    k, h, xi = branch_values(stage, j, theta, branch, constant)
    return mesh_pack(mesh_row(m, M_COS), k, mesh_row(m, M_D), h, xi)


@ti.func
def mesh_node(stage: ti.template(), j, i, branch, constant: ti.template()):
    """(cos ωt, k, D, h, ξ) of each lane's ``branch`` at stage node i (0 start, 1 middle,
    2 end) of step j, as a mesh-values matrix."""
    back = branch == BRANCH_BACK
    c = lanes_like(branch, table_value(stage, Q_COS, j, i, constant))
    k = ti.select(back, table_value(stage, Q_K_BACK, j, i, constant),
                  table_value(stage, Q_K_DRIVE, j, i, constant))
    d = lanes_like(branch, table_value(stage, Q_D, j, i, constant))
    h = ti.select(back, table_value(stage, Q_H_BACK, j, i, constant),
                  table_value(stage, Q_H_DRIVE, j, i, constant))
    xi = ti.select(back, table_value(stage, Q_XI_BACK, j, i, constant),
                   table_value(stage, Q_XI_DRIVE, j, i, constant))
    return mesh_pack(c, k, d, h, xi)


@ti.func
def half_backlash_rate(stage: ti.template(), j, theta, step_dt, constant: ti.template()):
    """dD/dt at fraction ``theta`` of step ``j`` (zero for piecewise-constant D)."""
    if ti.static(constant):
        return lanes_like(step_dt, 0.0)
    d0, dm, d1 = stage_nodes(stage, Q_D, j)
    return ((4.0 * (dm - d0) - (d1 - d0))
            + 2.0 * theta * (2.0 * (d1 - d0) - 4.0 * (dm - d0))) / step_dt


# ---------------------------------------------------------------- the model


@ti.func
def contact_branch(x, half_backlash):
    """Branch of MODEL.md §2 for displacement x: drive (x ≥ D), back (x ≤ −D), else free."""
    return ti.select(x >= half_backlash, BRANCH_DRIVE,
                     ti.select(x <= -half_backlash, BRANCH_BACK, BRANCH_FREE))


@ti.func
def contact_state(zone, branch):
    """The five meshing states of MODEL.md §3, numbered 0–4 in the order of its table:
    double drive, single drive, disengaged, single back, double back."""
    drive_state = ti.select(zone == 1, 1, 0)
    back_state = ti.select(zone == 1, 3, 4)
    return ti.select(branch == BRANCH_DRIVE, drive_state,
                     ti.select(branch == BRANCH_BACK, back_state, 2))


@ti.func
def mesh_force(x, v, m, branch):
    """Dynamic meshing force F_m = h·f of MODEL.md §2 on ``branch`` (m from mesh_at/node)."""
    k, d, h, xi = mesh_row(m, M_K), mesh_row(m, M_D), mesh_row(m, M_H), mesh_row(m, M_XI)
    surface = ti.select(branch == BRANCH_BACK, -d, d)  # x − (−D) is x + D, bit for bit
    return ti.select(branch != BRANCH_FREE, h * (k * (x - surface) + xi * v), 0.0)


@ti.func
def acceleration(x, v, m, branch, load, amplitude, free_damping):
    """x'' = F + ε ω² cos ωt − c0 v − h f (MODEL.md eq. 20–30; c0 > 0 only in §7)."""
    return load + amplitude * mesh_row(m, M_COS) - free_damping * v - mesh_force(x, v, m, branch)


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


@ti.func
def rk4_step(x, v, m0, mh, m1, h, branch, load, amplitude, free_damping):
    """One classical RK4 step of size h on ``branch``.

    m0, mh, m1: mesh parameters at the start, middle and end of the step.
    Returns (x, v, a0) with a0 the acceleration at the start.
    """
    k1x = v
    k1v = acceleration(x, v, m0, branch, load, amplitude, free_damping)
    k2x = v + 0.5 * h * k1v
    k2v = acceleration(x + 0.5 * h * k1x, k2x, mh, branch, load, amplitude, free_damping)
    k3x = v + 0.5 * h * k2v
    k3v = acceleration(x + 0.5 * h * k2x, k3x, mh, branch, load, amplitude, free_damping)
    k4x = v + h * k3v
    k4v = acceleration(x + h * k3x, k4x, m1, branch, load, amplitude, free_damping)
    xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
    vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return xn, vn, k1v


@ti.func
def rk4_tangent_of(p00, p01, p10, p11, j0, jh, j1, h):
    """The RK4 step of size h for the tangent matrix Φ' = J Φ, J given at the start,
    middle and end of the step as (stiff, damp) pairs."""
    a00, a01, a10, a11 = jacobian_times(j0[0], j0[1], p00, p01, p10, p11)
    b00, b01, b10, b11 = jacobian_times(jh[0], jh[1], p00 + 0.5 * h * a00, p01 + 0.5 * h * a01,
                                        p10 + 0.5 * h * a10, p11 + 0.5 * h * a11)
    c00, c01, c10, c11 = jacobian_times(jh[0], jh[1], p00 + 0.5 * h * b00, p01 + 0.5 * h * b01,
                                        p10 + 0.5 * h * b10, p11 + 0.5 * h * b11)
    d00, d01, d10, d11 = jacobian_times(j1[0], j1[1], p00 + h * c00, p01 + h * c01,
                                        p10 + h * c10, p11 + h * c11)
    return (p00 + h / 6.0 * (a00 + 2.0 * b00 + 2.0 * c00 + d00),
            p01 + h / 6.0 * (a01 + 2.0 * b01 + 2.0 * c01 + d01),
            p10 + h / 6.0 * (a10 + 2.0 * b10 + 2.0 * c10 + d10),
            p11 + h / 6.0 * (a11 + 2.0 * b11 + 2.0 * c11 + d11))


@ti.func
def rk4_tangent(s: ti.template(), mask, m0, mh, m1, h, branch, free_damping):
    """The RK4 step of the variational equation on ``branch``, kept in the lanes of mask."""
    p00, p01, p10, p11 = rk4_tangent_of(
        s.phi00, s.phi01, s.phi10, s.phi11, tangent_jacobian(m0, branch, free_damping),
        tangent_jacobian(mh, branch, free_damping), tangent_jacobian(m1, branch, free_damping),
        h)
    s.phi00 = ti.select(mask, p00, s.phi00)
    s.phi01 = ti.select(mask, p01, s.phi01)
    s.phi10 = ti.select(mask, p10, s.phi10)
    s.phi11 = ti.select(mask, p11, s.phi11)


@ti.func
def stage_branch_mesh(x, stage: ti.template(), j, node, constant: ti.template()):
    """The branch of x at stage node ``node`` of step j, and the mesh values there."""
    b = contact_branch(x, table_value(stage, Q_D, j, node, constant))
    return b, mesh_node(stage, j, node, b, constant)


@ti.func
def stage_acceleration(x, v, stage: ti.template(), j, node, load, amplitude, free_damping,
                       constant: ti.template()):
    b, m = stage_branch_mesh(x, stage, j, node, constant)
    return acceleration(x, v, m, b, load, amplitude, free_damping)


@ti.func
def fixed_step(x, v, stage: ti.template(), j, h, load, amplitude, free_damping,
               constant: ti.template()):
    """RK4 step with the branch taken from each stage's own x (no event location).

    Returns (x, v) at the step end and the positions x of stages 2, 3, 4."""
    k1x = v
    k1v = stage_acceleration(x, v, stage, j, 0, load, amplitude, free_damping, constant)
    x2 = x + 0.5 * h * k1x
    k2x = v + 0.5 * h * k1v
    k2v = stage_acceleration(x2, k2x, stage, j, 1, load, amplitude, free_damping, constant)
    x3 = x + 0.5 * h * k2x
    k3x = v + 0.5 * h * k2v
    k3v = stage_acceleration(x3, k3x, stage, j, 1, load, amplitude, free_damping, constant)
    x4 = x + h * k3x
    k4x = v + h * k3v
    k4v = stage_acceleration(x4, k4x, stage, j, 2, load, amplitude, free_damping, constant)
    return (x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
            v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v), x2, x3, x4)


@ti.func
def stage_jacobian(x, stage: ti.template(), j, node, free_damping, constant: ti.template()):
    b, m = stage_branch_mesh(x, stage, j, node, constant)
    return tangent_jacobian(m, b, free_damping)


@ti.func
def fixed_step_tangent(s: ti.template(), mask, x, x2, x3, x4, stage: ti.template(), j, h,
                       free_damping, constant: ti.template()):
    """The tangent RK4 step of ``fixed_step`` from its stage positions: the Jacobians of
    the stage branches, no saltation (what a fixed-step code linearises)."""
    j0 = stage_jacobian(x, stage, j, 0, free_damping, constant)
    a00, a01, a10, a11 = jacobian_times(j0[0], j0[1], s.phi00, s.phi01, s.phi10, s.phi11)
    j2 = stage_jacobian(x2, stage, j, 1, free_damping, constant)
    b00, b01, b10, b11 = jacobian_times(j2[0], j2[1], s.phi00 + 0.5 * h * a00,
                                        s.phi01 + 0.5 * h * a01, s.phi10 + 0.5 * h * a10,
                                        s.phi11 + 0.5 * h * a11)
    j3 = stage_jacobian(x3, stage, j, 1, free_damping, constant)
    c00, c01, c10, c11 = jacobian_times(j3[0], j3[1], s.phi00 + 0.5 * h * b00,
                                        s.phi01 + 0.5 * h * b01, s.phi10 + 0.5 * h * b10,
                                        s.phi11 + 0.5 * h * b11)
    j4 = stage_jacobian(x4, stage, j, 2, free_damping, constant)
    d00, d01, d10, d11 = jacobian_times(j4[0], j4[1], s.phi00 + h * c00, s.phi01 + h * c01,
                                        s.phi10 + h * c10, s.phi11 + h * c11)
    s.phi00 = ti.select(mask, s.phi00 + h / 6.0 * (a00 + 2.0 * b00 + 2.0 * c00 + d00), s.phi00)
    s.phi01 = ti.select(mask, s.phi01 + h / 6.0 * (a01 + 2.0 * b01 + 2.0 * c01 + d01), s.phi01)
    s.phi10 = ti.select(mask, s.phi10 + h / 6.0 * (a10 + 2.0 * b10 + 2.0 * c10 + d10), s.phi10)
    s.phi11 = ti.select(mask, s.phi11 + h / 6.0 * (a11 + 2.0 * b11 + 2.0 * c11 + d11), s.phi11)


# ---------------------------------------------------------------- interpolation, roots


@ti.func
def hermite(theta, ya, da, yb, db, h):
    """Cubic Hermite interpolant of y on a step of size h, at fraction theta."""
    t2 = theta * theta
    t3 = t2 * theta
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * ya + (t3 - 2.0 * t2 + theta) * h * da
            + (-2.0 * t3 + 3.0 * t2) * yb + (t3 - t2) * h * db)


@ti.func
def unit_quadratic_root(mask, a, b, c):
    """Per lane of mask, the root in [0, 1] of a θ² + b θ + c, given that the quadratic
    changes sign there: bisection, robust whatever the coefficients."""
    lo = lanes_like(a, 0.0)
    hi = lanes_like(a, 1.0)
    f_lo = c
    root = lanes_like(a, 0.5)
    active = as_mask(mask)
    iteration = 0
    while iteration < ROOT_ITERATIONS and any(active != 0):
        mid = 0.5 * (lo + hi)
        root = ti.select(active, mid, root)
        f = (a * mid + b) * mid + c
        same = (f > 0.0) == (f_lo > 0.0)
        lo = ti.select(active & same, mid, lo)
        f_lo = ti.select(active & same, f, f_lo)
        hi = ti.select(active & lnot(same), mid, hi)
        active = active & lnot(hi - lo < 1e-15)
        iteration += 1
    return root


@ti.func
def gap(theta, sx, sd, level, xa, va, xb, vb, h, stage: ti.template(), j, ta, tb,
        constant: ti.template()):
    """g(θ) = sx·x(θ) − sd·D(θ) − level on the Hermite interpolant of the sub-step from
    fraction ta to tb of step j (θ ∈ [0, 1] across the sub-step, h its length in time).

    Contact surfaces use sx, sd = ±1 so that g ≥ 0 on the side the branch belongs to;
    section lines x = c use sx = 1, sd = 0, level = c."""
    g = sx * hermite(theta, xa, va, xb, vb, h) - level
    tg = ta + theta * (tb - ta)
    return ti.select(sd != 0.0, g - sd * half_backlash_at(stage, j, tg, constant), g)


@ti.func
def gap_slope_coefficients(sx, sd, xa, va, xb, vb, h, stage: ti.template(), j, ta, tb):
    """Coefficients (a, b, c) of dg/dθ = a θ² + b θ + c for ``gap``."""
    a = sx * (6.0 * (xa - xb) + 3.0 * h * (va + vb))
    b = sx * (-6.0 * (xa - xb) - 4.0 * h * va - 2.0 * h * vb)
    c = sx * h * va
    d0, dm, d1 = stage_nodes(stage, Q_D, j)
    alpha = 4.0 * (dm - d0) - (d1 - d0)
    beta = 2.0 * (d1 - d0) - 4.0 * (dm - d0)
    w = tb - ta
    moving = sd != 0.0
    b = ti.select(moving, b - sd * 2.0 * beta * w * w, b)
    c = ti.select(moving, c - sd * w * (alpha + 2.0 * beta * ta), c)
    return a, b, c


@ti.func
def locate_root(mask, lo, hi, g_lo, g_hi, sx, sd, level, xa, va, xb, vb, h,
                stage: ti.template(), j, ta, tb, constant: ti.template()):
    """Per lane of mask, the root of ``gap`` in [lo, hi], bracketed by g_lo, g_hi of
    opposite signs (or zero).

    Illinois regula falsi, at most ROOT_ITERATIONS, to 1e-13 in time."""
    a, b, ga, gb = lo, hi, g_lo, g_hi
    side = int_lanes_like(lo, 0)
    root = ti.select(gb == 0.0, hi, lo)
    active = as_mask(mask & (ga != 0.0) & (gb != 0.0))
    iteration = 0
    while iteration < ROOT_ITERATIONS and any(active != 0):
        r = (a * gb - b * ga) / (gb - ga)
        r = ti.select(lnot((r > a) & (r < b)), 0.5 * (a + b), r)
        root = ti.select(active, r, root)
        g = gap(r, sx, sd, level, xa, va, xb, vb, h, stage, j, ta, tb, constant)
        going = active & lnot(g == 0.0)
        same = (g > 0.0) == (gb > 0.0)
        to_b = going & same
        to_a = going & lnot(same)
        old_side = side
        b = ti.select(to_b, r, b)
        gb = ti.select(to_b, g, gb)
        ga = ti.select(to_b & (old_side == -1), ga * 0.5, ga)
        a = ti.select(to_a, r, a)
        ga = ti.select(to_a, g, ga)
        gb = ti.select(to_a & (old_side == 1), gb * 0.5, gb)
        side = ti.select(to_b, -1, ti.select(to_a, 1, side))
        active = going & lnot((b - a) * h < 1e-13)
        iteration += 1
    return root


@ti.func
def first_exit(mask, sx, sd, xa, va, xb, vb, h, stage: ti.template(), j, ta, tb,
               constant: ti.template()):
    """Per lane of mask, the first θ in [0, 1] at which ``gap`` (≥ 0 on the branch's own
    side) turns negative on the sub-step's interpolant, or −1 if it stays ≥ 0. A dip below
    zero and back inside the sub-step is caught through the interpolant's extremum."""
    theta = lanes_like(xa, -1.0)
    d0, dm, d1 = stage_nodes(stage, Q_D, j)
    # fast exit, the common case: D constant over the step, x ends on the branch's side
    # and moves monotonically (exactly the test below, without the interpolant)
    quiet = (sx * xb - sd * d0 >= 0.0) & (va * vb >= 0.0)
    if ti.static(not constant):
        quiet = quiet & ((d0 == dm) & (dm == d1))
    need = mask & lnot(quiet)
    if any(need != 0):
        g_a = ti.max(gap(0.0, sx, sd, 0.0, xa, va, xb, vb, h, stage, j, ta, tb, constant), 0.0)
        g_b = gap(1.0, sx, sd, 0.0, xa, va, xb, vb, h, stage, j, ta, tb, constant)
        a, b, c = gap_slope_coefficients(sx, sd, xa, va, xb, vb, h, stage, j, ta, tb)
        lo, hi, g_lo, g_hi = lanes_like(xa, 0.0), lanes_like(xa, 1.0), g_a, g_b
        found = as_mask(g_b < 0.0)
        turning = need & (c * (a + b + c) < 0.0)  # the slope changes sign: one extremum inside
        if any(turning != 0):
            te = unit_quadratic_root(turning, a, b, c)
            g_e = gap(te, sx, sd, 0.0, xa, va, xb, vb, h, stage, j, ta, tb, constant)
            dips = turning & (g_e < 0.0)
            rises = turning & lnot(g_e < 0.0) & (g_b < 0.0)
            hi = ti.select(dips, te, hi)
            g_hi = ti.select(dips, g_e, g_hi)
            found = found | dips
            lo = ti.select(rises, te, lo)
            g_lo = ti.select(rises, g_e, g_lo)
        crossing = need & found
        if any(crossing != 0):
            theta = ti.select(crossing, locate_root(crossing, lo, hi, g_lo, g_hi, sx, sd, 0.0,
                                                    xa, va, xb, vb, h, stage, j, ta, tb,
                                                    constant), theta)
    return theta


# ---------------------------------------------------------------- recording


@ti.func
def record_crossing(p0, mask, line, period, phase, v, direction, hit_f: ti.template(),
                    hit_i: ti.template(), n_hits: ti.template(), counts: ti.template(),
                    keep_hits):
    """Store one section crossing (MODEL.md §5) of line 0..3 = Ds, −Ds, Dd, −Dd for each
    lane of mask (point p0 + lane).

    The buffer keeps the first hits; n_hits and the counters stay exact when it is full.
    Returns STATUS_HIT_OVERFLOW in the lanes whose hit could not be stored, else 0."""
    flag = int_lanes_like(mask, 0)
    for lane in range(mask.n):  # dynamic: one copy of the code
        if lane_value(mask, lane) != 0:
            p = p0 + lane
            i = n_hits[p, line]
            if i < hit_f.shape[2] and keep_hits != 0:
                hit_f[p, line, i, 0] = lane_value(phase, lane)
                hit_f[p, line, i, 1] = lane_value(v, lane)
                hit_i[p, line, i, 0] = period
                hit_i[p, line, i, 1] = lane_value(direction, lane)
            elif keep_hits != 0:
                flag = with_lane(flag, lane, STATUS_HIT_OVERFLOW)
            n_hits[p, line] = i + 1
            if lane_value(direction, lane) < 0:  # towards the back side: what p, q, r, s count
                count_one(counts, p, line)
    return flag


@ti.func
def count_one(counts: ti.template(), p, c):
    """counts[p, c] += 1 as a plain read-modify-write: each thread owns its points' rows,
    and Taichi would make `+=` on an ndarray an atomic add."""
    counts[p, c] = counts[p, c] + 1


@ti.func
def enter_states(s: ti.template(), p0, new_state, zone, mask, recording,
                 counts: ti.template()):
    """Lanes of mask whose state changes to new_state: under the `events` convention
    (MODEL.md §5.1) count an entry into a state that p, q, r or s counts."""
    changed = mask & (new_state != s.state)
    if recording and any(changed != 0):
        for lane in range(changed.n):  # dynamic: one copy of the code
            if lane_value(changed, lane) != 0:
                state = lane_value(new_state, lane)
                if state == 2:  # disengaged: p in the single zone, r in the double zone
                    count_one(counts, p0 + lane, 4 + 2 * (1 - zone))
                elif state == 3:
                    count_one(counts, p0 + lane, 5)
                elif state == 4:
                    count_one(counts, p0 + lane, 7)
    s.state = ti.select(mask, new_state, s.state)


@ti.func
def side_of(sides, line):
    """+1 where bit ``line`` of the side mask is set (x on or above the line), else −1."""
    return ti.select(((sides >> line) & 1) != 0, 1, -1)


@ti.func
def with_side(sides, line, side):
    """The side mask with bit ``line`` set for side +1, cleared for −1."""
    return ti.select(side > 0, sides | (1 << line), sides & ~(1 << line))


@ti.func
def sides_of(x, line_single, line_double):
    """The side mask of position x: bit i set where x is on or above section line i."""
    sides = int_lanes_like(x, 0)
    for line in ti.static(range(N_LINES)):
        sides = with_side(sides, line, ti.select(x >= section_level(line, line_single,
                                                                      line_double), 1, -1))
    return sides


@ti.func
def side_band(sides, line_single, line_double):
    """(lo, hi): x may move within [lo, hi) without changing side of any section line, for
    the sides recorded in ``sides`` (an empty band if the bits disagree with each other)."""
    lo = lanes_like(sides, -1e300)
    hi = lanes_like(sides, 1e300)
    for line in ti.static(range(N_LINES)):
        c = section_level(line, line_single, line_double)
        above = side_of(sides, line) > 0
        lo = ti.select(above, ti.max(lo, c), lo)
        hi = ti.select(above, hi, ti.min(hi, c))
    return lo, hi


@ti.func
def hermite_hull(x, v, xb, vb, h):
    """Bounds (lo, hi) of the step's cubic Hermite interpolant of x over the whole step,
    from its Bernstein control points x, x + h v/3, xb − h vb/3, xb (a Bézier curve lies
    in the hull of its control points), and a margin that covers the rounding of the
    interpolant's evaluation many times over."""
    p1 = x + h * v / 3.0
    p2 = xb - h * vb / 3.0
    lo = ti.min(ti.min(x, p1), ti.min(p2, xb))
    hi = ti.max(ti.max(x, p1), ti.max(p2, xb))
    margin = HULL_MARGIN * (1.0 + ti.max(ti.abs(lo), ti.abs(hi)))
    return lo, hi, margin


@ti.func
def surface_quiet(sx, sd, x, v, xb, vb, h, stage: ti.template(), j, constant: ti.template()):
    """Per lane, whether ``first_exit`` would find no crossing of the surface (sx, sd) in
    the plain step: its fast exit (D constant, x monotone and on the branch's side at the
    end); or the gap ≥ 0 at the step's end with no extremum of the gap inside (so the
    search would not even look for one); or the gap's Bernstein bound over the step clear
    of zero (so whatever extremum the search finds lies on the branch's side)."""
    d0, dm, d1 = stage_nodes(stage, Q_D, j)
    quiet = as_mask((sx * xb - sd * d0 >= 0.0) & (v * vb >= 0.0))
    if ti.static(not constant):
        quiet = quiet & ((d0 == dm) & (dm == d1))
    if any(quiet == 0):  # the costlier tests only where some lane needs them
        on_side = gap(1.0, sx, sd, 0.0, x, v, xb, vb, h, stage, j, 0.0, 1.0, constant) >= 0.0
        a, b, c = gap_slope_coefficients(sx, sd, x, v, xb, vb, h, stage, j, 0.0, 1.0)
        quiet = quiet | (on_side & (c * (a + b + c) >= 0.0))
        if any(quiet == 0):
            lo, hi, margin = hermite_hull(x, v, xb, vb, h)
            # D's Bernstein points on the step: d0, 2 dm − (d0 + d1)/2, d1
            b1 = 2.0 * dm - 0.5 * (d0 + d1)
            d_lo, d_hi = ti.min(ti.min(d0, b1), d1), ti.max(ti.max(d0, b1), d1)
            least = ti.select(sx > 0.0, lo, -hi) - ti.select(sd > 0.0, d_hi, -d_lo)
            quiet = quiet | (least >= margin + HULL_MARGIN * ti.abs(d_hi))
    return quiet


@ti.func
def quiet_step(branch, x, v, xb, vb, h, stage: ti.template(), j, band_lo, band_hi, recording,
               keep_hits, constant: ti.template()):
    """Per lane, whether the full search (``event_step``) would give exactly the plain step
    from (x, v) to (xb, vb) on ``branch``, up to counting the section lines that x crosses
    on the way (``count_plain_crossings``): no contact surface of the branch is crossed
    (``surface_quiet``), and, in the recorded window, no crossing needs locating: x is
    monotone and stays inside the band between the section lines around it or crossings
    are only counted (keep_hits = 0), or x turns but the interpolant's hull stays inside
    the band. The same exits of ``first_exit`` and of the section search that find nothing,
    taken before either is entered."""
    monotone = v * vb >= 0.0
    lines_ok = mask_like(branch, True)
    if recording:
        lines_ok = as_mask(monotone & (((xb >= band_lo) & (xb < band_hi)) | (keep_hits == 0)))
        turning = lnot(monotone)
        if any(turning != 0):
            lo, hi, margin = hermite_hull(x, v, xb, vb, h)
            lines_ok = lines_ok | (turning & (lo - margin >= band_lo) & (hi + margin < band_hi))
    quiet = lines_ok
    free = branch == BRANCH_FREE
    # the first (or only) surface: drive x ≥ D, back −x ≥ D, free −x ≥ −D (x ≤ D)
    sx = ti.select(branch == BRANCH_DRIVE, 1.0, -1.0)
    sd = ti.select(free, -1.0, 1.0)
    quiet = quiet & surface_quiet(sx, sd, x, v, xb, vb, h, stage, j, constant)
    # the free branch's second surface: x ≥ −D
    quiet = quiet & (lnot(free) | surface_quiet(1.0, -1.0, x, v, xb, vb, h, stage, j, constant))
    return quiet


@ti.func
def count_plain_crossings(s: ti.template(), p0, plain, xb, recording, mr, line_single,
                          line_double, hit_f: ti.template(), hit_i: ti.template(),
                          n_hits: ti.template(), counts: ti.template(), keep_hits):
    """The section lines that quiet lanes crossed in their plain step (monotone there, so
    at most once each): counted in the record as the section search counts them, and the
    side mask and band moved on."""
    moved = plain & lnot((xb >= s.band_lo) & (xb < s.band_hi))  # left the band: new sides
    if any_lane(moved):
        sides_b = sides_of(xb, line_single, line_double)
        if recording:
            for line in range(N_LINES):  # dynamic: one copy of the code
                side_b = side_of(sides_b, line)
                crossing = moved & (side_b != side_of(s.sides, line))
                if any(crossing != 0):
                    record_crossing(p0, crossing, line, mr, xb, xb, side_b, hit_f, hit_i,
                                    n_hits, counts, keep_hits)
        s.sides = ti.select(moved, sides_b, s.sides)
        s.band_lo, s.band_hi = side_band(s.sides, line_single, line_double)


@ti.func
def section_level(line, line_single, line_double):
    """x of section line 0..3: Ds, −Ds, Dd, −Dd."""
    c = line_single
    if line == 1:
        c = -line_single
    elif line == 2:
        c = line_double
    elif line == 3:
        c = -line_double
    return c


@ti.func
def record_sections(s: ti.template(), p0, mask, mr, x, v, xb, vb, aa, h, m1, branch, sides_b,
                    stage: ti.template(), j, ta, tb, phase0, dphi, load, line_single,
                    line_double, free_damping, keep_hits, hit_f: ti.template(),
                    hit_i: ti.template(), n_hits: ti.template(), counts: ti.template(),
                    constant: ti.template()):
    """Section crossings of the sub-step [ta, tb] from (x, v) to (xb, vb), in the lanes of
    mask (a line changed side, or x has an extremum): split the sub-step at the extremum
    into monotone pieces and locate every crossing on the Hermite interpolant."""
    ab = acceleration(xb, vb, m1, branch, load, s.amplitude, free_damping)
    te = lanes_like(x, 1.0)
    turning = mask & (v * vb < 0.0)
    if any(turning != 0):
        ca, cb, cc = gap_slope_coefficients(1.0, 0.0, x, v, xb, vb, h, stage, j, ta, tb)
        te = ti.select(turning, unit_quadratic_root(turning, ca, cb, cc), te)
    x_e = hermite(te, x, v, xb, vb, h)
    for line in range(N_LINES):
        c = section_level(line, line_single, line_double)
        side_b = side_of(sides_b, line)
        side_e = ti.select(te < 1.0, ti.select(x_e >= c, 1, -1), side_b)
        lo, s_lo = lanes_like(x, 0.0), side_of(s.sides, line)
        for piece in range(2):
            hi, s_hi = te, side_e
            if piece == 1:
                hi, s_hi = lanes_like(x, 1.0), side_b
            crossing = mask & (hi > lo) & (s_hi != s_lo)
            if any(crossing != 0):
                if keep_hits == 0:  # counted, not located
                    record_crossing(p0, crossing, line, mr, lo, lo, s_hi, hit_f, hit_i, n_hits,
                                    counts, keep_hits)
                else:
                    g_lo = gap(lo, 1.0, 0.0, c, x, v, xb, vb, h, stage, j, ta, tb, constant)
                    g_hi = gap(hi, 1.0, 0.0, c, x, v, xb, vb, h, stage, j, ta, tb, constant)
                    tc = locate_root(crossing, lo, hi, s_lo * ti.max(s_lo * g_lo, 0.0),
                                     s_hi * ti.max(s_hi * g_hi, 0.0), 1.0, 0.0, c, x, v, xb, vb,
                                     h, stage, j, ta, tb, constant)
                    vc = hermite(tc, v, aa, vb, ab, h)
                    phase = phase0 + (ta + tc * (tb - ta)) * dphi
                    s.flags |= record_crossing(p0, crossing, line, mr, phase, vc, s_hi, hit_f,
                                               hit_i, n_hits, counts, keep_hits)
            lo, s_lo = hi, s_hi


# ---------------------------------------------------------------- the grid steps


@ti.func
def track_grazing(p0, mask, x, v, xb, vb, h, line_single, line_double, recording,
                  extremes: ti.template(), grazing: ti.template()):
    """The grazing indicator (only in the ``grazing`` variant of the kernel, and in the
    recorded window), in the lanes of mask: where x has an extremum inside the
    (sub-)step from (x, v) to (xb, vb) (v changes sign), its value x_e on the step's
    Hermite interpolant; for each section line c that it turns short of (a maximum below
    c, a minimum above it), the distance |x_e − c| lowers that line's running minimum,
    kept in extremes[p, E_GRAZE + line] (launch sets it to NO_GRAZE: held in memory, not
    in the block's registers, since turning steps are rare). As a parameter moves, a count
    p, q, r or s that changes while this distance goes to 0 marks a grazing bifurcation.

    The same extrema give each line's grazing test function of MODEL.md §10, kept in
    extremes[p, E_NEAREST + line]: x_e − c of the extremum nearest the line, whichever way
    it turns (signed: it changes sign where a pair of crossings appears or disappears)."""
    if ti.static(grazing):  # compile-time: the variant for runs that keep hits
        turning = mask & (v * vb < 0.0)
        if recording and any_lane(turning):
            # dx/dθ = a θ² + b θ + c on the Hermite interpolant (gap_slope_coefficients with
            # sx = 1): c = h v and a + b + c = h vb have opposite signs, so it has one root in
            # (0, 1), found in closed form (x_e is insensitive to the root's last digits)
            a = 6.0 * (x - xb) + 3.0 * h * (v + vb)
            b = -6.0 * (x - xb) - 4.0 * h * v - 2.0 * h * vb
            c = h * v
            root = ti.sqrt(ti.max(b * b - 4.0 * a * c, 0.0))
            q = -0.5 * (b + ti.select(b >= 0.0, root, -root))
            r1 = ti.select(a != 0.0, q / ti.select(a != 0.0, a, 1.0), -1.0)
            r2 = ti.select(q != 0.0, c / ti.select(q != 0.0, q, 1.0), -1.0)
            te = ti.select((r1 >= 0.0) & (r1 <= 1.0), r1, ti.min(ti.max(r2, 0.0), 1.0))
            xe = hermite(te, x, v, xb, vb, h)
            top = v > 0.0  # a maximum
            for lane in range(x.n):  # dynamic: one copy of the update
                if lane_value(turning, lane) != 0:
                    value = lane_value(xe, lane)
                    is_max = lane_value(top, lane) != 0
                    for line in ti.static(range(N_LINES)):
                        level = section_level(line, line_single, line_double)
                        d = ti.select(is_max, level - value, value - level)
                        if d > 0.0:
                            extremes[p0 + lane, E_GRAZE + line] = ti.min(
                                extremes[p0 + lane, E_GRAZE + line], d)
                        g = value - level  # the test function g_L = x_e − L (MODEL.md §10)
                        if ti.abs(g) < ti.abs(extremes[p0 + lane, E_NEAREST + line]):
                            extremes[p0 + lane, E_NEAREST + line] = g


@ti.func
def add_contact_damping(s: ti.template(), mask, m0, mh, m1, h, free_damping):
    """The integral of c0 + h ξ [in contact] over a (sub-)step of length h, by Simpson's
    rule on the step's mesh values, added in the lanes of mask (its time average over the
    window is minus the sum of the two Lyapunov exponents)."""
    s.damping = ti.select(mask, s.damping + h * free_damping, s.damping)
    contact = mask & (s.branch != BRANCH_FREE)
    s.damping = ti.select(
        contact, s.damping + h * (mesh_row(m0, M_H) * mesh_row(m0, M_XI)
                                  + 4.0 * mesh_row(mh, M_H) * mesh_row(mh, M_XI)
                                  + mesh_row(m1, M_H) * mesh_row(m1, M_XI)) / 6.0,
        s.damping)


@ti.func
def event_step(s: ti.template(), p0, todo, xq, vq, aq, recording, mr, stage: ti.template(),
               j, zj, step_dt, phase0, dphi, line_single, line_double, free_damping, keep_hits,
               hit_f: ti.template(), hit_i: ti.template(), n_hits: ti.template(),
               counts: ti.template(), extremes: ti.template(), lyapunov: ti.template(),
               diagnostics: ti.template(), constant: ti.template(),
               grazing: ti.template()):
    """Grid step j for the lanes of ``todo`` (masked, for any L; the engine calls it with one
    lane at a time), cut at every contact event: integrate to the step's end on the current
    branch, find the first exit through a contact surface, redo the sub-step up to it (one
    Newton step on the RK4 solution puts the state on the surface), record the section
    crossings of the sub-step, map the tangent through the saltation matrix, switch branch,
    and go on from there until the step ends.

    (xq, vq, aq): the plain RK4 step's end state and start acceleration, which is the first
    sub-step's integration to the step's end."""
    ta = lanes_like(step_dt, 0.0)
    n_events = int_lanes_like(todo, 0)
    finished = lnot(todo)
    m_next = mesh_node(stage, j, 0, s.branch, constant)  # mesh values at ta after an event
    first = True
    while any(finished == 0):
        act = lnot(finished)
        m0 = mesh_node(stage, j, 0, s.branch, constant)
        mh = mesh_node(stage, j, 1, s.branch, constant)
        started = ta > 0.0
        if any((act & started) != 0):
            m0 = mesh_select(started, m_next, m0)
            mh = mesh_select(started, mesh_at(stage, j, 0.5 * (ta + 1.0), phase0, dphi,
                                              s.branch, constant), mh)
        m1 = mesh_node(stage, j, 2, s.branch, constant)
        tb = lanes_like(ta, 1.0)
        h = (1.0 - ta) * step_dt
        xb, vb, aa = xq, vq, aq
        if not first:
            xb, vb, aa = rk4_step(s.x, s.v, m0, mh, m1, h, s.branch, s.load, s.amplitude,
                                  free_damping)
        first = False
        # ---- the first exit through a contact surface of the branch, as (sx, sd) with
        # gap ≥ 0 inside it: a contact branch has one surface, the free branch two ----
        free = s.branch == BRANCH_FREE
        theta = lanes_like(ta, -1.0)
        sx, sd = lanes_like(ta, 0.0), lanes_like(ta, 0.0)
        searching = act & (n_events < MAX_EVENTS_PER_STEP)
        for surface_index in range(2):  # dynamic: one copy of the search in the kernel
            cx = ti.select(free, ti.select(surface_index == 0, -1.0, 1.0), 1.0 * s.branch)
            cd = ti.select(free, -1.0, 1.0)
            looking = searching & (free | (surface_index == 0))
            if any(looking != 0):
                t_s = first_exit(looking, cx, cd, s.x, s.v, xb, vb, h, stage, j, ta, 1.0,
                                 constant)
                better = looking & (t_s >= 0.0) & ((theta < 0.0) | (t_s < theta))
                theta = ti.select(better, t_s, theta)
                sx = ti.select(better, cx, sx)
                sd = ti.select(better, cd, sd)
        stuck = act & lnot(searching) & (lnot(free) | (stage_value(stage, Q_D, j, 0) > 0.0))
        s.flags |= ti.select(stuck, STATUS_EVENT_LIMIT, 0)
        event = act & (theta >= 0.0)
        rate = lanes_like(ta, 1.0)
        new_branch = s.branch
        if any(event != 0):
            # Cut the step at the crossing and redo it exactly up to there, then one Newton
            # step on the RK4 solution puts the state on the surface.
            t_cut = ti.select(event, ta + theta * (1.0 - ta), tb)
            h_cut, xb_cut, vb_cut, aa_cut, rate_cut, mh_cut, m1_cut = h, xb, vb, aa, rate, mh, m1
            for newton in range(2):  # dynamic: one copy of the step in the kernel
                h_cut = (t_cut - ta) * step_dt
                mh_cut = mesh_at(stage, j, 0.5 * (ta + t_cut), phase0, dphi, s.branch, constant)
                m1_cut = mesh_at(stage, j, t_cut, phase0, dphi, s.branch, constant)
                xb_cut, vb_cut, aa_cut = rk4_step(s.x, s.v, m0, mh_cut, m1_cut, h_cut, s.branch,
                                                  s.load, s.amplitude, free_damping)
                rate_cut = sx * vb_cut - sd * half_backlash_rate(stage, j, t_cut, step_dt,
                                                                 constant)
                if newton == 0:
                    g = sx * xb_cut - sd * mesh_row(m1_cut, M_D)
                    t_cut = ti.select(event & (rate_cut != 0.0),
                                      ti.min(ti.max(t_cut - g / rate_cut / step_dt, ta), 1.0),
                                      t_cut)
            tb = ti.select(event, t_cut, tb)
            h = ti.select(event, h_cut, h)
            mh = mesh_select(event, mh_cut, mh)
            m1 = mesh_select(event, m1_cut, m1)
            xb = ti.select(event, xb_cut, xb)
            vb = ti.select(event, vb_cut, vb)
            aa = ti.select(event, aa_cut, aa)
            rate = ti.select(event, rate_cut, rate)
            # the surface is x = ±D, crossed upwards or downwards
            opens = mesh_row(m1, M_D) > 0.0
            new_branch = ti.select(
                event,
                ti.select(s.branch == BRANCH_DRIVE, ti.select(opens, BRANCH_FREE, BRANCH_BACK),
                          ti.select(s.branch == BRANCH_BACK,
                                    ti.select(opens, BRANCH_FREE, BRANCH_DRIVE),
                                    ti.select((sd < 0.0) & (sx < 0.0), BRANCH_DRIVE,
                                              BRANCH_BACK))),
                s.branch)
            m_next = mesh_select(event, mesh_rebranch(m1, stage, j, tb, new_branch, constant),
                                 m_next)
        # ---- sections on the sub-step [ta, tb] ----
        surface = sx * sd * mesh_row(m1, M_D)  # x of the contact surface crossed, if any
        direction_ev = ti.select(new_branch > s.branch, 1, -1)
        sides_b = int_lanes_like(todo, 0)
        for line in ti.static(range(N_LINES)):
            c = section_level(line, line_single, line_double)
            side_b = ti.select(xb >= c, 1, -1)
            on_surface = event & (ti.abs(c - surface) <= 1e-12 * (1.0 + ti.abs(c)))
            side_b = ti.select(on_surface, direction_ev, side_b)  # the crossing is the event
            sides_b = with_side(sides_b, line, side_b)
        if recording:
            busy = act & ((sides_b != s.sides) | (s.v * vb < 0.0))
            if any(busy != 0):
                record_sections(s, p0, busy, mr, s.x, s.v, xb, vb, aa, h, m1, s.branch, sides_b,
                                stage, j, ta, tb, phase0, dphi, s.load, line_single,
                                line_double, free_damping, keep_hits, hit_f, hit_i, n_hits,
                                counts, constant)
        s.sides = ti.select(act, sides_b, s.sides)
        track_grazing(p0, act, s.x, s.v, xb, vb, h, line_single, line_double, recording,
                      extremes, grazing)
        if ti.static(diagnostics):  # noqa: SIM102 - compile-time branch
            if recording:
                add_contact_damping(s, act, m0, mh, m1, h, free_damping)
        # ---- accept the sub-step ----
        if ti.static(lyapunov):
            rk4_tangent(s, act, m0, mh, m1, h, s.branch, free_damping)
            jumps = event & (rate != 0.0)
            if any(jumps != 0):
                # saltation S = I + (f⁺ − f⁻) ∇gᵀ / (dg/dt), determinant 1:
                # δv ← δv + (a⁺ − a⁻) sx δx / (dg/dt)
                a_minus = acceleration(xb, vb, m1, s.branch, s.load, s.amplitude, free_damping)
                a_plus = acceleration(xb, vb, m_next, new_branch, s.load, s.amplitude,
                                      free_damping)
                jump = (a_plus - a_minus) * sx / rate
                # S·Φ for the saltation S = [[1, 0], [jump, 1]]
                s.phi10 = ti.select(jumps, jump * s.phi00 + s.phi10, s.phi10)
                s.phi11 = ti.select(jumps, jump * s.phi01 + s.phi11, s.phi11)
        s.x = ti.select(act, xb, s.x)
        s.v = ti.select(act, vb, s.v)
        s.branch = ti.select(event, new_branch, s.branch)
        n_events += ti.select(event, 1, 0)
        enter_states(s, p0, contact_state(zj, s.branch), zj, event, recording, counts)
        ta = ti.select(event, tb, ta)
        finished = finished | (act & lnot(event)) | (event & (ta >= 1.0))


@ti.func
def keep_plain(s: ti.template(), p0, mask, m0, mh, m1, xq, vq, step_dt, recording, mr,
               line_single, line_double, free_damping, keep_hits, hit_f: ti.template(),
               hit_i: ti.template(), n_hits: ti.template(), counts: ti.template(),
               extremes: ti.template(), grazing: ti.template(),
               lyapunov: ti.template(), diagnostics: ti.template(), scheme: ti.template()):
    """Keep the plain step (xq, vq) in the lanes of mask: its section crossings counted,
    contact damping, tangent step."""
    if ti.static(scheme == SCHEME_EVENTS):
        count_plain_crossings(s, p0, mask, xq, recording, mr, line_single, line_double, hit_f,
                              hit_i, n_hits, counts, keep_hits)
        track_grazing(p0, mask, s.x, s.v, xq, vq, step_dt, line_single, line_double,
                      recording, extremes, grazing)
    if ti.static(diagnostics):  # noqa: SIM102 - compile-time branch
        if recording:
            add_contact_damping(s, mask, m0, mh, m1, step_dt, free_damping)
    if ti.static(lyapunov):
        rk4_tangent(s, mask, m0, mh, m1, step_dt, s.branch, free_damping)
    s.x = ti.select(mask, xq, s.x)
    s.v = ti.select(mask, vq, s.v)


@ti.func
def plain_step(s: ti.template(), p0, recording, mr, stage: ti.template(), j, zj, step_dt,
               phase0, dphi, line_single, line_double, free_damping, keep_hits,
               hit_f: ti.template(), hit_i: ti.template(), n_hits: ti.template(),
               counts: ti.template(), extremes: ti.template(), lyapunov: ti.template(),
               diagnostics: ti.template(), scheme: ti.template(), constant: ti.template(),
               grazing: ti.template()):
    """Grid step j of the event-located engine: the plain RK4 step in every lane, kept
    where it is quiet; the other lanes through ``event_step``."""
    m0 = mesh_node(stage, j, 0, s.branch, constant)
    mh = mesh_node(stage, j, 1, s.branch, constant)
    m1 = mesh_node(stage, j, 2, s.branch, constant)
    xq, vq, aq = rk4_step(s.x, s.v, m0, mh, m1, step_dt, s.branch, s.load, s.amplitude,
                          free_damping)
    take_plain = mask_like(s.alive, False)
    if ti.static(scheme == SCHEME_EVENTS):
        take_plain = as_mask(s.alive) & quiet_step(s.branch, s.x, s.v, xq, vq, step_dt, stage, j,
                                          s.band_lo, s.band_hi, recording, keep_hits, constant)
    todo = as_mask(s.alive) & lnot(take_plain)
    if not any_lane(lnot(take_plain)):
        # every lane alive and quiet, the common case, as a branch: the next step starts
        # from xq, vq without waiting for the tests (a lane mask would put them in the
        # RK4 chain)
        keep_plain(s, p0, mask_like(s.alive, True), m0, mh, m1, xq, vq, step_dt, recording, mr,
                   line_single, line_double, free_damping, keep_hits, hit_f, hit_i, n_hits,
                   counts, extremes, grazing, lyapunov, diagnostics, scheme)
    else:
        keep_plain(s, p0, take_plain, m0, mh, m1, xq, vq, step_dt, recording, mr, line_single,
                   line_double, free_damping, keep_hits, hit_f, hit_i, n_hits, counts,
                   extremes, grazing, lyapunov, diagnostics, scheme)
        # The lanes that need the full search take it one at a time, as one-lane blocks:
        # events are rare and their search is long and branchy, so masked lanes would
        # mostly wait for each other (measured: the vector form is slower than one lane).
        for lane in range(s.x.n):  # dynamic: one copy of the event search in the kernel
            if lane_value(todo, lane) != 0:
                one = BLOCK_TYPES[1](0)
                take_lane(one, s, lane)
                event_step(one, p0 + lane, mask_like(one.branch, True),
                           lanes_like(one.x, lane_value(xq, lane)),
                           lanes_like(one.x, lane_value(vq, lane)),
                           lanes_like(one.x, lane_value(aq, lane)), recording, mr, stage, j,
                           zj, lanes_like(one.x, lane_value(step_dt, lane)), phase0, dphi,
                           line_single, line_double, free_damping, keep_hits, hit_f, hit_i,
                           n_hits, counts, extremes, lyapunov, diagnostics, constant, grazing)
                put_lane(s, lane, one)
        s.band_lo, s.band_hi = side_band(s.sides, line_single, line_double)


@ti.func
def grid_fixed_step(s: ti.template(), p0, recording, mr, stage: ti.template(), j, zj,
                    step_dt, phase0, dphi, line_single, line_double, free_damping, keep_hits,
                    hit_f: ti.template(), hit_i: ti.template(), n_hits: ti.template(),
                    counts: ti.template(), lyapunov: ti.template(), scheme: ti.template(),
                    constant: ti.template()):
    """Grid step j of fixed-step RK4 as most studies do it: the branch is taken from each
    stage's own x, no event location, sections at grid points (none for bare stepping)."""
    live = s.alive
    xb, vb, x2, x3, x4 = fixed_step(s.x, s.v, stage, j, step_dt, s.load, s.amplitude,
                                    free_damping, constant)
    if ti.static(lyapunov):
        fixed_step_tangent(s, live, s.x, x2, x3, x4, stage, j, step_dt, free_damping, constant)
    if ti.static(scheme == SCHEME_FIXED_STEP):
        s.branch = ti.select(live, contact_branch(xb, table_value(stage, Q_D, j, 2, constant)),
                             s.branch)
        enter_states(s, p0, contact_state(zj, s.branch), zj, live, recording, counts)
        for line in range(N_LINES):
            c = section_level(line, line_single, line_double)
            side_b = ti.select(xb >= c, 1, -1)
            crossing = live & (side_b != side_of(s.sides, line))
            if recording and any(crossing != 0):
                s.flags |= record_crossing(p0, crossing, line, mr,
                                           lanes_like(xb, phase0 + dphi), vb, side_b, hit_f,
                                           hit_i, n_hits, counts, keep_hits)
            s.sides = ti.select(live, with_side(s.sides, line, side_b), s.sides)
    s.x = ti.select(live, xb, s.x)
    s.v = ti.select(live, vb, s.v)


# ---------------------------------------------------------------- per period, per block


@ti.func
def load_lanes(array: ti.template(), p0, column, like):
    """array[p0 + lane, column] for each lane."""
    return ti.Vector([array[p0 + lane, column] for lane in ti.static(range(like.n))], dt=f64)


@ti.func
def start_block(s: ti.template(), point: ti.template(), p0, stage: ti.template(), zone0,
                line_single, line_double):
    """The block's parameters and initial state, from the rows p0 … p0 + L − 1 of point."""
    s.omega = load_lanes(point, p0, P_OMEGA, s.x)
    s.load = load_lanes(point, p0, P_LOAD, s.x)
    s.amplitude = load_lanes(point, p0, P_EPS, s.x) * s.omega * s.omega
    s.period = TWO_PI / s.omega
    s.x = load_lanes(point, p0, P_X0, s.x)
    s.v = load_lanes(point, p0, P_V0, s.x)
    one, zero = lanes_like(s.x, 1.0), lanes_like(s.x, 0.0)
    s.phi00, s.phi01, s.phi10, s.phi11 = one, zero, zero, one
    s.u0, s.u1 = one, zero
    s.branch = contact_branch(s.x, stage_value(stage, Q_D, 0, 0))
    s.state = contact_state(zone0, s.branch)
    s.sides = sides_of(s.x, line_single, line_double)
    s.band_lo, s.band_hi = side_band(s.sides, line_single, line_double)
    s.log_growth, s.damping = zero, zero
    s.x_min, s.v_min, s.fm_min = lanes_like(s.x, 1e300), lanes_like(s.x, 1e300), lanes_like(
        s.x, 1e300)
    s.x_max, s.v_max, s.fm_max = lanes_like(s.x, -1e300), lanes_like(s.x, -1e300), lanes_like(
        s.x, -1e300)
    s.flags = int_lanes_like(s.branch, 0)
    s.alive = mask_like(s.branch, True)


@ti.func
def mark_window_starts(s: ti.template(), p0, mr, n_record, counts: ti.template(),
                       counts_at: ti.template()):
    """Counters at the start of each window K·n of the record (K = ⌊M/n⌋, MODEL.md §5.2)."""
    for n in range(1, counts_at.shape[1] + 1):
        if mr == n_record - (n_record // n) * n:
            for lane in range(s.alive.n):  # dynamic: one copy of the code
                if lane_value(s.alive, lane) != 0:
                    for c in ti.static(range(N_COUNTERS)):
                        counts_at[p0 + lane, n - 1, c] = counts[p0 + lane, c]


@ti.func
def switch_zone(s: ti.template(), p0, stage: ti.template(), j, zj, recording,
                counts: ti.template()):
    """Zone switch at a fixed time: D and k jump, the state does not; the branch follows
    from x and the new D (saltation matrix = identity)."""
    s.branch = ti.select(s.alive, contact_branch(s.x, stage_value(stage, Q_D, j, 0)), s.branch)
    enter_states(s, p0, contact_state(zj, s.branch), zj, s.alive, recording, counts)


@ti.func
def record_history_step(s: ti.template(), p0, i, stage: ti.template(), j,
                        history_f: ti.template(), history_state: ti.template(),
                        constant: ti.template()):
    """x, v, F_m and the state at the start of step j, history slot i."""
    fm = mesh_force(s.x, s.v, mesh_node(stage, j, 0, s.branch, constant), s.branch)
    for lane in range(s.x.n):  # dynamic: one copy of the code
        if lane_value(s.alive, lane) != 0:
            history_f[p0 + lane, i, 0] = lane_value(s.x, lane)
            history_f[p0 + lane, i, 1] = lane_value(s.v, lane)
            history_f[p0 + lane, i, 2] = lane_value(fm, lane)
            history_state[p0 + lane, i] = lane_value(s.state, lane)


@ti.func
def check_divergence(s: ti.template(), divergence_limit):
    """Lanes whose |x| or |v| reached the limit stop (their state stays as it was then)."""
    bounded = (ti.abs(s.x) < divergence_limit) & (ti.abs(s.v) < divergence_limit)
    s.flags |= ti.select(s.alive & lnot(bounded), STATUS_DIVERGED, 0)
    s.alive = s.alive & bounded


@ti.func
def track_extremes(s: ti.template(), stage: ti.template(), j, constant: ti.template()):
    """min/max of x, v and F_m at the step ends of the recorded window."""
    fm = mesh_force(s.x, s.v, mesh_node(stage, j, 2, s.branch, constant), s.branch)
    live = s.alive
    s.x_min = ti.select(live, ti.min(s.x_min, s.x), s.x_min)
    s.x_max = ti.select(live, ti.max(s.x_max, s.x), s.x_max)
    s.v_min = ti.select(live, ti.min(s.v_min, s.v), s.v_min)
    s.v_max = ti.select(live, ti.max(s.v_max, s.v), s.v_max)
    s.fm_min = ti.select(live, ti.min(s.fm_min, fm), s.fm_min)
    s.fm_max = ti.select(live, ti.max(s.fm_max, fm), s.fm_max)


@ti.func
def end_period(s: ti.template(), p0, recording, mr, n_record, strobe: ti.template(),
               monodromy: ti.template(), lyapunov: ti.template()):
    """End of mesh period m: the strobe point, and the tangent map's growth of the running
    tangent vector (renormalised; the map itself kept for the last n_max periods)."""
    live = s.alive
    if recording:
        for lane in range(s.x.n):  # dynamic: one copy of the code
            if lane_value(live, lane) != 0:
                strobe[p0 + lane, mr, 0] = lane_value(s.x, lane)
                strobe[p0 + lane, mr, 1] = lane_value(s.v, lane)
    if ti.static(lyapunov):
        u0 = s.phi00 * s.u0 + s.phi01 * s.u1
        u1 = s.phi10 * s.u0 + s.phi11 * s.u1
        norm = ti.sqrt(u0 * u0 + u1 * u1)
        if recording:
            s.log_growth = ti.select(live, s.log_growth + ti.log(norm), s.log_growth)
            slot = mr - (n_record - monodromy.shape[1])  # the last n_max periods' tangent maps
            if slot >= 0:
                for lane in range(s.x.n):  # dynamic: one copy of the code
                    if lane_value(live, lane) != 0:
                        monodromy[p0 + lane, slot, 0] = lane_value(s.phi00, lane)
                        monodromy[p0 + lane, slot, 1] = lane_value(s.phi01, lane)
                        monodromy[p0 + lane, slot, 2] = lane_value(s.phi10, lane)
                        monodromy[p0 + lane, slot, 3] = lane_value(s.phi11, lane)
        s.u0 = ti.select(live, u0 / norm, s.u0)
        s.u1 = ti.select(live, u1 / norm, s.u1)
        one, zero = lanes_like(s.x, 1.0), lanes_like(s.x, 0.0)
        s.phi00 = ti.select(live, one, s.phi00)
        s.phi01 = ti.select(live, zero, s.phi01)
        s.phi10 = ti.select(live, zero, s.phi10)
        s.phi11 = ti.select(live, one, s.phi11)


@ti.func
def finish_block(s: ti.template(), p0, window, out: ti.template(), extremes: ti.template(),
                 status: ti.template()):
    """The per-point results of the block: TLE, final state, damping, extremes, status."""
    for lane in range(s.x.n):  # dynamic: one copy of the code
        p = p0 + lane
        out[p, O_TLE] = lane_value(s.log_growth, lane) / lane_value(window, lane)
        out[p, O_X_END] = lane_value(s.x, lane)
        out[p, O_V_END] = lane_value(s.v, lane)
        out[p, O_CONTACT_DAMPING] = lane_value(s.damping, lane) / lane_value(window, lane)
        extremes[p, E_X_MIN] = lane_value(s.x_min, lane)
        extremes[p, E_X_MAX] = lane_value(s.x_max, lane)
        extremes[p, E_V_MIN] = lane_value(s.v_min, lane)
        extremes[p, E_V_MAX] = lane_value(s.v_max, lane)
        extremes[p, E_FM_MIN] = lane_value(s.fm_min, lane)
        extremes[p, E_FM_MAX] = lane_value(s.fm_max, lane)
        status[p] = lane_value(s.flags, lane)


# ---------------------------------------------------------------- the kernel


@ti.kernel
def integrate_points(
    point: ti.types.ndarray(dtype=f64, ndim=2),        # (P, 5) ω, F, ε, x0, v0; P = blocks·L
    stage: ti.types.ndarray(dtype=f64, ndim=1),        # (S·24,) stage tables [j, q, i]
    dphi: ti.types.ndarray(dtype=f64, ndim=1),         # (S,) phase width of each step
    phase0: ti.types.ndarray(dtype=f64, ndim=1),       # (S,) phase at each step start
    zone: ti.types.ndarray(dtype=ti.i32, ndim=1),      # (S,) zone of each step
    n_transient: ti.i32,
    n_record: ti.i32,
    history_from: ti.i32,                              # first period kept in the history
    free_damping: f64,
    line_single: f64,                                  # Ds
    line_double: f64,                                  # Dd
    divergence_limit: f64,
    keep_hits: ti.i32,                                 # 0: count crossings, keep none
    block_stride: ti.i32,                              # parallel-loop iterations per block
    strobe: ti.types.ndarray(dtype=f64, ndim=3),       # (P, M, 2) x, v at t = mT
    hit_f: ti.types.ndarray(dtype=f64, ndim=4),        # (P, 4, H, 2) phase, v of crossings
    hit_i: ti.types.ndarray(dtype=ti.i32, ndim=4),     # (P, 4, H, 2) period, direction
    n_hits: ti.types.ndarray(dtype=ti.i32, ndim=2),    # (P, 4) crossings of each line
    counts: ti.types.ndarray(dtype=ti.i32, ndim=2),    # (P, 8) counters, see N_COUNTERS
    counts_at: ti.types.ndarray(dtype=ti.i32, ndim=3), # (P, n_max, 8) counters at window starts
    extremes: ti.types.ndarray(dtype=f64, ndim=2),     # (P, 14) min/max of x, v, F_m; graze
    out: ti.types.ndarray(dtype=f64, ndim=2),          # (P, 4) TLE, final x, v, damping
    monodromy: ti.types.ndarray(dtype=f64, ndim=3),    # (P, n_max, 4) tangent map per period
    status: ti.types.ndarray(dtype=ti.i32, ndim=1),    # (P,) status bits
    history_f: ti.types.ndarray(dtype=f64, ndim=3),    # (PH, L, 3) x, v, F_m at step starts
    history_state: ti.types.ndarray(dtype=ti.i32, ndim=2),  # (PH, L) state 0–4
    lyapunov: ti.template(),
    record_history: ti.template(),
    scheme: ti.template(),
    diagnostics: ti.template(),                        # extremes and contact damping
    lanes: ti.template(),                              # L, points per thread
    constant_tables: ti.template(),                    # all but cos constant within a step
    grazing: ti.template(),                            # track the grazing indicator
):
    """Integrate every point over n_transient + n_record mesh periods; record the window."""
    n_steps = dphi.shape[0]
    for task in range(point.shape[0] // lanes * block_stride):
        if task % block_stride == 0:  # one block per task, see CPU_BLOCK_STRIDE
            p0 = task // block_stride * lanes
            s = BLOCK_TYPES[lanes](0)
            start_block(s, point, p0, stage, zone[0], line_single, line_double)
            for m in range(n_transient + n_record):
                recording = m >= n_transient
                mr = m - n_transient
                if recording:
                    mark_window_starts(s, p0, mr, n_record, counts, counts_at)
                for j in range(n_steps):
                    step_dt = dphi[j] * s.period
                    zj = zone[j]
                    zone_switch = True  # at j = 0, or where the zone changes
                    if j > 0:
                        zone_switch = zj != zone[j - 1]
                    if zone_switch:
                        switch_zone(s, p0, stage, j, zj, recording, counts)
                    if ti.static(record_history):  # noqa: SIM102 - compile-time branch
                        if m >= history_from:
                            record_history_step(s, p0, (m - history_from) * n_steps + j, stage,
                                                j, history_f, history_state, constant_tables)
                    if ti.static(scheme in (SCHEME_FIXED_STEP, SCHEME_BARE)):
                        grid_fixed_step(s, p0, recording, mr, stage, j, zj, step_dt, phase0[j],
                                        dphi[j], line_single, line_double, free_damping,
                                        keep_hits, hit_f, hit_i, n_hits, counts, lyapunov,
                                        scheme, constant_tables)
                    else:
                        plain_step(s, p0, recording, mr, stage, j, zj, step_dt, phase0[j],
                                   dphi[j], line_single, line_double, free_damping, keep_hits,
                                   hit_f, hit_i, n_hits, counts, extremes, lyapunov,
                                   diagnostics, scheme, constant_tables, grazing)
                    check_divergence(s, divergence_limit)
                    if not any_alive(s, scheme):
                        break
                    if ti.static(diagnostics):  # noqa: SIM102 - compile-time branch
                        if recording:
                            track_extremes(s, stage, j, constant_tables)
                if not any_alive(s, scheme):
                    break
                end_period(s, p0, recording, mr, n_record, strobe, monodromy, lyapunov)
            finish_block(s, p0, n_record * s.period, out, extremes, status)
