"""The problem that continuation solves, shared by branches in one parameter
(analysis.continuation) and bifurcation curves across a plane of two (analysis.curves):
the period map Pⁿ(z; λ) over one or two of ω, F, ε (MODEL.md §10), and the parts of the
pseudo-arclength predictor–corrector that both use.

A point of a continuation is y = (x, v, λ₁[, λ₂]): the orbit's state z at t = 0 and the
continued parameters. :class:`PeriodMap` turns such points into kernel rows and evaluates
Pⁿ on them (its image, monodromy, counts and grazing functions: an orbits.PassRecord);
:func:`bordered_step` is one Newton step of the corrector's bordered system, the
extended system's Jacobian with the arclength constraint's normal as its last row.
"""

from __future__ import annotations

import numpy as np

from taichi_gear.engine.launch import point_array
from taichi_gear.params import ModelParams, Numerics, ParameterError

from .orbits import PassRecord, evaluate_passes

#: The column of each continuation parameter in a kernel point row (launch.point_array).
PARAM_COLUMN = {"omega": 0, "F": 1, "eps": 2}
#: The corrector's tolerance at the points of a branch or curve between its first point
#: and its located points, which are solved to a tighter one: these only carry the test
#: functions' signs (wrong only within ~1e-8 of a root, which the location then finds)
#: and the curve drawn, and one Newton step fewer per point makes continuation a third
#: faster.
STEP_TOL = 1e-8
#: A corrected point farther than this many steps from its prediction is refused (the
#: step is halved): Newton's method has jumped to another family of orbits.
CORRECTION = 0.5
#: A branch or curve closes where it comes back to within this share of the step to an
#: orbit it has passed.
CLOSED = 0.2
#: A bordered system whose determinant is below this in modulus is singular.
SINGULAR_DET = 1e-300


def parameter_rows(fixed: dict, param: str, values, z) -> np.ndarray:
    """Kernel point rows (launch.point_array) with ``param`` at ``values``, the other two
    of ω, F, ε from ``fixed``, and the starts z (J, 2)."""
    columns = {**fixed, param: np.asarray(values, dtype=float)}
    z = np.asarray(z, dtype=float).reshape(-1, 2)
    return point_array(columns["omega"], columns["F"], columns["eps"], z[:, 0], z[:, 1])


class PeriodMap:
    """Pⁿ over the parameters ``axes`` (one or two of ω, F, ε), the others at ``fixed``,
    with the model ``params``, the ``numerics`` and the mesh ``tables`` (default those
    of params.preset)."""

    def __init__(self, axes: tuple, fixed: dict, params: ModelParams, numerics: Numerics,
                 tables=None):
        from taichi_gear.mesh.presets import mesh_tables

        for axis in axes:
            if axis not in PARAM_COLUMN:
                raise ParameterError(f"param must be one of omega, F, eps, got {axis!r}")
        self.axes, self.fixed = tuple(axes), dict(fixed)
        self.params, self.numerics = params, numerics
        self.tables = tables if tables is not None else mesh_tables(params)

    def rows(self, y: np.ndarray) -> np.ndarray:
        """Kernel point rows (J, 5) of the points y (J, 2 + len(axes))."""
        columns = {**self.fixed, **{a: y[:, 2 + k] for k, a in enumerate(self.axes)}}
        return point_array(columns["omega"], columns["F"], columns["eps"], y[:, 0], y[:, 1])

    def evaluate(self, y: np.ndarray, n: np.ndarray, rows: np.ndarray,
                 into: PassRecord) -> None:
        """Pⁿ at the rows ``rows`` of the points y, each its own n, in one launch, recorded
        into those rows of ``into`` (orbits.evaluate_passes)."""
        evaluate_passes(self.rows(y), n, rows, self.params, self.numerics, self.tables, into)


def bordered_step(block: np.ndarray, normal: np.ndarray, residual: np.ndarray,
                  constraint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One Newton step of J bordered systems [DG; normalᵀ] Δ = −[G; c]: DG (J, d − 1, d),
    normal (J, d), G (J, d − 1) and c (J,). Returns the updates Δ (J, d), zero where the
    system is singular, and which are (J,)."""
    system = np.concatenate([block, normal[:, None, :]], axis=1)
    rhs = -np.concatenate([residual, constraint[:, None]], axis=1)
    with np.errstate(all="ignore"):
        singular = ~(np.abs(np.linalg.det(system)) > SINGULAR_DET)
    update = np.zeros(rhs.shape)
    if (~singular).any():
        update[~singular] = np.linalg.solve(system[~singular],
                                            rhs[~singular][:, :, None])[:, :, 0]
    return update, singular
