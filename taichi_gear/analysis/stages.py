"""Runs in stages: a point that has settled on a periodic orbit stops early.

Every point runs a first stage of :data:`STAGES`\\ [0] mesh periods; then each is tested:

- its last 2·N strobe points repeat after some n ≤ N within :data:`DETECT_TOL` (far looser
  than period_tol: a point still settling is what is looked for; N = min(n_max,
  :data:`PROBE_N`));
- its last repeat gap |z_end − z_{end−n}| is at most :data:`LINEAR_RADIUS`, and Newton
  shooting of Pⁿ from its end state (:func:`taichi_gear.analysis.orbits.solve_orbits`, at
  most :data:`SETTLE_ITERATIONS` steps) converges to a stable orbit;
- its end state lies within :data:`LINEAR_RADIUS` of the orbit, and either the rest of
  the transient would bring it within a tenth of period_tol (d · ρʳ ≤ period_tol / 10,
  with ρ = |μ₁|^(1/n) the orbit's contraction per period and r the transient periods
  left), or its distance to the orbit was seen falling at that rate over the stage's
  record (:func:`contracting`: it is on its way to that orbit, however short the
  transient left);
- the code its stage counted (over the stage's record, at the n found) is the orbit's.

Such a point is **settled**: it is classified from its orbit (its code from one pass round
it, its TLE ln|μ₁|/(nT), its multipliers), and runs no more periods. The others run on
from their end states: a stage to :data:`STAGES`\\ [1], tested again, and so on; the last
runs the rest of the transient and the record, and is classified as a fixed run is. Each
stage is one launch of the points left, so their lanes are packed full again. A point that
is almost periodic but whose orbit does not converge, or converges elsewhere, is not
promoted: it runs on.

The stages test without the tangent dynamics (``lyapunov`` off: shooting gives the
multipliers), so their periods cost less than a full run's.

A stage is the unit of work that an interruption keeps: Ctrl-C during a staged run raises
:class:`StagesInterrupted`, a KeyboardInterrupt that carries the run's
:class:`StageProgress` after its last finished stage (the states of the points left, the
records of the points settled), and ``run_staged(..., resume_from=progress)`` goes on
from there with the same result, bit for bit, computing no stage twice.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from taichi_gear.conventions import COUNTER_COLUMNS, KIND_PERIODIC, STATUS_DIVERGED
from taichi_gear.engine.contract import JOIN_SUM, KERNEL_BUFFERS, Sizes
from taichi_gear.engine.launch import RawRun, run_points
from taichi_gear.params import ModelParams, Numerics
from taichi_gear.point_fields import POINT_FIELDS

from .classify import Classification, detect_period
from .engineering import engineering_fields
from .orbits import solve_orbits
from .runner import Classified, merge_classified, run_classified

#: The mesh periods after which the points left are tested (those below the transient).
#: Chosen on the 48 × 48 default ω × F map (ε = 0.25): mean periods run 293.5 a point,
#: against 345 with (100, 200) and 600 fixed; earlier stages settle no more points.
STAGES = (32, 64, 128, 256)
#: The longest period a stage looks for: its record is twice that (or twice n_max, if
#: less). Orbits of longer periods (rare) run the whole transient.
PROBE_N = 12
#: A stage's strobe points "nearly repeat" within this (x and v): a candidate for shooting
#: (1e-3 settled 10% fewer points at the first stages; the other tests decide).
DETECT_TOL = 1e-2
#: A settled point's end state lies at most this far (x and v) from its orbit (1e-4
#: settles 3% fewer points; the codes on that map are the fixed run's at all three).
LINEAR_RADIUS = 1e-3
#: ... and the rest of the transient would contract that distance below this share of
#: period_tol.
SETTLED_SHARE = 0.1
#: Newton steps and the smallest line-search damping of a settling test: a point within
#: LINEAR_RADIUS of its orbit converges in a few steps, and one that does not is not
#: settled (the full solve's 40 steps and 2^-12 cost a fifth of a staged map's time).
SETTLE_ITERATIONS = 8
#: A point is seen contracting onto its orbit when its distance falls at least like ρ^L
#: times this (see contracting).
CONTRACTION_SLACK = 10.0
SETTLE_DAMPING = 2.0**-4


@dataclass
class Staged(Classified):
    """A staged run: the raw records and classification of every point (a settled point's
    records are its orbit's, as a fixed run recording it would have them: strobe points,
    counts, end state), with ``periods_run`` (P,) the mesh periods each point ran and
    ``settled`` (P,) whether it stopped early on its confirmed orbit."""

    periods_run: np.ndarray
    settled: np.ndarray


def probe_record(numerics: Numerics) -> int:
    """The periods a stage records: twice the longest period it looks for."""
    return 2 * min(numerics.n_max, PROBE_N)


def stage_ends(numerics: Numerics, stages: tuple = STAGES) -> list[int]:
    """The stages' last periods that fall inside the transient, with room for a stage's
    record (probe_record) each."""
    record = probe_record(numerics)
    ends, start = [], 0
    for end in stages:
        if end - start >= record and end < numerics.transient:
            ends.append(end)
            start = end
    return ends


@dataclass
class StageProgress:
    """A staged run after its last finished stage: every point has run ``end`` periods or
    settled. ``state`` (P, 2): each point's (x, v) after its periods; ``left``: the points
    still running; ``periods_run``, ``settled`` (P,) as in Staged; ``done``: the records and
    classification of the settled points, one Classified a stage that settled some (their
    rows, in order, ``done_rows``): merged once, at the end (merging them stage by stage
    copied every settled record again at each stage, a twentieth of a 128 × 128 map's
    time)."""

    end: int
    state: np.ndarray
    left: np.ndarray
    periods_run: np.ndarray
    settled: np.ndarray
    done_rows: np.ndarray
    done: tuple[Classified, ...] = ()

    def settled_parts(self) -> list[tuple[np.ndarray, Classified]]:
        """The settled points' records as merge_classified's parts: (their rows, records)."""
        return [(self.done_rows[place], part) for place, part in self._places()]

    def _places(self) -> list[tuple[slice, Classified]]:
        """Each part of ``done`` with its place in ``done_rows``."""
        places, start = [], 0
        for part in self.done:
            size = part.classification.code.shape[0]
            places.append((slice(start, start + size), part))
            start += size
        return places

    def arrays(self) -> dict:
        """The progress as named arrays (``raw/<field>``, ``classification/<field>``: the
        settled points' records), to be stored; :meth:`from_arrays` reads them back."""
        out = {"end": np.int64(self.end), "state": self.state, "left": self.left,
               "periods_run": self.periods_run, "settled": self.settled,
               "done_rows": self.done_rows}
        if self.done:
            done = merge_classified([(np.arange(place.start, place.stop), part)
                                     for place, part in self._places()], self.done_rows.size)
            for f in fields(done.raw):
                value = getattr(done.raw, f.name)
                if value is not None:
                    out[f"raw/{f.name}"] = value
            for name, value in vars(done.classification).items():
                out[f"classification/{name}"] = value
        return out

    @classmethod
    def from_arrays(cls, arrays: dict) -> StageProgress:
        done = ()
        if "classification/code" in arrays:
            raw = {f.name: arrays.get(f"raw/{f.name}") for f in fields(RawRun)}
            classes = {name: arrays[f"classification/{name}"]
                       for name in Classification.__dataclass_fields__}
            classes["code"] = np.array([c.decode() if isinstance(c, bytes) else str(c)
                                        for c in classes["code"]], dtype=object)
            done = (Classified(RawRun(**raw), Classification(**classes)),)
        return cls(int(arrays["end"]), arrays["state"], arrays["left"],
                   arrays["periods_run"], arrays["settled"].astype(bool),
                   arrays["done_rows"], done)


class StagesInterrupted(KeyboardInterrupt):
    """Ctrl-C during a staged run; ``progress`` is where its last finished stage left it
    (None: no stage had finished)."""

    def __init__(self, progress: StageProgress | None):
        super().__init__()
        self.progress = progress


def run_staged(points: np.ndarray, params: ModelParams, numerics: Numerics, *,
               stages: tuple = STAGES, tables=None, max_hits: int = 0,
               resume_from: StageProgress | None = None) -> Staged:
    """Integrate and classify the points (rows ω, F, ε, x0, v0) in stages (see the module
    docstring); a point's result is that of a fixed run of numerics.transient +
    numerics.record periods where it did not settle.

    With ``max_hits`` > 0 (a sweep, whose figure draws each point's section crossings)
    every point keeps that many crossings per line, and a settled point records its orbit
    for real: one run of numerics.record periods from its orbit's strobe point at the
    phase where a fixed run's record would start, classified as a fixed run is.

    ``resume_from``: the progress of an interrupted run of these points and settings
    (StagesInterrupted.progress); the run goes on after its last finished stage."""
    size = points.shape[0]
    current = np.array(points, dtype=np.float64, copy=True)
    if resume_from is None:
        progress = StageProgress(0, current[:, 3:5].copy(), np.arange(size),
                                 np.zeros(size, np.int64), np.zeros(size, bool),
                                 np.zeros(0, np.int64))
    else:
        progress = resume_from
    try:
        for end in stage_ends(numerics, stages):
            if end > progress.end and progress.left.size:
                # one assignment once the stage is done: an interrupt keeps the last whole one
                progress = _next_stage(progress, end, current, params, numerics, tables,
                                       max_hits)
        left = progress.left
        last = None
        if left.size:  # the rest of the transient and the record
            current[:, 3:5] = progress.state
            rest = numerics.replace(transient=numerics.transient - progress.end)
            last = run_classified(current[left], params, rest, max_hits=max_hits)
    except KeyboardInterrupt:
        raise StagesInterrupted(None if progress.end == 0 else progress) from None
    parts = progress.settled_parts()
    periods_run = progress.periods_run.copy()
    if last is not None:
        parts.append((left, last))
        periods_run[left] = numerics.transient + numerics.record
    merged = merge_classified(parts, size)
    return Staged(merged.raw, merged.classification, periods_run, progress.settled.copy())


def _next_stage(progress: StageProgress, end: int, current: np.ndarray, params: ModelParams,
                numerics: Numerics, tables, max_hits: int) -> StageProgress:
    """The progress after the stage that runs the points left from progress.end to ``end``
    periods and settles those it can (``current``: the points, rows ω, F, ε, x, v)."""
    left, start = progress.left, progress.end
    record = probe_record(numerics)
    probe = numerics.replace(transient=end - start - record, record=record,
                             n_max=record // 2, lyapunov=False, period_tol=DETECT_TOL,
                             history_periods=0)
    states = current[left].copy()
    states[:, 3:5] = progress.state[left]
    # the probe settles periodic points only: its aperiodic ones need no 0-1 test
    stage = run_classified(states, params, probe, max_hits=0, zero_one=False)
    states[:, 3:5] = stage.raw.final_state
    periods_run = progress.periods_run.copy()
    periods_run[left] = end
    state = progress.state.copy()
    state[left] = stage.raw.final_state
    done, result = settle(states, stage, params, numerics, numerics.transient - end, tables)
    settled = progress.settled.copy()
    done_rows, finished = progress.done_rows, progress.done
    if done.any():
        mine = result.classified()
        if max_hits:  # its record, for real, from the orbit's point where it would start
            starts = states[done].copy()
            starts[:, 3:5] = result.record_start
            mine = run_classified(starts, params, numerics.replace(transient=0),
                                  max_hits=max_hits)
            periods_run[left[done]] = end + numerics.record
        done_rows = np.concatenate([done_rows, left[done]])
        finished = (*finished, mine)
        settled[left[done]] = True
    return StageProgress(end, state, left[~done], periods_run, settled, done_rows, finished)


@dataclass
class _Orbits:
    """The records and classification of the settled points of a stage, in the order of
    their rows in the stage, built from their orbits."""

    raw: dict
    classes: dict
    record_start: np.ndarray

    def classified(self) -> Classified:
        return Classified(RawRun(**self.raw, history=None), Classification(**self.classes))


def settle(states: np.ndarray, stage: Classified, params: ModelParams, numerics: Numerics,
           remaining: int, tables=None) -> tuple[np.ndarray, _Orbits]:
    """Which of a stage's points (rows ω, F, ε, x, v at its end) have settled, and their
    records and classification from their orbits (the settled rows only, in order)."""
    size = states.shape[0]
    raw = stage.raw
    n = detect_period(raw.strobe, raw.strobe.shape[1] // 2, DETECT_TOL)
    n[(raw.status & STATUS_DIVERGED) != 0] = 0
    # the last repeat gap: the distance to the orbit is at least that (about gap/(1 − |μ|))
    rows = np.arange(size)
    gap = np.max(np.abs(raw.strobe[rows, -1] - raw.strobe[rows, -1 - n]), axis=1)
    candidates = np.nonzero((n > 0) & (gap <= LINEAR_RADIUS))[0]
    done = np.zeros(size, bool)
    if candidates.size == 0:
        return done, _empty_orbits(raw, numerics, done)
    orbits = solve_orbits(states[candidates], n[candidates], params, numerics, tables=tables,
                          max_iterations=SETTLE_ITERATIONS, min_damping=SETTLE_DAMPING,
                          grazing=False)  # not kept for a settled point (_empty_orbits)
    solved = orbits.converged & orbits.stable
    groups = []
    for d_n in np.unique(orbits.n[solved]):  # the orbits of one least period at once
        j = np.nonzero(solved & (orbits.n == d_n))[0]
        i = candidates[j]
        ring = orbits.strobe[j, :d_n]                                   # (J, n, 2)
        gap = np.max(np.abs(ring - states[i, None, 3:5]), axis=2)      # (J, n)
        nearest = np.argmin(gap, axis=1)
        closest = gap[np.arange(j.size), nearest]
        rho = np.abs(orbits.floquet[j, 0]) ** (1.0 / d_n)
        # within period_tol by the transient's end, or seen contracting onto the orbit
        near_enough = closest * rho**remaining <= SETTLED_SHARE * numerics.period_tol
        ok = ((closest <= LINEAR_RADIUS) & (near_enough | contracting(raw.strobe[i], ring, rho))
              & (orbits.code[j] == stage.classification.code[i]))
        done[i[ok]] = True
        groups.append((i[ok], j[ok], ring[ok], nearest[ok]))
    result = _empty_orbits(raw, numerics, done)
    settled_rows = np.nonzero(done)[0]  # result's rows, in order
    for i, j, ring, nearest in groups:
        rows = np.searchsorted(settled_rows, i)
        _fill(result, rows, orbits, j, ring, nearest, remaining, numerics)
        _orbit_pass(result, rows, states[i], int(orbits.n[j[0]]) if j.size else 1, params,
                    numerics, tables)
    return done, result


def _orbit_pass(result: _Orbits, rows: np.ndarray, states: np.ndarray, d_n: int,
                params: ModelParams, numerics: Numerics, tables) -> None:
    """The buffers declared ``orbit_pass`` (contract.Buffer) of settled points of least
    period d_n (result's ``rows``; ``states`` their rows ω, F, ε, x, v): one pass round the
    orbit from its point where the record starts, its sums scaled to the record's M periods
    (the shares, rates and means they give are the orbit's), its extremes as they are."""
    if rows.size == 0:
        return
    periods = d_n * -(-2 // d_n)  # whole turns, at least the two periods a record needs
    starts = states.copy()
    starts[:, 3:5] = result.record_start[rows]
    # the stages' own kernel variant (Lyapunov as theirs: RK4 compiles one per setting)
    one_pass = numerics.replace(transient=0, record=periods, n_max=1, history_periods=0)
    raw = run_points(starts, params, one_pass, tables=tables, max_hits=0)
    scale = numerics.record / periods
    for b in KERNEL_BUFFERS:
        if b.orbit_pass:
            value = getattr(raw, b.name)
            if b.join == JOIN_SUM:
                value = value * scale
                if np.issubdtype(b.dtype, np.integer):
                    value = np.rint(value)
            result.raw[b.name][rows] = value
    engineering = engineering_fields(raw, states[:, 0], states[:, 1],
                                     np.full(rows.size, KIND_PERIODIC))
    for name, value in engineering.items():
        result.classes[name][rows] = value


def contracting(strobe: np.ndarray, ring: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Whether each of a stage's points, strobe points (P, M, 2), closes in on its orbit
    ``ring`` (P, n, 2, its strobe points) at its rate ``rho`` (P,): the distance to the
    orbit over the record's second half falls by at least CONTRACTION_SLACK · ρ^L (L the
    half's length, ρ the contraction per period), and to below LINEAR_RADIUS. (A complex
    pair of multipliers turns the distance as it shrinks: the slack covers that.)"""
    half = strobe.shape[1] // 2
    tail = strobe[:, -half - 1:]                                         # (P, L + 1, 2)
    d = np.full(tail.shape[:2], np.inf)
    for point in range(ring.shape[1]):  # the distance to the nearest of the orbit's points
        np.minimum(d, np.max(np.abs(tail - ring[:, None, point]), axis=2), out=d)
    return (d[:, -1] <= LINEAR_RADIUS) & (d[:, -1] <= CONTRACTION_SLACK * rho**half * d[:, 0]
                                          + 1e-14)


def _empty_orbits(raw: RawRun, numerics: Numerics, done: np.ndarray) -> _Orbits:
    """Arrays of a stage's settled points (``done``), to be filled from their orbits
    (``_fill``: the buffers declared ``from_orbit`` and the classification): the records
    of a fixed run's record window, each buffer's empty value where a settled point
    records nothing (contract.Buffer.empty), and the point fields' fills."""
    size = int(done.sum())
    # the shapes of a fixed run's records (a stage looks for shorter periods)
    sizes = Sizes(record=numerics.record, n_max=numerics.n_max, hits=raw.hit_phase.shape[2])
    records = {b.name: b.empty_rows(size, sizes) for b in KERNEL_BUFFERS}
    records["steps_per_period"] = raw.steps_per_period[done]
    classes = {f.name: f.empty(size) for f in POINT_FIELDS}
    classes["kind"][:] = KIND_PERIODIC
    return _Orbits(records, classes, np.full((size, 2), np.nan))


def _fill(result: _Orbits, i: np.ndarray, orbits, j: np.ndarray, ring: np.ndarray,
          nearest: np.ndarray, remaining: int, numerics: Numerics) -> None:
    """The records declared ``from_orbit`` (contract.Buffer) and the classification of
    result's rows i from their orbits (orbits[j], of one least period, strobe points
    ``ring``): strobe points over a record window that starts after the rest of the
    transient, in their order, the end state, the orbit's counts over that window and
    clear status bits."""
    size, d_n = ring.shape[:2]
    m = numerics.record
    each = np.arange(size)[:, None]
    order = (nearest[:, None] + remaining + 1 + np.arange(m)) % d_n     # (P, m)
    raw, classes = result.raw, result.classes
    result.record_start[i] = ring[each[:, 0], (nearest + remaining) % d_n]
    raw["strobe"][i] = ring[each, order]
    raw["final_state"][i] = ring[each[:, 0], order[:, -1]]
    raw["counts"][i] = 0
    raw["counts"][i, COUNTER_COLUMNS[numerics.counting]] = orbits.pqrs[j] * (m // d_n)
    raw["status"][i] = 0
    classes["n"][i], classes["pqrs"][i], classes["code"][i] = d_n, orbits.pqrs[j], orbits.code[j]
    if numerics.lyapunov:
        omega = orbits.points[j, 0]
        classes["floquet"][i] = orbits.floquet[j]
        classes["tle"][i] = np.log(np.abs(orbits.floquet[j, 0])) / (d_n * 2 * np.pi / omega)
