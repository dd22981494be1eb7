"""Atomic file replacement: a file under its final name is always complete.

Every writer in usdwear (overlay layers, bake and pattern caches, reports) goes through
:func:`replacing`: the content is written to a temp file in the target's folder (``os.replace``
must not cross file systems) and renamed over the target only when writing succeeded. On any
failure, including ``KeyboardInterrupt``, the temp file is removed and an older target stays
intact. (``usdwear.textures`` names its temp files itself, so OpenImageIO sees the extension.)
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path: str | os.PathLike, *, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temp path beside ``path``; on success it is renamed to ``path``.

    ``suffix`` lets a writer that picks its format from the extension (``Sdf.Layer.Export``)
    see the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(handle)
    temporary = Path(temporary)
    try:
        yield temporary
        # mkstemp makes the file private (0600): give it the mode of the file it replaces, or
        # what a plain open() would (0666 less the umask), so the farm and other users can read
        os.chmod(temporary, _mode_for(path))
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def _current_umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it: put it straight back
    os.umask(mask)
    return mask


#: the process umask, read once (reading it is not thread-safe)
_UMASK = _current_umask()


def _mode_for(path: Path) -> int:
    """Permission bits for a file written to ``path``: an existing file's, else the default."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~_UMASK


#: a temp file of :func:`replacing` older than this was left by a killed writer (a 4096^2
#: pattern entry, the slowest writer, takes about a minute)
STALE_TEMP_SECONDS = 6 * 3600


def remove_stale_temp_files(folder: str | os.PathLike, *, max_age: float = STALE_TEMP_SECONDS):
    """Delete temp files :func:`replacing` left in ``folder`` (``.<name>.<random><suffix>``,
    suffix ``.tmp``) that are older than ``max_age`` seconds; return how many.

    A shared cache on a farm has no single owner to clean up after a killed job: the age keeps
    every writer still at work safe.
    """
    import time

    now = time.time()
    removed = 0
    try:
        candidates = [p for p in Path(folder).iterdir() if p.name.startswith(".")]
    except OSError:
        return 0
    for path in candidates:
        if not path.name.endswith(".tmp") or path.is_symlink():
            continue
        try:
            if path.is_file() and now - path.stat().st_mtime > max_age:
                path.unlink()
                removed += 1
        except OSError:
            pass  # another process removed it first, or it is not ours to remove
    return removed
