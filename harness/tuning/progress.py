"""Progress of ``wallmo tune`` and ``wallmo margins`` on stderr.

One line per update, e.g. ``tune: stage 3/4 (integral gains, joint 1, step 3/9): 120/550 points, 14 s elapsed,
~40 s to go``: the stage, the points done of the current pass over the grid, the time since the command started and
an estimate of the time left in the stage.  On a terminal the line is rewritten in place (``\\r``); otherwise (a
log, a pipe) a plain line is written at most every :data:`LOG_INTERVAL` s.  A stage announces the most point
evaluations it can take; a pass stopped early (a failing point) gives back the rest (:meth:`Progress.skip`), so the
estimate is an upper one that comes down as the stage goes.  A stage whose work is not known in advance (the
schedule's repair: how many rounds it takes) announces what it knows and adds the rest as it finds it
(:meth:`Progress.extend`): its estimate is the time to the end of the known work (the current round).

The progress object is passed down to the code that does the work (``progress=`` of
:meth:`harness.tuning.analysis.Grid.points`, :func:`harness.tuning.analysis.analyse`, :func:`harness.tuning.tune.tune`);
None there, or a :class:`Progress` without a stream, reports nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TextIO

__all__ = [
    "LOG_INTERVAL",
    "TTY_INTERVAL",
    "Progress",
]

LOG_INTERVAL = 2.0
"""Seconds between two lines when the stream is not a terminal."""

TTY_INTERVAL = 0.1
"""Seconds between two redraws of the line on a terminal."""


def _seconds(t: float) -> str:
    return f"{t:.0f} s" if t < 100 else f"{int(t // 60)} min {t % 60:.0f} s"


class Progress:
    """Progress of one command in ``stages`` stages on ``stream`` (None: silent); ``clock`` for the tests."""

    def __init__(self, command: str, stages: int, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Start the clock of ``command`` (the word the lines start with)."""
        self.command, self.stages, self.stream, self._clock = command, stages, stream, clock
        self._tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._start = clock()
        self._stage = 0
        self._title = ""
        self._note = ""
        self._work: int | None = None
        self._stage_start = self._start
        self._stage_done = 0
        self._skipped = 0
        self._points = 0
        self._done = 0
        self._last: float | None = None
        self._width = 0

    def stage(self, title: str, work: int | None = None) -> None:
        """The next stage begins: ``title``, and ``work`` the most point evaluations it takes (None: not known,
        no time to go is shown)."""
        self._stage += 1
        self._title, self._note, self._work = title, "", work
        self._stage_start, self._stage_done, self._skipped = self._clock(), 0, 0
        self._points, self._done = work or 0, 0
        self._show(force=True)

    def check(self, note: str, points: int) -> None:
        """A pass over ``points`` points begins; ``note`` says which (e.g. the joint and the candidate)."""
        self._note, self._points, self._done = note, points, 0
        self._show()

    def advance(self, n: int = 1) -> None:
        """``n`` more points evaluated."""
        self._done += n
        self._stage_done += n
        self._show()

    def skip(self, n: int) -> None:
        """``n`` points of the stage's work will not be evaluated (a pass stopped early)."""
        self._skipped += n

    def extend(self, n: int) -> None:
        """``n`` more point evaluations for the stage, found to be needed as it goes (a stage that announced only
        the work it knew of, e.g. the schedule's repair, one round at a time)."""
        if self._work is not None:
            self._work += n

    def line(self) -> str:
        """The current progress line."""
        now = self._clock()
        what = self._title + (f", {self._note}" if self._note else "")
        parts = [f"{self._done}/{self._points} points"] if self._points else []  # none before a stage's first pass
        parts.append(f"{_seconds(now - self._start)} elapsed")
        if self._work is not None and self._stage_done > 0:
            left = max(0, self._work - self._stage_done - self._skipped)
            parts.append(f"~{_seconds(left * (now - self._stage_start) / self._stage_done)} to go")
        return f"{self.command}: stage {self._stage}/{self.stages} ({what}): " + ", ".join(parts)

    def _show(self, force: bool = False) -> None:
        if self.stream is None:
            return
        now = self._clock()
        interval = TTY_INTERVAL if self._tty else LOG_INTERVAL
        if self._last is not None and now - self._last < interval and not (force and self._tty):
            return
        self._last = now
        self._write(self.line())

    def _write(self, text: str, end: bool = False) -> None:
        assert self.stream is not None
        if self._tty:
            # Pad to the previous line's length so that nothing of a longer line stays behind.
            self.stream.write("\r" + text.ljust(self._width) + ("\n" if end else ""))
            self._width = 0 if end else len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """The command's work is done: a last line with the total time (on a terminal, the line is ended)."""
        if self.stream is not None:
            self._write(f"{self.command}: done in {_seconds(self._clock() - self._start)}", end=True)
            self.stream = None
