"""The one progress display of long runs (maps, sweeps, batches, long trajectories).

On a terminal it is a set of ``rich`` progress bars, redrawn in place; elsewhere (logs,
CI, a pipe) it writes a plain line per task every 10% of its work, and at least every
LINE_INTERVAL seconds while work is reported, so that a log shows how far a run got
without thousands of redraws.

A task is a callable ``update(done, total)``: the library's job functions take one as
their ``progress`` argument and call it after every piece of work.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Self

Progress = Callable[[int, int], None]


#: Off a terminal, a line at least this often (seconds) while updates come, besides the
#: line at every tenth of the work.
LINE_INTERVAL = 30.0


def rate_text(rate: float, unit: str) -> str:
    """A rate with the digits it deserves: 1,234 points/s, 12.3 points/s, 0.43 points/s."""
    if rate >= 100:
        return f"{rate:,.0f} {unit}/s"
    if rate >= 10:
        return f"{rate:.1f} {unit}/s"
    return f"{rate:.2g} {unit}/s"


def clock(seconds: float) -> str:
    """h:mm:ss or m:ss."""
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressDisplay:
    """Progress of the tasks of one run on ``stream`` (stderr by default).

    Use as a context manager; ``task(label, unit)`` adds a task and returns its
    ``update(done, total)``."""

    def __init__(self, stream=None, width: int = 24):
        self.stream = stream or sys.stderr
        self.width = width
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bars = None  # started at the first update: nothing is drawn before work

    def _start_bars(self):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._bars = Progress(
            TextColumn("{task.description}"), BarColumn(bar_width=self.width),
            MofNCompleteColumn(), TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
            TextColumn("elapsed,"), TimeRemainingColumn(), TextColumn("left"),
            console=Console(file=self.stream), transient=False)
        self._bars.start()
        return self._bars

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._bars is not None:
            self._bars.stop()
            self._bars = None

    def task(self, label: str, unit: str = "points") -> Progress:
        """A new task; returns its ``update(done, total)``."""
        started = time.monotonic()
        state = {"next_share": 0.1, "id": None, "line_at": started}

        def update(done: int, total: int) -> None:
            now = time.monotonic()
            elapsed = max(now - started, 1e-9)
            rate = rate_text(done / elapsed, unit)
            if self.tty:
                bars = self._bars or self._start_bars()
                if state["id"] is None:
                    state["id"] = bars.add_task(label, total=total, unit=unit, rate=rate)
                bars.update(state["id"], completed=done, total=total, rate=rate)
                return
            share = done / total if total else 1.0
            due = now - state["line_at"] >= LINE_INTERVAL
            if share < state["next_share"] and done < total and not due:
                return
            state["line_at"] = now
            while state["next_share"] <= share:
                state["next_share"] += 0.1
            left = (total - done) / (done / elapsed) if done else float("inf")
            filled = round(self.width * share)
            bar = "#" * filled + "." * (self.width - filled)
            eta = clock(left) if left != float("inf") else "?"
            self.stream.write(f"{label} [{bar}] {done:,}/{total:,} {unit}  {rate}  "
                              f"{clock(elapsed)} elapsed, {eta} left\n")
            self.stream.flush()

        return update
