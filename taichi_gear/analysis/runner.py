"""Orchestration of many points: classified runs of points, tile sizes, and attractor following.

Everything here calls :func:`taichi_gear.launch.run_points` and
:func:`taichi_gear.analysis.classify.classify`; nothing here knows the model.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from taichi_gear.conventions import KIND_PERIODIC
from taichi_gear.engine.launch import RawRun, merge_runs, run_points
from taichi_gear.params import ModelParams, Numerics
from taichi_gear.planning import TILE_MEMORY_BYTES, available_memory, bytes_per_point
from taichi_gear.progress import Progress

from .attractors import ATTRACTOR_TOL, same_attractor
from .classify import Classification, classify_run

#: RK4 steps one CPU tile should hold: a few seconds of work (at the lane-blocked kernel's
#: 150–250 Msteps/s on 2 cores), so that progress is smooth and Ctrl-C is answered quickly,
#: and enough that the cores stay busy between tiles (2e8 kept them 176% busy on a
#: 128×128 default map, 8e8 182%, 9% faster). A GPU tile is as large as memory allows.
CPU_TILE_STEPS = 8e8
#: A mesh period of the exact integrator in those RK4 steps, whatever ω is: its grid
#: steps (params.EXACT_STEPS) and located events cost about what 64 RK4 steps did at 32
#: steps a period (the benchmark map: benchmarks.bench's exact row against RK4 at 256
#: steps a period, 4×), and somewhat less at 16. Its tiles then take about as long as
#: RK4's, and hold more points: fewer launches, of Newton's too.
EXACT_PERIOD_STEPS = 64
#: Chunks of a followed sweep unless told: a constant, not a share of this machine's cores,
#: so that a sweep reaches the same attractors on every machine (where attractors coexist
#: the chunk count can change which one a branch ends on); 32 points fill 4 lane blocks.
FOLLOW_CHUNKS = 32
@dataclass
class Classified:
    """Raw records and their classification for some points, in point order."""

    raw: RawRun
    classification: Classification


def run_classified(points: np.ndarray, params: ModelParams, numerics: Numerics, *,
                   max_hits: int | None = None, zero_one: bool = True) -> Classified:
    """Integrate and classify the points (rows ω, F, ε, x0, v0); ``zero_one`` off: without
    the 0-1 test (classify)."""
    raw = run_points(points, params, numerics, max_hits=max_hits)
    classes = classify_run(raw, points[:, 0], numerics, zero_one, load=points[:, 1])
    return Classified(raw, classes)


def merge_classified(parts: list[tuple[np.ndarray, Classified]], n: int) -> Classified:
    raw = merge_runs([(idx, b.raw) for idx, b in parts], n)
    classes_fields = {}
    for name in Classification.__dataclass_fields__:
        first = getattr(parts[0][1].classification, name)
        full = np.empty((n,) + first.shape[1:], dtype=first.dtype)
        for idx, b in parts:
            full[idx] = getattr(b.classification, name)
        classes_fields[name] = full
    return Classified(raw, Classification(**classes_fields))


def tile_size(numerics: Numerics, omega_min: float, max_hits: int) -> int:
    """Points per tile on this machine: bounded by memory (TILE_MEMORY_BYTES, or an eighth
    of what is available) and, on the CPU, by CPU_TILE_STEPS, so that a tile takes seconds.
    Known without starting Taichi (runtime.on_cpu)."""
    from taichi_gear.engine.runtime import on_cpu

    budget = min(TILE_MEMORY_BYTES, available_memory() // 8)
    least = 4 * (os.cpu_count() or 1)
    per_period = (EXACT_PERIOD_STEPS if numerics.integrator == "exact"
                  else numerics.steps_for(omega_min))
    return _tile_points(numerics, per_period, max_hits, budget, least if on_cpu() else None)


def fixed_tile_size(numerics: Numerics, omega_min: float, max_hits: int = 0) -> int:
    """Points per tile from the work and a fixed memory budget only (not from this
    machine's free memory, cores or backend): the same tiles wherever a batch runs or
    resumes. About CPU_TILE_STEPS RK4 steps a tile (counted so for either integrator, so
    that a batch planned before the exact integrator's EXACT_PERIOD_STEPS keeps its tiles),
    at least 64 points."""
    return _tile_points(numerics, numerics.steps_for(omega_min), max_hits, TILE_MEMORY_BYTES,
                        64)


def _tile_points(numerics: Numerics, per_period: int, max_hits: int, budget: int,
                 least: int | None) -> int:
    """Points per tile: as many as ``budget`` bytes hold; with ``least`` given (a CPU
    tile), no more than about CPU_TILE_STEPS steps' worth (``per_period`` a mesh period),
    but at least ``least``."""
    by_memory = max(1, budget // bytes_per_point(numerics, max_hits))
    if least is None:
        return by_memory
    steps = (numerics.transient + numerics.record) * per_period
    return min(by_memory, max(least, int(CPU_TILE_STEPS // steps)))


def run_followed(points: np.ndarray, params: ModelParams, numerics: Numerics, *,
                 chunks: int | None = None, max_hits: int | None = None,
                 progress: Progress | None = None) -> tuple[Classified, int]:
    """Follow the attractor along points given in sweep order; returns (classified, passes).

    Sequential continuation (each point starts from the state its predecessor ended in)
    is done data-parallel: the sweep is cut into C contiguous chunks that are followed
    side by side, one kernel launch per position in the chunks. A chunk's first point
    starts from (x0, v0) in the first pass; in each further pass it starts from the final
    state of the previous chunk's last point, and a chunk is run again only when that
    point's attractor changed: a different code, or for a periodic orbit an end state that
    is not one of the strobe points of the orbit that seeded the chunk before. Then every
    point has started from its predecessor's final state, as in a sequential sweep, up to
    where on its predecessor's attractor that state lies: a chunk may start from another
    strobe point of the same periodic orbit, or another state of the same aperiodic
    attractor. Two passes usually suffice; C passes always do.

    ``progress`` gets (points, n): the share of the work done, counted in the n points of
    the sweep (a repair pass adds work, not points), and (n, n) at the end.
    """
    n = points.shape[0]
    if chunks is None:
        chunks = FOLLOW_CHUNKS
    chunks = max(1, min(chunks, n))
    length = math.ceil(n / chunks)
    bounds = [(c * length, min((c + 1) * length, n)) for c in range(chunks)]
    bounds = [b for b in bounds if b[0] < b[1]]
    starts = points[[b[0] for b in bounds], 3:5].copy()
    seeded_by: list[str | None] = [None] * len(bounds)  # code of the point a start came from
    seed_orbit: list[np.ndarray | None] = [None] * len(bounds)  # and its strobe orbit
    todo = list(range(len(bounds)))
    parts: dict[int, Classified] = {}
    passes = 0
    # expect two passes: every chunk but the first is normally run twice
    total_work = n + (n - (bounds[0][1] - bounds[0][0]))
    done = 0
    while todo:
        passes += 1
        current = {c: starts[c].copy() for c in todo}
        for k in range(length):
            active = [c for c in todo if bounds[c][0] + k < bounds[c][1]]
            if not active:
                break
            idx = np.array([bounds[c][0] + k for c in active])
            pts = points[idx].copy()
            pts[:, 3:5] = np.array([current[c] for c in active])
            classified = run_classified(pts, params, numerics, max_hits=max_hits)
            for j, c in enumerate(active):
                parts[int(idx[j])] = _take(classified, j)
                current[c] = classified.raw.final_state[j].copy()
            done += len(active)
            if progress:  # in the sweep's points: the share of the work expected so far
                progress(min(n - 1, n * done // total_work), n)
        # the next start of chunk c is the end of chunk c-1
        new_todo = []
        for c in range(1, len(bounds)):
            last = parts[bounds[c - 1][1] - 1]
            end_prev, code = last.raw.final_state[0], str(last.classification.code[0])
            if not np.all(np.isfinite(end_prev)):
                continue
            if same_attractor(code, seeded_by[c], last.classification.kind[0] == KIND_PERIODIC,
                              end_prev, seed_orbit[c], ATTRACTOR_TOL * numerics.period_tol):
                continue  # the same periodic orbit, or the same aperiodic attractor
            starts[c], seeded_by[c] = end_prev, code
            seed_orbit[c] = last.raw.strobe[0, -max(int(last.classification.n[0]), 1):]
            new_todo.append(c)
        if passes >= len(bounds):
            break
        if new_todo and passes > 1:
            total_work += sum(bounds[c][1] - bounds[c][0] for c in new_todo)
        todo = new_todo
    if progress:
        progress(n, n)
    merged = merge_classified([(np.array([i]), parts[i]) for i in range(n)], n)
    return merged, passes


def _take(classified: Classified, j: int) -> Classified:
    """Point j of a run as a run of one point."""
    sel = slice(j, j + 1)
    raw_fields = {}
    for name in RawRun.__dataclass_fields__:
        value = getattr(classified.raw, name)
        raw_fields[name] = None if value is None else value[sel]
    classes_fields = {name: getattr(classified.classification, name)[sel]
                  for name in Classification.__dataclass_fields__}
    return Classified(RawRun(**raw_fields), Classification(**classes_fields))
