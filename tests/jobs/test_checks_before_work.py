"""Every option is checked before any work: a bad value gets its one-line error at once,
not after the run it would have spoilt."""

import time

from cli.main import main


def _one_error(capsys, *words):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    for word in words:
        assert word in err, (word, err)


def test_a_bifurcation_width_not_smaller_than_the_sweeps_span_is_refused_at_once(
        tmp_path, capsys):
    started = time.monotonic()
    assert main(["sweep", "--param", "F", "--start", "0.2", "--stop", "0.02", "--num",
                 "3000", "--bifurcation-tol", "0.5", "--out", str(tmp_path / "s.h5")]) == 2
    _one_error(capsys, "bifurcation_tol must be smaller than the sweep's span",
               "|stop - start| = 0.18", "got 0.5")
    assert time.monotonic() - started < 5 and not list(tmp_path.iterdir())


#: A trajectory job that needs about 3 GiB for its record, and one that needs little.
BIG_TRAJECTORY = "record = 100000000\nmax_hits = 100\n"


def _spec(tmp_path, trajectory_keys: str = "", sweep_keys: str | None = None):
    """A batch spec of a trajectory job (with ``trajectory_keys``) and, given its keys, a
    sweep job along ω."""
    text = (f'[[job]]\nname = "t"\nkind = "trajectory"\nout = "{tmp_path / "t.h5"}"\n'
            f"omega = 1.0\nF = 0.13\neps = 0.25\n{trajectory_keys}")
    if sweep_keys is not None:
        text += (f'[[job]]\nname = "s"\nkind = "sweep"\nout = "{tmp_path / "s.h5"}"\n'
                 f'param = "omega"\nstart = 1.0\nstop = 2.0\nnum = 3\n{sweep_keys}')
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    return spec


def test_a_batch_sweep_with_such_a_width_is_refused_before_any_job_runs(tmp_path, capsys):
    assert main(["batch", str(_spec(tmp_path, sweep_keys="bifurcation_tol = 2.0\n"))]) == 2
    _one_error(capsys, "job 2 ('s'): key 'bifurcation_tol'", "smaller than the sweep's span")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]


def test_a_batch_trajectory_too_large_for_memory_is_refused_before_any_job(tmp_path, capsys):
    assert main(["batch", str(_spec(tmp_path, BIG_TRAJECTORY)), "--max-memory", "1"]) == 2
    _one_error(capsys, "job 1 ('t'): a trajectory of 100,000,000 recorded periods needs "
               "about")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]


def test_a_benchmark_larger_than_memory_is_refused_with_its_estimate(capsys):
    started = time.monotonic()
    assert main(["bench", "--size", "100000"]) == 2
    _one_error(capsys, "the 100000×100000 benchmark map needs about", "GiB of memory")
    assert main(["bench", "--size", "2000", "--max-memory", "0.5"]) == 2
    _one_error(capsys, "more than 0.5 GiB (the --max-memory limit)")
    assert time.monotonic() - started < 5
