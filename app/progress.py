"""Progress of long commands: one updating line on a terminal's stderr, nothing when piped."""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress"]


def _clock(seconds: float) -> str:
    """``m:ss`` (or ``h:mm:ss``) of a duration in [s]."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """A ``(fraction, message)`` callback that draws a bar on one line of ``stream``.

    The line reads ``label [#####.....]  42% message  0:12 elapsed, 0:17 left`` and is
    redrawn in place (``\\r``) at most every ``interval`` seconds, and always at 100 %.
    When ``stream`` is not a terminal (a pipe, a file, a log) it draws nothing, so that
    captured output holds only what the command prints. Use it as a context manager: on
    leaving, a line that was drawn is ended, so what follows (an error) starts on its own
    line.

    Args:
        label: what runs (the command's name).
        stream: where to draw (default: ``sys.stderr``).
        enabled: draw or not; None (default): whether ``stream`` is a terminal.
        interval: shortest time between two redraws [s].
        clock: a monotonic clock in [s] (tests pass a fake one).
    """

    def __init__(self, label: str = "", *, stream: TextIO | None = None,
                 enabled: bool | None = None, interval: float = 0.1,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.interval = interval
        self._clock = clock
        self._start = clock()
        self._last = -float("inf")
        self._width = 0
        self._open = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def line(self, fraction: float, message: str) -> str:
        """The text of the line for ``fraction`` (0..1) done and ``message``."""
        f = min(1.0, max(0.0, float(fraction)))
        elapsed = self._clock() - self._start
        bar = 20
        done = int(round(bar * f))
        timing = f"{_clock(elapsed)} elapsed"
        if 0.0 < f < 1.0 and elapsed >= 1.0:
            timing += f", {_clock(elapsed * (1.0 - f) / f)} left"
        head = f"{self.label} " if self.label else ""
        text = f"{head}[{'#' * done}{'.' * (bar - done)}] {f * 100:3.0f}% "
        room = shutil.get_terminal_size((100, 24)).columns - 1 - len(text) - len(timing) - 2
        if room > 0:
            msg = message if len(message) <= room else message[:max(0, room - 3)] + "..."
            text += f"{msg:<{room}}  "
        return text + timing

    def __call__(self, fraction: float, message: str = "") -> None:
        if not self.enabled:
            return
        now = self._clock()
        if fraction < 1.0 and now - self._last < self.interval:
            return
        self._last = now
        text = self.line(fraction, message)
        pad = max(0, self._width - len(text))
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()
        self._width = len(text)
        self._open = True

    def close(self) -> None:
        """End the drawn line (if any) with a newline."""
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False
            self._width = 0
