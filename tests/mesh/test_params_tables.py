"""Parameter validation and the zone-aligned step grid."""

import math

import numpy as np
import pytest

from taichi_gear.conventions import ZONE_DOUBLE, ZONE_SINGLE
from taichi_gear.mesh.presets import mesh_tables, piecewise_stiffness
from taichi_gear.mesh.tables import STAGE_QUANTITIES, build_step_grid
from taichi_gear.params import ModelParams, Numerics, ParameterError

EPS_M = 1.594988


@pytest.mark.parametrize("field, value, words", [
    ("omega", 0.0, "omega must be > 0, got 0.0"),
    ("omega", -1.0, "omega must be > 0"),
    ("omega", float("nan"), "omega must be a finite number, got nan"),
    ("F", float("inf"), "F must be a finite number, got inf"),
    ("Ds", 0.5, "Ds must be >= Dd = 0.79, got Ds = 0.5"),
    ("eps_m", 2.0, "eps_m must lie in (1, 2), got 2.0"),
    ("model", "classic", ("model must be one of five-state, traditional, published, got "
                          "'classic'")),
    ("backlash", "varying", "backlash must be one of time-varying, constant, got 'varying'"),
    ("free_damping", "yes", "free-damping must be one of off, on, got 'yes'"),
    ("backlash_value", -0.1, "backlash_value must be >= 0, got -0.1"),
    ("backlash_value", 0.8, "backlash_value = 0.8 needs a constant backlash"),
    ("preset", "gears", "preset must be one of piecewise, paper, got 'gears'"),
])
def test_invalid_model_parameter_is_named_with_its_value(field, value, words):
    kw = {"omega": 1.0, "F": 0.1, "eps": 0.25, field: value}
    with pytest.raises(ParameterError, match=None) as err:
        ModelParams(**kw)
    assert words in str(err.value)


@pytest.mark.parametrize("field, value, words", [
    ("steps_per_period", 4, "steps_per_period must be >= 8, got 4"),
    ("record", 10, "record must be >= 2*n_max = 64 periods, got 10"),
    ("transient", -1, "transient must be >= 0, got -1"),
    ("x0", float("nan"), "x0 must be a finite number, got nan"),
    ("counting", "both", "counting must be one of sections, events, got 'both'"),
    ("transient", 2.5, "transient must be an integer, got 2.5"),
])
def test_invalid_numerics_are_named_with_their_value(field, value, words):
    with pytest.raises(ParameterError) as err:
        Numerics(**{field: value})
    assert words in str(err.value)


def test_piecewise_stiffness_has_mean_one_and_the_ratio_of_model_section_8():
    k1, k2 = piecewise_stiffness(EPS_M, 1.5)
    assert k1 == pytest.approx(0.770716, abs=1e-6)  # MODEL.md §8
    assert k2 == pytest.approx(1.156074, abs=1e-6)
    tables = mesh_tables(ModelParams(omega=1, F=0.1, eps=0.25))
    assert tables.mean("k_drive") == pytest.approx(1.0, rel=1e-12)


def test_traditional_backlash_defaults_to_phase_average():
    p = ModelParams(omega=1, F=0.1, eps=0.25, model="traditional")
    assert (p.backlash, p.free_damping) == ("constant", "on")
    tables = mesh_tables(p)
    np.testing.assert_allclose(tables.D, 0.8305, atol=1e-4)  # MODEL.md §7
    assert tables.free_damping == pytest.approx(0.14)  # 2ζ
    assert not tables.xi_drive.any() and not tables.xi_back.any()


def test_each_switch_changes_its_own_table_only():
    """--backlash constant puts D = b at every phase and leaves the damping; --free-damping
    on moves the damping from contact (ξ = 2ζ√k) to all times (c0 = 2ζ) and leaves D; the
    traditional model is the two together (on the piecewise tables, whose stiffness is
    already the same on both sides and friction-free)."""
    base = ModelParams(omega=1, F=0.1, eps=0.25)
    five = mesh_tables(base)
    constant = mesh_tables(base.replace(backlash="constant"))
    damped = mesh_tables(base.replace(free_damping="on"))
    both = mesh_tables(base.replace(backlash="constant", free_damping="on"))
    traditional = mesh_tables(base.replace(model="traditional"))
    b = (EPS_M - 1) * 0.79 + (2 - EPS_M) * 0.89
    np.testing.assert_array_equal(constant.D, np.full_like(five.D, b))
    np.testing.assert_array_equal(constant.xi_drive, five.xi_drive)
    assert constant.free_damping == five.free_damping == 0.0
    np.testing.assert_array_equal(damped.D, five.D)
    assert damped.free_damping == pytest.approx(0.14) and not damped.xi_drive.any()
    for name in ("k_drive", "k_back", "D", "h_drive", "h_back", "xi_drive", "xi_back"):
        np.testing.assert_array_equal(getattr(both, name), getattr(traditional, name), name)
    assert both.free_damping == traditional.free_damping
    valued = mesh_tables(base.replace(backlash="constant", backlash_value=0.5))
    np.testing.assert_array_equal(valued.D, 0.5)


def test_the_traditional_model_on_the_paper_tables_has_its_stiffness_and_no_friction():
    paper = ModelParams(omega=1, F=0.1, eps=0.25, preset="paper")
    switches = mesh_tables(paper.replace(backlash="constant", free_damping="on"))
    traditional = mesh_tables(paper.replace(model="traditional"))
    assert not np.array_equal(switches.k_back, switches.k_drive)  # the paper's back side
    np.testing.assert_array_equal(traditional.k_back, traditional.k_drive)
    assert (traditional.h_drive == 1).all() and (traditional.h_back == 1).all()
    np.testing.assert_array_equal(traditional.D, switches.D)
    assert switches.D[0, 0] == pytest.approx(mesh_tables(paper).mean("D"), rel=1e-12)


@pytest.mark.parametrize("steps", [8, 9, 100, 256, 1001])
def test_no_step_straddles_a_zone_switch(steps):
    grid = build_step_grid(mesh_tables(ModelParams(omega=1, F=0.1, eps=0.25)), steps)
    start, end = grid.phase0, grid.phase0 + grid.dphi
    assert end[-1] == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(start[1:], end[:-1], atol=1e-15)
    split = EPS_M - 1
    double = grid.zone == ZONE_DOUBLE
    assert np.all(end[double] <= split + 1e-15)
    assert np.all(start[~double] >= split - 1e-15)
    assert grid.zone[0] == ZONE_DOUBLE and grid.zone[-1] == ZONE_SINGLE


def test_stage_tables_take_each_zone_value_up_to_the_switch():
    grid = build_step_grid(mesh_tables(ModelParams(omega=1, F=0.1, eps=0.25)), 64)
    d = grid.stage[STAGE_QUANTITIES.index("D")]
    last_double = grid.double_steps - 1
    assert d[last_double, 2] == 0.79 and d[last_double + 1, 0] == 0.89
    cos = grid.stage[STAGE_QUANTITIES.index("cos")]
    np.testing.assert_allclose(cos[:, 0], np.cos(2 * math.pi * grid.phase0), atol=1e-15)


@pytest.mark.parametrize("omega", [3.0, 1.0, 0.49, 0.3, 0.2, 0.1, 0.01])
def test_automatic_steps_are_the_smallest_ladder_rung_with_time_step_below_bound(omega):
    s = Numerics().steps_for(omega)
    ladder = [b << k for k in range(12) for b in (256, 384)]
    assert s in ladder
    assert 2 * math.pi / omega / s <= 0.05
    smaller = [r for r in ladder if r < s]
    assert not smaller or 2 * math.pi / omega / max(smaller) > 0.05


def test_too_few_steps_for_rk4_stability_are_refused_with_the_numbers():
    from taichi_gear.mesh.tables import check_step_stability

    params = ModelParams(omega=0.1, F=0.1, eps=0.25)
    tables = mesh_tables(params)
    with pytest.raises(ParameterError) as err:
        check_step_stability(tables, 8, 0.1, Numerics())
    assert "steps_per_period=8 is too few at omega=0.1" in str(err.value)
    check_step_stability(tables, None, 0.1, Numerics())  # the automatic rule is stable
    check_step_stability(tables, 16, 3.0, Numerics())
