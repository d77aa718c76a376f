"""What the report needs of a run, prepared as it goes: observers a learning session calls.

:class:`~ilckit.session.Session` knows nothing of reports; ``ilckit learn`` and ``ilckit reproduce``
hand it :func:`report_observers`:

- :class:`Digests` writes each iteration's report data (``report_data/``,
  :func:`ilckit.report.data.write_digest`), so a report reads no trial;
- :class:`Clips` hands the iterations a report shows (0, the first success, the last) to the run's
  renderer (:class:`ilckit.report.clips.Filming`) while the run goes on.

Both serve the report only: where one fails (a full disk, no process can start) the run goes on
without it and the report reads the trials or renders itself. At a fresh start (not a resume)
each removes what an earlier run left in the folder (ilckit's own file names only), also when
it is switched off, so no stale clip or digest is shown for the new run.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from ilckit.report.clips import Filming, discard
from ilckit.report.data import DIGESTS, discard_digests, write_digest
from ilckit.session import Observer
from ilckit.trial import Trial


class Digests(Observer):
    """Each iteration's report data, written after its trial (``enabled`` False: only the fresh start's clean-up)."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.folder: Path | None = None

    def start(self, out_dir: Path, rows: list[dict[str, object]], fresh: bool) -> None:  # noqa: D102
        self.folder = out_dir
        if fresh:
            discard_digests(out_dir)

    def saved(self, i: int, trial: Trial) -> None:  # noqa: D102
        if not self.enabled or self.folder is None:
            return
        try:
            write_digest(self.folder, i, trial)
        except OSError:  # a full disk: the report reads the trial instead
            with contextlib.suppress(OSError):
                (self.folder / DIGESTS / f"iteration_{i:03d}.json").unlink(missing_ok=True)


class Clips(Observer):
    """The run's renderer, started after trial 0 (or on resuming), handed each iteration before its write."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.folder: Path | None = None
        self._filming: Filming | bool | None = None

    def start(self, out_dir: Path, rows: list[dict[str, object]], fresh: bool) -> None:  # noqa: D102
        self.folder = out_dir
        if fresh:
            discard(out_dir)

    def trial(self, i: int, trial: Trial, row: dict[str, object], earlier: list[dict[str, object]]) -> None:  # noqa: D102
        if not self.enabled or self.folder is None or self._filming is False:
            return
        try:
            if not isinstance(self._filming, Filming):
                self._filming = Filming(self.folder, earlier)
            self._filming.after(row, trial)
        except OSError:  # no process could start (a full disk, no memory): the report renders the clips
            self._filming = False

    def close(self) -> None:  # noqa: D102
        if isinstance(self._filming, Filming):
            with contextlib.suppress(OSError):  # the clips serve the report only: the run's outcome stands
                self._filming.close()


def report_observers(*, videos: bool = True, digests: bool = True) -> list[Observer]:
    """What ``learn`` and ``reproduce`` attach: the digests and the clips, each on or off."""
    return [Digests(digests), Clips(videos)]
