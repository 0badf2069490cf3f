"""Lane blocks: L parameter points per kernel thread, in the lanes of vector registers.

Every quantity of a block's state is a ``ti.Vector`` of L lanes, and every branch of the
algorithm is a lane mask and ``ti.select``. L is a compile-time constant: L = 1 is the GPU
form (one point per thread), L = ``CPU_LANES`` lets LLVM keep the lanes in SIMD registers.
A lane computes exactly what it would compute alone, so results do not depend on L, bit for
bit.

Masks are boolean lane vectors (LLVM keeps them in mask registers); a test is negated as
``lnot(a < b)``, never rewritten as ``a >= b``, so that a NaN lane takes the same way as in
the scalar algorithm.

The lowest layer of the kernel: it imports only Taichi.
"""

import taichi as ti

f64 = ti.f64
i32 = ti.i32

#: Points per thread on the CPU backends: the lanes of one block.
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
#: The lane counts a kernel can be compiled for.
LANE_CHOICES = (1, 2, 4, 8, 16, 32)


def lanes_for(arch: str, scheme: object = None) -> tuple[int, int]:
    """(lanes per thread, block stride) for the Taichi arch in use ("x64", "cuda", …); on a
    CPU, a replacement scheme may name its own lane count (``scheme.cpu_lanes``)."""
    if arch in ("x64", "arm64"):
        return getattr(scheme, "cpu_lanes", CPU_LANES), CPU_BLOCK_STRIDE
    return GPU_LANES, GPU_BLOCK_STRIDE


def max_points_per_launch(lanes: int, stride: int) -> int:
    """Points one launch can take: the parallel loop's index is an i32."""
    return (2**31 - 1) // stride * lanes


#: The block's per-lane members, by type. The parameters come first, then the state:
#: x, v, the branch (conventions.BRANCH_*), the meshing state 0–4, the side mask (bit i set:
#: x on or above section line i) and the band [lo, hi) in which x keeps its sides; the
#: tangent map since the period began (phi) and the running tangent vector (u); the
#: window's sums and extremes: the engineering sums (the time since the lane's meshing
#: state last changed, whose state's total it then joins in the point's buffer, and ∫x and
#: ∫x²: few members, for every member of the block is carried through the whole loop, the
#: transient's included); the status bits and the alive mask.
ENGINEERING_F64 = ("state_clock", "dte_first", "dte_second")
BLOCK_F64 = ("omega", "F", "eps_omega2", "period", "x", "v", "band_lo", "band_hi",
             "phi00", "phi01", "phi10", "phi11", "u0", "u1", "log_growth", "damping",
             "x_min", "x_max", "v_min", "v_max", "fm_min", "fm_max", *ENGINEERING_F64)
BLOCK_I32 = ("branch", "state", "sides", "flags")
#: What the full search of a step (events.event_step) changes in a block, and what it
#: reads besides: the members a one-lane block copies in and out.
ONE_LANE_WRITES = ("x", "v", "branch", "state", "sides", "phi00", "phi01", "phi10", "phi11",
                   "damping", "flags", "fm_min", "fm_max", *ENGINEERING_F64)
ONE_LANE_READS = ("F", "eps_omega2") + ONE_LANE_WRITES


def block_type(lanes: int, extra_f64: tuple = (), extra_i32: tuple = (),
               extra_scalars: tuple = ()):
    """The Taichi struct of one block: the per-lane members (vectors of L lanes), and where
    the block is: its first point ``p0``, and the recorded period ``window_period`` (the
    period's index in the record; ``recording`` is 1 there, 0 in the transient).

    A replacement scheme may add members of its own: float64 and i32 lane vectors, and
    float64 numbers shared by the block (``extra_*``; engine.exact's propagator cache)."""
    vec = ti.types.vector(lanes, f64)
    ivec = ti.types.vector(lanes, i32)
    members = ({name: vec for name in BLOCK_F64 + tuple(extra_f64)}
               | {name: ivec for name in BLOCK_I32 + tuple(extra_i32)}
               | {name: f64 for name in extra_scalars})
    return ti.types.struct(**members, alive=ti.types.vector(lanes, ti.u1),
                           p0=i32, recording=i32, window_period=i32)


def step_type(lanes: int):
    """The struct of one grid step: its index j, zone, start phase and phase width, and the
    time step dt of each lane."""
    return ti.types.struct(j=i32, zone=i32, phase0=f64, dphi=f64,
                           dt=ti.types.vector(lanes, f64))


def piece_type(lanes: int):
    """The struct of one sub-step of grid step j, from fraction ta to tb of the step: from
    (x, v) to (xb, vb), of length h in time (lane vectors but j)."""
    vec = ti.types.vector(lanes, f64)
    return ti.types.struct(x=vec, v=vec, xb=vec, vb=vec, h=vec, ta=vec, tb=vec, j=i32)


BLOCK_TYPES = {lanes: block_type(lanes) for lanes in LANE_CHOICES}
STEP_TYPES = {lanes: step_type(lanes) for lanes in LANE_CHOICES}
PIECE_TYPES = {lanes: piece_type(lanes) for lanes in LANE_CHOICES}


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
    """Lane ``lane`` of block s as the one-lane block ``one``: the members of
    ONE_LANE_READS, and where it is (its point is s.p0 + lane)."""
    for name in ti.static(ONE_LANE_READS):
        one[name][0] = lane_value(s[name], lane)
    one.p0 = s.p0 + lane
    one.recording = s.recording
    one.window_period = s.window_period


@ti.func
def put_lane(s: ti.template(), lane, one: ti.template()):
    """The members of ONE_LANE_WRITES back from the one-lane block into lane ``lane``."""
    for name in ti.static(ONE_LANE_WRITES):
        s[name] = with_lane(s[name], lane, one[name][0])


@ti.func
def lane_step(step: ti.template(), lane):
    """Lane ``lane`` of a grid step, as a one-lane step."""
    return STEP_TYPES[1](j=step.j, zone=step.zone, phase0=step.phase0, dphi=step.dphi,
                         dt=ti.Vector([lane_value(step.dt, lane)], dt=f64))
