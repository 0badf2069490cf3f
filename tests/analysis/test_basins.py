"""Maps over the initial state (issue "Basins of attraction", first step): x0 and v0 as map
axes, each cell started from its own state; checked against the independent reference
integrator (tests/reference.py: scipy DOP853 with located events) at the bistable point
(ω, F, ε) = (2.0, 0.1, 0.2)."""

import numpy as np
import pytest
from make_code_reference import code_from_records
from reference import reference_orbit
from reference_codes import bistable_codes

from taichi_gear.analysis.runner import run_classified
from taichi_gear.axes import Axis
from taichi_gear.engine.launch import point_array
from taichi_gear.jobs.maps import MapResult, behaviour_map
from taichi_gear.params import ModelParams, Numerics, ParameterError

POINT = {"omega": 2.0, "F": 0.1, "eps": 0.2}
#: Short numerics for the tests that compare the map with its own runner (the basin
#: fixture runs the defaults, 500 + 100 periods: its cells must have settled).
NUMERICS = Numerics(transient=100, record=64)


@pytest.fixture(scope="module")
def basin(tmp_path_factory):
    """A 4×4 map over (x0, v0) in [-1.5, 1.5]² at the bistable point, from the CLI, at the
    default numerics."""
    from cli.main import main

    folder = tmp_path_factory.mktemp("basin")
    path = folder / "basin.h5"
    assert main(["map", "--x", "x0:-1.5:1.5:4", "--y", "v0:-1.5:1.5:4", "--omega", "2",
                 "--F", "0.1", "--eps", "0.2", "--out", str(path), "--plot", str(folder / "basin.png")]) == 0
    return path


def test_each_cell_of_a_basin_ends_where_the_reference_from_its_start_ends(basin):
    """The end state of a cell of each of the two attractors (the period-1 and the
    period-3 orbit) is the reference's end state from the same start after the same
    periods: both have settled on the attractor's orbit, at the same point of it."""
    result = MapResult.load(basin)
    codes = result.codes()
    assert bistable_codes() <= set(codes.ravel())  # bistable: the reference's two appear
    periods = result.numerics.transient + result.numerics.record
    for code in sorted(bistable_codes()):
        i, j = (int(k[0]) for k in np.nonzero(codes == code))
        x0, v0 = result.x.values[j], result.y.values[i]
        theirs = reference_orbit(**POINT, x0=x0, v0=v0, n_periods=periods)["strobe"][-1]
        np.testing.assert_allclose(result.end_state[i, j], theirs, atol=1e-6,
                                   err_msg=f"{code} from ({x0}, {v0})")


def test_a_basin_file_names_its_state_axes_for_xarray_and_the_figure(basin):
    xr = pytest.importorskip("xarray")
    data = xr.open_dataset(basin, engine="h5netcdf")
    assert data["code"].dims == ("v0", "x0")
    np.testing.assert_allclose(data["x0"].values, np.linspace(-1.5, 1.5, 4))
    result = MapResult.load(basin)
    assert (result.params.omega, result.params.F, result.params.eps) == (2.0, 0.1, 0.2)
    import matplotlib

    matplotlib.use("Agg")
    fig = result.plot()
    assert fig.axes[0].get_xlabel() == "$x_0$" and fig.axes[0].get_ylabel() == "$v_0$"
    assert "\\omega$ = 2, $F$ = 0.1" in fig._suptitle.get_text()
    assert (basin.parent / "basin.png").stat().st_size > 0


def test_a_map_along_one_state_axis_starts_from_the_other_coordinate_given():
    """On an x0 × F map, v0 comes from --v0 (the numerics' v0): each cell is the run from
    (x0, v0) of the library's own runner at those parameters."""
    from taichi_gear.analysis.runner import run_classified
    from taichi_gear.engine.launch import point_array
    from taichi_gear.params import ModelParams

    numerics = NUMERICS.replace(v0=0.3)
    result = behaviour_map(Axis("x0", -1.0, 1.0, 3), Axis("F", 0.08, 0.12, 2),
                           fixed={"omega": 2.0, "eps": 0.2}, numerics=numerics)
    x0, F = np.meshgrid(result.x.values, result.y.values)
    alone = run_classified(point_array(2.0, F.ravel(), 0.2, x0.ravel(), 0.3),
                           ModelParams(**POINT), numerics, max_hits=0)
    np.testing.assert_array_equal(result.codes().ravel(), alone.classification.code)
    np.testing.assert_array_equal(result.end_state.reshape(-1, 2), alone.raw.final_state)


def test_bad_state_axes_get_one_error_line_and_no_file(tmp_path, capsys, basin):
    from cli.main import main

    out = tmp_path / "m.h5"
    cases = [
        (["--x", "x0:-1:1:4", "--y", "x0:-1:1:4"], "two axes"),
        (["--x", "x0:-1:1:4", "--y", "v0:-1:1:4", "--ics", "4"], "--ics must be 1"),
        (["--x", "x0:1:1:4", "--y", "v0:-1:1:4"], "start and stop are equal"),
        (["--x", "x0:-1:inf:4", "--y", "v0:-1:1:4"], "must be finite"),
        (["--x", "x0:-1:1:4", "--y", "v0:-1:1:4", "--omega", "2", "--x0", "nan"], "x0"),
        (["--x", "omega:1:2:4", "--y", "v0:-1:1:4", "--omega", "2"], "omega is an axis"),
    ]
    for args, words in cases:
        code = main(["map", *args, "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("error: "), (args, err)
        assert words in err[0], (args, err)
        assert not out.exists()
    before = basin.read_bytes()
    assert main(["curves", str(basin)]) == 2
    assert "initial state" in capsys.readouterr().err and basin.read_bytes() == before
    from taichi_gear.jobs.sweep import sweep

    with pytest.raises(ParameterError, match="a sweep runs along one of omega, F, eps"):
        sweep(Axis("x0", 0.0, 1.0, 3), fixed=POINT, numerics=NUMERICS)


def test_a_batch_map_job_takes_state_axes(tmp_path, basin):
    from cli.main import main

    spec = tmp_path / "spec.toml"
    spec.write_text(f'[[job]]\nname = "basin"\nkind = "map"\nout = "{tmp_path / "b.h5"}"\n'
                    'x = "x0:-1.5:1.5:4"\ny = "v0:-1.5:1.5:4"\nomega = 2.0\nF = 0.1\n'
                    'eps = 0.2\n')
    assert main(["batch", str(spec)]) == 0
    ours, theirs = MapResult.load(tmp_path / "b.h5"), MapResult.load(basin)
    np.testing.assert_array_equal(ours.codes(), theirs.codes())
    np.testing.assert_array_equal(ours.end_state, theirs.end_state)
    np.testing.assert_array_equal(ours.basin.label, theirs.basin.label)
    np.testing.assert_array_equal(ours.basin.attractors.fraction,
                                  theirs.basin.attractors.fraction)


def test_the_explorer_inspects_a_basin_cell_from_its_own_initial_state(basin):
    pytest.importorskip("bokeh")
    from taichi_gear.explore import session

    source = session.open_source(basin)
    point = session.point_of(source, 0.5, -1.5)
    assert point.params == POINT and point.start == (0.5, -1.5)
    with pytest.raises(session.RequestError, match="is an initial state"):
        session.line_of(source, "row", 0.5, -1.5)


# ---------------------------------------------------------------- attractors and measures

from taichi_gear.analysis.basins import basin_entropy


def test_basin_entropy_is_the_mean_gibbs_entropy_of_the_boxes():
    """Two boxes of 2×2 cells: one split 2:2 between two labels (S = ln 2), one of a
    single label (S = 0): S_b = ln 2 / 2, S_bb = ln 2 (Daza et al. 2016, eqs. 1–3)."""
    label = np.array([[0, 1, 1, 1],
                      [1, 0, 1, 1]])
    s_b, s_bb, boundary = basin_entropy(label, 2)
    assert boundary == 1
    np.testing.assert_allclose([s_b, s_bb], [np.log(2) / 2, np.log(2)], rtol=1e-15)
    three = np.array([[0, 1], [2, 2]])  # shares 1/4, 1/4, 1/2
    assert basin_entropy(three, 2)[1] == pytest.approx(1.5 * np.log(2))


def newton_basins(side: int) -> np.ndarray:
    """The basins of Newton's method for z³ = 1 on [-1, 1]²: a classic fractal
    boundary of three basins (each point of it is on the boundary of all three)."""
    x = np.linspace(-1.0, 1.0, side)
    z = x[None, :] + 1j * x[:, None]
    z = np.where(z == 0, 1e-9, z)
    for _ in range(60):
        z = z - (z**3 - 1) / (3 * z**2)
    roots = np.exp(2j * np.pi * np.arange(3) / 3)
    return np.argmin(np.abs(z[..., None] - roots), axis=-1)


def test_boundary_basin_entropy_tells_a_fractal_boundary_from_a_smooth_one():
    """Newton's basins for z³ = 1 have S_bb > ln 2 (Daza et al. 2016 report it above
    ln 2 for this fractal); three sectors with straight boundaries, of the same grid, have
    S_bb < ln 2; two basins can never exceed it."""
    side = 400
    fractal = basin_entropy(newton_basins(side), 5)[1]
    x = np.linspace(-1.0, 1.0, side)
    angle = np.angle(x[None, :] + 1j * x[:, None])
    sectors = np.digitize(angle, [-np.pi / 3, np.pi / 3])
    smooth = basin_entropy(sectors, 5)[1]
    assert fractal > np.log(2) > smooth


def test_cells_with_no_attractor_are_no_basin_of_their_own():
    """Unresolved cells (−1) sprinkled over one basin leave it without a boundary; over a
    straight two-basin boundary they leave S_bb as it was."""
    rng = np.random.default_rng(1)
    noise = rng.random((100, 100)) < 0.01
    one = np.where(noise, -1, 0)
    assert basin_entropy(one, 5)[1:] == (0.0, 0)
    x = np.arange(100)
    halves = np.broadcast_to(x[None, :] >= 52, (100, 100)).astype(int)  # inside a box column
    clean = basin_entropy(halves, 5)
    np.testing.assert_allclose(basin_entropy(np.where(noise, -1, halves), 5)[1], clean[1],
                               rtol=0.05)
    assert clean[2] == 20


POINT_SAME_CODE = {"omega": 0.5, "F": 0.08, "eps": 0.1}


def test_two_attractors_with_the_same_code_are_told_apart():
    """At (ω, F, ε) = (0.5, 0.08, 0.1) two stable period-1 orbits both code 1-1-0-1-0
    (found by a search over ω × F × ε with 25 initial states per point). A 5×5 basin
    names them as two attractors, each confirmed by shooting; the independent reference
    integrator returns to each one's strobe point after one period."""
    result = behaviour_map(Axis("x0", -1.5, 1.5, 5), Axis("v0", -1.5, 1.5, 5),
                           fixed=POINT_SAME_CODE)
    a = result.basin.attractors
    same = [i for i in range(len(a)) if a.code[i] == "1-1-0-1-0"]
    assert len(same) == 2 and all(a.confirmed[same])
    z = a.strobe[same, 0]
    assert np.max(np.abs(z[0] - z[1])) > 0.5
    for point in z:
        back = reference_orbit(**POINT_SAME_CODE, x0=point[0], v0=point[1], n_periods=4)
        np.testing.assert_allclose(back["strobe"][-1], point, atol=1e-6)
        # and its crossings give the same code: two orbits, one code
        assert code_from_records(back, 0.5, 0, record=4, n_max=1) == "1-1-0-1-0"
    names = a.names()
    assert names[same[0]] != names[same[1]]
    for i in same:  # each basin's cells end on its own orbit
        cells = result.basin.label == i
        assert cells.any()
        np.testing.assert_allclose(result.end_state[cells], np.broadcast_to(
            z[same.index(i)], result.end_state[cells].shape), atol=1e-5)


def test_a_basin_at_the_bistable_point_agrees_with_the_reference_integrator():
    """16×16 initial states at (2.0, 0.1, 0.2), the default numerics: the codes equal
    the independent reference's (tests/data/basin_reference.json, written by
    tests/make_basin_reference.py) in ≥ 97% of the cells, and each attractor's basin
    fraction is within 2% of the reference's share of its code; at most two starts on the
    boundary of the two basins are still settling after the default 500 + 100 periods (on
    the exact path (x0, v0) = (1.5, −0.3), unresolved, and (1.3, 0.3), in a chaotic
    transient that the map calls chaos), each 1-1-0-1-0 from a transient of 1000, as the
    reference says; at most one cell is left unidentified."""
    import json
    from pathlib import Path

    ref = json.loads((Path(__file__).parents[1] / "data" / "basin_reference.json").read_text())
    side = ref["side"]
    result = behaviour_map(Axis("x0", *ref["box"], side), Axis("v0", *ref["box"], side),
                           fixed=ref["point"])
    theirs = np.array([c["code"] for c in ref["cells"]], dtype=object).reshape(side, side)
    ours = result.codes()
    assert np.mean(ours == theirs) >= 0.97
    # starts on the basins' boundary still in a chaotic transient after the default periods
    # (its length is the trajectory's, rounding included): each reaches the reference's
    # code from a transient of 1000
    late = [(i, j) for i, j in np.argwhere(ours != theirs)
            if ours[i, j] in ("chaos", "unresolved") and theirs[i, j] != "aperiodic"]
    assert len(late) <= 2, late
    states = np.linspace(*ref["box"], side)
    p = ref["point"]
    for i, j in late:
        again = run_classified(point_array(p["omega"], p["F"], p["eps"], states[j], states[i]),
                               ModelParams(**p), Numerics(transient=1000))
        assert again.classification.code[0] == theirs[i, j], (i, j)
    a = result.basin.attractors
    expected = set(theirs.ravel()) - {"aperiodic"}
    assert expected <= set(a.code) and set(a.code) - expected <= {"chaos"}
    for code, fraction in zip(a.code, a.fraction):
        share = len(late) / side**2 if code == "chaos" else np.mean(theirs == code)
        assert abs(fraction - share) <= 0.02, code
    assert result.basin.unidentified <= 1 / side**2


def test_a_basin_file_holds_its_attractors_and_measures(basin, capsys):
    import h5py

    result = MapResult.load(basin)
    b = result.basin
    assert b is not None and b.label.shape == (4, 4)
    with h5py.File(basin) as f:
        assert f["attractor"].dims[0][0].name == "/v0"
        g = f["attractors"]
        assert set(g) >= {"code", "fraction", "strobe_x", "floquet"}
        assert g.attrs["safe_states"] == "drive"
        np.testing.assert_array_equal(g["cells"][()], np.bincount(f["attractor"][()].ravel()))
    xr = pytest.importorskip("xarray")
    group = xr.open_dataset(basin, engine="h5netcdf", group="attractors")
    assert group["fraction"].dims == ("attractor",)
    assert "basin entropy" in result.summary() and "2 attractors:" in result.summary()


def test_safe_states_pick_the_attractors_that_stay_in_them(basin):
    """The safe fraction is the share of the attractors that visit only the named states:
    at the bistable point 1-1-0-1-0 disengages but never touches the back side, 3-1-1-1-1
    does both."""
    from taichi_gear.analysis.basins import parse_safe_states, visited_states, visits_of

    assert visited_states(int(visits_of([1, 0, 1, 0]))) == ("drive", "disengaged")
    assert visited_states(int(visits_of([1, 1, 1, 1]))) == ("drive", "disengaged",
                                                             "single-back", "double-back")
    assert parse_safe_states("disengaged") == ("drive", "disengaged")
    assert parse_safe_states("back,disengaged") == ("drive", "disengaged", "single-back",
                                                     "double-back")
    with pytest.raises(ParameterError, match="unknown meshing state 'sideways'"):
        parse_safe_states("sideways")
    from taichi_gear.jobs.maps import map_basin

    result = MapResult.load(basin)
    for safe, share in ((("drive",), 0.0), (("drive", "disengaged"), None),
                        (parse_safe_states("all"), 1.0)):
        b = map_basin(result, safe)
        one = list(b.attractors.code).index("1-1-0-1-0")
        want = b.attractors.fraction[one] if share is None else share
        assert b.safe_fraction == pytest.approx(want), safe


# ---------------------------------------------------------------- basins along a parameter

from taichi_gear.jobs.basin_sweep import BasinSweep, basin_fractions

GRID = (Axis("x0", -1.5, 1.5, 5), Axis("v0", -1.5, 1.5, 5))


def test_fractions_along_F_equal_the_single_basins_at_the_same_values(tmp_path):
    """Each value's fractions are those of the basin map at that F, and an attractor
    keeps its id along F: the period-1 and period-3 orbits are continued by shooting."""
    path = tmp_path / "bf.h5"
    sweep = basin_fractions(Axis("F", 0.09, 0.11, 2), GRID, fixed={"omega": 2.0, "eps": 0.2},
                            out=path, plot=tmp_path / "bf.png")
    assert sweep.complete and (tmp_path / "bf.png").stat().st_size > 0
    title = sweep.plot()._suptitle.get_text()
    assert "exact integrator (closed form)" in title  # the figure names what ran
    for k, F in enumerate(sweep.param.values):
        alone = behaviour_map(*GRID, fixed={"omega": 2.0, "F": float(F), "eps": 0.2}).basin
        for i, code in enumerate(alone.attractors.code):
            g = list(sweep.code[k]).index(code)
            assert sweep.fraction[k, g] == pytest.approx(alone.attractors.fraction[i])
        assert sweep.entropy[k] == pytest.approx(alone.entropy, nan_ok=True)
    both = [g for g in range(len(sweep.names)) if (sweep.fraction[:, g] > 0).all()]
    assert {sweep.names[g] for g in both} >= bistable_codes()
    xr = pytest.importorskip("xarray")
    data = xr.open_dataset(path, engine="h5netcdf")
    assert data["fraction"].dims == ("F", "attractor")
    assert data["attractor_map"].dims == ("F", "v0", "x0")


def test_interrupted_basins_resume_to_the_uninterrupted_result(tmp_path):
    path, whole = tmp_path / "cut.h5", tmp_path / "whole.h5"
    axis = Axis("F", 0.09, 0.11, 3)
    kwargs = {"fixed": {"omega": 2.0, "eps": 0.2}, "numerics": NUMERICS}  # short: any result

    def stop_after_first(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        basin_fractions(axis, GRID, out=path, progress=stop_after_first, **kwargs)
    cut = BasinSweep.load(path)
    assert not cut.complete and cut.value_done.tolist() == [1, 0, 0]
    resumed = basin_fractions(axis, GRID, out=path, resume=True, **kwargs)
    reference = basin_fractions(axis, GRID, out=whole, **kwargs)
    assert resumed.complete and resumed.names == reference.names
    np.testing.assert_array_equal(resumed.fraction, reference.fraction)
    np.testing.assert_array_equal(resumed.label, reference.label)


def test_bad_basins_input_gets_one_error_line_and_no_file(tmp_path, capsys):
    from cli.main import main

    out = tmp_path / "b.h5"
    base = ["basins", "--param", "F", "--start", "0.05", "--stop", "0.15", "--num", "3",
            "--out", str(out)]
    cases = [
        (["--F", "0.1"], "F is the swept parameter"),
        (["--x0", "1:1:8"], "start and stop are equal"),
        (["--v0", "-1:nan:8"], "must be finite"),
        (["--x0", "-1:1"], "x0"),
        (["--safe", "nowhere"], "unknown meshing state"),
        (["--resume", "--omega", "-1"], "omega"),
    ]
    for args, words in cases:
        code = main([*base, *args])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("error: "), (args, err)
        assert words in err[0], (args, err)
        assert not out.exists()


@pytest.mark.parametrize("phase0", [0.3, 0.75])
def test_a_run_from_a_start_phase_follows_the_reference_from_that_phase(phase0):
    """Started at t = phase0·T, the strobe points (now in the section t = phase0·T mod T)
    and the counts of back-side crossings equal the reference integrator's from the same
    start time, over six mesh periods."""
    from taichi_gear.analysis.runner import run_classified
    from taichi_gear.engine.launch import point_array
    from taichi_gear.params import ModelParams

    numerics = Numerics(transient=0, record=6, n_max=3, phase0=phase0)
    starts = np.array([[0.5, 0.2], [-1.0, 1.0], [1.2, -0.4]])
    ours = run_classified(point_array(2.0, 0.1, 0.2, starts[:, 0], starts[:, 1]),
                          ModelParams(**POINT), numerics, max_hits=0).raw
    for i, (x0, v0) in enumerate(starts):
        ref = reference_orbit(**POINT, x0=x0, v0=v0, n_periods=6, phase0=phase0)
        np.testing.assert_allclose(ours.strobe[i], ref["strobe"][1:], atol=1e-7)
        back = [int(np.sum(ref["crossings"][s]["v"] < 0)) for s in "pqrs"]
        assert ours.counts[i, :4].tolist() == back


def test_a_start_phase_is_checked_and_a_trajectory_refuses_one(capsys):
    from cli.main import main

    assert main(["map", "--x", "x0:-1:1:2", "--y", "v0:-1:1:2", "--phase0", "1"]) == 2
    assert "phase0 must be in [0, 1), got 1.0" in capsys.readouterr().err
    from taichi_gear.jobs.trajectories import trajectory

    with pytest.raises(ParameterError, match="phase0"):
        trajectory(2.0, 0.1, 0.2, numerics=NUMERICS.replace(phase0=0.5))


@pytest.mark.filterwarnings("ignore::taichi_gear.planning.NumericsWarning")
def test_a_basin_with_no_attractor_writes_and_reads_back(tmp_path):
    """Five periods are too few for any cell to be classified: the basin has no
    attractor, and its file still loads and draws."""
    out = tmp_path / "none.h5"
    behaviour_map(Axis("x0", -1.5, 1.5, 3), Axis("v0", -1.5, 1.5, 3), fixed=POINT,
                  numerics=Numerics(transient=0, record=4, n_max=2, history_periods=2), out=out)
    result = MapResult.load(out)
    assert len(result.basin.attractors) == 0 and (result.basin.label == -1).all()
    assert result.plot() is not None
