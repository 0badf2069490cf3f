"""A trajectory's long record runs as several launches, as its long transient does: it
shows progress, answers Ctrl-C between launches, and gives the record of one launch."""

import numpy as np
import pytest
from reference_codes import reference_code

from taichi_gear.jobs import trajectories
from taichi_gear.params import ModelParams, Numerics

#: A period-1 orbit and a chaotic attractor: their codes from the reference integrator
#: (tests/data/code_reference.json), where (1.0, 0.13) has no period up to 16.
POINTS = {"period-1": ModelParams(omega=0.6, F=0.1, eps=0.25),
          "chaos": ModelParams(omega=1.0, F=0.13, eps=0.25)}


@pytest.mark.parametrize("max_hits", [4096, 300])
@pytest.mark.parametrize("name", sorted(POINTS))
def test_a_record_cut_into_launches_is_the_record_of_one_launch(name, max_hits, monkeypatch):
    """Strobe points, crossings and their periods, counts, code, tangent maps, extremes
    and grazing distances are those of one launch, bit for bit (each launch starts where
    the last ended, at t = mT), the first max_hits crossings kept and the buffer said
    full as one launch says it; the TLE differs only by the fresh tangent vector of each
    launch (6 launches of about 117 periods here: 0.5% with RK4, 1.3% with the exact
    integrator at the chaotic point, whose TLE itself moves by 3–6% from one 700-period
    window to the next)."""
    params = POINTS[name]
    numerics = Numerics(transient=100, record=700, max_hits=max_hits)
    whole = trajectories.run_trajectory(params, numerics)
    monkeypatch.setattr(trajectories, "CHUNK_STEPS", 130 * numerics.steps_for(params.omega))
    assert len(trajectories.record_parts(700, 130, numerics)) == 6
    calls = []
    cut = trajectories.run_trajectory(params, numerics, progress=lambda d, t: calls.append(d))
    assert len(calls) == 6 and calls[-1] == 800 and calls == sorted(calls)
    assert cut.code == whole.code and cut.n == whole.n and cut.status == whole.status
    assert cut.status_text == ("section_buffer_full" if max_hits == 300 else "ok")
    np.testing.assert_array_equal(cut.strobe, whole.strobe)
    for line in cut.sections:
        assert cut.n_crossings[line] == whole.n_crossings[line]
        for key in ("t", "phase", "v", "direction"):
            np.testing.assert_array_equal(cut.sections[line][key], whole.sections[line][key])
    np.testing.assert_array_equal(cut.floquet, whole.floquet)
    assert cut.extremes == whole.extremes
    np.testing.assert_array_equal(list(cut.min_distance.values()),
                                  list(whole.min_distance.values()))
    np.testing.assert_array_equal(cut.history["x"], whole.history["x"])
    assert cut.tle == pytest.approx(whole.tle, rel=2e-2)
    assert cut.contact_damping == pytest.approx(whole.contact_damping, rel=1e-12)
    expected = {"period-1": reference_code("omega 0.6, F 0.1"),
                "chaos": "chaos"}[name]
    assert reference_code("omega 1.0, F 0.13") == "aperiodic"
    assert cut.code == expected


def test_a_record_too_large_for_memory_is_refused_at_once_with_its_estimate(capsys):
    from cli.main import main

    assert main(["trajectory", "--omega", "1", "--F", "0.13", "--eps", "0.25", "--record",
                 "100000000", "--max-memory", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "a trajectory of 100,000,000 recorded periods needs about" in err
    assert "(the --max-memory limit)" in err


def test_max_hits_sets_the_crossings_a_trajectory_keeps(tmp_path, capsys):
    from cli.main import main

    out = tmp_path / "t.h5"
    args = ["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25", "--transient",
            "20", "--record", "300", "--out", str(out)]
    assert main([*args, "--max-hits", "100"]) == 0
    assert "[section_buffer_full]" in capsys.readouterr().out
    loaded = trajectories.TrajectoryResult.load(out)
    assert len(loaded.sections["p"]["t"]) == 100 and loaded.n_crossings["p"] == 600  # both ways
    assert main([*args, "--max-hits", "600"]) == 0
    assert "section_buffer_full" not in capsys.readouterr().out
    assert main([*args, "--max-hits", "0"]) == 2
    assert "max_hits must be >= 1, got 0" in capsys.readouterr().err


@pytest.mark.skipif(__import__("sys").platform == "win32", reason="POSIX signals")
def test_ctrl_c_stops_a_long_record_between_launches(tmp_path):
    from test_long_trajectories import _interrupt_after_first_progress

    out = tmp_path / "t.h5"
    code, err, seconds = _interrupt_after_first_progress(
        ["trajectory", "--omega", "1", "--F", "0.13", "--eps", "0.25", "--transient", "10",
         "--record", "3000000", "--out", str(out)], "trajectory")
    assert code == 130 and "interrupted" in err and "Traceback" not in err
    assert seconds < 10 and not out.exists()

