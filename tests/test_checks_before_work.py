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


def test_a_batch_sweep_with_such_a_width_is_refused_before_any_job_runs(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(f'''
[[job]]
name = "t"
kind = "trajectory"
out = "{tmp_path / 't.h5'}"
omega = 1.0
F = 0.1
eps = 0.25
[[job]]
name = "s"
kind = "sweep"
out = "{tmp_path / 's.h5'}"
param = "omega"
start = 1.0
stop = 2.0
num = 3
bifurcation_tol = 2.0
''')
    assert main(["batch", str(spec)]) == 2
    _one_error(capsys, "job 2 ('s'): key 'bifurcation_tol'", "smaller than the sweep's span")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml"]


def test_a_benchmark_larger_than_memory_is_refused_with_its_estimate(capsys):
    started = time.monotonic()
    assert main(["bench", "--size", "100000"]) == 2
    _one_error(capsys, "the 100000×100000 benchmark map needs about", "GiB of memory")
    assert main(["bench", "--size", "2000", "--max-memory", "0.5"]) == 2
    _one_error(capsys, "more than 0.5 GiB (the --max-memory limit)")
    assert time.monotonic() - started < 5
