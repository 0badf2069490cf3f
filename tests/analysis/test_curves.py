"""Two-parameter bifurcation curves (analysis.curves): a period-doubling curve and a
grazing curve traced across the ω×F plane agree with the independent reference (Newton
shooting on a DOP853 period map, tests/reference.py) where they cross three values of the
second parameter; seeds from a map lead to the same curve."""

import os
from pathlib import Path

import numpy as np
import pytest
from reference import reference_grazing_point, reference_period_doubling

from taichi_gear.analysis.continuation import continue_branches
from taichi_gear.analysis.curve_seeds import differing_pairs, map_curves
from taichi_gear.analysis.curves import CurveSeed, Plane, crossing
from taichi_gear.analysis.orbits import periodic_orbit
from taichi_gear.analysis.period_map import PeriodMap
from taichi_gear.analysis.polylines import trace_curves
from taichi_gear.params import ModelParams, Numerics

PARAMS, NUMERICS = ModelParams(1.0, 0.13, 0.25), Numerics()


def located(param, start, stop, fixed, n, near, kind, line=""):
    """The bifurcation of ``kind`` on the 1-D branch from the period-n orbit at start."""
    point = {**fixed, param: start}
    orbit = periodic_orbit(point["omega"], point["F"], point["eps"], n=n, x0=near[0],
                           v0=near[1])
    branch = continue_branches(np.array([[*orbit.z, start]]), n, stop,
                               PeriodMap((param,), fixed, PARAMS, NUMERICS))[0]
    (found,) = [p for p in branch.special if p.kind == kind and p.line == line]
    return found


@pytest.fixture(scope="module")
def pd_curve():
    pd = located("omega", 2.0, 1.85, {"F": 0.13, "eps": 0.25}, 1, (0.5534, 0.0315),
                 "period-doubling")
    plane = Plane(("omega", "F"), ((1.6, 2.3), (0.11, 0.15)), {"eps": 0.25}, PARAMS, NUMERICS)
    seed = CurveSeed("period-doubling", "", 1, np.r_[pd.z, pd.param, 0.13], "1-1-0-1-0",
                     "2-2-0-2-0")
    (curve,) = trace_curves(plane, [seed])
    return plane, curve


def test_a_period_doubling_curve_crosses_each_load_where_the_reference_doubles(pd_curve):
    plane, curve = pd_curve
    assert curve.y.shape[0] > 5 and "border" in curve.ends
    mu = curve.floquet
    np.testing.assert_allclose(np.min(np.abs(mu + 1.0), axis=1), 0.0, atol=1e-7)
    for F in (0.12, 0.13, 0.14):
        y = crossing(plane, curve, "F", F)
        assert y is not None and y[3] == F
        expected, _ = reference_period_doubling("omega", y[2] - 0.02, y[2] + 0.02,
                                                {"F": F, "eps": 0.25}, z=y[:2], n=1)
        assert abs(y[2] - expected) <= 1e-5, (F, y[2], expected)


def test_a_grazing_curve_crosses_each_frequency_where_the_reference_orbit_touches_Ds():
    graze = located("F", 0.03, 0.015, {"omega": 2.2, "eps": 0.25}, 1, (0.3884, 0.0035),
                    "grazing", "Ds")
    plane = Plane(("omega", "F"), ((2.1, 2.3), (0.01, 0.04)), {"eps": 0.25}, PARAMS, NUMERICS)
    seed = CurveSeed("grazing", "Ds", 1, np.r_[graze.z, 2.2, graze.param], "1-1-0-1-0",
                     "1-0-0-1-0")
    (curve,) = trace_curves(plane, [seed])
    assert curve.y.shape[0] > 5
    for omega in (2.15, 2.2, 2.25):
        y = crossing(plane, curve, "omega", omega)
        assert y is not None
        expected, _ = reference_grazing_point("F", y[3] - 1e-3, y[3] + 1e-3,
                                              {"omega": omega, "eps": 0.25}, z=y[:2], n=1,
                                              line=0.89)
        assert abs(y[3] - expected) <= 1e-5, (omega, y[3], expected)


def test_neighbouring_cells_that_differ_pair_with_the_periodic_one_first():
    codes = np.array([["1-1-0-1-0", "2-2-0-2-0", "chaos"],
                      ["1-1-0-1-0", "1-1-0-1-0", ""]], dtype=object)
    n = np.array([[1, 2, 0], [1, 1, -1]])
    pairs = differing_pairs(codes, n)
    found = {((int(a), int(b)), (int(c), int(d)))
             for a, b, c, d in zip(pairs.ia, pairs.ja, pairs.ib, pairs.jb)}
    # along the first row: 1 → 2 (period 1 first) and 2 → chaos; down the middle column:
    # 1 below → 2 above; a cell not computed ('') pairs with nothing
    assert found == {((0, 0), (0, 1)), ((0, 1), (0, 2)), ((1, 1), (0, 1))}


def test_seeds_from_a_map_lead_to_the_period_doubling_curve(pd_curve):
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map

    plane, curve = pd_curve
    result = behaviour_map(Axis("omega", 1.8, 2.0, 5), Axis("F", 0.125, 0.135, 3),
                           fixed={"eps": 0.25}, numerics=NUMERICS)
    found = map_curves(result, PARAMS, NUMERICS)
    seeds, curves = found.seeds, found.curves
    doubling = [c for c in curves if c.kind == "period-doubling" and c.n == 1]
    assert seeds and len(doubling) == 1
    for F in (0.125, 0.13, 0.135):
        ours, theirs = crossing(plane, doubling[0], "F", F), crossing(plane, curve, "F", F)
        assert abs(ours[2] - theirs[2]) <= 1e-8


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    """A 5×3 map across the period-1 doubling at ω ≈ 1.91, with its curves traced by the
    command line."""
    from cli.main import main

    folder = tmp_path_factory.mktemp("curves")
    path = folder / "m.h5"
    code = main(["map", "--x", "omega:1.8:2.0:5", "--y", "F:0.125:0.135:3", "--eps", "0.25",
                 "--out", str(path), "--curves", "--plot", str(folder / "m.png")])
    assert code == 0
    return path


def test_the_curves_command_writes_the_curves_group_that_list_plot_and_xarray_read(
        small_map, capsys, pd_curve):
    import h5py

    from cli.main import main
    from taichi_gear.jobs.maps import MapResult

    result = MapResult.load(small_map)
    table = result.curves
    assert table is not None and table.count >= 1
    kinds = {table.data["kind"][table.rows(c)[0]] for c in range(table.count)}
    assert "period-doubling" in kinds
    with h5py.File(small_map, "r") as f:
        g = f["curves"]
        assert {"omega", "F", "curve", "kind", "code_before", "stable"} <= set(g)
        assert g["floquet/re"].shape == (g["omega"].size, 2)
        assert g["omega"].dims[0][0].name.endswith("curve_point")
    # the curve in the file is the one traced from the explicit seed, where they meet F
    plane, curve = pd_curve
    rows = next(table.rows(c) for c in range(table.count)
            if table.data["kind"][table.rows(c)[0]] == "period-doubling")
    F, omega = table.data["y_value"][rows], table.data["x_value"][rows]
    at = crossing(plane, curve, "F", 0.13)[2]
    assert abs(np.interp(0.13, F, omega) - at) <= 1e-4  # the drawn polyline, near it
    code = main(["curves", str(small_map), "--list"])
    out = capsys.readouterr().out.splitlines()
    assert code == 0 and out[0].startswith("curve 0: ")
    assert len([line for line in out if line.startswith("curve ")]) == table.count
    assert (small_map.parent / "m.png").stat().st_size > 0


def _bytes(path):
    return path.read_bytes()


def test_curves_of_what_is_not_a_finished_map_is_one_error_and_the_file_is_untouched(
        small_map, tmp_path, capsys):
    import shutil

    import h5py

    from cli.main import main
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map
    from taichi_gear.jobs.sweep import sweep

    sweep(Axis("omega", 1.8, 1.9, 3), fixed={"F": 0.13, "eps": 0.25},
          numerics=NUMERICS.replace(transient=50, record=64), bifurcations=False,
          out=tmp_path / "sweep.h5")
    behaviour_map(Axis("omega", 1.8, 2.0, 3), Axis("F", 0.13, 0.13, 1), fixed={"eps": 0.25},
                  numerics=NUMERICS.replace(transient=50, record=64), out=tmp_path / "row.h5")
    from taichi_gear.jobs.trajectories import trajectory

    trajectory(1.9, 0.13, 0.25, numerics=NUMERICS.replace(transient=50, record=64)).save(
        tmp_path / "trajectory.h5")
    unfinished = tmp_path / "unfinished.h5"
    shutil.copy(small_map, unfinished)
    with h5py.File(unfinished, "r+") as f:
        f.attrs["complete"] = np.int8(0)
    cases = {"sweep.h5": "is not a map file", "trajectory.h5": "is not a map file",
             "row.h5": "a 3×1 map",
             "unfinished.h5": "unfinished map", "missing.h5": "no such file"}
    for name, words in cases.items():
        path = tmp_path / name
        before = _bytes(path) if path.exists() else None
        code = main(["curves", str(path)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and words in err[0], (
            name, err)
        assert (_bytes(path) if path.exists() else None) == before
    code = main(["curves", str(tmp_path / "row.h5"), "--list"])
    assert code == 2 and "a 3×1 map" in capsys.readouterr().err
    if os.geteuid() != 0:  # root may write a read-only file
        locked = tmp_path / "locked.h5"
        shutil.copy(small_map, locked)
        locked.chmod(0o444)
        before = _bytes(locked)
        assert main(["curves", str(locked)]) == 2
        assert "read-only" in capsys.readouterr().err and _bytes(locked) == before


def test_a_maps_figure_draws_its_curves_over_both_maps_with_a_legend_of_their_kinds(small_map):
    import matplotlib

    matplotlib.use("Agg")
    from taichi_gear.jobs.maps import MapResult

    fig = MapResult.load(small_map).plot()
    code_axis, tle_axis = fig.axes[:2]
    for ax in (code_axis, tle_axis):
        assert len([ln for ln in ax.get_lines() if np.isfinite(ln.get_xdata()).any()]) >= 2
    legends = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert "period-doubling" in legends and any(t.startswith("grazing") for t in legends)


def test_the_explorer_draws_a_maps_curves_over_both_maps_with_their_kind_in_the_hover(
        small_map, tmp_path):
    pytest.importorskip("bokeh")
    from bokeh.document import Document
    from bokeh.models import HoverTool

    from taichi_gear.explore import session
    from taichi_gear.explore.page import Page

    page = Page(Document(), session.open_source(small_map), tmp_path, executor=None)
    for name in ("code-map", "tle-map"):
        fig = page.doc.get_model_by_name(name)
        drawn = [r for r in fig.renderers if (r.name or "").startswith("curves ")]
        assert {r.name for r in drawn} >= {"curves period-doubling"}
        hovers = [t for t in fig.tools if isinstance(t, HoverTool) and t.renderers and
                  set(t.renderers) == set(drawn)]
        assert hovers and ("curve", "@curve: @kind") in hovers[0].tooltips


def test_curves_that_cross_or_end_on_one_another_are_listed_as_meetings():
    from taichi_gear.analysis.curve_seeds import meetings
    from taichi_gear.analysis.curves import Curve

    plane = Plane(("omega", "F"), ((0.0 + 1.0, 3.0), (0.0, 0.2)), {"eps": 0.25}, PARAMS,
                  NUMERICS)

    def line(ident, omegas, loads, ends):
        y = np.column_stack([np.zeros(len(omegas)), np.zeros(len(omegas)), omegas, loads])
        return Curve(("omega", "F"), {"eps": 0.25}, "period-doubling", "", 1, "a", "b", y,
                     np.zeros((len(omegas), 2), complex), np.ones(len(omegas), bool),
                     np.array(["1-1-0-1-0"] * len(omegas), object), ends, ident)

    rising = line(0, [1.0, 3.0], [0.0, 0.2], ("border", "border"))
    falling = line(1, [1.0, 3.0], [0.2, 0.0], ("border", "border"))
    # ends (no convergence) on the rising line at omega 2.5, F 0.15
    short = line(2, [2.5, 2.9], [0.15, 0.15], ("no convergence", "border"))
    found = meetings(plane, [rising, falling, short])
    rows = sorted(zip(found["kind"], found["curve_a"], found["curve_b"],
                      np.round(found["x_value"], 9), np.round(found["y_value"], 9)))
    # the short curve's end on the rising one is one meeting, an end, not also a crossing
    assert rows == [("crossing", 0, 1, 2.0, 0.1), ("end", 2, 0, 2.5, 0.15)]


def test_segments_on_one_line_cross_only_where_they_overlap():
    """A pair of cells along the plane's border and a curve that runs along the border
    elsewhere are on one line, and do not cross; where they overlap, they touch; a pair
    across the curve crosses it."""
    from taichi_gear.analysis.curve_seeds import _segments_cross

    curve = np.array([[0.0, 0.70], [0.0, 0.90], [0.2, 0.95]])  # along x = 0, then inside
    a = np.array([[0.0, 0.10], [0.0, 0.75], [0.1, 0.90]])
    b = np.array([[0.0, 0.12], [0.0, 0.80], [0.1, 1.00]])
    np.testing.assert_array_equal(_segments_cross(a, b, curve[:-1], curve[1:]),
                                  [False, True, True])


def test_map_with_curves_writes_in_its_final_file_the_group_that_curves_writes_later(
        small_map, tmp_path):
    """`map --curves` traces the curves before its file is finished and writes them into
    the final file (no second copy of it); `curves FILE` on the finished map, through its
    copy, writes the same group, dataset for dataset."""
    import shutil

    import h5py

    from cli.main import main

    again = tmp_path / "again.h5"
    shutil.copy(small_map, again)
    assert main(["curves", str(again)]) == 0

    def group(path):
        out = {}
        with h5py.File(path, "r") as f:
            f["curves"].visititems(lambda name, obj: out.__setitem__(name, obj[()])
                                   if isinstance(obj, h5py.Dataset) else None)
            assert f.attrs["complete"] == 1 and "tile_seconds" not in f
        return out

    first, second = group(small_map), group(again)
    assert sorted(first) == sorted(second) and first["curve"].size > 0
    for name in first:
        np.testing.assert_array_equal(first[name], second[name], err_msg=name)


@pytest.fixture(scope="module")
def grazing_map(tmp_path_factory):
    """A 6×4 map across the grazing of Ds by the period-1 orbit (F ≈ 0.0223 at ω = 1.9,
    0.0232 at ω = 2.35), its curves traced by `map --curves`."""
    from cli.main import main

    path = tmp_path_factory.mktemp("grazing") / "g.h5"
    assert main(["map", "--x", "omega:1.85:2.4:6", "--y", "F:0.015:0.035:4", "--eps", "0.25",
                 "--out", str(path), "--curves"]) == 0
    return path


def _crossing_lines(out: str, axis: str, value: str, label: str) -> list:
    return [line for line in out.splitlines()
            if f"({label})" in line and f"crosses {axis} = {value} at" in line]


def test_curves_at_solves_each_crossing_where_the_independent_reference_finds_it(
        small_map, grazing_map, capsys):
    """`curves FILE --at`: the period-1 doubling at F = 0.127 and 0.133 and the period-1
    grazing of Ds at ω = 1.9 and 2.35, each within 1e-8 of the DOP853 reference's (whose
    own error, from its finite-difference monodromy, is ~1e-10), each with a bracket of
    half-width below 1e-9 (its test function changes sign across it); the reference's
    grazing (its test function needs no monodromy: accurate to ~1e-13) lies inside the
    bracket. The rows go into the file's curves/crossings table, bracket and all."""
    from cli.main import main
    from taichi_gear.jobs.maps import MapResult

    cases = [(small_map, "F", ["0.127", "0.133"], "period-doubling, period 1", "omega"),
             (grazing_map, "omega", ["1.9", "2.35"], "grazing Ds, period 1", "F")]
    for path, axis, values, label, other in cases:
        assert main(["curves", str(path), *[f"--at={axis}={v}" for v in values]]) == 0
        out = capsys.readouterr().out
        for value in values:
            (line,) = _crossing_lines(out, axis, value, label)
            at, width = line.split(f"at {other} = ")[1].split(" ± ")
            assert width.endswith(" (bracket)"), line
            at, bracket = float(at), float(width.split()[0])
            fixed = {axis: float(value), "eps": 0.25}
            table = MapResult.load(path).curves.crossings
            row = np.nonzero((table["axis"] == axis) & (table["value"] == float(value)) &
                             np.isclose(table["y_value" if other == "F" else "x_value"],
                                        at, rtol=0, atol=1e-11))[0]
            assert row.size == 1, (axis, value, table)
            z = (table["state_x"][row[0]], table["state_v"][row[0]])
            if "doubling" in label:
                expected, _ = reference_period_doubling(other, at - 5e-3, at + 5e-3, fixed,
                                                        z=z, n=1, xtol=1e-13)
            else:
                expected, _ = reference_grazing_point(other, at - 1e-4, at + 1e-4, fixed,
                                                      z=z, n=1, line=0.89, xtol=1e-13)
            assert abs(at - expected) <= 1e-8, (axis, value, at, expected)
            assert 0 < bracket < 1e-9
            assert abs(table["bracket"][row[0]] - bracket) <= 0.051 * bracket  # printed to 2
            if "grazing" in label:
                assert abs(at - expected) <= bracket, (axis, value, at, expected, bracket)
    # asked again, a value's rows are replaced, not added to
    rows = MapResult.load(grazing_map).curves.crossings["curve"].size
    assert main(["curves", str(grazing_map), "--at", "omega=1.9"]) == 0
    capsys.readouterr()
    assert MapResult.load(grazing_map).curves.crossings["curve"].size == rows


def test_a_bracket_is_given_only_where_the_test_function_changes_sign_across_it(
        grazing_map):
    """brackets(): a crossing moved 1e-7 off its curve in F, its estimate left at 1e-14,
    has no bracket (the widths tried, up to 1e4 times 1e-12 of the span, do not reach the
    root); with the honest estimate 1e-7 it has one, and the root found on the curve lies
    inside it. A fold, whose orbits exist on one side only, never has one."""
    from dataclasses import replace

    from taichi_gear.analysis.curve_seeds import map_plane
    from taichi_gear.analysis.curves import brackets, crossings
    from taichi_gear.jobs.map_curves import check_map_file, stored_curve_objects

    result = check_map_file(grazing_map)
    plane = map_plane(result, result.params, result.numerics)
    curves = stored_curve_objects(result.curves, plane)
    (found,) = [c for c in crossings(plane, curves, "omega", 1.9) if c.curve.n == 1]
    assert 0 < found.bracket < 1e-10
    root = found.at
    off = found.y.copy()
    off[3] += 1e-7
    wide = brackets(plane, [replace(found, y=off, error=1e-14),
                            replace(found, y=off, error=1e-7),
                            replace(found, curve=replace(found.curve, kind="fold"))])
    assert np.isnan(wide[0]) and np.isnan(wide[2])
    assert 1e-7 <= wide[1] and abs(off[3] - root) <= wide[1]


def test_a_stored_polyline_stays_within_1e_6_of_its_curve_between_its_points(grazing_map):
    """At the middle of every segment the file marks checked, the curve's point found with
    the segment's longer axis held (a solve of its own, not the refinement's normal one)
    lies within 1e-6 of the segment (the plane's scaled units); the segments marked not
    checked are those across a corner of the curve (where the period map is not smooth,
    its orbit grazing), as many as the file's polyline_unsolved, and each curve's last
    point has no segment."""
    import h5py

    from taichi_gear.analysis.curve_seeds import map_plane
    from taichi_gear.analysis.curves import CURVE_KINDS, LINES, STEP_TOL, correct
    from taichi_gear.jobs.map_curves import stored_curve_objects
    from taichi_gear.jobs.maps import MapResult

    result = MapResult.load(grazing_map)
    plane = map_plane(result, result.params, result.numerics)
    curves = stored_curve_objects(result.curves, plane)
    with h5py.File(grazing_map) as f:
        attrs = dict(f["curves"].attrs)
    assert attrs["polyline_tol"] == 1e-6 and attrs["polyline_largest_gap"] <= 1e-6
    not_checked = 0
    for curve in curves:
        a, b = curve.y[:-1], curve.y[1:]
        checked = curve.checked[:-1] == 1
        assert curve.checked[-1] == 0 and set(np.unique(curve.checked)) <= {0, 1}
        not_checked += int(np.sum(~checked))
        a, b = a[checked], b[checked]
        chord = (b - a) / plane.scale
        held = np.where(np.abs(chord[:, 2]) >= np.abs(chord[:, 3]), 0, 1)
        k = held.size
        normal = np.zeros((k, 4))
        normal[np.arange(k), 2 + held] = 1.0
        middle = 0.5 * (a + b)
        got = correct(plane, middle, normal, np.full(k, curve.n),
                      np.full(k, CURVE_KINDS.index(curve.kind)),
                      np.full(k, LINES.index(curve.line) if curve.line else 0), STEP_TOL)
        offset = (got.y - middle) / plane.scale
        assert np.all(got.converged), curve.label
        assert np.all(np.linalg.norm(offset, axis=1) <= np.linalg.norm(chord, axis=1))
        # the distance from the segment: the offset along the free axis, times the cosine
        # of the angle between that axis and the segment's normal
        free = np.abs(offset[np.arange(k), 3 - held])
        cosine = np.abs(chord[np.arange(k), 2 + held]) / np.linalg.norm(chord[:, 2:], axis=1)
        assert np.all(free * cosine <= 1e-6 * 1.001), (curve.label, (free * cosine).max())
    assert not_checked == attrs["polyline_unsolved"]


def test_a_curves_side_codes_are_its_orbits_the_reference_reads_just_off_it(
        grazing_map, small_map, capsys):
    """The codes either side of a curve are those of its orbits, not of the map's cells:
    the period-1 grazing of Ds reads 1-0-0-1-0 below and 1-1-0-1-0 above (the cell above
    its seed is 3-1-1-1-1, which the curve's table keeps, with why it differs), as the
    DOP853 reference's orbit reads 1e-4 of the span either side of the curve at ω = 1.9;
    past the period-1 doubling the code is the doubled orbit's, 2-2-0-2-0."""
    from make_code_reference import code_from_records
    from reference import reference_orbit, reference_periodic_orbit

    from cli.main import main
    from taichi_gear.jobs.maps import MapResult

    table = MapResult.load(grazing_map).curves
    d = {k: v[table.rows(next(c for c in range(table.count) if table.data["n"][table.rows(c)[0]]
                                  == 1 and table.data["line"][table.rows(c)[0]] == "Ds"))]
         for k, v in table.data.items()}
    assert (d["code_before"][0], d["code_after"][0]) == ("1-0-0-1-0", "1-1-0-1-0")
    assert d["cell_after"][0] == "3-1-1-1-1" and "the cell after reads 3-1-1-1-1" in d[
        "cell_note"][0]
    k = int(np.argmin(np.abs(d["x_value"] - 1.9)))
    z = (d["state_x"][k], d["state_v"][k])
    for side, expected in ((-1, "1-0-0-1-0"), (1, "1-1-0-1-0")):
        F = d["y_value"][k] + side * 1e-4 * 0.02  # the plane's F span is 0.02
        zz, _, residual = reference_periodic_orbit(d["x_value"][k], F, 0.25, x0=z[0], v0=z[1],
                                                   n=1)
        assert residual < 1e-8
        ref = reference_orbit(d["x_value"][k], F, 0.25, x0=zz[0], v0=zz[1], n_periods=4)
        assert code_from_records(ref, d["x_value"][k], 0, record=4, n_max=1) == expected
    doubling = MapResult.load(small_map).curves
    rows = next(doubling.rows(c) for c in range(doubling.count)
                if doubling.data["kind"][doubling.rows(c)[0]] == "period-doubling")
    assert (doubling.data["code_before"][rows[0]],
            doubling.data["code_after"][rows[0]]) == ("1-1-0-1-0", "2-2-0-2-0")
    assert main(["curves", str(grazing_map), "--list"]) == 0
    assert "1-0-0-1-0 | 1-1-0-1-0" in capsys.readouterr().out


def test_curves_at_refuses_what_it_cannot_solve_with_one_line(grazing_map, tmp_path, capsys):
    from cli_helpers import one_error, run_cli

    from cli.main import main

    bare = tmp_path / "bare.h5"
    assert main(["map", "--x", "omega:1.9:2.0:2", "--y", "F:0.02:0.03:2", "--transient",
                 "60", "--record", "64", "--out", str(bare)]) == 0
    capsys.readouterr()
    for args, words in [(["--at", "eps=0.2"], ["the map's plane is omega × F"]),
                        (["--at", "F"], ["--at 'F'", "e.g. F=0.1"]),
                        (["--at", "F=x"], ["--at 'F=x'"]),
                        (["--at", "F=0.02", "--tol", "0"], ["--tol must be > 0, got 0.0"])]:
        one_error(*run_cli(["curves", str(grazing_map), *args], capsys), *words)
    one_error(*run_cli(["curves", str(bare), "--at", "F=0.025"], capsys), "holds no curves yet")


@pytest.fixture(scope="module")
def crisis_map(tmp_path_factory):
    """A 6×3 map across the end of the 2-1-1-1-1 region at ω ≈ 1.42 (README map), where
    the map's runs go to chaos while no curve is crossed, with its curves traced."""
    from cli.main import main

    path = tmp_path_factory.mktemp("crisis") / "m.h5"
    assert main(["map", "--x", "omega:1.38:1.46:6", "--y", "F:0.09:0.11:3", "--eps", "0.25",
                 "--out", str(path), "--curves"]) == 0
    return path


def test_a_boundary_named_coexisting_attractors_has_the_orbit_stable_across_it(
        crisis_map, capsys):
    """Where the map goes from the period-2 orbit to chaos with no curve, the boundary is
    named a jump between coexisting attractors: the independent reference finds the
    period-2 orbit, continued from the periodic cell, still stable in the chaotic cell."""
    from make_code_reference import code_from_records
    from reference import reference_orbit, reference_periodic_orbit

    from cli.main import main
    from taichi_gear.jobs.maps import MapResult

    result = MapResult.load(crisis_map)
    b, codes = result.curves.boundaries, result.codes()
    assert len(b["reason"]) and set(b["reason"]) == {"coexisting attractors"}
    k = int(np.argmax(b["along"] == "x"))  # a pair along a row: A at ω − dω/2, B at ω + dω/2
    step = result.x.values[1] - result.x.values[0]
    i = int(np.argmin(np.abs(result.y.values - b["y_value"][k])))
    j_a, j_b = (int(np.argmin(np.abs(result.x.values - (b["x_value"][k] + d * step / 2))))
                for d in (-1, 1))
    assert codes[i, j_a][0] == "2" and codes[i, j_b] == "chaos"
    F, z = result.y.values[i], result.end_state[i, j_a]
    z, mu, _ = reference_periodic_orbit(result.x.values[j_a], F, 0.25, x0=z[0], v0=z[1], n=2)
    # the period-2 cell's code: the reference's crossings over 4 turns of its orbit
    ref = reference_orbit(result.x.values[j_a], F, 0.25, x0=z[0], v0=z[1], n_periods=8)
    assert codes[i, j_a] == code_from_records(ref, result.x.values[j_a], 0, record=8, n_max=2)
    z, mu, residual = reference_periodic_orbit(result.x.values[j_b], F, 0.25, x0=z[0], v0=z[1],
                                               n=2)
    assert residual < 1e-8 and abs(mu[0]) < 1.0, mu
    assert main(["curves", str(crisis_map), "--list"]) == 0
    assert "coexisting attractors" in capsys.readouterr().out


def test_a_map_file_of_an_earlier_version_has_its_cells_simulated_again(small_map, tmp_path,
                                                                        capsys):
    """A map file written before the cells' end states were stored gives the same curves,
    its periodic cells simulated again; one that lacks what every map file has is refused
    with one error line and left as it was."""
    import shutil

    import h5py

    from cli.main import main
    from taichi_gear.jobs.maps import MapResult

    older, broken = tmp_path / "older.h5", tmp_path / "broken.h5"
    for path in (older, broken):
        shutil.copy(small_map, path)
    with h5py.File(older, "r+") as f:
        for name in ("x_end", "v_end", "curves"):
            del f[name]
    with h5py.File(broken, "r+") as f:
        del f["code_table"]
    assert np.isnan(MapResult.load(older).end_state).all()
    assert main(["curves", str(older)]) == 0
    capsys.readouterr()
    ours, theirs = MapResult.load(older).curves, MapResult.load(small_map).curves
    assert ours.count == theirs.count
    np.testing.assert_allclose(ours.data["x_value"], theirs.data["x_value"], atol=1e-9)
    before = _bytes(broken)
    assert main(["curves", str(broken)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "code_table" in err[0] and _bytes(broken) == before


def test_a_batch_map_job_with_curves_traces_the_curves_the_command_line_does(small_map,
                                                                             tmp_path):
    from taichi_gear.jobs.batch import run_jobs
    from taichi_gear.jobs.batch_spec import SpecError, load_spec
    from taichi_gear.jobs.maps import MapResult

    spec = tmp_path / "spec.toml"
    job = (f'[[job]]\nkind = "map"\nout = "{tmp_path / "m.h5"}"\nx = "omega:1.8:2.0:5"\n'
           'y = "F:0.125:0.135:3"\neps = 0.25\ncurves = true\n')
    spec.write_text(job)
    lines = run_jobs(load_spec(spec), stream=__import__("io").StringIO())
    assert "bifurcation curves in" in lines[0]
    batch, command_line = MapResult.load(tmp_path / "m.h5").curves, MapResult.load(small_map).curves
    assert batch.count == command_line.count >= 1
    for name in ("kind", "x_value", "y_value"):
        np.testing.assert_array_equal(batch.data[name], command_line.data[name])
    spec.write_text(job.replace("F:0.125:0.135:3", "F:0.125:0.135:1"))
    with pytest.raises(SpecError, match="curves need at least 2 points along each axis"):
        load_spec(spec)


def test_a_map_with_curves_of_an_earlier_version_lists_plots_and_solves_crossings(
        grazing_map, tmp_path, capsys):
    """tests/data/legacy_map_curves.h5: the grazing map's axes, its curves traced by
    revision dc3b85c (before the side cells, the refined polylines and their checked
    segments). It reads with its segments not known (-1), lists, plots, and `--at` finds
    the period-1 grazing of Ds at ω = 1.9 where today's curves do (to 1e-10)."""
    import shutil

    from cli.main import main
    from taichi_gear.jobs.maps import MapResult

    old = tmp_path / "old.h5"
    shutil.copy(Path(__file__).parent.parent / "data" / "legacy_map_curves.h5", old)
    table = MapResult.load(old).curves
    assert table.count == MapResult.load(grazing_map).curves.count
    assert (table.data["segment_checked"] == -1).all() and (table.data["cell_note"] == "").all()
    assert main(["curves", str(old), "--list"]) == 0
    assert main(["plot", str(old), "--out", str(tmp_path / "old.png")]) == 0
    capsys.readouterr()
    found = []
    for path in (old, grazing_map):
        assert main(["curves", str(path), "--at", "omega=1.9"]) == 0
        (line,) = _crossing_lines(capsys.readouterr().out, "omega", "1.9",
                                  "grazing Ds, period 1")
        found.append(float(line.split("at F = ")[1].split(" ± ")[0]))
    assert abs(found[0] - found[1]) <= 1e-10
