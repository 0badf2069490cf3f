"""The figures, as a gear-dynamics reader looks at them: what each panel shows and says."""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

SHORT = {"transient": 100, "record": 64}


@pytest.fixture(scope="module")
def orbit():
    import taichi_gear as tg

    return tg.trajectory(0.6, 0.1, 0.25, **SHORT)


def test_the_trajectory_legend_lies_outside_the_orbit_and_lists_the_states_visited(orbit):
    from taichi_gear.conventions import STATE_NAMES

    fig = orbit.plot()
    phase = fig.axes[0]
    assert phase.get_legend() is None and len(fig.legends) == 1
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    visited = {STATE_NAMES[int(s)] for s in orbit.history["state"]}
    assert {label for label in labels if label in STATE_NAMES} == visited
    assert len(visited) < 5  # this orbit never touches one state: it is not listed


def test_the_phase_portrait_is_sized_to_the_orbit_and_names_its_lines(orbit):
    fig = orbit.plot()
    phase = fig.axes[0]
    lo, hi = phase.get_xlim()
    x = orbit.history["x"]
    assert np.ptp(x) / (hi - lo) > 0.8
    top = phase.child_axes[0]  # the secondary x axis on top
    assert {t.get_text() for t in top.get_xticklabels()} == {"$-D_s$", "$-D_d$", "$+D_d$",
                                                             "$+D_s$"}


def test_the_trajectory_figure_has_x_the_poincare_section_and_a_spectrum(orbit):
    fig = orbit.plot()
    texts = " ".join(t.get_text() for a in fig.axes for t in a.texts)
    for letter in "abcde":
        assert f"({letter})" in texts
    labels = " ".join(a.get_xlabel() + a.get_title() for a in fig.axes)
    assert "Poincaré section" in labels and "spectrum" in labels and "t/T" in labels


def test_the_spectrum_of_a_period_3_orbit_has_lines_at_multiples_of_a_third_of_omega_only():
    """Over whole multiples of 3 periods, tapered, a period-3 orbit's spectrum is lines at
    kω/3 and nothing between: the orbit at ω = 1.78 of the paper preset, where 5 untapered
    periods gave a continuum with a peak at 0.4ω."""
    import taichi_gear as tg
    from taichi_gear.trajectory_plots import spectrum

    result = tg.trajectory(1.78, 0.13, 0.25, preset="paper")
    assert result.n == 3  # near the paper's 3-1-1-1-1 at ω = 1.75 (MODEL.md §9)
    # the period from the strobe points themselves: they repeat after 3 periods, not 1
    x = result.strobe[:, 0]
    assert np.abs(x[3:] - x[:-3]).max() < 1e-6 < np.abs(x[1:] - x[:-1]).max()
    orders, amplitude, periods = spectrum(result)
    assert periods % 3 == 0 and periods >= 60
    keep = (orders > 0.1) & (orders <= 6)
    thirds = np.abs(orders * 3 - np.round(orders * 3)) * periods / 3  # bins from k/3
    on_line, between = amplitude[keep & (thirds < 0.5)], amplitude[keep & (thirds > 3)]
    assert between.max() < 1e-4 * on_line.max()
    first = orders[keep][np.argmax(amplitude[keep])]  # the strongest line: ω/3
    assert abs(first - 1 / 3) < 0.5 / periods


def test_the_time_axes_read_plain_periods_and_the_lines_of_x_are_labelled(orbit):
    fig = orbit.plot()
    ax_x = fig.axes[2]
    labels = [t.get_text() for t in ax_x.texts]
    assert {" $+D_s$", " $+D_d$", " $-D_d$", " $-D_s$"} <= set(labels)
    fig.canvas.draw()
    for ax in (fig.axes[2], fig.axes[4]):
        assert ax.xaxis.get_offset_text().get_text() == ""
        ticks = [float(t.get_text().replace("−", "-")) for t in ax.get_xticklabels()
                 if t.get_text()]
        assert max(ticks) > 100  # the periods themselves, not an offset from them


def test_the_paper_preset_shows_how_far_the_contact_lines_move():
    import taichi_gear as tg

    fig = tg.trajectory(0.6, 0.1, 0.25, preset="paper", **SHORT).plot()
    assert "range of" in " ".join(t.get_text() for t in fig.legends[0].get_texts())


def test_narrow_periodic_windows_are_labelled_too():
    from taichi_gear.plotting import periodic_windows

    codes = ["chaos"] * 98 + ["3-1-1-1-1"] * 2  # a window of 2% of the sweep
    windows = periodic_windows(np.arange(100.0), codes, [1] * 98 + [0] * 2)
    assert windows == [(98.0, 99.0, "3-1-1-1-1")]


@pytest.fixture(scope="module")
def diagram():
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.sweep import sweep

    return sweep(Axis("omega", 0.5, 2.5, 40), fixed={"F": 0.13}, **SHORT)


def test_the_sweep_panels_are_lettered_and_both_lines_are_drawn_in_their_colours(diagram):
    from matplotlib.colors import to_hex

    from taichi_gear.plotting import SECTION_COLOURS

    fig = diagram.plot()
    for ax, letter in zip(fig.axes, "abcd"):
        assert f"({letter})" in [t.get_text() for t in ax.texts]
    for ax in fig.axes[1:3]:
        colours = {to_hex(c.get_facecolor()[0]) for c in ax.collections}
        assert colours == set(SECTION_COLOURS)
        sizes = sorted(float(c.get_sizes()[0]) for c in ax.collections)
        assert sizes[1] == 2 * sizes[0]  # the first line's dots under and larger
        assert len(ax.get_legend().get_texts()) == 2


def test_a_far_reaching_branch_gets_a_scale_that_keeps_the_rest_readable():
    from taichi_gear.plotting import _pyplot, _robust_scale

    _, ax = _pyplot().subplots()
    data = np.r_[np.random.default_rng(0).normal(0, 1, 1000), np.linspace(5, 22, 80)]
    _robust_scale(ax, data)
    assert ax.get_yscale() == "symlog"
    _, ax2 = _pyplot().subplots()
    _robust_scale(ax2, np.random.default_rng(0).normal(0, 1, 1000))
    assert ax2.get_yscale() == "linear"


def test_the_map_says_its_numerics_and_greys_out_missing_tle(tmp_path):
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import InitialConditions, behaviour_map

    m = behaviour_map(Axis("omega", 0.5, 2.0, 4), Axis("F", 0.05, 0.2, 3),
                      ics=InitialConditions(2), **SHORT)
    m.tle[0, 0] = np.nan
    fig = m.plot()
    title = fig._suptitle.get_text()
    assert "100 + 64 mesh periods" in title and "TLE on" in title
    assert "exact integrator (closed form)" in title  # auto's choice on the piecewise preset
    assert "most of the 2 initial states reach" in fig.axes[0].get_title()
    image = fig.axes[1].get_images()[0]
    assert image.get_cmap().get_bad() is not None
    # a missing TLE reads as a neutral grey, neither white (TLE = 0) nor a colour of the scale
    r, g, b, _ = image.get_cmap().get_bad()
    assert r == g == b and 0.6 < r < 0.85


def test_the_tables_figure_shows_the_key_stiffness_on_a_linear_axis_and_the_backlash_once():
    from taichi_gear.mesh.cycle import paper_cycle

    fig = paper_cycle().plot()
    stiffness, backlash = fig.axes[0], fig.axes[3]
    assert stiffness.get_yscale() == "linear" and "10^8" in stiffness.get_ylabel()
    curves = [line for line in backlash.get_lines()
              if np.ptp(line.get_xdata()) > 0 and np.ptp(line.get_ydata()) > 0]
    assert len(curves) == 2 and len(fig.axes) == 8  # D once per zone; µm on a second scale
    assert "_" not in fig._suptitle.get_text().replace("$k_{av}$", "").replace(
        "$\\varepsilon_m$", "").replace("$T_p$", "")


def test_a_partial_maps_legend_shares_sum_to_all_cells_and_rare_codes_read_below_a_tenth():
    from taichi_gear.plotting import map_categories, share_text

    table = ["1-1-1-1-1", "chaos", "2-1-1-1-1"]
    index = np.full((40, 50), -1, np.int16)  # 2000 cells, 1000 not computed
    index[:20] = 0
    index[:1, :1] = 2  # one cell of 2000: 0.05%
    index[10:20] = 1
    _, _, labels = map_categories(table, index)
    shares = [float(label.rsplit("(", 1)[1].rstrip("%)").lstrip("<")) for label in labels]
    assert labels[-1] == "not computed (50.0%)"
    assert abs(sum(shares) - 100.0) < 0.2
    assert share_text(1, 3000) == "<0.1%" and share_text(0, 10) == "0.0%"
    assert share_text(3, 1000) == "0.3%"


def test_the_map_title_says_what_s_auto_and_the_counting_mean_and_the_tle_has_its_unit():
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map

    fig = behaviour_map(Axis("omega", 1.8, 2.0, 2), Axis("F", 0.1, 0.12, 2), **SHORT,
                        integrator="rk4").plot()
    title = fig._suptitle.get_text()
    assert "S auto (RK4 steps a period: the fewest of 256" in title
    assert "p-q-r-s: section-line crossings" in title
    assert "per unit of" in fig.axes[-1].get_ylabel()  # the TLE's colour bar


def test_spread_keeps_its_gap_and_stays_on_the_axis():
    from taichi_gear.plotting import spread

    out = spread(np.array([0.0, 0.01, 0.02, 0.5, 0.99, 1.0]), 0.05)
    assert np.all(np.diff(out) >= 0.05 - 1e-12) and out.min() >= 0.0 and out.max() <= 1.0
    np.testing.assert_array_equal(spread(np.array([0.1, 0.5]), 0.05), [0.1, 0.5])


def test_the_sweeps_bifurcation_labels_sit_above_panel_a_and_never_overlap(diagram):
    """Every label of panel (a) in the strip above it, none touching another: the figure
    can be matched to the table (the README's sweep had 10 readable letters of 41)."""
    fig = diagram.plot()
    ax = fig.axes[0]
    labels = {b.label for b in diagram.bifurcations}
    texts = [t for t in ax.texts if t.get_text() in labels]
    assert len(texts) >= 2
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in texts]
    top = ax.get_window_extent(renderer).y1
    assert all(b.y0 >= top for b in boxes)  # above the panel, clear of its data and windows
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), (a, b)


def legend_covers_data(ax) -> bool:
    """Whether any drawn point of the axes' lines falls inside its legend's box."""
    fig = ax.figure
    fig.canvas.draw()
    box = ax.get_legend().get_window_extent()
    for line in ax.get_lines():
        xy = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
        inside = ((xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0)
                  & (xy[:, 1] < box.y1))
        if inside.any():
            return True
    return False


def test_the_tables_figures_legends_cover_no_curve_and_the_title_names_the_contact_ratio():
    """The legend of panel (b), the elastic parts, once lay on the axial stiffness; and
    ε_m alone in the title read as the error coefficient ε."""
    from taichi_gear.mesh.cycle import paper_cycle

    fig = paper_cycle().plot()
    for ax in fig.axes:
        if ax.get_legend() is not None:
            assert not legend_covers_data(ax), ax.get_title()
    assert "contact ratio $\\varepsilon_m$" in fig._suptitle.get_text()


def test_the_code_legend_keeps_clear_of_the_next_panel_and_its_labels(tmp_path):
    """The legend beside the code map once touched the TLE panel's tick labels."""
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import InitialConditions, behaviour_map
    from taichi_gear.params import Numerics

    result = behaviour_map(Axis("omega", 1.8, 2.4, 12), Axis("eps", 0.1, 0.3, 6),
                           fixed={"F": 0.1}, ics=InitialConditions(4),
                           numerics=Numerics(**SHORT))
    fig = result.plot()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend = fig.axes[0].get_legend().get_window_extent(renderer)
    labels = fig.axes[1].get_tightbbox(renderer)  # the TLE panel with its tick labels
    assert labels.x0 - legend.x1 >= 0.15 * fig.dpi, (legend.x1, labels.x0)  # 0.15 inch


def test_the_spectrum_shows_its_last_multiple_of_omega_whole(orbit):
    """The axis ended at 6ω, cutting the peak there in half (third review, item 13)."""
    from taichi_gear.trajectory_plots import SPECTRUM_ORDERS

    fig = orbit.plot()
    spec = next(a for a in fig.axes if "spectrum" in a.get_title())
    lo, hi = spec.get_xlim()
    drawn = spec.lines[-1].get_xdata()
    assert lo == 0 and hi > SPECTRUM_ORDERS + 0.25 and drawn.max() > SPECTRUM_ORDERS + 0.25


def test_the_basin_fractions_of_a_single_value_are_drawn(tmp_path):
    """One value made a stack of areas over a single point, which draws nothing: the
    panel was blank (third review, item 12). It is a stacked bar, the fractions' heights."""
    import taichi_gear as tg

    b = tg.basins(tg.Axis("F", 0.1, 0.1, 1), (tg.Axis("x0", -1.5, 1.5, 8),
                                             tg.Axis("v0", -1.5, 1.5, 8)),
                  fixed={"omega": 2.0, "eps": 0.2}, **SHORT)
    fig = b.plot()
    top = fig.axes[0]
    bars = [p for p in top.patches if p.get_height() > 0]
    assert len(bars) >= 1
    heights = sorted(p.get_height() for p in bars)
    expected = sorted(v for v in [*b.fraction[0], b.unidentified[0]] if v > 0)
    np.testing.assert_allclose(heights, expected)
    lo, hi = top.get_xlim()
    assert lo < 0.1 < hi


def test_the_sweeps_windows_stay_apart_and_their_labels_never_overlap():
    """Adjacent periodic windows merged into one grey band, and the labels of narrow
    neighbours were drawn over each other (third review, item 10): successive windows
    alternate their shade, and a label is drawn only where it has room, widest first."""
    from matplotlib.colors import to_hex

    from taichi_gear.plotting import WINDOW_SHADES, _label_windows, _pyplot

    fig, ax = _pyplot().subplots(figsize=(8.0, 3.0))
    ax.set_xlim(0.0, 1.0)
    windows = [(0.10, 0.30, "2-1-1-1-1"), (0.30, 0.50, "3-1-1-1-1"), (0.501, 0.503, "6-2-3-2-2"),
               (0.504, 0.506, "6-2-2-2-2"), (0.60, 0.61, "4-1-1-1-1")]
    _label_windows(ax, windows)
    shades = [to_hex(p.get_facecolor()) for p in ax.patches]
    assert shades == [to_hex(WINDOW_SHADES[i % 2]) for i in range(len(windows))]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    labels = {t.get_text(): t.get_window_extent(renderer) for t in ax.texts}
    assert {"2-1-1-1-1", "3-1-1-1-1", "4-1-1-1-1"} <= set(labels)
    assert len({"6-2-3-2-2", "6-2-2-2-2"} & set(labels)) == 1  # one of the two neighbours
    boxes = list(labels.values())
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), (a, b)


def test_the_sweeps_orbit_legend_lies_below_the_panels_and_letters_read_over_lines(diagram):
    """Panel (a)'s legend sat over its data (third review, item 10); the letter (d) sat on
    the TLE's zero line."""
    fig = diagram.plot()
    assert fig.axes[0].get_legend() is None and len(fig.legends) == 1
    assert "stable orbit" in [t.get_text() for t in fig.legends[0].get_texts()]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    assert all(not legend.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes)
    letter = next(t for t in fig.axes[3].texts if t.get_text() == "(d)")
    assert letter.get_bbox_patch() is not None and letter.get_bbox_patch().get_facecolor()[:3] == (1, 1, 1)


def test_a_basin_of_a_few_cells_reads_by_its_cells_and_the_legend_lies_below_the_basin():
    """A two-cell chaotic attractor read `chaos: 0.0% ± 0.0%`, and the legend beside the
    basin left a wide gap before the TLE panel (third review, item 12)."""
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map
    from taichi_gear.wording import fraction_text

    assert fraction_text(2 / 10000, 1.4e-4, 2) == "2 cells, <0.1%"
    assert fraction_text(0.688, 0.0046, 6880) == "68.8% ± 0.5%"
    result = behaviour_map(Axis("x0", -1.5, 1.5, 12), Axis("v0", -1.5, 1.5, 10),
                           fixed={"omega": 2.0, "F": 0.1, "eps": 0.2}, **SHORT)
    fig = result.plot()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    basin, tle = fig.axes[0], fig.axes[1]
    legend = basin.get_legend().get_window_extent(renderer)
    assert legend.y1 < basin.get_window_extent(renderer).y0  # below the basin
    gap = tle.get_window_extent(renderer).x0 - basin.get_window_extent(renderer).x1
    assert gap < 0.15 * fig.bbox.width


def test_panel_e_says_where_the_mesh_force_has_the_other_sides_sign_in_contact():
    """F_m = h (k (x − D) + ξ v) turns negative in drive-side contact while x falls back to
    D (issue 38, item 5): panel (e) says so; a force of the contact's own sign gets no note."""
    from taichi_gear.conventions import (
        STATE_DISENGAGED,
        STATE_DOUBLE_BACK,
        STATE_SINGLE_DRIVE,
    )
    from taichi_gear.trajectory_plots import sign_change_note

    state = np.array([STATE_SINGLE_DRIVE] * 3 + [STATE_DISENGAGED] * 2 + [STATE_DOUBLE_BACK] * 3)
    force = np.array([0.5, 0.1, -0.12, 0.0, 0.0, -0.4, -0.1, 0.05])
    note = sign_change_note(force, state)
    assert note.startswith("$F_m$ down to -0.12 in drive-side contact, up to +0.05 in "
                           "back-side contact") and "contact ends at" in note
    assert sign_change_note(np.abs(force) * np.where(state == STATE_DOUBLE_BACK, -1, 1),
                            state) is None
