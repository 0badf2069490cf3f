"""Bifurcations located along a followed sweep and named by mechanism, against answers
known independently."""

import numpy as np
import pytest
from engine import run
from reference import reference_monodromy

from taichi_gear.axes import Axis
from taichi_gear.bifurcations import label_of, table
from taichi_gear.sweep import SweepResult, sweep

F, EPS = 0.15, 0.25


def reference_crossing_of_minus_one(omegas):
    """ω where a multiplier of the 2-2-0-2-0 orbit reaches −1, from the reference
    integrator's own period map (finite differences, tests/reference.py) at two ω on the
    branch close to it, interpolated linearly. (A long transient puts the start on the
    orbit: next to the bifurcation the motion settles slowly.)"""
    lowest = []
    for omega in omegas:
        raw, cls, _ = run(omega, F, EPS, transient=3000)
        assert cls.code[0] == "2-2-0-2-0", cls.code[0]
        x0, v0 = raw.strobe[0, -1]
        mu = np.linalg.eigvals(reference_monodromy(omega, F, EPS, x0=x0, v0=v0, n_periods=2))
        assert np.all(np.abs(mu.imag) < 1e-9)
        lowest.append(mu.real.min())
    (w0, w1), (m0, m1) = omegas, lowest
    return w0 + (-1.0 - m0) * (w1 - w0) / (m1 - m0)


@pytest.fixture(scope="module")
def period_doubling_sweep():
    return sweep(Axis("omega", 0.78, 0.808, 8), fixed={"F": F, "eps": EPS},
                 bifurcation_tol=1e-5)


def test_a_period_doubling_is_located_where_the_independent_multiplier_reaches_minus_one(
        period_doubling_sweep):
    found = [b for b in period_doubling_sweep.bifurcations if b.code_before == "2-2-0-2-0"]
    assert len(found) == 1
    b = found[0]
    assert b.kind == "period-doubling" and b.code_after == "4-4-0-4-0"
    assert b.width <= 1e-5
    expected = reference_crossing_of_minus_one((0.8010, 0.8012))  # 0.80133
    # both interpolate μ linearly near −1; the kernel and the reference agree on μ to 1e-5
    assert abs(b.param - expected) < 3e-5, (b.param, expected)


def test_the_bifurcations_are_saved_and_read_back_and_printed(period_doubling_sweep, tmp_path):
    period_doubling_sweep.save(tmp_path / "s.h5")
    again = SweepResult.load(tmp_path / "s.h5")
    assert again.bifurcations == period_doubling_sweep.bifurcations
    text = table(again.bifurcations, "omega")
    assert "period-doubling" in text and "2-2-0-2-0 → 4-4-0-4-0" in text


def test_labels_run_a_to_z_then_aa():
    assert [label_of(i) for i in (0, 1, 25, 26, 27)] == ["A", "B", "Z", "AA", "AB"]


def test_a_sweep_without_a_change_of_code_has_no_bifurcation():
    s = sweep(Axis("omega", 0.56, 0.6, 4), fixed={"F": 0.1, "eps": 0.25}, transient=200,
              record=64)
    assert set(s.code) == {"1-1-1-1-1"} and s.bifurcations == []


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
    assert r.code == "1-3-0-1-0"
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
    assert r.min_distance["r"] < 1e-3  # this point is next to a grazing of Dd


def test_a_grazing_is_located_where_its_indicator_reaches_zero_and_named_with_its_line():
    s = sweep(Axis("omega", 0.2, 0.25, 21), fixed={"F": 0.13, "eps": EPS})
    graze = [b for b in s.bifurcations if b.code_before == "1-3-0-1-0"]
    assert len(graze) == 1 and graze[0].kind == "grazing" and graze[0].line == "Dd"
    # where the indicator of the two last points before the change extrapolates to zero
    before = [i for i, c in enumerate(s.code) if c == "1-3-0-1-0"][-2:]
    (w0, w1), (d0, d1) = s.values[before], s.sections["r"]["min_distance"][before]
    zero = w1 - d1 * (w1 - w0) / (d1 - d0)
    assert abs(graze[0].param - zero) < 1e-4, (graze[0].param, zero)
