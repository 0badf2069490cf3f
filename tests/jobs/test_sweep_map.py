"""Sweeps and maps: agreement with single trajectories, following, files, interruption."""

import h5py
import numpy as np
import pytest
from kernel_runs import run

import taichi_gear as tg
from taichi_gear.analysis.runner import run_classified
from taichi_gear.axes import Axis, parse_axis
from taichi_gear.conventions import KIND_PERIODIC
from taichi_gear.jobs.maps import InitialConditions, MapResult, behaviour_map
from taichi_gear.jobs.sweep import SweepResult, sweep
from taichi_gear.params import Numerics, ParameterError

SHORT = Numerics(transient=200, record=64)


def test_sweep_point_equals_trajectory_at_same_parameters_without_follow():
    """With --fixed-transient every point is the trajectory at its parameters, bit for bit
    (a staged sweep's settled points record their orbits: tests/analysis/test_stages.py)."""
    result = sweep(Axis("omega", 0.3, 1.8, 4), fixed={"F": 0.1, "eps": 0.25}, follow=False,
                   fixed_transient=True)
    for i, omega in enumerate(result.values):
        single = tg.trajectory(float(omega), 0.1, 0.25)
        assert result.code[i] == single.code
        np.testing.assert_array_equal(result.strobe[i], single.strobe)
        assert result.tle[i] == single.tle or (np.isnan(result.tle[i]) and np.isnan(single.tle))


def test_map_point_equals_trajectory_at_same_parameters():
    """With --fixed-transient every cell is the trajectory at its parameters, bit for bit
    (a staged map's settled cells are classified from their orbits instead:
    tests/analysis/test_stages.py)."""
    result = behaviour_map(Axis("omega", 0.4, 2.0, 3), Axis("eps", 0.1, 0.5, 2),
                           fixed={"F": 0.1}, numerics=SHORT, fixed_transient=True)
    codes = result.codes()
    for iy, eps in enumerate(result.y.values):
        for ix, omega in enumerate(result.x.values):
            single = tg.trajectory(float(omega), 0.1, float(eps), numerics=SHORT)
            assert codes[iy, ix] == single.code
            assert result.tle[iy, ix] == single.tle


def sequential_continuation(values, F, eps, numerics):
    """The textbook sweep: one point after the other, each from the last state."""
    state = (numerics.x0, numerics.v0)
    codes, strobes = [], []
    for omega in values:
        raw, cls, _ = run(omega, F, eps, x0=state[0], v0=state[1], **{
            k: getattr(numerics, k) for k in ("transient", "record")})
        state = tuple(raw.final_state[0])
        codes.append(cls.code[0])
        strobes.append(raw.strobe[0])
    return codes, np.array(strobes)


@pytest.mark.parametrize("direction", ["up", "down"])
def test_followed_sweep_equals_sequential_continuation(direction):
    """Chunks followed in parallel and repaired at the seams give the sequential sweep.
    ω ∈ [1.8, 2.4] at F = 0.1, ε = 0.2 crosses coexisting 1-1-0-1-0 and 3-1-1-1-1 orbits,
    so where a sweep comes from matters."""
    axis = Axis("omega", 1.8, 2.4, 12)
    result = sweep(axis, fixed={"F": 0.1, "eps": 0.2}, direction=direction, numerics=SHORT,
                   chunks=3)
    order = np.arange(12) if direction == "up" else np.arange(12)[::-1]
    codes, strobes = sequential_continuation(axis.values[order], 0.1, 0.2, SHORT)
    assert list(result.code[order]) == codes
    periodic = result.kind[order] == 0
    # same orbit, possibly entered at another of its strobe points at a seam
    for i in np.nonzero(periodic)[0]:
        j = order[i]
        n = result.n[j]
        dist = np.abs(result.strobe[j, -n:, None, :] - strobes[i, None, -n:, :]).max(axis=2)
        assert dist.min(axis=1).max() < 1e-6
    assert result.passes >= 2


def test_following_up_and_down_finds_the_hysteresis_of_coexisting_attractors():
    """Followed up, the sweep stays on the 3-1-1-1-1 orbit that followed down it leaves for
    the 1-1-0-1-0 one: over a band of ω both are periodic and differ, and there the
    reference integrator, started from each sweep's end state, stays on each one's code
    (both are attractors, not a sweep artefact)."""
    from make_code_reference import code_from_records
    from reference import reference_orbit

    axis = Axis("omega", 1.8, 2.4, 12)
    up = sweep(axis, fixed={"F": 0.1, "eps": 0.2}, direction="up", numerics=SHORT)
    down = sweep(axis, fixed={"F": 0.1, "eps": 0.2}, direction="down", numerics=SHORT)
    np.testing.assert_array_equal(up.values, down.values)
    both = [i for i in range(axis.num) if up.code[i] != down.code[i]
            and up.kind[i] == KIND_PERIODIC and down.kind[i] == KIND_PERIODIC]
    assert len(both) >= 3, (list(up.code), list(down.code))
    i = both[len(both) // 2]
    omega = float(up.values[i])
    for followed in (up, down):
        x0, v0 = followed.final_state[i]
        ref = reference_orbit(omega, 0.1, 0.2, x0=x0, v0=v0, n_periods=100 + 120)
        assert code_from_records(ref, omega, 100) == followed.code[i], (omega,
                                                                         followed.code[i])


def test_map_with_several_initial_conditions_finds_coexisting_attractors():
    """At ω = 2, F = 0.1, ε = 0.2 two orbits coexist: the codes the reference integrator
    reaches from a 16×16 grid of starts (tests/data/basin_reference.json). Single
    trajectories from the corners of the initial-condition box reach both."""
    from reference_codes import bistable_codes

    reference = bistable_codes()
    assert len(reference) == 2
    ics = InitialConditions(4)
    result = behaviour_map(Axis("omega", 2.0, 2.0, 1), Axis("eps", 0.2, 0.2, 1),
                           fixed={"F": 0.1}, ics=ics)
    states = ics.states(Numerics())
    singles = {tg.trajectory(2.0, 0.1, 0.2, x0=float(x), v0=float(v)).code for x, v in states}
    assert singles == reference
    assert result.n_attractors[0, 0] == 2
    assert {result.code_table[i] for i in result.ic_code_index[0, 0]} == singles


def test_map_file_opens_in_xarray_with_parameter_dimensions(tmp_path):
    xr = pytest.importorskip("xarray")
    path = tmp_path / "map.h5"
    x, y = Axis("omega", 0.5, 2.0, 5), Axis("F", 0.05, 0.2, 3)
    result = behaviour_map(x, y, fixed={"eps": 0.25}, numerics=SHORT, out=path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["code"].dims == ("F", "omega")
        np.testing.assert_array_equal(ds["omega"].values, x.values)
        np.testing.assert_array_equal(ds["F"].values, y.values)
        assert not any(d.startswith("phony_dim") for d in ds.dims)
        assert ds["code"].dtype == np.int16 and ds["kind"].dtype == np.int8
        table = ds["code_table"].values
        np.testing.assert_array_equal(table[ds["code"].values], result.codes())
        np.testing.assert_array_equal(ds["tle"].values, result.tle)
        assert ds.attrs["complete"] == 1 and ds.attrs["version"] == tg.__version__
        assert "flag_meanings" in ds["kind"].attrs and "flag_masks" in ds["status"].attrs
    loaded = MapResult.load(path)
    np.testing.assert_array_equal(loaded.codes(), result.codes())


def test_a_map_as_xarray_holds_its_multipliers_and_the_codes_of_each_initial_condition():
    pytest.importorskip("xarray")
    x, y = Axis("omega", 0.5, 2.0, 3), Axis("F", 0.05, 0.2, 2)
    one = behaviour_map(x, y, fixed={"eps": 0.25}, numerics=SHORT).to_xarray()
    assert one["floquet_re"].dims == ("F", "omega", "multiplier") and "ic_code" not in one
    assert one["dynamic_factor"].attrs["long_name"] == "dynamic factor fm_max / F"  # as a file
    assert one["impact_rate"].attrs["units"] == "1 / mesh period"
    several = behaviour_map(x, y, fixed={"eps": 0.25}, numerics=SHORT,
                            ics=InitialConditions(2))
    ds = several.to_xarray()
    assert ds["ic_code"].dims == ("F", "omega", "ic")
    np.testing.assert_array_equal(ds["ic_code"].values, several.ic_code_index)
    np.testing.assert_array_equal(ds["floquet_im"].values, several.floquet.imag)


def test_sweep_file_has_the_swept_parameter_as_dimension(tmp_path):
    path = tmp_path / "sweep.h5"
    result = sweep(Axis("eps", 0.1, 0.5, 5), fixed={"omega": 1.5, "F": 0.1}, numerics=SHORT)
    result.save(path)
    with h5py.File(path, "r") as f:
        assert f["eps"].is_scale
        for name in ("n", "p", "q", "r", "s", "code", "tle", "status"):
            assert f[name].dims[0][0] == f["eps"], name
        assert f["poincare/x"].shape == (5, 64)
        for s in "pqrs":
            v = f[f"sections/{s}/v"][()]
            count = f[f"sections/{s}/count"][()]
            np.testing.assert_array_equal(np.isfinite(v).sum(axis=1), np.minimum(count, Numerics().max_hits))
    loaded = SweepResult.load(path)
    assert list(loaded.code) == list(result.code)
    np.testing.assert_array_equal(loaded.strobe, result.strobe)


def test_interrupted_map_keeps_finished_tiles_readable(tmp_path, monkeypatch):
    import taichi_gear.jobs.maps as bm

    monkeypatch.setattr(bm, "tile_size", lambda *a: 8)  # one row of 8 points per tile
    calls = []

    def progress(done, total):
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    path = tmp_path / "map.h5"
    with pytest.raises(KeyboardInterrupt):
        behaviour_map(Axis("omega", 0.5, 2.0, 8), Axis("F", 0.05, 0.2, 4), numerics=SHORT,
                      out=path, progress=progress)
    partial = MapResult.load(path)
    assert not partial.complete
    np.testing.assert_array_equal(partial.tile_done, [1, 1, 0, 0])
    full = behaviour_map(Axis("omega", 0.5, 2.0, 8), Axis("F", 0.05, 0.2, 4), numerics=SHORT)
    np.testing.assert_array_equal(partial.codes()[:2], full.codes()[:2])
    assert np.all(partial.code_index[2:] == -1)
    assert list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize("spec, words", [
    ("omega:2:0.2:0", "omega axis needs at least 1 point, got 0"),
    ("speed:0:1:4", "axis parameter must be one of omega, F, eps, x0, v0, got 'speed'"),
    ("omega:0:2:4", "omega axis must stay > 0"),
    ("omega:1:2", "axis must read name:start:stop:num, got 'omega:1:2'"),
    ("F:a:1:4", "start and stop must be numbers"),
    ("F:0:1:2.5", "num must be an integer, got '2.5'"),
])
def test_bad_axis_is_named(spec, words):
    with pytest.raises(ParameterError) as err:
        parse_axis(spec)
    assert words in str(err.value)


def test_batches_of_many_points_match_in_any_grouping():
    """The map's flat tiles regroup points by step count; results do not depend on it."""
    omegas = np.array([0.25, 2.0, 0.4, 1.0])
    points = np.column_stack([omegas, np.full(4, 0.1), np.full(4, 0.25), np.ones(4),
                              np.zeros(4)])
    together = run_classified(points, tg.ModelParams(omega=1, F=0.1, eps=0.25), SHORT)
    apart = [run_classified(points[i:i + 1], tg.ModelParams(omega=1, F=0.1, eps=0.25), SHORT)
             for i in range(4)]
    for i in range(4):
        np.testing.assert_array_equal(together.raw.strobe[i], apart[i].raw.strobe[0])


def test_tiles_on_the_cpu_are_sized_for_seconds_of_work_whatever_arch_was_asked():
    from taichi_gear.analysis.runner import CPU_TILE_STEPS, tile_size
    from taichi_gear.engine.runtime import on_cpu, use_arch

    numerics = Numerics()
    use_arch("cpu")
    cpu = tile_size(numerics, 0.2, 0)
    use_arch("auto")  # `auto` takes the backend running: the CPU here
    assert on_cpu() and tile_size(numerics, 0.2, 0) == cpu
    assert cpu * 600 * numerics.steps_for(0.2) <= max(CPU_TILE_STEPS, 8 * 600 * 768)


def test_a_map_cell_s_strobe_box_spans_its_finite_strobe_points():
    """jobs.maps.strobe_box against a loop over the points: the box of the strobe points
    with both coordinates finite, NaN where there is none."""
    from taichi_gear.jobs.maps import strobe_box

    rng = np.random.default_rng(3)
    strobe = rng.normal(size=(40, 30, 2))
    strobe[::3, 4, 1] = np.nan
    strobe[::5, 7, 0] = np.inf
    strobe[6] = np.nan
    expected = np.full((40, 4), np.nan)
    for p, points in enumerate(strobe):
        finite = points[np.all(np.isfinite(points), axis=1)]
        if finite.size:
            expected[p] = [finite[:, 0].min(), finite[:, 0].max(), finite[:, 1].min(),
                           finite[:, 1].max()]
    np.testing.assert_array_equal(strobe_box(strobe), expected)
