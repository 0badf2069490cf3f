"""The explorer without a browser: what it opens, which requests it refuses, how much of
a large map it sends, and its command line."""

import dataclasses
import itertools
import re
import time

import numpy as np
import pytest

from taichi_gear.explore import session
from taichi_gear.point_fields import ENGINEERING_FIELDS

SHORT = {"transient": 200, "record": 64}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map

    folder = tmp_path_factory.mktemp("explore_unit")
    behaviour_map(Axis("omega", 0.5, 1.5, 6), Axis("F", 0.05, 0.2, 4), out=folder / "map.h5",
                  **SHORT)
    return folder


def test_only_map_and_sweep_files_are_opened(small, tmp_path):
    import taichi_gear as tg
    from taichi_gear.errors import UserError

    assert session.open_source(small / "map.h5").kind == "map"
    tg.trajectory(0.6, 0.1, 0.25, **SHORT).save(tmp_path / "t.h5")
    with pytest.raises(UserError, match="trajectory file; the explorer opens a map or a sweep"):
        session.open_source(tmp_path / "t.h5")
    with pytest.raises(UserError, match="no such file"):
        session.open_source(tmp_path / "missing.h5")
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    with pytest.raises(UserError, match="cannot read"):
        session.open_source(tmp_path / "junk.h5")


def test_requests_outside_the_file_or_not_numbers_are_refused(small):
    source = session.open_source(small / "map.h5")
    x, y = source.result.x.values, source.result.y.values
    point = session.point_of(source, x[2] + 1e-6, y[1])
    assert point.index == (1, 2) and point.params["omega"] == x[2]
    assert point.code == source.result.code_table[source.result.code_index[1, 2]]
    for bad_x, bad_y, message in ((np.nan, y[0], "must be finite"),
                                  ("1e0x", y[0], "must be a number"),
                                  (x[-1] + 0.2, y[0], "outside the file's range"),
                                  (x[0], np.inf, "must be finite")):
        with pytest.raises(session.RequestError, match=message):
            session.point_of(source, bad_x, bad_y)
    with pytest.raises(session.RequestError, match="along must be row or column"):
        session.line_of(source, "diagonal", x[0], y[0])
    line = session.line_of(source, "column", x[3], y[2])
    assert line.axis.name == "F" and line.axis.num == 4 and line.fixed["omega"] == x[3]


def test_a_map_cell_not_computed_is_refused(small):
    source = session.open_source(small / "map.h5")
    code = source.result.code_index.copy()
    code[0, 0] = -1
    partial = dataclasses.replace(source, result=dataclasses.replace(source.result,
                                                                     code_index=code))
    with pytest.raises(session.RequestError, match="not computed"):
        session.point_of(partial, source.result.x.values[0], source.result.y.values[0])


#: The engineering values of a map's cells, in the hover.
ENGINEERING_NAMES = tuple(f.name for f in ENGINEERING_FIELDS)


def big_source(small, nx=3000, ny=2500):
    """The small map's file, stretched to nx × ny cells (for what the page sends)."""
    from taichi_gear.axes import Axis

    source = session.open_source(small / "map.h5")
    r = source.result
    rng = np.random.default_rng(0)
    code = rng.integers(-1, len(r.code_table), size=(ny, nx)).astype(np.int16)
    fields = {name: np.broadcast_to(getattr(r, name)[:1, :1],
                                    (ny, nx, *np.shape(getattr(r, name))[2:])).copy()
              for name in ("tle", "zero_one", "n_attractors", *ENGINEERING_NAMES)}
    fields["tle"] = rng.normal(size=(ny, nx))
    result = dataclasses.replace(r, x=Axis("omega", 0.5, 1.5, nx), y=Axis("F", 0.05, 0.2, ny),
                                 code_index=code, **fields)
    return dataclasses.replace(source, result=result)


def test_the_map_hover_reads_each_cells_engineering_values(small, tmp_path):
    from types import SimpleNamespace

    from bokeh.document import Document
    from bokeh.models import HoverTool

    from taichi_gear.explore.maps import MISSING, NOT_COMPUTED, hover_values
    from taichi_gear.explore.page import Page
    from taichi_gear.point_fields import HOVER_VALUES

    source = session.open_source(small / "map.h5")
    r = source.result
    page = Page(Document(), source, tmp_path, executor=None)
    figure = page.doc.get_model_by_name("code-map")
    cells = figure.renderers[0].data_source.data
    for name in ("dynamic_factor", "fm_max", "impact_rate", "impact_speed", "dte_rms"):
        # a NaN (no back-side impact) as maps.MISSING, which the hover's formatter names
        np.testing.assert_array_equal(cells[name][0],
                                      np.where(np.isnan(getattr(r, name)), MISSING,
                                               getattr(r, name)), err_msg=name)
    assert (cells["impact_speed"][0] == MISSING).any()  # this map has cells without impact
    # every hover format is one MISSING_JS writes (0.000…, or 0.0…%)
    assert all(re.fullmatch(r"0(\.0+)?%?", form) for _, _, form, _ in HOVER_VALUES)
    # the share disengaged is the third of the five states' (conventions.STATE_NAMES)
    np.testing.assert_array_equal(cells["share_disengaged"][0], r.state_share[..., 2])
    assert (cells["dynamic_factor"][0] > 0).all()  # every cell has one
    # a cell not computed (a tile not done; a file without the values: its F_m NaN) reads
    # "not computed", not "no impact"
    cells = SimpleNamespace(impact_speed=np.array([[np.nan, 0.5, np.nan, np.nan]]),
                            fm_max=np.array([[1.0, 1.0, 1.0, np.nan]]),
                            code_index=np.array([[0, 0, -1, 0]]))
    np.testing.assert_array_equal(
        hover_values(cells, "impact_speed", np.ix_([0], [0, 1, 2, 3]))[0],
        [MISSING, 0.5, NOT_COMPUTED, NOT_COMPUTED])
    tips = dict(next(t for t in figure.tools if isinstance(t, HoverTool)).tooltips)
    assert tips["dynamic factor"] == "@dynamic_factor{0.000}"
    assert tips["time disengaged"] == "@share_disengaged{0.0%}"


def test_a_large_map_is_sent_at_most_1024_cells_a_side_with_its_own_values(small, tmp_path):
    from bokeh.document import Document

    from taichi_gear.explore.page import Page

    source = big_source(small)
    started = time.monotonic()
    page = Page(Document(), source, tmp_path, executor=None)
    built = time.monotonic() - started
    image = page.doc.get_model_by_name("code-map").renderers[0].data_source.data
    shown = image["code"][0]
    assert shown.shape == (1024, 1024)
    rows = session.display_indices(source.result.y.values)
    cols = session.display_indices(source.result.x.values)
    np.testing.assert_array_equal(shown, source.result.code_index[np.ix_(rows, cols)])
    np.testing.assert_array_equal(image["tle"][0], source.result.tle[np.ix_(rows, cols)])
    np.testing.assert_array_equal(image["xval"][0][0], source.result.x.values[cols])
    assert rows[0] == 0 and rows[-1] == 2499 and cols[-1] == 2999
    print(f"page of a 3000×2500 map built in {built:.2f} s")


def test_a_map_whose_axis_runs_downwards_is_shown_and_clicked_in_its_own_values(small,
                                                                               tmp_path):
    from bokeh.document import Document

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page

    source = session.open_source(small / "map.h5")
    r = source.result
    flipped = dataclasses.replace(source, result=dataclasses.replace(
        r, x=Axis("omega", r.x.stop, r.x.start, r.x.num), code_index=r.code_index[:, ::-1]))
    point = session.point_of(flipped, r.x.values[1], r.y.values[2])
    assert point.params["omega"] == r.x.values[1]
    assert point.code == r.code_table[r.code_index[2, 1]]
    data = Page(Document(), flipped, tmp_path, executor=None).doc.get_model_by_name(
        "code-map").renderers[0].data_source.data
    np.testing.assert_allclose(data["xval"][0][0], r.x.values)  # drawn left to right
    np.testing.assert_array_equal(data["code"][0], r.code_index)


def test_downloads_are_only_the_files_a_page_computes():
    from taichi_gear.explore.server import DOWNLOAD_PATTERN

    good = "/download/0123456789abcdef/trajectory.png"
    assert re.fullmatch(DOWNLOAD_PATTERN, good)
    for bad in ("/download/0123456789abcdef/../map.h5", "/download/xyz/trajectory.h5",
                "/download/0123456789abcdef/map.h5", "/download/0123456789abcdef/sweep.h5/x",
                "/download/0123456789ABCDEF/sweep.h5"):
        assert not re.fullmatch(DOWNLOAD_PATTERN, bad), bad


def test_the_command_refuses_a_bad_file_or_port_in_one_line(small, tmp_path, capsys):
    import socket

    from taichi_gear_cli.main import main

    assert main(["explore", str(tmp_path / "missing.h5"), "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: cannot read") and err.rstrip().endswith("no such file")
    assert err.count("\n") == 1
    assert main(["explore", str(small / "map.h5"), "--no-browser", "--port", "0"]) == 2
    assert "--port" in capsys.readouterr().err
    assert main(["explore", str(small / "map.h5"), "--no-browser", "--host", "::1"]) == 2
    assert "IPv6 addresses are not supported" in capsys.readouterr().err
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["explore", str(small / "map.h5"), "--no-browser", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: cannot listen on 127.0.0.1:{port}") and "Traceback" not in err


def test_the_server_answers_only_its_page_and_ctrl_c_stops_it(small, tmp_path):
    """The page is served; a download that no page computed, or a path outside the
    download folder, is a 404; SIGINT then stops the server with exit code 0."""
    import signal
    import subprocess
    import sys
    import urllib.error
    import urllib.request

    # a shell without job control starts background jobs (a CI run among them) with
    # SIGINT ignored, and the child would inherit that: restore Python's Ctrl-C handler,
    # as a terminal gives it
    launcher = ("import runpy, signal, sys; signal.signal(signal.SIGINT, "
                "signal.default_int_handler); sys.argv = sys.argv[1:]; "
                "runpy.run_module('taichi_gear_cli.main', run_name='__main__')")
    proc = subprocess.Popen([sys.executable, "-c", launcher, "taichi-gear", "explore",
                             str(small / "map.h5"), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**__import__("os").environ, "PYTHONUNBUFFERED": "1"})
    try:
        url = re.search(r"at (http://\S+/)", proc.stdout.readline()).group(1)
        assert b"<title>taichi-gear explore map.h5</title>" in urllib.request.urlopen(url).read()
        for path in ("download/0123456789abcdef/trajectory.h5", "download/..%2F..%2Fmap.h5",
                     "download/0123456789abcdef/..%2Fmap.h5", "map.h5"):
            with pytest.raises(urllib.error.HTTPError) as refused:
                urllib.request.urlopen(url + path)
            assert refused.value.code == 404, path
        proc.send_signal(signal.SIGINT)
        assert proc.wait(15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_cell_of_a_map_with_several_initial_states_is_inspected_from_one_that_reached_it(
        tmp_path):
    """With --ics the map shows the attractor most initial states reach; the click starts
    from the first initial state that reached it, and finds that code again."""
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import InitialConditions, behaviour_map

    behaviour_map(Axis("omega", 1.9, 2.2, 3), Axis("F", 0.1, 0.1, 1), ics=InitialConditions(9),
                  out=tmp_path / "ics.h5", **SHORT)
    source = session.open_source(tmp_path / "ics.h5")
    r = source.result
    states = r.ics.states(r.numerics)
    for column in range(3):
        point = session.point_of(source, r.x.values[column], r.y.values[0])
        first = int(np.nonzero(r.ic_code_index[0, column] == r.code_index[0, column])[0][0])
        assert point.start == tuple(states[first])
        assert session.inspect(source, point).code == point.code
    assert (r.numerics.x0, r.numerics.v0) not in [tuple(s) for s in states]  # not (x0, v0)


@pytest.mark.parametrize("fixed_transient", [False, True])
def test_a_cells_attractors_are_the_maps_in_the_mode_the_file_records(tmp_path,
                                                                     fixed_transient):
    """The explorer runs a cell's initial states by the map's own rule (jobs.maps
    .cell_outcomes), staged or the whole transient as the file says: the attractors it
    lists are the map's count, and each initial state's code the file's."""
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import InitialConditions, MapResult, behaviour_map

    path = tmp_path / "ics.h5"
    behaviour_map(Axis("omega", 1.9, 2.2, 3), Axis("F", 0.1, 0.1, 1), ics=InitialConditions(6),
                  out=path, fixed_transient=fixed_transient, **SHORT)
    r = MapResult.load(path)
    assert r.fixed_transient == fixed_transient
    source = session.open_source(path)
    for column in range(3):
        point = session.point_of(source, r.x.values[column], r.y.values[0])
        found = session.attractors_at(source, point)
        assert len(found) == r.n_attractors[0, column]
        assert sum(a.reached for a in found) == r.ics.count
        codes = [r.code_table[i] for i in r.ic_code_index[0, column]]
        assert {a.trajectory.code for a in found} <= set(codes)


def test_a_sweep_file_s_diagram_draws_its_continued_branches(tmp_path):
    """Stable branches solid and unstable ones dashed, under the simulated points."""
    from concurrent.futures import ThreadPoolExecutor

    from bokeh.document import Document
    from bokeh.models import GlyphRenderer, MultiLine, Scatter

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import build
    from taichi_gear.jobs.sweep import sweep

    sweep(Axis("omega", 1.8, 1.74, 13), fixed={"F": 0.13, "eps": 0.25}, direction="down",
          out=tmp_path / "s.h5", **SHORT)
    doc = Document()
    with ThreadPoolExecutor(1) as executor:
        build(doc, session.open_source(tmp_path / "s.h5"), tmp_path, executor)
    diagram = doc.get_model_by_name("sweep-diagram")
    renderers = [r for r in diagram.renderers if isinstance(r, GlyphRenderer)]
    kinds = [type(r.glyph).__name__ for r in renderers]
    lines = [r for r in renderers if isinstance(r.glyph, MultiLine)]
    # the sweep passes the period-3 orbit's period-doubling at 1.7559 (located against the
    # reference's multiplier −1 in test_continuation): both kinds of line
    assert sorted(str(r.glyph.line_dash) for r in lines) == ["dashed", "solid"], kinds
    first_dots = next(i for i, r in enumerate(renderers) if isinstance(r.glyph, Scatter))
    assert all(renderers.index(r) < first_dots for r in lines)  # drawn under the dots


def rss_bytes(pid: int) -> int:
    with open(f"/proc/{pid}/status") as status:
        line = next(line for line in status if line.startswith("VmRSS:"))
    return int(line.split()[1]) * 1024


def page_loads(map_path, tmp_path, loads: int) -> tuple:
    """Load the explorer's page ``loads`` times (20 first, then the rest) against a server
    process, waiting after each part until every session's folder is collected; SIGHUP
    (the terminal closed) then stops it, like Ctrl-C. Returns the server's memory after
    the first 20 loads and after all, in bytes, once their sessions were collected."""
    import signal
    import subprocess
    import sys
    import urllib.request

    temp = tmp_path / "tmp"
    temp.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "taichi_gear_cli.main", "explore",
                             str(map_path), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**__import__("os").environ, "PYTHONUNBUFFERED": "1",
                                 "TMPDIR": str(temp)})

    def collected():
        end = time.monotonic() + 60
        while any(workspace.iterdir()) and time.monotonic() < end:
            time.sleep(0.5)
        assert not any(workspace.iterdir())
        time.sleep(1.0)

    try:
        url = re.search(r"at (http://\S+/)", proc.stdout.readline()).group(1)
        (workspace,) = temp.glob("taichi-gear-explore-*")
        seen = 0
        for _ in range(min(loads, 20)):
            urllib.request.urlopen(url).read()
            seen = max(seen, len(list(workspace.iterdir())))
        assert seen >= 5  # the sessions' folders were there
        collected()
        before = rss_bytes(proc.pid)
        for _ in range(loads - 20):
            urllib.request.urlopen(url).read()
        collected()
        after = rss_bytes(proc.pid)
        proc.send_signal(signal.SIGHUP)
        assert proc.wait(15) == 0, proc.stderr.read()
        assert not workspace.exists()
    finally:
        if proc.poll() is None:
            proc.kill()
    return before, after


def test_page_loads_leave_no_folder_behind_and_sighup_stops_the_server(small, tmp_path):
    """Each page load makes a session with its own folder of downloads; a session no tab
    uses is collected within seconds, and its folder with it; SIGHUP stops the server and
    its temporary folder goes. The memory over 300 loads: the slow test below."""
    page_loads(small / "map.h5", tmp_path, 10)


@pytest.mark.slow
def test_300_page_loads_leave_no_folder_behind_and_the_memory_returns(small, tmp_path):
    """After 300 loads (a load costs the server about 0.6 s of Bokeh models) no folder is
    left and the server's memory is within 20 MB of what it was after the first 20 (once
    those were collected)."""
    before, after = page_loads(small / "map.h5", tmp_path, 300)
    print(f"server memory after 20 loads {before / 2**20:.1f} MiB, after 300 "
          f"{after / 2**20:.1f} MiB")
    assert after - before < 20e6


def test_a_tampered_click_mode_is_refused_on_the_page_and_a_queued_request_says_so(small,
                                                                                  tmp_path):
    """A click mode the page never offers (only a tampered client sends one) gets a
    message, not a KeyError in the server log. A request behind another tab's computation
    says that it is queued, and says it computes once it runs."""
    import threading
    from types import SimpleNamespace

    from bokeh.document import Document

    from taichi_gear.explore.page import Page
    from taichi_gear.explore.server import ComputeThread

    executor = ComputeThread()
    page = Page(Document(), session.open_source(small / "map.h5"), tmp_path, executor)
    r = page.source.result
    click = SimpleNamespace(x=float(r.x.values[2]), y=float(r.y.values[1]))
    page.mode.active = 7
    page._on_map_tap(click)
    assert "unknown click mode 7" in page.status.text and not page.busy
    page.mode.active = 0
    release = threading.Event()
    executor.submit(release.wait)  # another tab's long computation
    time.sleep(0.1)
    assert executor.busy()
    page._inspect(click.x, click.y)
    assert "queued" in page.status.text and "behind another computation" in page.status.text
    release.set()
    end = time.monotonic() + 60
    while executor.busy() and time.monotonic() < end:
        time.sleep(0.05)
    assert not executor.busy()


def test_a_tab_whose_connection_went_is_closed(small, tmp_path):
    """page._watch_connection on a session context as Bokeh's server makes it (its
    private ``_session``, a ServerSession with ``connection_count``): not closed before a
    connection was seen, nor while one is there; closed once it went (the browser test
    times it: test_a_closed_tab_s_sweep_stops_at_once_and_the_next_tab_s_sweep_starts)."""
    import inspect
    import weakref
    from types import SimpleNamespace

    from bokeh.document import Document
    from bokeh.server.contexts import BokehSessionContext
    from bokeh.server.session import ServerSession

    from taichi_gear.explore.page import Page

    assert isinstance(inspect.getattr_static(ServerSession, "connection_count"), property)
    doc = Document()
    context = BokehSessionContext("id", None, doc)
    assert context._session is None  # the attribute the page reads, set by the server
    doc._session_context = weakref.ref(context)
    page = Page(doc, session.open_source(small / "map.h5"), tmp_path, executor=None)
    live = SimpleNamespace(connection_count=0)
    context._session = live
    page._watch_connection()
    assert not page.closed  # never connected yet (a page still loading)
    live.connection_count = 1
    page._watch_connection()
    assert not page.closed and page.connected
    live.connection_count = 0
    page._watch_connection()
    assert page.closed and not page.folder.exists()


def test_a_closed_tab_takes_its_results_and_folder_with_it(small, tmp_path):
    from bokeh.document import Document

    from taichi_gear.explore.page import PAGES, Page

    page = Page(Document(), session.open_source(small / "map.h5"), tmp_path, executor=None)
    (page.folder / "trajectory.h5").write_bytes(b"x")
    assert PAGES[page.token] is page
    page._closed(None)
    assert not page.folder.exists() and page.token not in PAGES and not page.computed


CTRL_C_DURING_WORK = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal gives it
from taichi_gear.explore import server

WORK = {
    "click": lambda: __import__("taichi_gear").trajectory(1.0, 0.13, 0.25, transient=20000,
                                                          record=64),
    "sweep": lambda: __import__("taichi_gear.jobs.sweep", fromlist=["sweep"]).sweep(
        __import__("taichi_gear.axes", fromlist=["Axis"]).Axis("omega", 0.5, 1.5, 200),
        fixed={"F": 0.1}, transient=2000, record=64),
}[sys.argv[2]]

class Busy(server.ComputeThread):  # the work on the compute thread from the start
    def __init__(self):
        super().__init__()
        self.submit(WORK)

server.ComputeThread = Busy
from taichi_gear_cli.main import main
sys.exit(main(["explore", sys.argv[1], "--no-browser"]))
"""
#: The console script's own start (taichi_gear_cli.run), for Ctrl-C while it loads.
CTRL_C_AT_START = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal gives it
from taichi_gear_cli import run
sys.argv = ["taichi-gear", "explore", sys.argv[1], "--no-browser"]
sys.exit(run())
"""


def ctrl_c_trials(path, tmp_path, trials: int) -> list:
    """Ctrl-C at random moments of ``trials`` runs, in turn while the server starts, while
    a trajectory (a first click: compilation, then a kernel) and while a sweep runs on the
    compute thread: each exits 0 within 2 s and removes its temporary folder. Returns
    (moment, delay, seconds to exit) of each."""
    import random
    import signal
    import subprocess
    import sys

    rng = random.Random(3)
    seen = []
    for attempt in range(trials):
        moment = ("start", "click", "sweep")[attempt % 3]
        temp = tmp_path / f"tmp{attempt}"
        temp.mkdir()
        script = CTRL_C_AT_START if moment == "start" else CTRL_C_DURING_WORK
        proc = subprocess.Popen([sys.executable, "-c", script, str(path), moment],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env={**__import__("os").environ, "PYTHONUNBUFFERED": "1",
                                     "TMPDIR": str(temp)})
        try:
            if moment == "start":  # anywhere from the imports to the server listening
                delay = rng.uniform(0.2, 4.0)
            else:
                assert "at http" in proc.stdout.readline()
                delay = rng.uniform(0.1, 1.5)
            time.sleep(delay)
            proc.send_signal(signal.SIGINT)
            sent = time.monotonic()
            code = proc.wait(15)
            took = time.monotonic() - sent
            assert code == 0 and took < 2.0, (moment, delay, code, proc.stderr.read())
            assert not list(temp.glob("taichi-gear-explore-*")), (moment, delay)
            seen.append((moment, delay, took))
        finally:
            if proc.poll() is None:
                proc.kill()
    return seen


def test_ctrl_c_while_a_kernel_runs_stops_the_server_cleanly(small, tmp_path):
    """Ctrl-C at 3 random moments (at the start, during a first click's trajectory and
    during a sweep): exit 0 within 2 s and the temporary folder removed, never the abort
    of Python's shutdown tearing down a kernel's objects under it (pybind11's dec_ref
    without the GIL). The 20 trials of the issue: test_ctrl_c_20_times (slow)."""
    ctrl_c_trials(small / "map.h5", tmp_path, 3)


@pytest.mark.slow
def test_ctrl_c_20_times(small, tmp_path):
    seen = ctrl_c_trials(small / "map.h5", tmp_path, 20)
    for moment, delay, took in seen:
        print(f"Ctrl-C {moment:5s} after {delay:.2f} s: exit 0 in {took:.2f} s")


def test_a_map_file_that_gains_tiles_is_read_again_into_the_same_maps(tmp_path):
    """An interrupted map (one tile of four) opens with its cells not computed; when the
    file changes (the map goes on), the page says so on its reload button, and reading it
    again puts the new cells in the same figures: the page's cells are then the finished
    file's."""
    from bokeh.document import Document

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.jobs.maps import behaviour_map

    path = tmp_path / "m.h5"
    axes = (Axis("omega", 0.5, 1.5, 6), Axis("F", 0.05, 0.2, 4))

    def stop(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        behaviour_map(*axes, out=path, tile_points=6, progress=stop, **SHORT)
    page = Page(Document(), session.open_source(path), tmp_path, executor=None)
    shown = np.asarray(page.map_view.cells.data["code"][0])
    assert (shown[0] >= 0).all() and (shown[1:] < 0).all()
    assert "incomplete: 1 of 4 tiles" in page.header.text
    page._look_at_file()
    assert page.reload.label == "reload the file"
    time.sleep(0.05)
    finished = behaviour_map(*axes, out=path, tile_points=6, resume=True, **SHORT)
    page._look_at_file()
    assert page.reload.label == "reload: the file changed"
    page._reloaded(session.open_source(path))
    np.testing.assert_array_equal(page.map_view.cells.data["code"][0], finished.code_index)
    assert "complete" in page.header.text and "incomplete" not in page.header.text
    assert "4 of 4 tiles" in page.status.text and page.reload.label == "reload the file"


def test_the_header_gives_the_context_and_a_point_gives_the_command_that_computes_it(
        small, tmp_path, capsys):
    """The page says, before any click, the parameter its axes leave fixed, the model, the
    numerics and whether the map is complete; an inspected point comes with the
    `taichi-gear trajectory` command of what the page computed, and that command gives the
    same trajectory, bit for bit."""
    import shlex

    import h5py
    from bokeh.document import Document

    from taichi_gear.explore.page import Page
    from taichi_gear_cli.main import main

    source = session.open_source(small / "map.h5")
    header = Page(Document(), source, tmp_path, executor=None).doc.get_model_by_name("header")
    for words in ("ε = 0.25", "five-state, piecewise", "200 + 64 mesh periods",
                  "exact integrator", "sections counting", "complete"):
        assert words in header.text, (words, header.text)
    r = source.result
    point = session.point_of(source, float(r.x.values[3]), float(r.y.values[2]))
    command = session.command_of(source, point)
    assert command.startswith("taichi-gear trajectory --omega ")
    assert "--transient 200 --record 64" in command and "--model" not in command
    ours = session.inspect(source, point)
    out = tmp_path / "t.h5"
    assert main(shlex.split(command)[1:] + ["--out", str(out)]) == 0
    capsys.readouterr()
    with h5py.File(out, "r") as f:
        np.testing.assert_array_equal(f["poincare/x"][()], ours.strobe[:, 0])
        assert f.attrs["code"] == ours.code


def test_the_maps_are_the_pngs_picture_on_a_scale_one_wild_value_cannot_blank(small, tmp_path):
    """The legend's colours and shares are those of the whole map (as in the PNG), not of
    the cells shown; the TLE has the PNG's continuous colours on a scale set by the 99%
    quantile of |TLE|, so one diverging cell does not wash the map out, with its TLE = 0
    line; the trajectory panels wait, saying so, until a point is inspected."""
    from bokeh.document import Document

    from taichi_gear.explore.page import TLE_PALETTE, Page
    from taichi_gear.plotting import map_categories

    source = big_source(small)
    r = source.result
    r.tle[0, 0] = 1e6  # one wild value
    page = Page(Document(), source, tmp_path, executor=None)
    _, colours, labels = map_categories(r.code_table, r.code_index)
    legend = page.doc.get_model_by_name("legend").text
    for colour, label in zip(colours, labels):
        assert colour in legend and label in legend
    mapper = page.doc.get_model_by_name("tle-map").renderers[0].glyph.color_mapper
    assert mapper.palette == TLE_PALETTE and len(mapper.palette) == 256
    shown = page.doc.get_model_by_name("code-map").renderers[0].data_source.data["tle"][0]
    assert shown[0, 0] == 1e6
    assert mapper.high == pytest.approx(np.quantile(np.abs(shown), 0.99))
    assert mapper.high < 3  # the normal TLEs' scale, not the wild value's
    assert page.doc.get_model_by_name("tle-zero") is not None
    assert "click a cell" in page.summary.text
    assert not page.doc.get_model_by_name("point-tabs").visible


def test_a_map_without_lyapunov_says_its_tle_was_not_computed(tmp_path):
    from bokeh.document import Document

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.jobs.maps import behaviour_map

    behaviour_map(Axis("omega", 0.5, 1.5, 3), Axis("F", 0.05, 0.2, 2), out=tmp_path / "m.h5",
                  lyapunov=False, **SHORT)
    page = Page(Document(), session.open_source(tmp_path / "m.h5"), tmp_path, executor=None)
    tle_map = page.doc.get_model_by_name("tle-map")
    assert "not computed" in tle_map.title.text and not tle_map.right


def test_the_sweep_diagrams_hover_reads_one_point_and_a_bifurcation_its_kind(tmp_path):
    """One hover target per sweep point (a column as wide as its share of the axis), not
    every strobe dot under the mouse; the bifurcation dots have their own readout."""
    from bokeh.document import Document
    from bokeh.models import HoverTool

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.jobs.sweep import sweep

    s = sweep(Axis("omega", 0.78, 0.808, 8), fixed={"F": 0.15, "eps": 0.25},
              out=tmp_path / "s.h5", **SHORT)
    assert s.bifurcations
    page = Page(Document(), session.open_source(tmp_path / "s.h5"), tmp_path, executor=None)
    diagram = page.doc.get_model_by_name("sweep-diagram")
    hovers = [t for t in diagram.tools if isinstance(t, HoverTool)]
    points, marks = (page.doc.get_model_by_name(n) for n in ("sweep-points", "bifurcations"))
    assert [h.renderers for h in hovers] == [[points], [marks]]
    data = points.data_source.data
    assert len(data["value"]) == 8 and list(data["code"]) == list(s.code[np.argsort(s.values)])
    widths = np.asarray(data["width"])
    np.testing.assert_allclose(widths.sum(), s.values.max() - s.values.min())
    assert "@kind" in str(hovers[1].tooltips) and "@line" in str(hovers[1].tooltips)


def test_a_map_with_several_initial_states_shows_its_attractor_count_as_the_png_does(tmp_path):
    from bokeh.document import Document
    from bokeh.models import ColorBar, HoverTool

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.jobs.maps import InitialConditions, behaviour_map

    m = behaviour_map(Axis("omega", 1.9, 2.1, 4), Axis("eps", 0.15, 0.25, 3), fixed={"F": 0.1},
                      ics=InitialConditions(4), out=tmp_path / "m.h5", **SHORT)
    page = Page(Document(), session.open_source(tmp_path / "m.h5"), tmp_path, executor=None)
    tabs = page.doc.get_model_by_name("map-tabs")
    assert [t.title for t in tabs.tabs] == ["code", "TLE", "attractors found"]
    point_tabs = page.doc.get_model_by_name("point-tabs")
    assert [t.title for t in point_tabs.tabs] == ["phase portrait", "x(t)", "F_m(t)",
                                                  "attractors", "basin", "sweep"]
    counts = page.doc.get_model_by_name("attractor-map").renderers[0].data_source.data[
        "attractors"][0]
    np.testing.assert_array_equal(counts, m.n_attractors)
    mapper = page.doc.get_model_by_name("attractor-map").renderers[0].glyph.color_mapper
    assert len(mapper.palette) == int(m.n_attractors.max()) and mapper.low == 0.5
    # its colour bar ticks the whole counts only (it showed 1.5, 2.5, ...)
    (bar,) = [b for b in page.doc.get_model_by_name("attractor-map").right
              if isinstance(b, ColorBar)]
    assert bar.ticker.interval == 1 and bar.formatter.format == "0"
    # the 0-1 test's K reads "not run (periodic)" where it is NaN, not "NaN"
    hover = next(t for t in page.doc.get_model_by_name("code-map").tools
                 if isinstance(t, HoverTool))
    assert ("0-1 test K", "@zero_one{custom}") in hover.tooltips
    assert "not run (periodic)" in hover.formatters["@zero_one"].code
    k = np.asarray(page.map_view.cells.data["zero_one"][0])
    assert np.isnan(m.zero_one).any()  # periodic cells: the test did not run
    np.testing.assert_array_equal(k, np.where(np.isfinite(m.zero_one), m.zero_one, -1.0))
    # the header says what "S auto" is, for a file run by RK4 with its steps by ω
    assert "exact integrator" in session.context(page.source)
    rk4 = dataclasses.replace(page.source.result, numerics=dataclasses.replace(
        m.numerics, integrator="rk4", steps_per_period=None))
    assert "RK4, S auto (the steps a period chosen from ω)" in session.context(
        dataclasses.replace(page.source, result=rk4))


def test_a_closed_tab_s_running_sweep_stops_within_a_second(small, tmp_path):
    """A sweep along a row stops at its next progress report once its tab closes: the
    points' passes report as they go, and so does every step of the continuation of its
    orbits that follows them (analysis.continuation's on_step). (Its kernels compiled
    first by a short sweep: a compilation is not interrupted.)"""
    from types import SimpleNamespace

    from bokeh.document import Document

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.explore.server import ComputeThread
    from taichi_gear.jobs.maps import behaviour_map

    # a row long enough that its sweep still runs 2.5 s in (the exact integrator is quick)
    behaviour_map(Axis("omega", 0.3, 2.0, 240), Axis("F", 0.05, 0.2, 2), out=tmp_path / "m.h5",
                  **SHORT)
    executor = ComputeThread()
    warm = Page(Document(), session.open_source(small / "map.h5"), tmp_path, executor)
    warm.mode.active = 1
    warm._on_map_tap(SimpleNamespace(x=1.0, y=0.1))
    while executor.busy():
        time.sleep(0.05)
    for close_after in (0.5, 2.5):  # in the points' passes, then in the continuation
        page = Page(Document(), session.open_source(tmp_path / "m.h5"), tmp_path, executor)
        page.mode.active = 1
        started = time.monotonic()
        page._on_map_tap(SimpleNamespace(x=1.0, y=0.1))
        time.sleep(close_after)
        assert executor.busy()
        page._closed(None)
        closed = time.monotonic()
        while executor.busy() and time.monotonic() - closed < 30:
            time.sleep(0.01)
        print(f"closed {closed - started:.1f} s in: stopped {time.monotonic() - closed:.2f} s "
              "later")
        assert time.monotonic() - closed < 1.0


def test_a_map_file_being_written_is_shown_and_its_new_tiles_appear_on_reading_it_again(
        tmp_path):
    """A map (or a batch's map job, or a resumed one) is written in place, a tile at a
    time (files.map_file.MapFile, the one writer): the explorer opens it with the finished
    tiles, and reading it again after the map wrote another shows that one too."""
    from bokeh.document import Document

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.files.map_file import MapFile
    from taichi_gear.jobs.batch import map_tile_task
    from taichi_gear.jobs.maps import InitialConditions, map_attributes, plan_map

    path = tmp_path / "working.h5"
    plan = plan_map(Axis("omega", 0.5, 1.5, 6), Axis("F", 0.05, 0.2, 4), tile_points=6,
                    **SHORT)
    file = MapFile.create(path, plan.x, plan.y, map_attributes(plan, InitialConditions()),
                          plan.states, plan.tiles)
    tiles = [map_tile_task(plan, t) for t in range(2)]
    file.write_tile(0, file.codes.encode(tiles[0][0]), tiles[0][1])
    page = Page(Document(), session.open_source(path), tmp_path, executor=None)
    shown = np.asarray(page.map_view.cells.data["code"][0])
    assert (shown[0] >= 0).all() and (shown[1:] < 0).all()
    time.sleep(0.05)
    file.write_tile(1, file.codes.encode(tiles[1][0]), tiles[1][1])
    page._look_at_file()
    assert page.reload.label == "reload: the file changed"
    page._reloaded(session.open_source(path))
    shown = np.asarray(page.map_view.cells.data["code"][0])
    assert (shown[:2] >= 0).all() and (shown[2:] < 0).all()
    codes = np.array(page.source.result.code_table)[shown[1]]
    assert list(codes) == list(tiles[1][0]["code_text"][0])  # what the batch computed
    assert "2 of 4 tiles" in page.status.text


def test_a_line_sweep_on_a_map_with_an_initial_state_axis_is_refused_and_the_page_stays_free(
        tmp_path):
    """On an ω × x0 map a row is a sweep in ω, but its points start from the row's x0, which
    a sweep (from the numerics' start) cannot follow: refused with a message, and the page
    is free for the next click (the page offers no sweep modes there: only a tampered
    client asks). Reset goes back to the whole map, also after a zoom. A trajectory's
    download is named by its start too, which tells the map's cells apart."""
    from types import SimpleNamespace

    from bokeh.document import Document

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.jobs.maps import behaviour_map

    behaviour_map(Axis("omega", 0.8, 1.2, 3), Axis("x0", -1.0, 1.0, 2), fixed={"F": 0.1},
                  out=tmp_path / "m.h5", **SHORT)
    source = session.open_source(tmp_path / "m.h5")
    with pytest.raises(session.RequestError, match="x0 axis is an initial state"):
        session.line_of(source, "row", 1.0, 1.0)
    page = Page(Document(), source, tmp_path, executor=None)
    assert page.mode.labels == ["inspect point"]
    page.mode.active = 1
    page._on_map_tap(SimpleNamespace(x=1.0, y=1.0))
    assert "initial state" in page.status.text and not page.busy
    page.point, page.point_source = session.point_of(source, 1.0, 1.0), source
    page.point_view.show(session.attractors_at(source, page.point), 1)
    page._choose(0)
    assert "trajectory_w1_F0.1_e0.25_x1_v0.h5" in page.point_view.links.text
    x_range = page.map_view.x_range
    x_range.update(start=0.9, end=1.0)
    assert (x_range.reset_start, x_range.reset_end) == pytest.approx((0.7, 1.3))


def test_the_wheel_zooms_every_panel_without_choosing_the_tool_first(small, tmp_path):
    """The wheel did nothing until the wheel-zoom tool was chosen, though the docs promise
    wheel zoom (third explorer review, item 11): it is each figure's active scroll tool."""
    from bokeh.document import Document
    from bokeh.models import Plot, WheelZoomTool

    from taichi_gear.explore.page import Page

    page = Page(Document(), session.open_source(small / "map.h5"), tmp_path, executor=None)
    plots = [m for m in page.doc.models if isinstance(m, Plot)]
    zoomable = [p for p in plots if any(isinstance(t, WheelZoomTool) for t in p.tools)]
    assert len(zoomable) >= 4  # the two maps, the phase portrait, the time panels
    for plot in zoomable:
        active = plot.toolbar.active_scroll
        assert isinstance(active, WheelZoomTool) and active in plot.tools, plot.name


def test_the_phase_portraits_line_names_are_drawn_over_the_orbit_on_white(small, tmp_path):
    """±Ds, ±Dd sat on the orbit, −Ds hidden under its dots (third explorer review,
    item 12)."""
    from bokeh.document import Document
    from bokeh.models import Label

    from taichi_gear.explore.page import Page

    page = Page(Document(), session.open_source(small / "map.h5"), tmp_path, executor=None)
    phase = page.doc.get_model_by_name("phase")
    labels = [m for m in phase.center if isinstance(m, Label)]
    assert len(labels) == 4
    for label in labels:
        assert label.level == "overlay" and label.background_fill_color == "white"


def test_an_address_that_shows_none_of_the_file_or_another_fixed_value_is_refused(
        small, tmp_path):
    """A zoom far beyond the map is cut to its range (and the page's 5% margin); one that
    shows none of it is refused, naming both ranges; on a sweep at F = 0.13, ``F=0.2`` is
    refused and ``F=0.13`` (the sweep's own, as the page writes it) is not."""
    from taichi_gear.axes import Axis
    from taichi_gear.explore.urls import view_of_url
    from taichi_gear.jobs.sweep import sweep

    source = session.open_source(small / "map.h5")

    def ask(source, **query):
        return view_of_url(source, {k: [v.encode()] for k, v in query.items()})

    # the map: omega 0.5–1.5 in 6 cells (edges 0.4–1.6), F 0.05–0.2 in 4 (0.025–0.225)
    zoom = ask(source, view="-100,100,-100,100").zoom
    np.testing.assert_allclose(zoom, [0.4 - 0.06, 1.6 + 0.06, 0.025 - 0.01, 0.225 + 0.01])
    assert ask(source, view="0.6,0.9,0.1,0.15").zoom == (0.6, 0.9, 0.1, 0.15)
    with pytest.raises(session.RequestError, match=r"view of omega \[5, 6\] shows none of "
                       r"the file's \[0.4, 1.6\]"):
        ask(source, view="5,6,0.1,0.15")
    path = tmp_path / "s.h5"
    sweep(Axis("omega", 1.8, 1.74, 4), fixed={"F": 0.13, "eps": 0.25}, out=path,
          transient=50, record=64)
    line = session.open_source(path)
    with pytest.raises(session.RequestError, match=r"gives F = 0.2, but this file holds "
                       r"F = 0.13 fixed"):
        ask(line, omega="1.76", F="0.2")
    assert ask(line, omega="1.76", F=repr(0.13), eps="0.25").point == (1.76, None)


def test_the_basin_of_a_point_reports_its_progress_as_it_goes(small):
    """"Basin of this point" showed no progress until 100% (one tile): it runs in
    BASIN_TILES tiles, each reported, and its cells are those of one tile."""
    from taichi_gear.axes import Axis
    from taichi_gear.jobs.maps import behaviour_map

    source = session.open_source(small / "map.h5")
    point = session.point_of(source, 1.0, 0.1)
    reports = []
    basin = session.basin_of(source, point, lambda done, total: reports.append((done, total)))
    cells = session.BASIN_CELLS ** 2
    assert len(reports) == session.BASIN_TILES and reports[-1] == (cells, cells)
    assert [d for d, _ in reports] == sorted(d for d, _ in reports) and reports[0][0] < cells
    box = source.result.ics.box
    whole = behaviour_map(Axis("x0", box[0], box[1], session.BASIN_CELLS),
                          Axis("v0", box[2], box[3], session.BASIN_CELLS),
                          fixed=dict(point.params), numerics=source.result.numerics,
                          tile_points=cells)
    np.testing.assert_array_equal(basin.codes(), whole.codes())


def test_states_that_did_not_settle_are_listed_apart_and_the_chosen_attractor_is_in_front(
        small):
    """On an --ics cell, "unresolved" was listed and drawn as an attractor over the others,
    and choosing one did not show which: the unsettled states are counted in the list,
    not drawn or offered; the chosen attractor is drawn last, the others faded; the key
    says the portrait's colours are the attractors'."""
    from taichi_gear.explore.point_view import PointView, faded

    source = session.open_source(small / "map.h5")
    runs = [session.inspect(source, session.point_of(source, w, 0.1)) for w in (0.7, 1.1)]
    attractors = [session.Attractor("a", (0.0, 0.0), 5, runs[0]),
                  session.Attractor("b", (0.1, 0.0), 3, runs[1]),
                  session.Attractor("unresolved", (0.2, 0.0), 1, runs[1], settled=False)]
    view = PointView(True, lambda i: None, lambda: None)
    view.show(attractors, 9)
    assert view.choice.labels == ["a", "b"] and [a.name for a in view.attractors] == ["a", "b"]
    assert "1 of 9 initial states did not settle" in view.attractor_list.text
    assert "one colour per attractor" in view.key.text
    drawn = len(view.orbits.data["x"])
    view.select(0, "here", "a", "taichi-gear trajectory")
    shade = np.asarray(view.orbits.data["shade"])
    palette = view.orbit_shades.palette
    colour = [palette[int(k) + 1] for k in shade]  # the mapper's low is -1.5
    assert len(shade) == drawn and view.owner[-1] == 0  # the chosen one drawn last
    a, b = palette[-4:-2]  # the two attractors' colours, then their faded ones
    assert list(palette[-2:]) == [faded(a), faded(b)]
    assert {colour[k] for k in np.nonzero(view.owner == 0)[0]} == {a}
    assert {colour[k] for k in np.nonzero(view.owner == 1)[0]} == {faded(b)}
    # FADED = 0.3: 255 · 0.7 = 178.5, rounded to even; white stays white
    assert faded("#000000") == "#b2b2b2" and faded("#ffffff") == "#ffffff"


def test_the_histories_draw_the_last_periods_as_lines_coloured_by_state_as_the_png(small):
    """x(t) and F_m(t) showed about 60 periods as thinned dots (F_m read as noise): the
    last periods the PNG draws (trajectory_plots.shown_periods) come as segments at the
    history's own resolution, coloured by the meshing state at their start, and the time
    axis shows them; the whole history stays behind them, as dots."""
    from taichi_gear.explore.point_view import PointView
    from taichi_gear.plotting import STATE_COLOURS
    from taichi_gear.trajectory_plots import shown_periods

    source = session.open_source(small / "map.h5")
    point = session.point_of(source, 1.1, 0.1)
    run = session.inspect(source, point)
    view = PointView(False, lambda i: None, lambda: None)
    view.show([session.Attractor(run.code, point.start, 1, run)], 1)
    view.select(0, "here", run.code, "taichi-gear trajectory")
    t = np.asarray(run.history["t"]) / run.params.period
    shown = shown_periods(run)
    segments = view.recent.data
    last = t >= t[-1] - shown
    assert len(segments["t0"]) == last.sum() - 1  # every step of the last periods
    np.testing.assert_array_equal(segments["x1"], np.asarray(run.history["x"])[last][1:])
    np.testing.assert_array_equal(segments["f0"], np.asarray(run.history["Fm"])[last][:-1])
    states = np.asarray(run.history["state"])[last][:-1]
    assert list(segments["colour"]) == [STATE_COLOURS[int(s)] for s in states]
    assert (view.history_range.start, view.history_range.end) == (t[last][0], t[-1])
    assert len(view.history.data["t"]) > len(segments["t0"])  # the rest, as dots
    assert f"over the last {shown} periods" in view.history_figures[1].title.text


def test_a_line_sweep_goes_up_down_or_both_and_both_are_drawn_and_offered(small, tmp_path,
                                                                         monkeypatch):
    """Sweeps only went upward, so hysteresis could not be seen on the page: a row's sweep
    goes up, down (from the high end, following downwards) or both (up, then back down);
    both are drawn on the diagram, the way back in orange, the axis saying which is which,
    and both files are offered, named by their direction."""
    from bokeh.document import Document

    from taichi_gear.explore.page import Page

    source = session.open_source(small / "map.h5")
    x, y = source.result.x.values, source.result.y.values
    up, down, both = (session.line_of(source, "row", x[2], y[1], d) for d in
                      ("up", "down", "both"))
    assert (up.axis.start, up.axis.stop) == (x.min(), x.max())
    assert (down.axis.start, down.axis.stop) == (x.max(), x.min())
    assert [(a.start, a.stop) for a in both.axes()] == [(x.min(), x.max()),
                                                       (x.max(), x.min())]
    assert "and back" in both.describe()
    with pytest.raises(session.RequestError, match="up, down or both"):
        session.line_of(source, "row", x[2], y[1], "sideways")
    from taichi_gear.jobs.sweep import sweep

    # the sweeps line_sweep runs, without locating their bifurcations (quicker)
    results = [sweep(a, fixed=both.fixed, numerics=source.result.numerics,
                     bifurcations=False) for a in both.axes()]
    assert [r.direction for r in results] == ["up", "down"]
    np.testing.assert_allclose(results[1].values, results[0].values[::-1], rtol=0, atol=1e-15)
    page = Page(Document(), source, tmp_path, executor=None)
    assert page.direction.labels == ["up", "down", "both"] and page.direction.visible
    page._show_sweep(both, time.monotonic(), results)
    assert page.diagram.other is results[1]
    assert "← downwards: orange" in page.diagram.panels[3].xaxis[0].axis_label
    links = page.sweep_links.text
    assert "sweep_back.h5" in links and "_up.h5" in links and "_down.h5" in links
    assert page.sweep_source.result is results[0]
    # both ways: the way back starts where the way up ended, at the top (line_sweeps)
    calls = []

    def recorded(source, line, progress, stages, axis, start):
        calls.append((axis.start, axis.stop, start))
        return results[len(calls) - 1]

    monkeypatch.setattr(session, "line_sweep", recorded)
    assert session.line_sweeps(source, both) == results
    top = results[0].final_state[int(np.argmax(results[0].values))]
    assert calls == [(x.min(), x.max(), None), (x.max(), x.min(), tuple(top))]
    # a sweep one way after it: named by its way, the earlier way back no longer offered
    page._show_sweep(down, time.monotonic(), results[1:])
    assert "_down.h5" in page.sweep_links.text and "sweep_back" not in page.computed


def test_the_sweep_view_follows_the_pngs_conventions(tmp_path):
    """The sweep view read much worse than the PNG (third explorer review, item 3): big red
    dots hid the branches, the Σ keys sat on the data, no window labels, no direction, an
    overflowing toolbar. Now: small black dots ringed in white; the keys in a line under
    the panels; each window labelled where it fits (no two closer than WINDOW_LABEL_PX);
    the direction on the axis; the toolbar above panel (a), in a row."""
    from bokeh.document import Document
    from bokeh.models import Label

    from taichi_gear.axes import Axis
    from taichi_gear.explore.diagram import WINDOW_LABEL_PX
    from taichi_gear.explore.page import Page
    from taichi_gear.jobs.sweep import sweep

    s = sweep(Axis("omega", 1.8, 1.6, 24), fixed={"F": 0.13, "eps": 0.25},
              out=tmp_path / "s.h5", **SHORT)
    page = Page(Document(), session.open_source(tmp_path / "s.h5"), tmp_path, executor=None)
    diagram = page.diagram
    dots = page.doc.get_model_by_name("bifurcations")
    assert dots.glyph.size == 6 and dots.glyph.fill_color == "#000000"
    assert dots.glyph.line_color == "#ffffff"
    key = page.doc.get_model_by_name("sweep-key").text
    assert "Σp: x = +Ds" in key and "Σs: x = −Dd" in key
    for panel in diagram.panels[1:3]:  # no key over the data
        assert not [a for a in panel.center if isinstance(a, Label) and "Σ" in a.text]
    labels = [a for a in diagram.panels[0].center if isinstance(a, Label)
              and a.name == "window-label"]
    assert labels and {a.text for a in labels} <= set(s.code)
    room = WINDOW_LABEL_PX / diagram.width * float(np.ptp(s.values))
    at = sorted(a.x for a in labels)
    assert all(b - a >= room * (1 - 1e-9) for a, b in itertools.pairwise(at))
    assert "← swept downwards" in diagram.panels[3].xaxis[0].axis_label
    assert diagram.panels[0].toolbar_location == "above"


def test_short_jobs_go_before_long_ones_and_inside_a_running_one_at_its_next_step():
    """The compute thread (explore.server.ComputeThread): a short job waits neither for
    the long jobs queued nor for a long one running past its next yield_to_short; a long
    job that never yields makes it wait; outside the thread, yield_to_short does nothing."""
    import threading

    from taichi_gear.explore.server import ComputeThread

    executor = ComputeThread()
    order, stop = [], threading.Event()

    def long_job(name, yields=True):
        def run():
            order.append(f"{name} starts")
            while not stop.wait(0.02):
                if yields:
                    executor.yield_to_short()
            order.append(f"{name} ends")
            return name
        return run

    first = executor.submit(long_job("sweep"))
    time.sleep(0.1)
    queued = executor.submit(long_job("basin"))
    short = executor.submit(lambda: order.append("click") or "click", short=True)
    assert short.result(timeout=5) == "click" and not first.done()
    assert order == ["sweep starts", "click"] and executor.busy()
    stop.set()
    assert (first.result(5), queued.result(5)) == ("sweep", "basin")
    stop.clear()
    blocking = executor.submit(long_job("no yields", yields=False))
    time.sleep(0.1)
    waiting = executor.submit(lambda: "click", short=True)
    time.sleep(0.2)
    executor.yield_to_short()  # not on the compute thread: it runs nothing
    assert not waiting.done()  # it waits for a job that does not yield
    stop.set()
    assert (blocking.result(5), waiting.result(5)) == ("no yields", "click")


@pytest.mark.slow
def test_a_click_in_another_tab_runs_at_the_next_step_of_a_running_sweep(small, tmp_path):
    """One compute thread ran everything in order: a 0.02 s trajectory waited 16.5 s
    behind another tab's row sweep. A point's inspection is a short job: it runs before
    the long ones waiting, and inside a running sweep at the sweep's next step (its
    progress report), so it is answered while the sweep still runs; the sweep then goes
    on to the same result."""
    from types import SimpleNamespace

    from bokeh.document import Document

    from taichi_gear.axes import Axis
    from taichi_gear.explore.page import Page
    from taichi_gear.explore.server import ComputeThread
    from taichi_gear.jobs.maps import behaviour_map

    behaviour_map(Axis("omega", 0.3, 2.0, 100), Axis("F", 0.05, 0.2, 2), out=tmp_path / "m.h5",
                  **SHORT)
    executor = ComputeThread()
    warm = Page(Document(), session.open_source(small / "map.h5"), tmp_path, executor)
    warm.mode.active = 1
    warm._on_map_tap(SimpleNamespace(x=1.0, y=0.1))  # the kernels compiled first
    while executor.busy():
        time.sleep(0.05)
    warm.mode.active = 0
    warm._inspect(1.0, 0.1)
    while executor.busy():
        time.sleep(0.05)
    sweeping = Page(Document(), session.open_source(tmp_path / "m.h5"), tmp_path, executor)
    sweeping.mode.active = 1
    started = time.monotonic()
    sweeping._on_map_tap(SimpleNamespace(x=1.0, y=0.1))
    (sweep,) = sweeping.pending  # the jobs' futures (a page learns of them on its thread)
    time.sleep(0.5)
    clicking = Page(Document(), session.open_source(small / "map.h5"), tmp_path, executor)
    asked = time.monotonic()
    clicking._inspect(1.1, 0.15)
    assert "queued" in clicking.status.text and "at its next step" in clicking.status.text
    (click,) = clicking.pending
    (attractor,) = click.result(timeout=60)
    answered = time.monotonic()
    assert not sweep.done()  # answered while the sweep runs
    results = sweep.result(timeout=120)
    print(f"the click answered {answered - asked:.2f} s after it was made, the sweep done "
          f"{time.monotonic() - started:.1f} s after it started")
    point = session.point_of(clicking.source, 1.1, 0.15)
    assert attractor.trajectory.code == session.inspect(clicking.source, point).code
    line = session.line_of(sweeping.source, "row", 1.0, 0.1)
    alone = session.line_sweep(sweeping.source, line)
    np.testing.assert_array_equal(results[0].code, alone.code)  # the same sweep
    np.testing.assert_array_equal(results[0].tle, alone.tle)
