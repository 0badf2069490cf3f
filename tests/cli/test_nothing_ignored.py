"""Options that a run would ignore are refused before any work, with one line naming the
option; checks that need only the options come before the map, not after it.

(From the third new-user review, items 4 and 5: each of these ran before and said
nothing, or refused only once the map was computed.)"""

import time

import pytest
from cli_helpers import SHORT, one_error, run_cli

BASIN = ["map", "--x", "x0:-1:1:8", "--y", "v0:-1:1:8", *SHORT]
PLANE = ["map", "--x", "omega:1.9:2.0:3", "--y", "F:0.1:0.12:3", *SHORT]


@pytest.mark.parametrize("args, words", [
    ([*BASIN, "--curves"], ["--curves: this is a map over the initial state (x0, v0)",
                            "bifurcation curves need a plane of two of omega, F, eps"]),
    (["map", "--x", "omega:1.9:2.0:3", "--y", "F:0.1:0.1:1", *SHORT, "--curves"],
     ["--curves: this is a 3×1 map", "at least 2 points along each axis"]),
    ([*BASIN, "--x0", "0.5"], ["x0 is an axis of the map, so --x0 0.5 would be ignored"]),
    (["map", "--x", "omega:1.9:2.0:3", "--y", "v0:-1:1:3", *SHORT, "--v0", "0.2"],
     ["v0 is an axis of the map, so --v0 0.2 would be ignored"]),
    ([*PLANE, "--safe", "back"], ["--safe 'back' applies to a basin (axes x0 and v0)",
                                  "omega × F"]),
    (["sweep", "--param", "omega", "--start", "1.9", "--stop", "2.0", "--num", "3", *SHORT,
      "--fixed-transient"], [("fixed_transient (--fixed-transient) applies to a sweep whose "
                             "points start afresh"), "--no-follow"]),
    (["tables", "--preset", "paper", "--gear", "examples/paper_gear.toml"],
     ["give a preset or a gear file, not both"]),
], ids=["basin-curves", "one-row-curves", "x0-axis-and-x0", "v0-axis-and-v0",
        "safe-off-a-basin", "fixed-transient-followed", "preset-and-gear"])
def test_an_option_the_run_would_ignore_is_refused_before_any_work(args, words, tmp_path,
                                                                   capsys):
    out = tmp_path / "x.h5"
    started = time.monotonic()
    code, stdout, err = run_cli([*args, "--out", str(out)], capsys)
    one_error(code, stdout, err, *words)
    assert time.monotonic() - started < 10 and not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_the_same_options_in_a_batch_job_are_refused_when_the_spec_is_read(tmp_path):
    from taichi_gear.jobs.batch_spec import SpecError, load_spec

    spec = tmp_path / "b.toml"
    for job, words in [
            ('kind = "map"\nx = "x0:-1:1:4"\ny = "v0:-1:1:4"\nx0 = 0.5\n', "--x0 0.5 would"),
            ('kind = "map"\nx = "omega:1:2:4"\ny = "F:0.1:0.2:4"\nsafe = "back"\n',
             "applies to a basin"),
            ('kind = "map"\nx = "x0:-1:1:4"\ny = "v0:-1:1:4"\ncurves = true\n',
             "map over the initial state"),
            (('kind = "sweep"\nparam = "omega"\nstart = 1.0\nstop = 2.0\nnum = 4\n'
             'fixed_transient = true\n'), "a followed sweep runs every point's whole")]:
        spec.write_text(f'[[job]]\nout = "{tmp_path / "x.h5"}"\n{job}')
        with pytest.raises(SpecError, match=words):
            load_spec(spec)


def test_the_start_state_and_safe_states_a_run_uses_are_still_taken(tmp_path, capsys):
    """What is refused above is only what would be ignored: --x0 on a plane of
    parameters, --safe on a basin and --fixed-transient with --no-follow run."""
    for args in ([*PLANE[:4], "F:0.1:0.1:1", *SHORT, "--x0", "0.5"],
                 [*BASIN[:2], "x0:-1:1:3", "--y", "v0:-1:1:3", *SHORT, "--safe", "back"],
                 ["sweep", "--param", "omega", "--start", "1.9", "--stop", "2.0", "--num",
                  "2", *SHORT, "--fixed-transient", "--no-follow"]):
        out = tmp_path / "ok.h5"
        code, _stdout, err = run_cli([*args, "--out", str(out)], capsys)
        assert code == 0 and out.exists(), (args, err)
        out.unlink()
