"""Periodic orbits by Newton shooting (taichi_gear.analysis.orbits): the orbits, their multipliers,
codes and grazing test functions against the independent reference (tests/reference.py:
scipy DOP853 with located events, Newton on its own period map differentiated by central
differences), the convergence rate, saddles, batching, files and the command line."""

import itertools

import h5py
import numpy as np
import pytest
from make_code_reference import code_from_records
from reference import (
    reference_grazing,
    reference_orbit,
    reference_periodic_orbit,
)

from taichi_gear.analysis.orbits import Orbit, periodic_orbit, solve_orbits
from taichi_gear.conventions import SECTIONS, section_levels
from taichi_gear.engine.launch import point_array, run_passes
from taichi_gear.params import ModelParams, Numerics, ParameterError
from taichi_gear_cli.main import main

F, EPS = 0.13, 0.25
#: Points of the reference's period-3 orbit at ω = 1.76 and of its period-1 orbit at ω = 2
#: (the first start for the reference's own Newton iteration; it converges from there).
NEAR_P3 = (1.4786, 0.3821)
NEAR_P1 = (0.5534, 0.0315)


@pytest.fixture(scope="module")
def saddle():
    """The period-3 orbit at ω = 1.745, past its period-doubling, by the reference."""
    return reference_periodic_orbit(1.745, F, EPS, x0=NEAR_P3[0], v0=NEAR_P3[1], n=3)


def test_a_saddle_converges_from_a_start_1e3_off_and_is_reported_unstable(saddle):
    z, mu, _ = saddle
    assert mu[0].real < -1  # the reference's own multiplier: the orbit is a saddle
    orbit = periodic_orbit(1.745, F, EPS, n=3, x0=z[0] + 1e-3, v0=z[1] - 1e-3)
    assert orbit.converged and orbit.residual <= 1e-10
    # the code the reference's own crossings give over 4 turns of its orbit
    ref = reference_orbit(1.745, F, EPS, x0=z[0], v0=z[1], n_periods=12)
    assert orbit.code == code_from_records(ref, 1.745, 0, record=12, n_max=3)
    assert orbit.n == 3
    assert not orbit.stable and orbit.floquet[0].real < -1
    # measured: 1.3e-9 in μ and 6e-10 in z (the integrators' own difference)
    np.testing.assert_allclose(orbit.floquet, mu, atol=1e-7, rtol=0)
    np.testing.assert_allclose(orbit.z, z, atol=1e-7, rtol=0)


def test_newton_converges_quadratically():
    """From 1e-2 off the stable period-3 orbit at ω = 1.76, each residual is at most a
    modest constant times the square of the one before, down to the rounding floor."""
    z, _, _ = reference_periodic_orbit(1.76, F, EPS, x0=NEAR_P3[0], v0=NEAR_P3[1], n=3)
    orbit = periodic_orbit(1.76, F, EPS, n=3, x0=z[0] + 1e-2, v0=z[1])
    r = orbit.residuals[:orbit.iterations + 1]
    assert orbit.converged and orbit.iterations >= 2, r
    pairs = [(a, b) for a, b in itertools.pairwise(r) if a < 1e-2 and b > 1e-13]
    assert pairs, r
    for a, b in pairs:
        assert b <= 10 * a * a, r  # quadratic: r_{k+1} <= C r_k², measured C ~ 0.2
        assert np.log(b) / np.log(a) > 1.8, r  # and its order, near 2


@pytest.mark.parametrize("omega, n, near", [(1.76, 3, NEAR_P3), (2.0, 1, NEAR_P1)])
def test_orbit_multipliers_and_grazing_test_functions_match_the_reference(omega, n, near):
    z, mu, _ = reference_periodic_orbit(omega, F, EPS, x0=near[0], v0=near[1], n=n)
    orbit = periodic_orbit(omega, F, EPS, n=n, x0=z[0] + 1e-4, v0=z[1])
    assert orbit.converged and orbit.stable
    if abs(mu[0].imag) > 1e-9:  # a complex pair: match up to conjugation
        mu = np.where(np.sign(mu.imag) == np.sign(orbit.floquet.imag), mu, mu.conj())
    np.testing.assert_allclose(orbit.floquet, mu, atol=1e-7, rtol=0)  # measured 4e-10..3e-9
    np.testing.assert_allclose(orbit.z, z, atol=1e-7, rtol=0)
    levels = section_levels(0.89, 0.79)
    for name in SECTIONS:
        expected = reference_grazing(omega, F, EPS, z=z, n=n, line=levels[name])
        assert orbit.grazing[name] == pytest.approx(expected, abs=1e-7), name


def test_the_code_is_the_reference_orbit_s_crossings_of_one_pass():
    z, _, _ = reference_periodic_orbit(1.76, F, EPS, x0=NEAR_P3[0], v0=NEAR_P3[1], n=3)
    ref = reference_orbit(1.76, F, EPS, x0=z[0], v0=z[1], n_periods=3)["crossings"]
    towards_back = [int(np.sum(ref[s]["direction"] == -1)) for s in SECTIONS]
    orbit = periodic_orbit(1.76, F, EPS, n=3, x0=z[0], v0=z[1])
    assert orbit.pqrs == tuple(towards_back)
    assert orbit.code == "-".join(map(str, (3, *towards_back)))


def test_a_solve_for_twice_the_period_reports_the_least_period():
    orbit = periodic_orbit(1.76, F, EPS, n=6, x0=NEAR_P3[0], v0=NEAR_P3[1])
    assert orbit.converged and orbit.n == 3 and orbit.n_requested == 6
    assert orbit.strobe.shape == (3, 2) and orbit.code.startswith("3-")


def test_orbits_solved_together_equal_each_solved_alone():
    """One solve of orbits of different n and ω gives each what it gives alone, bit for
    bit (the lanes of a launch are independent, and so are the line searches)."""
    params, numerics = ModelParams(1.0, F, EPS), Numerics()
    points = point_array([1.76, 2.0, 1.745], F, EPS, [1.48, 0.55, 1.47], [0.38, 0.03, 0.37])
    n = np.array([3, 1, 3])
    together = solve_orbits(points, n, params, numerics)
    for i in range(3):
        alone = solve_orbits(points[i:i + 1], n[i:i + 1], params, numerics)
        assert together.converged[i] and alone.converged[0]
        np.testing.assert_array_equal(together.strobe[i, :n[i]], alone.strobe[0])
        np.testing.assert_array_equal(together.floquet[i], alone.floquet[0])
        assert together.iterations[i] == alone.iterations[0]


@pytest.mark.parametrize("min_damping", [2.0**-12, 2.0**-4])
def test_a_line_search_that_tries_its_halvings_together_takes_the_steps_of_one_at_a_time(
        monkeypatch, min_damping):
    """orbits.SPECULATIVE: a rejected step's next halvings in one launch give the orbits,
    residual histories and outcomes of the search that tries one λ a launch, in fewer
    launches (starts far off, so that many searches backtrack)."""
    from taichi_gear.analysis import orbits

    rng = np.random.default_rng(1)
    size = 120
    points = point_array(rng.uniform(0.4, 2.0, size), rng.uniform(0.03, 0.2, size), 0.25,
                         rng.uniform(-1.5, 1.5, size), rng.uniform(-1.5, 1.5, size))
    n = rng.integers(1, 4, size)
    launches = [0]
    evaluate = orbits.evaluate_passes
    monkeypatch.setattr(orbits, "evaluate_passes", lambda *a, **k: launches.append(
        launches.pop() + 1) or evaluate(*a, **k))
    found = {}
    for speculative in (1, orbits.SPECULATIVE):
        monkeypatch.setattr(orbits, "SPECULATIVE", speculative)
        launches[0] = 0
        found[speculative] = (solve_orbits(points, n, ModelParams(1.0, F, EPS), Numerics(),
                                           max_iterations=8, min_damping=min_damping),
                              launches[0])
    (one, one_launches), (together, together_launches) = found.values()
    assert np.any(one.launches > one.iterations + 1)  # some searches backtracked
    for name in ("outcome", "iterations", "residuals", "strobe", "floquet", "code", "n",
                 "converged"):
        a, b = getattr(one, name), getattr(together, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), name
    assert together_launches < one_launches


def test_one_launch_of_mixed_periods_gives_each_point_the_pass_of_its_own_periods():
    """run_passes with one period count per point (the lanes that finish first stop while
    the others run on) records, for each point, bit for bit what a launch of its own
    periods alone records: its strobe and tangent maps, counts, grazing test functions,
    final state and status, with nothing past its periods."""
    params, numerics = ModelParams(1.0, F, EPS), Numerics(steps_per_period=256)
    omega = [1.76, 2.0, 1.745, 0.9, 1.3, 1.9, 0.6, 1.1, 1.5]
    periods = np.array([3, 1, 6, 2, 5, 1, 4, 2, 3])
    points = point_array(omega, F, EPS, np.linspace(0.4, 1.5, 9), np.linspace(-0.2, 0.4, 9))
    order = np.argsort(periods, kind="stable")
    mixed = run_passes(points[order], params, numerics, periods[order], max_hits=4)
    for row, i in enumerate(order):
        k = int(periods[i])
        alone = run_passes(points[i:i + 1], params, numerics, k, max_hits=4)
        np.testing.assert_array_equal(mixed.strobe[row, :k], alone.strobe[0])
        np.testing.assert_array_equal(mixed.monodromy[row, :k], alone.monodromy[0])
        for name in ("counts", "nearest", "n_hits", "final_state", "status"):
            np.testing.assert_array_equal(getattr(mixed, name)[row],
                                          getattr(alone, name)[0], err_msg=name)
        assert np.all(np.isnan(mixed.strobe[row, k:]))


def test_an_orbit_that_does_not_converge_says_so_and_claims_nothing():
    orbit = periodic_orbit(1.76, F, EPS, n=3, x0=0.0, v0=2.0, max_iterations=1)
    assert not orbit.converged and orbit.outcome == "max-iterations"
    assert orbit.code == "" and orbit.n == 0 and not orbit.stable
    assert np.all(np.isnan(orbit.floquet))
    assert orbit.residual > 1e-10
    assert "no period-3 orbit" in orbit.summary()


@pytest.mark.parametrize("kwargs, message", [
    ({"n": 0}, "the period n must be >= 1"),
    ({"n": 33}, "<= n_max = 32"),
    ({"n": 1, "tol": 0.0}, "tol must be a finite number > 0"),
    ({"n": 1, "x0": float("inf")}, "x0 must be a finite number"),
])
def test_bad_shooting_input_is_refused_naming_the_value(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        periodic_orbit(1.76, F, EPS, **kwargs)


def test_orbit_file_round_trip_and_xarray(tmp_path):
    import xarray as xr

    path = tmp_path / "orbit.h5"
    orbit = periodic_orbit(1.76, F, EPS, n=3, x0=NEAR_P3[0], v0=NEAR_P3[1], out=path)
    back = Orbit.load(path)
    assert back.code == orbit.code and back.converged and back.stable == orbit.stable
    np.testing.assert_array_equal(back.strobe, orbit.strobe)
    np.testing.assert_array_equal(back.floquet, orbit.floquet)
    assert back.grazing == orbit.grazing and back.iterations == orbit.iterations
    with h5py.File(path) as f:
        assert f.attrs["kind"] == "orbit" and f.attrs["n"] == 3 and f.attrs["converged"] == 1
        assert f["strobe"].shape == (3, 2) and f["floquet/re"].shape == (2,)
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert ds["strobe"].dims == ("period_index", "state")
    ds.close()


def test_orbit_command_prints_one_line_and_writes_the_file(tmp_path, capsys, saddle):
    z, mu, _ = saddle
    path = tmp_path / "o.h5"
    code = main(["orbit", "--omega", "1.745", "--F", "0.13", "--eps", "0.25", "--n", "3",
                 "--x0", str(z[0] + 1e-3), "--v0", str(z[1]), "--out", str(path)])
    out = capsys.readouterr().out.strip().splitlines()
    assert code == 0 and len(out) == 1, out
    # the leading multiplier as printed to 4 digits: the reference's
    assert out[0].startswith(f"3-1-1-1-1  saddle  Floquet multipliers {mu[0].real:.4g}")
    assert Orbit.load(path).converged


def test_orbit_command_exits_1_when_it_does_not_converge(tmp_path, capsys):
    code = main(["orbit", "--omega", "1.76", "--F", "0.13", "--eps", "0.25", "--n", "3",
                 "--x0", "0", "--v0", "2", "--max-iterations", "1"])
    assert code == 1 and "no period-3 orbit" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--n", "0"], "n must be >= 1, got 0"),
    (["--n", "40"], "<= n_max = 32"),
    (["--n", "1", "--x0", "nan"], "x0 must be a finite number, got nan"),
    (["--n", "1", "--tol", "-1e-9"], "tol must be > 0, got -1e-09"),
])
def test_orbit_command_bad_input_one_error_line_exit_2_nothing_written(tmp_path, capsys,
                                                                       args, message):
    path = tmp_path / "o.h5"
    code = main(["orbit", "--omega", "1.76", "--F", "0.13", "--eps", "0.25", *args,
                 "--out", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert not path.exists() and not list(tmp_path.iterdir())


def test_plotting_an_orbit_file_says_how_to_draw_its_motion(tmp_path, capsys):
    path = tmp_path / "o.h5"
    periodic_orbit(1.76, F, EPS, n=3, x0=NEAR_P3[0], v0=NEAR_P3[1], out=path)
    code = main(["plot", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "is an orbit file" in err[0]
    assert "taichi-gear trajectory --omega 1.76" in err[0] and "--transient 0" in err[0]
    assert not (tmp_path / "o.png").exists()
