"""Click-to-panel times of the explorer in headless Chromium, cold and warm.

    python -m benchmarks.explore_clicks [--warm 5]

For each page (a 24 × 18 ω × F map; a 6 × 4 map with 9 initial states per cell, whose
click finds every attractor of the cell; a 21-point sweep file) a fresh server is started
and the first click (cold: Taichi's start and the kernels loaded from the offline cache
included) and ``--warm`` later clicks on other points are timed in the browser, from the
click to the moment the inspected point's summary changes (the panel shown), with the
server's own compute time that the status line reports beside them; then a click in one
tab while another tab's sweep along a row runs (a short job behind a long one). Needs
Chromium,
chromedriver, Selenium and Bokeh (.ci/run installs them).
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from browser import Explorer, figure_point, open_page, point_to, start_browser, wait_for

SHORT = ["--transient", "200", "--record", "64"]
WATCH = """
window.panelShown = null;
const doc = Bokeh.documents[0];
doc.get_model_by_name('point-summary').properties.text.change.connect(
    () => { window.panelShown = performance.now(); });
"""


def files(folder: Path) -> dict:
    from taichi_gear_cli.main import main

    jobs = {"map": ["map", "--x", "omega:0.2:2.0:24", "--y", "F:0.02:0.2:18"],
            "ics": ["map", "--x", "omega:1.8:2.2:6", "--y", "F:0.05:0.15:4", "--ics", "9"],
            "sweep": ["sweep", "--param", "omega", "--start", "0.5", "--stop", "1.2",
                      "--num", "21"]}
    for name, args in jobs.items():
        assert main([*args, *SHORT, "--out", str(folder / f"{name}.h5")]) == 0
    return {name: folder / f"{name}.h5" for name in jobs}


def clicks(path: Path, warm: int, log: Path) -> list[tuple[float, float]]:
    """(click to panel, server compute) in seconds of the first and ``warm`` more clicks."""
    import h5py

    with h5py.File(path, "r") as f:
        kind = f.attrs["kind"]
        x = f["omega"][()]
        y = f["F"][()] if kind == "map" else None
    rng = np.random.default_rng(1)
    server = Explorer(path, log)
    driver = start_browser(1280, 800)
    out = []
    try:
        open_page(driver, server.url)
        figure = "code-map" if kind == "map" else "sweep-diagram"
        for _ in range(warm + 1):
            at = (x[rng.integers(x.size)], None if y is None else y[rng.integers(y.size)])
            driver.execute_script(WATCH)
            start = driver.execute_script("return performance.now()")
            point_to(driver, *figure_point(driver, figure, *at), click=True)
            shown = wait_for(lambda: driver.execute_script("return window.panelShown"), 120,
                             every=0.01, what="the panel")
            status = wait_for(lambda: "inspected" in (s := driver.execute_script(
                "return Bokeh.documents[0].get_model_by_name('status').text")) and s, 10,
                every=0.01, what="the status")
            compute = float(re.search(r"in ([0-9.]+) s", status).group(1))
            out.append(((shown - start) / 1000, compute))
            driver.execute_script("Bokeh.documents[0].get_model_by_name('status').text = ''")
            time.sleep(0.3)
    finally:
        driver.quit()
        server.stop()
    return out


def behind_a_sweep(path: Path, log: Path) -> tuple[float, float]:
    """(click to panel in one tab while another tab's row sweep runs, that sweep's time
    from its click to done) in seconds, on the map at ``path`` (warm: one click first)."""
    import h5py

    with h5py.File(path, "r") as f:
        x, y = f["omega"][()], f["F"][()]
    server = Explorer(path, log)
    driver = start_browser(1280, 800)
    doc = "Bokeh.documents[0].get_model_by_name"
    try:
        open_page(driver, server.url)
        driver.execute_script(WATCH)
        point_to(driver, *figure_point(driver, "code-map", x[3], y[3]), click=True)
        wait_for(lambda: driver.execute_script("return window.panelShown"), 120, every=0.05)
        sweeping = driver.current_window_handle
        driver.execute_script(f"{doc}('mode').active = 1")
        time.sleep(0.3)
        started = time.monotonic()
        point_to(driver, *figure_point(driver, "code-map", x[5], y[9]), click=True)
        wait_for(lambda: "sweep of" in driver.execute_script(
            f"return {doc}('sweep-status').text"), 60, every=0.05, what="the sweep")
        time.sleep(1.0)  # well into its passes
        driver.switch_to.new_window("tab")
        open_page(driver, server.url)
        driver.execute_script(WATCH)
        begin = driver.execute_script("return performance.now()")
        point_to(driver, *figure_point(driver, "code-map", x[12], y[6]), click=True)
        shown = wait_for(lambda: driver.execute_script("return window.panelShown"), 300,
                         every=0.01, what="the panel")
        click = (shown - begin) / 1000
        driver.switch_to.window(sweeping)
        wait_for(lambda: "done" in driver.execute_script(
            f"return {doc}('sweep-status').text"), 600, every=0.05, what="the sweep's end")
        return click, time.monotonic() - started
    finally:
        driver.quit()
        server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warm", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        made = files(folder)
        print("| page | cold click to panel (compute) | warm clicks to panel, median "
              "[range] (compute) |")
        print("|---|---|---|")
        for name, path in made.items():
            times = clicks(path, args.warm, folder / f"{name}.log")
            cold, warm = times[0], np.array(times[1:])
            print(f"| {name} | {cold[0]:.2f} s ({cold[1]:.2f} s) | {np.median(warm[:, 0]):.2f} s "
                  f"[{warm[:, 0].min():.2f}–{warm[:, 0].max():.2f}] "
                  f"({np.median(warm[:, 1]):.2f} s) |")
        click, sweep = behind_a_sweep(made["map"], folder / "behind.log")
        print(f"\na click in one tab while another tab's row sweep runs: panel after "
              f"{click:.2f} s (the sweep took {sweep:.1f} s from its click to done)")


if __name__ == "__main__":
    main()
