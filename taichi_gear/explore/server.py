"""The explorer's local web server: Bokeh's server on one address and port, with the page
of :mod:`taichi_gear.explore.page` and a handler for the files a page computed.

It serves the one file it was started on and what its pages compute, nothing else: the
download handler answers only ``/download/<16 hex digits>/<trajectory|sweep>.<h5|png>``
of an open page, and the page writes the file into its own folder of the server's
temporary folder when it is first asked for. All computation (file writing included)
runs on one thread, so a page's request queues behind another page's, never beside it.
A tab's session is collected soon after the tab closes (SESSION_CHECK_MS), so that many
page loads never pile up sessions and folders.
"""

from __future__ import annotations

import os
import socket
import sys
import tempfile
import threading
import webbrowser
from collections import deque
from concurrent.futures import Future
from functools import partial
from pathlib import Path

from taichi_gear.errors import UserError

from . import session

LOOPBACK = ("127.0.0.1", "localhost")
#: Hosts that listen on every interface: the page may then be opened by any of the
#: machine's names or addresses.
EVERY_INTERFACE = ("0.0.0.0", "")
DOWNLOAD_PATTERN = r"/download/([0-9a-f]{16})/((?:trajectory|sweep|sweep_back)\.(?:h5|png))"
#: How often Bokeh looks for sessions no tab uses, and how long one may stay unused: a
#: closed tab's session, its results and its folder go within a few seconds.
SESSION_CHECK_MS = 2000
SESSION_UNUSED_MS = 3000


class ServerError(RuntimeError, UserError):
    """The server could not start (the port is taken, the host is unknown)."""


class ComputeThread:
    """The one thread that runs every computation: Taichi's kernels run on it alone. Long
    jobs (sweeps, basins) run in the order submitted; a short one (a point's trajectory
    or attractors) goes before them, and also runs inside a long one at its next step:
    a long job calls :meth:`yield_to_short` between its launches (its progress reports),
    so that a click in another tab does not wait for a whole sweep. It is a daemon:
    Ctrl-C stops the server at once, even with a sweep running."""

    def __init__(self):
        self.jobs: deque = deque()  # (future, fn): the long jobs
        self.shorts: deque = deque()  # and the short ones
        self.ready = threading.Condition()
        self.running = False  # a job runs (a long one, or a short one on its own)
        self.yielding = False  # short jobs run inside a long one now
        self.stopping = False
        self.thread = threading.Thread(target=self._work, name="taichi-gear-compute",
                                       daemon=True)
        self.thread.start()

    def submit(self, fn, short: bool = False) -> Future:
        future: Future = Future()
        with self.ready:
            (self.shorts if short else self.jobs).append((future, fn))
            self.ready.notify()
        return future

    def busy(self) -> bool:
        """Whether a job runs or waits: a new one would wait (a short one only for the
        short ones before it and the running job's next step)."""
        return self.running or bool(self.jobs) or bool(self.shorts)

    def stop(self) -> None:
        """Take no more jobs (the server stops): a queued one is cancelled, not started."""
        self.stopping = True

    def yield_to_short(self) -> None:
        """Run the short jobs queued meanwhile, now (called by a long job between its
        steps, on this thread; elsewhere, or inside a short job that a yield runs, it
        does nothing; the short jobs do not call it)."""
        if threading.current_thread() is not self.thread or self.yielding:
            return
        self.yielding = True
        try:
            while True:
                with self.ready:
                    if not self.shorts:
                        return
                    future, fn = self.shorts.popleft()
                self._run(future, fn)
        finally:
            self.yielding = False

    def _work(self) -> None:
        while True:
            with self.ready:
                while not (self.shorts or self.jobs):
                    self.ready.wait()
                future, fn = (self.shorts or self.jobs).popleft()
            self.running = True
            try:
                self._run(future, fn)
            finally:
                self.running = False
                del future, fn  # an idle thread holds no closed tab's page

    def _run(self, future: Future, fn) -> None:
        if self.stopping:
            future.cancel()
        if not future.set_running_or_notify_cancel():
            return
        try:
            future.set_result(fn())
        except BaseException as err:  # noqa: BLE001 - handed to the page
            future.set_exception(err)


def page_hosts(host: str) -> list[str]:
    """The names a browser may use to open the page (its websocket accepts only these
    origins, so no other site can drive the explorer): the host itself, and for a host
    that listens everywhere, the machine's names and addresses."""
    names = {host, "127.0.0.1", "localhost"} if host in LOOPBACK else {host}
    if host in EVERY_INTERFACE:
        names = {"127.0.0.1", "localhost", socket.gethostname(), socket.getfqdn()}
        try:
            names |= set(socket.gethostbyname_ex(socket.gethostname())[2])
        except OSError:
            pass
    return sorted(n for n in names if n)


def free_port(host: str) -> int:
    """A port that nothing listens on at ``host`` now."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def download_handler(executor):
    """The tornado handler of the pages' downloads: an open page's latest result, its file
    written on ``executor`` (the compute thread) when first asked for."""
    import asyncio

    from tornado.web import HTTPError, RequestHandler

    from .page import PAGES

    class DownloadHandler(RequestHandler):
        async def get(self, token: str, name: str) -> None:
            page = PAGES.get(token)
            if page is None:
                raise HTTPError(404)
            try:
                found = await asyncio.wrap_future(executor.submit(  # a short job
                    partial(page.download_file, name), short=True))
            except (OSError, ValueError) as err:
                raise HTTPError(500, reason=str(err)[:200]) from None
            if found is None:
                raise HTTPError(404)
            path, save_as = found
            kind = "image/png" if name.endswith(".png") else "application/x-hdf5"
            self.set_header("Content-Type", kind)
            self.set_header("Content-Disposition", f'attachment; filename="{save_as}"')
            self.set_header("Cache-Control", "no-store")
            self.write(path.read_bytes())

    return DownloadHandler


#: Set by Ctrl-C or SIGHUP: the server's loop looks at it every STOP_CHECK_MS, since a
#: KeyboardInterrupt that lands in some of Python's own callbacks (an import's lock
#: cleanup) is printed and dropped, and the server would go on.
STOP = threading.Event()
STOP_CHECK_MS = 200


def _stop_on_signals() -> dict:
    """Ctrl-C, SIGTERM and SIGHUP (the terminal closed; unless ignored, as under nohup)
    set STOP and raise KeyboardInterrupt; returns the handlers they had, to put back."""
    import signal

    def stop(signum, frame):
        STOP.set()
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():
        return {}
    previous = {}
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is None or signal.getsignal(sig) == signal.SIG_IGN:  # nohup's SIGHUP stays
            continue
        previous[sig] = signal.signal(sig, stop)
    return previous


def serve(path, host: str = "127.0.0.1", port: int | None = None, open_browser: bool = True,
          announce=print, stop_requested=None) -> None:
    """Serve the explorer of the map or sweep file ``path`` until Ctrl-C, which is how it
    stops, whenever it comes (before the server listens too): it then returns.

    ``announce`` is called with the page's address once the server listens;
    ``stop_requested()``, if given, says that a Ctrl-C came before this was called."""
    import signal

    # read the file without HDF5's lock: a batch that writes it (a tile at a time, its flag
    # last) must never find it locked by a page's "reload". HDF5 reads this when h5py is
    # imported, which the command line does not do before this line.
    os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
    STOP.clear()
    previous = _stop_on_signals()
    try:
        if stop_requested is not None and stop_requested():
            STOP.set()
        if not STOP.is_set():
            _serve(path, host, port, open_browser, announce)
    except KeyboardInterrupt:
        pass
    finally:
        for sig, handler in previous.items():
            if handler is not None:  # None: a handler not set from Python
                signal.signal(sig, handler)
    print("the explorer stopped", file=sys.stderr)


def _serve(path, host: str, port: int | None, open_browser: bool, announce) -> None:
    try:
        from bokeh.application import Application
        from bokeh.application.handlers.function import FunctionHandler
        from bokeh.server.server import Server
    except ImportError:
        raise ServerError("the explorer needs Bokeh: ./bootstrap explore (or pip install "
                          "'taichi_gear[explore]')") from None
    from .page import build

    if ":" in host:
        raise ServerError(f"--host {host!r}: IPv6 addresses are not supported; use an IPv4 "
                          "address or a name (127.0.0.1 for this machine alone)")
    source = session.open_source(path)  # a bad file is refused before the server starts
    try:
        port = port or free_port(host)
    except OSError as err:
        raise ServerError(f"cannot listen on {host!r}: {err.strerror or err}") from None
    origins = [f"{name}:{port}" for name in page_hosts(host)]
    executor = ComputeThread()
    with tempfile.TemporaryDirectory(prefix="taichi-gear-explore-",
                                     ignore_cleanup_errors=True) as workspace:
        root = Path(workspace)
        app = Application(FunctionHandler(partial(build, source=source, workspace=root,
                                                  executor=executor)))
        try:
            server = Server({"/": app}, address=host, port=port,
                            allow_websocket_origin=origins,
                            check_unused_sessions_milliseconds=SESSION_CHECK_MS,
                            unused_session_lifetime_milliseconds=SESSION_UNUSED_MS,
                            extra_patterns=[(DOWNLOAD_PATTERN, download_handler(executor))])
        except (OSError, ValueError) as err:
            raise ServerError(f"cannot listen on {host}:{port}: "
                              f"{getattr(err, 'strerror', None) or err}") from None
        server.start()
        url = f"http://{'[' + host + ']' if ':' in host else host}:{port}/"
        announce(url)
        if open_browser:
            server.io_loop.add_callback(webbrowser.open, url)
        from tornado.ioloop import PeriodicCallback

        def look() -> None:
            if STOP.is_set():
                server.io_loop.stop()

        watch = PeriodicCallback(look, STOP_CHECK_MS)
        watch.start()
        try:
            if not STOP.is_set():
                server.io_loop.start()
        except KeyboardInterrupt:
            pass
        finally:
            executor.stop()
            watch.stop()
            server.stop()
    if executor.running:
        # a kernel runs on the compute thread: the interpreter's shutdown would tear its
        # objects down under it (an abort in pybind11), so leave now, the folder removed
        print("the explorer stopped", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
