"""The `paper` preset through the engine and the CLI: smooth, phase-dependent tables
(stiffness, backlash, friction factor), checked against an independent integration, by
its convergence order, its multipliers against an event-located reference, and against
the paper's own statement at ω = 0.3."""

import math

import h5py
import numpy as np
import pytest
from kernel_runs import run
from paper_reference import paper_monodromy, paper_period_map, zone_splines
from scipy.integrate import solve_ivp

from taichi_gear import periodic_orbit, trajectory
from taichi_gear.jobs.trajectories import run_trajectory
from taichi_gear.mesh.cycle import paper_cycle
from taichi_gear.params import ModelParams, Numerics
from taichi_gear_cli.main import main

PAPER = {"preset": "paper"}


def drive_contact_reference(omega, F, eps, x0, v0, n_periods):
    """Strobe points of the drive-side branch x'' = F + ε ω² cos ωt − h_d (k_d (x − D) +
    ξ_d v), integrated zone by zone with DOP853 (rtol 1e-12) on cubic splines through the
    table samples (built with scipy in tests/paper_reference.py, not by the package); also
    the smallest x − D met, which must stay ≥ 0 for the branch to be the right one."""
    _, zones = zone_splines()
    period = 2 * math.pi / omega
    y = np.array([x0, v0])
    strobe, margin = [y.copy()], np.inf
    for m in range(n_periods):
        for lo, hi, s in zones:

            def rhs(tt, yy, s=s, m=m):
                phi = tt / period - m
                force = s["h_drive"](phi) * (s["k_drive"](phi) * (yy[0] - s["D"](phi))
                                             + s["xi_drive"](phi) * yy[1])
                return [yy[1], F + eps * omega**2 * math.cos(omega * tt) - force]

            sol = solve_ivp(rhs, ((m + lo) * period, (m + hi) * period), y, method="DOP853",
                            rtol=1e-12, atol=1e-13, dense_output=True)
            tt = np.linspace(sol.t[0], sol.t[-1], 200)
            margin = min(margin, float(np.min(sol.sol(tt)[0] - s["D"](tt / period - m))))
            y = sol.y[:, -1]
        strobe.append(y.copy())
    return np.array(strobe), margin


def test_paper_preset_strobe_points_agree_with_an_independent_integration():
    """ω = 0.3, F = 0.1, ε = 0.15: the teeth stay in drive-side contact (the paper's text),
    so the reference needs no events; default numerics."""
    periods = 64
    ref, margin = drive_contact_reference(0.3, 0.1, 0.15, 1.0, 0.0, periods)
    assert margin > 0.0  # the orbit never leaves the drive-side branch
    raw, _, _ = run(0.3, 0.1, 0.15, transient=0, record=periods, lyapunov=False,
                    model_kw=PAPER)
    error = np.abs(raw.strobe[0] - ref[1:]).max()
    assert error < 1e-6


def test_paper_preset_converges_at_fourth_order_with_impacts():
    """Smooth tables, moving contact surfaces x = ±D(φ): the strobe error against a 4096-step
    run falls by about 16 per halving of the step."""
    for omega, F, eps in ((0.3, 0.1, 0.15), (1.2, 0.1, 0.25)):
        end = {}
        for steps in (256, 512, 1024, 4096):
            raw, _, _ = run(omega, F, eps, transient=0, record=64, lyapunov=False,
                            steps_per_period=steps, model_kw=PAPER)
            end[steps] = raw.strobe[0, -1]
        errors = [np.abs(end[s] - end[4096]).max() for s in (256, 512, 1024)]
        rate = (errors[0] / errors[2]) ** 0.5  # mean ratio per halving
        assert rate > 10.0, (omega, errors)


@pytest.mark.parametrize("omega, F, eps, n, sides", [
    (2.0, 0.13, 0.25, 1, {1, 0}),       # drive-side contact and free flight
    (1.2, 0.1, 0.25, 2, {1, 0, -1}),    # both sides of the backlash
])
def test_paper_preset_multipliers_and_tle_match_the_reference_where_the_surfaces_move(
        omega, F, eps, n, sides):
    """Where the backlash D(φ) varies, a contact event's saltation matrix carries the
    surface's speed −sd·dD/dt in dg/dt. The reference (tests/paper_reference.py) has no
    saltation matrix: it differentiates its own n-period map by central differences. Its
    multipliers at the engine's orbit, and log ρ(M)/(nT), against the engine's Floquet
    multipliers and its TLE."""
    orbit = periodic_orbit(omega, F, eps, n=n, transient=500, **PAPER)
    assert orbit.converged
    events = []
    image = paper_period_map(omega, F, eps, orbit.z, n, events=events)
    assert np.abs(image - orbit.z).max() < 1e-7  # the engine's orbit is the reference's
    slopes = np.array([abs(slope) for _, slope, _ in events])
    assert len(events) >= 2 * n and slopes.min() > 1e-3  # every event on a moving surface
    assert {entered for _, _, entered in events} == sides  # the branches the orbit visits
    expected = np.linalg.eigvals(paper_monodromy(omega, F, eps, orbit.z, n))
    expected = expected[np.argsort(-np.abs(expected), kind="stable")]
    mu = orbit.floquet
    if abs(mu[0].imag) > 1e-9:  # a complex pair: match up to conjugation
        expected = np.where(np.sign(expected.imag) == np.sign(mu.imag), expected,
                            expected.conj())
    np.testing.assert_allclose(mu, expected, atol=1e-6, rtol=0)
    tle = trajectory(omega, F, eps, **PAPER).tle
    rho = np.log(np.abs(expected).max()) / (n * 2 * math.pi / omega)
    assert tle == pytest.approx(rho, abs=1e-6)


def test_paper_statement_teeth_stay_in_drive_side_contact_at_omega_0_3():
    """The paper: at ω = 0.3, F = 0.1, ε = 0.15 the teeth mesh on the drive side
    throughout. Under the `events` convention the code is 1-0-0-0-0 and the history visits
    only the two drive-side states. (Under `sections` it reads 1-2-0-0-0: x crosses the
    line Ds inside the double-tooth zone, where Ds is not a contact line: MODEL.md §5.1.)"""
    params = ModelParams(omega=0.3, F=0.1, eps=0.15, preset="paper")
    events = run_trajectory(params, Numerics(counting="events"))
    assert events.code == "1-0-0-0-0"
    assert set(np.unique(events.history["state"])) <= {0, 1}
    # under `sections`, the counts are those of the line crossings the history shows:
    # x(t) crosses each line towards the back side (downwards) so many times per period
    sections = run_trajectory(params, Numerics())
    x = sections.history["x"]
    periods = sections.numerics.history_periods
    levels = (params.Ds, -params.Ds, params.Dd, -params.Dd)
    down = [int(np.sum((x[:-1] >= c) & (x[1:] < c))) // periods for c in levels]
    assert sections.n == 1 and list(sections.pqrs) == down and down[0] > 0


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


SHORT = ["--transient", "100", "--record", "64"]


def test_paper_preset_runs_through_trajectory_sweep_and_map(tmp_path, capsys):
    """The preset reaches every command: the trajectory file's Poincaré points follow one
    another under the reference's period map of the paper preset, and the first sweep
    point and a map cell have the code of a single trajectory of the preset there."""
    from taichi_gear.jobs.maps import MapResult
    from taichi_gear.jobs.sweep import SweepResult

    code, out, _ = run_cli(["trajectory", "--omega", "0.6", "--F", "0.13", "--eps", "0.25",
                            "--preset", "paper", "--out", str(tmp_path / "t.h5")] + SHORT, capsys)
    assert code == 0 and "TLE" in out
    with h5py.File(tmp_path / "t.h5", "r") as f:
        x, v = f["poincare/x"][()], f["poincare/v"][()]
    for k in range(3):
        np.testing.assert_allclose(paper_period_map(0.6, 0.13, 0.25, (x[k], v[k]), 1),
                                   (x[k + 1], v[k + 1]), atol=1e-7)
    code, out, _ = run_cli(["sweep", "--param", "omega", "--start", "0.4", "--stop", "1.6",
                            "--num", "5", "--F", "0.13", "--eps", "0.25", "--preset", "paper",
                            "--out", str(tmp_path / "s.h5")] + SHORT, capsys)
    assert code == 0, out
    code, out, _ = run_cli(["map", "--x", "omega:0.5:2:4", "--y", "F:0.05:0.2:3", "--eps",
                            "0.25", "--preset", "paper", "--out", str(tmp_path / "m.h5")] + SHORT,
                           capsys)
    assert code == 0, out
    for name in ("t.h5", "s.h5", "m.h5"):
        with h5py.File(tmp_path / name, "r") as f:
            assert f.attrs["preset"] == "paper"
    short = {"transient": 100, "record": 64, **PAPER}
    assert SweepResult.load(tmp_path / "s.h5").code[0] == trajectory(0.4, 0.13, 0.25,
                                                                     **short).code
    assert MapResult.load(tmp_path / "m.h5").codes()[2, 3] == trajectory(2.0, 0.2, 0.25,
                                                                         **short).code


def test_tables_command_prints_geometry_and_writes_tables(tmp_path, capsys):
    out, fig = tmp_path / "tables.h5", tmp_path / "tables.png"
    code, stdout, _ = run_cli(["tables", "--out", str(out), "--plot", str(fig)], capsys)
    assert code == 0
    # the involute formulas for Table 1 (z = 21/26, m = 5 mm, α = 20°, standard addenda):
    # ε from the tip pressure angles (ISO 21771, as in test_mesh), base pitch π m cos α
    alpha = math.radians(20.0)
    tips = [math.acos(z * math.cos(alpha) / (z + 2.0)) for z in (21, 26)]
    ratio = (21 * (math.tan(tips[0]) - math.tan(alpha))
             + 26 * (math.tan(tips[1]) - math.tan(alpha))) / (2 * math.pi)
    assert f"contact ratio {ratio:.6f}" in stdout
    assert f"base pitch {math.pi * 5.0 * math.cos(alpha):.4f} mm" in stdout
    assert "Ds = 0.8900, Dd = 0.7900" in stdout
    assert fig.stat().st_size > 50_000
    import xarray as xr

    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds["k_drive"].dims == ("phase",) and ds.attrs["kind"] == "tables"
        np.testing.assert_allclose(ds["D"].values, paper_cycle().tables.D.ravel())
    again = tmp_path / "again.png"
    assert run_cli(["plot", str(out), "--out", str(again)], capsys)[0] == 0
    assert again.stat().st_size > 50_000


def test_tables_from_a_gear_file_and_bad_gear_files(tmp_path, capsys):
    from pathlib import Path

    example = Path(__file__).parents[2] / "examples" / "paper_gear.toml"
    code, stdout, _ = run_cli(["tables", "--gear", str(example)], capsys)
    import tomllib

    data = tomllib.loads(example.read_text())
    tables = [data, *(v for v in data.values() if isinstance(v, dict))]
    torque = next(t["pinion_torque_nm"] for t in tables if "pinion_torque_nm" in t)  # its load
    assert code == 0 and f"T_p = {torque:.4g} N·m" in stdout
    bad = tmp_path / "bad.toml"
    bad.write_text(example.read_text().replace("module_mm", "modul_mm"))
    out = tmp_path / "never.h5"
    code, stdout, err = run_cli(["tables", "--gear", str(bad), "--out", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1 and "unknown field 'modul_mm'" in err
    assert not out.exists()
