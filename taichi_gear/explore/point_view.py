"""The page's panel of an inspected point: its summary and command (with a copy button),
its phase portrait, x(t) and F_m(t) as tabs, its downloads and, where they are asked for,
the attractors of its cell and its basin of attraction.

Several attractors (a cell of an ``--ics`` map) are drawn together in the phase portrait,
each in its own colour (map_plots.attractor_colours, the basin figure's), and listed in
their tab; the one chosen above the tabs is the one the summary, x(t), F_m(t), the command
and the downloads are of. A single attractor is drawn in the colours of its meshing
states, as the trajectory figure draws it.
"""

from __future__ import annotations

import html

import numpy as np

from taichi_gear.conventions import SECTIONS, STATE_NAMES, section_levels
from taichi_gear.map_plots import UNIDENTIFIED_COLOUR, attractor_colours
from taichi_gear.plotting import STATE_COLOURS
from taichi_gear.trajectory_plots import shown_periods

from . import session

#: The section lines' names on the phase portrait (MODEL.md §4).
SECTION_NAMES = {"p": "+Ds", "q": "−Ds", "r": "+Dd", "s": "−Dd"}
SMALL = {"frame_width": 360, "frame_height": 200, "min_border_left": 60}
PANEL_TOOLS = "pan,wheel_zoom,reset"
#: The command's label, its hover saying why its numbers have all their digits.
COMMAND_LABEL = ('<span title="the point\'s own values, to the last digit (ω = '
                 '1.7539999999999998 is the grid\'s value; 1.754 is another number): the '
                 'command gives this trajectory bit for bit" style="border-bottom:1px dotted">'
                 'the command</span>')
#: Copies the command to the clipboard (a textarea and execCommand where the page is not
#: a secure context and navigator.clipboard is missing).
COPY_JS = """
const text = button.tags[0] || "";
function fallback() {
  const area = document.createElement("textarea");
  area.value = text; document.body.appendChild(area); area.select();
  document.execCommand("copy"); document.body.removeChild(area);
}
if (navigator.clipboard && window.isSecureContext) {
  navigator.clipboard.writeText(text).catch(fallback);
} else { fallback(); }
button.label = "copied";
setTimeout(() => { button.label = "copy the command"; }, 1500);
"""


#: The colour index of a point drawn by its meshing state (0 … 4; −1: none, black); an
#: attractor's own colour is index 5 + its number. Numbers, not colour names, go to the
#: browser: the arrays travel as binary buffers (a click's 25 000 points in milliseconds).
STATE_PALETTE = ("#000000", *STATE_COLOURS)


def state_shades(states) -> np.ndarray:
    states = np.asarray(states, dtype=np.int32)
    return np.where((states >= 0) & (states < 5), states, -1).astype(np.int32)


#: Points of a history drawn at most (every k-th step): the browser draws a few thousand
#: at once, 25 000 take it about a second a click; the downloads have every step.
MAX_DRAWN = 6000
#: How much of its colour an attractor not chosen keeps, in a portrait of several (the
#: rest white).
FADED = 0.3


def drawn(history: dict, most: int = MAX_DRAWN) -> dict:
    """The history's arrays at every k-th step, at most ``most`` points."""
    every = max(1, -(-len(history["x"]) // most))
    return {k: np.asarray(v)[::every] for k, v in history.items()}


def faded(colour: str) -> str:
    """``colour`` (#rrggbb) mixed with white (1 − FADED of it left): an attractor not
    chosen, drawn behind the chosen one (an opacity alone stacks up over an orbit's many
    points)."""
    from matplotlib.colors import to_hex, to_rgb

    return to_hex(1.0 - (1.0 - np.array(to_rgb(colour))) * FADED)


def shade_mapper(extra=()):
    from bokeh.models import LinearColorMapper

    palette = [*STATE_PALETTE, *extra]
    return LinearColorMapper(palette=palette, low=-1.5, high=len(palette) - 1.5)


class PointView:
    """The panel; ``show`` puts a point's attractors in it, ``select`` picks one of them,
    ``show_basin`` a basin map."""

    def __init__(self, several: bool, on_choice, on_basin, sweeps: bool = False):
        from bokeh.models import (
            Button,
            ColumnDataSource,
            CustomJS,
            Div,
            RadioButtonGroup,
            Range1d,
            TabPanel,
            Tabs,
        )

        self.summary = Div(name="point-summary", width=460, css_classes=["point-summary"],
                           text="<i>click a cell of the map (or a point of the diagram) to "
                                "inspect its trajectory</i>")
        self.links = Div(name="point-downloads", text="", width=460,
                         css_classes=["point-downloads"])
        self.copy = Button(name="copy-command", label="copy the command", width=140,
                           height=26, visible=False, css_classes=["copy-command"])
        self.copy.js_on_click(CustomJS(args={"button": self.copy}, code=COPY_JS))
        self.basin_button = Button(name="basin-button", label="basin of this point",
                                   width=150, height=26, visible=False,
                                   css_classes=["basin-button"])
        self.basin_button.on_click(on_basin)
        self.choice = RadioButtonGroup(name="attractor-choice", labels=["-"], active=0,
                                       visible=False)
        self.choice.on_change("active", lambda _a, _old, new: on_choice(new))
        self.history = ColumnDataSource({"t": [], "x": [], "v": [], "Fm": [], "shade": []})
        self.orbits = ColumnDataSource({"x": [], "v": [], "shade": []})
        self.state_shades = shade_mapper()
        self.orbit_shades = shade_mapper()
        self.poincare = ColumnDataSource({"x": [], "v": []})
        phase = self._phase()
        # the last periods as lines coloured by meshing state, as the PNG draws them (at
        # the history's own resolution); the whole history behind them as faint dots,
        # seen by zooming out
        self.recent = ColumnDataSource({"t0": [], "t1": [], "x0": [], "x1": [], "f0": [],
                                        "f1": [], "colour": []})
        self.history_range = Range1d(0.0, 1.0, name="history-range")
        x_fig = self._figure("x-history", "x", "x", x_range=self.history_range)
        by_state = {"field": "shade", "transform": self.state_shades}
        x_fig.scatter("t", "x", source=self.history, color=by_state, size=1.5, alpha=0.3)
        x_fig.segment("t0", "x0", "t1", "x1", source=self.recent, color="colour",
                      line_width=1.5)
        f_fig = self._figure("force-history", "F_m", "F_m", x_range=self.history_range)
        f_fig.scatter("t", "Fm", source=self.history, color=by_state, size=1.5, alpha=0.3)
        f_fig.segment("t0", "f0", "t1", "f1", source=self.recent, color="colour",
                      line_width=1.5)
        self.history_figures = (x_fig, f_fig)
        self.attractor_list = Div(name="attractor-list", text="", width=440,
                                  css_classes=["attractor-list"])
        self.basin = BasinView()
        tabs = [TabPanel(child=phase, title="phase portrait"),
                TabPanel(child=x_fig, title="x(t)"), TabPanel(child=f_fig, title="F_m(t)")]
        if several:
            tabs.append(TabPanel(child=self.attractor_list, title="attractors"))
        tabs.append(TabPanel(child=self.basin.layout, title="basin"))
        self.sweep_tab = None  # a map page's line sweep: its diagram, beside the map
        if sweeps:
            from bokeh.layouts import column

            self.sweep_holder = column(Div(name="sweep-figure", width=420, text=(
                "<i>sweep along a row or a column of the map: its diagram comes here, "
                "linked to the map</i>")))
            self.sweep_tab = TabPanel(child=self.sweep_holder, title="sweep")
            tabs.append(self.sweep_tab)
        # the portrait and the histories as tabs: with the summary and the downloads they
        # stay in one screen at 1280×800 (tested)
        self.tabs = Tabs(name="point-tabs", tabs=tabs)
        self.states = " ".join(f'<span style="color:{c}">■</span> {html.escape(n)}'
                               for c, n in zip(STATE_COLOURS, STATE_NAMES))
        self.state_key = f'<div style="font-size:10px">{self.states}</div>'
        self.key = Div(name="state-key", text=self.state_key, width=460)
        self.owner = np.zeros(0, np.int64)  # which attractor each drawn orbit point is of
        self.panels = [self.tabs, self.key]
        for panel in self.panels:  # empty until a point is inspected
            panel.visible = False
        self.attractors: list = []

    def _figure(self, name, title, y_label, **extra):
        from bokeh.plotting import figure

        return figure(name=name, title=title, tools=PANEL_TOOLS, active_scroll="wheel_zoom",
                      x_axis_label="t / T",
                      y_axis_label=y_label, **SMALL, **extra)

    def _phase(self):
        from bokeh.models import Label, Span
        from bokeh.plotting import figure

        phase = figure(name="phase", title="phase portrait (coloured by meshing state)",
                       x_axis_label="x", y_axis_label="ẋ", tools=PANEL_TOOLS,
                       active_scroll="wheel_zoom",
                       frame_width=320, frame_height=200, min_border_left=60,
                       css_classes=["phase"])
        phase.scatter("x", "v", source=self.orbits, size=2,
                      color={"field": "shade", "transform": self.orbit_shades})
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
            # over the orbit, on white: the orbit's dots drew over them (−Ds hidden)
            label = Label(x=0.0, y=186 if name in ("p", "q") else 2,
                          y_units="screen", x_offset=2, text=SECTION_NAMES[name],
                          text_font_size="8pt", text_color="#555555", visible=False,
                          level="overlay", background_fill_color="white",
                          background_fill_alpha=0.85)
            phase.add_layout(label)
            self.lines[name] = (span, label)
        self.phase = phase
        return phase

    def fit(self, height: int) -> None:
        """The portrait's and the histories' frames ``height`` pixels high (the page's
        share of the window: page.fitted_sizes)."""
        self.phase.frame_height = int(height)
        for fig in self.history_figures:
            fig.frame_height = int(height)
        self.basin.fit(int(height))
        for name, (_span, label) in self.lines.items():  # the Ds names at the top
            if name in ("p", "q"):
                label.y = int(height) - 14

    def layout(self):
        from bokeh.layouts import column, row

        return column(self.summary, row(self.copy, self.basin_button, self.choice),
                      self.tabs, self.key, self.links)

    # ------------------------------------------------------------------ showing

    def show(self, attractors: list, total: int) -> None:
        """The point's attractors (session.Attractor, most reached first); ``total`` the
        initial states they were reached from. The phase portrait is shown (the basin of
        an earlier point is cleared)."""
        # the states whose runs did not settle are no attractor: listed, not drawn or chosen
        settled = [a for a in attractors if a.settled]
        unsettled = [a for a in attractors if not a.settled] if settled else []
        attractors = settled or attractors
        self.attractors = attractors
        self.basin.clear()
        self.tabs.active = 0
        several = len(attractors) > 1
        colours = attractor_colours([a.trajectory.code for a in attractors])
        xs, vs, cs, px, pv = [], [], [], [], []
        for a in attractors:
            h = drawn(a.trajectory.history, MAX_DRAWN // len(attractors))  # all: MAX_DRAWN
            xs.append(np.asarray(h["x"]))
            vs.append(np.asarray(h["v"]))
            cs.append(np.full(len(h["x"]), len(STATE_PALETTE) - 1 + len(cs), np.int32)
                      if several else state_shades(h["state"]))
            px.append(a.trajectory.strobe[:, 0])
            pv.append(a.trajectory.strobe[:, 1])
        # each attractor's colour, then its faded one (the attractors not chosen)
        self.orbit_shades.update(palette=[*STATE_PALETTE, *colours, *map(faded, colours)],
                                 high=len(STATE_PALETTE) + 2 * len(colours) - 1.5)
        self.orbits.data = {"x": np.concatenate(xs), "v": np.concatenate(vs),
                            "shade": np.concatenate(cs)}
        self.owner = np.repeat(np.arange(len(xs)), [len(x) for x in xs])
        self.poincare.data = {"x": np.concatenate(px), "v": np.concatenate(pv)}
        self.phase.title.text = (f"phase portrait: {len(attractors)} attractors, each in its "
                                 "colour" if several else
                                 "phase portrait (coloured by meshing state)")
        params = attractors[0].trajectory.params
        for name, level in section_levels(params.Ds, params.Dd).items():
            span, label = self.lines[name]
            span.location = label.x = level
            span.visible = label.visible = True
        rows = "".join(
            f'<tr><td><span style="display:inline-block;width:12px;height:12px;'
            f'background:{c}"></span></td><td><b>{html.escape(a.name)}</b></td>'
            f'<td>TLE {a.trajectory.tle:+.4g}</td>'
            f'<td>from (x0, v0) = ({a.start[0]:.4g}, {a.start[1]:.4g})</td>'
            f"<td>{a.reached} of {total}</td></tr>" for a, c in zip(attractors, colours))
        rest = sum(a.reached for a in unsettled)
        rest = (f"<br>{rest} of {total} initial states did not settle in the map's periods "
                "(unresolved): not drawn" if rest else
                f"<br>none of the {total} initial states settled in the map's periods "
                "(unresolved): drawn as they ended" if not settled else "")
        self.attractor_list.text = (
            f'<div style="font-size:12px">{len(attractors)} attractor'
            f'{"s" if several else ""} reached from {total} initial states:'
            f'<table class="attractors">{rows}</table>{rest}</div>')
        self.key.text = self.state_key if not several else (
            '<div style="font-size:10px">phase portrait: one colour per attractor (the '
            f'chosen one in front); x(t), F_m(t) by meshing state: {self.states}</div>')
        self.choice.labels = [a.name for a in attractors]
        self.choice.visible = several
        for panel in self.panels:
            panel.visible = True
        self.copy.visible = self.basin_button.visible = True

    def select(self, i: int, where: str, file_code: str, command: str) -> None:
        """The summary, histories and command of attractor ``i``."""
        a = self.attractors[i]
        result = a.trajectory
        if len(self.attractors) > 1:  # the chosen one in front, the others faded
            order = np.argsort(self.owner == i, kind="stable")
            data = {k: np.asarray(v)[order] for k, v in self.orbits.data.items()}
            self.owner = self.owner[order]
            chosen = self.owner == i
            data["shade"] = (len(STATE_PALETTE) - 1 + self.owner
                             + np.where(chosen, 0, len(self.attractors))).astype(np.int32)
            self.orbits.data = data
        h = drawn(result.history)
        self.history.data = {"t": np.asarray(h["t"]) / result.params.period, "x": h["x"],
                             "v": h["v"], "Fm": h["Fm"], "shade": state_shades(h["state"])}
        self._recent_periods(result)
        same = "" if result.code == file_code or len(self.attractors) > 1 else (
            f" (the file has {html.escape(file_code)} here: the start state differs)")
        self.summary.text = (f'<div style="font-size:13px">{html.escape(where)}<br>code '
                             f'<b class="code">{html.escape(result.code)}</b>{same}<br>'
                             f"{html.escape(result.summary())}<br>{COMMAND_LABEL}:<br>"
                             f'<code class="command" style="font-size:11px">'
                             f"{html.escape(command)}</code></div>")
        self.copy.tags = [command]

    def _recent_periods(self, result) -> None:
        """x(t) and F_m(t) over the last periods the PNG draws (trajectory_plots
        .shown_periods), as segments coloured by the meshing state at their start; the
        time axis shows them, reset comes back to them."""
        h = result.history
        t = np.asarray(h["t"], float) / result.params.period
        if t.size < 2:
            self.recent.data = {k: [] for k in self.recent.data}
            return
        shown = shown_periods(result)
        last = np.nonzero(t >= t[-1] - shown)[0]
        a, b = last[:-1], last[1:]
        state = np.asarray(h["state"])[a]
        colours = np.array([STATE_COLOURS[int(c)] if 0 <= c < len(STATE_COLOURS)
                            else "#000000" for c in state], dtype=object)
        x, fm = np.asarray(h["x"], float), np.asarray(h["Fm"], float)
        self.recent.data = {"t0": t[a], "t1": t[b], "x0": x[a], "x1": x[b], "f0": fm[a],
                            "f1": fm[b], "colour": colours}
        start = float(t[last[0]])
        self.history_range.update(start=start, end=float(t[-1]), reset_start=start,
                                  reset_end=float(t[-1]))
        for fig, what in zip(self.history_figures, ("x", "meshing force F_m")):
            fig.title.text = (f"{what} over the last {shown} periods (lines; zoom out for "
                              f"all {t[-1] - t[0]:.0f} recorded, as dots)")

    def show_basin(self, basin_map, start: tuple) -> None:
        self.basin.show(basin_map, start)
        self.tabs.active = [t.child for t in self.tabs.tabs].index(self.basin.layout)

    def show_sweep(self, layout) -> None:
        self.sweep_holder.children = [layout]
        self.tabs.active = self.tabs.tabs.index(self.sweep_tab)
        self.tabs.visible = True


#: The basin figure's title and axis, in pixels beyond its frame's height.
BASIN_AROUND = 60


class BasinView:
    """The basin of attraction of an inspected point over (x0, v0): cells coloured by
    attractor as the basin figure colours them (map_plots.draw_basin), each attractor's
    strobe points, the point's own start, and the basins' measures."""

    def __init__(self):
        from bokeh.layouts import row
        from bokeh.models import ColumnDataSource, CustomJSHover, Div, HoverTool, LinearColorMapper
        from bokeh.plotting import figure

        self.text = Div(name="basin-text", width=200, height=200 + BASIN_AROUND,
                        css_classes=["basin-text"], text=self.WAITING,
                        styles={"overflow-y": "auto"})
        self.cells = ColumnDataSource({"image": [], "x": [], "y": [], "dw": [], "dh": []})
        self.strobe = ColumnDataSource({"x": [], "v": []})
        self.start = ColumnDataSource({"x": [], "v": []})
        self.colours = LinearColorMapper(palette=[UNIDENTIFIED_COLOUR], low=-1.5, high=-0.5)
        fig = figure(name="basin-map", title="basin of attraction", tools=PANEL_TOOLS,
                     active_scroll="wheel_zoom",
                     x_axis_label="x0", y_axis_label="v0", frame_width=220,
                     frame_height=200, min_border_left=50, css_classes=["basin-map"])
        image = fig.image(image="image", x="x", y="y", dw="dw", dh="dh", source=self.cells,
                          color_mapper=self.colours)
        self.names = CustomJSHover(args={"names": []}, code=(
            "return value < 0 ? 'none identified' : names[value]"))
        fig.add_tools(HoverTool(renderers=[image], tooltips=[
            ("x0", "$x{0.000}"), ("v0", "$y{0.000}"), ("attractor", "@image{custom}")],
            formatters={"@image": self.names}))
        fig.scatter("x", "v", source=self.strobe, marker="circle", size=6,
                    fill_color="#ffffff", line_color="#000000")
        fig.scatter("x", "v", source=self.start, marker="star", size=13,
                    fill_color="#ffeb3b", line_color="#000000")
        fig.visible = False
        self.figure = fig
        self.layout = row(fig, self.text)

    WAITING = ("<i>“basin of this point” computes the basin of attraction of the inspected "
               "point over the initial states (x0, v0)</i>")

    def fit(self, height: int) -> None:
        """The map's frame ``height`` pixels high, its text beside it no higher than the
        figure (it scrolls): the basin tab is then no higher than the portrait's."""
        self.figure.frame_height = height
        self.text.height = height + BASIN_AROUND

    def clear(self) -> None:
        self.text.text = self.WAITING
        self.figure.visible = False

    def show(self, result, start: tuple) -> None:
        basin = result.basin
        a = basin.attractors
        colours = attractor_colours(a.code)
        edges_x, edges_v = (session.cell_edges(ax.values) for ax in (result.x, result.y))
        self.colours.update(palette=[UNIDENTIFIED_COLOUR, *colours] if colours else
                            [UNIDENTIFIED_COLOUR], low=-1.5, high=len(colours) - 0.5)
        self.names.args = {"names": a.names()}
        self.cells.data = {"image": [basin.label.astype(np.float64)],
                           "x": [min(edges_x)], "y": [min(edges_v)],
                           "dw": [float(np.ptp(edges_x))], "dh": [float(np.ptp(edges_v))]}
        points = a.strobe.reshape(-1, 2)
        points = points[np.all(np.isfinite(points), axis=1)]
        self.strobe.data = {"x": points[:, 0], "v": points[:, 1]}
        self.start.data = {"x": [start[0]], "v": [start[1]]}
        rows = "".join(f'<div><span style="display:inline-block;width:12px;height:12px;'
                       f'background:{c};margin-right:5px"></span>{html.escape(n)}: '
                       f"{100 * f:.1f}% ± {100 * e:.1f}%</div>"
                       for c, n, f, e in zip(colours, a.names(), a.fraction, a.fraction_error))
        if basin.unidentified > 0:
            rows += (f'<div><span style="display:inline-block;width:12px;height:12px;'
                     f'background:{UNIDENTIFIED_COLOUR};margin-right:5px"></span>'
                     f"none identified: {100 * basin.unidentified:.1f}%</div>")
        self.text.text = (f'<div style="font-size:11px">{rows}<br>{result.x.num}×'
                          f"{result.y.num} initial states; ○ the attractors' strobe points, "
                          f"☆ the inspected start; {html.escape(basin.entropy_text())}</div>")
        self.figure.visible = True
