"""The edit lock of one layer file: ``apply`` and ``traffic`` read, edit and save a layer in
place, so two of them at once on one layer would each save their own edit over the other's.

Under the lock (exclusive, on ``.<layer name>.lock`` beside the layer, through
:mod:`usdwear.files.file_lock` as :func:`usdwear.output.folder.overlay_lock`) one run at a
time re-reads the layer from disk, edits it and renames the new file into place; the next
waits, then re-reads the layer with that edit in it. The lock file stays (deleting a locked
file lets a waiting run lock a different inode); the lock itself ends with the process that
holds it, so a killed run never leaves a layer locked.

A run waits at most ``USDWEAR_LOCK_WAIT`` seconds (default :data:`DEFAULT_WAIT`) and then
fails with :class:`usdwear.errors.LayerBusyError`, having written nothing.
"""

from __future__ import annotations

import errno
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from usdwear.errors import LayerBusyError, StorageError
from usdwear.files import file_lock
from usdwear.files.atomic import os_error_reason

#: seconds a run waits for another run's lock of the same layer before it gives up
DEFAULT_WAIT = 600.0
WAIT_VARIABLE = "USDWEAR_LOCK_WAIT"
_POLL = 0.05


def lock_path(layer: str | os.PathLike) -> Path:
    """``<folder>/.<layer name>.lock`` beside ``layer`` (its real path: a link to the layer and
    the layer itself share one lock)."""
    real = Path(os.path.realpath(layer))
    return real.parent / f".{real.name}.lock"


def wait_limit() -> float:
    """Seconds to wait for the lock: ``USDWEAR_LOCK_WAIT`` if it is a number >= 0."""
    text = os.environ.get(WAIT_VARIABLE, "")
    try:
        value = float(text)
    except ValueError:
        return DEFAULT_WAIT
    return value if value >= 0 and value == value else DEFAULT_WAIT


@contextmanager
def layer_lock(layer: str | os.PathLike, command: str) -> Iterator[None]:
    """Hold the edit lock of ``layer`` (a file that may not exist yet) for the block.

    ``command`` names the run in the error (``apply``, ``traffic``). Raises LayerBusyError
    after :func:`wait_limit` seconds, StorageError if the lock file cannot be made (a read-only
    folder: the layer could not be saved there either)."""
    path = lock_path(layer)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)  # apply -o into a new folder
        fd = os.open(path, file_lock.OPEN_FLAGS, 0o666)
    except OSError as error:
        if error.errno in (errno.ELOOP, errno.EMLINK):
            reason = "it is a symbolic link: delete it"
        else:
            reason = os_error_reason(error, path.parent)
        raise StorageError(
            f"{layer}: its edit lock {path.name} cannot be made ({reason})"
        ) from None
    try:
        limit = wait_limit()
        deadline = time.monotonic() + limit
        while not file_lock.try_lock_exclusive(fd):
            if time.monotonic() >= deadline:
                raise LayerBusyError(
                    f"{layer}: another usdwear run has been editing it for over "
                    f"{limit:g} s (it holds {path.name}); {command} wrote nothing: run "
                    f"again when that run is done (or set {WAIT_VARIABLE} to wait longer)"
                ) from None
            time.sleep(_POLL)
        yield
    finally:
        file_lock.release(fd)
