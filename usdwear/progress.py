"""Progress reporting and cancelling, for the command line and for hosts.

Library code reports through a :class:`Progress` it is given (default: none), so the caller
decides what a person sees and tests stay quiet. Two levels:

* steps: ``start(phase, total)``, ``advance()`` per finished step (a mesh), ``finish()``;
* work inside a step: ``detail(subject, what, done, total)``, e.g. ``("</Stairs>", "bake rays",
  3_000_000, 9_400_000)``, ``"patterns rows"``, ``"derive rows"``, ``"encode"`` (files). Inner
  loops call :func:`report`, which reaches the Progress of the mesh their thread works on
  (:func:`reporting`); on a Dask worker nothing is reported.

A host (a DCC panel, a farm wrapper) subclasses :class:`Progress` and overrides what it
shows; :meth:`Progress.cancel` (from any thread) makes the run stop at its next report with
:class:`usdwear.errors.RunCancelled`, after removing what it wrote: the previous overlay and
textures stay as they were. Methods may be called from several threads at once (``--jobs``).

:class:`TerminalProgress` is the command line's: bars with rate and ETA through ``tqdm`` on a
terminal; off a terminal (a farm log) one plain line per finished piece of work that took over
:data:`SHOW_AFTER_SECONDS` and per step finished after that long, with elapsed seconds;
nothing with ``--quiet``.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from contextvars import ContextVar

from usdwear.errors import RunCancelled

#: only show work that takes longer than this (DESIGN: "over a second")
SHOW_AFTER_SECONDS = 1.0

_CURRENT: ContextVar[tuple[Progress, str] | None] = ContextVar("usdwear_progress", default=None)


class Progress:
    """Counts steps of named phases and the work inside them. The base class shows nothing;
    subclasses override :meth:`start`, :meth:`advance`, :meth:`detail`, :meth:`finish`."""

    phase, total, done = "", 0, 0
    _cancel: threading.Event | None = None

    def start(self, phase: str, total: int) -> None:
        self.phase, self.total, self.done = phase, max(int(total), 0), 0

    def advance(self, steps: int = 1) -> None:
        self.done += steps

    def detail(self, subject: str, what: str, done: int, total: int) -> None:
        """``done`` of ``total`` units of ``what`` for ``subject`` (a mesh path)."""

    def finish(self) -> None:
        pass

    def cancel(self) -> None:
        """Ask the run to stop at its next report (any thread may call it)."""
        if self._cancel is None:
            self._cancel = threading.Event()
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        return self._cancel is not None and self._cancel.is_set()

    def check(self) -> None:
        """RunCancelled if :meth:`cancel` was called."""
        if self.cancelled:
            raise RunCancelled("the run was cancelled (Progress.cancel): nothing was authored")


@contextlib.contextmanager
def reporting(progress: Progress | None, subject: str):
    """Send this thread's :func:`report` calls to ``progress`` for ``subject``."""
    token = _CURRENT.set((progress, subject) if progress is not None else None)
    try:
        yield
    finally:
        _CURRENT.reset(token)


def report(what: str, done: int, total: int) -> None:
    """Tell the current thread's Progress (if any) how far ``what`` is; raises RunCancelled
    if the run was cancelled."""
    current = _CURRENT.get()
    if current is None:
        return
    progress, subject = current
    progress.check()
    progress.detail(subject, what, int(done), int(total))


class TerminalProgress(Progress):
    """The command line's progress on ``stream`` (stderr): tqdm bars on a terminal, a plain
    line per finished piece of work off one, nothing when ``quiet``."""

    def __init__(self, stream=None, *, quiet: bool = False, terminal: bool | None = None):
        self.stream = stream or sys.stderr
        if terminal is None:
            terminal = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.terminal = bool(terminal) and not quiet
        self.quiet = quiet
        self._lock = threading.Lock()
        self._bar = None
        self._work: dict[tuple[str, str], float] = {}  # (subject, what) -> started
        self._work_bar = None
        self._work_key: tuple[str, str] | None = None

    def start(self, phase: str, total: int) -> None:
        super().start(phase, total)
        self._started = time.monotonic()
        if self.terminal:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total, desc=phase, unit="mesh" if phase == "process" else "step",
                file=self.stream, delay=SHOW_AFTER_SECONDS, position=0, leave=True,
                dynamic_ncols=True,
            )  # fmt: skip

    def advance(self, steps: int = 1) -> None:
        with self._lock:
            super().advance(steps)
            seconds = time.monotonic() - self._started
            if self._bar is not None:
                self._bar.update(steps)
            elif not self.quiet and seconds >= SHOW_AFTER_SECONDS:  # a quick run stays quiet
                self._line(f"{self.phase}: {self.done}/{self.total} done, {seconds:.1f} s")

    def detail(self, subject: str, what: str, done: int, total: int) -> None:
        if self.quiet:
            return
        key = (subject, what)
        now = time.monotonic()
        with self._lock:
            started = self._work.setdefault(key, now)
            if self.terminal:
                self._draw_work(key, subject, what, done, total)
            finished = total > 0 and done >= total
            if finished:
                del self._work[key]
                if not self.terminal and now - started >= SHOW_AFTER_SECONDS:
                    self._line(f"{self.phase}: {subject} {what} {total:,} in {now - started:.1f} s")

    def _draw_work(self, key, subject: str, what: str, done: int, total: int) -> None:
        from tqdm import tqdm

        if self._work_key != key or self._work_bar is None or self._work_bar.total != total:
            if self._work_bar is not None:
                self._work_bar.close()
            self._work_bar = tqdm(
                total=total, desc=f"  {subject} {what}", file=self.stream, position=1,
                leave=False, delay=SHOW_AFTER_SECONDS, unit_scale=True, dynamic_ncols=True,
            )  # fmt: skip
            self._work_key = key
        self._work_bar.update(max(0, done - self._work_bar.n))

    def _line(self, text: str) -> None:
        self.stream.write(f"usdwear: {text}\n")
        self.stream.flush()

    def finish(self) -> None:
        with self._lock:
            if self._work_bar is not None:
                self._work_bar.close()
                self._work_bar, self._work_key = None, None
            if self._bar is not None:
                self._bar.close()
                self._bar = None


def for_command(args) -> TerminalProgress:
    """The progress of a command run with ``args`` (``--quiet`` silences it)."""
    return TerminalProgress(quiet=bool(getattr(args, "quiet", False)))
