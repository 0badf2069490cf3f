"""The host–kernel contract, declared once: what the kernel is given and what it returns.

The kernel ``engine.kernel.integrate_points`` takes one argument pack, built from the
declarations below, and one compile-time :class:`Variant`:

* ``INPUTS``: the points and the step grid (arrays the host fills);
* ``SETTINGS``: the run's scalars;
* ``KERNEL_BUFFERS``: the per-point output buffers, each with its dtype, fill and
  per-point dimensions (numbers, or the names of :class:`Sizes` fields);
* ``HISTORY_BUFFERS``: a single trajectory's step-by-step history.

From the same declarations ``engine.kernel`` builds the argument pack's type, ``launch``
allocates the buffers, fills the pack and builds :class:`RawRun` (one field per buffer),
``merge_runs`` and the tiles iterate over the fields, and ``planning`` sizes the memory.
Adding an output buffer is one :class:`Buffer` below and the kernel code that writes it.

This module imports only NumPy and the conventions. It starts no Taichi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, make_dataclass
from typing import NamedTuple

import numpy as np

# N_LINES: the kernel's section lines 0..3 (conventions.SECTION_LINES), for its modules
from taichi_gear.conventions import N_COUNTERS, N_LINES, N_STATES

#: Columns of ``extremes``: min/max of x, v and F_m over the recorded window.
E_X_MIN, E_X_MAX, E_V_MIN, E_V_MAX, E_FM_MIN, E_FM_MAX = range(6)
N_EXTREMES = 6
#: Where no extremum came near a line: the start value of the running minima ``graze`` and
#: ``nearest`` (NaN in a RawRun).
NO_GRAZE = 1e300
#: Columns of ``work`` (the exact integrator's, engine.exact): grid steps taken whole,
#: closed-form evaluations in the located search, pieces begun at a contact event.
W_WHOLE, W_EVALUATIONS, W_EVENTS = range(3)
N_WORK = 3
#: Columns of ``mesh_force_range`` (the least and the greatest F_m) and of ``dte_moments``
#: (∫x dt and ∫x² dt), over the recorded window.
F_LEAST, F_GREATEST = range(2)
DTE_FIRST, DTE_SECOND = range(2)
#: Columns of a point row of the kernel's input (launch.point_array): ω, F, ε, x0, v0.
P_OMEGA, P_F, P_EPS, P_X0, P_V0 = range(5)
N_POINT_PARAMS = 5


#: What a buffer's values need, where a run without it gives NaN (launch._raw_run): the
#: Lyapunov tangent (numerics.lyapunov), or the diagnostics (a trajectory's extremes and
#: damping average).
NEEDS_LYAPUNOV, NEEDS_DIAGNOSTICS = "lyapunov", "diagnostics"

#: How the launches of one record cut into consecutive parts join, for each buffer
#: (launch.join_records): strobe points concatenated along the record; the kept crossings
#: of each part in order, the first H of all (their periods counted from the whole
#: record's start); summed; the first part's; the minima of the even columns and the
#: maxima of the odd ones (the extremes); the smallest, NaN ignored; the smallest in
#: magnitude, its sign kept (a signed distance), NaN ignored; the mean weighted by each
#: part's periods; the last part's; the bits of all, with STATUS_HIT_OVERFLOW where the
#: joined crossings overflow the kept ones; the largest, NaN ignored.
JOIN_CONCAT, JOIN_HITS, JOIN_HIT_PERIODS, JOIN_SUM, JOIN_FIRST = (
    "concat", "hits", "hit periods", "sum", "first")
JOIN_RANGE, JOIN_MIN, JOIN_NEAREST, JOIN_MEAN, JOIN_LAST, JOIN_BITS, JOIN_MAX = (
    "range", "min", "nearest", "mean", "last", "bits", "max")
JOINS = (JOIN_CONCAT, JOIN_HITS, JOIN_HIT_PERIODS, JOIN_SUM, JOIN_FIRST, JOIN_RANGE,
         JOIN_MIN, JOIN_NEAREST, JOIN_MEAN, JOIN_LAST, JOIN_BITS, JOIN_MAX)


@dataclass(frozen=True)
class Sizes:
    """The lengths a run gives the buffers' symbolic dimensions."""

    record: int  # M, recorded mesh periods
    n_max: int  # tangent maps kept (the last n_max recorded periods)
    hits: int  # H, crossings kept per line (at least 1)


@dataclass(frozen=True)
class Buffer:
    """One per-point output buffer: its name (also its RawRun field), type, initial value
    (a scalar), per-point dimensions (numbers, or the names of `Sizes` fields), what it
    holds, how the launches of a record cut into parts join (one of JOINS), and how a
    settled point of a staged run gets its value (analysis.stages): from its orbit
    (``from_orbit``: its strobe points, end state, counts and status), from one pass round
    its orbit (``orbit_pass``: the sums of that pass scaled to the record, the extremes as
    they are), or ``empty``, as where nothing was recorded."""

    name: str
    dtype: object
    fill: object
    dims: tuple
    doc: str
    join: str
    from_orbit: bool = False
    orbit_pass: bool = False
    needs: str | None = None  # NEEDS_*: NaN in a RawRun of a run without it

    @property
    def running_minimum(self) -> bool:
        """Whether it starts at NO_GRAZE, a running minimum's start value: a RawRun holds
        NaN where it is still there (nothing came near; launch._raw_run)."""
        return self.fill == NO_GRAZE

    @property
    def empty(self):
        """Its value in a RawRun where nothing was recorded: the fill, or NaN for a running
        minimum."""
        return np.nan if self.running_minimum else self.fill

    def empty_rows(self, points: int, sizes: Sizes) -> np.ndarray:
        """``points`` rows of ``empty``: a RawRun's value where nothing was recorded."""
        return np.full((points, *self.shape(sizes)), self.empty, dtype=self.dtype)

    @property
    def ndim(self) -> int:
        """Dimensions of the whole buffer, the point's included."""
        return 1 + len(self.dims)

    def shape(self, sizes: Sizes) -> tuple:
        return tuple(getattr(sizes, d) if isinstance(d, str) else d for d in self.dims)

    def allocate(self, points: int, sizes: Sizes) -> np.ndarray:
        return np.full((points, *self.shape(sizes)), self.fill, dtype=self.dtype)

    def nbytes(self, sizes: Sizes) -> int:
        """Bytes for one point."""
        return np.dtype(self.dtype).itemsize * math.prod(self.shape(sizes))


@dataclass(frozen=True)
class Input:
    """One input array of the kernel (not per point): name, dtype, dimensions, contents."""

    name: str
    dtype: object
    ndim: int
    doc: str


@dataclass(frozen=True)
class Setting:
    """One scalar of the run."""

    name: str
    dtype: object
    doc: str


INPUTS = (
    Input("point", np.float64, 2, "(P, 5) ω, F, ε, x0, v0 of each point (P_* columns)"),
    Input("stage", np.float64, 1, "(S·24,) stage tables, flat and step-major [j, q, i]"),
    Input("dphi", np.float64, 1, "(S,) phase width of each step"),
    Input("phase0", np.float64, 1, "(S,) mesh phase at each step's start"),
    Input("zone", np.int32, 1, "(S,) zone of each step (0 double, 1 single)"),
    Input("forcing", np.float64, 1, "(S·4,) cos 2πφ, sin 2πφ at each step's start, then at "
          "its end (the exact integrator's forcing, engine.exact)"),
    Input("periods", np.int32, 1, "(P,) mesh periods each point runs, at most n_transient + "
          "n_record: in the own_periods variant a point stops after its own, its state "
          "kept (a pass of mixed periods, launch.run_passes)"),
)

SETTINGS = (
    Setting("n_transient", np.int32, "mesh periods run before the record"),
    Setting("n_record", np.int32, "recorded mesh periods M"),
    Setting("record_offset", np.int32, "the record's first period within a longer record cut "
            "into launches (0: the record is whole)"),
    Setting("record_whole", np.int32, "the periods of that whole record (n_record when "
            "whole): the windows K·n of counts_at are its own"),
    Setting("history_from", np.int32, "first period kept in the history"),
    Setting("free_damping", np.float64, "damping c0 while disengaged (MODEL.md §7; else 0)"),
    Setting("line_single", np.float64, "section line Ds"),
    Setting("line_double", np.float64, "section line Dd"),
    Setting("divergence_limit", np.float64, "|x| or |v| at which a point stops"),
    Setting("keep_hits", np.int32, "0: crossings only counted, none kept"),
    Setting("block_stride", np.int32, "parallel-loop iterations per block"),
)

#: The kernel's per-point output buffers.
KERNEL_BUFFERS = (
    Buffer("strobe", np.float64, np.nan, ("record", 2),
           "x, v at the ends of the M recorded mesh periods (NaN after divergence)",
           JOIN_CONCAT, from_orbit=True),
    Buffer("hit_phase", np.float64, np.nan, (N_LINES, "hits"),
           "mesh phase of the first H crossings of each section line", JOIN_HITS),
    Buffer("hit_v", np.float64, np.nan, (N_LINES, "hits"), "velocity at those crossings",
           JOIN_HITS),
    Buffer("hit_period", np.int32, 0, (N_LINES, "hits"),
           "recorded period (0-based) of those crossings", JOIN_HIT_PERIODS),
    Buffer("hit_direction", np.int32, 0, (N_LINES, "hits"),
           "+1 (x increasing) or −1 (towards the back side) for those crossings", JOIN_HITS),
    Buffer("n_hits", np.int32, 0, (N_LINES,),
           "crossings of each line (exact, even beyond H)", JOIN_SUM),
    Buffer("counts", np.int32, 0, (N_COUNTERS,),
           "crossings towards the back side of each line (0–3) and state entries of the "
           "events convention (4–7) over the recorded window (conventions.COUNTER_COLUMNS)",
           JOIN_SUM, from_orbit=True),
    Buffer("counts_at", np.int32, 0, ("n_max", N_COUNTERS),
           "the same counters at the start of the window K·n, K = ⌊M/n⌋", JOIN_FIRST),
    Buffer("extremes", np.float64, np.nan, (N_EXTREMES,),
           "min/max of x, v and F_m over the recorded window (E_* columns; NaN without "
           "diagnostics)", JOIN_RANGE, needs=NEEDS_DIAGNOSTICS),
    Buffer("graze", np.float64, NO_GRAZE, (N_LINES,),
           "grazing indicator of each section line: the smallest distance at which an "
           "extremum of x turned short of the line in the recorded window (NaN if none did, "
           "and in runs that keep no hits, which compile without it); record.track_grazing",
           JOIN_MIN),
    Buffer("nearest", np.float64, NO_GRAZE, (N_LINES,),
           "the grazing test function of each section line (MODEL.md §10): x_e − L of the "
           "extremum of x nearest to the line L, signed (NaN as for graze)", JOIN_NEAREST),
    Buffer("tle", np.float64, np.nan, (),
           "finite-time top Lyapunov exponent over the recorded window (NaN when not "
           "computed or diverged)", JOIN_MEAN, needs=NEEDS_LYAPUNOV),
    Buffer("monodromy", np.float64, np.nan, ("n_max", 2, 2),
           "tangent maps of the last n_max recorded mesh periods, saltation included; their "
           "product over n periods is the monodromy matrix of a period-n orbit", JOIN_LAST,
           needs=NEEDS_LYAPUNOV),
    Buffer("contact_damping", np.float64, np.nan, (),
           "time average of c0 + h ξ [in contact] over the window (minus the sum of the two "
           "Lyapunov exponents; NaN without diagnostics)", JOIN_MEAN,
           needs=NEEDS_DIAGNOSTICS),
    Buffer("final_state", np.float64, np.nan, (2,), "x, v at the end of the run",
           JOIN_LAST, from_orbit=True),
    Buffer("status", np.int32, 0, (), "status bits (conventions.STATUS_*)",
           JOIN_BITS, from_orbit=True),
    Buffer("work", np.int32, 0, (N_WORK,),
           "the exact integrator's work (W_* columns): grid steps taken whole by the "
           "propagator, closed-form evaluations of the located search, and pieces begun "
           "at a contact event (0 for RK4)", JOIN_SUM),
    Buffer("state_time", np.float64, 0.0, (N_STATES,),
           "time spent in each meshing state over the recorded window (conventions.STATE_*)",
           JOIN_SUM, orbit_pass=True),
    Buffer("impacts", np.int32, 0, (),
           "back-side impacts (entries into back-side contact) over the recorded window",
           JOIN_SUM, orbit_pass=True),
    Buffer("impact_speed", np.float64, 0.0, (),
           "the largest |v| at a back-side impact over the recorded window (0 if none)",
           JOIN_MAX, orbit_pass=True),
    Buffer("dte_moments", np.float64, 0.0, (2,),
           "∫x dt and ∫x² dt over the recorded window (DTE_* columns; record.add_dte_moments)",
           JOIN_SUM, orbit_pass=True),
    Buffer("mesh_force_range", np.float64, np.nan, (2,),
           "the least and the greatest dynamic mesh force F_m over the recorded window "
           "(F_* columns; record.track_mesh_force)", JOIN_RANGE, orbit_pass=True),
)

#: A single trajectory's history (allocated for the points with a history, else for one).
HISTORY_BUFFERS = (
    Input("history_f", np.float64, 3, "(P_h, L, 3) x, v, F_m at every step start"),
    Input("history_state", np.int32, 2, "(P_h, L) the meshing state 0–4 there"),
)

#: The RawRun fields the host adds to the buffers.
HOST_FIELDS = (
    ("history", "dict of (P_h, L) arrays t, x, v, Fm, state (when requested), else None"),
    ("steps_per_period", "(P,) S used for each point"),
)


def _raw_run_doc() -> str:
    lines = ["What the kernel recorded for P points (arrays indexed by point first): one field",
             "per kernel buffer (contract.KERNEL_BUFFERS), and the host's fields.", "",
             "Attributes:"]
    for b in KERNEL_BUFFERS:
        shape = ", ".join(["P", *(str(d) for d in b.dims)])
        lines.append(f"    {b.name}: ({shape}) {b.doc}.")
    lines += [f"    {name}: {doc}." for name, doc in HOST_FIELDS]
    return "\n".join(lines)


RawRun = make_dataclass("RawRun", [b.name for b in KERNEL_BUFFERS]
                        + [name for name, _ in HOST_FIELDS], namespace={"__doc__": _raw_run_doc()})
RawRun.__module__ = __name__


def allocate(points: int, sizes: Sizes) -> dict[str, np.ndarray]:
    """Every kernel buffer for ``points`` points, by name, in the declaration's order."""
    return {b.name: b.allocate(points, sizes) for b in KERNEL_BUFFERS}


def bytes_per_point(sizes: Sizes) -> int:
    """Host memory of one point's kernel buffers and its input row and periods."""
    return sum(b.nbytes(sizes) for b in KERNEL_BUFFERS) + N_POINT_PARAMS * 8 + 4  # + periods


@dataclass(frozen=True)
class Variant:
    """The compile-time switches of the kernel (one compiled kernel per distinct variant).

    Attributes:
        lanes: points per thread (lanes.LANE_CHOICES).
        lyapunov: the tangent map, TLE and monodromy.
        history: a single trajectory's step-by-step history.
        diagnostics: the extremes and the contact-damping average.
        constant_tables: every table but the forcing cosine is constant within a step.
        grazing: the grazing indicator and test functions (runs that keep hits).
        fast_path: keep the plain RK4 step where it is quiet; off, every step takes the
            full event and section search (the test that the fast path changes no bit).
        scheme: None for the engine's grid step; or a replacement, an object with the
            ti.funcs ``grid_step(s, step, k)`` and ``any_alive(s)`` (the fixed-step schemes
            of the repository's benchmarks/).
        own_periods: each point stops after its own number of periods (the input
            ``periods``): passes of mixed periods. Off, the check is not compiled (it cost
            maps 10% when it was always there).
    """

    lanes: int
    lyapunov: bool
    history: bool = False
    diagnostics: bool = False
    constant_tables: bool = False
    grazing: bool = False
    fast_path: bool = True
    scheme: object = None
    own_periods: bool = False

    @property
    def replaced(self) -> bool:
        """Whether a replacement scheme takes the engine's grid step."""
        return self.scheme is not None

    def describe(self) -> str:
        """One line for the compilation notice."""
        return (f"lyapunov={'on' if self.lyapunov else 'off'}, "
                f"history={'on' if self.history else 'off'}"
                + (", diagnostics" if self.diagnostics else "")
                + ("" if self.fast_path else ", full search")
                + ("" if self.scheme is None else f", scheme={self.scheme.__name__}")
                + f", lanes={self.lanes}" + (", constant tables" if self.constant_tables else "")
                + (", grazing" if self.grazing else "")
                + (", own periods" if self.own_periods else ""))


class KernelView(NamedTuple):
    """What every func of the engine gets as its compile-time argument ``k``: the kernel's
    argument pack (``k.run.stage``, ``k.run.counts``, ``k.run.line_single``, …) and its
    variant (``ti.static(k.variant.lyapunov)``). A tuple, so that ``ti.static`` takes it."""

    run: object
    variant: Variant
