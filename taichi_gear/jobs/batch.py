"""Batch datasets: the jobs of a spec file, crash-safe and resumable, on any executor.

A map job is cut into tiles of whole rows, with a tiling fixed by the spec alone (so a
resumed run cuts the map exactly as the first run did). Its file is the map file that
``taichi-gear map`` writes, by the same writer (files.map_file.MapFile): it exists from
the start with every dataset allocated, a finished tile overwrites raw data in place and
then sets its flag in ``tile_done``, so a process killed at any moment (SIGKILL included)
leaves a file that h5py opens, with every flagged tile complete. ``--resume`` computes the
unflagged tiles only, going on from the stages of an interrupted tile, as ``map --resume``
does. When all tiles are done, the final file is written beside it and renamed into
place: the same, dataset for dataset, however often the run was interrupted and in
whatever order the tiles came, and the same as ``map`` writes for the same axes.

Sweeps and trajectories are one task each; their files are written atomically when the
task finishes, so they are either absent or complete, and ``--resume`` skips complete ones.

Every file carries its provenance: package version and git revision, Taichi version and
arch, the job's spec (JSON), start and end times, and the numerics (as for every file).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from taichi_gear._version import __version__
from taichi_gear.files.locks import holding
from taichi_gear.files.map_file import MapFile

from .batch_spec import Job, SpecError
from .executors import LocalExecutor

# ---------------------------------------------------------------- provenance


def git_revision() -> str:
    """The git revision of the package's checkout ('' when not in a git checkout);
    ``+dirty`` when it has uncommitted changes."""
    folder = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=False)
        if rev.returncode != 0:
            return ""
        dirty = subprocess.run(["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=False)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return ""


def now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def provenance(job: Job, arch: str, started: str) -> dict:
    """Root attributes every batch file gets (the numerics are written with the results)."""
    import taichi

    return {"batch_spec": json.dumps(job.spec, sort_keys=True), "batch_job": job.name,
            "taichi_gear_version": __version__, "git_revision": git_revision(),
            "taichi_version": ".".join(map(str, taichi.__version__)), "arch": arch,
            "started": started}


# ---------------------------------------------------------------- tasks (run anywhere)


def map_plan(job: Job, arch: str):
    """The job's MapPlan, with the spec's tile size or the fixed default."""
    from taichi_gear.analysis.runner import fixed_tile_size

    from .maps import omega_floor, plan_map

    o = job.options
    ics = o["ics"]
    tile_points = o["tile_points"]
    if tile_points is None:
        from taichi_gear.axes import fixed_values

        fixed = fixed_values((o["x"], o["y"]), o["fixed"])
        tile_points = fixed_tile_size(job.numerics, omega_floor(o["x"], o["y"], fixed))
    plan = plan_map(o["x"], o["y"], fixed=o["fixed"], numerics=job.numerics, ics=ics,
                    tile_points=tile_points, arch=arch, safe=o["safe"],
                    fixed_transient=o["fixed_transient"], **job.model)
    return plan, ics


def run_sweep_job(job: Job, arch: str):
    from .sweep import sweep

    # the sweep's own options (jobs.options.SWEEP), its max_hits among them: the H crossings
    # kept per line and point (for a trajectory Numerics.max_hits sizes the whole run's
    # buffer, hence its larger default)
    return sweep(**job.options, numerics=job.numerics, arch=arch, **job.model)


def run_trajectory_job(job: Job, arch: str):
    from taichi_gear.params import ModelParams

    from .trajectories import run_trajectory

    return run_trajectory(ModelParams(**job.options, **job.model), job.numerics, arch=arch)


def map_tile_task(plan, tile: int, resume_from=None) -> tuple[dict, float]:
    """A map tile (``resume_from``: its stage progress when an earlier run was interrupted
    in it, analysis.stages.StageProgress)."""
    from .maps import compute_tile

    started = time.perf_counter()
    data = compute_tile(plan, tile, resume_from)
    return data, time.perf_counter() - started


# ---------------------------------------------------------------- a map job's file


def working_map(job: Job, plan):
    """(MapFile, tile_done, {tile: StageProgress}) of the interrupted map file of ``job``
    (output_states has checked that this job of this spec made it), cut as this run cuts
    the map (or refused)."""
    from .maps import resumed_map_file

    file, result, stage_progress = resumed_map_file(job.out, plan, {}, check=False)
    if result.tile_done.size != plan.tiles or result.tile_rows != plan.rows:
        raise SpecError(f"{job.label}: {str(job.out)!r} is cut into {result.tile_done.size} "
                        f"tiles of {result.tile_rows} rows, this run makes {plan.tiles} of "
                        f"{plan.rows}; remove it")
    return file, result.tile_done, stage_progress


# ---------------------------------------------------------------- progress


class BatchProgress:
    """A task per job and one for the whole batch (progress.ProgressDisplay). Work is
    counted in point-periods (points × mesh periods), so that jobs of different kinds add
    up."""

    def __init__(self, totals: dict, names: dict, stream=None):
        from taichi_gear.progress import ProgressDisplay

        self.totals = totals
        self.done = dict.fromkeys(totals, 0)
        self.display = ProgressDisplay(stream)
        self.jobs = {job: self.display.task(names[job], "point-periods") for job in totals}
        self.batch = self.display.task("all jobs", "point-periods")

    def advance(self, job: int, amount: int) -> None:
        self.done[job] += amount
        self.jobs[job](self.done[job], self.totals[job])
        self.batch(sum(self.done.values()), sum(self.totals.values()))

    def close(self) -> None:
        self.display.close()


# ---------------------------------------------------------------- running a spec


def output_states(jobs: list[Job], resume: bool) -> dict:
    """Before any work: what each job's output holds. Returns {job index: state} with
    state ``new``, ``complete`` (skipped on --resume) or ``working`` (a map to resume).
    Refuses to overwrite anything, and to resume a file that this job of this spec, with
    this version of taichi_gear, did not start."""
    import h5py

    states = {}
    for job in jobs:
        if not resume and job.plot is not None and job.plot.exists():
            raise SpecError(f"{job.label}: {str(job.plot)!r} exists; remove it, or run with "
                            "--resume")
        if not job.out.exists():
            states[job.index] = "new"
            continue
        if not resume:
            raise SpecError(f"{job.label}: {str(job.out)!r} exists; run with --resume to "
                            "complete it, or remove it")
        try:
            with h5py.File(job.out, "r") as f:
                attrs = dict(f.attrs)
        except OSError as err:
            from taichi_gear.files.hdf5 import read_problem

            raise SpecError(f"{job.label}: cannot read {str(job.out)!r}: "
                            f"{read_problem(job.out, err)}") from None
        if attrs.get("batch_spec") != json.dumps(job.spec, sort_keys=True):
            raise SpecError(f"{job.label}: {str(job.out)!r} was not made by this job of this "
                            "spec; remove it or change the job's out")
        working = not bool(attrs.get("complete", 0))  # a map whose tiles are not all in
        if working:
            made_by = (str(attrs.get("taichi_gear_version")), str(attrs.get("git_revision")))
            if made_by != (__version__, git_revision()):
                raise SpecError(f"{job.label}: {str(job.out)!r} was started by taichi_gear "
                                f"{made_by[0]} (revision {made_by[1] or 'unknown'}); finish "
                                "it with that version, or remove it")
        states[job.index] = "working" if working else "complete"
    return states


def run_spec(spec, *, resume: bool = False, workers: int | None = None,
             scheduler: str | None = None, arch: str | None = None,
             max_memory_gib: float | None = None, stream=None) -> list[str]:
    """Run the batch spec file ``spec`` (what ``taichi-gear batch`` does): here, on
    ``workers`` local Dask worker processes, or on the Dask cluster at ``scheduler``.
    Every job is checked before any is run; returns one summary line per job."""
    from .batch_spec import load_spec
    from .executors import DaskExecutor

    if workers is not None and scheduler is not None:
        raise SpecError("give --workers or --scheduler, not both")
    if workers is not None and workers < 1:
        raise SpecError(f"workers must be >= 1, got {workers!r}")
    jobs = load_spec(spec, max_memory_gib)
    with holding(*(job.out for job in jobs)):  # one run per output (files.locks)
        output_states(jobs, resume)
        if arch is not None:
            from taichi_gear.engine.runtime import use_arch

            use_arch(arch)
        executor = None
        try:
            if workers is not None or scheduler is not None:
                executor = DaskExecutor(workers=workers, address=scheduler)
                print(f"running on {executor.description}", file=stream or sys.stderr,
                      flush=True)
            return run_jobs(jobs, resume=resume, executor=executor, stream=stream)
        finally:
            if executor is not None:
                executor.close()


def run_jobs(jobs: list[Job], *, resume: bool = False, executor=None,
             arch: str | None = None, stream=None) -> list[str]:
    """Run every job of a spec (see the module docstring); returns one summary line per
    job. Every check comes first: nothing is computed or written if one of them fails,
    or if another run writes one of the outputs (files.locks: each is held to the end).
    ``arch``: the backend of this process and of every worker (default: this process's
    choice, runtime.use_arch)."""
    with holding(*(job.out for job in jobs)):
        return _run_jobs(jobs, resume, executor, arch, stream)


def _run_jobs(jobs: list[Job], resume: bool, executor, arch: str | None,
              stream) -> list[str]:
    """run_jobs with the outputs' locks held."""
    from taichi_gear.analysis.stages import StagesInterrupted
    from taichi_gear.engine.runtime import ensure_taichi, requested_arch, use_arch
    from taichi_gear.files.hdf5 import remove_stale_parts

    stream = stream or sys.stderr
    states = output_states(jobs, resume)
    if arch is not None:
        use_arch(arch)
    arch = requested_arch()  # what the workers are asked to run on
    used_arch = ensure_taichi()
    plans, working = {}, {}
    for job in jobs:  # plan every map before any file is written
        if job.command == "map" and states[job.index] != "complete":
            plan, ics = map_plan(job, arch)
            if states[job.index] == "working":
                working[job.index] = working_map(job, plan)
            plans[job.index] = (plan, ics)
    _say_durations(jobs, plans, stream)
    executor = executor or LocalExecutor()
    for job in jobs:
        for target in (job.out, job.plot):
            if target is not None:
                target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_parts(job.out)
    tasks, totals, lines, files = [], {}, {}, {}
    for job in jobs:
        if states[job.index] == "complete":
            lines[job.index] = f"{job.label}: {job.out} is complete, skipped"
            continue
        periods = job.numerics.transient + job.numerics.record
        if job.command == "map":
            plan, ics = plans[job.index]
            if states[job.index] == "new":
                file = MapFile.create(job.out, plan.x, plan.y,
                                      _map_attrs(plan, ics, job, used_arch), plan.states,
                                      plan.tiles)
                done, staged = np.zeros(plan.tiles, np.int8), {}
            else:
                file, done, staged = working[job.index]
            files[job.index] = file
            missing = [t for t in range(plan.tiles) if not done[t]]
            tasks += [((job.index, t), map_tile_task, (plan, t, staged.get(t)))
                      for t in missing]
            totals[job.index] = max(1, sum(_tile_points(plan, t) for t in missing)) * periods
        else:
            function = run_sweep_job if job.command == "sweep" else run_trajectory_job
            totals[job.index] = (job.options["axis"].num if job.command == "sweep" else 1) * periods
            tasks.append(((job.index, 0), function, (job, arch)))
    by_index = {job.index: job for job in jobs}
    progress = BatchProgress(totals, {i: by_index[i].name for i in totals}, stream)
    remaining = {i: sum(1 for (j, _), _, _ in tasks if j == i) for i in totals}
    run = _BatchRun(by_index, plans, totals, remaining, files, lines, progress,
                    used_arch, now())
    try:
        _collect(executor.run(tasks), run)
    except StagesInterrupted as stop:  # in a tile run here: its finished stages are kept
        running = getattr(executor, "running", None)
        if stop.progress is not None and running is not None:
            index, tile = running
            files[index].interrupted(None, tile, stop.progress.arrays())
        raise
    finally:
        progress.close()
    for index in totals:  # a map whose tiles were all done before this run
        if by_index[index].command == "map" and index not in lines:
            _finish_map_job(by_index[index], plans[index], files[index], lines)
    for job in jobs:  # every figure, also those an interrupted run did not get to
        if job.plot is not None and not job.plot.exists():
            from taichi_gear.jobs.results import load

            load(job.out).plot(job.plot)
            lines[job.index] += f"; plotted {job.plot}"
    return [lines[job.index] for job in jobs]


@dataclass
class _BatchRun:
    """A batch under way: its jobs by index, the maps' plans, each job's work and tasks
    left, the maps' files (files.map_file.MapFile), the summary lines so far, the progress
    display, the arch the jobs run on and when the run started."""

    by_index: dict
    plans: dict
    totals: dict
    remaining: dict
    files: dict
    lines: dict
    progress: BatchProgress
    used_arch: str
    started: str


def _collect(results, run: _BatchRun) -> None:
    """Write each finished task as it arrives: a map tile into its map's file (and the
    map's final file after its last tile), a sweep or trajectory into its file."""
    by_index, plans, totals, remaining = run.by_index, run.plans, run.totals, run.remaining
    files, lines, progress = run.files, run.lines, run.progress
    used_arch, started = run.used_arch, run.started
    for (index, tile), result in results:
        job = by_index[index]
        periods = job.numerics.transient + job.numerics.record
        if job.command == "map":
            data, seconds = result
            files[index].write_tile(tile, files[index].codes.encode(data), seconds)
            progress.advance(index, _tile_points(plans[index][0], tile) * periods)
        else:
            extra = {**provenance(job, used_arch, started), "finished": now(),
                     "complete": np.int8(1)}
            result.save(job.out, extra_attrs=extra)
            progress.advance(index, totals[index])
            lines[index] = f"{job.label}: {result.summary()}; wrote {job.out}"
        remaining[index] -= 1
        if job.command == "map" and remaining[index] == 0:
            _finish_map_job(job, plans[index], files[index], lines)


def _finish_map_job(job: Job, plan_ics, file, lines: dict) -> None:
    """The final file of a map job whose tiles are all in: its basin (a map over x0, v0),
    its curves if the spec asks for them (before its figure), its end time."""
    from .map_curves import traced_curves
    from .maps import MapResult, is_basin, map_basin

    plan, _ = plan_ics
    result = MapResult.load(job.out)
    basin = map_basin(result, plan.safe) if is_basin(plan.x, plan.y) else None
    groups, traced = (), ""
    if job.spec.get("curves", False):
        found, seconds, write = traced_curves(result)
        groups, traced = (write,), f"; {len(found.curves)} bifurcation curves in {seconds:.1f} s"
    file.finish(result.elapsed, basin, {"finished": now()}, groups)
    lines[job.index] = (f"{job.label}: {MapResult.load(job.out).summary()}; wrote "
                        f"{job.out}{traced}")


def _say_durations(jobs: list[Job], plans: dict, stream) -> None:
    """Before the work: how long each large map job will take here (jobs.duration: a timed
    sample of its cells; on a Dask cluster the time is shared among its workers)."""
    from .duration import duration_note

    for job in jobs:
        if job.index in plans:
            plan = plans[job.index][0]
            note = duration_note(plan, f"{job.label}: the {plan.x.num}×{plan.y.num} map")
            if note:
                print(f"note: {note}", file=stream, flush=True)


def _tile_points(plan, tile: int) -> int:
    rows = plan.rows_of(tile)
    return (rows.stop - rows.start) * plan.x.num * plan.states.shape[0]


def _map_attrs(plan, ics, job: Job, arch: str) -> dict:
    from .maps import map_attributes

    attrs = map_attributes(plan, ics)
    attrs.update(provenance(job, arch, now()))
    return attrs
