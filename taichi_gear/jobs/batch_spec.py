"""Batch spec files: a TOML list of jobs (maps, sweeps, trajectories), validated up front.

Layout (``examples/batch.toml``)::

    [defaults]            # optional; every job gets these keys unless it sets its own
    preset = "piecewise"
    transient = 200

    [[job]]
    name = "omega-F map"  # optional; default "job N"
    kind = "map"          # map | sweep | trajectory
    out = "outputs/batch/map.h5"
    x = "omega:0.5:2:48"
    y = "F:0.05:0.2:24"
    eps = 0.25

Keys of every job: ``name``, ``kind``, ``out`` (HDF5 file, relative to the working
directory), ``plot`` (optional figure), the model fields of :class:`ModelParams` other than
ω, F, ε (``preset``, ``model``, ``backlash``, ``backlash_value``, ``free_damping``,
``zeta``, ``Ds``, ``Dd``, ``eps_m``, ``stiffness_ratio``) and the fields of
:class:`Numerics`. Per kind:

* map: ``x``, ``y`` (axes ``name:start:stop:num``), the third of ``omega``, ``F``, ``eps``,
  ``ics``, ``ics_box`` (array of 4), ``ics_random``, ``seed``, ``tile_points``;
* sweep: ``param``, ``start``, ``stop``, ``num``, the other two of ω, F, ε, ``direction``,
  ``follow``, ``chunks``, ``max_hits``, ``bifurcations`` (continue the periodic orbits and
  locate their bifurcations, default true), ``bifurcation_tol`` (default 1e-9);
* trajectory: ``omega``, ``F``, ``eps``.

A kind's own keys, their types, defaults and checks are the options of its command, as
:mod:`taichi_gear.jobs.options` declares them.

Every problem is found before any work starts: an unknown key, a wrong type, an impossible
value, an output that cannot be written, two jobs writing one file. The message names the
file, the job and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

from taichi_gear.errors import UserError
from taichi_gear.files.hdf5 import HDF5_SUFFIXES, figure_formats, read_toml, writability_problem
from taichi_gear.params import ModelParams, Numerics, ParameterError

from .options import BATCH_JOBS, TYPE_WORDS

KINDS = tuple(BATCH_JOBS)
COMMON_KEYS = {"name", "kind", "out", "plot"}
MODEL_KEYS = {f.name for f in fields(ModelParams)} - {"omega", "F", "eps"}
NUMERICS_KEYS = {f.name for f in fields(Numerics)}
#: A job kind's own keys: its declared options (jobs.options), which take precedence
#: over a Numerics field of the same name (a sweep's max_hits).
KIND_KEYS = {kind: set(job.names) for kind, job in BATCH_JOBS.items()}


class SpecError(ValueError, UserError):
    """A batch spec that cannot run; the message names the file, the job and the key."""


@dataclass(frozen=True)
class Job:
    """One validated job of a spec.

    Attributes:
        index: position in the spec (1-based); name, out, plot: as given.
        command: the spec's ``kind`` of job: map, sweep or trajectory, which does what the
            command of that name does.
        model: ModelParams keyword arguments other than ω, F, ε; numerics: the Numerics.
        options: the library arguments the kind's own keys make (jobs.options: axes as
            :class:`Axis`, a map's initial conditions as InitialConditions).
        spec: the job's keys exactly as written (with the defaults), for provenance.
    """

    index: int
    name: str
    command: str
    out: Path
    plot: Path | None
    model: dict
    numerics: Numerics
    options: dict
    spec: dict

    @property
    def label(self) -> str:
        return f"job {self.index} ({self.name!r})"


def _field_types(cls) -> dict:
    """Python types of a dataclass's fields, from their annotations."""
    names = {"int": int, "float": float, "str": str, "bool": bool, "int | None": int,
             "float | None": float}
    return {f.name: names.get(str(f.type), object) for f in fields(cls)}


#: The types of the common, model and numerics keys (a kind's own keys check themselves).
FIELD_TYPES = {**_field_types(ModelParams), **_field_types(Numerics),
               **{key: str for key in COMMON_KEYS}}


def _check_type(kind: str, key: str, value):
    """The value converted to its key's type (an int is a float), or a one-line error."""
    if key in KIND_KEYS[kind]:
        return BATCH_JOBS[kind][key].check(value)
    want = FIELD_TYPES.get(key, object)
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if want is int and isinstance(value, bool):
        raise ParameterError(f"{key} must be an integer, got {value!r}")
    if want is not object and not isinstance(value, want):
        raise ParameterError(f"{key} must be {TYPE_WORDS[want]}, got {value!r}")
    if want is float and not math.isfinite(value):
        raise ParameterError(f"{key} must be a finite number, got {value!r}")
    return value


def load_spec(path: str | Path, max_memory_gib: float | None = None) -> list[Job]:
    """Read and validate a spec file; raises SpecError naming the file, job and key.
    Each job's memory and disk are estimated and checked too (planning.check_resources,
    with ``max_memory_gib`` as the memory limit if given)."""
    path = Path(path)
    data = read_toml(path, "spec", SpecError)
    unknown = sorted(set(data) - {"defaults", "job"})
    if unknown:
        raise SpecError(f"{path}: unknown key {unknown[0]!r} at the top level (a spec has "
                        "[defaults] and [[job]] tables only)")
    defaults = data.get("defaults", {})
    raw_jobs = data.get("job", [])
    if not isinstance(defaults, dict) or not isinstance(raw_jobs, list):
        raise SpecError(f"{path}: [defaults] must be a table and [[job]] an array of tables")
    if not raw_jobs:
        raise SpecError(f"{path}: no [[job]] in the spec")
    every_key = COMMON_KEYS | MODEL_KEYS | NUMERICS_KEYS | set().union(*KIND_KEYS.values())
    for key in defaults:
        if key not in every_key:
            raise SpecError(f"{path}: [defaults]: unknown key {key!r}")
    jobs = []
    for i, raw in enumerate(raw_jobs, start=1):
        kind_keys = KIND_KEYS.get(raw.get("kind"), set())
        # a default applies to the jobs of the kinds that have the key
        applicable = {k: v for k, v in defaults.items()
                      if k in COMMON_KEYS | MODEL_KEYS | NUMERICS_KEYS | kind_keys}
        jobs.append(_job(path, i, {**applicable, **raw}, max_memory_gib))
    seen: dict[Path, Job] = {}
    for job in jobs:
        for name, target in (("out", job.out), ("plot", job.plot)):
            if target is None:
                continue
            key = target.resolve()
            if key in seen:
                raise SpecError(f"{path}: {job.label}: key {name!r}: {str(target)!r} is "
                                f"written by {seen[key].label} too")
            seen[key] = job
    names: dict[str, Job] = {}
    for job in jobs:
        if job.name in names:
            raise SpecError(f"{path}: {job.label}: key 'name': {job.name!r} is the name of "
                            f"{names[job.name].label} too")
        names[job.name] = job
    return jobs


def _job(path: Path, index: int, raw: dict, max_memory_gib: float | None = None) -> Job:
    label = f"job {index}" + (f" ({raw['name']!r})" if isinstance(raw.get("name"), str) else "")

    def fail(key, message):
        where = f"key {key!r}: " if key else ""
        raise SpecError(f"{path}: {label}: {where}{message}")

    kind = raw.get("kind")
    if kind not in KINDS:
        fail("kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    allowed = COMMON_KEYS | MODEL_KEYS | NUMERICS_KEYS | KIND_KEYS[kind]
    values = {}
    for key, value in raw.items():
        if key not in allowed:
            fail(key, f"unknown for a {kind} job")
        try:
            values[key] = _check_type(kind, key, value)
        except ParameterError as err:
            fail(key, str(err))
    if "out" not in values:
        fail("out", "missing: every job names its output file")
    model = {k: v for k, v in values.items() if k in MODEL_KEYS - KIND_KEYS[kind]}
    try:
        numerics = Numerics(**{k: v for k, v in values.items()
                               if k in NUMERICS_KEYS - KIND_KEYS[kind]})
        options = BATCH_JOBS[kind].arguments({k: v for k, v in values.items()
                                              if k in KIND_KEYS[kind]})
        _validate_model(kind, model, options, numerics, bool(values.get("curves")))
    except ParameterError as err:
        fail(_key_named_in(str(err), values), str(err))
    out = Path(values["out"])
    plot = Path(values["plot"]) if "plot" in values else None
    for key, target in (("out", out), ("plot", plot)):
        if target is not None:
            problem = writability_problem(target, folders_made=True)
            if problem:
                fail(key, problem)
    if out.suffix.lower() not in HDF5_SUFFIXES:
        fail("out", f"must be an HDF5 file (.h5), got {str(out)!r}")
    if plot is not None and plot.suffix.lower().lstrip(".") not in figure_formats():
        fail("plot", f"unknown figure format {plot.suffix!r} (use one of "
                     f"{', '.join(figure_formats())})")
    try:  # after the outputs are known to be writable
        _check_resources(kind, options, model, numerics, values, max_memory_gib)
    except ParameterError as err:
        fail(None, str(err))
    return Job(index, values.get("name", f"job {index}"), kind, out, plot, model, numerics,
               options, {k: raw[k] for k in raw})


def _key_named_in(message: str, values: dict) -> str | None:
    """The spec key a ParameterError message is about (messages start with the field)."""
    head = message.split(" ", 1)[0]
    for key in values:
        if head == key or message.startswith(f"{key} "):
            return key
    return None


def _check_resources(kind: str, options: dict, model: dict, numerics: Numerics,
                     values: dict, max_memory_gib: float | None) -> None:
    """The memory and disk of a job."""
    from taichi_gear.planning import check_resources, map_needs, sweep_needs

    if kind == "trajectory":
        from .trajectories import trajectory_needs

        needs = trajectory_needs(ModelParams(**options, **model), numerics)
        what = f"a trajectory of {numerics.record:,} recorded periods"
    elif kind == "map":
        x, y = options["x"], options["y"]
        needs = map_needs(x.num * y.num, options["ics"].count, numerics)
        what = f"a {x.num}×{y.num} map"
    elif kind == "sweep":
        needs = sweep_needs(options["axis"].num, numerics, options["max_hits"])
        what = f"a {options['axis'].num}-point sweep"
    else:
        return
    check_resources(what, *needs, out=values["out"], max_memory_gib=max_memory_gib)


def _validate_model(kind: str, model: dict, options: dict, numerics: Numerics,
                    curves: bool = False) -> None:
    """Build the model parameters of the job's corners, as the run will."""
    from taichi_gear.planning import check_point, check_run

    if kind == "trajectory":
        check_point(ModelParams(**options, **model), numerics)
        if numerics.phase0 != 0:
            raise ParameterError(f"a trajectory starts at mesh phase 0, got phase0 = "
                                 f"{numerics.phase0!r}")
        return
    axes = (options["x"], options["y"]) if kind == "map" else (options["axis"],)
    check_run(axes, options["fixed"], numerics, **model)
    if kind == "map":
        from .map_curves import curves_problem
        from .options import check_map_job

        check_map_job(*axes, numerics, options["safe"])
        problem = curves_problem(*axes, "curves: this is a") if curves else None
        if problem:
            raise ParameterError(problem)
    if kind == "sweep":
        from .sweep import check_bifurcation_tol, check_sweep_job, sweep_direction

        sweep_direction(options["axis"], options["direction"])
        check_bifurcation_tol(options["axis"], options["bifurcation_tol"],
                              options["bifurcations"])
        check_sweep_job(options["follow"], options["fixed_transient"])
