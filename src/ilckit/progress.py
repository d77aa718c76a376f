r"""Progress of long runs on standard error: a live tqdm bar on a terminal, plain lines in a log.

On a terminal the bar is tqdm's, with the rate and the time left. When standard error is
not a terminal (CI, ``2>&1 | tee log``) a redrawn bar would pile ``\r`` frames into one
line, so progress is one line per tenth of the work instead, with no ``\r``::

    learn irlc: 4/16 (25%), 3.1 s, about 9.3 s left

``enabled=False`` (``--quiet``) prints nothing.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Progress of ``total`` units of work, updated with the count done.

    Args:
        total: Number of units of work.
        label: Text before the bar; may be changed between updates.
        stream: Where to print (standard error by default).
        enabled: False to print nothing.
    """

    def __init__(self, total: int, label: str = "", *, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self._start = time.perf_counter()
        self._tenth = -1
        self._bar = None
        self._closed = False
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            import shutil

            from tqdm import tqdm

            # the size from COLUMNS/LINES or the terminal, 100 x 24 where it reports none: a new pseudo-terminal
            # says 0 x 0, and tqdm then hides its bar (it hides bars below the last of nrows)
            size = shutil.get_terminal_size((100, 24))
            self._bar = tqdm(total=self.total, desc=label, file=self.stream, mininterval=0.2, ncols=size.columns,
                             nrows=size.lines, leave=True, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} "
                             "[{elapsed}<{remaining}, {rate_fmt}]")  # fmt: skip

    def update(self, done: int) -> None:
        """Report that ``done`` units are finished."""
        if not self.enabled or self._closed:
            return
        done = min(max(int(done), 0), self.total)
        if self._bar is not None:
            if self._bar.desc != self.label:
                self._bar.set_description_str(self.label, refresh=False)
            self._bar.update(done - self._bar.n)
            return
        tenth = 10 * done // self.total
        if tenth <= self._tenth:
            return
        self._tenth = tenth
        elapsed = time.perf_counter() - self._start
        left = f", about {elapsed * (self.total - done) / done:.1f} s left" if 0 < done < self.total else ""
        self.stream.write(f"{self.label}: {done}/{self.total} ({100 * done // self.total}%), {elapsed:.1f} s{left}\n")
        self.stream.flush()

    def close(self) -> None:
        """Finish: the bar at 100 %, or the last line."""
        if not self.enabled or self._closed:
            return
        self.update(self.total)
        if self._bar is not None:
            self._bar.close()
        self._closed = True
