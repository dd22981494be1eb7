"""Reads and writes at an offset of an open descriptor, on POSIX and Windows alike.

The pattern cache (``usdwear.cache.patterns``) reads and writes its entries' rows at offsets,
from several threads at once, on one descriptor per entry. Where the platform has
``os.pread``/``os.preadv``/``os.pwrite`` (Linux, macOS) they are used as they are: one call,
the descriptor's position untouched. Where it has not (Windows), each call takes the lock of
its descriptor, seeks and reads or writes, so two threads never interleave a seek and a read;
the bytes that come back are the same, the calls on one descriptor run one at a time.

Descriptors these functions serve must be opened with :data:`BINARY` (Windows opens them in
text mode otherwise, which turns ``\\r\\n`` into ``\\n`` and stops at a ``^Z`` byte) and used
only through them (the fallback moves the descriptor's position).
"""

from __future__ import annotations

import ctypes
import errno
import io
import os
import sys
import threading

#: ``O_BINARY`` where the platform has it (Windows), else 0: OR it into every ``os.open``
BINARY = getattr(os, "O_BINARY", 0)

#: the platform's own positional calls, None where it has none (read once, at import)
_PREAD = getattr(os, "pread", None)
_PREADV = getattr(os, "preadv", None)
_PWRITE = getattr(os, "pwrite", None)
#: errors of a file system that cannot reserve blocks (the writes then allocate them)
_NO_RESERVE = {errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS, errno.ENOTSUP}


def _linux_fallocate():
    """libc's ``fallocate`` (Linux): the system call itself. Not ``os.posix_fallocate``: glibc
    emulates that by writing a byte per block where the file system cannot reserve (NFS),
    which would cost a write per 4 KB of a 2 GB entry."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        function = libc.fallocate
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64]
    function.restype = ctypes.c_int
    return function


_FALLOCATE = _linux_fallocate()

_locks: dict[int, threading.Lock] = {}
_locks_lock = threading.Lock()


def _lock_of(fd: int) -> threading.Lock:
    """The lock of ``fd`` for the seek-then-read fallback (made on first use)."""
    with _locks_lock:
        lock = _locks.get(fd)
        if lock is None:
            lock = _locks[fd] = threading.Lock()
        return lock


def forget(fd: int) -> None:
    """Drop the fallback's lock of ``fd``: call it when ``fd`` is closed (a later descriptor
    with the same number gets a lock of its own)."""
    with _locks_lock:
        _locks.pop(fd, None)


def pread(fd: int, length: int, offset: int) -> bytes:
    """Up to ``length`` bytes of ``fd`` from ``offset`` (fewer at the end of the file)."""
    if _PREAD is not None:
        return _PREAD(fd, length, offset)
    with _lock_of(fd):
        os.lseek(fd, offset, os.SEEK_SET)
        return os.read(fd, length)


def pread_into(fd: int, buffer: memoryview, offset: int) -> int:
    """Read ``fd`` from ``offset`` into ``buffer``; return how many bytes came (0 at the end
    of the file; maybe fewer than asked for, like ``os.preadv``)."""
    if _PREADV is not None:
        return _PREADV(fd, [buffer], offset)
    with _lock_of(fd):
        os.lseek(fd, offset, os.SEEK_SET)
        with io.FileIO(fd, "rb", closefd=False) as stream:  # readinto: no copy of the rows
            return stream.readinto(buffer) or 0


def pwrite(fd: int, data, offset: int) -> int:
    """Write ``data`` (bytes or a buffer) to ``fd`` at ``offset``; return how many bytes were
    written (maybe fewer, like ``os.pwrite``)."""
    if _PWRITE is not None:
        return _PWRITE(fd, data, offset)
    with _lock_of(fd):
        os.lseek(fd, offset, os.SEEK_SET)
        return os.write(fd, data)


def reserve(fd: int, offset: int, length: int) -> None:
    """Reserve the blocks of ``[offset, offset + length)`` of ``fd`` before writing them
    (Linux ``fallocate``; elsewhere nothing: the writes allocate). The file grows to cover the
    range.

    Writes that extend a file make the file system allocate its blocks page by page (ext4's
    delayed allocation); into a reserved range they only copy: 1 GB written in 4 MB pieces took
    0.66 s of system time reserved against 1.90 s not (a fresh ext4 file here). A full disk
    raises ``OSError(ENOSPC)`` here, as the write would; a file system that cannot reserve
    (tmpfs before 3.5, some network ones) is left to allocate as it writes."""
    if _FALLOCATE is None or length <= 0:
        return
    if _FALLOCATE(fd, 0, offset, length) != 0:
        code = ctypes.get_errno()
        if code not in _NO_RESERVE:
            raise OSError(code, os.strerror(code))
