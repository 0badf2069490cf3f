"""Bifurcations along a followed sweep: located on the test functions of the continued
branches (taichi_gear.analysis.branching), against the independent reference (tests/reference.py:
the reference's own Newton shooting and brentq on its test functions), and the sweeps
of the issue that found the settled code misplacing and misnaming them."""

import math

import numpy as np
import pytest
from reference import reference_grazing_point, reference_period_doubling
from reference_codes import reference_code

from taichi_gear.analysis.bifurcations import label_of, table
from taichi_gear.axes import Axis
from taichi_gear.jobs.sweep import SweepResult, sweep

F, EPS = 0.15, 0.25


def same_rows(a, b):
    """Bifurcation rows equal field by field (NaN multipliers equal to NaN)."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for name in x.__dataclass_fields__:
            u, v = getattr(x, name), getattr(y, name)
            if isinstance(u, complex):
                assert (u == v) or (math.isnan(u.real) and math.isnan(v.real)), name
            else:
                assert u == v, name


@pytest.fixture(scope="module")
def period_doubling_sweep():
    return sweep(Axis("omega", 0.78, 0.808, 8), fixed={"F": F, "eps": EPS})


def test_a_period_doubling_is_located_where_the_reference_multiplier_reaches_minus_one(
        period_doubling_sweep):
    # the codes either side: the reference's at the ends of the sweep, ω = 0.78 and 0.808
    before, after = reference_code("omega 0.78, F 0.15"), reference_code("omega 0.808, F 0.15")
    found = [b for b in period_doubling_sweep.bifurcations if b.code_before == before
             and b.kind == "period-doubling"]
    assert len(found) == 1
    b = found[0]
    assert b.code_after == after and b.smooth and b.branch >= 0
    assert b.width <= 1e-9  # the default tolerance: the final bracket of det(M + I)
    z = branch_point_near(period_doubling_sweep, b)
    expected, mu = reference_period_doubling("omega", b.param - 2e-3, b.param + 2e-3,
                                             {"F": F, "eps": EPS}, z=z, n=2)
    assert abs(b.param - expected) <= 1e-6, (b.param, expected)
    np.testing.assert_allclose([b.mu1, b.mu2], mu, atol=1e-7, rtol=0)


def multipliers_agree_with_the_reference(load, omega, near, n, atol=1e-7):
    """The orbit through ``near`` at (ω, F): both multipliers, ours against the
    reference's, to ``atol``."""
    from reference import reference_periodic_orbit

    from taichi_gear.analysis.orbits import periodic_orbit

    z, mu, _ = reference_periodic_orbit(omega, load, EPS, x0=near[0], v0=near[1], n=n)
    ours = periodic_orbit(omega, load, EPS, n=n, x0=z[0], v0=z[1]).floquet
    if abs(mu[0].imag) > 1e-9:  # a complex pair: match up to conjugation
        mu = np.where(np.sign(mu.imag) == np.sign(ours.imag), mu, mu.conj())
    np.testing.assert_allclose(ours, mu, atol=atol, rtol=0)


def branch_point_near(result, b):
    """(x, v) of the point of b's branch nearest to it: a start for the reference."""
    rows = np.nonzero(result.branches["branch"] == b.branch)[0]
    k = rows[np.argmin(np.abs(result.branches["value"][rows] - b.param))]
    return [result.branches["x"][k], result.branches["v"][k]]


def test_the_bifurcations_are_saved_and_read_back_and_printed(period_doubling_sweep, tmp_path):
    period_doubling_sweep.save(tmp_path / "s.h5")
    again = SweepResult.load(tmp_path / "s.h5")
    same_rows(again.bifurcations, period_doubling_sweep.bifurcations)
    text = table(again.bifurcations, "omega")
    assert "period-doubling" in text and "2-2-0-2-0 → 4-4-0-4-0" in text
    assert "-1.000000" in text  # the multiplier at the point


def test_a_period_doubling_whose_doubled_orbit_is_not_followed_says_so(monkeypatch, tmp_path):
    """With doubled periods beyond what branches follow (2 here), the 2 → 4 doubling's
    after-code cannot be the doubled orbit's: its row says why, in the table and in the
    file read back."""
    from taichi_gear.analysis import branching

    monkeypatch.setattr(branching, "MAX_BRANCH_PERIOD", 2)
    result = sweep(Axis("omega", 0.78, 0.808, 8), fixed={"F": F, "eps": EPS})
    (b,) = [b for b in result.bifurcations if b.kind == "period-doubling"]
    assert b.smooth and b.code_after.startswith("2-")  # the period-2 orbit's, unstable
    assert b.note == ("the doubled orbit (period 4) is longer than branches follow (2 "
                      "periods at most): the code after is the period-2 orbit's, unstable "
                      "there")
    assert f"({b.note})" in table(result.bifurcations, "omega")
    result.save(tmp_path / "s.h5")
    same_rows(SweepResult.load(tmp_path / "s.h5").bifurcations, result.bifurcations)


def test_a_non_smooth_period_doubling_names_the_multipliers_jump():
    """A corner collision: the multiplier nearest −1 jumps across it between two branch
    points; the row says from what to what (the monodromies' own eigenvalues)."""
    from types import SimpleNamespace

    from taichi_gear.analysis.branching import _unfollowed
    from taichi_gear.analysis.continuation import SpecialPoint

    branch = SimpleNamespace(n=6, monodromy=[np.diag([-0.93, 0.2]), np.diag([0.1, -1.12])])
    point = SpecialPoint("period-doubling", "", 1.0, 1e-9, np.zeros(2), np.zeros(2),
                         "6-2-3-2-2", "6-2-3-2-2", 0, smooth=False)
    assert _unfollowed(branch, point, 16) == (
        "non-smooth: a multiplier jumps from -0.9300 to -1.1200 across -1 (a corner "
        "collision); the code after is the period-6 orbit's")


def test_labels_run_a_to_z_then_aa():
    assert [label_of(i) for i in (0, 1, 25, 26, 27)] == ["A", "B", "Z", "AA", "AB"]


def test_a_sweep_without_a_change_of_code_has_no_bifurcation():
    s = sweep(Axis("omega", 0.56, 0.6, 4), fixed={"F": 0.1, "eps": 0.25}, transient=200,
              record=64)
    ends = {reference_code("omega 0.56, F 0.1"), reference_code("omega 0.6, F 0.1")}
    assert len(ends) == 1 and set(s.code) == ends and s.bifurcations == []


def test_the_sweep_command_prints_the_table_and_the_bifurcations_command_reads_it(tmp_path,
                                                                                 capsys):
    from taichi_gear_cli.main import main

    out = tmp_path / "s.h5"
    args = ["sweep", "--param", "omega", "--start", "0.78", "--stop", "0.808", "--num", "8",
            "--F", str(F), "--eps", str(EPS), "--out", str(out)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "period-doubling" in printed and printed.count("\n") >= 3
    assert main(["bifurcations", str(out)]) == 0
    assert "2-2-0-2-0 → 4-4-0-4-0" in capsys.readouterr().out
    assert main(args + ["--no-bifurcations", "--out", str(tmp_path / "n.h5")]) == 0
    assert "mechanism" not in capsys.readouterr().out
    assert SweepResult.load(tmp_path / "n.h5").bifurcations == []


def test_the_grazing_indicator_is_the_distance_of_the_orbits_extrema_to_each_line():
    """Independent of the kernel's interpolation: the extrema of x from the trajectory's
    history (every grid point of 5 periods), each by a parabola through the three samples
    around it; for each line, the nearest extremum that turns short of it."""
    import taichi_gear as tg

    r = tg.trajectory(0.2225, 0.13, 0.25)
    assert r.code == reference_code("omega 0.2225, F 0.13")
    x, t = r.history["x"], r.history["t"]
    extrema = []
    for k in range(1, len(x) - 1):
        if (x[k] - x[k - 1]) * (x[k + 1] - x[k]) < 0:
            c = np.polyfit(t[k - 1:k + 2] - t[k], x[k - 1:k + 2], 2)
            extrema.append((np.polyval(c, -c[1] / (2 * c[0])), c[0] < 0))  # value, is a max
    p = r.params
    for name, level in (("p", p.Ds), ("q", -p.Ds), ("r", p.Dd), ("s", -p.Dd)):
        short = [level - v if top else v - level for v, top in extrema
                 if (level - v if top else v - level) > 0]
        expected = min(short) if short else np.nan
        np.testing.assert_allclose(r.min_distance[name], expected, atol=2e-5, err_msg=name)
    # this point is next to the grazing of Dd at ω = 0.22263 that the next test locates
    # against the reference orbit
    assert r.min_distance["r"] < 1e-3


def test_a_grazing_is_located_where_the_reference_orbit_touches_its_line():
    s = sweep(Axis("omega", 0.2, 0.25, 21), fixed={"F": 0.13, "eps": EPS})
    before = reference_code("omega 0.2225, F 0.13")
    graze = [b for b in s.bifurcations if b.code_before == before]
    assert len(graze) == 1 and graze[0].kind == "grazing" and graze[0].line == "Dd"
    # one more crossing of Dd after it: the reference's code just past the root
    assert graze[0].code_after == reference_code("omega 0.2245, F 0.13")
    b = graze[0]
    expected, _mu = reference_grazing_point("omega", b.param - 2e-3, b.param + 2e-3,
                                           {"F": 0.13, "eps": EPS},
                                           z=branch_point_near(s, b), n=1, line=0.79)
    assert abs(b.param - expected) <= 1e-6, (b.param, expected)
    # the monodromy jumps at a grazing (a contact appears or goes), so the multipliers
    # are compared just either side of it, where both integrators are on the same side
    # (at ω = 0.22 the automatic step is 0.037 and RK4's own error in μ is 1.3e-7)
    for side in (-1e-4, 1e-4):
        multipliers_agree_with_the_reference(0.13, b.param + side, branch_point_near(s, b), 1,
                                             atol=1e-6)
    # the simulation's grazing indicator, on its own, says the same to its grid: where
    # the distance of its two last points before the change extrapolates to zero
    before = [i for i, c in enumerate(s.code) if c == "1-3-0-1-0"][-2:]
    (w0, w1), (d0, d1) = s.values[before], s.sections["r"]["min_distance"][before]
    zero = w1 - d1 * (w1 - w0) / (d1 - d0)
    assert abs(b.param - zero) < 1e-4, (b.param, zero)


@pytest.fixture(scope="module")
def omega_sweep():
    """The issue's ω sweep: down through the period-3 orbit's period-doubling."""
    return sweep(Axis("omega", 1.8, 1.7, 101), fixed={"F": 0.13, "eps": 0.25},
                 direction="down", transient=1000, record=120)


def test_the_omega_sweep_has_one_period_doubling_where_mu_is_minus_one_and_no_artefacts(
        omega_sweep):
    """Before the continuation, this sweep placed the doubling at 1.758 (the grid point
    where the slowly settling simulation first read period 6) and named three artefacts
    after it (two folds and a jump within 2e-3)."""
    s = omega_sweep
    # the reference's codes at the start of the sweep and past the doubling
    before, after = reference_code("omega 1.8, F 0.13"), reference_code("omega 1.745, F 0.13")
    pd = [b for b in s.bifurcations if b.kind == "period-doubling"
          and b.code_before == before]
    assert len(pd) == 1 and pd[0].code_after == after
    b = pd[0]
    expected, _mu = reference_period_doubling("omega", 1.750, 1.759, {"F": 0.13, "eps": 0.25},
                                             z=branch_point_near(s, b), n=3)
    assert abs(b.param - expected) <= 1e-5, (b.param, expected)  # measured 1.5e-10
    near = [c for c in s.bifurcations if c is not b and abs(c.param - b.param) <= 1e-3]
    assert not [c for c in near if c.kind in ("fold", "neimark-sacker", "jump")], near
    # the continued 3-1-1-1-1 branch is stable above the point and a saddle below it
    rows = s.branches["branch"] == b.branch
    value, stable = s.branches["value"][rows], s.branches["stable"][rows].astype(bool)
    assert stable[value > b.param + 1e-6].all() and not stable[value < b.param - 1e-6].any()
    assert (value < b.param - 1e-2).any()  # followed well past it
    # the points the simulation read as period 6 or unresolved settle on the period-3 orbit
    # whose code the reference reads at the start of the sweep
    for omega in (1.758, 1.757, 1.756):
        i = int(np.argmin(np.abs(s.values - omega)))
        assert s.code[i] != before and s.orbit_code[i] == before, (omega, s.code[i])


def test_what_only_simulation_sees_stays_in_the_table(omega_sweep):
    onset = [b for b in omega_sweep.bifurcations if b.kind == "chaos-onset"]
    assert onset and all(b.branch == -1 and math.isnan(b.mu1.real) for b in onset)


def test_a_chaos_onset_has_chaos_after_it_as_the_reference_sees_it(omega_sweep):
    """The chaos onset of the downward sweep, against the reference integrator: from the
    end state of the chaotic sweep point after it, a perturbation of 1e-10 grows in the
    reference's flow (4 blocks of 10 periods, renormalised). Here the point before it is
    `unresolved`, and the reference finds no period there either (over 100 + 120
    periods): the onset marks where the classification first calls the motion chaos."""
    from make_code_reference import code_from_records
    from reference import reference_orbit

    s = omega_sweep
    b = next(b for b in s.bifurcations if b.kind == "chaos-onset")
    assert b.code_after == "chaos" and b.code_before != "chaos"
    before = int(np.flatnonzero(s.values > b.param)[-1])  # swept down: the larger ω first
    after = before + 1
    assert s.code[before] == b.code_before and s.code[after] == "chaos"
    assert s.values[after] < b.param - b.width / 2 <= b.param + b.width / 2 < s.values[before]
    fixed = {"F": 0.13, "eps": 0.25}
    omega = float(s.values[before])
    x0, v0 = s.final_state[before]
    ref = reference_orbit(omega, **fixed, x0=x0, v0=v0, n_periods=100 + 120)
    code = code_from_records(ref, omega, 100)
    assert code == b.code_before if b.code_before != "unresolved" else code == "aperiodic"
    omega = float(s.values[after])
    z, delta, growth = s.final_state[after], 1e-10, 0.0
    for _ in range(4):
        a = reference_orbit(omega, **fixed, x0=z[0], v0=z[1], n_periods=10)["strobe"][-1]
        c = reference_orbit(omega, **fixed, x0=z[0] + delta, v0=z[1], n_periods=10)
        growth += np.log(np.linalg.norm(a - c["strobe"][-1]) / delta)
        z = a
    assert growth / (40 * 2 * np.pi / omega) > 0.01  # measured 0.024


def test_the_sweep_file_has_its_branches_for_xarray(omega_sweep, tmp_path):
    import xarray as xr

    path = tmp_path / "s.h5"
    omega_sweep.save(path)
    ds = xr.open_dataset(path, group="branches", engine="h5netcdf")
    assert ds["omega"].dims == ("branch_point",) and ds["strobe_x"].dims == (
        "branch_point", "orbit_point")
    assert set(np.unique(ds["branch"])) == set(np.unique(omega_sweep.branches["branch"]))
    ds.close()
    again = SweepResult.load(path)
    np.testing.assert_array_equal(again.branches["value"], omega_sweep.branches["value"])
    np.testing.assert_array_equal(again.orbit_code, omega_sweep.orbit_code)


def test_the_load_sweep_names_its_grazing_with_its_line_and_no_neimark_sacker():
    """Before the continuation, this transition was named neimark-sacker (its complex pair
    has |μ| ≈ 0.95 on both sides) and placed on the grid point 0.022750."""
    s = sweep(Axis("F", 0.03, 0.015, 61), fixed={"omega": 2.2, "eps": 0.25},
              direction="down", transient=1000, record=120)
    assert [b.kind for b in s.bifurcations] == ["grazing"]
    b = s.bifurcations[0]
    assert b.line == "Ds" and (b.code_before, b.code_after) == (
        reference_code("omega 2.2, F 0.03"),
        reference_code("omega 2.2, F 0.02, on the followed branch"))
    expected, _ = reference_grazing_point("F", 0.0225, 0.0235, {"omega": 2.2, "eps": 0.25},
                                          z=branch_point_near(s, b), n=1, line=0.89)
    assert abs(b.param - expected) <= 1e-5, (b.param, expected)  # measured 1e-10


def test_a_sweep_file_of_an_earlier_version_reads_without_branches_or_multipliers(
        period_doubling_sweep, tmp_path):
    import h5py

    path = tmp_path / "old.h5"
    period_doubling_sweep.save(path)
    with h5py.File(path, "a") as f:  # as the version before continuation wrote it
        del f["branches"], f["orbit_code"]
        for name in ("branch", "smooth", "mu1_re", "mu1_im", "mu2_re", "mu2_im"):
            del f["bifurcations"][name]
    old = SweepResult.load(path)
    assert old.branches is None and set(old.orbit_code) == {""}
    assert [b.param for b in old.bifurcations] == [
        b.param for b in period_doubling_sweep.bifurcations]
    assert all(b.branch == -1 and b.smooth and math.isnan(b.mu1.real)
               for b in old.bifurcations)
    assert "period-doubling" in table(old.bifurcations, "omega")
