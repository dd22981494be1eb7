"""What one run reads many times from files that do not change during it, read once.

``validate`` reads the asset's own material for every wear mesh of the source and again of
its overlay, and every rule that follows a material parses its ``.mtlx`` document: the chess
set's 21 meshes parsed 7 documents 189 times and decoded the same 2048² textures for each
copy of a piece. Inside :func:`reading_once` (``usdwear.validate.validate_file`` enters it for
its run; ``process`` for its collect phase, with no budget for decoded textures, so only the
parsed documents are kept) :func:`remember` keeps such results by the file's identity (real
path, size, modification time, inode and device: :func:`file_identity`), so an edited file is
a new key; outside it nothing is kept and every read is a fresh one.

Rules run on USD's validation threads at once: the store is shared by every thread of the
run (a lock guards it; two threads may compute the same entry, and the result is the same).
Large entries (decoded textures) are kept least recently used first within a byte budget.
"""

from __future__ import annotations

import collections
import contextlib
import os
import threading
from collections.abc import Callable, Iterator

#: bytes of large entries (decoded textures) kept at once: the textures of a few materials,
#: enough for the copies of one asset that a layout places side by side
DEFAULT_BUDGET = 768 * 1024 * 1024

_LOCK = threading.Lock()
_STATE: dict = {"depth": 0, "entries": None, "sizes": None, "budget": DEFAULT_BUDGET}


@contextlib.contextmanager
def reading_once(budget: int = DEFAULT_BUDGET) -> Iterator[None]:
    """Keep what :func:`remember` computes until the outermost ``reading_once`` ends."""
    with _LOCK:
        if _STATE["depth"] == 0:
            _STATE.update(entries=collections.OrderedDict(), sizes={}, budget=budget)
        _STATE["depth"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _STATE["depth"] -= 1
            if _STATE["depth"] == 0:
                _STATE.update(entries=None, sizes=None)


def active() -> bool:
    return _STATE["entries"] is not None


def file_identity(path: str) -> tuple | None:
    """``(real path, size, mtime ns, inode, device)`` of a plain file, None for anything else
    (a file inside a package, a resolver's asset, a missing file): those are never kept."""
    if not path or path.endswith("]"):
        return None
    try:
        real = os.path.realpath(path)
        stat = os.stat(real)
    except OSError:
        return None
    return (real, stat.st_size, stat.st_mtime_ns, stat.st_ino, stat.st_dev)


def remember(key: tuple, compute: Callable[[], object], nbytes: Callable | None = None):
    """``compute()``, kept for ``key`` while a :func:`reading_once` is open (else computed
    each time). ``nbytes``: the size of a large result, kept within the budget (least recently
    used dropped first; one larger than the budget is not kept). What ``compute`` raises is
    raised and not kept."""
    with _LOCK:
        entries = _STATE["entries"]
        if entries is not None and key in entries:
            entries.move_to_end(key)
            return entries[key]
    value = compute()
    with _LOCK:
        entries, sizes = _STATE["entries"], _STATE["sizes"]
        if entries is None:
            return value
        size = nbytes(value) if nbytes is not None else 0
        if size > _STATE["budget"]:
            return value
        entries[key] = value
        if size:
            sizes[key] = size
            while sum(sizes.values()) > _STATE["budget"]:
                oldest = next(k for k in entries if k in sizes)
                del entries[oldest], sizes[oldest]
    return value
