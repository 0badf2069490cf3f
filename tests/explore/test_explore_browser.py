"""The explorer in a real browser (headless Chromium): hover readout, a click that
inspects a cell, a sweep along a row, a sweep file's point, and a refused request.

The expected codes come from the files themselves (read with h5py), not from the page's
code: a point inspected on the page runs alone with the file's model and numerics, and a
point gives the same result alone or in any batch (docs/NUMERICS.md)."""

import contextlib
import time

import h5py
import numpy as np
import pytest
from browser import (
    Explorer,
    deep_rects,
    deep_text,
    figure_point,
    model_text,
    need_browser,
    open_page,
    point_to,
    screenshot,
    start_browser,
    wait_for,
)

SHORT = ["--transient", "200", "--record", "64"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from taichi_gear_cli.main import main

    folder = tmp_path_factory.mktemp("explore")
    assert main(["map", "--x", "omega:0.2:2.0:24", "--y", "F:0.02:0.2:18", *SHORT,
                 "--out", str(folder / "map.h5")]) == 0
    assert main(["sweep", "--param", "omega", "--start", "0.5", "--stop", "1.2", "--num", "21",
                 *SHORT, "--out", str(folder / "sweep.h5")]) == 0
    assert main(["map", "--x", "omega:1.8:2.2:6", "--y", "F:0.05:0.15:4", "--ics", "9",
                 *SHORT, "--out", str(folder / "ics.h5")]) == 0
    return folder


@pytest.fixture(scope="module")
def browser():
    need_browser()
    driver = start_browser()
    yield driver
    driver.quit()


@contextlib.contextmanager
def explorer_page(path, browser, tmp_path):
    """The explorer of ``path`` served and open in ``browser``; stopped afterwards."""
    server = Explorer(path, tmp_path / "server.log")
    try:
        open_page(browser, server.url)
        yield server
    finally:
        server.stop()


def map_geometry(path):
    """The map file's axes, its codes and TLE by cell, and its cells' outer edges (the
    page's own positions come from its figures: figure_point)."""
    from taichi_gear.plotting import cell_edges

    with h5py.File(path, "r") as f:
        x, y = f["omega"][()], f["F"][()]
        codes = [c.decode() for c in f["code_table"][()]]
        table = np.array(codes + [""], dtype=object)[f["code"][()]]
        tle = f["tle"][()]
    return x, y, table, tle, cell_edges(x), cell_edges(y)


def test_hover_shows_the_cell_readout_and_a_click_shows_its_trajectory(files, browser, tmp_path):
    import urllib.request

    with explorer_page(files / "map.h5", browser, tmp_path) as server:
        x, y, codes, tle, _ex, _ey = map_geometry(files / "map.h5")
        row, col = 10, 6
        px, py = figure_point(browser, "code-map", x[col], y[row])
        point_to(browser, px, py)
        tip = wait_for(lambda: [t for t in deep_text(browser, ".bk-Tooltip") if "code" in t],
                       10, what="the hover readout")[0]
        assert codes[row, col] in tip and f"{x[col]:.6f}" in tip and f"{y[row]:.6f}" in tip
        assert f"{tle[row, col]:+.6f}" in tip
        screenshot(browser, "explorer_map.png", tmp_path)
        # the engineering values as the file has them; where it has NaN (no back-side
        # impact) the hover says why: it read "NaN"
        with h5py.File(files / "map.h5", "r") as f:
            speed, rms = f["impact_speed"][()], f["dte_rms"][()]
        for r, c in (np.argwhere(np.isnan(speed))[0], np.argwhere(np.isfinite(speed))[0]):
            point_to(browser, *figure_point(browser, "code-map", x[c], y[r]))
            tip = wait_for(lambda: [t for t in deep_text(browser, ".bk-Tooltip")
                                    if f"{x[c]:.6f}" in t], 10, what="the hover there")[0]  # noqa: B023
            impact = "no impact" if np.isnan(speed[r, c]) else f"{speed[r, c]:.4f}"
            assert f"back-side impact |v|: {impact}" in tip, tip
            assert f"DTE RMS: {rms[r, c]:.4f}" in tip and "NaN" not in tip, tip
        started = time.monotonic()
        point_to(browser, px, py, click=True)
        wait_for(lambda: "computing" in model_text(browser, "status") or
                 "inspected" in model_text(browser, "status"), 10, what="the computing notice")
        summary = wait_for(lambda: "code" in model_text(browser, "point-summary")
                           and model_text(browser, "point-summary"), 120, what="the trajectory")
        first = time.monotonic() - started
        assert f'<b class="code">{codes[row, col]}</b>' in summary
        assert f"{x[col]:.6g}" in summary
        # the panel shows it: the summary's visible text and the phase portrait's points
        assert any(codes[row, col] in t for t in deep_text(browser, ".bk-Div"))
        # the links come with the result, named by the point; the files are written when
        # asked for, so the page is free at once: a click 0.2 s after the result is answered
        links = model_text(browser, "point-downloads")
        name = f"trajectory_w{x[col]:.6g}_F{y[row]:.6g}_e0.25"
        assert f'download="{name}.h5"' in links and f'download="{name}.png"' in links
        time.sleep(0.2)
        started = time.monotonic()
        px2, py2 = figure_point(browser, "code-map", x[15], y[4])
        point_to(browser, px2, py2, click=True)
        wait_for(lambda: f'<b class="code">{codes[4, 15]}</b>' in model_text(browser, "point-summary"),
                 60, what="the second trajectory")
        warm = time.monotonic() - started
        assert "busy" not in model_text(browser, "status")
        # a download gives the latest result's file, under the point's name
        links = model_text(browser, "point-downloads")
        href = links.split('href="')[1].split('"')[0]
        reply = urllib.request.urlopen(server.url.rstrip("/") + href)
        assert f'filename="trajectory_w{x[15]:.6g}_F{y[4]:.6g}_e0.25.h5"' in reply.headers[
            "Content-Disposition"]
        target = tmp_path / "t.h5"
        target.write_bytes(reply.read())
        with h5py.File(target, "r") as f:
            assert f.attrs["code"] == codes[4, 15]
        screenshot(browser, "explorer_point.png", tmp_path)
        print(f"first click {first:.2f} s, warm click {warm:.2f} s")
        assert warm < 10  # about a second here; generous for a loaded CI machine


def test_a_sweep_along_a_row_is_a_linked_diagram_beside_the_map(files, browser, tmp_path):
    """The row's sweep runs with its progress in the status area, then shows its four
    panels beside the map; hovering a sweep point frames its cell on the map, and a click
    inspects that point from the sweep's end state there. The downloaded file is the
    sweep of that row."""
    import urllib.request

    with explorer_page(files / "map.h5", browser, tmp_path) as server:
        x, y, _codes, _tle, ex, ey = map_geometry(files / "map.h5")
        buttons = deep_rects(browser, ".bk-btn")
        labels = deep_text(browser, ".bk-btn")
        row_button = buttons[labels.index("sweep along row")]
        point_to(browser, row_button[0] + row_button[2] / 2, row_button[1] + row_button[3] / 2,
                 click=True)
        wait_for(lambda: browser.execute_script(
            "return Bokeh.documents[0].get_model_by_name('mode').active") == 1, 10,
            what="the mode switch")
        point_to(browser, *figure_point(browser, "code-map", x[10], y[3]), click=True)
        wait_for(lambda: "points (" in model_text(browser, "sweep-status")
                 or "done" in model_text(browser, "sweep-status"), 60, what="the progress")
        done = wait_for(lambda: "done" in model_text(browser, "sweep-status")
                        and model_text(browser, "sweep-status"), 240, what="the sweep")
        assert "omega sweep of 24 points" in done
        wait_for(lambda: [r for r in deep_rects(browser, ".sweep-diagram") if r[2] > 100], 30,
                 what="the diagram")
        time.sleep(0.5)
        inner = browser.execute_script("return [window.innerWidth, window.innerHeight]")
        for selector in (".code-map", ".sweep-diagram", ".sweep-tle", ".status"):
            left, top, w, h = deep_rects(browser, selector)[0]  # all beside each other
            assert left >= 0 and top >= 0 and left + w <= inner[0] and top + h <= inner[1]
        links = model_text(browser, "sweep-downloads")
        href = links.split('href="')[1].split('"')[0]
        target = tmp_path / "sweep.h5"
        target.write_bytes(urllib.request.urlopen(server.url.rstrip("/") + href).read())
        with h5py.File(target, "r") as f:
            assert f.attrs["kind"] == "sweep" and f["omega"].shape == (24,)
            np.testing.assert_allclose(f["omega"][()], x)
            assert f.attrs["F"] == pytest.approx(y[3])
            codes = [c.decode() for c in f["code"][()]]
        j = 15
        point_to(browser, *figure_point(browser, "sweep-diagram", x[j]))
        framed = wait_for(lambda: browser.execute_script(
            "const d = Bokeh.documents[0].get_model_by_name('sweep-highlight').data;"
            "return d.x.length ? [d.x[0], d.y[0], d.w[0], d.h[0]] : null"), 10,
            what="the cell's frame")
        np.testing.assert_allclose(framed, [x[j], y[3], (ex[1] - ex[0]) / x.size,
                                            (ey[1] - ey[0]) / y.size])
        screenshot(browser, "explorer_sweep.png", tmp_path)
        point_to(browser, *figure_point(browser, "sweep-diagram", x[j]), click=True)
        summary = wait_for(lambda: f"ω = {x[j]:.6g}" in model_text(browser, "point-summary")
                           and model_text(browser, "point-summary"), 60, what="the point")
        assert f'<b class="code">{codes[j]}</b>' in summary  # from the sweep's end state
        assert "--x0" in summary and "the start state differs" not in summary


def test_a_sweep_file_is_shown_and_a_click_inspects_its_point(files, browser, tmp_path):
    with explorer_page(files / "sweep.h5", browser, tmp_path):
        with h5py.File(files / "sweep.h5", "r") as f:
            values = f["omega"][()]
            codes = [c.decode() for c in f["code"][()]]
        i = int(np.nonzero([c[0].isdigit() for c in codes])[0][0])  # a periodic point
        px, py = figure_point(browser, "sweep-diagram", values[i])
        point_to(browser, px, py)  # the hover reads that one point, not a stack of dots
        tips = wait_for(lambda: [t for t in deep_text(browser, ".bk-Tooltip") if "code" in t],
                        10, what="the hover readout")
        assert sum(t.count("code:") for t in tips) == 1 and codes[i] in tips[0], tips
        point_to(browser, px, py, click=True)
        summary = wait_for(lambda: "code" in model_text(browser, "point-summary")
                           and model_text(browser, "point-summary"), 120, what="the trajectory")
        assert f'<b class="code">{codes[i]}</b>' in summary
        time.sleep(0.5)
        screenshot(browser, "explorer_sweep_file.png", tmp_path)


def test_a_refused_request_gets_a_message_and_the_server_goes_on(files, browser, tmp_path):
    """A click outside the map gets an error line and the next click is answered; once the
    server stops, the status line says that the connection is lost (it kept saying what
    it had been computing, and clicks did nothing)."""
    with explorer_page(files / "map.h5", browser, tmp_path) as server:
        x, y, codes, _tle, ex, _ey = map_geometry(files / "map.h5")
        # pan the view so that the left of the frame lies outside the map, then click there
        browser.execute_script(
            "const f = Bokeh.documents[0].get_model_by_name('code-map');"
            "f.x_range.start = arguments[0]; f.x_range.end = arguments[1];",
            ex[0] - (ex[1] - ex[0]), ex[1])
        time.sleep(0.5)
        outside = ex[0] - 0.5 * (ex[1] - ex[0])
        point_to(browser, *figure_point(browser, "code-map", outside, y[3]), click=True)
        message = wait_for(lambda: "error" in model_text(browser, "status")
                           and model_text(browser, "status"), 30, what="the error")
        assert "is outside the file" in message and "range" in message
        point_to(browser, *figure_point(browser, "code-map", x[4], y[3]), click=True)
        wait_for(lambda: f'<b class="code">{codes[3, 4]}</b>' in model_text(browser, "point-summary"),
                 120, what="the next request")
        server.stop()
        wait_for(lambda: "connection to the server is lost" in model_text(browser, "status"),
                 30, what="the lost connection")


def test_a_closed_tab_s_sweep_stops_at_once_and_the_next_tab_s_sweep_starts(
        files, browser, tmp_path):
    """A closed tab's running sweep went on until Bokeh discarded its session, 3 to 5 s
    after the close (SESSION_UNUSED_MS and its check), and a sweep asked in another tab
    waited that long. The page now sees its connection go (page._watch_connection): the
    other tab's sweep starts within 2.5 s of the close (the time is printed)."""
    def start_row_sweep(row):
        browser.execute_script("Bokeh.documents[0].get_model_by_name('mode').active = 1")
        time.sleep(0.3)
        point_to(browser, *figure_point(browser, "code-map", x[10], y[row]), click=True)

    def running():  # the sweep's progress, past its "starting" (set when it is asked)
        return any(w in model_text(browser, "sweep-status")
                   for w in ("points (", "continuing", "done"))

    with explorer_page(files / "map.h5", browser, tmp_path) as server:
        x, y, _codes, _tle, _ex, _ey = map_geometry(files / "map.h5")
        first = browser.current_window_handle
        browser.switch_to.new_window("tab")
        open_page(browser, server.url)
        start_row_sweep(5)
        wait_for(running, 60, what="the sweep in the second tab")
        assert "done" not in model_text(browser, "sweep-status")
        browser.close()
        closed = time.monotonic()
        browser.switch_to.window(first)
        start_row_sweep(7)
        wait_for(running, 60, what="the first tab's sweep")
        waited = time.monotonic() - closed
        print(f"the first tab's sweep started {waited:.2f} s after the second tab closed")
        assert waited < 2.5


def boxes_outside(browser, selectors) -> list:
    """The selectors' boxes that reach beyond the window (an empty list: all in view)."""
    inner = browser.execute_script("return [window.innerWidth, window.innerHeight]")
    out = []
    for selector in selectors:
        boxes = deep_rects(browser, selector)
        assert boxes, selector
        left, top, w, h = boxes[0]
        if left < 0 or top < 0 or left + w > inner[0] + 0.5 or top + h > inner[1] + 0.5:
            out.append((selector, [round(v) for v in boxes[0]], inner))
    return out


def map_frame(browser) -> tuple:
    return tuple(browser.execute_script(
        "const v = Bokeh.index.find_one(Bokeh.documents[0].get_model_by_name('code-map'));"
        "return [v.frame.bbox.width, v.frame.bbox.height]"))


WINDOWS = [(1024, 700), (1280, 800), (1600, 1000), (1920, 1080)]
#: The boxes that must lie in the window at every step: the map, the status line, the
#: point panel's tabs; once a point is shown, its summary, downloads and figures.
SHOWN = (".code-map", ".status", ".bk-Tabs")
POINT = (*SHOWN, ".point-summary", ".point-downloads")


def all_in_window(browser, selectors, step, tmp_path=None) -> None:
    """Every box of ``selectors`` lies in the window after ``step`` (let it settle); if
    not, the page's screenshot is kept (in ``tmp_path``, or where screenshots go)."""
    time.sleep(0.5)
    outside = boxes_outside(browser, selectors)
    if outside and tmp_path is not None:
        screenshot(browser, f"outside_{step.replace(' ', '_')}.png", tmp_path)
    assert not outside, (step, outside)


def show_tab(browser, title: str) -> None:
    browser.execute_script(
        "const t = Bokeh.documents[0].get_model_by_name('point-tabs');"
        "t.active = t.tabs.findIndex(p => p.title === arguments[0]);", title)


def resize(browser, width, height) -> None:
    """A new window size, and the page fitted to it (its map frame as fitted_sizes says)."""
    from taichi_gear.explore.page import fitted_sizes

    browser.set_window_size(width, height)
    inner = browser.execute_script("return [window.innerWidth, window.innerHeight]")
    wait_for(lambda: map_frame(browser) == fitted_sizes(*inner)[:2], 20,
             what=f"the page fitted to {width} × {height}")


@pytest.mark.parametrize("width, height", WINDOWS)
def test_the_page_fills_the_window_and_every_box_stays_in_it_after_each_step(
        files, browser, tmp_path, width, height):
    """The map was 420 × 320 px at any window size (half of a 1600 × 1000 screen empty,
    the point panel cut off at 1024 × 700). The maps now take what the window leaves them
    (page.fitted_sizes), and the code map, the point panel with its downloads and the
    status line lie inside the window on load, after a click, on each of the point's tabs,
    after a row sweep (at 1024 × 700) and after the window grows with the sweep shown:
    nothing needs scrolling. The map's area at each size is printed."""
    from taichi_gear.explore.page import fitted_sizes

    browser.set_window_size(width, height)
    try:
        with explorer_page(files / "map.h5", browser, tmp_path):
            x, y, codes, _tle, _ex, _ey = map_geometry(files / "map.h5")
            inner = browser.execute_script("return [window.innerWidth, window.innerHeight]")
            expected = fitted_sizes(*inner)[:2]
            frame = wait_for(lambda: (f := map_frame(browser)) == expected and f, 20,
                             what="the map fitted to the window")
            print(f"window {width} × {height} (inner {inner[0]} × {inner[1]}): map frame "
                  f"{frame[0]:.0f} × {frame[1]:.0f} px = {frame[0] * frame[1] / 1e3:.0f} "
                  "thousand px²")
            all_in_window(browser, SHOWN, "load")
            point_to(browser, *figure_point(browser, "code-map", x[6], y[10]), click=True)
            wait_for(lambda: f'<b class="code">{codes[10, 6]}</b>' in model_text(
                browser, "point-summary"), 120, what="the trajectory")
            all_in_window(browser, (*POINT, ".phase"), "a click")
            screenshot(browser, f"explorer_{width}x{height}.png", tmp_path)  # docs/EXPLORE.md
            for tab in ("x(t)", "F_m(t)", "basin", "phase portrait"):
                show_tab(browser, tab)
                all_in_window(browser, POINT, f"the {tab} tab")
            if (width, height) == (1024, 700):  # a sweep too, at the smallest size
                browser.execute_script(
                    "Bokeh.documents[0].get_model_by_name('mode').active = 1")
                time.sleep(0.3)
                point_to(browser, *figure_point(browser, "code-map", x[10], y[3]),
                         click=True)
                wait_for(lambda: "done" in model_text(browser, "sweep-status"), 240,
                         what="the sweep")
                swept = (*SHOWN, ".sweep-diagram", ".sweep-tle", ".sweep-key")
                all_in_window(browser, swept, "a row sweep")
                low = deep_rects(browser, ".sweep-diagram")[0][3]
                resize(browser, 1600, 1000)  # the sweep's panels follow the window
                wait_for(lambda: deep_rects(browser, ".sweep-diagram")[0][3] > low, 20,
                         what="the sweep's panels fitted")
                all_in_window(browser, swept, "the window grown, the sweep shown")
                screenshot(browser, "explorer_sweep_resized.png", tmp_path)
    finally:
        browser.set_window_size(1500, 1500)


@pytest.mark.parametrize("width, height", WINDOWS)
def test_a_sweep_file_s_panels_fill_the_window_and_stay_in_it(files, browser, tmp_path,
                                                              width, height):
    """A sweep file's four panels and keys were 420 px wide and 540 px of frames high at
    any size (the TLE panel below the fold at 1280 × 800): they now take the map's share
    of the window, on load and after a click on a point."""
    from taichi_gear.explore.page import fitted_sizes

    browser.set_window_size(width, height)
    try:
        with explorer_page(files / "sweep.h5", browser, tmp_path):
            inner = browser.execute_script("return [window.innerWidth, window.innerHeight]")
            want = fitted_sizes(*inner)[0]
            wait_for(lambda: browser.execute_script(
                "const v = Bokeh.index.find_one(Bokeh.documents[0]"
                ".get_model_by_name('sweep-tle')); return v.frame.bbox.width") == want, 20,
                what="the panels fitted to the window")
            panels = (".sweep-diagram", ".sweep-sections-Ds", ".sweep-sections-Dd",
                      ".sweep-tle", ".sweep-key", ".status")
            all_in_window(browser, panels, "load")
            with h5py.File(files / "sweep.h5", "r") as f:
                values = f["omega"][()]
            point_to(browser, *figure_point(browser, "sweep-diagram", values[5]), click=True)
            wait_for(lambda: "code" in model_text(browser, "point-summary"), 120,
                     what="the trajectory")
            all_in_window(browser, (*panels, ".point-summary", ".point-downloads", ".phase"),
                          "a click")
            screenshot(browser, f"explorer_sweep_file_{width}x{height}.png", tmp_path)
    finally:
        browser.set_window_size(1500, 1500)


@pytest.mark.slow
@pytest.mark.parametrize("width, height", WINDOWS)
def test_every_box_stays_in_the_window_after_every_interaction_at_every_size(
        files, browser, tmp_path, width, height):
    """At each size, on the --ics map: a click, the attractors tab, another attractor,
    the basin of the point, a sweep both ways along a row, and the window changed to the
    next size with all of it shown: after each, every box lies in the window."""
    path = files / "ics.h5"
    with h5py.File(path, "r") as f:
        x, y = f["omega"][()], f["F"][()]
        counts = f["n_attractors"][()]
    row, col = np.argwhere(counts >= 2)[0]
    browser.set_window_size(width, height)
    try:
        with explorer_page(path, browser, tmp_path):
            resize(browser, width, height)
            all_in_window(browser, SHOWN, "load")
            point_to(browser, *figure_point(browser, "code-map", x[col], y[row]), click=True)
            wait_for(lambda: "attractors reached" in model_text(browser, "attractor-list"),
                     120, what="the attractors")
            all_in_window(browser, (*POINT, ".phase"), "a click")
            show_tab(browser, "attractors")
            all_in_window(browser, (*POINT, ".attractor-list"), "the attractors tab")
            names = browser.execute_script(
                "return Bokeh.documents[0].get_model_by_name('attractor-choice').labels")
            click_button(browser, names[1])
            wait_for(lambda: f'<b class="code">{names[1]}</b>' in model_text(
                browser, "point-summary"), 20, what="the second attractor")
            all_in_window(browser, POINT, "another attractor")
            click_button(browser, "basin of this point")
            wait_for(lambda: "initial states;" in model_text(browser, "basin-text"), 240,
                     what="the basin")
            all_in_window(browser, (*POINT, ".basin-map", ".basin-text"), "the basin")
            browser.execute_script(
                "const d = Bokeh.documents[0];"
                "d.get_model_by_name('mode').active = 1;"
                "d.get_model_by_name('sweep-direction').active = 2;")  # both ways
            time.sleep(0.3)
            point_to(browser, *figure_point(browser, "code-map", x[1], y[row]), click=True)
            wait_for(lambda: "done" in model_text(browser, "sweep-status"), 300,
                     what="the sweep both ways")
            swept = (*SHOWN, ".sweep-diagram", ".sweep-tle", ".sweep-key")
            all_in_window(browser, swept, "a sweep both ways")
            following = WINDOWS[(WINDOWS.index((width, height)) + 1) % len(WINDOWS)]
            resize(browser, *following)
            all_in_window(browser, swept, f"the window changed to {following}")
            show_tab(browser, "basin")
            all_in_window(browser, (*POINT, ".basin-map"), "the basin tab after the change",
                          tmp_path)
    finally:
        browser.set_window_size(1500, 1500)


def click_button(driver, label: str) -> None:
    buttons, labels = deep_rects(driver, ".bk-btn"), deep_text(driver, ".bk-btn")
    left, top, w, h = buttons[labels.index(label)]
    point_to(driver, left + w / 2, top + h / 2, click=True)


def test_a_cell_s_coexisting_attractors_are_listed_drawn_chosen_and_its_basin_computed(
        files, browser, tmp_path):
    """On an --ics map a click lists every attractor the cell's initial states reach
    (the file's own count and codes), draws them all in the phase portrait, each in its
    colour; a second one can be inspected; "basin of this point" computes the basin over
    (x0, v0), whose corner cell is the attractor the file says the corner state reached."""
    path = files / "ics.h5"
    with h5py.File(path, "r") as f:
        x, y = f["omega"][()], f["F"][()]
        table = np.array([c.decode() for c in f["code_table"][()]])
        counts, ic_code = f["n_attractors"][()], f["ic_code"][()]
        corner = (f["ic_x0"][0], f["ic_v0"][0])
    row, col = np.argwhere(counts >= 2)[0]
    reached = set(table[ic_code[row, col]])
    browser.set_window_size(1280, 800)
    try:
        with explorer_page(path, browser, tmp_path):
            point_to(browser, *figure_point(browser, "code-map", x[col], y[row]), click=True)
            listed = wait_for(lambda: "attractors reached" in model_text(
                browser, "attractor-list") and model_text(browser, "attractor-list"), 120,
                what="the attractors")
            names = browser.execute_script(
                "return Bokeh.documents[0].get_model_by_name('attractor-choice').labels")
            # the states whose runs did not settle are listed apart, not as an attractor
            settled = reached - {"unresolved"} or reached
            assert len(names) == counts[row, col] - len(reached - settled), (names, listed)
            assert set(names) == settled, (names, listed)
            assert ("did not settle" in listed) == (settled != reached)
            shades = browser.execute_script(
                "const p = Bokeh.documents[0].get_model_by_name('phase');"
                "return [...new Set(p.renderers[0].data_source.data.shade)]")
            assert len(shades) == len(names)  # one colour each
            inner = browser.execute_script("return [window.innerWidth, window.innerHeight]")
            for selector in (".code-map", ".point-summary", ".point-downloads", ".phase",
                             ".bk-RadioButtonGroup"):  # one screen at 1280×800 here too
                left, top, w, h = deep_rects(browser, selector)[-1]
                assert left >= 0 and top >= 0 and left + w <= inner[0] and top + h <= inner[1], (
                    selector, inner)
            screenshot(browser, "explorer_attractors.png", tmp_path)
            click_button(browser, names[1])
            summary = wait_for(lambda: f'<b class="code">{names[1]}</b>' in model_text(
                browser, "point-summary") and model_text(browser, "point-summary"), 20,
                what="the second attractor")
            assert "--x0" in summary
            # the chosen attractor is drawn in front (last) in its colour, the others in
            # their faded colours (the second half of the palette)
            shades = wait_for(lambda: (d := browser.execute_script(
                "const r = Bokeh.documents[0].get_model_by_name('phase').renderers[0];"
                "return [Array.from(r.data_source.data.shade),"
                " r.glyph.fill_color.transform.palette]")) and d[0][-1] < d[0][0] and d,
                20, what="the chosen attractor in front")
            shade, palette = shades
            base = len(palette) - 2 * len(names) - 1  # the shade of attractor 0's colour
            assert shade[-1] == base + 1 and set(shade) == {base + 1, base + len(names)}
            assert "one colour per attractor" in model_text(browser, "state-key")
            click_button(browser, "basin of this point")
            text = wait_for(lambda: "initial states;" in model_text(browser, "basin-text")
                            and model_text(browser, "basin-text"), 240, what="the basin")
            first = browser.execute_script(
                "const d = Bokeh.documents[0].get_model_by_name('basin-map')"
                ".renderers[0].data_source.data; return d.image[0][0]")
            labels = browser.execute_script(
                "const h = Bokeh.documents[0].get_model_by_name('basin-map').toolbar.tools"
                ".find(t => t.tooltips); const a = h.formatters['@image'].args;"
                "return a.get ? a.get('names') : a.names")
            assert corner == (-1.5, -1.5)  # the basin grid's first cell is this state
            assert labels[int(first)].split(" ")[0] == table[ic_code[row, col, 0]], text
            time.sleep(0.5)
            screenshot(browser, "explorer_basin.png", tmp_path)
    finally:
        browser.set_window_size(1500, 1500)


def test_the_point_and_zoom_live_in_the_address_and_the_command_can_be_copied(
        files, browser, tmp_path):
    """An address with a point and a zoom opens on that view, the point inspected; a
    click writes its point into the address; the copy button puts the command on the
    clipboard."""
    from urllib.parse import parse_qs, urlparse

    path = files / "map.h5"
    x, y, codes, _tle, _ex, _ey = map_geometry(path)
    server = Explorer(path, tmp_path / "server.log")
    try:
        view = [x[3], x[12], y[2], y[12]]
        open_page(browser, server.url + f"?omega={float(x[6])!r}&F={float(y[10])!r}&view="
                  + ",".join(repr(float(v)) for v in view))
        wait_for(lambda: f'<b class="code">{codes[10, 6]}</b>' in model_text(
            browser, "point-summary"), 120, what="the address's point")
        ranges = browser.execute_script(
            "const f = Bokeh.documents[0].get_model_by_name('code-map');"
            "return [f.x_range.start, f.x_range.end, f.y_range.start, f.y_range.end]")
        np.testing.assert_allclose(ranges, view)
        point_to(browser, *figure_point(browser, "code-map", x[8], y[5]), click=True)
        wait_for(lambda: f'<b class="code">{codes[5, 8]}</b>' in model_text(
            browser, "point-summary"), 60, what="the click")
        query = wait_for(lambda: (q := parse_qs(urlparse(browser.current_url).query))
                         and float(q["omega"][0]) == x[8] and q, 10, what="the address")
        assert float(query["F"][0]) == y[5] and len(query["view"][0].split(",")) == 4
        browser.execute_cdp_cmd("Browser.grantPermissions", {
            "origin": server.url.rstrip("/"),
            "permissions": ["clipboardReadWrite", "clipboardSanitizedWrite"]})
        click_button(browser, "copy the command")
        copied = browser.execute_async_script(
            "const done = arguments[0]; navigator.clipboard.readText().then(done, "
            "e => done('failed: ' + e))")
        assert copied == browser.execute_script(
            "return Bokeh.documents[0].get_model_by_name('copy-command').tags[0]")
        assert copied.startswith("taichi-gear trajectory --omega ") and f"{float(x[8])!r}" in copied
        open_page(browser, server.url + "?omega=abc&F=0.1")
        wait_for(lambda: "must be a number" in model_text(browser, "status"), 20,
                 what="the refusal of a bad address")
    finally:
        server.stop()
