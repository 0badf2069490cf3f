"""The mesh-parameter presets (MODEL.md §8): the tables each ``preset`` of ModelParams names.

``piecewise`` is built here from the model's constants; ``paper`` comes from the gear
geometry through :mod:`taichi_gear.mesh`. Both return :class:`~taichi_gear.mesh.tables.MeshTables`,
which the mesh module produces and the step grid reads.
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

from taichi_gear.params import ModelParams

from . import paper_tables
from .tables import MeshTables


def piecewise_stiffness(eps_m: float, ratio: float) -> tuple[float, float]:
    """(k_single, k_double) with k_double/k_single = ratio and phase mean 1 (MODEL.md §8)."""
    k_single = 1.0 / ((eps_m - 1.0) * ratio + (2.0 - eps_m))
    return k_single, ratio * k_single


def piecewise_tables(params: ModelParams) -> MeshTables:
    """The ``piecewise`` preset (MODEL.md §8) for the five-state or the traditional model.

    Five-state: D = Dd / Ds and k = k2 / k1 in the double / single zone, friction off
    (h = 1), contact damping ξ = 2ζ sqrt(k). Traditional (MODEL.md §7): the same stiffness,
    a constant half-backlash b, viscous damping 2ζ acting at all times and none in contact.
    """
    k_single, k_double = piecewise_stiffness(params.eps_m, params.stiffness_ratio)
    k = np.array([[k_double, k_double], [k_single, k_single]])
    ones = np.ones((2, 2))
    if params.model == "traditional":
        b = params.traditional_backlash
        return MeshTables(
            eps_m=params.eps_m, k_drive=k, k_back=k.copy(), D=b * ones,
            h_drive=ones, h_back=ones.copy(), xi_drive=0 * ones, xi_back=0 * ones,
            free_damping=2.0 * params.zeta,
        )
    D = np.array([[params.Dd, params.Dd], [params.Ds, params.Ds]])
    xi = 2.0 * params.zeta * np.sqrt(k)
    return MeshTables(
        eps_m=params.eps_m, k_drive=k, k_back=k.copy(), D=D,
        h_drive=ones, h_back=ones.copy(), xi_drive=xi, xi_back=xi.copy(),
    )


def paper_preset_tables(params: ModelParams) -> MeshTables:
    """The ``paper`` preset (MODEL.md §8): tables computed from the paper's gear pair by
    :mod:`taichi_gear.mesh`. Traditional model (MODEL.md §7): the same drive-side stiffness
    on both sides, a constant half-backlash b (default: the phase average of the paper's
    D), no friction, viscous damping 2ζ at all times."""
    tables = paper_tables()
    if params.model != "traditional":  # contact damping with this run's ζ (eq. 38)
        return replace(tables, xi_drive=2.0 * params.zeta * np.sqrt(tables.k_drive),
                       xi_back=2.0 * params.zeta * np.sqrt(tables.k_back))
    b = params.backlash if params.backlash is not None else tables.mean("D")
    ones = np.ones_like(tables.D)
    return MeshTables(
        eps_m=tables.eps_m, k_drive=tables.k_drive, k_back=tables.k_drive.copy(), D=b * ones,
        h_drive=ones, h_back=ones.copy(), xi_drive=0 * ones, xi_back=0 * ones,
        free_damping=2.0 * params.zeta,
    )


def mesh_tables(params: ModelParams) -> MeshTables:
    """Tables of the preset named in ``params`` (one object for all the ω, F, ε of one
    model: the tables do not depend on them, and the engine keeps the step grids of the
    last few tables by their identity). The tables are shared: read them, never write."""
    return _tables_of(replace(params, omega=1.0, F=0.0, eps=0.0))


@functools.lru_cache(maxsize=16)
def _tables_of(params: ModelParams) -> MeshTables:
    if params.preset == "piecewise":
        return piecewise_tables(params)
    if params.preset == "paper":
        return paper_preset_tables(params)
    raise ValueError(f"unknown preset {params.preset!r}")  # ModelParams validates first
