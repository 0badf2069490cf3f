"""The mesh parameters along one mesh cycle, and the dimensionless tables of the kernel.

For each mesh phase of each zone (sampled with the zone's endpoints, as
:class:`taichi_gear.mesh.tables.MeshTables` wants) and each side (drive, back):

1. where the tooth pairs touch (:mod:`.geometry`): one pair in the single-tooth zone, two
   in the double-tooth zone;
2. each pair's elastic stiffness k_e,i (:mod:`.stiffness`, MODEL.md eq. 34);
3. load sharing L_i = k_e,i / Σ k_e (both pairs deflect alike, which is the minimum of the
   elastic potential; Pedrero et al. 2010 approximate the same principle in closed form);
4. per pair, under its load L_i F_N (F_N = T_p / r_bp): Hertz, film thickness h_oil and
   k_oil, friction μ_i (sign of the sliding speed), flash temperature, thermal deformation
   δ_t,i and k_t,i = L_i F_N / δ_t,i (:mod:`.lubrication`, eq. 33–41);
5. comprehensive stiffness per pair 1/k_c,i = 1/k_e,i + 1/k_t,i + 1/k_oil,i (eq. 37),
   pairs in parallel: k_m = Σ k_c,i; the elastic mesh stiffness k_e = Σ k_e,i;
6. friction factor h = 1 ± Σ μ_i g_i L_i (MODEL.md §2; L = 1 in the single zone) with the
   equivalent arm g_i = (r_bp I_g S_p,i + r_bg I_p S_g,i) / (r_bp² I_g + r_bg² I_p) and
   μ_i signed by the sliding speed v_p − v_g: + on the drive side, − on the back side.
   The friction torque follows the sliding, the normal force changes direction with the
   side, so relative to the normal force friction acts the other way on the back side
   (checked by a vector torque balance in tests/mesh/test_mesh.py);
7. backlash (eq. 31–32, drive side): d = [δ_e − δ_t − h_oil] cos 2α with δ_e = F_N / k_e
   and the load-weighted δ_t, h_oil of the pairs; the half-backlash is (d0 + d)/2.

Normalisation: k / k_av with k_av the mean elastic (default) or comprehensive mesh
stiffness, ξ = 2ζ sqrt(k); D / b_c with the length scale b_c from the gear file or, by the
paper's convention, such that the single-zone mean of D is Ds = 0.89.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from taichi_gear.conventions import ZONE_DOUBLE, ZONE_SINGLE

from . import lubrication as lub
from .gear import GearError, GearPair, paper_pair
from .geometry import Geometry, involute_geometry
from .stiffness import Tooth, hertz_stiffness, tooth_compliance
from .tables import MeshTables

#: Samples per zone of the tables (endpoints included).
SAMPLES_PER_ZONE = 121
#: The paper's dimensionless half-backlash in the single- and double-tooth zones.
PAPER_DS, PAPER_DD = 0.89, 0.79
SIDES = ("drive", "back")
#: Largest friction coefficient accepted from the EHL regression (it was fitted for
#: 0.01 … 0.1; far beyond, its inputs are outside their range).
MAX_FRICTION = 0.25


@dataclass(frozen=True)
class MeshCycle:
    """Mesh parameters of ``pair`` over one mesh period, per zone.

    ``values[name]`` has shape (2, N): row ZONE_DOUBLE over 0 ≤ φ ≤ ε_m − 1, row
    ZONE_SINGLE over ε_m − 1 ≤ φ ≤ 1 (``phase``). Names end in ``_drive`` / ``_back``;
    pair quantities carry ``_1`` (the pair that entered at φ = 0) or ``_2`` (the pair
    ahead, in contact in the double zone only; NaN elsewhere). Stiffness in N/m, lengths
    in m, temperatures in K.

    Attributes:
        normal_load: static normal load F_N = T_p / r_bp (N).
        hertz: k_h of a pair (N/m).
        stiffness_scale: k_av (N/m); length_scale: b_c (m).
        tables: the dimensionless :class:`MeshTables` for the kernel.
    """

    pair: GearPair
    geometry: Geometry
    phase: np.ndarray
    values: dict
    normal_load: float
    hertz: float
    stiffness_scale: float
    length_scale: float
    tables: MeshTables

    @property
    def Ds(self) -> float:
        return zone_mean(self.tables.D[ZONE_SINGLE])

    @property
    def Dd(self) -> float:
        return zone_mean(self.tables.D[ZONE_DOUBLE])

    def plot(self, path=None):
        from taichi_gear.mesh_plots import plot_mesh_cycle

        return plot_mesh_cycle(self, path)

    def summary(self) -> str:
        """The derived geometry, stiffness statistics, Ds and Dd, as printed by the CLI."""
        g = self.geometry
        mm = 1e3
        lines = [
            (f"gear pair: z = {g.teeth[0]}/{g.teeth[1]}, m = {self.pair.module_mm:g} mm, "
             f"α = {self.pair.pressure_angle_deg:g}°, contact width {g.face_width * mm:g} mm"),
            (f"  pitch radii {g.pitch_radius[0] * mm:.3f} / {g.pitch_radius[1] * mm:.3f} mm, "
             f"base radii {g.base_radius[0] * mm:.3f} / {g.base_radius[1] * mm:.3f} mm"),
            (f"  tip radii {g.tip_radius[0] * mm:.3f} / {g.tip_radius[1] * mm:.3f} mm, "
             f"root radii {g.root_radius[0] * mm:.3f} / {g.root_radius[1] * mm:.3f} mm"),
            (f"  centre distance {g.centre_distance * mm:.3f} mm, path of contact "
             f"{g.path_of_contact * mm:.4f} mm, base pitch {g.base_pitch * mm:.4f} mm, "
             f"contact ratio {g.contact_ratio:.6f}"),
            (f"load: T_p = {self.pair.pinion_torque_nm:.4g} N·m, F_N = {self.normal_load:.5g} N, "
             f"at {self.pair.pinion_speed_rpm:g} rpm"),
            "stiffness (drive side, N/m)          mean        min        max",
        ]
        for label, name in (("elastic k_e", "k_elastic_drive"),
                            ("temperature k_t", "k_thermal_drive"),
                            ("oil film k_oil", "k_oil_drive"),
                            ("comprehensive k_m", "k_mesh_drive")):
            v = self.values[name]
            lines.append(f"  {label:30} {cycle_mean(self.phase, v):10.4g} {np.nanmin(v):10.4g} "
                         f"{np.nanmax(v):10.4g}")
        lines.append(f"  Hertzian k_h (per pair, constant) {self.hertz:10.4g}")
        lines += [
            (f"reference k_av = {self.stiffness_scale:.5g} N/m ({self.pair.stiffness_reference}), "
             f"dimensionless k: mean {self.tables.mean('k_drive'):.4f}, "
             f"min {self.tables.k_drive.min():.4f}, max {self.tables.k_drive.max():.4f}"),
            (f"backlash: length scale b_c = {self.length_scale * 1e6:.4g} µm, "
             f"Ds = {self.Ds:.4f}, Dd = {self.Dd:.4f} (zone means of D)"),
            (f"friction: |μ| max {np.nanmax(np.abs(self.values['mu_1_drive'])):.4f}, "
             f"h_d in [{self.tables.h_drive.min():.4f}, {self.tables.h_drive.max():.4f}], "
             f"h_k in [{self.tables.h_back.min():.4f}, {self.tables.h_back.max():.4f}]"),
        ]
        return "\n".join(lines)


def zone_mean(row: np.ndarray) -> float:
    """Mean over a zone of a table row sampled uniformly with its endpoints (trapezoid)."""
    return float(np.mean((row[1:] + row[:-1]) / 2))


def cycle_mean(phase: np.ndarray, value: np.ndarray) -> float:
    """Phase average over the mesh period of a per-zone (2, N) array (trapezoid rule)."""
    total = 0.0
    for z in (ZONE_DOUBLE, ZONE_SINGLE):
        total += float(np.trapezoid(value[z], phase[z]))
    return total


def _teeth(pair: GearPair, g: Geometry) -> tuple[Tooth, Tooth]:
    e = pair.youngs_modulus_gpa * 1e9
    bores = (pair.pinion_bore_radius_mm * 1e-3, pair.gear_bore_radius_mm * 1e-3)
    return tuple(Tooth(g.base_radius[i], g.root_radius[i], bores[i], g.half_angle_base[i],
                       g.face_width, e, pair.poisson_ratio) for i in range(2))


#: Elastic components of a pair (pinion and gear tooth in series), MODEL.md eq. 34.
COMPONENTS = ("bending", "shear", "axial", "fillet")


def _pair_stiffness(pinion: Tooth, gear: Tooth, hertz: float, g: Geometry, roll_p):
    """Elastic stiffness of the pair touching at pinion roll distances ``roll_p``, and the
    stiffness of each component (both teeth in series)."""
    cp = tooth_compliance(pinion, roll_p)
    cg = tooth_compliance(gear, g.line_of_action - roll_p)
    parts = {name: 1.0 / (getattr(cp, name) + getattr(cg, name)) for name in COMPONENTS}
    return 1.0 / (1.0 / hertz + cp.total + cg.total), parts


@dataclass(frozen=True)
class _Operating:
    """What every tooth pair of one gear pair shares at its operating point."""

    pair: GearPair
    g: Geometry
    pinion: Tooth
    gear: Tooth
    k_h: float  # Hertzian stiffness
    load_n: float  # normal load, N
    omega_p: float  # pinion and gear speeds, rad/s
    omega_g: float
    e_red: float  # reduced modulus
    thermal_b: float  # thermal contact coefficient
    diffusivity: float


def _operating(pair: GearPair, g: Geometry) -> _Operating:
    pinion, gear = _teeth(pair, g)
    omega_p = 2.0 * math.pi * pair.pinion_speed_rpm / 60.0
    return _Operating(
        pair, g, pinion, gear,
        k_h=hertz_stiffness(g.face_width, pinion.youngs_modulus, pinion.poisson_ratio,
                            gear.youngs_modulus, gear.poisson_ratio),
        load_n=pair.pinion_torque_nm / g.base_radius[0], omega_p=omega_p,
        omega_g=omega_p * g.teeth[0] / g.teeth[1],
        e_red=lub.reduced_modulus(pinion.youngs_modulus, pair.poisson_ratio),
        thermal_b=math.sqrt(pair.thermal_conductivity_w_mk * pair.density_kg_m3
                            * pair.specific_heat_j_kgk),
        diffusivity=pair.thermal_conductivity_w_mk / (pair.density_kg_m3
                                                      * pair.specific_heat_j_kgk))


def _check_contact(g: Geometry) -> None:
    if not 1.0 < g.contact_ratio < 2.0:
        raise GearError(f"contact ratio {g.contact_ratio:.4f} of this pair is outside (1, 2) "
                        "(pinion_teeth, gear_teeth, addendum_coefficient); the five-state model "
                        "needs one or two pairs in contact")
    if g.roll_start <= 0 or g.roll_end >= g.line_of_action:
        side = "pinion" if g.roll_start <= 0 else "gear"
        raise GearError(f"{side}_teeth: the path of contact runs past the {side}'s base-circle "
                        f"tangent point (involute interference, z = {g.teeth[0]}/{g.teeth[1]}); "
                        "more teeth or a smaller addendum_coefficient are needed")


def _tooth_pair(op: _Operating, roll_p, k_e, share) -> dict:
    """Contact, lubrication and thermal values of one tooth pair at its roll positions
    (NaN where it is not in contact), given its elastic stiffness and load share."""
    pair, g = op.pair, op.g
    active = np.isfinite(k_e)
    roll_p = np.where(active, roll_p, np.nan)
    roll_g = g.line_of_action - roll_p
    v_p, v_g = op.omega_p * roll_p, op.omega_g * roll_g
    radius = roll_p * roll_g / (roll_p + roll_g)
    w = share * op.load_n / g.face_width  # per unit face width
    b = lub.hertz_half_width(w, radius, op.e_red)
    p_h = lub.hertz_pressure(w, radius, op.e_red)
    mean_speed = 0.5 * (v_p + v_g)
    slide_roll = (v_p - v_g) / mean_speed
    mu = np.sign(v_p - v_g) * lub.friction_coefficient(
        p_h / 1e9, slide_roll, mean_speed, pair.oil_viscosity_pa_s * 1e3, radius,
        pair.roughness_um)
    film = lub.film_thickness(w, radius, mean_speed, pair.oil_viscosity_pa_s,
                              pair.pressure_viscosity_per_gpa * 1e-9, op.e_red)
    k_oil = lub.film_stiffness(share * op.load_n, film)
    flash = lub.flash_temperature(mu, w, b, v_p, v_g, op.thermal_b)
    delta_t = lub.thermal_deformation(pair.bulk_temperature_rise_k, flash, g.line_of_action, b,
                                      v_p, v_g, pair.thermal_expansion_per_k, op.diffusivity)
    with np.errstate(divide="ignore"):
        k_t = np.where(delta_t > 0, share * op.load_n / delta_t, np.inf)
    k_t = np.where(active, k_t, np.nan)
    rbp, rbg = g.base_radius
    ip, ig = pair.pinion_inertia_kg_mm2, pair.gear_inertia_kg_mm2
    arm = (rbp * ig * roll_p + rbg * ip * roll_g) / (rbp**2 * ig + rbg**2 * ip)
    return {"roll": roll_p, "k_elastic": k_e, "share": share, "mu": mu, "arm": arm,
            "film": film, "k_oil": k_oil, "flash": flash, "delta_t": delta_t, "k_thermal": k_t,
            "pressure": p_h, "slide_roll": slide_roll,
            "k_comprehensive": 1.0 / (1.0 / k_e + 1.0 / k_t + 1.0 / k_oil)}


def _side_values(op: _Operating, phase: np.ndarray, side: str, samples: int) -> dict:
    """Every value of one side's meshing (drive or back) along the mesh cycle."""
    g, values = op.g, {}
    in_double = np.zeros((2, samples), dtype=bool)
    in_double[ZONE_DOUBLE] = True
    # pair 2 is in contact in the double zone only; elsewhere its position is parked at
    # pair 1's so that nothing is evaluated off the path of contact
    rolls = g.roll_positions(phase, side)
    rolls = (rolls[0], np.where(in_double, rolls[1], rolls[0]))
    k_e = []
    for i, r in enumerate(rolls):
        active = in_double | (i == 0)
        k, parts = _pair_stiffness(op.pinion, op.gear, op.k_h, g, r)
        k_e.append(np.where(active, k, np.nan))
        for name, part in parts.items():
            values[f"k_{name}_{i + 1}_{side}"] = np.where(active, part, np.nan)
    k_e_mesh = np.nansum(k_e, axis=0)
    k_c_mesh, h_factor = np.zeros_like(k_e_mesh), np.ones_like(k_e_mesh)
    delta_t_mesh, film_mesh = np.zeros_like(k_e_mesh), np.zeros_like(k_e_mesh)
    side_sign = 1.0 if side == "drive" else -1.0
    for i, roll_p in enumerate(rolls, start=1):
        active = np.isfinite(k_e[i - 1])
        share = np.where(active, k_e[i - 1] / k_e_mesh, np.nan)
        tooth = _tooth_pair(op, roll_p, k_e[i - 1], share)
        k_c_mesh += np.where(active, tooth.pop("k_comprehensive"), 0.0)
        h_factor += np.where(active, side_sign * tooth["mu"] * tooth["arm"] * share, 0.0)
        delta_t_mesh += np.where(active, share * tooth["delta_t"], 0.0)
        film_mesh += np.where(active, share * tooth["film"], 0.0)
        values.update({f"{name}_{i}_{side}": v for name, v in tooth.items()})
    deflection = op.load_n / k_e_mesh
    values.update({f"k_elastic_{side}": k_e_mesh, f"k_mesh_{side}": k_c_mesh,
                   f"h_{side}": h_factor, f"deflection_{side}": deflection,
                   f"delta_t_{side}": delta_t_mesh, f"film_{side}": film_mesh})
    # temperature and oil-film stiffness of the mesh: the pairs' in parallel
    for part in ("thermal", "oil"):
        values[f"k_{part}_{side}"] = np.nansum(
            [values[f"k_{part}_{i}_{side}"] for i in (1, 2)], axis=0)
    values[f"backlash_{side}"] = op.pair.static_backlash_um * 1e-6 + (
        deflection - delta_t_mesh - film_mesh) * math.cos(2.0 * g.pressure_angle)
    return values


def mesh_cycle(pair: GearPair, samples: int = SAMPLES_PER_ZONE) -> MeshCycle:
    """Every mesh parameter of ``pair`` along one mesh cycle, and the kernel's tables."""
    g = involute_geometry(pair)
    _check_contact(g)
    split = g.contact_ratio - 1.0
    phase = np.stack([np.linspace(0.0, split, samples), np.linspace(split, 1.0, samples)])
    op = _operating(pair, g)
    values: dict[str, np.ndarray] = {}
    for side in SIDES:
        values.update(_side_values(op, phase, side, samples))
    reference = "k_elastic_drive" if pair.stiffness_reference == "elastic" else "k_mesh_drive"
    k_av = cycle_mean(phase, values[reference])
    half_backlash = 0.5 * values["backlash_drive"]
    worst_mu = float(np.nanmax(np.abs(np.concatenate(
        [values[f"mu_{i}_{side}"].ravel() for i in (1, 2) for side in SIDES]))))
    if worst_mu > MAX_FRICTION:
        raise GearError(f"the friction coefficient reaches {worst_mu:.3g}: the EHL regression "
                        "is used outside its range (oil_viscosity_pa_s, roughness_um, "
                        "pinion_speed_rpm, pinion_torque_nm)")
    if np.any(half_backlash <= 0):
        raise GearError("the backlash closes under this load (d0 + d <= 0): raise "
                        "static_backlash_um or lower pinion_torque_nm or "
                        "bulk_temperature_rise_k")
    b_c = (pair.length_scale_um * 1e-6 if pair.length_scale_um
           else zone_mean(half_backlash[ZONE_SINGLE]) / PAPER_DS)
    k_d = values["k_mesh_drive"] / k_av
    k_k = values["k_mesh_back"] / k_av
    zeta = pair.damping_ratio
    tables = MeshTables(
        eps_m=g.contact_ratio, k_drive=k_d, k_back=k_k, D=half_backlash / b_c,
        h_drive=values["h_drive"], h_back=values["h_back"],
        xi_drive=2.0 * zeta * np.sqrt(k_d), xi_back=2.0 * zeta * np.sqrt(k_k),
    )
    for name in ("k_drive", "k_back", "D", "h_drive", "h_back"):
        if not np.all(np.isfinite(getattr(tables, name))):
            raise GearError(f"the {name} table of this gear pair is not finite; check its "
                            "geometry and operating point")
    return MeshCycle(pair, g, phase, values, op.load_n, op.k_h, k_av, b_c, tables)


def dd_over_ds(pair: GearPair) -> float:
    c = mesh_cycle(pair)
    return c.Dd / c.Ds


@functools.lru_cache(maxsize=4)
def paper_cycle(stiffness_reference: str = "elastic") -> MeshCycle:
    """The ``paper`` preset: MODEL.md Table 1 with the torque calibrated so that the
    zone means of the half-backlash are Dd/Ds = 0.79/0.89 (with Ds = 0.89 by the length
    scale). The paper gives no torque; its Ds/Dd fix the load through eq. 32."""
    from scipy.optimize import brentq

    base = paper_pair().replace(stiffness_reference=stiffness_reference)
    target = PAPER_DD / PAPER_DS

    def mismatch(torque):
        return dd_over_ds(base.replace(pinion_torque_nm=torque)) - target

    torque = brentq(mismatch, 1.0, 2e4, xtol=1e-6, rtol=1e-12)
    return mesh_cycle(base.replace(pinion_torque_nm=round(torque, 3)))


def paper_tables(stiffness_reference: str = "elastic") -> MeshTables:
    return paper_cycle(stiffness_reference).tables
