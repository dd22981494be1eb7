"""Signals while usdwear loads its libraries.

A KeyboardInterrupt raised inside the set-up of an extension module (pxr's, numpy's,
OpenImageIO's) leaves it half made. In a soak (benchmarks/soak.py) a Ctrl-C 0.4 s after
``usdwear process`` started was swallowed there: pxr printed "converter already registered",
and the run went on and exited 0. So while usdwear imports them (``import usdwear``, the
command line's modules) SIGINT, SIGTERM and SIGHUP (where the platform has it: not Windows)
are only noted (:func:`held`):

- the ``usdwear`` command (its script or ``python -m usdwear``) then ends with the first of
  them before doing anything: ``usdwear: interrupted (SIGTERM) while starting``, exit 128 + N
  (:func:`usdwear.cli.main`);
- anyone else who imports usdwear gets it back once the import is done (``signal.raise_signal``:
  a KeyboardInterrupt, or the signal's own handler).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: the signals held: SIGINT, SIGTERM and SIGHUP where the platform has it (Windows has none)
SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)
#: the signals that arrived while held (the command line tells the first)
ARRIVED: list[int] = []
_depth = 0


def _note(signum, frame):
    ARRIVED.append(signum)


def command_line() -> bool:
    """Whether this process is the ``usdwear`` command (its script or ``python -m``)."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    first = sys.argv[0] if sys.argv else ""
    # "-m": python -m usdwear while it imports the package, before __main__ is usdwear's
    return (
        getattr(spec, "name", None) == "usdwear.__main__"
        or os.path.basename(first) == "usdwear"
        or (first == "-m" and "usdwear" in sys.orig_argv[sys.orig_argv.index("-m") + 1 :][:1])
    )


@contextmanager
def held() -> Iterator[None]:
    """Note SIGINT/SIGTERM/SIGHUP instead of acting on them for the block (nestable; main
    thread only, where Python runs handlers)."""
    global _depth
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {n: signal.signal(n, _note) for n in SIGNALS} if _depth == 0 else {}
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        for number, handler in previous.items():
            signal.signal(number, handler)
        if previous and ARRIVED and not command_line():
            signal.raise_signal(ARRIVED.pop(0))  # the caller's, now that all is loaded


def pop_arrived() -> int | None:
    """The first signal that arrived while held (and forget them all), or None."""
    number = ARRIVED[0] if ARRIVED else None
    ARRIVED.clear()
    return number
