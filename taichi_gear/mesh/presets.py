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
    """The ``piecewise`` preset (MODEL.md §8): D = Dd / Ds and k = k2 / k1 in the double /
    single zone, friction off (h = 1), contact damping ξ = 2ζ sqrt(k) (eq. 38)."""
    k_single, k_double = piecewise_stiffness(params.eps_m, params.stiffness_ratio)
    k = np.array([[k_double, k_double], [k_single, k_single]])
    ones = np.ones((2, 2))
    D = np.array([[params.Dd, params.Dd], [params.Ds, params.Ds]])
    xi = 2.0 * params.zeta * np.sqrt(k)
    return MeshTables(
        eps_m=params.eps_m, k_drive=k, k_back=k.copy(), D=D,
        h_drive=ones, h_back=ones.copy(), xi_drive=xi, xi_back=xi.copy(),
    )


def paper_preset_tables(params: ModelParams) -> MeshTables:
    """The ``paper`` preset (MODEL.md §8): tables computed from the paper's gear pair by
    :mod:`taichi_gear.mesh`, with contact damping at this run's ζ (eq. 38)."""
    tables = paper_tables()
    return replace(tables, xi_drive=2.0 * params.zeta * np.sqrt(tables.k_drive),
                   xi_back=2.0 * params.zeta * np.sqrt(tables.k_back))


def constant_backlash(params: ModelParams, tables: MeshTables) -> float:
    """b of a constant backlash: backlash_value, or the phase average of the preset's
    D(φ): (ε_m − 1)·Dd + (2 − ε_m)·Ds for ``piecewise`` (MODEL.md §7, ≈ 0.8305)."""
    if params.backlash_value is not None:
        return float(params.backlash_value)
    if params.preset == "piecewise":
        return (params.eps_m - 1.0) * params.Dd + (2.0 - params.eps_m) * params.Ds
    return tables.mean("D")


def with_switches(tables: MeshTables, params: ModelParams) -> MeshTables:
    """The preset's tables as the model and its switches change them:

    * the traditional model's stiffness (MODEL.md §7): the drive side's on both sides,
      and no friction (h = 1); the ``piecewise`` tables are so already;
    * a constant backlash: D = b at every phase, b = backlash_value or the phase average
      of the preset's D(φ) ((ε_m − 1)·Dd + (2 − ε_m)·Ds for ``piecewise``, MODEL.md §7);
    * free damping on: viscous damping c0 = 2ζ√k̄ at all times (k̄ = 1, the tables' mean
      stiffness) in place of the contact damping (ξ = 0), as in MODEL.md §7.
    """
    if params.model == "traditional":
        ones = np.ones_like(tables.h_drive)
        tables = replace(tables, k_back=tables.k_drive.copy(), h_drive=ones,
                         h_back=ones.copy())
    if params.constant_backlash:
        tables = replace(tables, D=np.full_like(tables.D, constant_backlash(params, tables)))
    if params.free_damping == "on":
        zero = np.zeros_like(tables.xi_drive)
        tables = replace(tables, xi_drive=zero, xi_back=zero.copy(),
                         free_damping=2.0 * params.zeta)
    return tables


def mesh_tables(params: ModelParams) -> MeshTables:
    """Tables of the preset named in ``params`` (one object for all the ω, F, ε of one
    model: the tables do not depend on them, and the engine keeps the step grids of the
    last few tables by their identity). The tables are shared: read them, never write."""
    return _tables_of(replace(params, omega=1.0, F=0.0, eps=0.0))


@functools.lru_cache(maxsize=16)
def _tables_of(params: ModelParams) -> MeshTables:
    if params.preset == "piecewise":
        return with_switches(piecewise_tables(params), params)
    if params.preset == "paper":
        return with_switches(paper_preset_tables(params), params)
    raise ValueError(f"unknown preset {params.preset!r}")  # ModelParams validates first
