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
