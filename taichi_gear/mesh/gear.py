"""The gear-pair description: every input of the mesh-parameter chain, with its unit.

A gear file is a TOML table whose keys are the field names of :class:`GearPair` (units in
the names: ``_mm``, ``_um``, ``_deg``, ``_gpa``, ...). Every field must be given except the
three of OPTIONAL_FIELDS; missing and unknown keys, wrong types and impossible values are
refused with a :class:`GearError` that names the field.

The paper's pair (:func:`paper_pair`) is MODEL.md Table 1 plus the values the paper does
not print; each of those is marked *assumed* below, with the reason (see docs/MESH.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from taichi_gear.errors import UserError
from taichi_gear.files.hdf5 import read_toml


class GearError(ValueError, UserError):
    """An invalid gear-pair field; the message names the field (and the file)."""


@dataclass(frozen=True)
class GearPair:
    """A spur gear pair, its materials, lubricant and operating point.

    Geometry (standard involute teeth, no profile shift):
        pinion_teeth, gear_teeth: tooth numbers z_p, z_g.
        module_mm: module m.
        pinion_face_width_mm, gear_face_width_mm: face widths; the contact width is the
            smaller one.
        pressure_angle_deg: pressure angle α of the basic rack.
        addendum_coefficient: h_a* (addendum = h_a*·m).
        dedendum_coefficient: h_f* (dedendum = h_f*·m, root radius r − h_f*·m).
        centre_distance_mm: operating centre distance; 0 means the standard m(z_p + z_g)/2.
        pinion_bore_radius_mm, gear_bore_radius_mm: radius of the bore (hub), for the
            fillet-foundation stiffness.
        pinion_inertia_kg_mm2, gear_inertia_kg_mm2: moments of inertia; only their ratio
            enters the tables (the friction arms of eq. 5, 14).
    Material (both gears):
        youngs_modulus_gpa, poisson_ratio: E, ν.
        density_kg_m3, specific_heat_j_kgk, thermal_conductivity_w_mk: for the thermal
            contact coefficient of the flash temperature.
        thermal_expansion_per_k: linear expansion coefficient.
    Lubricant and surfaces:
        oil_viscosity_pa_s: dynamic viscosity η at the inlet (MODEL.md: η_M = 0.058 Pa·s).
        pressure_viscosity_per_gpa: pressure-viscosity coefficient α_p of the film formula.
        roughness_um: composite surface roughness S of the friction formula.
    Operating point:
        pinion_speed_rpm: pinion speed n_p.
        pinion_torque_nm: pinion torque T_p; the static normal load is T_p / r_bp.
        bulk_temperature_rise_k: bulk temperature of the teeth above ambient.
    Normalisation:
        static_backlash_um: static backlash d0 (MODEL.md eq. 31).
        damping_ratio: meshing damping ratio ζ (ξ = 2ζ sqrt(k), eq. 38).
        length_scale_um: the length that makes x dimensionless; 0 means "such that the
            single-zone half-backlash is Ds = 0.89" (the paper's convention).
        stiffness_reference: ``elastic`` (k_av = mean elastic mesh stiffness, so thermal and
            oil-film compliance bring the dimensionless stiffness below 1) or
            ``comprehensive`` (k_av = mean comprehensive stiffness: table mean 1).
    """

    pinion_teeth: int = 21
    gear_teeth: int = 26
    module_mm: float = 5.0
    pinion_face_width_mm: float = 50.0
    gear_face_width_mm: float = 48.0
    pressure_angle_deg: float = 20.0
    addendum_coefficient: float = 1.0
    dedendum_coefficient: float = 1.25
    centre_distance_mm: float = 0.0
    pinion_bore_radius_mm: float = 20.0
    gear_bore_radius_mm: float = 25.0
    pinion_inertia_kg_mm2: float = 0.21
    gear_inertia_kg_mm2: float = 0.26
    youngs_modulus_gpa: float = 206.0
    poisson_ratio: float = 0.3
    density_kg_m3: float = 7850.0
    specific_heat_j_kgk: float = 460.0
    thermal_conductivity_w_mk: float = 46.0
    thermal_expansion_per_k: float = 11.5e-6
    oil_viscosity_pa_s: float = 0.058
    pressure_viscosity_per_gpa: float = 22.0
    roughness_um: float = 0.5
    pinion_speed_rpm: float = 1000.0
    pinion_torque_nm: float = 2543.96  # the paper preset's calibrated load (docs/MESH.md)
    bulk_temperature_rise_k: float = 20.0
    static_backlash_um: float = 200.0
    damping_ratio: float = 0.07
    length_scale_um: float = 0.0
    stiffness_reference: str = "elastic"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            is_int = isinstance(value, int) and not isinstance(value, bool)
            if f.type == "int" and not is_int:
                raise GearError(f"{f.name} must be an integer, got {value!r}")
            if f.type == "float" and not (
                    (is_int or isinstance(value, float)) and math.isfinite(value)):
                raise GearError(f"{f.name} must be a finite number, got {value!r}")
            if f.type == "str" and not isinstance(value, str):
                raise GearError(f"{f.name} must be a string, got {value!r}")
        positive = ("module_mm", "pinion_face_width_mm", "gear_face_width_mm",
                    "youngs_modulus_gpa", "density_kg_m3", "specific_heat_j_kgk",
                    "thermal_conductivity_w_mk", "oil_viscosity_pa_s", "pinion_speed_rpm",
                    "pinion_torque_nm", "pinion_inertia_kg_mm2", "gear_inertia_kg_mm2",
                    "addendum_coefficient", "dedendum_coefficient", "pinion_bore_radius_mm",
                    "gear_bore_radius_mm")
        for name in positive:
            if getattr(self, name) <= 0:
                raise GearError(f"{name} must be > 0, got {getattr(self, name)!r}")
        non_negative = ("centre_distance_mm", "thermal_expansion_per_k",
                        "pressure_viscosity_per_gpa", "roughness_um", "static_backlash_um",
                        "damping_ratio", "length_scale_um", "bulk_temperature_rise_k")
        for name in non_negative:
            if getattr(self, name) < 0:
                raise GearError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("pinion_teeth", "gear_teeth"):
            if getattr(self, name) < 8:
                raise GearError(f"{name} must be >= 8, got {getattr(self, name)!r}")
        if not 10.0 <= self.pressure_angle_deg <= 35.0:
            raise GearError(
                f"pressure_angle_deg must lie in [10, 35], got {self.pressure_angle_deg!r}")
        if not 0.0 <= self.poisson_ratio < 0.5:
            raise GearError(f"poisson_ratio must lie in [0, 0.5), got {self.poisson_ratio!r}")
        if self.stiffness_reference not in ("elastic", "comprehensive"):
            raise GearError("stiffness_reference must be 'elastic' or 'comprehensive', got "
                            f"{self.stiffness_reference!r}")
        standard = self.module_mm * (self.pinion_teeth + self.gear_teeth) / 2
        if self.centre_distance_mm and not standard <= self.centre_distance_mm < 1.1 * standard:
            raise GearError(f"centre_distance_mm must lie in [{standard:g}, {1.1 * standard:g})"
                            f" (standard to +10%), got {self.centre_distance_mm!r}")
        for side, z, bore in (("pinion", self.pinion_teeth, self.pinion_bore_radius_mm),
                              ("gear", self.gear_teeth, self.gear_bore_radius_mm)):
            root = self.module_mm * (z / 2 - self.dedendum_coefficient)
            if root <= 0:
                raise GearError(f"dedendum_coefficient {self.dedendum_coefficient!r} leaves "
                                f"the {side} no root circle (z = {z})")
            # the fillet-foundation formula (Sainsot et al. 2004) is fitted for
            # 1.4 <= root radius / bore radius <= 7
            lo, hi = root / 7.0, root / 1.4
            if not lo <= bore <= hi:
                raise GearError(f"{side}_bore_radius_mm must lie in [{lo:.3g}, {hi:.3g}] mm "
                                f"(root radius / bore radius in [1.4, 7], the range of the "
                                f"fillet-foundation fit), got {bore!r}")

    def replace(self, **changes) -> GearPair:
        return GearPair(**{**asdict(self), **changes})

    def to_dict(self) -> dict:
        return asdict(self)


#: Fields of MODEL.md Table 1; the rest of :func:`paper_pair` is assumed (docs/MESH.md).
TABLE_1_FIELDS = ("pinion_teeth", "gear_teeth", "module_mm", "pinion_face_width_mm",
                  "gear_face_width_mm", "pressure_angle_deg", "pinion_inertia_kg_mm2",
                  "gear_inertia_kg_mm2", "static_backlash_um", "oil_viscosity_pa_s",
                  "damping_ratio")


#: Fields a gear file may leave out (their defaults mean "standard" / "the paper's rule").
OPTIONAL_FIELDS = ("centre_distance_mm", "length_scale_um", "stiffness_reference")


def paper_pair() -> GearPair:
    """The paper's gear pair: MODEL.md Table 1 (z 21/26, m 5 mm, b 50/48 mm, α 20°,
    I 0.21/0.26 kg·mm² as printed, d0 200 µm), η_M = 0.058 Pa·s and ζ = 0.07 (§2, §4), and
    assumed values for what the paper leaves out (steel, standard teeth, bores, speed,
    lubricant pressure-viscosity, roughness, bulk temperature). The torque is not one of
    them: :func:`taichi_gear.mesh.cycle.paper_tables` calibrates it so that Dd/Ds = 0.79/0.89.
    """
    return GearPair()


def load_gear_file(path: str | Path) -> GearPair:
    """A :class:`GearPair` from a TOML gear file (keys: the field names)."""
    path = Path(path)
    data = read_toml(path, "gear file", GearError)
    if "gear_pair" in data:  # a [gear_pair] table, or the fields at the top level
        extra = sorted(set(data) - {"gear_pair"})
        if extra:
            raise GearError(f"{path}: unknown field {extra[0]!r} beside the [gear_pair] table")
        data = data["gear_pair"]
        if not isinstance(data, dict):
            raise GearError(f"{path}: gear_pair must be a table of fields, got {data!r}")
    known = {f.name: f for f in fields(GearPair)}
    for key in data:
        if key not in known:
            raise GearError(f"{path}: unknown field {key!r}")
    missing = [name for name in known if name not in data and name not in OPTIONAL_FIELDS]
    if missing:
        raise GearError(f"{path}: missing field {missing[0]!r}"
                        + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
    for key, value in data.items():
        if known[key].type == "float" and isinstance(value, int) and not isinstance(value, bool):
            data[key] = float(value)
    try:
        return GearPair(**data)
    except GearError as err:
        raise GearError(f"{path}: {err}") from None
