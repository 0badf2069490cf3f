"""Mesh parameters from gear geometry (taichi_gear.mesh) against closed forms, published
values and independent computations written here."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from taichi_gear.conventions import ZONE_SINGLE
from taichi_gear.mesh import GearError, GearPair, load_gear_file, mesh_cycle, paper_pair
from taichi_gear.mesh import lubrication as lub
from taichi_gear.mesh.cycle import cycle_mean, paper_cycle
from taichi_gear.mesh.geometry import involute_geometry
from taichi_gear.mesh.stiffness import Tooth, hertz_stiffness, tooth_compliance

E, NU = 206e9, 0.3
PRESSURE_ANGLE = math.radians(20.0)


# ---------------------------------------------------------------- geometry


def test_contact_ratio_of_the_paper_pair_is_1_59499():
    g = involute_geometry(paper_pair())
    # MODEL.md Table 1 prints 1.594988; the standard involute formulas give 1.595011: the
    # two agree to 5 significant digits (docs/MESH.md)
    assert abs(g.contact_ratio - 1.594988) < 5e-5
    assert round(g.contact_ratio, 4) == round(1.594988, 4)


@pytest.mark.parametrize("z1, z2, centre", [(21, 26, 0.0), (19, 48, 0.0), (25, 75, 252.0)])
def test_contact_ratio_equals_the_transverse_angle_formula(z1, z2, centre):
    """ε = [z1 (tan α_a1 − tan α_w) + z2 (tan α_a2 − tan α_w)] / 2π (ISO 21771, from the
    tip pressure angles), an independent form of the path-of-contact computation."""
    m, alpha = 5.0, math.radians(20.0)
    g = involute_geometry(paper_pair().replace(
        pinion_teeth=z1, gear_teeth=z2, centre_distance_mm=centre,
        pinion_bore_radius_mm=0.5 * m * (z1 / 2 - 1.25),
        gear_bore_radius_mm=0.5 * m * (z2 / 2 - 1.25)))
    a0 = m * (z1 + z2) / 2
    a = centre or a0
    alpha_w = math.acos(a0 * math.cos(alpha) / a)
    tips = [math.acos(z * math.cos(alpha) / (z + 2.0)) for z in (z1, z2)]
    expected = (z1 * (math.tan(tips[0]) - math.tan(alpha_w))
                + z2 * (math.tan(tips[1]) - math.tan(alpha_w))) / (2 * math.pi)
    assert g.contact_ratio == pytest.approx(expected, rel=1e-12)


# ---------------------------------------------------------------- elastic stiffness


def test_hertz_stiffness_is_yang_and_lins_formula_for_one_material():
    """Yang & Lin (1987): k_h = π E L / (4 (1 − ν²)); for two materials the same formula
    with the contact modulus E* of Johnson (1985): k_h = π L E* / 2."""
    L = 0.048
    assert hertz_stiffness(L, E, NU, E, NU) == pytest.approx(math.pi * E * L / (4 * (1 - NU**2)))
    e2, nu2 = 110e9, 0.34
    e_star = 1 / ((1 - NU**2) / E + (1 - nu2**2) / e2)
    assert hertz_stiffness(L, E, NU, e2, nu2) == pytest.approx(math.pi * L * e_star / 2)


def beam_compliance(profile, y_root, y_contact, alpha1, face_width):
    """Independent oracle: the tooth as a Timoshenko-type cantilever along its centre line
    y, with half-thickness profile(y), loaded at height y_contact by a unit force at angle
    α1 to the normal of the centre line (Yang & Lin 1987, in Cartesian form, by quad)."""
    h_c = profile(y_contact)
    fb, fa = math.cos(alpha1), math.sin(alpha1)
    g = E / (2 * (1 + NU))

    def bending(y):
        moment = fb * (y_contact - y) - fa * h_c
        return moment**2 / (E * 2 * profile(y) ** 3 * face_width / 3)

    def shear(y):
        return 1.2 * fb**2 / (g * 2 * profile(y) * face_width)

    def axial(y):
        return fa**2 / (E * 2 * profile(y) * face_width)

    opts = {"epsabs": 0, "epsrel": 1e-11, "limit": 200}
    return [quad(f, y_root, y_contact, **opts)[0] for f in (bending, shear, axial)]


def involute_tooth(z, m=0.005, alpha=PRESSURE_ANGLE, dedendum=1.25):
    """Half-thickness h(y) of a standard tooth along its centre line, from the involute in
    Cartesian coordinates (roll angle ρ found by root search), straight below the base
    circle down to the root circle."""
    rb = m * z * math.cos(alpha) / 2
    rf = m * z / 2 - dedendum * m
    a2 = math.pi / (2 * z) + math.tan(alpha) - alpha

    def point(rho):  # involute point with roll angle ρ, centre line along y
        return (rb * (math.sin(a2 - rho) + rho * math.cos(a2 - rho)),
                rb * (math.cos(a2 - rho) - rho * math.sin(a2 - rho)))

    y_base = point(0.0)[1]
    h_base = point(0.0)[0]

    def profile(y):
        if y <= y_base:
            return h_base
        rho = brentq(lambda r: point(r)[1] - y, 0.0, 2.0, xtol=1e-15)
        return point(rho)[0]

    y_root = math.sqrt(rf**2 - h_base**2) if rf < rb else point(math.sqrt((rf / rb) ** 2 - 1))[1]
    return rb, rf, a2, point, profile, y_root


@pytest.mark.parametrize("z", [21, 26, 60])  # 60: root circle outside the base circle
@pytest.mark.parametrize("roll_fraction", [0.15, 0.5, 0.85])
def test_bending_shear_axial_match_a_cartesian_beam_integration(z, roll_fraction):
    rb, rf, a2, point, profile, y_root = involute_tooth(z)
    # contact between 0.3 and the tip's roll angle
    rho_tip = math.sqrt(((z / 2 + 1) * 0.005 / rb) ** 2 - 1)
    rho = 0.3 * rho_tip + roll_fraction * 0.7 * rho_tip
    tooth = Tooth(rb, rf, 0.4 * rf, a2, 0.048, E, NU)
    got = tooth_compliance(tooth, np.array([rb * rho]))
    expected = beam_compliance(profile, y_root, point(rho)[1], rho - a2, 0.048)
    for part, value in zip(("bending", "shear", "axial"), expected):
        assert getattr(got, part)[0] == pytest.approx(value, rel=1e-7), part


def test_beam_oracle_reproduces_the_rectangular_cantilever():
    """Sanity of the oracle itself: a rectangular cantilever of length l, thickness t under
    a tip load normal to it bends by 4 l³ / (E L t³) per unit force (Euler–Bernoulli)."""
    length, t, width = 0.01, 0.004, 0.05
    bending, shear, axial = beam_compliance(lambda y: t / 2, 0.0, length, 0.0, width)
    assert bending == pytest.approx(4 * length**3 / (E * width * t**3), rel=1e-10)
    assert shear == pytest.approx(1.2 * length * 2 * (1 + NU) / (E * width * t), rel=1e-10)
    assert axial == 0.0


@pytest.mark.parametrize("z1, z2", [(21, 26), (19, 48), (30, 30), (25, 75)])
def test_single_pair_stiffness_agrees_with_iso_6336(z1, z2):
    """ISO 6336-1 (method B): single stiffness c' = c'_th C_M C_R C_B, c'_th = 1/q',
    q' = 0.04723 + 0.15551/z1 + 0.25791/z2 (no profile shift), C_M = 0.8, C_R = 1 (solid
    blank), C_B = 0.975 for the standard rack (h_fP = 1.25 m, 20°); N/(mm·µm). The
    potential-energy maximum of one pair, per face width, is within 10 % of it."""
    m = 5.0
    pair = paper_pair().replace(pinion_teeth=z1, gear_teeth=z2,
                                pinion_bore_radius_mm=0.5 * m * (z1 / 2 - 1.25),
                                gear_bore_radius_mm=0.5 * m * (z2 / 2 - 1.25))
    cycle = mesh_cycle(pair)
    width_mm = cycle.geometry.face_width * 1e3
    k_pair = cycle.values["k_elastic_1_drive"][ZONE_SINGLE]
    top = int(np.nanargmax(k_pair))
    single = k_pair[top] / width_mm / 1e6
    iso = 0.8 * 0.975 / (0.04723 + 0.15551 / z1 + 0.25791 / z2)
    assert single == pytest.approx(iso, rel=0.10)
    # the fillet-foundation term (Sainsot, Velex & Duverger 2004) is what this agreement
    # rests on: without it the pair would be more than twice as stiff as ISO says
    fillet = cycle.values["k_fillet_1_drive"][ZONE_SINGLE][top]
    without = 1.0 / (1.0 / k_pair[top] - 1.0 / fillet) / width_mm / 1e6
    assert without > 2.0 * iso


def test_identical_gears_have_the_same_stiffness_on_both_sides():
    """The back side runs the mirrored path (MODEL.md §4): for two identical gears the
    back-side pinion tooth meets what the drive-side gear tooth met, so the pair stiffness
    along the mesh cycle is the same on both sides."""
    pair = paper_pair().replace(gear_teeth=21, gear_face_width_mm=50.0, gear_bore_radius_mm=20.0)
    v = mesh_cycle(pair).values
    np.testing.assert_allclose(v["k_elastic_back"], v["k_elastic_drive"], rtol=1e-12)
    assert not np.allclose(v["roll_1_back"], v["roll_1_drive"])  # at other positions


# ---------------------------------------------------------------- thermal, film, friction


@pytest.mark.parametrize("rho", [0.2, 0.5, 0.9])
def test_uniform_expansion_moves_an_involute_along_its_normal_by_alpha_dT_times_S(rho):
    """The bulk thermal deformation α ΔT (S_p + S_g): scaling an involute of base radius
    r_b by (1 + e) about the gear centre moves the profile along its normal (the line of
    action) by e·S at the point of roll distance S = r_b ρ; checked here on the geometry."""
    rb, e = 0.05, 1e-7  # (the second-order term, e²r/(2ρ), stays below 1e-5 relative)

    def curve(r, t):  # involute of base radius r, roll angle t
        return np.array([r * (math.cos(t) + t * math.sin(t)), r * (math.sin(t) - t * math.cos(t))])

    p = curve(rb, rho)
    normal = np.array([math.sin(rho), -math.cos(rho)])  # along the line of action
    # where the scaled profile crosses the normal line through p
    tangent = np.array([math.cos(rho), math.sin(rho)])
    t_star = brentq(lambda t: (curve(rb * (1 + e), t) - p) @ tangent, rho - 0.1, rho + 0.1,
                    xtol=1e-15)
    shift = (curve(rb * (1 + e), t_star) - p) @ normal
    assert abs(shift) == pytest.approx(e * rb * rho, rel=1e-4)
    # the package's thermal deformation, with no flash temperature, is this shift summed
    # over both gears (roll distances S_p, S_g): α ΔT (S_p + S_g)
    alpha, rise = 11.5e-6, e / 11.5e-6
    s_p, s_g = rb * rho, 1.7 * rb * rho
    delta = lub.thermal_deformation(rise, 0.0, s_p + s_g, 1e-4, 5.0, 4.0, alpha, 1.3e-5)
    assert delta == pytest.approx(e * s_p + e * s_g, rel=1e-12)


def test_the_flash_temperature_deforms_a_layer_of_the_diffusion_depth():
    """δ_flash = α θ (√(κ 2b/v_p) + √(κ 2b/v_g)): the heated layer deepens as the contact
    time 2b/v of the surfaces grows (a quarter of the speed, twice the depth)."""
    args = {"bulk_rise": 0.0, "roll_sum": 0.0, "half_width": 2e-4, "expansion": 1e-5,
            "diffusivity": 1.2e-5}
    fast = lub.thermal_deformation(flash=30.0, v_p=8.0, v_g=8.0, **args)
    slow = lub.thermal_deformation(flash=30.0, v_p=2.0, v_g=2.0, **args)
    assert fast == pytest.approx(1e-5 * 30.0 * 2 * math.sqrt(1.2e-5 * 4e-4 / 8.0), rel=1e-12)
    assert slow / fast == pytest.approx(2.0, rel=1e-12)  # depth ∝ 1/√v


def test_oil_film_stiffness_is_the_load_derivative_of_the_film_formula():
    """k_oil = |dF/dh| (MODEL.md eq. 37), against a central difference of the film
    thickness in the load."""
    e_red = lub.reduced_modulus(E, NU)
    radius, speed, eta, alpha_p = 0.02, 5.0, 0.058, 22e-9
    load = 4e5  # N per metre of face width
    h = lub.film_thickness(load, radius, speed, eta, alpha_p, e_red)
    dl = 1e-4 * load
    dh = (lub.film_thickness(load + dl, radius, speed, eta, alpha_p, e_red)
          - lub.film_thickness(load - dl, radius, speed, eta, alpha_p, e_red)) / (2 * dl)
    assert lub.film_stiffness(load, h) == pytest.approx(1.0 / abs(dh), rel=1e-6)


def test_film_thickness_agrees_with_the_pan_hamrock_formula():
    """Dowson & Higginson (1966) against Pan & Hamrock (1989), H_min = 1.714 W^−0.128
    U^0.694 G^0.568 (Hamrock, Fundamentals of Fluid Film Lubrication): two published fits
    of the same line-contact EHL solution agree within 10 % over the paper pair's contacts."""
    v = paper_cycle().values
    e_red = lub.reduced_modulus(E, NU)
    roll, film = v["roll_1_drive"].ravel(), v["film_1_drive"].ravel()
    g = paper_cycle().geometry
    pair = paper_cycle().pair
    omega_p = 2 * math.pi * pair.pinion_speed_rpm / 60
    roll_g = g.line_of_action - roll
    speed = 0.5 * (omega_p * roll + omega_p * 21 / 26 * roll_g)
    radius = roll * roll_g / g.line_of_action
    w = v["share_1_drive"].ravel() * paper_cycle().normal_load / g.face_width
    u = pair.oil_viscosity_pa_s * speed / (e_red * radius)
    gg = pair.pressure_viscosity_per_gpa * 1e-9 * e_red
    ww = w / (e_red * radius)
    pan_hamrock = 1.714 * ww**-0.128 * u**0.694 * gg**0.568 * radius
    np.testing.assert_allclose(film, pan_hamrock, rtol=0.10)  # measured: 7 %


def test_friction_changes_sign_at_the_pitch_point_and_stays_in_the_ehl_range():
    """μ follows the sliding speed, which vanishes at the pitch point S_p = r_bp tan α'
    (He, Cho & Singh 2008); the regression's magnitudes for gear contacts lie in
    0.01 … 0.08 (Xu et al. 2007, Fig. 8–10)."""
    cycle = paper_cycle()
    g = cycle.geometry
    mu = cycle.values["mu_1_drive"][ZONE_SINGLE]
    phase = cycle.phase[ZONE_SINGLE]
    pitch = (g.base_radius[0] * math.tan(g.working_pressure_angle) - g.roll_start) / g.base_pitch
    flips = phase[1:][np.sign(mu[1:]) != np.sign(mu[:-1])]
    assert flips.size == 1 and abs(flips[0] - pitch) < 1.5 * (phase[1] - phase[0])
    away = np.abs(phase - pitch) > 0.1
    assert np.all((np.abs(mu[away]) > 0.01) & (np.abs(mu[away]) < 0.08))


def test_blok_flash_temperature_scales_with_sliding_load_and_width():
    """θ = 1.11 μ w |v1 − v2| / [B (√v1 + √v2) √(2b)] (Blok 1937): zero without sliding,
    linear in μ and w, and ∝ 1/√b at a fixed load per width."""
    args = {"v_p": 5.0, "v_g": 3.0, "thermal_coefficient": 13.6e3}
    t1 = lub.flash_temperature(0.05, 5e5, 2e-4, **args)
    assert lub.flash_temperature(0.1, 5e5, 2e-4, **args) == pytest.approx(2 * t1)
    assert lub.flash_temperature(0.05, 1e6, 2e-4, **args) == pytest.approx(2 * t1)
    assert lub.flash_temperature(0.05, 5e5, 8e-4, **args) == pytest.approx(t1 / 2)
    assert lub.flash_temperature(0.05, 5e5, 2e-4, 4.0, 4.0, 13.6e3) == 0.0


def friction_factor_by_torque_balance(cycle, side, roll_p, mu):
    """Independent oracle of h: the two gears as rigid discs in the plane (pinion turning
    anticlockwise, gear clockwise), a unit normal force along the line of action of
    ``side`` (retarding the pinion on the drive side, pushing it on the back side) plus
    the friction |μ| against the pinion's sliding; h = |d²x/dt²| / (r_bp²/I_p + r_bg²/I_g)
    with x = r_bp θ_p + r_bg θ_g."""
    g, pair = cycle.geometry, cycle.pair
    rbp, rbg = g.base_radius
    ip, ig = pair.pinion_inertia_kg_mm2, pair.gear_inertia_kg_mm2
    alpha = g.working_pressure_angle
    wp, wg = 1.0, -g.teeth[0] / g.teeth[1]
    centre_g = np.array([g.centre_distance, 0.0])
    pitch = np.array([g.pitch_radius[0], 0.0])
    u = np.array([math.sin(alpha), -math.cos(alpha) if side == "drive" else math.cos(alpha)])

    def cross(r, f):
        return r[0] * f[1] - r[1] * f[0]

    n1 = pitch - (pitch @ u) * u  # tangent points of the base circles
    n2 = pitch - ((pitch - centre_g) @ u) * u
    e = (n2 - n1) / np.linalg.norm(n2 - n1)
    point = n1 + roll_p * e
    v_p = wp * np.array([-point[1], point[0]])
    d = point - centre_g
    v_g = wg * np.array([-d[1], d[0]])
    sliding = (v_p - v_g) / np.linalg.norm(v_p - v_g)
    normal = u if cross(point, u) < 0 else -u  # retards the pinion
    if side == "back":
        normal = -normal
    force = normal - abs(mu) * sliding  # on the pinion
    acc = rbp * cross(point, force) / ip + rbg * cross(d, -force) / ig
    return abs(acc) / (rbp**2 / ip + rbg**2 / ig)


@pytest.mark.parametrize("side", ["drive", "back"])
def test_friction_factor_matches_a_torque_balance_of_the_two_gears(side):
    cycle = paper_cycle()
    v = cycle.values
    roll = v[f"roll_1_{side}"][ZONE_SINGLE]
    mu = v[f"mu_1_{side}"][ZONE_SINGLE]
    expected = [friction_factor_by_torque_balance(cycle, side, r, m) for r, m in zip(roll, mu)]
    np.testing.assert_allclose(v[f"h_{side}"][ZONE_SINGLE], expected, rtol=1e-10)


def test_too_few_teeth_is_refused_not_turned_into_nan():
    pair = paper_pair().replace(pinion_teeth=13, pinion_bore_radius_mm=10.0)
    with pytest.raises(GearError, match="interference"):
        mesh_cycle(pair)


# ---------------------------------------------------------------- normalisation, preset# ---------------------------------------------------------------- normalisation, preset


def test_paper_preset_contact_ratio_is_the_papers():
    """MODEL.md Table 1 gives ε_m = 1.594988; the geometry computes it independently. (Ds
    and Dd are not checked here: the preset is calibrated to them, docs/MESH.md.)"""
    assert paper_cycle().tables.eps_m == pytest.approx(1.594988, abs=5e-5)


def test_stiffness_references_mean_one_or_below():
    comprehensive = paper_cycle("comprehensive").tables
    elastic = paper_cycle("elastic").tables
    # the same physical stiffness on two scales: their ratio is one number over the cycle
    ratio = elastic.k_drive / comprehensive.k_drive
    np.testing.assert_allclose(ratio, ratio.flat[0], rtol=1e-9)
    assert 0.5 < elastic.mean("k_drive") < 1.0  # thermal and oil-film compliance
    np.testing.assert_allclose(elastic.xi_drive, 2 * 0.07 * np.sqrt(elastic.k_drive))


def test_tables_are_positive_and_the_friction_factor_near_one():
    t = paper_cycle().tables
    for name in ("k_drive", "k_back", "D", "xi_drive", "xi_back"):
        assert np.all(getattr(t, name) > 0), name
    assert np.all(np.abs(t.h_drive - 1) < 0.05) and np.all(np.abs(t.h_back - 1) < 0.05)
    c = paper_cycle()
    assert cycle_mean(c.phase, np.ones_like(c.phase)) == pytest.approx(1.0)


# ---------------------------------------------------------------- gear files


def test_example_gear_file_is_the_paper_preset():
    from pathlib import Path

    pair = load_gear_file(Path(__file__).parents[2] / "examples" / "paper_gear.toml")
    assert pair == paper_cycle().pair


@pytest.mark.parametrize("text, message", [
    ("pinion_teeth = 21\nfoo = 3\n", "unknown field 'foo'"),
    ("pinion_teeth = 21\n", "missing field 'gear_teeth'"),
])
def test_gear_file_errors_name_the_field(tmp_path, text, message):
    path = tmp_path / "g.toml"
    path.write_text(text)
    with pytest.raises(GearError, match=message):
        load_gear_file(path)


def test_gear_file_wrong_type_and_impossible_value(tmp_path):
    from pathlib import Path

    text = (Path(__file__).parents[2] / "examples" / "paper_gear.toml").read_text()
    for old, new, field in (("module_mm = 5.0", 'module_mm = "five"', "module_mm"),
                            ("pinion_teeth = 21", "pinion_teeth = 4", "pinion_teeth"),
                            ("poisson_ratio = 0.3", "poisson_ratio = 0.7", "poisson_ratio")):
        path = tmp_path / "g.toml"
        path.write_text(text.replace(old, new))
        with pytest.raises(GearError, match=field):
            load_gear_file(path)


def test_gear_pair_refuses_a_bore_outside_the_fillet_fit():
    with pytest.raises(GearError, match="pinion_bore_radius_mm must lie in"):
        GearPair(pinion_bore_radius_mm=45.0)
    with pytest.raises(GearError, match="gear_bore_radius_mm must lie in"):
        GearPair(gear_bore_radius_mm=2.0)


def test_gear_file_shape_errors(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text("gear_pair = 3\n")
    with pytest.raises(GearError, match="gear_pair must be a table"):
        load_gear_file(path)
    path.write_text("module_mm = 5.0\n[gear_pair]\npinion_teeth = 21\n")
    with pytest.raises(GearError, match="unknown field 'module_mm' beside"):
        load_gear_file(path)
