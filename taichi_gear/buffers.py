"""The host–kernel record: the per-point output buffers of the kernel, declared once.

`launch._launch` allocates these buffers from `KERNEL_BUFFERS` and passes them to
`kernel.integrate_points` in this order. `planning.bytes_per_point` sizes a run's memory
from the same declaration. The column layouts inside the buffers (`E_*`, `O_*`) are named
here too, and the kernel reads them from this module. Adding a buffer takes three steps:
its `Buffer` here, its argument in the kernel's signature at the same place, and its
field in `launch.RawRun`.

This module imports only NumPy and the conventions. It starts no Taichi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .conventions import N_COUNTERS

#: Section lines x = Ds, −Ds, Dd, −Dd (conventions.SECTION_LINES), the kernel's lines 0..3.
N_LINES = 4
#: Columns of ``extremes``: min/max of x, v and F_m over the recorded window; 6..9 the
#: grazing indicator of lines 0..3; 10..13 their grazing test functions (kernel.track_grazing).
E_X_MIN, E_X_MAX, E_V_MIN, E_V_MAX, E_FM_MIN, E_FM_MAX = range(6)
E_GRAZE = 6
E_NEAREST = 10
N_EXTREMES = 14
#: The grazing indicator or test function of a line no extremum came near (the start of
#: their running minima).
NO_GRAZE = 1e300
#: Columns of ``out``: the TLE, the final state, the contact-damping average.
O_TLE, O_X_END, O_V_END, O_CONTACT_DAMPING = range(4)
N_OUT = 4
#: Columns of a point row of the kernel's input (launch.point_array).
N_POINT_PARAMS = 5


@dataclass(frozen=True)
class Sizes:
    """The lengths a run gives the buffers' symbolic dimensions."""

    record: int  # M, recorded mesh periods
    n_max: int  # tangent maps kept (the last n_max recorded periods)
    hits: int  # H, crossings kept per line (at least 1)


@dataclass(frozen=True)
class Buffer:
    """One per-point output buffer: its name, type, initial value (a scalar, or one per
    column of its last dimension) and per-point dimensions (numbers, or the names of
    `Sizes` fields)."""

    name: str
    dtype: object
    fill: object
    dims: tuple

    def shape(self, sizes: Sizes) -> tuple:
        return tuple(getattr(sizes, d) if isinstance(d, str) else d for d in self.dims)

    def allocate(self, points: int, sizes: Sizes) -> np.ndarray:
        return np.full((points, *self.shape(sizes)), self.fill, dtype=self.dtype)

    def nbytes(self, sizes: Sizes) -> int:
        """Bytes for one point."""
        return np.dtype(self.dtype).itemsize * math.prod(self.shape(sizes))


#: The kernel's per-point output buffers, in the order of its arguments.
KERNEL_BUFFERS = (
    Buffer("strobe", np.float64, np.nan, ("record", 2)),          # x, v at t = mT
    Buffer("hit_f", np.float64, np.nan, (N_LINES, "hits", 2)),     # phase, v of crossings
    Buffer("hit_i", np.int32, 0, (N_LINES, "hits", 2)),            # period, direction
    Buffer("n_hits", np.int32, 0, (N_LINES,)),                     # crossings of each line
    Buffer("counts", np.int32, 0, (N_COUNTERS,)),                  # conventions.COUNTER_COLUMNS
    Buffer("counts_at", np.int32, 0, ("n_max", N_COUNTERS)),       # at the window starts
    Buffer("extremes", np.float64,                                 # E_* columns
           np.array([np.nan] * E_GRAZE + [NO_GRAZE] * (N_EXTREMES - E_GRAZE)), (N_EXTREMES,)),
    Buffer("out", np.float64, np.nan, (N_OUT,)),                   # O_* columns
    Buffer("monodromy", np.float64, np.nan, ("n_max", 4)),         # tangent map per period
    Buffer("status", np.int32, 0, ()),                             # conventions.STATUS_*
)


def allocate(points: int, sizes: Sizes) -> dict[str, np.ndarray]:
    """Every kernel buffer for ``points`` points, by name, in the kernel's order."""
    return {b.name: b.allocate(points, sizes) for b in KERNEL_BUFFERS}


def bytes_per_point(sizes: Sizes) -> int:
    """Host memory of one point's kernel buffers and its input row."""
    return sum(b.nbytes(sizes) for b in KERNEL_BUFFERS) + N_POINT_PARAMS * 8
