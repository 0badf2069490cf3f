"""A sweep's diagram on the page: the four panels of the PNG figure (plotting.plot_sweep)
as Bokeh figures on one parameter axis, for a sweep file's page and for a sweep the map
page ran along a row or column.

(a) x at t = mT with the continued branches (stable solid, unstable dashed), the widest
periodic windows shaded and the located bifurcations as dots; (b) and (c) the crossing
velocities of Σp/Σq and Σr/Σs towards the back side; (d) the TLE. The hover reads one
sweep point, the nearest (an invisible column per point, as wide as its share of the
axis), a bifurcation dot its label, kind, line, value and codes. On the map page the
hover also puts a frame round the point's cell on the maps (``link``).
"""

from __future__ import annotations

import numpy as np

from taichi_gear.plotting import (
    SECTION_COLOURS,
    WINDOW_SHADES,
    attractor_bifurcations,
    branch_segments,
    periodic_windows,
    windows_to_label,
)

from . import session
from .maps import TOOLS

#: Frame width and heights of the four panels: on a sweep file's page, and in the point
#: panel's tab beside a map (all in one screen at 1280×800, tested).
SIZES = {"page": (420, (260, 90, 90, 100)), "compact": (360, (120, 45, 45, 55))}
#: The least frame height of a panel, in pixels; the section panels (b), (c) are hidden
#: where they would be lower than SECTIONS_LEAST (in the point panel of a window 700 px
#: high: an --ics cell's summary, the status lines and the sweep then fit).
MIN_FRAME = 14
SECTIONS_LEAST = 16
#: The section lines of panels (b) and (c), as the PNG names them.
LINE_PAIRS = (("p", "q", "Ds"), ("r", "s", "Dd"))
#: Bifurcations labelled on panel (a) at most (the hover reads every dot).
MAX_LABELS = 12
#: The least distance between two window labels, in pixels.
WINDOW_LABEL_PX = 12
#: The colour of a sweep's points and TLE in the other direction (up and down, both).
OTHER_COLOUR = "#ff7f0e"


def _invisible(fig, x, y, width, height, source, name):
    """Columns that the hover reads and nothing draws."""
    hidden = {f"{state}{part}_alpha": 0 for state in ("", "selection_", "nonselection_",
                                                      "hover_") for part in ("fill", "line")}
    return fig.rect(x, y, width=width, height=height, source=source, name=name, **hidden)


class SweepDiagram:
    """The four panels of ``result`` (a SweepResult); ``on_tap(event)`` is called for a
    click on any of them; ``link`` (a MapView, or None) gets the hover's cell frame;
    ``other``: the same line swept the other way, drawn over it; ``scale``: of the
    panels' heights (a window lower than 800 px)."""

    def __init__(self, result, on_tap, size: str = "page", link=None, map_result=None,
                 other=None, scale: float = 1.0):
        from bokeh.events import Tap
        from bokeh.layouts import column
        from bokeh.models import Div, Span
        from bokeh.plotting import figure

        self.result = r = result
        self.other = other  # the same line swept the other way (hysteresis), or None
        self.width, self.base_heights = SIZES[size]
        self.top = 0  # panel (a)'s top, in pixels from the frame's bottom (fit)
        self.window_labels: list = []  # (window, its label on panel (a))
        sym = session.NAMES[r.param]
        self.panels = []
        self.compact = size == "compact"  # in the point panel: its keys shorter
        for i, (name, label) in enumerate((("sweep-diagram", "x"),
                                           ("sweep-sections-Ds", "ẋ ±Ds"),
                                           ("sweep-sections-Dd", "ẋ ±Dd"),
                                           ("sweep-tle", "TLE"))):
            last = i == 3
            shared = {"x_range": self.panels[0].x_range} if self.panels else {}
            fig = figure(name=name, tools=TOOLS, active_scroll="wheel_zoom",
                         frame_width=self.width,
                         frame_height=self.base_heights[i],  # then fitted (fit)
                         **shared,
                         x_axis_label=self._direction_label(sym) if last else None,
                         y_axis_label=label,
                         min_border_left=70, min_border_top=22 if i == 0 else 4,
                         min_border_bottom=40 if last else 4, css_classes=[name],
                         title="x at t = mT (Σn)" if i == 0 else None,
                         # above, in the title's row: a column of tools overflowed the
                         # short panel
                         toolbar_location="above" if i == 0 else None)
            fig.xaxis.visible = last
            if i:  # the small panels: few ticks, legible
                fig.yaxis.ticker.desired_num_ticks = 3
            fig.on_event(Tap, on_tap)
            self.panels.append(fig)
        self._strobe_panel(self.panels[0])
        for fig, pair in zip(self.panels[1:3], LINE_PAIRS):
            self._section_panel(fig, *pair)
        for sweep, colour in ((r, "black"), (other, OTHER_COLOUR)):
            if sweep is not None:
                order = np.argsort(sweep.values)
                self.panels[3].line(sweep.values[order], sweep.tle[order], color=colour)
        self.panels[3].add_layout(Span(location=0.0, dimension="width", line_color="#d62728",
                                       line_dash="dashed", line_width=1))
        self.picked = []  # a line at the inspected point, on every panel
        for fig in self.panels:
            span = Span(location=0.0, dimension="height", line_color="#1f77b4", line_width=2,
                        visible=False)
            fig.add_layout(span)
            self.picked.append(span)
        if link is not None:
            self._link(link, map_result)
        # the keys under the panels, off the data
        self.key = Div(name="sweep-key", width=self.width + 70, text=self._key_html(),
                       css_classes=["sweep-key"])
        self.layout = column(*self.panels, self.key, name="sweep-panels")
        self.fit(scale)

    def _direction_label(self, sym: str) -> str:
        """The parameter axis's label: the direction swept, as the PNG's says it."""
        if self.other is not None:
            return f"{sym}   (→ swept upwards: black; ← downwards: orange)"
        arrow = {"up": "→ swept upwards", "down": "← swept downwards"}[self.result.direction]
        follow = ", each point from the last one's end" if self.result.follow else ""
        return f"{sym}   ({arrow}{follow})"

    def _key_html(self) -> str:
        """The dots' keys, on one line (shorter in the point panel)."""
        dot = '<span style="color:{}">●</span> {}'
        short = self.compact
        keys = [dot.format(c, f"Σ{name} {sign}{line}" if short else
                           f"Σ{name}: x = {sign}{line}")
                for first, second, line in LINE_PAIRS
                for name, c, sign in zip((first, second), SECTION_COLOURS, "+−")
                if self.panels[1].visible]  # the section panels' dots, if shown
        if self.marked:
            keys.append('<span style="color:#000">●</span> ' + (
                "bifurcation (hover)" if short else "a bifurcation (hover: its label)"))
        return f'<div style="font-size:10px">{" &nbsp; ".join(keys)}</div>'

    # ------------------------------------------------------------------ panels

    def _strobe_panel(self, diagram) -> None:
        from bokeh.models import BoxAnnotation, ColumnDataSource, HoverTool
        from matplotlib.colors import to_hex

        r = self.result
        m = r.strobe.shape[1]
        strobe = r.strobe[:, :, 0].ravel()
        keep = np.isfinite(strobe)
        windows = periodic_windows(r.values, r.code, r.kind)
        for i, (lo, hi, _code) in enumerate(windows):  # alternating: neighbours apart
            diagram.add_layout(BoxAnnotation(left=min(lo, hi), right=max(lo, hi),
                                             fill_color=to_hex(WINDOW_SHADES[i % 2]),
                                             fill_alpha=1.0,
                                             level="underlay"))
        self._label_windows(diagram, windows)
        draw_branches(diagram, getattr(r, "branches", None))
        dots = ColumnDataSource({"value": np.repeat(r.values, m)[keep], "x": strobe[keep]})
        diagram.scatter("value", "x", source=dots, size=2, color="black")
        if self.other is not None:  # the other direction's points over them
            o = self.other
            back = o.strobe[:, :, 0].ravel()
            diagram.scatter(np.repeat(o.values, o.strobe.shape[1])[np.isfinite(back)],
                            back[np.isfinite(back)], size=3, color=OTHER_COLOUR, alpha=0.7)
        order = np.argsort(r.values)
        ordered = r.values[order]
        edges = np.r_[ordered[0], 0.5 * (ordered[1:] + ordered[:-1]), ordered[-1]]
        finite = strobe[keep]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
        self.columns = ColumnDataSource({
            "value": ordered, "middle": 0.5 * (edges[1:] + edges[:-1]),
            "width": np.maximum(np.diff(edges), 1e-12), "code": np.asarray(r.code)[order],
            "tle": r.tle[order]})
        self.points = _invisible(diagram, "middle", 0.5 * (lo + hi), "width",
                                 max(hi - lo, 1e-9), self.columns, "sweep-points")
        self.hover = HoverTool(renderers=[self.points], tooltips=[
            (session.NAMES[r.param], "@value{0.000000}"), ("code", "@code"),
            ("TLE", "@tle{+0.000000}")])
        diagram.add_tools(self.hover)
        marked = attractor_bifurcations(r.bifurcations)  # the PNG's dots
        if marked:
            marks = ColumnDataSource({"value": [b.param for b in marked],
                                      "x": [b.x for b in marked],
                                      "label": [b.label for b in marked],
                                      "kind": [b.kind for b in marked],
                                      "line": [b.line or "-" for b in marked],
                                      "codes": [f"{b.code_before} → {b.code_after}"
                                                for b in marked]})
            # small black dots ringed in white, as the PNG's: the branches stay visible
            dots_of = diagram.scatter("value", "x", source=marks, size=6, color="#000000",
                                      line_color="#ffffff", line_width=1,
                                      name="bifurcations")
            if len(marked) <= MAX_LABELS:  # more would cover the data: the hover has them
                diagram.text("value", "x", text="label", source=marks, x_offset=4,
                             y_offset=-4, text_font_size="9px")
            diagram.add_tools(HoverTool(renderers=[dots_of], tooltips=[
                ("bifurcation", "@label: @kind"), ("line", "@line"),
                (session.NAMES[r.param], "@value{0.000000000}"), ("codes", "@codes")]))
        self.marked = marked

    def _label_windows(self, diagram, windows: list) -> None:
        """Each window's code at the top of panel (a), turned upright; as many shown as
        fit the panel's width (_show_labels)."""
        from bokeh.models import Label

        for window in windows:
            label = Label(x=0.5 * (window[0] + window[1]), y=self.top, y_units="screen",
                          text=window[2], angle=np.pi / 2, text_font_size="8px",
                          text_align="right", text_baseline="middle",
                          background_fill_color="#ffffff", background_fill_alpha=0.7,
                          name="window-label")
            diagram.add_layout(label)
            self.window_labels.append((window, label))  # shown as fit allows

    def _show_labels(self) -> None:
        """The window labels that fit at the panel's width, widest window first, no two
        overlapping (plotting.windows_to_label, as the PNG labels them)."""
        span = float(np.ptp(self.result.values)) or 1.0
        shown = windows_to_label([w for w, _ in self.window_labels],
                                 WINDOW_LABEL_PX / self.width * span)
        for window, label in self.window_labels:
            label.visible = window in shown
            label.y = self.top

    def _heights(self, scale: float) -> list:
        """The panels' frame heights at ``scale`` of their size's, MIN_FRAME at least;
        where the section panels would be lower than SECTIONS_LEAST, 0 for them (hidden)
        and their share to panel (a)."""
        heights = [max(int(h * scale), MIN_FRAME) for h in self.base_heights]
        if int(self.base_heights[1] * scale) < SECTIONS_LEAST:
            heights = [heights[0] + heights[1] + heights[2], 0, 0, heights[3]]
        return heights

    def fit(self, scale: float, width: int | None = None) -> None:
        """The panels' frames at ``scale`` of their size's height and, given, ``width``
        pixels wide (the window changed: page.Page.fit)."""
        if width is not None:
            self.width = int(width)
            self.key.width = self.width + 70
        heights = self._heights(scale)
        for fig, h in zip(self.panels, heights):
            fig.update(frame_height=max(h, MIN_FRAME), frame_width=self.width, visible=h > 0)
        self.top = heights[0] - 3
        self._show_labels()
        self.key.text = self._key_html()

    def _section_panel(self, fig, first: str, second: str, line: str) -> None:
        """The crossing velocities towards the back side of x = +line and x = −line, the
        first line's dots larger, under the second's (both stay visible where they meet)."""
        from bokeh.models import Label, Span

        r = self.result
        drawn = []
        for name, colour, sign, size, alpha in zip((first, second), SECTION_COLOURS, "+−",
                                                   (4, 2), (0.45, 1.0)):
            s = r.sections[name]
            back = s["direction"] < 0
            hits = back.sum(axis=1)
            if hits.sum() == 0:
                continue
            drawn.append((colour, f"● Σ{name}: x = {sign}{line}"))
            fig.scatter(np.repeat(r.values, hits), s["v"][back], size=size, color=colour,
                        alpha=alpha)
        # the dots' key is under the panels (sweep-key), off the data; an empty panel
        # says why it is empty
        if not drawn:
            fig.add_layout(Label(x=4, y=2, x_units="screen", y_units="screen",
                                 text=f"no crossing of x = ±{line} towards the back side",
                                 text_font_size="7pt", text_color="#555555"))
        for b in self.marked:  # lines through the panels at the dots' values
            fig.add_layout(Span(location=b.param, dimension="height", line_color="#999999",
                                line_dash="dotted", line_width=1))

    # ------------------------------------------------------------------ the map's link

    def _link(self, view, map_result) -> None:
        """The hover frames the point's cell on the maps (a CustomJS callback: no
        round trip to the server)."""
        from bokeh.models import CustomJS

        r = self.result
        m = map_result
        order = np.argsort(r.values)
        width, height = view.cell_size(m)

        def on_map(name):  # each sweep point's coordinate along the map's axis ``name``
            return (r.values[order] if name == r.param else
                    np.full(order.size, getattr(r.params, name)))

        self.columns.data.update(map_x=on_map(m.x.name), map_y=on_map(m.y.name))
        self.hover.callback = CustomJS(args={"columns": self.columns,
                                             "frame": view.highlight,
                                             "w": width, "h": height}, code="""
            const hit = cb_data.index.indices;
            if (hit.length === 0) { frame.data = {x: [], y: [], w: [], h: []}; return; }
            const k = hit[0];
            frame.data = {x: [columns.data.map_x[k]], y: [columns.data.map_y[k]],
                          w: [w], h: [h]};
        """)

    def mark(self, value: float) -> None:
        for span in self.picked:
            span.location = value
            span.visible = True


def draw_branches(diagram, branches) -> None:
    """The continued branches under the simulated points: stable solid, unstable
    dashed (plotting.branch_segments)."""
    from bokeh.models import ColumnDataSource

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
    legend = diagram.legend
    legend.location = "bottom_right"
    legend.label_text_font_size = "7pt"
    legend.padding = legend.spacing = legend.margin = 2
    legend.glyph_height = legend.label_height = 12
    legend.background_fill_alpha = 0.6
