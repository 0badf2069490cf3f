"""The Taichi kernel: RK4 with located contact events, L parameter points per thread.

``integrate_points`` runs every block of L points (engine.lanes) over the transient and
the recorded window, period by period and grid step by grid step; the points of one
block share the step grid (steps per period and the zone-aligned step phases), so the
mesh tables are read once per block, while ω, F, ε and the time step are per lane. Its
two arguments are the argument pack ``RUN_PACK``, built from the declarations of
:mod:`.contract` (inputs, settings, output buffers, history), and the compile-time
:class:`~.contract.Variant`. The layers below it, from the physics up: ``mesh_lookup``,
``model``, ``integrate``, ``record``, ``events``; ``lanes`` under all of them.

Every func of the engine takes the kernel view ``k`` (contract.KernelView: the pack and
the variant) and, where it works on a block, the block ``s``, the grid step ``step`` and
the sub-step's ``piece``.
"""

import numpy as np
import taichi as ti
from taichi.lang.argpack import ArgPack
from taichi.types.ndarray_type import NdarrayType
from taichi.types.primitive_types import integer_types as INTEGER_TYPES

from taichi_gear.conventions import STATUS_DIVERGED

from .contract import (
    HISTORY_BUFFERS,
    INPUTS,
    KERNEL_BUFFERS,
    P_EPS,
    P_F,
    P_OMEGA,
    P_V0,
    P_X0,
    SETTINGS,
    KernelView,
)
from .events import plain_step
from .lanes import (
    BLOCK_TYPES,
    ENGINEERING_F64,
    STEP_TYPES,
    any_lane,
    f64,
    i32,
    int_lanes_like,
    lanes_like,
    lnot,
    mask_like,
)
from .mesh_lookup import NODE_END, NODE_START, Q_D, TWO_PI, stage_value
from .model import contact_branch, contact_state
from .record import (
    UNBOUNDED,
    end_period,
    enter_states,
    finish_block,
    mark_window_starts,
    record_history_step,
    side_band,
    sides_of,
    track_extremes,
    track_mesh_force,
)

_TAICHI_TYPES = {np.dtype(np.float64): ti.f64, np.dtype(np.int32): ti.i32}


def _taichi_type(dtype):
    return _TAICHI_TYPES[np.dtype(dtype)]


def run_pack_type():
    """The kernel's argument pack, from the contract's declarations."""
    members = {}
    for a in INPUTS + HISTORY_BUFFERS:
        members[a.name] = ti.types.ndarray(dtype=_taichi_type(a.dtype), ndim=a.ndim)
    for b in KERNEL_BUFFERS:
        members[b.name] = ti.types.ndarray(dtype=_taichi_type(b.dtype), ndim=b.ndim)
    for setting in SETTINGS:
        members[setting.name] = _taichi_type(setting.dtype)
    return ti.types.argpack(**members)


RUN_PACK = run_pack_type()


class RunPack(ArgPack):
    """An instance of RUN_PACK, built in one pass. Taichi 1.7.4's ``RUN_PACK(**values)``
    builds each pack twice (the pack, then its cast), finds each member's device slot by a
    scan over the members before it, and makes a class per instance for attribute access;
    with the pack's 40-odd members that doubled the cost of a short launch (2.97 → 6.19
    ms for one point and one period, the Newton and continuation launches). Here the
    slots are counted once, the values are cast on the way in, and no class is made (a
    launch reads the members by key)."""

    _SLOTS = tuple(i - sum(isinstance(a, NdarrayType)
                           for a in list(RUN_PACK.members.values())[:i])
                   for i in range(len(RUN_PACK.members)))

    def _calc_element_true_index(self, old_index):
        return self._SLOTS[old_index]

    def _register_members(self):
        pass


def run_pack(values: dict) -> ArgPack:
    """The kernel's argument pack of ``values`` (by member name: arrays and settings)."""
    entries = {}
    for name, anno in RUN_PACK.members.items():
        value = values[name]
        if isinstance(anno, NdarrayType):
            entries[name] = value
        else:
            entries[name] = int(value) if anno in INTEGER_TYPES else float(value)
    return RunPack(RUN_PACK.members, RUN_PACK.dtype, entries)


@ti.func
def load_lanes(array: ti.template(), p0, column, like):
    """array[p0 + lane, column] for each lane."""
    return ti.Vector([array[p0 + lane, column] for lane in ti.static(range(like.n))], dt=f64)


@ti.func
def start_block(s: ti.template(), k: ti.template(), p0):
    """The block's parameters and initial state, from the rows p0 … p0 + L − 1 of the
    points."""
    s.p0 = p0
    s.omega = load_lanes(k.run.point, p0, P_OMEGA, s.x)
    s.F = load_lanes(k.run.point, p0, P_F, s.x)
    s.eps_omega2 = load_lanes(k.run.point, p0, P_EPS, s.x) * s.omega * s.omega
    s.period = TWO_PI / s.omega
    s.x = load_lanes(k.run.point, p0, P_X0, s.x)
    s.v = load_lanes(k.run.point, p0, P_V0, s.x)
    one, zero = lanes_like(s.x, 1.0), lanes_like(s.x, 0.0)
    s.phi00, s.phi01, s.phi10, s.phi11 = one, zero, zero, one
    s.u0, s.u1 = one, zero
    s.branch = contact_branch(s.x, stage_value(k, Q_D, 0, 0))
    s.state = contact_state(k.run.zone[0], s.branch)
    s.sides = sides_of(s.x, k)
    s.band_lo, s.band_hi = side_band(s.sides, k)
    s.log_growth, s.damping = zero, zero
    s.x_min, s.v_min, s.fm_min = (lanes_like(s.x, UNBOUNDED), lanes_like(s.x, UNBOUNDED),
                                  lanes_like(s.x, UNBOUNDED))
    s.x_max, s.v_max, s.fm_max = (lanes_like(s.x, -UNBOUNDED), lanes_like(s.x, -UNBOUNDED),
                                  lanes_like(s.x, -UNBOUNDED))
    for name in ti.static(ENGINEERING_F64):
        s[name] = zero
    s.flags = int_lanes_like(s.branch, 0)
    s.alive = mask_like(s.branch, True)


@ti.func
def switch_zone(s: ti.template(), k: ti.template(), step: ti.template()):
    """Zone switch at a fixed time: D and k jump, the state does not; the branch follows
    from x and the new D (saltation matrix = identity)."""
    s.branch = ti.select(s.alive, contact_branch(s.x, stage_value(k, Q_D, step.j, 0)),
                         s.branch)
    enter_states(s, k, contact_state(step.zone, s.branch), step.zone, s.alive)


@ti.func
def check_divergence(s: ti.template(), k: ti.template()):
    """Lanes whose |x| or |v| reached the limit stop (their state stays as it was then)."""
    limit = k.run.divergence_limit
    bounded = (ti.abs(s.x) < limit) & (ti.abs(s.v) < limit)
    s.flags |= ti.select(s.alive & lnot(bounded), STATUS_DIVERGED, 0)
    s.alive = s.alive & bounded


@ti.func
def stop_finished(s: ti.template(), k: ti.template(), m):
    """Lanes that have run their own number of periods (``periods``) after period m stop,
    their state kept, as after divergence but with no status bit: a pass of several
    periods in one launch, each point its own."""
    periods = ti.Vector([k.run.periods[s.p0 + lane] for lane in ti.static(range(s.x.n))],
                        dt=i32)
    s.alive = s.alive & (periods > m + 1)


@ti.func
def any_alive(s: ti.template(), k: ti.template()):
    """Whether any lane of the block is still integrating (through ``any_lane`` for the
    engine; a replacement scheme brings its own test)."""
    alive = False
    if ti.static(k.variant.replaced):
        alive = k.variant.scheme.any_alive(s)
    else:
        alive = any_lane(s.alive)
    return alive


@ti.func
def grid_step(s: ti.template(), k: ti.template(), step: ti.template(), m):
    """Grid step ``step`` of mesh period m: the zone switch at its start, the history, the
    step itself (the engine's, or the variant's replacement scheme), divergence and the
    extremes."""
    j = step.j
    zone_switch = True  # at j = 0, or where the zone changes
    if j > 0:
        zone_switch = step.zone != k.run.zone[j - 1]
    if zone_switch:
        switch_zone(s, k, step)
        if s.recording:
            track_mesh_force(s, k, j, NODE_START)
    # (a scheme with history samples of its own takes them itself)
    own = ti.static(k.variant.history and not hasattr(k.variant.scheme, "history_samples"))
    if ti.static(own):  # noqa: SIM102 - compile-time branch
        if m >= k.run.history_from:
            record_history_step(s, k, (m - k.run.history_from) * k.run.dphi.shape[0] + j, j)
    if ti.static(k.variant.replaced):
        k.variant.scheme.grid_step(s, k, step)
    else:
        plain_step(s, k, step)
    check_divergence(s, k)


class _SchemeBlocks:
    """``BLOCKS[scheme, lanes]``: the block struct of a kernel variant, the engine's or a
    replacement scheme's own (``scheme.block_types``, where it keeps members of its own);
    a subscript, which Taichi's kernel compiler evaluates in Python."""

    def __getitem__(self, key):
        scheme, lanes = key
        return getattr(scheme, "block_types", BLOCK_TYPES)[lanes]


BLOCKS = _SchemeBlocks()


@ti.func
def finish_scheme(s: ti.template(), k: ti.template()):
    """A replacement scheme's own per-point results (``scheme.finish_block``), if any."""
    if ti.static(hasattr(k.variant.scheme, "finish_block")):
        k.variant.scheme.finish_block(s, k)


@ti.kernel
def integrate_points(run: RUN_PACK, variant: ti.template()):
    """Integrate every point over n_transient + n_record mesh periods; record the window."""
    k = ti.static(KernelView(run, variant))
    lanes = ti.static(variant.lanes)
    n_steps = run.dphi.shape[0]
    for task in range(run.point.shape[0] // lanes * run.block_stride):
        if task % run.block_stride == 0:  # one block per task, see lanes.CPU_BLOCK_STRIDE
            s = BLOCKS[variant.scheme, lanes](0)
            start_block(s, k, task // run.block_stride * lanes)
            for m in range(run.n_transient + run.n_record):
                s.window_period = m - run.n_transient
                s.recording = ti.select(m >= run.n_transient, 1, 0)
                if s.recording:
                    mark_window_starts(s, k)
                for j in range(n_steps):
                    step = STEP_TYPES[lanes](j=j, zone=run.zone[j], phase0=run.phase0[j],
                                             dphi=run.dphi[j], dt=run.dphi[j] * s.period)
                    grid_step(s, k, step, m)
                    if not any_alive(s, k):
                        break
                    if s.recording:
                        track_mesh_force(s, k, j, NODE_END)
                        if ti.static(variant.diagnostics):
                            track_extremes(s, k, j)
                if not any_alive(s, k):
                    break
                end_period(s, k)
                if ti.static(variant.own_periods):
                    stop_finished(s, k, m)
                    if not any_alive(s, k):
                        break
            finish_block(s, k)
            finish_scheme(s, k)
