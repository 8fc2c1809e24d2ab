"""Progress reporting that works on a terminal and inside a QGIS task alike."""

from __future__ import annotations

import sys
import time
from typing import Callable, Optional

ProgressCallback = Callable[[float, str], None]
"""Called with a fraction in [0, 1] and a short description of the current step."""


class Cancelled(RuntimeError):
    """Raised by a progress callback to stop the work."""


def silent(fraction: float, message: str) -> None:
    """A progress callback that reports nothing."""


class TerminalBar:
    """A one-line progress bar on stderr, drawn at most ten times a second."""

    #: bars whose line is drawn but not yet ended (``end_open_lines`` ends them before an error line)
    open_bars: "set" = set()

    def __init__(self, stream=None, width: int = 30) -> None:
        self._stream = stream or sys.stderr
        self._width = width
        self._last = 0.0
        self._start = time.monotonic()

    def __call__(self, fraction: float, message: str) -> None:
        now = time.monotonic()
        if fraction < 1.0 and now - self._last < 0.1:
            return
        self._last = now
        filled = int(round(self._width * min(max(fraction, 0.0), 1.0)))
        bar = "#" * filled + "-" * (self._width - filled)
        self._stream.write(f"\r[{bar}] {100 * fraction:5.1f}% {now - self._start:6.1f}s {message[:40]:<40}")
        if fraction >= 1.0:
            self._stream.write("\n")
            TerminalBar.open_bars.discard(self)
        else:
            TerminalBar.open_bars.add(self)
        self._stream.flush()

    @classmethod
    def end_open_lines(cls) -> None:
        """End the line of every bar drawn but not finished, so that what is printed next has its own."""
        for bar in list(cls.open_bars):
            bar._stream.write("\n")
            bar._stream.flush()
        cls.open_bars.clear()


def substep(callback: Optional[ProgressCallback], start: float, end: float) -> ProgressCallback:
    """A callback that maps its own [0, 1] onto [start, end] of ``callback``."""
    report = callback or silent

    def scaled(fraction: float, message: str) -> None:
        report(start + (end - start) * fraction, message)

    return scaled
