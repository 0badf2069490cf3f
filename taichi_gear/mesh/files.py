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


#: What each physical quantity is, by its name without the tooth pair and side.
QUANTITIES = {
    "k_elastic": "elastic stiffness", "k_bending": "bending stiffness of the tooth",
    "k_shear": "shear stiffness of the tooth", "k_axial": "axial compressive stiffness of "
    "the tooth", "k_fillet": "fillet-foundation stiffness", "k_thermal": "stiffness of the "
    "thermal deformation", "k_oil": "oil-film stiffness", "k_mesh": "comprehensive mesh "
    "stiffness", "k_comprehensive": "comprehensive stiffness of the tooth pair",
    "roll": "roll distance of the contact point", "share": "load share",
    "mu": "friction coefficient (signed by the sliding speed)", "arm": "friction arm over "
    "the base radius", "film": "oil-film thickness", "flash": "flash temperature",
    "delta_t": "thermal deformation", "pressure": "maximum Hertzian pressure",
    "slide_roll": "slide-to-roll ratio", "h": "friction factor h",
    "deflection": "static deflection", "backlash": "backlash",
}


def _unit(name: str) -> str:
    return UNITS.get(name.split("_")[0], "1")


def _long_name(name: str) -> str:
    """``k_elastic_1_drive`` → "elastic stiffness, tooth pair 1, drive side"."""
    words = name.split("_")
    side = words.pop() if words[-1] in ("drive", "back") else None
    pair = words.pop() if words[-1] in ("1", "2") else None
    text = QUANTITIES.get("_".join(words), "_".join(words))
    return text + (f", tooth pair {pair}" if pair else "") + (f", {side} side" if side else "")


def save_cycle(cycle: MeshCycle, path) -> None:
    """Write ``cycle`` to ``path`` atomically (no partial file on failure)."""
    with atomic_h5(path) as f:
        f.attrs["kind"] = "tables"
        f.attrs["version"] = __version__
        phase = f.create_dataset("phase", data=cycle.phase.ravel())
        phase.make_scale("phase")
        phase.attrs.update(long_name="mesh phase φ (zone by zone, switches repeated)",
                           units="1")
        zone = f.create_dataset("zone", data=np.repeat([0, 1], cycle.phase.shape[1]).astype(np.int8))
        zone.attrs["flag_values"] = np.array([0, 1], dtype=np.int8)
        zone.attrs["flag_meanings"] = "double_tooth single_tooth"
        zone.attrs.update(long_name="mesh zone", units="1")
        zone.dims[0].attach_scale(phase)
        write_fields(f, TABLES_FIELDS,
                     {fd.name: getattr(cycle.tables, fd.name).ravel() for fd in TABLES_FIELDS}, {})
        physical = f.create_group("physical")
        for name, value in sorted(cycle.values.items()):
            d = physical.create_dataset(name, data=np.asarray(value, dtype=float).ravel())
            d.attrs.update(long_name=_long_name(name), units=_unit(name))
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


def mesh_tables_job(preset: str | None = None, gear=None, reference: str | None = None, *,
                    out=None, plot=None, overwrite: bool = False) -> list[str]:
    """What ``taichi-gear tables`` does: the mesh cycle of the ``preset``'s gear pair
    (default ``paper``) or of the gear-pair TOML file ``gear`` (not both) (with its stiffness ``reference``, if given),
    saved to ``out`` (refused while another run writes it, and if it holds another kind of
    our files, unless ``overwrite``) and drawn to ``plot``. Returns the lines to print: the
    cycle's summary and what was written."""
    from taichi_gear.files.locks import holding

    with holding(out):
        return _mesh_tables(preset, gear, reference, out, plot, overwrite)


def _mesh_tables(preset, gear, reference, out, plot, overwrite) -> list[str]:
    """mesh_tables_job with its output's lock held."""
    from taichi_gear.files.hdf5 import check_outputs

    from .cycle import mesh_cycle, paper_cycle
    from .gear import GearError, load_gear_file

    check_outputs(out, plot, kind="tables", overwrite=overwrite)
    if gear is not None and preset is not None:
        raise GearError(f"give a preset or a gear file, not both: --preset {preset} would be "
                        f"ignored for --gear {gear}")
    preset = preset or "paper"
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
