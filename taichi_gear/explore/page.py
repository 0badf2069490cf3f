"""The explorer's page: one Bokeh document per browser tab.

The maps are images (``image_rgba`` for the codes, ``image`` for the TLE): the browser
draws a map of millions of cells as one canvas bitmap, and the hover readout looks the
cell's values up in the same arrays. A click hands the request to the one compute thread
(Taichi's kernels are launched from it alone), says on the page that it computes, and
updates the panels when the work is done (a request behind another tab's says it is
queued). While a request of this page runs, the page refuses another. Every request is
checked first (session.point_of, session.line_of); a refused or failed one puts its
message on the page, and the server goes on.

A result's files (HDF5 and figure) are written when a download asks for them, not after
every result: the page is free for the next click as soon as a result is shown. When the
tab closes, its folder of downloads and its results go with it.
"""

from __future__ import annotations

import html
import secrets
import shutil
import time
import weakref
from functools import partial
from pathlib import Path

import numpy as np

from taichi_gear.conventions import SECTIONS, STATE_NAMES, section_levels
from taichi_gear.errors import UserError
from taichi_gear.plotting import STATE_COLOURS, map_categories

from . import session

FRAME = {"frame_width": 420, "frame_height": 320, "min_border_left": 70,
         "min_border_right": 20, "min_border_top": 30, "min_border_bottom": 50}
TOOLS = "pan,wheel_zoom,box_zoom,reset,tap"
#: Seconds between two progress updates of a sweep on the page.
PROGRESS_EVERY = 0.25
#: Download names a page can offer (served by server.DownloadHandler).
DOWNLOADS = ("trajectory.h5", "trajectory.png", "sweep.h5", "sweep.png")
#: The open pages by their download token (server.DownloadHandler asks them for files).
PAGES: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
#: The section lines' names on the phase portrait (MODEL.md §4).
SECTION_NAMES = {"p": "+Ds", "q": "−Ds", "r": "+Dd", "s": "−Dd"}
#: Short parameter names of the download names (trajectory_w0.9627_F0.1354_e0.25.h5).
SHORT_NAMES = {"omega": "w", "F": "F", "eps": "e", "x0": "x", "v0": "v"}
#: What a click does on a map, by the mode button's index.
CLICK_MODES = {0: None, 1: "row", 2: "column"}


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


def zero_line(fig, x: np.ndarray, y: np.ndarray, tle: np.ndarray) -> None:
    """The TLE = 0 line over the TLE map (cells at x, y), drawn on at most CONTOUR_CELLS
    a side, so that it stays light to send and to draw."""
    if not (np.nanmin(tle) < 0 < np.nanmax(tle) and min(tle.shape) > 1):
        return
    sy, sx = (max(1, -(-n // CONTOUR_CELLS)) for n in tle.shape)
    zero = fig.contour(x[::sx], y[::sy], np.ma.masked_invalid(tle[::sy, ::sx]),
                       levels=[0.0], line_color="#000000", line_width=1)
    zero.name = "tle-zero"


class PageClosed(Exception):
    """Raised in a running job whose tab has closed, to stop it."""


class Page:
    """The document of one tab: its models, its state (busy or not), its callbacks."""

    def __init__(self, doc, source: session.Source, workspace: Path, executor):
        from bokeh.models import Div

        self.doc, self.source, self.executor = doc, source, executor
        self.token = secrets.token_hex(8)  # this tab's folder of downloads
        self.folder = Path(workspace) / self.token
        self.folder.mkdir(parents=True, exist_ok=True)
        self.busy = False
        self.closed = False
        self.pending: set = set()  # this tab's futures, cancelled when it closes
        self.computed: dict = {}  # "trajectory"/"sweep": (result, save-as name, number)
        self.written: dict = {}  # download name: the number of the result its file holds
        self.results = 0  # results offered so far: each one's number
        self.starting = None  # a queued request's "computing" line, shown when it runs
        PAGES[self.token] = self
        doc.on_session_destroyed(self._closed)
        self.status = Div(name="status", text="click a point to inspect it", width=620,
                          css_classes=["status"])
        self.summary = Div(name="point-summary", text="", width=460,
                           css_classes=["point-summary"])
        self.point_links = Div(name="point-downloads", text="", width=460,
                               css_classes=["point-downloads"])
        self.sweep_status = Div(name="sweep-status", text="", width=560)
        self.sweep_figure = Div(name="sweep-figure", text="<i>sweep along a row or a column "
                                "of the map: its diagram comes here</i>", width=620)
        self.sweep_links = Div(name="sweep-downloads", text="", width=560)
        self.mode = None
        self.picked = None  # where the inspected point is drawn (a marker, or a line)
        doc.title = f"taichi-gear explore {source.path.name}"
        doc.add_root(self._layout())

    # ------------------------------------------------------------------ layout

    def _layout(self):
        from bokeh.layouts import column, row
        from bokeh.models import Div, RadioButtonGroup

        header = Div(name="header", width=900, text=(
            f"<b>{html.escape(self.source.path.name)}</b>: a {self.source.kind} at "
            f"{html.escape(session.context(self.source))}. Hover for a point's values; "
            "click to inspect it."))
        if self.source.kind == "map":
            left = self._map_panel()
            self.mode = RadioButtonGroup(name="mode", labels=["inspect point",
                                                              "sweep along row",
                                                              "sweep along column"], active=0)
            controls = row(Div(text="a click does:"), self.mode)
        else:
            left = self._sweep_panel()
            controls = Div(text="")
        right = self._trajectory_panel()
        return column(header, row(controls, column(self.status, self.sweep_status,
                                                   self.sweep_links)), row(left, right))

    def _map_panel(self):
        from bokeh.events import Tap
        from bokeh.layouts import column, row
        from bokeh.models import (
            ColorBar,
            CustomJSHover,
            Div,
            HoverTool,
            LinearColorMapper,
            Range1d,
            Span,
            TabPanel,
            Tabs,
        )
        from bokeh.plotting import figure

        r = self.source.result
        rows = session.display_indices(r.y.values)
        cols = session.display_indices(r.x.values)
        pick = np.ix_(rows, cols)
        code = r.code_index[pick].astype(np.int32)
        # colours and shares of the whole map, as the PNG has them; then the cells shown
        category, colours, labels = map_categories(r.code_table, r.code_index)
        category = category[pick]
        x_lo, x_hi = sorted(session.cell_edges(r.x.values))
        y_lo, y_hi = sorted(session.cell_edges(r.y.values))
        xv, yv = np.meshgrid(r.x.values[cols], r.y.values[rows])
        tle = r.tle[pick].astype(np.float64)
        data = {"image": [rgba(colours, category)], "tle_image": [tle], "code": [code],
                "tle": [tle], "attractors": [r.n_attractors[pick].astype(np.int32)],
                "zero_one": [r.zero_one[pick].astype(np.float64)],
                "xval": [xv], "yval": [yv],
                "x": [x_lo], "y": [y_lo], "dw": [x_hi - x_lo], "dh": [y_hi - y_lo]}
        code_text = CustomJSHover(args={"table": list(r.code_table)}, code=(
            "return value < 0 ? 'not computed' : table[value]"))
        tooltips = [(session.NAMES[r.x.name], "@xval{0.000000}"),
                    (session.NAMES[r.y.name], "@yval{0.000000}"),
                    ("code", "@code{custom}"), ("TLE", "@tle{+0.000000}"),
                    ("attractors", "@attractors"), ("0-1 test K", "@zero_one{0.00}")]
        x_range, y_range = Range1d(x_lo, x_hi), Range1d(y_lo, y_hi)
        figures = []
        for name, title in (("code-map", "n-p-q-r-s code"), ("tle-map", "top Lyapunov exponent")):
            fig = figure(name=name, title=title, tools=TOOLS, x_range=x_range,
                         y_range=y_range, x_axis_label=session.NAMES[r.x.name],
                         y_axis_label=session.NAMES[r.y.name],
                         css_classes=[name], **FRAME)
            fig.on_event(Tap, self._on_map_tap)
            figures.append(fig)
        images = [figures[0].image_rgba(image="image", x="x", y="y", dw="dw", dh="dh",
                                        source=data)]
        limit = tle_limit(tle)  # of the cells shown (all, up to 1024 a side)
        mapper = LinearColorMapper(palette=TLE_PALETTE, low=-limit, high=limit,  # red > 0
                                   nan_color="#bdbdbd")
        images.append(figures[1].image(image="tle_image", x="x", y="y", dw="dw", dh="dh",
                                       source=data, color_mapper=mapper))
        for fig, image in zip(figures, images):  # the readout of the cells, not the marks
            fig.add_tools(HoverTool(tooltips=tooltips, formatters={"@code": code_text},
                                    renderers=[image]))
        if np.isfinite(r.tle).any():
            figures[1].add_layout(ColorBar(color_mapper=mapper, width=10), "right")
            zero_line(figures[1], xv[0], yv[:, 0], tle)
        else:  # --no-lyapunov: say so, rather than a grey map under a made-up scale
            figures[1].title.text = "top Lyapunov exponent: not computed (--no-lyapunov)"
        if r.curves is not None and r.curves.count:
            self._draw_curves(figures, r.curves)
        from bokeh.models import ColumnDataSource

        self.picked = ColumnDataSource({"x": [], "y": []})
        self.markers = []  # the row or column of the last line sweep, on both maps
        for fig in figures:
            fig.scatter("x", "y", source=self.picked, marker="circle_x", size=14,
                        fill_color=None, line_color="#ffffff", line_width=2)
            for dimension in ("width", "height"):
                span = Span(location=0.0, dimension=dimension, line_color="#ffffff",
                            line_width=3, line_alpha=0.9, visible=False)
                fig.add_layout(span)
                self.markers.append(span)
        shown = "" if (rows.size, cols.size) == (r.y.num, r.x.num) else (
            f" (shown at {cols.size}×{rows.size} of its {r.x.num}×{r.y.num} cells)")
        legend = Div(name="legend", text=legend_html(colours, labels), width=200)
        note = Div(text=f"{r.x.num}×{r.y.num} map{shown}", width=420)
        # tabs: with the point panel and the status all in view at 1280×800 (tested)
        tabs = [TabPanel(child=row(figures[0], legend), title="code"),
                TabPanel(child=figures[1], title="TLE")]
        if r.ics.count > 1:  # the coexisting attractors, as the PNG's third panel
            tabs.append(TabPanel(child=self._attractor_map(data, x_range, y_range, tooltips,
                                                           code_text), title="attractors found"))
        tabs.append(TabPanel(child=self.sweep_figure, title="sweep"))
        self.map_tabs = Tabs(name="map-tabs", tabs=tabs)
        return column(note, self.map_tabs)

    def _attractor_map(self, data, x_range, y_range, tooltips, code_text):
        """How many attractors the initial states of each cell reached (an --ics map)."""
        from bokeh.events import Tap
        from bokeh.models import ColorBar, HoverTool, LinearColorMapper
        from bokeh.plotting import figure

        r = self.source.result
        most = max(int(r.n_attractors.max()), 1)
        fig = figure(name="attractor-map", title=f"coexisting attractors ({r.ics.count} "
                     "initial states)", tools=TOOLS, x_range=x_range, y_range=y_range,
                     x_axis_label=session.NAMES[r.x.name],
                     y_axis_label=session.NAMES[r.y.name], css_classes=["attractor-map"],
                     **FRAME)
        from matplotlib import colormaps
        from matplotlib.colors import to_hex

        viridis = colormaps["viridis"].resampled(most)  # the PNG's colours of 1 … most
        mapper = LinearColorMapper(palette=[to_hex(viridis(i)) for i in range(most)],
                                   low=0.5, high=most + 0.5)
        image = fig.image(image="attractors", x="x", y="y", dw="dw", dh="dh", source=data,
                          color_mapper=mapper)
        fig.add_tools(HoverTool(tooltips=tooltips, formatters={"@code": code_text},
                                renderers=[image]))
        fig.add_layout(ColorBar(color_mapper=mapper, width=10, title="attractors"), "right")
        fig.on_event(Tap, self._on_map_tap)
        return fig

    @staticmethod
    def _draw_curves(figures, table) -> None:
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

    def _sweep_panel(self):
        from bokeh.events import Tap
        from bokeh.layouts import column
        from bokeh.models import ColumnDataSource, HoverTool
        from bokeh.plotting import figure

        r = self.source.result
        m = r.strobe.shape[1]
        values = np.repeat(r.values, m)
        strobe = r.strobe[:, :, 0].ravel()
        codes = np.repeat(np.asarray(r.code, dtype=str), m)
        keep = np.isfinite(strobe)
        dots = ColumnDataSource({"value": values[keep], "x": strobe[keep], "code": codes[keep]})
        sym = r.param
        diagram = figure(name="sweep-diagram", title="x at t = mT", tools=TOOLS,
                         x_axis_label=session.NAMES[sym], y_axis_label="x", css_classes=["sweep-diagram"],
                         **FRAME)
        self._draw_branches(diagram, getattr(r, "branches", None))
        diagram.scatter("value", "x", source=dots, size=2, color="black")
        # the hover reads one sweep point, the nearest: an invisible column per point,
        # as wide as its share of the axis, rather than every strobe dot under the mouse
        order = np.argsort(r.values)
        ordered = r.values[order]
        edges = np.r_[ordered[0], 0.5 * (ordered[1:] + ordered[:-1]), ordered[-1]]
        finite = strobe[keep]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
        columns = ColumnDataSource({
            "value": ordered, "middle": 0.5 * (edges[1:] + edges[:-1]),
            "width": np.maximum(np.diff(edges), 1e-12), "code": np.asarray(r.code)[order],
            "tle": r.tle[order]})
        cells = diagram.rect("middle", 0.5 * (lo + hi), width="width",
                             height=max(hi - lo, 1e-9), source=columns, fill_alpha=0,
                             line_alpha=0, selection_fill_alpha=0, selection_line_alpha=0,
                             nonselection_fill_alpha=0, nonselection_line_alpha=0,
                             hover_fill_alpha=0, hover_line_alpha=0, name="sweep-points")
        diagram.add_tools(HoverTool(renderers=[cells], tooltips=[
            (session.NAMES[sym], "@value{0.000000}"), ("code", "@code"),
            ("TLE", "@tle{+0.000000}")]))
        if r.bifurcations:
            marks = ColumnDataSource({"value": [b.param for b in r.bifurcations],
                                      "x": [b.x for b in r.bifurcations],
                                      "label": [b.label for b in r.bifurcations],
                                      "kind": [b.kind for b in r.bifurcations],
                                      "line": [b.line or "-" for b in r.bifurcations],
                                      "codes": [f"{b.code_before} → {b.code_after}"
                                                for b in r.bifurcations]})
            dots_of = diagram.scatter("value", "x", source=marks, size=8, color="#d62728",
                                      name="bifurcations")
            diagram.text("value", "x", text="label", source=marks, x_offset=4, y_offset=-4,
                         text_font_size="9px")
            diagram.add_tools(HoverTool(renderers=[dots_of], tooltips=[
                ("bifurcation", "@label: @kind"), ("line", "@line"),
                (session.NAMES[sym], "@value{0.000000000}"), ("codes", "@codes")]))
        tle = figure(name="sweep-tle", title="top Lyapunov exponent", tools=TOOLS,
                     x_range=diagram.x_range, x_axis_label=session.NAMES[sym], y_axis_label="TLE",
                     frame_width=FRAME["frame_width"], frame_height=140,
                     min_border_left=FRAME["min_border_left"])
        tle.line(ordered, r.tle[order], color="black")
        from bokeh.models import Span

        self.picked = []
        for fig in (diagram, tle):
            fig.on_event(Tap, self._on_sweep_tap)
            span = Span(location=0.0, dimension="height", line_color="#1f77b4", line_width=2,
                        visible=False)
            fig.add_layout(span)
            self.picked.append(span)
        return column(diagram, tle)

    @staticmethod
    def _draw_branches(diagram, branches) -> None:
        """The continued branches under the simulated points: stable solid, unstable
        dashed (plotting.branch_segments)."""
        from bokeh.models import ColumnDataSource

        from taichi_gear.plotting import branch_segments

        if branches is None or branches["value"].size == 0:
            return
        segments = branch_segments(branches)
        for stable, dash, width in ((True, "solid", 2.0), (False, "dashed", 1.2)):
            chosen = [(v, x) for v, x, s in segments if s == stable]
            if not chosen:
                continue
            lines = ColumnDataSource({"xs": [list(v) for v, _ in chosen],
                                      "ys": [list(np.where(np.isfinite(x), x, np.nan))
                                             for _, x in chosen]})
            diagram.multi_line("xs", "ys", source=lines, line_color="#1f77b4",
                               line_width=width, line_dash=dash,
                               legend_label="stable orbit" if stable else "unstable orbit")
        diagram.legend.location = "bottom_right"
        diagram.legend.label_text_font_size = "8pt"

    def _trajectory_panel(self):
        from bokeh.layouts import column
        from bokeh.models import ColumnDataSource, Div, Label, Span, TabPanel, Tabs
        from bokeh.plotting import figure

        self.history = ColumnDataSource({"t": [], "x": [], "v": [], "Fm": [], "colour": []})
        self.poincare = ColumnDataSource({"x": [], "v": []})
        small = {"frame_width": 360, "frame_height": 220, "min_border_left": 60}
        phase = figure(name="phase", title="phase portrait (coloured by meshing state)",
                       x_axis_label="x", y_axis_label="ẋ", tools="pan,wheel_zoom,reset",
                       frame_width=320, frame_height=220, min_border_left=60, css_classes=["phase"])
        phase.scatter("x", "v", source=self.history, color="colour", size=2)
        phase.scatter("x", "v", source=self.poincare, color="black", size=6,
                      legend_label="Poincaré points")
        phase.legend.label_text_font_size = "8pt"
        phase.add_layout(phase.legend[0], "right")  # off the orbit
        self.lines = {}
        for name in SECTIONS:
            span = Span(location=0.0, dimension="height", line_dash="dashed",
                        line_color="#555555", visible=False)
            phase.add_layout(span)
            # the Ds lines named at the top, the Dd lines at the bottom: never on each other
            label = Label(x=0.0, y=206 if name in ("p", "q") else 2,
                          y_units="screen", x_offset=2, text=SECTION_NAMES[name],
                          text_font_size="8pt", text_color="#555555", visible=False)
            phase.add_layout(label)
            self.lines[name] = (span, label)
        x_fig = figure(name="x-history", title="x over the last periods", tools="pan,wheel_zoom,reset",
                       x_axis_label="t / T", y_axis_label="x", **small)
        x_fig.scatter("t", "x", source=self.history, color="colour", size=1.5)
        f_fig = figure(name="force-history", title="meshing force F_m", tools="pan,wheel_zoom,reset",
                       x_axis_label="t / T", y_axis_label="F_m", x_range=x_fig.x_range, **small)
        f_fig.scatter("t", "Fm", source=self.history, color="colour", size=1.5)
        states = " ".join(f'<span style="color:{c}">■</span> {html.escape(n)}'
                          for c, n in zip(STATE_COLOURS, STATE_NAMES))
        key = Div(text=f'<div style="font-size:10px">{states}</div>', width=460)
        # the portrait and the histories as tabs: with the summary and the downloads they
        # stay in one screen at 1280×800 (tested)
        views = Tabs(name="point-tabs", tabs=[TabPanel(child=phase, title="phase portrait"),
                                              TabPanel(child=x_fig, title="x(t)"),
                                              TabPanel(child=f_fig, title="F_m(t)")])
        self.point_panels = [views, key]
        for panel in self.point_panels:  # empty until a point is inspected
            panel.visible = False
        self.summary.text = ("<i>click a cell of the map (or a point of the diagram) to "
                             "inspect its trajectory</i>")
        return column(self.summary, views, key, self.point_links)

    # ------------------------------------------------------------------ requests

    def _on_map_tap(self, event):
        if self.mode.active not in CLICK_MODES:  # only a tampered client sends another
            self._refused(session.RequestError(f"unknown click mode {self.mode.active!r}"))
            return
        along = CLICK_MODES[self.mode.active]
        if along is None:
            self._inspect(event.x, event.y)
        else:
            self._line(along, event.x, event.y)

    def _on_sweep_tap(self, event):
        self._inspect(event.x, None)

    def _start(self, message: str) -> bool:
        if self.busy:
            self.status.text = ("<b>busy:</b> this page is still computing; the new "
                                "request was not started")
            return False
        self.busy = True
        computing = f"<b>computing</b> {html.escape(message)} …"
        self.status.text = computing
        if getattr(self.executor, "busy", lambda: False)():
            self.status.text = (f"<b>queued</b> behind another computation: "
                                f"{html.escape(message)}")
            self.starting = computing  # shown once the compute thread takes it
        return True

    def _refused(self, err: Exception) -> None:
        self.status.text = f'<span style="color:#b71c1c"><b>error:</b> {html.escape(str(err))}</span>'

    def _closed(self, _context) -> None:
        """The tab is gone: its queued work is dropped, a running sweep stops at its next
        progress report, nothing is sent to it any more, and its results and folder of
        downloads are removed."""
        self.closed = True
        for future in list(self.pending):
            future.cancel()
        PAGES.pop(self.token, None)
        self.computed.clear()
        shutil.rmtree(self.folder, ignore_errors=True)

    def _later(self, callback) -> None:
        """``callback`` on this page's thread, unless the tab has closed."""
        if self.closed:
            return
        try:
            self.doc.add_next_tick_callback(callback)
        except Exception:  # noqa: BLE001 - the session went away meanwhile
            self.closed = True

    def _run(self, work, done, failed=None) -> None:
        """``work()`` on the compute thread, then ``done(result)`` on this page's thread;
        an error goes to the status line, and the page is free again either way."""
        starting, self.starting = self.starting, None

        def started_work():
            if starting:  # it was queued: say that it runs now
                self._later(partial(setattr, self.status, "text", starting))
            return work()

        future = self.executor.submit(started_work)
        self.pending.add(future)

        def finish(fut):
            self.pending.discard(fut)
            self.busy = False
            try:
                result = fut.result()
            except (UserError, ValueError, OSError) as err:
                self._refused(err)
                if failed:
                    failed()
                return
            except Exception as err:  # noqa: BLE001 - never let a request kill the page
                self._refused(RuntimeError(f"{type(err).__name__}: {err}"))
                if failed:
                    failed()
                return
            done(result)

        future.add_done_callback(lambda fut: self._later(partial(finish, fut)))

    def _inspect(self, x, y) -> None:
        try:
            point = session.point_of(self.source, x, y)
        except UserError as err:
            self._refused(err)
            return
        where = ", ".join(f"{session.NAMES[k]} = {v:.6g}" for k, v in point.params.items())
        if not self._start(f"the trajectory at {where}"):
            return
        started = time.monotonic()
        self._run(lambda: session.inspect(self.source, point),
                  partial(self._show_trajectory, point, started))

    def _show_trajectory(self, point, started, result) -> None:
        seconds = time.monotonic() - started
        h = result.history
        colours = [STATE_COLOURS[int(s)] if 0 <= s < 5 else "#000000" for s in h["state"]]
        period = result.params.period
        self.history.data = {"t": np.asarray(h["t"]) / period, "x": h["x"], "v": h["v"],
                             "Fm": h["Fm"], "colour": colours}
        self.poincare.data = {"x": result.strobe[:, 0], "v": result.strobe[:, 1]}
        for name, level in section_levels(result.params.Ds, result.params.Dd).items():
            span, label = self.lines[name]
            span.location = label.x = level
            span.visible = label.visible = True
        for panel in self.point_panels:
            panel.visible = True
        where = ", ".join(f"{session.NAMES[k]} = {v:.6g}" for k, v in point.params.items())
        same = "" if result.code == point.code else (
            f" (the file has {html.escape(point.code)} here: the start state differs)")
        command = html.escape(session.command_of(self.source, point))
        self.summary.text = (f'<div style="font-size:13px">{where}<br>code '
                             f'<b class="code">{html.escape(result.code)}</b>{same}<br>'
                             f"{html.escape(result.summary())}<br>the command:<br>"
                             f'<code class="command" style="font-size:11px">{command}</code>'
                             "</div>")
        self.status.text = f"inspected {where} in {seconds:.2f} s"
        self._mark(point)
        self._offer(self.point_links, "trajectory", result,
                    "trajectory_" + "_".join(f"{SHORT_NAMES[k]}{v:.6g}"
                                             for k, v in point.params.items()))

    def _mark(self, point) -> None:
        """Draw where the inspected point is: a ring on the maps, a line on the diagram."""
        r = self.source.result
        if self.source.kind == "map":
            self.picked.data = {"x": [point.params[r.x.name]], "y": [point.params[r.y.name]]}
            return
        for span in self.picked:
            span.location = point.params[r.param]
            span.visible = True

    def _line(self, along: str, x, y) -> None:
        try:
            line = session.line_of(self.source, along, x, y)
        except UserError as err:
            self._refused(err)
            return
        if not self._start(f"the sweep of {line.describe()}"):
            return
        self.sweep_status.text = f"sweep of {html.escape(line.describe())}: starting"
        r = self.source.result
        at = line.fixed[r.y.name] if along == "row" else line.fixed[r.x.name]
        for span in self.markers:
            span.visible = span.dimension == ("width" if along == "row" else "height")
            span.location = at
        self.sweep_links.text = ""
        last = [0.0]

        def progress(done, total):
            if self.closed:
                raise PageClosed("the tab closed: the sweep stops")
            now = time.monotonic()
            if now - last[0] < PROGRESS_EVERY and done < total:
                return
            last[0] = now
            text = (f"sweep of {html.escape(line.describe())}: {done} of {total} points "
                    f"({100 * done // max(total, 1)}%)")
            self._later(partial(setattr, self.sweep_status, "text", text))

        started = time.monotonic()

        self._run(lambda: session.line_sweep(self.source, line, progress),
                  partial(self._show_sweep, line, started))

    def _show_sweep(self, line, started, result) -> None:
        seconds = time.monotonic() - started
        self.sweep_status.text = (f"<b>done</b>: {html.escape(result.summary())}, "
                                  f"{len(result.bifurcations)} bifurcations located, "
                                  f"in {seconds:.1f} s")
        self.status.text = f"swept {html.escape(line.describe())}"
        fixed = "_".join(f"{SHORT_NAMES[k]}{v:.6g}" for k, v in line.fixed.items())
        self._offer(self.sweep_links, "sweep", result, f"sweep_{line.axis.name}_{fixed}")
        stamp = int(time.time() * 1000)  # a new image each time
        self.sweep_figure.text = (f'<img class="sweep-png" src="/download/{self.token}/'
                                  f'sweep.png?t={stamp}" style="width:600px">')
        self.map_tabs.active = len(self.map_tabs.tabs) - 1  # the sweep's own tab

    # ------------------------------------------------------------------ downloads

    def _offer(self, div, stem: str, result, name: str) -> None:
        """Links to ``stem``.h5 and .png of ``result``, saved as ``name``.h5 and .png; the
        files are written when first asked for (download_file)."""
        self.results += 1
        self.computed[stem] = (result, name, self.results)
        div.text = " ".join(f'<a class="download" href="/download/{self.token}/{stem}.{ext}" '
                            f'download="{name}.{ext}">download {name}.{ext}</a>'
                            for ext in ("h5", "png"))

    def download_file(self, name: str) -> tuple[Path, str] | None:
        """The file ``name`` (one of DOWNLOADS) of this page's latest result of its kind,
        written now if it is not yet, and the name to save it as; None if there is none.
        Runs on the compute thread (server.DownloadHandler)."""
        stem, ext = name.split(".")
        result, label, number = self.computed.get(stem, (None, "", 0))
        if result is None or self.closed:
            return None
        path = self.folder / name
        if self.written.get(name) != number:
            if ext == "h5":
                result.save(path)
            else:
                import matplotlib.pyplot as plt

                result.plot(path)
                plt.close("all")
            self.written[name] = number
        return path, f"{label}.{ext}"


def build(doc, source, workspace, executor) -> None:
    """Bokeh's document handler: one Page per tab."""
    Page(doc, source, workspace, executor)
