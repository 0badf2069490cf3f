"""Driving the explorer in a real browser: headless Chromium from the distribution's
package (``chromium``, ``chromium-driver``) through Selenium.

Bokeh draws into shadow DOM trees, so elements are found by walking them
(``deep_rects``, ``deep_text``), and the pointer acts at viewport coordinates.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
#: Set by .ci/run: a missing browser is then a failure, not a skip.
REQUIRED = os.environ.get("TAICHI_GEAR_BROWSER_TESTS") == "required"
#: Where the tests put their screenshots (docs/images to refresh the docs' figures).
SHOTS = os.environ.get("TAICHI_GEAR_SCREENSHOTS")

WALK = """
const [selector, wantText] = arguments;
const found = [];
function walk(node) {
  if (node.nodeType === 1 && node.matches(selector)) found.push(node);
  const kids = [...(node.shadowRoot ? node.shadowRoot.childNodes : []), ...node.childNodes];
  for (const k of kids) walk(k);
}
function text(node) {
  if (node.nodeType === 3) return node.textContent;
  if (node.nodeType !== 1) return "";
  if (getComputedStyle(node).display === "none") return "";
  const kids = [...(node.shadowRoot ? node.shadowRoot.childNodes : []), ...node.childNodes];
  return kids.map(text).join(" ");
}
walk(document.body);
return found.map(e => {
  const r = e.getBoundingClientRect();
  return wantText ? text(e).replace(/\\s+/g, " ").trim() : [r.left, r.top, r.width, r.height];
});
"""


def need_browser():
    """Skip (or, under .ci/run, fail) when Chromium, its driver or Selenium are missing."""
    missing = [name for name, where in (("chromium", CHROMIUM), ("chromedriver", CHROMEDRIVER))
               if where is None]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium")
    try:
        import bokeh  # noqa: F401
    except ImportError:
        missing.append("bokeh")
    if missing:
        message = f"browser tests need {', '.join(missing)}"
        if REQUIRED:
            pytest.fail(message)
        pytest.skip(message)


def start_browser(width=1500, height=1500):
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                f"--window-size={width},{height}", "--hide-scrollbars"):
        options.add_argument(arg)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


class Explorer:
    """``taichi-gear explore FILE --no-browser`` in a subprocess, on a free port."""

    def __init__(self, path: Path, log: Path):
        self.log = open(log, "w")  # noqa: SIM115 - open for the server's lifetime
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "taichi_gear_cli.main", "explore", str(path), "--no-browser"],
            stdout=subprocess.PIPE, stderr=self.log, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"})
        line = self.proc.stdout.readline()
        match = re.search(r"at (http://\S+/)", line)
        if not match:
            self.stop()
            raise AssertionError(f"the explorer did not start: {line!r}, see {log}")
        self.url = match.group(1)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.log.close()


def wait_for(condition, timeout=120.0, every=0.2, what="the page"):
    """The first true value of ``condition()`` within ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(every)


def open_page(driver, url):
    driver.get(url)
    wait_for(lambda: driver.execute_script(
        "return !!(window.Bokeh && Bokeh.documents.length"
        " && Bokeh.documents[0].get_model_by_name('status'))"), 60, what="the document")
    wait_for(lambda: deep_rects(driver, ".bk-Figure"), 30, what="the figures")
    time.sleep(0.5)  # the first paint


def deep_rects(driver, selector):
    return driver.execute_script(WALK, selector, False)


def deep_text(driver, selector) -> list[str]:
    return driver.execute_script(WALK, selector, True)


def model_text(driver, name) -> str:
    """The text of the Div named ``name``, as the page has it."""
    return driver.execute_script(
        "return Bokeh.documents[0].get_model_by_name(arguments[0]).text", name)


def point_to(driver, x, y, click=False):
    from selenium.webdriver.common.actions.action_builder import ActionBuilder

    actions = ActionBuilder(driver)
    actions.pointer_action.move_to_location(round(x), round(y))
    if click:
        actions.pointer_action.click()
    actions.perform()


def frame_point(rect, frame, edges_x, edges_y, x, y):
    """Viewport coordinates of data point (x, y) in a figure whose host element has
    ``rect`` and whose frame sits at (left, top) with (width, height) inside it."""
    left, top = rect[0] + frame["min_border_left"], rect[1] + frame["min_border_top"]
    fx = (x - edges_x[0]) / (edges_x[1] - edges_x[0])
    fy = (y - edges_y[0]) / (edges_y[1] - edges_y[0])
    return left + fx * frame["frame_width"], top + (1 - fy) * frame["frame_height"]


def screenshot(driver, name: str, tmp_path: Path) -> Path:
    folder = Path(SHOTS) if SHOTS else tmp_path
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    driver.save_screenshot(str(path))
    return path


FIGURE_POINT = """
const [name, x, y] = arguments;
const fig = Bokeh.documents[0].get_model_by_name(name);
const view = Bokeh.index.find_one(fig);
const box = view.el.getBoundingClientRect();
const at = y === null ? 0.5 * (fig.y_range.start + fig.y_range.end) : y;
return [box.left + view.frame.x_scale.compute(x), box.top + view.frame.y_scale.compute(at)];
"""


def figure_point(driver, name: str, x: float, y: float | None = None) -> tuple:
    """Viewport coordinates of data point (x, y) in the figure named ``name``, from the
    figure's own scales in the page (y None: the middle of its y range)."""
    return tuple(driver.execute_script(FIGURE_POINT, name, float(x),
                                       None if y is None else float(y)))
