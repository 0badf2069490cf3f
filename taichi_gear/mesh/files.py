"""A mesh cycle as an HDF5 file (``kind = "tables"``), readable by h5py and xarray.

Layout: one dimension ``phase`` (2N samples: the double zone's N, then the single zone's
N, each with its endpoints, so the switch phases appear twice and jumps stay sharp), with
a ``zone`` variable (0 double, 1 single); the kernel's dimensionless tables (``k_drive``,
``k_back``, ``D``, ``h_drive``, ``h_back``, ``xi_drive``, ``xi_back``) and every physical
quantity of :class:`~taichi_gear.mesh.cycle.MeshCycle` (``units`` attribute each, NaN where
a pair is out of mesh). Root attributes: the gear-pair fields (``gear_`` prefix), the
derived geometry (``geometry_``), ``normal_load``, ``hertz``, ``stiffness_scale``,
``length_scale``, ``Ds``, ``Dd``, ``eps_m``, ``version``.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from taichi_gear._version import __version__
from taichi_gear.files.hdf5 import atomic_h5
from taichi_gear.files.schema import TABLES_FIELDS, read_fields, write_fields

from .cycle import MeshCycle
from .gear import GearPair
from .geometry import Geometry
from .tables import MeshTables

#: Units by the leading part of a quantity's name.
UNITS = {"k": "N/m", "roll": "m", "share": "1", "mu": "1", "arm": "1", "film": "m",
         "flash": "K", "delta": "m", "pressure": "Pa", "slide": "1", "h": "1",
         "deflection": "m", "backlash": "m"}


def _unit(name: str) -> str:
    return UNITS.get(name.split("_")[0], "1")


def save_cycle(cycle: MeshCycle, path) -> None:
    """Write ``cycle`` to ``path`` atomically (no partial file on failure)."""
    with atomic_h5(path) as f:
        f.attrs["kind"] = "tables"
        f.attrs["version"] = __version__
        phase = f.create_dataset("phase", data=cycle.phase.ravel())
        phase.make_scale("phase")
        phase.attrs["long_name"] = "mesh phase φ (zone by zone, switches repeated)"
        zone = f.create_dataset("zone", data=np.repeat([0, 1], cycle.phase.shape[1]).astype(np.int8))
        zone.attrs["flag_values"] = np.array([0, 1], dtype=np.int8)
        zone.attrs["flag_meanings"] = "double_tooth single_tooth"
        zone.dims[0].attach_scale(phase)
        write_fields(f, TABLES_FIELDS,
                     {fd.name: getattr(cycle.tables, fd.name).ravel() for fd in TABLES_FIELDS}, {})
        physical = f.create_group("physical")
        for name, value in sorted(cycle.values.items()):
            d = physical.create_dataset(name, data=np.asarray(value, dtype=float).ravel())
            d.attrs["units"] = _unit(name)
            d.dims[0].attach_scale(phase)
        for field in fields(GearPair):
            f.attrs[f"gear_{field.name}"] = getattr(cycle.pair, field.name)
        for field in fields(Geometry):
            f.attrs[f"geometry_{field.name}"] = np.asarray(getattr(cycle.geometry, field.name))
        for key in ("normal_load", "hertz", "stiffness_scale", "length_scale"):
            f.attrs[key] = getattr(cycle, key)
        f.attrs["Ds"], f.attrs["Dd"] = cycle.Ds, cycle.Dd
        f.attrs["eps_m"] = cycle.geometry.contact_ratio
        f.attrs["free_damping"] = cycle.tables.free_damping


def load_cycle(path) -> MeshCycle:
    """Read a file written by :func:`save_cycle`."""
    import h5py

    def plain(v):
        if isinstance(v, bytes):
            return v.decode()
        if isinstance(v, np.ndarray) and v.ndim == 1:
            return tuple(x.item() for x in v)
        return v.item() if isinstance(v, (np.generic, np.ndarray)) else v

    with h5py.File(path, "r") as f:
        a = dict(f.attrs)
        n = f["phase"].shape[0] // 2
        phase = f["phase"][:].reshape(2, n)
        tables = {name: v.reshape(2, n) for name, v in read_fields(f, TABLES_FIELDS).items()}
        values = {k: f["physical"][k][:].reshape(2, n) for k in f["physical"]}
    pair = GearPair(**{fd.name: plain(a[f"gear_{fd.name}"]) for fd in fields(GearPair)})
    geo = Geometry(**{fd.name: plain(a[f"geometry_{fd.name}"]) for fd in fields(Geometry)})
    mesh = MeshTables(eps_m=float(a["eps_m"]), free_damping=float(a["free_damping"]), **tables)
    return MeshCycle(pair, geo, phase, values, float(a["normal_load"]), float(a["hertz"]),
                     float(a["stiffness_scale"]), float(a["length_scale"]), mesh)


def mesh_tables_job(preset: str = "paper", gear=None, reference: str | None = None, *,
                    out=None, plot=None) -> list[str]:
    """What ``taichi-gear tables`` does: the mesh cycle of the ``paper`` preset's gear pair
    or of the gear-pair TOML file ``gear`` (with its stiffness ``reference``, if given),
    saved to ``out`` and drawn to ``plot``. Returns the lines to print: the cycle's summary
    and what was written."""
    from taichi_gear.files.hdf5 import check_outputs

    from .cycle import mesh_cycle, paper_cycle
    from .gear import GearError, load_gear_file

    check_outputs(out, plot)
    if gear is not None:
        pair = load_gear_file(gear)
        if reference is not None:
            pair = pair.replace(stiffness_reference=reference)
        try:
            cycle = mesh_cycle(pair)
        except GearError as err:
            raise GearError(f"{gear}: {err}") from None
    elif preset == "paper":
        cycle = paper_cycle(reference or "elastic")
    else:
        raise GearError(f"the {preset} preset has no gear geometry (MODEL.md §8); use "
                        "--preset paper or --gear FILE.toml")
    lines = [cycle.summary()]
    if out is not None:
        save_cycle(cycle, out)
        lines.append(f"wrote {out}")
    if plot is not None:
        cycle.plot(plot)
        lines.append(f"wrote {plot}")
    return lines
