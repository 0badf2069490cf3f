"""`plot` of damaged, partial and tiny files: what is missing said, an unfinished map drawn
as an interrupted one, one-point axes without warnings.

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""

import pytest
from cli_helpers import SHORT, one_error, run_cli

# ---------------------------------------------------------------- 8, 9. damaged, partial, tiny


def _small_map(tmp_path, capsys, name="m.h5", extra=()):
    out = tmp_path / name
    code, _, _ = run_cli(["map", "--x", "omega:0.5:2:4", "--y", "F:0.05:0.2:3", "--out",
                          str(out), *extra] + SHORT, capsys)
    assert code == 0
    return out


@pytest.mark.parametrize("kind, damage, words", [
    ("trajectory", lambda f: f.attrs.__delitem__("tle"), "attribute 'tle' is missing"),
    ("map", lambda f: f.__delitem__("tle"), "dataset 'tle' is missing"),
    ("map", lambda f: f.attrs.__delitem__("x_axis"), "attribute 'x_axis' is missing"),
])
def test_plot_of_a_damaged_file_says_what_is_missing(kind, damage, words, tmp_path, capsys):
    import h5py

    if kind == "map":
        path = _small_map(tmp_path, capsys)
    else:
        path = tmp_path / "t.h5"
        assert run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25",
                        "--out", str(path)] + SHORT, capsys)[0] == 0
    with h5py.File(path, "r+") as f:
        damage(f)
    code, stdout, err = run_cli(["plot", str(path), "--out", str(tmp_path / "fig.png")], capsys)
    one_error(code, stdout, err, f"damaged {kind} file", words)
    assert not (tmp_path / "fig.png").exists()


def test_plot_draws_an_unfinished_batch_map_as_it_draws_an_interrupted_map(tmp_path, capsys):
    from taichi_gear.files.map_file import MapFile
    from taichi_gear.jobs import batch
    from taichi_gear.jobs.batch_spec import load_spec

    spec = tmp_path / "spec.toml"
    spec.write_text('[[job]]\nname = "m"\nkind = "map"\nout = "w.h5"\nx = "omega:0.5:2:8"\n'
                    'y = "F:0.05:0.2:4"\ntile_points = 16\ntransient = 100\nrecord = 64\n')
    job = load_spec(spec)[0]
    job = type(job)(**{**job.__dict__, "out": tmp_path / "w.h5"})
    plan, ics = batch.map_plan(job, "cpu")
    assert plan.tiles == 2
    file = MapFile.create(job.out, plan.x, plan.y, batch._map_attrs(plan, ics, job, "x64"),
                          plan.states, plan.tiles)
    file.write_tile(0, file.codes.encode(batch.map_tile_task(plan, 0)[0]), 1.0)
    code, _, err = run_cli(["plot", str(job.out)], capsys)
    assert code == 0, err
    from taichi_gear.jobs.results import load

    partial = load(job.out)
    assert not partial.complete and list(partial.tile_done) == [1, 0]
    assert (partial.code_index[:2] >= 0).all() and (partial.code_index[2:] == -1).all()
    fig = partial.plot()
    assert "1 of 2 tiles computed" in fig._suptitle.get_text()
    assert "not computed" in " ".join(t.get_text() for t in fig.axes[0].get_legend().get_texts())


def test_plot_of_a_map_stopped_before_its_first_tile_says_so(tmp_path, capsys):
    import h5py

    path = _small_map(tmp_path, capsys)
    with h5py.File(path, "r+") as f:
        f["tile_done"][:] = 0
        f.attrs["complete"] = 0
    code, stdout, err = run_cli(["plot", str(path)], capsys)
    one_error(code, stdout, err, "no finished tile yet")


def test_a_one_point_map_axis_draws_its_column_without_warnings(tmp_path, capsys):
    import warnings

    from taichi_gear.jobs.results import load

    out = tmp_path / "m1.h5"
    assert run_cli(["map", "--x", "omega:1.0:1.0:1", "--y", "F:0.05:0.2:3", "--out",
                    str(out)] + SHORT, capsys)[0] == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = load(out).plot()
    left, right = fig.axes[0].get_xlim()
    assert left < 1.0 < right


def test_a_one_point_sweep_shows_its_tle():
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.sweep import sweep
    from taichi_gear.params import Numerics

    fig = sweep(Axis("F", 0.1, 0.1, 1), numerics=Numerics(transient=100, record=64)).plot()
    line = fig.axes[3].get_lines()[0]
    assert line.get_marker() not in (None, "None", "") and len(line.get_xdata()) == 1
    left, right = fig.axes[3].get_xlim()
    assert left < 0.1 < right


# ---------------------------------------------------------------- engineering values


def test_plot_shows_an_engineering_value_of_a_map_and_of_a_sweep(tmp_path, capsys):
    """`plot --show NAME` draws one engineering value per point: a colour map of a map file,
    a curve of a sweep file; the figure is a real image, not an empty frame."""
    import matplotlib.image as mpimg
    import numpy as np

    from taichi_gear.jobs.maps import MapResult

    path = _small_map(tmp_path, capsys)
    assert np.isfinite(MapResult.load(path).dynamic_factor).all()
    sweep = tmp_path / "s.h5"
    assert run_cli(["sweep", "--param", "omega", "--start", "0.5", "--stop", "1.5", "--num", "6",
                    "--F", "0.1", "--eps", "0.2", "--out", str(sweep)] + SHORT, capsys)[0] == 0
    for source, name in ((path, "dynamic_factor"), (path, "share_disengaged"),
                         (sweep, "impact_rate"), (sweep, "dte_rms")):
        png = tmp_path / f"{source.stem}_{name}.png"
        code, _, err = run_cli(["plot", str(source), "--show", name, "--out", str(png)],
                                 capsys)
        assert code == 0, err
        image = mpimg.imread(png)
        assert image.shape[0] > 200 and np.ptp(image[..., :3]) > 0.5, name


def test_plot_refuses_an_engineering_value_where_there_is_none(tmp_path, capsys):
    """A trajectory file has no map or curve to draw; a map file of an earlier version (no
    dynamic_factor dataset) says so; an unknown name lists the names --show knows."""
    import h5py

    path = _small_map(tmp_path, capsys)
    trajectory = tmp_path / "t.h5"
    assert run_cli(["trajectory", "--omega", "0.6", "--F", "0.1", "--eps", "0.25", "--out",
                    str(trajectory)] + SHORT, capsys)[0] == 0
    png = tmp_path / "fig.png"
    one_error(*run_cli(["plot", str(trajectory), "--show", "fm_max", "--out", str(png)],
                       capsys), "draws a map or sweep file", "t.h5")
    one_error(*run_cli(["plot", str(path), "--show", "fm_peak", "--out", str(png)], capsys),
              "'fm_peak'", "dynamic_factor", "share_double_back")
    with h5py.File(path, "r+") as f:
        del f["dynamic_factor"]
    one_error(*run_cli(["plot", str(path), "--show", "dynamic_factor", "--out", str(png)],
                       capsys), "has no dynamic_factor")
    assert not png.exists()
