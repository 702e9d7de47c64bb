"""A progress line for long campaigns: runs done, runs per second, time left."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class Progress:
    """Prints ``[#####.....] 400/2000 runs (20%)  95.3 runs/s  1:17 left`` on ``stream``: redrawn
    in place on a terminal, a line at most every ``every`` seconds otherwise (logs, batch jobs).
    The rate counts the runs done since this process started (a resumed campaign's earlier runs
    are in the count, not in the rate)."""

    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None, every: float = 5.0,
                 width: int = 24) -> None:
        self.total = total
        self.start_done = done
        self.done = done
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.width = width
        self.t0 = time.perf_counter()
        self._last = -float("inf")
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        fresh = self.done - self.start_done
        rate = fresh / elapsed if elapsed > 0 and fresh > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        tail = f"{rate:.1f} runs/s  {_clock(left)} left" if rate > 0 else "starting"
        if self.done >= self.total:
            tail = f"{rate:.1f} runs/s  done in {_clock(elapsed)}" if rate > 0 else "done"
        return f"[{bar:<{self.width}}] {self.done}/{self.total} runs ({100 * frac:.0f}%)  {tail}"

    def update(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        final = self.done >= self.total
        if self.tty:
            self.stream.write("\r" + self.line() + ("\n" if final else ""))
            self.stream.flush()
        elif final or now - self._last >= self.every:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self._last = now

    def show(self) -> None:
        """Draw the current state (at the start)."""
        if self.tty:
            self.stream.write("\r" + self.line())
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()
