"""Mesh-phase tables (MODEL.md §2, §4, §8) and the step grid the kernel reads.

The mesh parameters k_d, k_k, D, h_d, h_k (and the contact damping ξ = 2ζ sqrt(k)) are
periodic in the mesh phase φ and jump at the zone switches φ = 0 and φ = ε_m − 1. They are
therefore tabulated *per zone*, over a local coordinate s ∈ [0, 1] that runs across the zone,
endpoints included; a lookup names its zone, so a jump is never smeared by interpolation.

:func:`build_step_grid` turns the tables into what the kernel reads: a step grid aligned to
the zone switches (no step straddles φ = 0 or φ = ε_m − 1) and every table sampled at the
three RK4 stage positions (start, middle, end) of every step. With an integer number of
steps per mesh period the stage phases do not depend on ω, so one grid serves all points.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from taichi_gear.conventions import ZONE_DOUBLE, ZONE_SINGLE

#: Rows of :attr:`StepGrid.stage`, in this order.
STAGE_QUANTITIES = ("cos", "k_drive", "k_back", "D", "h_drive", "h_back", "xi_drive", "xi_back")


@dataclass(frozen=True)
class MeshTables:
    """Mesh parameters over one mesh period, tabulated per zone.

    Each array has shape (2, N): row ZONE_DOUBLE covers 0 ≤ φ ≤ ε_m − 1, row ZONE_SINGLE
    covers ε_m − 1 ≤ φ ≤ 1, both sampled at s = linspace(0, 1, N) across the zone.

    Attributes:
        eps_m: contact ratio, which sets where the zones meet.
        k_drive, k_back: dimensionless mesh stiffness on the drive / back side.
        D: half-backlash D(φ).
        h_drive, h_back: friction factors h_d, h_k (1 without friction).
        xi_drive, xi_back: contact damping coefficients (2ζ sqrt(k) in the five-state model).
        free_damping: viscous damping c0 acting at all times (the traditional model's 2ζ;
            zero in the five-state model, whose damping acts only in contact).
    """

    eps_m: float
    k_drive: np.ndarray
    k_back: np.ndarray
    D: np.ndarray
    h_drive: np.ndarray
    h_back: np.ndarray
    xi_drive: np.ndarray
    xi_back: np.ndarray
    free_damping: float = 0.0

    def sample(self, name: str, zone: int, s: np.ndarray) -> np.ndarray:
        """Table ``name`` in ``zone`` at local coordinates ``s``: a cubic spline through the
        samples (smooth inside the zone, so RK4 keeps its fourth order on smooth tables),
        linear for fewer than four samples (the piecewise preset's constants)."""
        row = getattr(self, name)[zone]
        knots = np.linspace(0.0, 1.0, row.size)
        if row.size < 4:
            return np.interp(s, knots, row)
        from scipy.interpolate import CubicSpline

        return CubicSpline(knots, row)(np.clip(s, 0.0, 1.0))

    def zone_of(self, phase: np.ndarray) -> np.ndarray:
        """Zone of each mesh phase in [0, 1) (MODEL.md §1)."""
        return np.where(np.asarray(phase) < self.eps_m - 1.0, ZONE_DOUBLE, ZONE_SINGLE)

    def evaluate(self, name: str, phase: np.ndarray) -> np.ndarray:
        """Table ``name`` at mesh phases in [0, 1), zone taken from the phase."""
        phase = np.asarray(phase, dtype=float)
        split = self.eps_m - 1.0
        zone = self.zone_of(phase)
        s = np.where(zone == ZONE_DOUBLE, phase / split, (phase - split) / (1.0 - split))
        return np.where(
            zone == ZONE_DOUBLE, self.sample(name, ZONE_DOUBLE, s), self.sample(name, ZONE_SINGLE, s)
        )

    @functools.cached_property
    def exact_problem(self) -> str | None:
        """Why the exact integrator (MODEL.md §11) cannot run on these tables, or None: it
        needs every table constant in each zone, the same stiffness and damping on both
        sides, no friction (h = 1), a half-backlash > 0, and contact damping > 0 and
        below critical in each zone. Computed once per tables object: every launch asks."""
        names = ("k_drive", "k_back", "D", "h_drive", "h_back", "xi_drive", "xi_back")
        if any(np.ptp(getattr(self, name)[z]) != 0.0 for name in names for z in (0, 1)):
            return "its tables vary inside a zone"
        if not (np.array_equal(self.k_drive, self.k_back)
                and np.array_equal(self.xi_drive, self.xi_back)):
            return "its drive and back sides differ"
        if np.any(self.h_drive != 1.0) or np.any(self.h_back != 1.0):
            return "it has friction (h != 1)"
        if np.any(self.D <= 0.0):
            return "its half-backlash is 0"
        damping = self.xi_drive[:, 0] + self.free_damping
        if np.any(damping <= 0.0) or np.any(damping * damping / 4.0 >= self.k_drive[:, 0]):
            return "its contact damping is 0 or not below critical"
        return None

    def mean(self, name: str) -> float:
        """Phase average of a table over one mesh period (trapezoid rule per zone)."""
        split = self.eps_m - 1.0
        d, s = getattr(self, name)
        return split * float(np.mean((d[1:] + d[:-1]) / 2)) + (1.0 - split) * float(
            np.mean((s[1:] + s[:-1]) / 2)
        )


@dataclass(frozen=True)
class StepGrid:
    """One mesh period cut into RK4 steps aligned to the zone switches.

    Attributes:
        steps: S, steps per mesh period (S + 1 where a start phase cut a step);
            ``double_steps`` of them lie in the double zone (the first ones from phase 0).
        dphi: (S,) phase width of each step (step j lasts dphi[j]·T).
        phase0: (S,) mesh phase at the start of each step.
        zone: (S,) zone of each step.
        stage: (len(STAGE_QUANTITIES), S, 3) each quantity at the start, middle and end of
            each step, with the zone of that step (one-sided limits at the switches).
    """

    steps: int
    double_steps: int
    dphi: np.ndarray
    phase0: np.ndarray
    zone: np.ndarray
    stage: np.ndarray


def zone_steps(steps: int, eps_m: float) -> int:
    """Steps of the double-tooth zone: its share of S, rounded, at least 1 in each zone."""
    return min(max(1, round(steps * (eps_m - 1.0))), steps - 1)


def build_step_grid(tables: MeshTables, steps: int, phase0: float = 0.0) -> StepGrid:
    """Sample ``tables`` at the RK4 stage positions of a zone-aligned S-step grid.

    With a start phase ``phase0`` in (0, 1) the period runs from phase0 to phase0 + 1 (so
    that its strobe points lie in the section t = phase0·T mod T): the same steps, the
    one that holds phase0 cut in two there, taken in order from phase0 (S or S + 1 steps;
    their ``phase0`` stays in [0, 1))."""
    split = tables.eps_m - 1.0
    n_double = zone_steps(steps, tables.eps_m)
    n_single = steps - n_double
    width = (split, 1.0 - split)
    start = (0.0, split)
    counts = (n_double, n_single)
    # each step as (zone, s0, s1, phase width) in its zone's local coordinate s ∈ [0, 1]
    pieces = [(z, e[i], e[i + 1], width[z] / counts[z]) for z in (ZONE_DOUBLE, ZONE_SINGLE)
              for e in [np.linspace(0.0, 1.0, counts[z] + 1)] for i in range(counts[z])]
    if phase0:
        z_cut = ZONE_DOUBLE if phase0 < split else ZONE_SINGLE
        s_cut = (phase0 - start[z_cut]) / width[z_cut]
        first = None
        for i, (z, s0, s1, _) in enumerate(pieces):
            if z == z_cut and s0 <= s_cut < s1:
                first = i
                if s_cut > s0:  # cut the step at phase0
                    pieces[i:i + 1] = [(z, s0, s_cut, (s_cut - s0) * width[z]),
                                       (z, s_cut, s1, (s1 - s_cut) * width[z])]
                    first = i + 1
                break
        pieces = pieces[first:] + pieces[:first]
    zone = np.array([p[0] for p in pieces], dtype=np.int32)
    s0 = np.array([p[1] for p in pieces])
    s1 = np.array([p[2] for p in pieces])
    dphi = np.array([p[3] for p in pieces])
    w = np.array([width[z] for z in zone])
    origin = np.array([start[z] for z in zone])
    phase_start = origin + s0 * w
    positions = np.stack([s0, 0.5 * (s0 + s1), s1], axis=1)  # (S, 3) in the zone's s
    stage = np.empty((len(STAGE_QUANTITIES), len(pieces), 3))
    stage[0] = np.cos(2.0 * math.pi * (origin[:, None] + positions * w[:, None]))
    for z in (ZONE_DOUBLE, ZONE_SINGLE):
        rows = zone == z
        for q, name in enumerate(STAGE_QUANTITIES[1:], start=1):
            stage[q, rows] = tables.sample(name, z, positions[rows])
    return StepGrid(len(pieces), int(np.sum(zone == ZONE_DOUBLE)), dphi, phase_start, zone,
                    stage)


#: RK4 is stable for an undamped oscillator while (time step)·(angular frequency) < 2.83.
RK4_STABILITY = 2.5


def check_step_stability(tables: MeshTables, steps_per_period: int | None, omega: float,
                         numerics) -> None:
    """Refuse a step count for which RK4 would blow up in contact (h·k at its largest)."""
    from taichi_gear.params import ParameterError

    steps = numerics.steps_for(omega) if steps_per_period is None else steps_per_period
    dt = 2.0 * math.pi / (omega * steps)
    stiffest = float(max(np.max(tables.h_drive * tables.k_drive),
                         np.max(tables.h_back * tables.k_back)))
    if dt * math.sqrt(stiffest) > RK4_STABILITY:
        raise ParameterError(
            f"steps_per_period={steps} is too few at omega={omega:g}: the time step "
            f"{dt:.3g} exceeds the RK4 stability limit {RK4_STABILITY / math.sqrt(stiffest):.3g}"
        )
