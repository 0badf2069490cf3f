"""The explorer's page: one Bokeh document per browser tab.

The page is made of views that know nothing of requests (maps.MapView, the map's figures;
diagram.SweepDiagram, a sweep's four panels; point_view.PointView, the inspected point's
panel) and of this module's Page, which answers clicks. A click hands the request to the
one compute thread (Taichi's kernels are launched from it alone), says on the page that it
computes, and updates the views when the work is done (a request behind another tab's
says it is queued). While a request of this page runs, the page refuses another. Every
request is checked first (session.point_of, session.line_of); a refused or failed one
puts its message on the page, and the server goes on.

A result's files (HDF5 and figure) are written when a download asks for them, not after
every result: the page is free for the next click as soon as a result is shown. The point
and the zoom are kept in the page's address (``?omega=…&F=…&view=x0,x1,y0,y1``), so that
a view can be shared or reopened. When the tab closes, its folder of downloads and its
results go with it, and a sweep it runs stops at its next progress report.
"""

from __future__ import annotations

import functools
import html
import secrets
import shutil
import time
import weakref
from dataclasses import replace
from functools import partial
from pathlib import Path

from taichi_gear.conventions import STATE_AXES
from taichi_gear.errors import UserError

from . import session
from .diagram import MIN_FRAME, SIZES, SweepDiagram
from .maps import FRAME, TLE_PALETTE, TOOLS, MapView, legend_html, rgba, tle_limit
from .point_view import PointView
from .urls import URL_JS, view_of_url

__all__ = ["FRAME", "PAGES", "TLE_PALETTE", "TOOLS", "Page", "build", "legend_html", "rgba",
           "tle_limit"]

#: Seconds between two progress updates of a sweep on the page.
PROGRESS_EVERY = 0.25
#: Download names a page can offer (served by server.DownloadHandler).
DOWNLOADS = ("trajectory.h5", "trajectory.png", "sweep.h5", "sweep.png", "sweep_back.h5",
             "sweep_back.png")
#: The open pages by their download token (server.DownloadHandler asks them for files).
PAGES: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
#: Short parameter names of the download names (trajectory_w0.9627_F0.1354_e0.25.h5).
SHORT_NAMES = {"omega": "w", "F": "F", "eps": "e", "x0": "x", "v0": "v"}
#: What a click does on a map, by the mode button's index.
CLICK_MODES = {0: None, 1: "row", 2: "column"}
#: What the page around the maps takes of the window, in pixels (as Chromium lays it out:
#: tests/explore/test_explore_browser.py checks it at four window sizes): across, the
#: point panel, the legend and the map's axis and toolbar; down, the header, the controls
#: and status lines, the tabs and the map's title and axis; and what the point panel
#: takes down besides its portrait.
AROUND_MAP = (830, 259)
AROUND_PORTRAIT = 450
#: The least and largest map frame (width, height), and portrait height, in pixels.
MAP_FRAME = ((200, 1400), (200, 1000))
PORTRAIT = (100, 320)
#: The portrait's height in a window of 1280 × 800 (until the browser gives its size).
PORTRAIT_AT_800 = 207
#: How much lower a line sweep's four frames are together than the portrait's frame.
BELOW_PORTRAIT = 60
#: What a sweep file's diagram takes down beyond its four frames and beyond the map
#: frame's share of the window (its title, toolbar, the panels' borders and axis, the
#: keys under it, against the map's title and axis); the frames' share is scaled to fit.
AROUND_DIAGRAM = 90


def fitted_sizes(width: int, height: int) -> tuple[int, int, int]:
    """(map frame width, map frame height, portrait height) for a window of ``width`` ×
    ``height`` pixels: the maps as large as the window leaves them, the point panel's
    figures as high as it allows."""
    def clamp(value, limits):
        return int(min(max(value, limits[0]), limits[1]))

    return (clamp(width - AROUND_MAP[0], MAP_FRAME[0]),
            clamp(height - AROUND_MAP[1], MAP_FRAME[1]),
            clamp(height - AROUND_PORTRAIT, PORTRAIT))


#: Sends the window's size to the server once the page is shown and after each resize.
VIEWPORT_JS = """
const send = () => { viewport.data = {w: [window.innerWidth], h: [window.innerHeight]}; };
send();
window.addEventListener("resize", () => {
  clearTimeout(window.taichiGearFit);
  window.taichiGearFit = setTimeout(send, 200);
});
"""
#: The status lines' height in pixels (one line of text) and their style sheet (Bokeh's
#: Div draws its text in a .bk-clearfix block inside its shadow root).
STATUS_HEIGHT = 18
STATUS_CSS = """
.bk-clearfix { white-space: nowrap; overflow: hidden; text-overflow: ellipsis;
               line-height: 18px; }
:host(:hover) .bk-clearfix { white-space: normal; overflow: visible; position: relative;
                             z-index: 10; background: #ffffff; }
"""
#: What the status lines say once the server is gone (run in the browser).
CONNECTION_LOST_JS = """
const gone = '<span style="color:#b71c1c"><b>the connection to the server is lost</b>: ' +
  'nothing more will be computed here; start the explorer again and reload the page</span>';
status.text = gone;
if (!sweep_status.text.startsWith('<b>')) {  // a progress line: it will not go on
  sweep_status.text = '';
}
"""
#: Seconds between two looks at the tab's connection (a closed tab's work stops then).
CONNECTION_CHECK_S = 0.5
#: Seconds between two looks at an incomplete map's file for new tiles.
FILE_CHECK_S = 5.0


class PageClosed(Exception):
    """Raised in a running job whose tab has closed, to stop it."""


def combined(method):
    """``method``'s changes of the page sent as one message (Document.hold): the browser
    applies them together and redraws once, not once for each."""
    @functools.wraps(method)
    def wrapper(self, *args):
        self.holding += 1
        if self.holding == 1:
            self.doc.hold("combine")
        try:
            return method(self, *args)
        finally:
            self.holding -= 1
            if self.holding == 0:
                self.doc.unhold()

    return wrapper


def _where(params: dict) -> str:
    """ω = 0.95, F = 0.1, ε = 0.25: a point's parameters as the page writes them."""
    return ", ".join(f"{session.NAMES[k]} = {v:.6g}" for k, v in params.items())


def _names(params: dict) -> str:
    return "_".join(f"{SHORT_NAMES[k]}{v:.6g}" for k, v in params.items())


class Page:
    """The document of one tab: its views, its state (busy or not), its callbacks."""

    def __init__(self, doc, source: session.Source, workspace: Path, executor):
        from bokeh.models import Div

        self.doc, self.source, self.executor = doc, source, executor
        self.token = secrets.token_hex(8)  # this tab's folder of downloads
        self.folder = Path(workspace) / self.token
        self.folder.mkdir(parents=True, exist_ok=True)
        self.busy = False
        self.holding = 0  # depth of combined methods running
        self.closed = False
        self.pending: set = set()  # this tab's futures, cancelled when it closes
        self.computed: dict = {}  # "trajectory"/"sweep": (result, save-as name, number)
        self.written: dict = {}  # download name: the number of the result its file holds
        self.results = 0  # results offered so far: each one's number
        self.starting = None  # a queued request's "computing" line, shown when it runs
        self.point = None  # the inspected point (session.Point) and where it came from
        self.point_source = source
        self.diagram = None  # the sweep diagram shown (SweepDiagram)
        self.sweep_source = None  # the map page's last line sweep, as a sweep Source
        PAGES[self.token] = self
        doc.on_session_destroyed(self._closed)
        # status lines of one line's height: a message that wrapped moved the map down
        # while the page was in use; a longer one ends in "…" and shows whole under the
        # mouse, over what is below it
        # as wide as the window leaves them beside the controls (stretch_width)
        self.status = Div(name="status", text="click a point to inspect it",
                          sizing_mode="stretch_width", min_width=240, height=STATUS_HEIGHT,
                          stylesheets=[STATUS_CSS], css_classes=["status"])
        self.sweep_status = Div(name="sweep-status", text="", sizing_mode="stretch_width",
                                min_width=240, height=STATUS_HEIGHT,
                                stylesheets=[STATUS_CSS], css_classes=["sweep-status"])
        self.sweep_links = Div(name="sweep-downloads", text="", sizing_mode="stretch_width",
                               min_width=240, height=STATUS_HEIGHT, stylesheets=[STATUS_CSS])
        self.mode = None
        self.portrait = PORTRAIT_AT_800  # until the browser says the window's size
        several = source.kind == "map" and source.result.ics.count > 1
        self.point_view = PointView(several, self._choose, self._basin,
                                    sweeps=source.kind == "map")
        self.summary = self.point_view.summary
        doc.title = f"taichi-gear explore {source.path.name}"
        doc.add_root(self._layout())
        self._fit_to_window()
        self._say_when_disconnected()
        self.connected = False  # the tab's connection was seen (_watch_connection)
        doc.add_periodic_callback(self._watch_connection, CONNECTION_CHECK_S * 1000)
        self._follow_url()

    def _fit_to_window(self) -> None:
        """The page fills the window: the browser sends its size (VIEWPORT_JS) when the
        page is shown and when it changes, and the maps and the point panel's figures
        take the sizes fitted to it (fitted_sizes)."""
        from bokeh.models import ColumnDataSource, CustomJS

        self.viewport = ColumnDataSource({"w": [0], "h": [0]}, name="viewport")
        self.doc.add_root(self.viewport)  # in the document, so that its changes come back
        self.viewport.on_change("data", lambda _a, _old, new: self.fit(new["w"][0],
                                                                       new["h"][0]))
        self.doc.js_on_event("document_ready", CustomJS(args={"viewport": self.viewport},
                                                        code=VIEWPORT_JS))

    def fit(self, width, height) -> None:
        """The figures' sizes for a window of ``width`` × ``height`` pixels."""
        if not (width and height):
            return
        map_width, map_height, portrait = fitted_sizes(int(width), int(height))
        self.portrait = portrait
        if self.map_view is not None:
            self.map_view.fit(map_width, map_height)
            if self.diagram is not None:  # a line sweep's, in the point panel
                self.diagram.fit(self._compact_scale())
        elif self.diagram is not None:  # a sweep file's, in the map's place
            frames = sum(self.diagram.base_heights)
            self.diagram.fit(max(map_height - AROUND_DIAGRAM, 80) / frames, map_width)
        self.point_view.fit(portrait)

    def _compact_scale(self) -> float:
        """The scale of a line sweep's panels in the point panel: their four frames
        together BELOW_PORTRAIT lower than the portrait's frame, and MIN_FRAME each at least.
        The tallest tab sets the point panel's height, and the diagram's title row, axis
        and keys take about 120 px beyond its frames, the portrait's about 70: the sweep
        tab is then at most about 10 px taller than the portrait's, which the panel leaves
        free below it (measured at 1024 × 700 and 1280 × 800, an --ics cell's summary and
        a sweep both ways shown)."""
        frames = max(self.portrait - BELOW_PORTRAIT, 4 * MIN_FRAME)
        return frames / sum(SIZES["compact"][1])

    def _say_when_disconnected(self) -> None:
        """When the page loses its server (stopped, or the network gone), its status lines
        say so, in the browser: nothing it shows as computing will come."""
        from bokeh.models import CustomJS

        self.doc.js_on_event("connection_lost", CustomJS(
            args={"status": self.status, "sweep_status": self.sweep_status},
            code=CONNECTION_LOST_JS))

    # ------------------------------------------------------------------ layout

    def _layout(self):
        from bokeh.layouts import column, row
        from bokeh.models import Button, ColumnDataSource, CustomJS, Div, RadioButtonGroup

        self.header = Div(name="header", width=900, text=self._header())
        self.url_point = ColumnDataSource({"name": [], "value": []}, name="url-point")
        if self.source.kind == "map":
            self.map_view = MapView(self.source.result, self._on_map_tap)
            left = self._map_panel()
            # a map over an initial state (a basin map) has no line to sweep along: its
            # sweeps would start from the numerics' state, not from its cells'
            labels = ["inspect point"] + ([] if session.state_axes(self.source) else
                                          ["sweep along row", "sweep along column"])
            self.mode = RadioButtonGroup(name="mode", labels=labels, active=0)
            # which way a line sweep goes: both shows hysteresis (up, then down)
            self.direction = RadioButtonGroup(name="sweep-direction",
                                              labels=list(session.LINE_DIRECTIONS), active=0,
                                              visible=len(labels) > 1)
            # the reload button only where the file may still grow (a map being written)
            complete = self.source.result.complete
            self.reload = Button(name="reload", label="reload the file", width=150,
                                 height=30, css_classes=["reload"], visible=not complete)
            self.reload.on_click(self._reload)
            controls = row(Div(text="a click does:"), self.mode,
                           Div(text="sweeps:", visible=len(labels) > 1), self.direction,
                           self.reload)
            ranges = {"x_range": self.map_view.x_range, "y_range": self.map_view.y_range}
            if not self.source.result.complete:
                self.doc.add_periodic_callback(self._look_at_file, FILE_CHECK_S * 1000)
        else:
            self.map_view = None
            self.diagram = SweepDiagram(self.source.result, self._on_sweep_tap)
            left = self.diagram.layout
            controls = Div(text="")
            ranges = {"x_range": self.diagram.panels[0].x_range, "y_range": None}
        url = CustomJS(args={"point": self.url_point, **ranges}, code=URL_JS)
        self.url_point.js_on_change("data", url)
        for r in ranges.values():
            if r is not None:
                r.js_on_change("start", url)
                r.js_on_change("end", url)
        status = column(self.status, self.sweep_status, self.sweep_links,
                        sizing_mode="stretch_width")
        return column(self.header, row(controls, status, sizing_mode="stretch_width"),
                      row(left, self.point_view.layout()), sizing_mode="stretch_width")

    def _header(self) -> str:
        return (f"<b>{html.escape(self.source.path.name)}</b>: a {self.source.kind} at "
                f"{html.escape(session.context(self.source))}. Hover for a point's values; "
                "click to inspect it.")

    def _map_panel(self):
        from bokeh.layouts import column, row
        from bokeh.models import TabPanel, Tabs

        view = self.map_view
        # tabs: with the point panel and the status all in view at 1280×800 (tested)
        tabs = [TabPanel(child=row(view.figures[0], view.legend), title="code"),
                TabPanel(child=view.figures[1], title="TLE")]
        if view.count_map is not None:  # the coexisting attractors, as the PNG's third panel
            tabs.append(TabPanel(child=view.count_map, title="attractors found"))
        self.map_tabs = Tabs(name="map-tabs", tabs=tabs)
        return column(view.note, self.map_tabs)

    def _follow_url(self) -> None:
        """The view the page's address names: its zoom, and its point inspected."""
        try:
            request = self.doc.session_context.request
            arguments = request.arguments if request is not None else {}
        except AttributeError:  # a document outside a server (the tests build some)
            return
        try:
            wanted = view_of_url(self.source, arguments)
        except UserError as err:
            self._refused(err)
            return
        if wanted.zoom is not None:
            x_range = (self.map_view.x_range if self.map_view else
                       self.diagram.panels[0].x_range)
            x_range.update(start=wanted.zoom[0], end=wanted.zoom[1])
            if self.map_view and len(wanted.zoom) == 4:
                self.map_view.y_range.update(start=wanted.zoom[2], end=wanted.zoom[3])
        if wanted.point is not None:
            self._inspect(*wanted.point)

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

    def _on_line_tap(self, event):
        """A click on the diagram of the map page's sweep: that sweep point's trajectory,
        from its end state in the sweep."""
        self._inspect(event.x, None, self.sweep_source)

    def _start(self, message: str, short: bool = False) -> bool:
        if self.busy:
            self.status.text = ("<b>busy:</b> this page is still computing; the new "
                                "request was not started")
            return False
        self.busy = True
        computing = f"<b>computing</b> {html.escape(message)} …"
        self.status.text = computing
        if getattr(self.executor, "busy", lambda: False)():
            soon = " (at its next step)" if short else ""
            self.status.text = (f"<b>queued</b> behind another computation{soon}: "
                                f"{html.escape(message)}")
            self.starting = computing  # shown once the compute thread takes it
        return True

    def _refused(self, err: Exception) -> None:
        self.status.text = f'<span style="color:#b71c1c"><b>error:</b> {html.escape(str(err))}</span>'

    def _watch_connection(self) -> None:
        """A closed tab's connection goes at once, its session only after Bokeh's unused
        time (server.SESSION_UNUSED_MS, and the check after it: 3 to 5 s): once the
        connection that was there has gone, the tab is closed (_closed) within
        CONNECTION_CHECK_S. Bokeh's page does not connect again (it says the connection
        is lost)."""
        live = getattr(self.doc.session_context, "_session", None)  # bokeh.server's
        if self.closed or live is None:
            return
        if live.connection_count:
            self.connected = True
        elif self.connected:
            self._closed(None)

    def _closed(self, _context) -> None:
        """The tab is gone: its queued work is dropped, a running sweep stops at its next
        progress report, nothing is sent to it any more, and its results and folder of
        downloads are removed."""
        self.closed = True
        for future in list(self.pending):
            future.cancel()
        PAGES.pop(self.token, None)
        self.computed.clear()
        self.point_view.attractors = []
        shutil.rmtree(self.folder, ignore_errors=True)

    def _later(self, callback) -> None:
        """``callback`` on this page's thread, unless the tab has closed."""
        if self.closed:
            return
        try:
            self.doc.add_next_tick_callback(callback)
        except Exception:  # noqa: BLE001 - the session went away meanwhile
            self.closed = True

    def _run(self, work, done, failed=None, short: bool = False) -> None:
        """``work()`` on the compute thread (a ``short`` job before the long ones, and
        inside a running one at its next step), then ``done(result)`` on this page's
        thread; an error goes to the status line, and the page is free again either
        way."""
        starting, self.starting = self.starting, None

        def started_work():
            if self.closed:
                raise PageClosed("the tab closed")
            if starting:  # it was queued: say that it runs now
                self._later(partial(setattr, self.status, "text", starting))
            return work()

        future = (self.executor.submit(started_work, short=short)
                  if hasattr(self.executor, "yield_to_short")  # server.ComputeThread
                  else self.executor.submit(started_work))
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

    def _stopper(self, describe):
        """A progress callable of a long job: stops it when the tab closes, and puts
        ``describe(done, total)`` in the sweep's status line at most every PROGRESS_EVERY."""
        last = [0.0]

        def progress(done, total):
            if self.closed:
                raise PageClosed("the tab closed: the job stops")
            # between two steps of this job: another tab's click runs now
            if hasattr(self.executor, "yield_to_short"):  # server.ComputeThread
                self.executor.yield_to_short()
            now = time.monotonic()
            if now - last[0] < PROGRESS_EVERY and done < total:
                return
            last[0] = now
            self._later(partial(setattr, self.sweep_status, "text", describe(done, total)))

        return progress

    def _inspect(self, x, y, source=None) -> None:
        source = source or self.source
        try:
            point = session.point_of(source, x, y)
        except UserError as err:
            self._refused(err)
            return
        where = _where(point.params)
        several = source.kind == "map" and source.result.ics.count > 1
        what = (f"the attractors of {source.result.ics.count} initial states"
                if several else "the trajectory")
        if not self._start(f"{what} at {where}", short=True):
            return
        started = time.monotonic()
        self._run(lambda: session.attractors_at(source, point),
                  partial(self._show_point, source, point, started), short=True)

    @combined
    def _show_point(self, source, point, started, attractors) -> None:
        seconds = time.monotonic() - started
        self.point, self.point_source = point, source
        total = source.result.ics.count if source.kind == "map" else 1
        self.point_view.show(attractors, total)
        if self.point_view.choice.active != 0:
            self.point_view.choice.active = 0  # its on_change shows the first one
        else:
            self._choose(0)
        where = _where(point.params)
        shown = len(self.point_view.attractors)  # those that settled
        found = (f": {shown} attractors" if shown > 1 else "")
        self.status.text = f"inspected {where}{found} in {seconds:.2f} s"
        self._mark(point, source)

    @combined
    def _choose(self, i: int) -> None:
        """Attractor ``i`` of the inspected point in the summary, histories and downloads."""
        view, point = self.point_view, self.point
        if point is None or not 0 <= i < len(view.attractors):
            return
        chosen = replace(point, start=view.attractors[i].start)
        where = _where(point.params)
        view.select(i, where, point.code, session.command_of(self.point_source, chosen))
        suffix = f"_{chr(ord('a') + i)}" if len(view.attractors) > 1 else ""
        named = {**point.params, **(dict(zip(STATE_AXES, chosen.start))
                                    if session.state_axes(self.source) else {})}
        view.links.text = self._offer("trajectory", view.attractors[i].trajectory,
                                      f"trajectory_{_names(named)}{suffix}")


    def _mark(self, point, source) -> None:
        """Draw where the inspected point is: a ring on the maps, a line on the diagram,
        and its coordinates in the page's address."""
        values = {**dict(zip(("x0", "v0"), point.start)), **point.params}
        if self.map_view is not None:
            r = self.source.result
            self.map_view.picked.data = {"x": [values[r.x.name]], "y": [values[r.y.name]]}
            names = [r.x.name, r.y.name]
        else:
            names = [self.source.result.param]
        if self.diagram is not None:
            self.diagram.mark(values[self.diagram.result.param])
        if source is self.source:  # a point of the file, not of a sweep the page ran
            self.url_point.data = {"name": names, "value": [repr(values[n]) for n in names]}

    def _basin(self) -> None:
        """The basin of attraction at the inspected point (session.basin_of), computed as a
        sweep is: on the compute thread, with its progress in the status area."""
        point = self.point
        if point is None:
            return
        where = _where(point.params)
        if not self._start(f"the basin of attraction at {where}"):
            return
        started = time.monotonic()
        cells = session.BASIN_CELLS ** 2
        progress = self._stopper(lambda done, total: (
            f"basin at {html.escape(where)}: {done} of {total} initial states "
            f"({100 * done // max(total, 1)}%)"))
        view = self.point_view
        start = view.attractors[min(view.choice.active, len(view.attractors) - 1)].start
        self._run(lambda: session.basin_of(self.point_source, point, progress),
                  partial(self._show_basin, point, start, started, cells))

    @combined
    def _show_basin(self, point, start, started, cells, result) -> None:
        seconds = time.monotonic() - started
        self.point_view.show_basin(result, start)
        self.sweep_status.text = (f"<b>basin</b> of {cells} initial states: "
                                  f"{html.escape(result.basin.summary())}, in {seconds:.1f} s")
        where = _where(point.params)
        self.status.text = f"computed the basin of attraction at {where}"

    def _line(self, along: str, x, y) -> None:
        try:
            active = self.direction.active
            if active not in range(len(session.LINE_DIRECTIONS)):  # a tampered client
                raise session.RequestError(f"unknown sweep direction {active!r}")
            line = session.line_of(self.source, along, x, y,
                                   session.LINE_DIRECTIONS[active])
        except UserError as err:
            self._refused(err)
            return
        if not self._start(f"the sweep of {line.describe()}"):
            return
        self.sweep_status.text = f"sweep of {html.escape(line.describe())}: starting"
        r = self.source.result
        at = line.fixed[r.y.name] if along == "row" else line.fixed[r.x.name]
        for span in self.map_view.markers:
            span.visible = span.dimension == ("width" if along == "row" else "height")
            span.location = at
        self.sweep_links.text = ""
        what = html.escape(line.describe())
        points = self._stopper(lambda done, total: (
            f"sweep of {what}: {done} of {total} points ({100 * done // max(total, 1)}%)"))
        stages = self._stopper(lambda done, total: (
            f"sweep of {what}: continuing its orbits, stage {done} of {total}"))
        started = time.monotonic()
        self._run(lambda: session.line_sweeps(self.source, line, points, stages),
                  partial(self._show_sweep, line, started))

    @combined
    def _show_sweep(self, line, started, results) -> None:
        seconds = time.monotonic() - started
        result = results[0]
        both = len(results) > 1
        located = " and ".join(str(len(r.bifurcations)) for r in results)
        self.sweep_status.text = (f"<b>done</b>: {html.escape(result.summary())}"
                                  f"{', and back' if both else ''}, {located} bifurcations "
                                  f"located, in {seconds:.1f} s")
        self.status.text = f"swept {html.escape(line.describe())}"
        stem = f"sweep_{line.axis.name}_{_names(line.fixed)}"
        # named by the way it went: up is the default, unnamed
        links = [self._offer("sweep", result, stem + (
            f"_{result.direction}" if both or result.direction != "up" else ""))]
        self.computed.pop("sweep_back", None)  # an earlier sweep's way back goes
        if both:  # the way back too, its links after the first's
            links.append(self._offer("sweep_back", results[1],
                                     f"{stem}_{results[1].direction}"))
        self.sweep_links.text = "; ".join(links)
        self.sweep_source = session.Source(Path(f"{stem}.h5"), "sweep", result)
        self.diagram = SweepDiagram(result, self._on_line_tap, size="compact",
                                    link=self.map_view, map_result=self.source.result,
                                    other=results[1] if both else None,
                                    scale=self._compact_scale())
        self.point_view.show_sweep(self.diagram.layout)

    # ------------------------------------------------------------------ the file

    def _look_at_file(self) -> None:
        """An incomplete map's file changed (a batch is writing it): say so on the button."""
        now = session.file_time(self.source.path)  # against the time of what it shows
        if now != self.source.file_time and not self.closed:
            self.reload.label = "reload: the file changed"
            self.reload.button_type = "primary"

    def _reload(self) -> None:
        """Read the file again (on the compute thread) and put its cells in the maps."""
        if not self._start(f"reading {self.source.path.name} again"):
            return
        self._run(lambda: session.open_source(self.source.path), self._reloaded)

    @combined
    def _reloaded(self, source) -> None:
        if source.kind != "map" or (source.result.x, source.result.y) != (
                self.source.result.x, self.source.result.y):
            self._refused(session.RequestError(f"{source.path.name} is no longer the map "
                                               "this page shows: open it again"))
            return
        self.source = source
        self.map_view.refresh(source.result)
        self.header.text = self._header()
        self.reload.label = "reload the file"
        self.reload.button_type = "default"
        r = source.result
        self.status.text = (f"read {html.escape(source.path.name)} again: "
                            f"{int(r.tile_done.sum())} of {r.tile_done.size} tiles computed")

    # ------------------------------------------------------------------ downloads

    def _offer(self, stem: str, result, name: str) -> str:
        """The links to ``stem``.h5 and .png of ``result``, saved as ``name``.h5 and .png;
        the files are written when first asked for (download_file)."""
        self.results += 1
        self.computed[stem] = (result, name, self.results)
        links = " ".join(f'<a class="download" href="/download/{self.token}/{stem}.{ext}" '
                         f'download="{name}.{ext}">{label}</a>'
                         for ext, label in (("h5", "HDF5"), ("png", "PNG")))
        return f"download {html.escape(name)}: {links}"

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
