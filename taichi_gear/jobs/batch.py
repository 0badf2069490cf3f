"""Batch datasets: the jobs of a spec file, crash-safe and resumable, on any executor.

A map job is cut into tiles of whole rows, with a tiling fixed by the spec alone (so a
resumed run cuts the map exactly as the first run did). Its output file exists from the
start as a *working file*: valid HDF5 whose datasets are allocated in full when it is
created, so that afterwards a finished tile only overwrites raw data in place, then sets
its flag in ``tile_done`` and flushes. No HDF5 metadata changes while tiles are written,
so a process killed at any moment (SIGKILL included) leaves a file that h5py opens, with
every flagged tile complete. ``--resume`` computes the unflagged tiles only. When all tiles
are done, the final map file (the layout of ``taichi-gear map``, code table in sorted
order) is written to a temporary name and renamed over the working file: the result is
the same, dataset for dataset, however often the run was interrupted.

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
from taichi_gear.planning import CODE_BYTES

from .batch_spec import Job, SpecError
from .executors import LocalExecutor

WORKING = "working"
#: Fixed length of a code string in a working file (long enough for the
#: "quasi-periodic/unresolved" of earlier versions, 25).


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


# ---------------------------------------------------------------- stages of a tile


def stage_sidecar(path: Path) -> Path:
    """Where an interrupted batch map keeps the finished stages of the tile it was in:
    beside its working file, whose datasets are all allocated when it is made (so that no
    HDF5 metadata changes while it is filled)."""
    return path.parent / f".{path.name}.stages.h5"


def save_stage_progress(path: Path, tile: int, progress, started: str) -> None:
    """The stage progress of tile ``tile`` of the working file ``path`` (begun at
    ``started``), written atomically beside it."""
    from taichi_gear.files.hdf5 import atomic_h5
    from taichi_gear.files.map_file import write_stage_progress

    with atomic_h5(stage_sidecar(path)) as f:
        write_stage_progress(f, tile, progress.arrays(), started=started)


def sidecar_stage_progress(path: Path, started: str):
    """(tile, StageProgress) that an interrupted run of the working file ``path`` (begun at
    ``started``) left; None where there is none (a sidecar of another file is removed)."""
    import h5py

    from taichi_gear.files.map_file import STAGE_PROGRESS

    from .maps import stored_stage_progress as stored_in

    side = stage_sidecar(path)
    if not side.exists():
        return None
    try:
        with h5py.File(side, "r") as f:
            stored = stored_in(f)
            ours = stored is not None and str(f[STAGE_PROGRESS].attrs["started"]) == started
    except (OSError, KeyError):
        ours = False
    if not ours:
        side.unlink(missing_ok=True)
        return None
    return stored


# ---------------------------------------------------------------- the working map file


def create_working_file(path: Path, plan, attrs: dict) -> None:
    """The map's working file, every dataset allocated and filled now, a tile of rows at a
    time (so memory stays bounded); written atomically."""
    from taichi_gear.files.hdf5 import atomic_h5
    from taichi_gear.files.schema import (
        MAP_CODE_FIELDS,
        MAP_VALUE_FIELDS,
        dimension_scale,
        map_fields,
        map_sizes,
        text_name,
    )

    sizes = map_sizes(plan.x.num, plan.y.num, plan.states.shape[0])
    # the codes as fixed-length text until the code table is known (see finish_map)
    layout = {f.name: (f.dims, f.dtype, f.fill) for f in MAP_VALUE_FIELDS}
    for fd in map_fields(2):  # both code fields: the text of every initial condition is kept
        if fd.name in MAP_CODE_FIELDS:
            layout[text_name(fd.name)] = (fd.dims, f"S{CODE_BYTES}", b"")
    names = {"y": plan.y.name, "x": plan.x.name}
    with atomic_h5(path) as f:
        for key, value in {**attrs, "batch_stage": WORKING, "complete": np.int8(0)}.items():
            f.attrs[key] = value
        scales = {"y": plan.y.values, "x": plan.x.values,  # coordinates, for xarray
                  "ic": np.arange(plan.states.shape[0], dtype=np.int32),
                  "multiplier": np.arange(1, sizes["multiplier"] + 1, dtype=np.int8),
                  "tile": np.arange(plan.tiles, dtype=np.int32)}
        for dim, values in scales.items():
            dimension_scale(f, names.get(dim, dim), values)
        for name, data in (("tile_done", np.zeros(plan.tiles, np.int8)),
                           ("tile_seconds", np.zeros(plan.tiles))):
            f.create_dataset(name, data=data, track_times=False).dims[0].attach_scale(f["tile"])
        for name, (dims, dtype, fill) in layout.items():
            # contiguous, and written in full here: later tile writes only change raw data
            full_shape = tuple(sizes[d] for d in dims)
            ds = f.create_dataset(name, shape=full_shape, dtype=dtype, track_times=False)
            for axis, dim in enumerate(dims):
                ds.dims[axis].attach_scale(f[names.get(dim, dim)])
            for t in range(plan.tiles):
                rows = plan.rows_of(t)
                ds[rows] = np.full((rows.stop - rows.start,) + full_shape[1:], fill, dtype)


def write_working_tile(path: Path, plan, tile: int, data: dict, seconds: float) -> None:
    """Overwrite one tile's raw data in place, then flag it done; flushed."""
    import h5py

    from taichi_gear.files.schema import MAP_CODE_FIELDS, text_name

    texts = {text_name(name) for name in MAP_CODE_FIELDS}
    rows = plan.rows_of(tile)
    with h5py.File(path, "r+") as f:
        for name, values in data.items():
            if name in texts:
                values = np.asarray(values, dtype=f"S{CODE_BYTES}")
            f[name][rows] = values
        f.flush()
        f["tile_seconds"][tile] = seconds
        f["tile_done"][tile] = 1
        f.flush()


def working_state(path: Path) -> tuple[dict, np.ndarray]:
    """(root attributes, tile_done) of a working file."""
    import h5py

    with h5py.File(path, "r") as f:
        return dict(f.attrs), f["tile_done"][()]


def finish_map(path: Path, plan, ics, attrs: dict) -> None:
    """Write the final map file from the working file's tiles, a tile at a time, to a
    temporary name, and rename it over the working file."""
    import h5py

    from taichi_gear.files.map_file import MapWriter
    from taichi_gear.files.schema import MAP_CODE_FIELDS, MAP_VALUE_FIELDS, text_name

    from .maps import empty_result, encode_tile, is_basin, map_basin, store_tile

    texts = [text_name(name) for name in MAP_CODE_FIELDS]
    cells = empty_result(plan, ics) if is_basin(plan.x, plan.y) else None
    with h5py.File(path, "r") as src:
        codes: set = set()
        for t in range(plan.tiles):  # the code table first: sorted, whatever the tile order
            rows = plan.rows_of(t)
            for name in texts:
                codes |= set(np.unique(src[name][rows]))
        code_table = sorted(c.decode() for c in codes)
        codes_index = {c: i for i, c in enumerate(code_table)}
        elapsed = float(src["tile_seconds"][()].sum())
        final_attrs = {**attrs, "finished": now(), "complete": np.int8(1)}
        writer = MapWriter(path, plan.x, plan.y, final_attrs, plan.states, plan.tiles)
        try:
            for t in range(plan.tiles):
                rows = plan.rows_of(t)
                tile = {f.name: src[f.name][rows] for f in MAP_VALUE_FIELDS}
                for name in texts:
                    tile[name] = np.char.decode(src[name][rows], "utf-8").astype(object)
                encoded = encode_tile(tile, list(code_table), codes_index)
                writer.write_tile(t, rows, encoded, code_table)
                if cells is not None:
                    store_tile(cells, rows, encoded)
            if cells is not None:  # a basin: its attractors, once every tile is in
                cells.code_table = code_table
                writer.write_basin(map_basin(cells, plan.safe))
        except BaseException:
            writer.abandon()
            raise
    writer.finish(True, elapsed)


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
        working = attrs.get("batch_stage") == WORKING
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
    plans = {}
    for job in jobs:  # plan every map before any file is written
        if job.command == "map" and states[job.index] != "complete":
            plan, ics = map_plan(job, arch)
            if states[job.index] == "working":
                attrs, done = working_state(job.out)
                if done.size != plan.tiles or int(attrs.get("tile_rows", -1)) != plan.rows:
                    raise SpecError(f"{job.label}: {str(job.out)!r} is cut into {done.size} "
                                    f"tiles of {attrs.get('tile_rows')} rows, this run makes "
                                    f"{plan.tiles} of {plan.rows}; remove it")
            plans[job.index] = (plan, ics)
    _say_durations(jobs, plans, stream)
    executor = executor or LocalExecutor()
    for job in jobs:
        for target in (job.out, job.plot):
            if target is not None:
                target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_parts(job.out)
    tasks, totals, lines, finish_attrs = [], {}, {}, {}
    for job in jobs:
        if states[job.index] == "complete":
            lines[job.index] = f"{job.label}: {job.out} is complete, skipped"
            continue
        periods = job.numerics.transient + job.numerics.record
        if job.command == "map":
            plan, ics = plans[job.index]
            if states[job.index] == "new":
                stage_sidecar(job.out).unlink(missing_ok=True)
                create_working_file(job.out, plan, _map_attrs(plan, ics, job, used_arch))
            attrs, done = working_state(job.out)
            finish_attrs[job.index] = {k: v for k, v in attrs.items()
                                       if k not in ("batch_stage", "complete")}
            missing = [t for t in range(plan.tiles) if not done[t]]
            staged = sidecar_stage_progress(job.out, str(attrs.get("started")))
            tasks += [((job.index, t), map_tile_task,
                       (plan, t, staged[1] if staged and staged[0] == t else None))
                      for t in missing]
            totals[job.index] = max(1, sum(_tile_points(plan, t) for t in missing)) * periods
        else:
            function = run_sweep_job if job.command == "sweep" else run_trajectory_job
            totals[job.index] = (job.options["axis"].num if job.command == "sweep" else 1) * periods
            tasks.append(((job.index, 0), function, (job, arch)))
    by_index = {job.index: job for job in jobs}
    progress = BatchProgress(totals, {i: by_index[i].name for i in totals}, stream)
    remaining = {i: sum(1 for (j, _), _, _ in tasks if j == i) for i in totals}
    run = _BatchRun(by_index, plans, totals, remaining, finish_attrs, lines, progress,
                    used_arch, now())
    try:
        _collect(executor.run(tasks), run)
    except StagesInterrupted as stop:  # in a tile run here: its finished stages are kept
        running = getattr(executor, "running", None)
        if stop.progress is not None and running is not None:
            index, tile = running
            save_stage_progress(by_index[index].out, tile, stop.progress,
                                str(finish_attrs[index].get("started")))
        raise
    finally:
        progress.close()
    for index in totals:  # a map whose tiles were all done before this run
        if by_index[index].command == "map" and index not in lines:
            _finish_map_job(by_index[index], plans[index], finish_attrs[index], lines)
    for job in jobs:  # every figure, also those an interrupted run did not get to
        if job.plot is not None and not job.plot.exists():
            from taichi_gear.jobs.results import load

            load(job.out).plot(job.plot)
            lines[job.index] += f"; plotted {job.plot}"
    return [lines[job.index] for job in jobs]


@dataclass
class _BatchRun:
    """A batch under way: its jobs by index, the maps' plans, each job's work and tasks
    left, the maps' final attributes, the summary lines so far, the progress display, the
    arch the jobs run on and when the run started."""

    by_index: dict
    plans: dict
    totals: dict
    remaining: dict
    finish_attrs: dict
    lines: dict
    progress: BatchProgress
    used_arch: str
    started: str


def _collect(results, run: _BatchRun) -> None:
    """Write each finished task as it arrives: a map tile into its working file (and the
    map's final file after its last tile), a sweep or trajectory into its file."""
    by_index, plans, totals, remaining = run.by_index, run.plans, run.totals, run.remaining
    finish_attrs, lines, progress = run.finish_attrs, run.lines, run.progress
    used_arch, started = run.used_arch, run.started
    for (index, tile), result in results:
        job = by_index[index]
        periods = job.numerics.transient + job.numerics.record
        if job.command == "map":
            data, seconds = result
            write_working_tile(job.out, plans[index][0], tile, data, seconds)
            _drop_stage_progress(job.out, tile)
            progress.advance(index, _tile_points(plans[index][0], tile) * periods)
        else:
            extra = {**provenance(job, used_arch, started), "finished": now(),
                     "complete": np.int8(1)}
            result.save(job.out, extra_attrs=extra)
            progress.advance(index, totals[index])
            lines[index] = f"{job.label}: {result.summary()}; wrote {job.out}"
        remaining[index] -= 1
        if job.command == "map" and remaining[index] == 0:
            _finish_map_job(job, plans[index], finish_attrs[index], lines)


def _drop_stage_progress(path: Path, tile: int) -> None:
    """Remove the stage progress of ``tile`` (now written) beside the working file."""
    import h5py

    from taichi_gear.files.map_file import STAGE_PROGRESS

    side = stage_sidecar(path)
    if side.exists():
        with h5py.File(side, "r") as f:
            mine = int(f[STAGE_PROGRESS].attrs["tile"]) == tile
        if mine:
            side.unlink()


def _finish_map_job(job: Job, plan_ics, attrs: dict, lines: dict) -> None:
    from .maps import MapResult

    plan, ics = plan_ics
    finish_map(job.out, plan, ics, attrs)
    lines[job.index] = f"{job.label}: {MapResult.load(job.out).summary()}; wrote {job.out}"
    if job.spec.get("curves", False):  # into the finished file, before its figure
        from .map_curves import map_file_curves

        found, seconds = map_file_curves(job.out)
        lines[job.index] += f"; {len(found.curves)} bifurcation curves in {seconds:.1f} s"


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
