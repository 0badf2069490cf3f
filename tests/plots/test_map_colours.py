"""A code's colour in a map: the same in every map, the published figures' where they have
one, never alike for two codes of one map, never a fixed category's.

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""




# ---------------------------------------------------------------- 2. stable map colours


def _legend_colours(fig):
    from matplotlib.colors import to_hex

    legend = fig.axes[0].get_legend()
    return {t.get_text().split(" (")[0]: to_hex(p.get_facecolor())
            for t, p in zip(legend.get_texts(), legend.get_patches())}


def test_a_code_has_the_same_colour_in_every_map_whatever_its_rank():
    import matplotlib

    matplotlib.use("Agg")
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import InitialConditions, empty_result, plan_map
    from taichi_gear.plotting import plot_map

    colours = []
    for common in (0, 1):  # first 1-1-1-1-1 is the most frequent code, then 3-1-1-1-1
        plan = plan_map(Axis("omega", 0.5, 2.0, 4), Axis("F", 0.05, 0.2, 3), tile_points=12)
        result = empty_result(plan, InitialConditions())
        result.code_table = ["1-1-1-1-1", "3-1-1-1-1", "chaos"]
        result.code_index[:] = common
        result.code_index[0, :2] = 1 - common
        result.code_index[2, 3] = 2
        result.tile_done[:] = 1
        colours.append(_legend_colours(plot_map(result)))
    assert colours[0] == colours[1]
    assert colours[0]["1-1-1-1-1"] != colours[0]["3-1-1-1-1"]
    assert colours[0]["chaos"] == "#000000"


def test_the_colours_of_codes_stay_those_of_the_published_figures():
    """A code keeps its colour from one version to the next, as the figures in docs/ show
    them: a change of the colour scheme must be made on purpose, here."""
    from taichi_gear.plotting import code_colour

    assert code_colour("1-1-1-1-1") == "#1f77b4"  # the common codes: matplotlib's tab10
    assert code_colour("2-1-1-1-1") == "#d62728"
    assert code_colour("3-1-1-1-1") == "#2ca02c"
    # rare codes, coloured from their CRC-32: the 6-2-2-2-2 of the README's map
    assert code_colour("6-2-2-2-2") == "#6ae60b"
    assert code_colour("7-3-2-2-1") == "#46e60b"


def test_the_codes_of_one_map_never_look_alike_and_no_rare_code_looks_common():
    """CIE76 ΔE ≥ 30 (another colour, not a shade) between a rare code and every common or
    fixed colour, and at least 25 between the periodic codes of a legend (the farthest of
    256 candidates, where a crowded map leaves none at 30): no more near-identical greens
    (3-1-1-1-1, 1-2-0-1-0, 4-4-0-4-0, 6-2-2-2-2), and 2-2-2-2-2 is not pink."""
    import numpy as np

    from taichi_gear.plotting import (
        COMMON_CODES,
        KIND_COLOURS,
        RESERVED_DISTANCE,
        code_colour,
        lab,
        map_categories,
    )

    codes = ["3-1-1-1-1", "1-2-0-1-0", "4-4-0-4-0", "6-2-2-2-2", "2-2-0-1-0", "4-2-2-2-2",
             "5-3-1-2-1", "8-4-4-4-4", "2-1-0-2-0", "1-3-0-1-0", "1-3-0-2-0", "7-3-2-2-1",
             "2-2-2-2-2", "3-2-1-2-1"]
    index = np.repeat(np.arange(len(codes)), np.arange(len(codes), 0, -1))[None, :]
    _, colours, labels = map_categories(codes, index)
    shown = np.array([lab(c) for c in colours[:len(codes)]])
    gaps = np.linalg.norm(shown[:, None] - shown[None], axis=2) + 1e9 * np.eye(len(codes))
    assert gaps.min() >= 25.0, labels
    assert np.linalg.norm(lab(code_colour("2-2-2-2-2")) - lab(KIND_COLOURS["diverged"])) > 30
    fixed = [lab(c) for c in (*[code_colour(c) for c in COMMON_CODES], *KIND_COLOURS.values())]
    for code in (f"{n}-{p}-1-{r}-0" for n in range(3, 9) for p in range(4) for r in range(4)):
        if code not in COMMON_CODES:
            nearest = min(np.linalg.norm(lab(code_colour(code)) - f) for f in fixed)
            assert nearest >= RESERVED_DISTANCE, code


def test_no_periodic_code_gets_the_colour_of_a_fixed_category():
    from matplotlib.colors import to_rgb

    from taichi_gear.plotting import (
        KIND_COLOURS,
        NOT_COMPUTED_COLOUR,
        OTHER_CODES_COLOUR,
        code_colour,
    )

    fixed = [to_rgb(c) for c in (*KIND_COLOURS.values(), OTHER_CODES_COLOUR, NOT_COMPUTED_COLOUR)]
    codes = [f"{n}-{p}-{q}-{r}-{s}" for n in range(1, 9) for p in range(4) for q in range(4)
             for r in range(4) for s in range(4)]
    for code in codes:
        rgb = to_rgb(code_colour(code))
        nearest = min(sum((a - b) ** 2 for a, b in zip(rgb, f)) ** 0.5 for f in fixed)
        assert nearest > 0.15, (code, code_colour(code))


def test_other_codes_have_a_colour_of_their_own():
    """Their beige lay ΔE 16 from white and close to 1-2-0-0-0's peach (third review,
    item 11): now ΔE ≥ 30 from every common code's colour and every fixed category's."""
    import numpy as np

    from taichi_gear.plotting import (
        COMMON_COLOURS,
        KIND_COLOURS,
        NOT_COMPUTED_COLOUR,
        OTHER_CODES_COLOUR,
        RESERVED_DISTANCE,
        lab,
    )

    others = [*COMMON_COLOURS, *KIND_COLOURS.values(), NOT_COMPUTED_COLOUR]
    nearest = min(np.linalg.norm(lab(OTHER_CODES_COLOUR) - lab(c)) for c in others)
    assert nearest >= RESERVED_DISTANCE


def test_a_map_over_a_reversed_axis_reads_upwards_with_its_cells_where_they_belong():
    """F given from 0.2 down to 0.05 drew an F axis that fell upwards (third review,
    item 11)."""
    import matplotlib

    matplotlib.use("Agg")
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map
    from taichi_gear.params import Numerics

    result = behaviour_map(Axis("omega", 2.0, 0.5, 3), Axis("F", 0.2, 0.05, 2),
                           fixed={"eps": 0.25}, numerics=Numerics(transient=100, record=64))
    fig = result.plot()
    for ax in fig.axes[:2]:
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        assert x0 < x1 and y0 < y1
        image = ax.get_images()[0]
        left, right, bottom, _top = image.get_extent()
        assert (left, bottom) == (result.x.values[0] + 0.375, result.y.values[0] + 0.075)
        assert {round(x0, 9), round(x1, 9)} == {round(left, 9), round(right, 9)}
