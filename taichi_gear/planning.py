"""Validation of a run before any work, in one place: the library's job functions, the
command line and the batch spec all call :func:`check_run`, and :func:`check_resources`
with the memory and disk a run will need (:func:`map_needs`, :func:`sweep_needs`).

Nothing here starts Taichi or allocates the run's memory: a bad value is refused in
milliseconds, with one line that names it.
"""

from __future__ import annotations

import itertools
import math
import os
import shutil
import warnings
from pathlib import Path

import numpy as np

from taichi_gear.axes import Axis, fixed_values, parameter_axes
from taichi_gear.engine.contract import Sizes
from taichi_gear.engine.contract import bytes_per_point as buffer_bytes
from taichi_gear.engine.launch import resolve_integrator
from taichi_gear.files.map_file import CODE_BYTES, code_capacity
from taichi_gear.files.schema import map_fields, map_sizes
from taichi_gear.mesh.presets import mesh_tables
from taichi_gear.mesh.tables import check_step_stability
from taichi_gear.params import ModelParams, Numerics, ParameterError

GIB = 2**30
#: Host memory one tile may use for the kernel's per-point buffers, at most; less when
#: the machine has less than 8 times this available.
TILE_MEMORY_BYTES = 256 * 2**20
#: Of the memory available when a run starts, the share it may plan to use by default.
MEMORY_SHARE = 0.5


def check_run(axes: tuple[Axis, ...], fixed: dict, numerics: Numerics,
              **model_options) -> tuple[ModelParams, dict]:
    """Validate a run over the box that ``axes`` span (none for one trajectory).

    The model parameters are built at every corner of the box (ω, F and ε are checked
    against their ranges there; each is linear along its axis, so the corners bound it),
    and RK4's step stability is checked at each corner's ω with the run's tables.

    Returns (the base parameters, the axes at their first values; the values of the
    parameters that are not axes). Raises ParameterError naming the bad value.
    """
    fixed_vals = fixed_values(axes, fixed)
    axes = parameter_axes(axes)  # an initial-state axis changes no parameter
    base = ModelParams(**{**fixed_vals, **{a.name: a.start for a in axes}}, **model_options)
    tables = mesh_tables(base)  # ω, F and ε do not change the tables
    names = [a.name for a in axes]
    corners = [base.replace(**dict(zip(names, c)))
               for c in itertools.product(*[(a.start, a.stop) for a in axes])]
    exact = resolve_integrator(numerics, tables) == "exact"
    for params in corners:
        if not exact:
            check_step_stability(tables, numerics.steps_per_period, params.omega, numerics)
    warn_numerics([p.omega for p in corners], base.zeta, numerics, tables, exact)
    return base, fixed_vals


def with_integrator(params: ModelParams, numerics: Numerics) -> Numerics:
    """The numerics with the integrator that will run (``exact`` or ``rk4``) in place of
    ``auto``, so that a result, its file and its figure say which ran (engine.launch.
    resolve_integrator: exact where the tables of ``params`` allow it)."""
    return numerics.replace(integrator=resolve_integrator(numerics, mesh_tables(params)))


def check_point(params: ModelParams, numerics: Numerics, tables=None) -> None:
    """Validate one parameter point: RK4's step stability at its ω with its tables
    (``params`` validated itself when it was built), and warn where its numerics cannot
    be trusted (:func:`warn_numerics`)."""
    tables = tables if tables is not None else mesh_tables(params)
    exact = resolve_integrator(numerics, tables) == "exact"
    if not exact:
        check_step_stability(tables, numerics.steps_per_period, params.omega, numerics)
    warn_numerics([params.omega], params.zeta, numerics, tables, exact)


class NumericsWarning(UserWarning):
    """Numerics that run but whose results cannot be trusted (docs/NUMERICS.md)."""


#: Above this h·√k_max (time step times the stiffest contact's natural frequency) RK4's
#: error is no longer small: at ω = 0.6 the TLE moves by 2e-4 at 0.70 (S = 16) and by
#: 2e-5 at 0.47 (S = 24) from its converged value; S = 8 (1.4) gives a wrong code. The
#: automatic step count keeps it below 0.06.
ACCURATE_STEP = 0.5
#: A transient shorter than this many contact damping times 1/(ζ √k_mean) may not have
#: settled on the attractor.
SETTLING_TIMES = 10


def warn_numerics(omegas, zeta: float, numerics: Numerics, tables, exact: bool = False) -> None:
    """Warn (NumericsWarning) once per criterion where the numerics cannot be trusted at
    any of the meshing frequencies ``omegas``: a time step too coarse for RK4's accuracy
    (h·√k_max > ACCURATE_STEP), or a transient too short to settle (shorter than
    SETTLING_TIMES damping times; with ζ = 0 nothing damps the transient)."""
    stiffest = math.sqrt(float(max(np.max(tables.h_drive * tables.k_drive),
                                   np.max(tables.h_back * tables.k_back))))
    coarse = max(2.0 * math.pi / (w * numerics.steps_for(w)) * stiffest for w in omegas)
    if coarse > ACCURATE_STEP and not exact:  # the exact integrator has no step error
        w = min(omegas) if numerics.steps_per_period else max(omegas)
        warnings.warn(NumericsWarning(
            f"steps_per_period={numerics.steps_for(w)} is coarse at omega={w:g}: time step × "
            f"contact frequency = {coarse:.2f} > {ACCURATE_STEP}, RK4's error is not small and "
            "the code or TLE may be wrong; use more steps (or the automatic count)"),
            stacklevel=3)
    if zeta <= 0:
        warnings.warn(NumericsWarning(
            "zeta = 0: nothing damps the transient, so the motion need not settle on an "
            "attractor (its code and TLE describe the last recorded periods only)"),
            stacklevel=3)
        return
    settle = SETTLING_TIMES / (zeta * math.sqrt(tables.mean("k_drive")))
    shortest = numerics.transient * 2.0 * math.pi / max(omegas)
    if shortest < settle:
        warnings.warn(NumericsWarning(
            f"the transient of {numerics.transient} mesh periods lasts {shortest:.3g} time "
            f"units at omega={max(omegas):g}, less than {SETTLING_TIMES} damping times "
            f"1/(zeta sqrt(k)) = {settle:.3g}: the motion may not be on its attractor yet; "
            "use a longer transient"), stacklevel=3)


# ---------------------------------------------------------------- memory and disk


class ResourceError(ParameterError):
    """A run that would need more memory or disk than it may use; the message gives the
    estimate and the limit."""


def available_memory() -> int:
    """Bytes of memory available now (physical memory if the OS does not say)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 * TILE_MEMORY_BYTES


#: A point's share, in bytes, of what a run holds beside the kernel's buffers (its row of
#: the classification and of the results object).
HOST_BYTES_PER_POINT = 512


def bytes_per_point(numerics: Numerics, max_hits: int) -> int:
    """Host memory for one point: the kernel's buffers (taichi_gear.engine.contract, the one
    declaration launch allocates from) and HOST_BYTES_PER_POINT."""
    sizes = Sizes(record=numerics.record, n_max=numerics.n_max, hits=max(max_hits, 1))
    return buffer_bytes(sizes) + HOST_BYTES_PER_POINT


def map_needs(points: int, ics: int, numerics: Numerics) -> tuple[int, int]:
    """(memory, disk) in bytes of a map of ``points`` points with ``ics`` initial
    conditions each: the MapResult and the map file hold every field of each point, and a
    tile's kernel buffers come on top; on disk, the file being written (with its code
    table of fixed-length entries, files.map_file.code_capacity) and, while it is
    finished, the final file beside it."""
    sizes = map_sizes(1, 1, ics)  # one point: the other dimensions' lengths
    per_point = sum(np.dtype(f.dtype).itemsize * math.prod(sizes[d] for d in f.dims)
                    for f in map_fields(ics))
    disk = 2 * points * per_point + CODE_BYTES * code_capacity(points, ics)
    tile = min(points * ics * bytes_per_point(numerics, 0), TILE_MEMORY_BYTES)
    return points * per_point + tile, disk


def sweep_needs(points: int, numerics: Numerics, max_hits: int) -> tuple[int, int]:
    """(memory, disk) in bytes of a sweep: every point's records are kept until the sweep
    is merged (twice, while merging); the file holds them once."""
    per_point = bytes_per_point(numerics, max_hits)
    return 2 * points * per_point, points * per_point


def size_text(n: float) -> str:
    """A size in bytes, in GiB, MiB or KiB."""
    for unit, size in (("GiB", GIB), ("MiB", 2**20)):
        if n >= size / 10:
            return f"{n / size:,.1f} {unit}"
    return f"{n / 1024:,.1f} KiB"


def check_resources(what: str, memory: int, disk: int, out=None,
                    max_memory_gib: float | None = None) -> None:
    """Refuse a run that would need more memory than ``max_memory_gib`` (default: half
    of the memory available now) or more disk than the free space where ``out`` goes."""
    if max_memory_gib is not None:
        if not max_memory_gib > 0:
            raise ParameterError(f"max_memory must be > 0 GiB, got {max_memory_gib!r}")
        limit, why = int(max_memory_gib * GIB), "the --max-memory limit"
    else:
        limit = int(MEMORY_SHARE * available_memory())
        why = "half of the memory available now; raise it with --max-memory GIB"
    if memory > limit:
        raise ResourceError(f"{what} needs about {size_text(memory)} of memory, more than "
                            f"{size_text(limit)} ({why}); make it smaller or cut it in parts")
    if out is not None and disk > 0:
        folder = Path(out).resolve().parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        free = shutil.disk_usage(folder).free
        if disk > free:
            raise ResourceError(f"{what} needs about {size_text(disk)} of disk for "
                                f"{str(out)!r}, and only {size_text(free)} is free there")
