"""A progress line on stderr: points done, rate and time left."""

from __future__ import annotations

import sys
import time


def _clock(seconds: float) -> str:
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar:
    """Call with (done, total) after each piece of work. On a terminal the line redraws
    itself; elsewhere (logs, CI) it prints a line every 10% of the work."""

    def __init__(self, label: str, stream=None, width: int = 24):
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.started = time.monotonic()
        self.tty = self.stream.isatty()
        self.next_share = 0.1
        self.last = ""

    def __call__(self, done: int, total: int) -> None:
        elapsed = max(time.monotonic() - self.started, 1e-9)
        rate = done / elapsed
        left = (total - done) / rate if rate > 0 else float("inf")
        share = done / total if total else 1.0
        filled = round(self.width * share)
        bar = "#" * filled + "." * (self.width - filled)
        eta = _clock(left) if left != float("inf") else "?"
        line = (f"{self.label} [{bar}] {done:,}/{total:,} points  {rate:,.0f} points/s  "
                f"{_clock(elapsed)} elapsed, {eta} left")
        if self.tty:
            self.stream.write("\r" + line.ljust(len(self.last)))
            if done >= total:
                self.stream.write("\n")
        elif share >= self.next_share or done >= total:
            self.stream.write(line + "\n")
            while self.next_share <= share:
                self.next_share += 0.1
        self.stream.flush()
        self.last = line
