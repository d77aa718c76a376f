"""A minimal progress bar on standard error, for runs that take a while."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Prints ``label [#####.....] 50% 1.2 s`` on one line, at most ``rate`` times per second.

    Args:
        total: Number of units of work.
        label: Text before the bar.
        stream: Where to print (standard error by default).
        enabled: False to print nothing.
    """

    def __init__(self, total: int, label: str = "", *, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self._start = time.perf_counter()
        self._last = -1.0
        self._done = -1

    def update(self, done: int) -> None:
        """Report that ``done`` units are finished."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.2 and done < self.total and done != self._done + 1:
            return
        self._done = done
        self._last = now
        frac = min(done / self.total, 1.0)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        clear = "\033[K" if getattr(self.stream, "isatty", lambda: False)() else ""
        self.stream.write(f"\r{self.label} [{bar}] {100 * frac:3.0f}% {now - self._start:5.1f} s{clear}")
        self.stream.flush()

    def close(self) -> None:
        """Finish the line."""
        if self.enabled:
            self.update(self.total)
            self.stream.write("\n")
            self.stream.flush()
