"""Validation of a run before any work, in one place: the library's job functions, the
command line and the batch spec all call :func:`check_run`.

Nothing here starts Taichi or allocates the run's memory: a bad value is refused in
milliseconds, with one line that names it.
"""

from __future__ import annotations

import itertools

from .axes import Axis, fixed_values
from .params import ModelParams, Numerics
from .presets import mesh_tables
from .tables import check_step_stability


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
    base = ModelParams(**{**fixed_vals, **{a.name: a.start for a in axes}}, **model_options)
    tables = mesh_tables(base)  # ω, F and ε do not change the tables
    names = [a.name for a in axes]
    for corner in itertools.product(*[(a.start, a.stop) for a in axes]):
        check_point(base.replace(**dict(zip(names, corner))), numerics, tables)
    return base, fixed_vals


def check_point(params: ModelParams, numerics: Numerics, tables=None) -> None:
    """Validate one parameter point: RK4's step stability at its ω with its tables
    (``params`` validated itself when it was built)."""
    tables = tables if tables is not None else mesh_tables(params)
    check_step_stability(tables, numerics.steps_per_period, params.omega, numerics)
