"""Maps over the initial state (issue "Basins of attraction", first step): x0 and v0 as map
axes, each cell started from its own state; checked against the independent reference
integrator (tests/reference.py: scipy DOP853 with located events) at the bistable point
(ω, F, ε) = (2.0, 0.1, 0.2)."""

import numpy as np
import pytest
from reference import reference_orbit

from taichi_gear.axes import Axis
from taichi_gear.jobs.maps import MapResult, behaviour_map
from taichi_gear.params import Numerics, ParameterError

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
    assert {"1-1-0-1-0", "3-1-1-1-1"} <= set(codes.ravel())  # bistable: both appear
    periods = result.numerics.transient + result.numerics.record
    for code in ("1-1-0-1-0", "3-1-1-1-1"):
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


def test_the_explorer_inspects_a_basin_cell_from_its_own_initial_state(basin):
    pytest.importorskip("bokeh")
    from taichi_gear.explore import session

    source = session.open_source(basin)
    point = session.point_of(source, 0.5, -1.5)
    assert point.params == POINT and point.start == (0.5, -1.5)
    with pytest.raises(session.RequestError, match="not the initial state"):
        session.line_of(source, "row", 0.5, -1.5)
