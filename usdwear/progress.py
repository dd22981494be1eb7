"""Progress reporting: a one-line bar on stderr when it is a terminal, silence otherwise.

Library code reports progress through a :class:`Progress` it is given (default: none), so
the CLI decides what a person sees and tests stay quiet.
"""

from __future__ import annotations

import sys
import time

#: only show a bar for phases that take longer than this (DESIGN: "over a second")
SHOW_AFTER_SECONDS = 1.0
_BAR_WIDTH = 28


class Progress:
    """Counts steps of named phases. The base class shows nothing."""

    def start(self, phase: str, total: int) -> None:
        self.phase, self.total, self.done = phase, max(int(total), 0), 0

    def advance(self, steps: int = 1) -> None:
        self.done += steps

    def finish(self) -> None:
        pass


class TerminalProgress(Progress):
    """Draws ``phase [#####.....] 3/8`` on one stderr line, only if stderr is a TTY."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()

    def start(self, phase: str, total: int) -> None:
        super().start(phase, total)
        self._started = time.monotonic()
        self._drawn = False

    def advance(self, steps: int = 1) -> None:
        super().advance(steps)
        if self.enabled and time.monotonic() - self._started >= SHOW_AFTER_SECONDS:
            self._draw()

    def _draw(self) -> None:
        filled = int(_BAR_WIDTH * self.done / self.total) if self.total else _BAR_WIDTH
        bar = "#" * filled + "." * (_BAR_WIDTH - filled)
        self.stream.write(f"\r{self.phase:<10} [{bar}] {self.done}/{self.total}")
        self.stream.flush()
        self._drawn = True

    def finish(self) -> None:
        if self._drawn:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()
