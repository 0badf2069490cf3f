"""Maps in stages (analysis.stages): a point that has settled on a periodic orbit, confirmed
by Newton shooting, stops early and is classified from its orbit; the others run the whole
transient and record. Checked against the fixed run of the same points."""

import h5py
import numpy as np
import pytest
from reference_codes import reference_code

from taichi_gear.analysis.runner import run_classified
from taichi_gear.analysis.stages import run_staged, stage_ends
from taichi_gear.axes import Axis
from taichi_gear.engine.launch import point_array
from taichi_gear.jobs.maps import MapResult, behaviour_map
from taichi_gear.params import ModelParams, Numerics

PARAMS = ModelParams(1.0, 0.13, 0.25)
#: ω of a period-1 orbit (2.0), the period-6 orbit past the period-3 orbit's doubling
#: (1.745), a period-2 orbit (1.2) and chaos (1.0) at F = 0.13, ε = 0.25 (points of the
#: README's sweep; the reference's codes at 1.745 and 1.0 are in
#: tests/data/code_reference.json).
OMEGAS = np.array([2.0, 1.745, 1.2, 1.0])


@pytest.fixture(scope="module")
def both():
    points = point_array(OMEGAS, 0.13, 0.25, 1.0, 0.0)
    numerics = Numerics()
    return (run_staged(points, PARAMS, numerics),
            run_classified(points, PARAMS, numerics, max_hits=0))


def test_settled_points_stop_at_a_stage_with_the_fixed_runs_code_tle_and_end_state(both):
    """A periodic point that settled gets its code, TLE and multipliers from its orbit:
    the fixed run's, to the fixed run's own accuracy (its strobe points repeat within
    period_tol), and the end state is the orbit's point where the fixed run ends."""
    staged, fixed = both
    periodic = fixed.classification.kind == 0
    assert periodic[:3].all() and staged.settled[:3].all()
    assert set(staged.periods_run[:3]) <= set(stage_ends(Numerics()))
    np.testing.assert_array_equal(staged.classification.code[:3], fixed.classification.code[:3])
    np.testing.assert_allclose(staged.classification.tle[:3], fixed.classification.tle[:3],
                               rtol=1e-4)
    np.testing.assert_allclose(staged.raw.final_state[:3], fixed.raw.final_state[:3],
                               atol=1e-5)
    np.testing.assert_allclose(np.abs(staged.classification.floquet[:3]),
                               np.abs(fixed.classification.floquet[:3]), rtol=1e-3)


def test_a_chaotic_point_runs_the_whole_transient_and_record(both):
    staged, fixed = both
    assert reference_code("omega 1.0, F 0.13") == "aperiodic"  # the reference's own run
    assert fixed.classification.code[3] == "chaos"
    assert not staged.settled[3] and staged.periods_run[3] == 600
    assert staged.classification.code[3] == "chaos"


def test_a_fixed_transient_map_is_the_runner_bit_for_bit_and_a_staged_map_agrees():
    x, y = Axis("omega", 1.0, 2.0, 6), Axis("F", 0.1, 0.16, 3)
    numerics = Numerics(transient=300)
    fixed = behaviour_map(x, y, fixed={"eps": 0.25}, numerics=numerics, fixed_transient=True)
    w, F = np.meshgrid(x.values, y.values)
    alone = run_classified(point_array(w.ravel(), F.ravel(), 0.25, 1.0, 0.0), PARAMS,
                           numerics, max_hits=0)
    np.testing.assert_array_equal(fixed.codes().ravel(), alone.classification.code)
    np.testing.assert_array_equal(fixed.tle.ravel(), alone.classification.tle)
    assert (fixed.periods_run == 400).all() and (fixed.settled == 0).all()
    staged = behaviour_map(x, y, fixed={"eps": 0.25}, numerics=numerics)
    assert staged.settled.any() and (staged.periods_run[staged.settled == 1] < 400).all()
    assert np.mean(staged.codes() == fixed.codes()) >= 0.9
    settled = staged.settled == 1
    np.testing.assert_array_equal(staged.codes()[settled], fixed.codes()[settled])


def test_plot_shows_the_periods_run(tmp_path, capsys):
    from cli.main import main

    out = tmp_path / "m.h5"
    assert main(["map", "--x", "omega:1.6:2.0:4", "--y", "F:0.1:0.13:2", "--transient", "300",
                 "--out", str(out)]) == 0
    assert main(["plot", str(out), "--show", "periods", "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 0
    assert main(["plot", str(out), "--show", "nothing"]) == 2
    assert "--show must be one of figure, periods" in capsys.readouterr().err


@pytest.mark.parametrize("omega, F, name", [(1.9458646616541353, 0.13076923076923078,
                                             "stages, slow at omega 1.946"),
                                            (1.1879699248120301, 0.02180602006688963,
                                             "stages, slow at omega 1.188")])
def test_a_point_still_settling_when_a_short_transient_ends_gets_its_confirmed_orbit(
        omega, F, name):
    """With 100 + 64 periods the fixed run is still settling here (unresolved); the staged
    run sees it contracting onto a stable orbit at its rate by period 64 and names it by
    that orbit: the code that the reference integrator reads after 3000 transient periods
    (tests/data/code_reference.json), and a fixed run of as many (points of the 400×300
    short map of the stages issue)."""
    code = reference_code(name)
    points = point_array(omega, F, 0.25, 1.0, 0.0)
    short = Numerics(transient=100, record=64)
    fixed = run_classified(points, PARAMS, short, max_hits=0).classification
    staged = run_staged(points, PARAMS, short)
    long = run_classified(points, PARAMS, Numerics(transient=3000), max_hits=0).classification
    assert fixed.code[0] == "unresolved" and long.code[0] == code
    assert staged.settled[0] and staged.classification.code[0] == code


def test_a_staged_sweep_without_following_records_its_settled_points_orbits():
    """A --no-follow sweep in stages: each settled point's record is a run from its orbit's
    strobe point, so its strobe points, crossings, code and TLE are those of the fixed
    sweep, to the fixed run's own accuracy."""
    from taichi_gear.jobs.sweep import sweep

    axis = Axis("omega", 1.7, 2.0, 4)
    kwargs = {"fixed": {"F": 0.13, "eps": 0.25}, "follow": False, "bifurcations": False}
    fixed = sweep(axis, fixed_transient=True, **kwargs)
    staged = sweep(axis, **kwargs)
    assert list(staged.code) == list(fixed.code)
    periodic = fixed.kind == 0  # ω = 1.7 is chaotic: it runs every period, both ways
    assert periodic.sum() == 3
    np.testing.assert_allclose(staged.strobe[periodic], fixed.strobe[periodic], atol=1e-5)
    np.testing.assert_allclose(staged.tle[periodic], fixed.tle[periodic], rtol=1e-4)
    for s in "pqrs":
        np.testing.assert_array_equal(staged.sections[s]["count"], fixed.sections[s]["count"])


# ---------------------------------------------------------------- interruption and --resume

#: A map of two tiles whose points settle at every stage (32, 64, 128 of 200 periods).
RESUME_AXES = (Axis("omega", 0.6, 2.0, 8), Axis("F", 0.05, 0.2, 4))
RESUME_NUMERICS = Numerics(transient=200, record=64)


def _map_file(path, **kwargs):
    behaviour_map(*RESUME_AXES, numerics=RESUME_NUMERICS, tile_points=16, out=path, **kwargs)
    return MapResult.load(path)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    return _map_file(tmp_path_factory.mktemp("whole") / "whole.h5")


def _same_maps(a, b) -> None:
    assert a.complete and b.complete and a.code_table == b.code_table
    for name in ("code_index", "n", "kind", "tle", "zero_one", "floquet", "end_state",
                 "strobe_box", "visits", "periods_run", "settled", "tile_done"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("stop_at", [3, 6, 8])
def test_a_map_interrupted_in_its_stages_resumes_to_the_same_map_computing_no_stage_twice(
        tmp_path, monkeypatch, uninterrupted, stop_at):
    """Ctrl-C during a tile's stage (the stop_at-th launch of the map: in tile 0 after two
    stages, in tile 1 at its first or its third) keeps the finished tiles and the finished
    stages of that tile; --resume goes on from there. The map is the uninterrupted one bit
    for bit, and the launches of both runs together integrate exactly the point-periods of
    one uninterrupted run: no stage ran twice."""
    from taichi_gear.analysis import stages

    launched, work = [], []

    def counted(points, params, numerics, max_hits=0, **options):
        launched.append(1)
        if len(launched) == stop_at:  # in the first run only
            raise KeyboardInterrupt
        work.append(points.shape[0] * (numerics.transient + numerics.record))
        return run_classified(points, params, numerics, max_hits=max_hits, **options)

    monkeypatch.setattr(stages, "run_classified", counted)
    path = tmp_path / "m.h5"
    with pytest.raises(KeyboardInterrupt):
        _map_file(path)
    cut = MapResult.load(path)
    assert not cut.complete and cut.tile_done.tolist() == ([0, 0] if stop_at < 5 else [1, 0])
    resumed = _map_file(path, resume=True)
    _same_maps(resumed, uninterrupted)
    with h5py.File(path) as f:
        assert "stage_progress" not in f
    whole = sum(work)
    work.clear()
    behaviour_map(*RESUME_AXES, numerics=RESUME_NUMERICS, tile_points=16)
    assert whole == sum(work)


def test_a_fixed_transient_map_resumes_after_its_finished_tiles(tmp_path):
    path, reference = tmp_path / "m.h5", tmp_path / "ref.h5"

    def stop_after_first_tile(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _map_file(path, fixed_transient=True, progress=stop_after_first_tile)
    assert MapResult.load(path).tile_done.tolist() == [1, 0]
    _same_maps(_map_file(path, fixed_transient=True, resume=True),
               _map_file(reference, fixed_transient=True))


def test_map_resume_refuses_a_complete_file_another_runs_file_and_a_foreign_one(
        tmp_path, capsys, uninterrupted):
    from cli.main import main

    args = ["map", "--x", "omega:0.6:2.0:8", "--y", "F:0.05:0.2:4", "--transient", "200",
            "--record", "64", "--tile-points", "16", "--resume", "--out"]
    path = tmp_path / "m.h5"

    def stop_after_first_tile(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _map_file(path, progress=stop_after_first_tile)
    foreign = tmp_path / "foreign.h5"
    foreign.write_bytes(b"not a map")
    complete = tmp_path / "complete.h5"
    _map_file(complete)
    for out, extra, words in [
            (complete, [], "is complete: nothing to resume"),
            (path, ["--eps", "0.3"], "was written by another run (eps = "),
            (path, ["--transient", "300"], "was written by another run (transient = "),
            (foreign, [], "exists and is not a taichi_gear file: not overwritten")]:
        assert main([*args, str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err and err.count("\n") == 1
    assert foreign.read_bytes() == b"not a map"
    assert not MapResult.load(path).complete  # untouched by the refused runs


def test_a_resumed_map_file_has_the_size_of_an_uninterrupted_one(tmp_path, monkeypatch):
    """An interrupt in a tile's stages stores their progress (every point's records) in
    the file; once resumed to the end, the file is rewritten without the space they held
    (HDF5 does not give it back), dataset for dataset the same."""
    from taichi_gear.analysis import stages

    launched = []

    def stop_at_third(points, params, numerics, max_hits=0, **options):
        launched.append(1)
        if len(launched) == 3:
            raise KeyboardInterrupt
        return run_classified(points, params, numerics, max_hits=max_hits, **options)

    path, whole = tmp_path / "m.h5", tmp_path / "whole.h5"
    with monkeypatch.context() as patch:
        patch.setattr(stages, "run_classified", stop_at_third)
        with pytest.raises(KeyboardInterrupt):
            _map_file(path)
    with h5py.File(path) as f:
        assert "stage_progress" in f
    resumed = _map_file(path, resume=True)
    _same_maps(resumed, _map_file(whole))
    assert path.stat().st_size <= 1.02 * whole.stat().st_size
    with h5py.File(path) as a, h5py.File(whole) as b:
        names = []
        b.visit(names.append)
        for name in names:
            if isinstance(b[name], h5py.Dataset):
                np.testing.assert_array_equal(a[name][()], b[name][()], err_msg=name)
                assert [[s.name for s in d.values()] for d in a[name].dims] == \
                    [[s.name for s in d.values()] for d in b[name].dims], name


#: A map run (of _map_file's) that stops for good after its first tile, in a child process.
KILLED_MAP = """
import sys, time
from taichi_gear.axes import Axis
from taichi_gear.jobs.maps import behaviour_map
from taichi_gear.params import Numerics

RESUME_AXES = (Axis("omega", 0.6, 2.0, 8), Axis("F", 0.05, 0.2, 4))  # as in the test
RESUME_NUMERICS = Numerics(transient=200, record=64)

def first_tile_done(done, total):
    print("tile", flush=True)
    time.sleep(600)

behaviour_map(*RESUME_AXES, numerics=RESUME_NUMERICS, tile_points=16, out=sys.argv[1],
              progress=first_tile_done)
"""


def test_a_map_killed_by_sigkill_resumes_from_its_finished_tiles(tmp_path, uninterrupted):
    """SIGKILL leaves the map file at --out (written in place) with its flushed tiles, a
    file that opens and says it is not complete: --resume goes on from those (tile 0 is
    not computed again), the map is the uninterrupted one bit for bit, and nothing else is
    left beside it."""
    import signal
    import subprocess
    import sys

    path = tmp_path / "m.h5"
    child = subprocess.Popen([sys.executable, "-c", KILLED_MAP, str(path)],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "tile"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    cut = MapResult.load(path)
    assert not cut.complete and cut.tile_done.tolist() == [1, 0]
    assert not list(tmp_path.glob("*.part"))  # the file itself is the run's record
    reported, seen = [], []

    def look(done, total):  # as the explorer does: the file shows each tile as it comes
        reported.append(done)
        seen.append(MapResult.load(path).tile_done.tolist())

    resumed = _map_file(path, resume=True, progress=look)
    _same_maps(resumed, uninterrupted)
    assert reported == [32]  # one tile computed, and the map whole after it
    assert seen == [[1, 1]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.h5"]
