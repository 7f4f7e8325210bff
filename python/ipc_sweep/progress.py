"""Progress bar on stderr: runs done, rate and time left.

On a terminal the bar is redrawn in place a few times a second; otherwise (a log file, CI) a line
is printed every ``log_every`` seconds and at the end.
"""

from __future__ import annotations

import sys
import time


def _hms(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    s = int(round(seconds))
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    def __init__(self, total: int, done: int = 0, enabled: bool = True, stream=None, log_every: float = 10.0):
        self.total = total
        self.start_done = done
        self.done = done
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.log_every = log_every
        self.t0 = None
        self.last_draw = 0.0
        self.workers = 0
        self.note = ""

    def start(self):
        self.t0 = time.monotonic()
        self.last_draw = self.t0
        self.draw(force=True)

    def rate(self) -> float:
        if self.t0 is None:
            return 0.0
        dt = time.monotonic() - self.t0
        n = self.done - self.start_done
        return n / dt if dt > 0 and n > 0 else 0.0

    def line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        width = 30
        fill = int(round(frac * width))
        bar = "#" * fill + "." * (width - fill)
        rate = self.rate()
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        workers = f"  {self.workers} worker{'s' if self.workers != 1 else ''}" if self.workers else ""
        note = f"  {self.note}" if self.note else ""
        return (f"sweep [{bar}] {self.done}/{self.total} runs {100 * frac:5.1f}%  "
                f"{rate:7.1f} runs/s  left {_hms(left)}{workers}{note}")

    def update(self, n: int):
        self.done += n
        self.draw()

    def draw(self, force: bool = False):
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if force or now - self.last_draw >= 0.2:
                self.stream.write("\r" + self.line() + "\x1b[K")
                self.stream.flush()
                self.last_draw = now
        elif force or now - self.last_draw >= self.log_every:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self.last_draw = now

    def finish(self):
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line() + "\x1b[K\n")
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()
