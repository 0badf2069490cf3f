"""A sweep's direction (from --start to --stop) and its progress, which counts the points
asked for and never goes back.

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""

import pytest
from cli_helpers import SHORT, one_error, run_cli

# ---------------------------------------------------------------- 5. sweep direction


def test_a_sweep_from_high_to_low_follows_down_without_being_told(tmp_path, capsys):
    out = tmp_path / "s.h5"
    code, stdout, _ = run_cli(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.05",
                               "--num", "4", "--out", str(out)] + SHORT, capsys)
    assert code == 0 and "followed down" in stdout


def test_a_direction_against_start_and_stop_is_an_error(tmp_path, capsys):
    code, stdout, err = run_cli(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.05",
                                 "--num", "4", "--direction", "up",
                                 "--out", str(tmp_path / "s.h5")] + SHORT, capsys)
    one_error(code, stdout, err, "direction 'up' contradicts start 0.2 > stop 0.05")
    assert not (tmp_path / "s.h5").exists()


# ---------------------------------------------------------------- 7. sweep progress


@pytest.mark.parametrize("num, follow", [(10, True), (23, True), (10, False)])
def test_sweep_progress_counts_the_points_asked_for_and_never_goes_back(num, follow):
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.sweep import sweep
    from taichi_gear.params import Numerics

    calls = []
    sweep(Axis("F", 0.2, 0.02, num), fixed={"omega": 1.5}, follow=follow, chunks=4,
          numerics=Numerics(transient=100, record=64), progress=lambda d, t: calls.append((d, t)))
    assert calls and {t for _, t in calls} == {num}
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == num
