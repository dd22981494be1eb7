"""Whole-file advisory locks on an open descriptor, on POSIX and Windows alike.

The locks go through ``portalocker``: ``flock`` on Linux and macOS, so a lock belongs to one
open of the file (two opens of one lock file exclude each other, inside one process as between
two) and ends when that descriptor is closed or the process dies; ``LockFileEx`` on Windows
(shared locks need its ``pywin32``, the ``portalocker[win32]`` extra usdwear depends on).

Lock files are opened with :data:`OPEN_FLAGS`: ``O_NOFOLLOW`` and ``O_CLOEXEC`` where the
platform has them (Windows has no ``O_NOFOLLOW``: there a planted link is not refused).
"""

from __future__ import annotations

import os
import sys

import portalocker

#: open flags of a lock file: created if missing, never through a symbolic link
OPEN_FLAGS = os.O_WRONLY | os.O_CREAT
for _name in ("O_NOFOLLOW", "O_CLOEXEC", "O_BINARY", "O_NOINHERIT"):  # the last two: Windows
    OPEN_FLAGS |= getattr(os, _name, 0)
del _name

_EXCLUSIVE = portalocker.LockFlags.EXCLUSIVE
_SHARED = portalocker.LockFlags.SHARED
_NOW = portalocker.LockFlags.NON_BLOCKING
#: LockFileEx cannot turn a shared lock exclusive in place; flock can
_CONVERTS_IN_PLACE = sys.platform != "win32"


def _take(fd: int, flags: portalocker.LockFlags) -> bool:
    """Lock ``fd``; False if ``flags`` has NON_BLOCKING and another holder has it. Any other
    failure is raised as the OSError the platform gave (as ``fcntl.flock`` would)."""
    try:
        portalocker.lock(fd, flags)
    except portalocker.AlreadyLocked:
        return False
    except portalocker.LockException as error:
        if isinstance(error.__cause__, OSError):
            raise error.__cause__ from None
        raise OSError(str(error)) from error
    return True


def lock_exclusive(fd: int) -> None:
    """Wait for the exclusive lock of ``fd``."""
    _take(fd, _EXCLUSIVE)


def try_lock_exclusive(fd: int) -> bool:
    """Take the exclusive lock of ``fd`` if nobody else holds the file: True if taken."""
    return _take(fd, _EXCLUSIVE | _NOW)


def lock_shared(fd: int) -> None:
    """Wait for a shared lock of ``fd`` (only an exclusive holder makes it wait)."""
    _take(fd, _SHARED)


def try_upgrade(fd: int) -> bool:
    """Turn the shared lock of ``fd`` exclusive without waiting: True if taken.

    When it fails the shared lock may be gone (``flock`` on Linux drops it before it tries;
    on Windows it is released first), so call it only when the holder writes no more."""
    if not _CONVERTS_IN_PLACE:
        portalocker.unlock(fd)
    return _take(fd, _EXCLUSIVE | _NOW)


def release(fd: int) -> None:
    """Unlock ``fd`` and close it (a closed descriptor's flock is gone on POSIX; Windows asks
    for the unlock before the close)."""
    try:
        if not _CONVERTS_IN_PLACE:
            portalocker.unlock(fd)
    except portalocker.LockException:
        pass  # not locked (a lock that was never taken, a failed upgrade): the close is enough
    finally:
        os.close(fd)
