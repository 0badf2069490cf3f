"""The map page's figures: the code map, the TLE map and (an ``--ics`` map) the count of
attractors found, on shared ranges, as images.

The maps are images (``image_rgba`` for the codes, ``image`` for the TLE): the browser
draws a map of millions of cells as one canvas bitmap, and the hover readout looks the
cell's values up in the same arrays. The colours are the PNG figure's (plotting,
map_plots), their legend's shares those of the whole map. ``MapView.refresh`` puts the
cells of a reloaded file (a map being written, by ``map`` or a batch, that gained tiles)
into the same figures.
"""

from __future__ import annotations

import html

import numpy as np

from taichi_gear.plotting import NOT_COMPUTED_COLOUR
from taichi_gear.point_fields import HOVER_VALUES, dataset_values

from . import session

FRAME = {"frame_width": 420, "frame_height": 320, "min_border_left": 70,
         "min_border_right": 20, "min_border_top": 30, "min_border_bottom": 50}
TOOLS = "pan,wheel_zoom,box_zoom,reset,tap"
#: The 0-1 test's K in the hover's data where the test did not run (a periodic cell).
NOT_RUN = -1.0
#: An engineering value in the hover's data where the file has NaN: Bokeh's hover writes
#: NaN itself, before any formatter sees it, so the formatter (MISSING_JS) gets MISSING
#: instead and says what NaN means there (no back-side impact), or NOT_COMPUTED where the
#: cell has no engineering values (hover_values).
MISSING = -1e300
NOT_COMPUTED = -2e300
#: The number in its tooltip's format (Bokeh's notation, of the form 0.0000 or 0.0%:
#: tests/explore/test_explore.py checks that every format is), or what is missing.
MISSING_JS = """
if (value < -1.5e300) { return 'not computed'; }
if (value < -0.5e300) { return missing; }
const decimals = (format.split('.')[1] || '').replace('%', '').length;
return format.endsWith('%') ? (100 * value).toFixed(decimals) + '%' : value.toFixed(decimals);
"""


def rgba(colours: list, category: np.ndarray) -> np.ndarray:
    """(…) uint32 RGBA image of ``category`` indices into the hex ``colours``."""
    table = np.array([[int(c[1:3], 16), int(c[3:5], 16), int(c[5:7], 16), 255]
                      for c in colours], dtype=np.uint8)
    pixels = np.ascontiguousarray(table[category])
    return pixels.view(np.uint32).reshape(category.shape)


def legend_html(colours: list, labels: list) -> str:
    rows = [f'<div><span style="display:inline-block;width:12px;height:12px;'
            f'background:{c};border:1px solid #999;margin-right:6px"></span>'
            f'{html.escape(label)}</div>' for c, label in zip(colours, labels)]
    return '<div style="font-size:11px;line-height:15px">' + "".join(rows) + "</div>"


def _tle_palette() -> list:
    """The PNG's continuous colours of the TLE (matplotlib's RdBu_r), as 256 hex colours."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    cmap = colormaps["RdBu_r"]
    return [to_hex(cmap(i / 255)) for i in range(256)]


TLE_PALETTE = _tle_palette()
#: The TLE scale reaches this quantile of |TLE| (beyond it the end colours): one wild
#: value, a slowly diverging point, cannot wash the rest of the map out to white.
TLE_QUANTILE = 0.99
#: Cells a side of the grid the TLE = 0 line is drawn on, at most.
CONTOUR_CELLS = 256


def tle_limit(tle: np.ndarray) -> float:
    """The half-range of the TLE colour scale, symmetric about 0."""
    finite = np.abs(tle[np.isfinite(tle)])
    if finite.size == 0:
        return 1.0
    return max(float(np.quantile(finite, TLE_QUANTILE)), 1e-12)


def zero_line(fig, x: np.ndarray, y: np.ndarray, tle: np.ndarray):
    """The TLE = 0 line over the TLE map (cells at x, y), drawn on at most CONTOUR_CELLS
    a side, so that it stays light to send and to draw; None where the TLE has no zero."""
    if not (np.nanmin(tle) < 0 < np.nanmax(tle) and min(tle.shape) > 1):
        return None
    sy, sx = (max(1, -(-n // CONTOUR_CELLS)) for n in tle.shape)
    zero = fig.contour(x[::sx], y[::sy], np.ma.masked_invalid(tle[::sy, ::sx]),
                       levels=[0.0], line_color="#000000", line_width=1)
    zero.name = "tle-zero"
    return zero


def cell_data(result) -> tuple[dict, list, list]:
    """The image columns of the map's cells as shown (at most session.MAX_DISPLAY a side),
    and the legend's colours and labels (of the whole map, as the PNG has them)."""
    from taichi_gear.plotting import map_categories

    r = result
    rows = session.display_indices(r.y.values)
    cols = session.display_indices(r.x.values)
    pick = np.ix_(rows, cols)
    category, colours, labels = map_categories(r.code_table, r.code_index)
    x_lo, x_hi = sorted(session.cell_edges(r.x.values))
    y_lo, y_hi = sorted(session.cell_edges(r.y.values))
    xv, yv = np.meshgrid(r.x.values[cols], r.y.values[rows])
    tle = r.tle[pick].astype(np.float64)
    data = {"image": [rgba(colours, category[pick])], "tle_image": [tle],
            "code": [r.code_index[pick].astype(np.int32)], "tle": [tle],
            "attractors": [r.n_attractors[pick].astype(np.int32)],
            # K in [0, 1]; -1 where the test did not run (the hover says so: Bokeh's
            # hover writes NaN itself, before any formatter sees it)
            "zero_one": [np.where(np.isfinite(r.zero_one[pick]), r.zero_one[pick],
                                  NOT_RUN).astype(np.float64)],
            **{name: [hover_values(r, name, pick)] for name, *_ in HOVER_VALUES},
            "xval": [xv], "yval": [yv],
            "x": [x_lo], "y": [y_lo], "dw": [x_hi - x_lo], "dh": [y_hi - y_lo]}
    return data, colours, labels


def hover_values(r, name: str, pick) -> np.ndarray:
    """The cells' values of dataset ``name`` for the hover: NOT_COMPUTED where the cell's
    engineering values were not computed (a tile not done, a file of an earlier version:
    its F_m is NaN), MISSING where the file has NaN otherwise (no back-side impact)."""
    values = dataset_values(r, name)[pick].astype(np.float64)
    computed = (r.code_index[pick] >= 0) & np.isfinite(r.fm_max[pick])
    return np.where(computed, np.where(np.isnan(values), MISSING, values), NOT_COMPUTED)


class MapView:
    """The figures of a map file, their cells in one ColumnDataSource (``cells``); the
    inspected point's ring (``picked``), a line sweep's row or column (``markers``) and the
    cell a linked sweep's hover points at (``highlight``) drawn over every map."""

    def __init__(self, result, on_tap):
        from bokeh.models import (
            ColorBar,
            ColumnDataSource,
            CustomJSHover,
            Div,
            HoverTool,
            LinearColorMapper,
            Range1d,
            Span,
        )

        r = result
        data, colours, labels = cell_data(r)
        self.cells = ColumnDataSource(data)
        self.code_text = CustomJSHover(args={"table": list(r.code_table)}, code=(
            "return value < 0 ? 'not computed' : table[value]"))
        # the 0-1 test runs only where the motion is not periodic (K is NaN elsewhere)
        self.zero_one_text = CustomJSHover(code=(
            "return value >= 0 ? value.toFixed(2) : 'not run (periodic)'"))
        self.formatters = {"@code": self.code_text, "@zero_one": self.zero_one_text,
                           **{f"@{name}": CustomJSHover(args={"missing": missing},
                                                        code=MISSING_JS)
                              for name, _, _, missing in HOVER_VALUES}}
        self.tooltips = [(session.NAMES[r.x.name], "@xval{0.000000}"),
                         (session.NAMES[r.y.name], "@yval{0.000000}"),
                         ("code", "@code{custom}"), ("TLE", "@tle{+0.000000}"),
                         ("attractors", "@attractors"), ("0-1 test K", "@zero_one{custom}"),
                         *((tip, f"@{name}{{{form}}}") for name, tip, form, _ in HOVER_VALUES)]
        # reset goes to the whole map, also on a page opened zoomed in (urls)
        edges = {a: (data[a][0], data[a][0] + data[d][0]) for a, d in (("x", "dw"), ("y", "dh"))}
        self.x_range, self.y_range = (
            Range1d(*edges[a], reset_start=edges[a][0], reset_end=edges[a][1],
                    name=f"map-{a}-range") for a in "xy")
        self.figures = [self._figure(name, title, on_tap) for name, title in
                        (("code-map", "n-p-q-r-s code"), ("tle-map", "top Lyapunov exponent"))]
        images = [self.figures[0].image_rgba(image="image", x="x", y="y", dw="dw", dh="dh",
                                             source=self.cells)]
        limit = tle_limit(data["tle"][0])  # of the cells shown (all, up to 1024 a side)
        self.tle_colours = LinearColorMapper(palette=TLE_PALETTE, low=-limit, high=limit,
                                             nan_color="#bdbdbd")  # red > 0
        images.append(self.figures[1].image(image="tle_image", x="x", y="y", dw="dw", dh="dh",
                                            source=self.cells, color_mapper=self.tle_colours))
        for fig, image in zip(self.figures, images):  # the readout of the cells, not the marks
            fig.add_tools(HoverTool(tooltips=self.tooltips,
                                    formatters=self.formatters, renderers=[image]))
        self.zero = None
        if np.isfinite(r.tle).any():
            self.figures[1].add_layout(ColorBar(color_mapper=self.tle_colours, width=10),
                                       "right")
            self.zero = zero_line(self.figures[1], data["xval"][0][0],
                                  data["yval"][0][:, 0], data["tle"][0])
        else:  # --no-lyapunov: say so, rather than a grey map under a made-up scale
            self.figures[1].title.text = "top Lyapunov exponent: not computed (--no-lyapunov)"
        if r.curves is not None and r.curves.count:
            draw_curves(self.figures, r.curves)
        self.count_map = self._attractor_map(r, on_tap) if r.ics.count > 1 else None
        self.picked = ColumnDataSource({"x": [], "y": []})
        self.highlight = ColumnDataSource({"x": [], "y": [], "w": [], "h": []},
                                          name="sweep-highlight")
        self.markers = []  # the row or column of the last line sweep, on every map
        for fig in self.all_figures:
            fig.rect("x", "y", width="w", height="h", source=self.highlight, fill_alpha=0,
                     line_color="#ffffff", line_width=3)
            fig.scatter("x", "y", source=self.picked, marker="circle_x", size=14,
                        fill_color=None, line_color="#ffffff", line_width=2)
            for dimension in ("width", "height"):
                span = Span(location=0.0, dimension=dimension, line_color="#ffffff",
                            line_width=3, line_alpha=0.9, visible=False)
                fig.add_layout(span)
                self.markers.append(span)
        self.legend = Div(name="legend", text=legend_html(colours, labels), width=160)
        self.note = Div(name="map-note", text=self._note(r), width=420)

    @property
    def all_figures(self) -> list:
        return self.figures + ([self.count_map] if self.count_map is not None else [])

    @staticmethod
    def _note(r) -> str:
        rows, cols = (session.display_indices(a.values).size for a in (r.y, r.x))
        shown = "" if (rows, cols) == (r.y.num, r.x.num) else (
            f" (shown at {cols}×{rows} of its {r.x.num}×{r.y.num} cells)")
        return f"{r.x.num}×{r.y.num} map{shown}"

    def _figure(self, name: str, title: str, on_tap):
        from bokeh.events import Tap
        from bokeh.plotting import figure

        fig = figure(name=name, title=title, tools=TOOLS, active_scroll="wheel_zoom",
                     x_range=self.x_range,
                     y_range=self.y_range, x_axis_label=self.tooltips[0][0],
                     y_axis_label=self.tooltips[1][0], css_classes=[name], **FRAME)
        fig.on_event(Tap, on_tap)
        return fig

    def _attractor_map(self, r, on_tap):
        """How many attractors the initial states of each cell reached (an --ics map)."""
        from bokeh.models import (
            ColorBar,
            HoverTool,
            LinearColorMapper,
            NumeralTickFormatter,
            SingleIntervalTicker,
        )

        fig = self._figure("attractor-map", f"coexisting attractors ({r.ics.count} initial "
                           "states)", on_tap)
        self.counts = LinearColorMapper(palette=["#000000"], low_color=NOT_COMPUTED_COLOUR)
        self._count_scale(r)
        mapper = self.counts
        image = fig.image(image="attractors", x="x", y="y", dw="dw", dh="dh",
                          source=self.cells, color_mapper=mapper)
        fig.add_tools(HoverTool(tooltips=self.tooltips, formatters=self.formatters,
                                renderers=[image]))
        # a tick on each whole count, none between (the counts are integers)
        fig.add_layout(ColorBar(color_mapper=mapper, width=10, title="attractors",
                                ticker=SingleIntervalTicker(interval=1),
                                formatter=NumeralTickFormatter(format="0")), "right")
        return fig

    def _count_scale(self, r) -> None:
        """The PNG's viridis colours of 1 … the most attractors found (0: not computed)."""
        from matplotlib import colormaps
        from matplotlib.colors import to_hex

        most = max(int(r.n_attractors.max()), 1)
        viridis = colormaps["viridis"].resampled(most)
        self.counts.update(palette=[to_hex(viridis(i)) for i in range(most)], low=0.5,
                           high=most + 0.5)

    def refresh(self, result) -> None:
        """The cells, legend, TLE scale and note of ``result`` (the same file, re-read)."""
        data, colours, labels = cell_data(result)
        self.cells.data = data
        self.code_text.args = {"table": list(result.code_table)}
        limit = tle_limit(data["tle"][0])
        self.tle_colours.update(low=-limit, high=limit)
        self.legend.text = legend_html(colours, labels)
        self.note.text = self._note(result)
        if self.count_map is not None:
            self._count_scale(result)
        if self.zero is not None:  # the TLE = 0 line of the new cells
            self.figures[1].renderers.remove(self.zero)
            self.zero = None
        if np.isfinite(result.tle).any():
            self.zero = zero_line(self.figures[1], data["xval"][0][0],
                                  data["yval"][0][:, 0], data["tle"][0])

    def fit(self, width: int, height: int) -> None:
        """Each map's frame of ``width`` × ``height`` pixels (the page's share of the
        window: page.fitted_sizes)."""
        for fig in self.all_figures:
            fig.update(frame_width=int(width), frame_height=int(height))
        self.note.width = int(width)

    def cell_size(self, result) -> tuple[float, float]:
        """The width and height of a cell (for the highlight of a linked sweep's point)."""
        return tuple(float(np.ptp(session.cell_edges(a.values))) / a.num
                     for a in (result.x, result.y))


def draw_curves(figures, table) -> None:
    """The map's bifurcation curves over both maps, one style per kind (as in the PNG
    figure, plotting.CURVE_STYLES), hovered for their kind, period and codes."""
    from bokeh.models import ColumnDataSource, HoverTool

    from taichi_gear.plotting import CURVE_STYLES

    dashes = {"-": "solid", "--": "dashed", ":": "dotted", "-.": "dashdot"}
    by_label: dict = {}
    for c in range(table.count):
        d = {k: v[table.rows(c)] for k, v in table.data.items()}
        label = d["kind"][0] + (f" {d['line'][0]}" if d["line"][0] else "")
        lines = by_label.setdefault(label, {"xs": [], "ys": [], "curve": [], "n": [],
                                            "codes": []})
        lines["xs"].append(list(d["x_value"]))
        lines["ys"].append(list(d["y_value"]))
        lines["curve"].append(c)
        lines["n"].append(int(d["n"][0]))
        lines["codes"].append(f"{d['code_before'][0]} | {d['code_after'][0]}")
    for fig in figures:
        drawn = []
        for label, lines in sorted(by_label.items()):
            colour, style = CURVE_STYLES.get(label, ("#4d4d4d", "-."))
            source = ColumnDataSource({**lines, "kind": [label] * len(lines["xs"])})
            drawn.append(fig.multi_line("xs", "ys", source=source, line_color=colour,
                                        line_dash=dashes[style], line_width=2,
                                        name=f"curves {label}"))
        fig.add_tools(HoverTool(renderers=drawn, line_policy="nearest", tooltips=[
            ("curve", "@curve: @kind"), ("period", "@n"), ("codes either side", "@codes")]))
