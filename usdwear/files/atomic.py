"""Atomic file replacement: a file under its final name is always complete.

Every writer in usdwear (overlay layers, bake and pattern caches, reports) goes through
:func:`replacing`: the content is written to a temp file in the target's folder (``os.replace``
must not cross file systems) and renamed over the target only when writing succeeded. On any
failure, including ``KeyboardInterrupt``, the temp file is removed and an older target stays
intact. (``usdwear.files.textures`` names its temp files itself, so OpenImageIO sees the extension.)
A writer checks its temp file is complete (:func:`fsync_file`, then a size or a decode) before
the rename: a full disk must fail the write, never leave a broken file under the final name.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import stat
import sys
import tempfile
import time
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


#: how :func:`fsync_file` opens a file: read-only and never through a final symbolic link on
#: POSIX; for writing (nothing created or cut) on Windows, whose ``FlushFileBuffers`` needs
#: write access and which has no ``O_NOFOLLOW`` (there a planted link is followed)
FSYNC_FLAGS = (
    os.O_WRONLY | getattr(os, "O_BINARY", 0)
    if sys.platform == "win32"
    else os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0)
)


def fsync_file(path: str | os.PathLike) -> None:
    """Flush ``path``'s data to its device (OSError if it cannot: ``ENOSPC``, ``EIO``)."""
    handle = os.open(path, FSYNC_FLAGS)
    try:
        os.fsync(handle)
    finally:
        os.close(handle)


def write_bytes_synced(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` (a temp file), flush and fsync it, and check its size."""
    with open(path, "wb") as stream:
        stream.write(data)
        stream.flush()
        os.fsync(stream.fileno())
    if os.stat(path).st_size != len(data):
        raise OSError(errno.EIO, "written short", str(path))


def free_bytes(folder: str | os.PathLike) -> int | None:
    """Bytes an unprivileged writer may still use on ``folder``'s device, None if unknown
    (``statvfs`` on POSIX; ``shutil.disk_usage``, the caller's free bytes, where it has none:
    Windows)."""
    try:
        if not hasattr(os, "statvfs"):
            return shutil.disk_usage(folder).free
        info = os.statvfs(folder)
    except OSError:
        return None
    return info.f_bavail * info.f_frsize


def free_space(folder: str | os.PathLike) -> str:
    """``<N> bytes free there`` of ``folder``'s device, for a message on a short write (or
    that the free space is unknown)."""
    free = free_bytes(folder)
    return f"{free} bytes free there" if free is not None else "free space there unknown"


#: Windows' ERROR_SHARING_VIOLATION and ERROR_LOCK_VIOLATION: a file open elsewhere, which
#: Python raises as a PermissionError (EACCES) though no permission is missing
_WINDOWS_IN_USE = {32, 33}


def os_error_reason(error: OSError, folder: str | os.PathLike | None = None) -> str:
    """One line for a failed write: what happened and what to do (no errno numbers)."""
    where = f" in {os.path.abspath(folder)}" if folder is not None else ""
    if getattr(error, "winerror", None) in _WINDOWS_IN_USE:
        return (
            f"a file{where} is open in another program, and Windows renames and deletes no "
            "open file: close it (a viewer, a DCC, another usdwear run) and run again"
        )
    if error.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left{where}: free space there (or write elsewhere) and run again"
    if error.errno in (errno.EPERM, errno.EACCES, errno.EROFS):
        return (
            f"not allowed to write{where} (read-only, immutable or not yours): check its "
            "permissions and attributes (lsattr), or write elsewhere"
        )
    if error.errno == errno.ENAMETOOLONG:
        return "a file name would be too long for the file system: use a shorter stage name"
    return error.strerror or str(error) or type(error).__name__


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


def remove_stale_temp_files(
    folder: str | os.PathLike, *, entries: re.Pattern, max_age: float = STALE_TEMP_SECONDS
) -> int:
    """Delete temp files :func:`replacing` left in ``folder`` for targets whose name matches
    ``entries`` (``.<target>.<random>.tmp``) and that are older than ``max_age`` seconds;
    return how many.

    A shared cache on a farm has no single owner to clean up after a killed job: the age keeps
    every writer still at work safe. Only regular files of exactly that shape are touched (a
    user's own hidden ``*.tmp`` files in a folder named as the cache stay), never through a
    symbolic link, and ``folder`` itself is not followed if it is a link.
    """
    now = time.time()
    removed = 0
    try:
        if os.path.islink(folder):
            return 0
        names = os.listdir(folder)
    except OSError:
        return 0
    for name in names:
        shape = _TEMP_NAME.fullmatch(name)
        if not shape or not entries.fullmatch(shape.group("target")):
            continue
        path = Path(folder) / name
        try:
            info = os.lstat(path)
            if stat.S_ISREG(info.st_mode) and now - info.st_mtime > max_age:
                path.unlink()
                removed += 1
        except OSError:
            pass  # another process removed it first, or it is not ours to remove
    return removed


#: a temp name of :func:`replacing` with its default suffix (``tempfile`` draws 8 characters)
_TEMP_NAME = re.compile(r"\.(?P<target>.+)\.[a-z0-9_]{8}\.tmp")
