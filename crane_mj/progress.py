"""Progress lines on stderr for long work (simulation steps, frames)."""

from __future__ import annotations

import sys
import time


class Progress:
    """``progress(done, total)`` prints "label: done/total (pct), rate, ETA"
    on stderr at most every ``interval`` s, and nothing for work that ends
    within ``quiet_below`` s. On a terminal the line is rewritten in place.

    Parameters
    ----------
    label : str
        What the work is.
    unit : str
        What is counted ("steps", "frames").
    interval : float
        The shortest time between lines, s.
    quiet_below : float
        Work that ends within this is not shown, s.
    stream : file-like or None
        Where to print (None: stderr).
    """

    def __init__(self, label: str, unit: str = "steps", *, interval: float = 0.5, quiet_below: float = 2.0,
                 stream=None):
        self.label, self.unit, self.interval, self.quiet_below = label, unit, interval, quiet_below
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.last = self.start
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if done < total and (now - self.last < self.interval or now - self.start < self.quiet_below):
            return
        if done >= total and not self.shown:
            return
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        eta = (total - done) / rate if rate > 0 else float("inf")
        tty = getattr(self.stream, "isatty", lambda: False)()
        end = "" if tty and done < total else "\n"
        text = f"{self.label}: {done}/{total} {self.unit} ({100 * done / total:.0f} %), {rate:.0f} {self.unit}/s"
        text += f", ETA {eta:.0f} s" if done < total else f", done in {now - self.start:.1f} s"
        print(("\r" if tty else "") + text, end=end, file=self.stream, flush=True)
        self.shown = True
