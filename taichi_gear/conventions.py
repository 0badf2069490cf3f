"""The conventions every layer shares: numbers and names fixed by MODEL.md, written once.

This module imports nothing of taichi_gear (and nothing but the standard library), so the
kernel, the classification, the files and the plots can all read it without importing
each other.
"""

from __future__ import annotations

import math

# ---------------------------------------------------------------- the model (MODEL.md §1–§3)

#: Zones of the mesh cycle (MODEL.md §1): rows of every per-zone table.
ZONE_DOUBLE = 0
ZONE_SINGLE = 1

#: Branches of the piecewise right-hand side (MODEL.md §2): back-side contact, teeth
#: apart, drive-side contact.
BRANCH_BACK = -1
BRANCH_FREE = 0
BRANCH_DRIVE = 1

#: The five meshing states of MODEL.md §3, in the order of a trajectory's history/state.
STATE_NAMES = (
    "double-tooth drive-side",
    "single-tooth drive-side",
    "teeth disengaged",
    "single-tooth back-side",
    "double-tooth back-side",
)
#: Their numbers (the kernel's ``state``, a history's ``state``).
STATE_DOUBLE_DRIVE, STATE_SINGLE_DRIVE, STATE_DISENGAGED, STATE_SINGLE_BACK, \
    STATE_DOUBLE_BACK = range(len(STATE_NAMES))
N_STATES = len(STATE_NAMES)

# ---------------------------------------------------------------- sections (MODEL.md §5)

#: Section names, in the order of the kernel's lines 0..3.
SECTIONS = ("p", "q", "r", "s")
N_LINES = len(SECTIONS)
#: The line x = ±D each section counts crossings of.
SECTION_LINES = {"p": "Ds", "q": "-Ds", "r": "Dd", "s": "-Dd"}
#: Counter columns of each counting convention in the kernel's counters: crossings of the
#: section lines towards the back side (§5), or entries into the states they stand for (§5.1).
COUNTER_COLUMNS = {"sections": slice(0, N_LINES), "events": slice(N_LINES, 2 * N_LINES)}
N_COUNTERS = 2 * N_LINES
#: The events convention's columns (MODEL.md §5.1): p counts entries into disengagement
#: in the single zone, q into single-tooth back-side contact, r into disengagement in the
#: double zone, s into double-tooth back-side contact.
EVENT_P, EVENT_Q, EVENT_R, EVENT_S = range(N_LINES, 2 * N_LINES)
#: Bits of a map cell's ``visits`` (the meshing states besides the drive side that its
#: motion visits, analysis.basins.visits_of): teeth apart, single-tooth and double-tooth
#: back-side contact.
VISIT_DISENGAGED, VISIT_SINGLE_BACK, VISIT_DOUBLE_BACK = 1, 2, 4


def section_levels(Ds: float, Dd: float) -> dict[str, float]:
    """x of each section's line, by section name."""
    return {"p": Ds, "q": -Ds, "r": Dd, "s": -Dd}


# ---------------------------------------------------------------- status and kinds

#: Status bits of a point, set by the kernel.
STATUS_DIVERGED = 1
STATUS_HIT_OVERFLOW = 2
STATUS_EVENT_LIMIT = 4
#: Set by classification: a periodic point whose counts differ between its K blocks of n
#: periods (its strobe points repeat, but a crossing grazes in some blocks); the code
#: gives the rounded mean.
STATUS_IRREGULAR_COUNTS = 8
#: Meaning of bit i of the status (written to the files as ``status_meanings``).
STATUS_MEANINGS = ("diverged", "section_buffer_full", "event_limit_reached",
                   "irregular_counts")

#: Classification kinds of a point (the ``kind`` datasets of the files).
KIND_PERIODIC = 0
KIND_CHAOS = 1
KIND_UNRESOLVED = 2
KIND_DIVERGED = 3
KIND_QUASI_PERIODIC = 4
KIND_NAMES = ("periodic", "chaos", "unresolved", "diverged", "quasi-periodic")
#: What files of earlier versions called kind 2, before quasi-periodic motion was told
#: apart from what the tests cannot settle.
LEGACY_KIND_NAMES = {"quasi-periodic/unresolved": KIND_UNRESOLVED}

# ---------------------------------------------------------------- parameters

#: The parameters a sweep or a map can run along (fields of ModelParams).
AXIS_PARAMETERS = ("omega", "F", "eps")
#: The initial state's coordinates a map can also run along (a basin of attraction).
STATE_AXES = ("x0", "v0")
#: Everything a map's axis can be.
MAP_AXES = AXIS_PARAMETERS + STATE_AXES
#: How figures write each of them.
SYMBOLS = {"omega": "$\\omega$", "F": "$F$", "eps": "$\\varepsilon$", "x0": "$x_0$",
           "v0": "$v_0$"}


def mesh_period(omega):
    """The mesh period T = 2π/ω in dimensionless time (a number or an array of ω)."""
    return 2.0 * math.pi / omega
