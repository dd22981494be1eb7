"""Reading an asset USD resolved: its bytes through Ar, wherever they live.

A resolved path may be a file (``/show/maps/usage.png``), a file inside a package
(``/show/set.usdz[maps/usage.png]``) or whatever a custom resolver makes of an identifier.
Only ``Ar.GetResolver().OpenAsset`` reads all three, so every input usdwear reads from an
asset path (usage maps; look files through :mod:`usdwear.schema.look_files`) is read here,
and its digest is the sha256 of the very bytes read.

Nothing here resolves against the current directory: a relative path is not a resolved
one (:func:`asset_problem` refuses it before anything opens it).
"""

from __future__ import annotations

import hashlib
import os
import posixpath
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from pxr import Ar

from usdwear.errors import AssetError

#: largest asset read (bytes): a 16384^2 RGBA float EXR, stored uncompressed
MAX_ASSET_BYTES = 4 << 30

#: what a path that is not a regular file is, by the type letter of ``stat.filemode``
_FILE_KINDS = dict(
    d="a directory", p="a FIFO", c="a character device", b="a block device", s="a socket"
)


@dataclass(frozen=True)
class AssetBytes:
    """The bytes of one resolved asset and their sha256 hex digest."""

    resolved: str
    data: bytes
    digest: str


def outer_file(resolved: str) -> str | None:
    """The file on disk holding ``resolved`` (the outermost package of a package-relative
    path), or None when it is no absolute file path (a custom resolver's URI)."""
    path = str(resolved)
    if Ar.IsPackageRelativePath(path):
        path = Ar.SplitPackageRelativePathOuter(path)[0]
        while Ar.IsPackageRelativePath(path):
            path = Ar.SplitPackageRelativePathOuter(path)[0]
    return path if os.path.isabs(path) else None


def exists(resolved: str) -> bool:
    """Whether ``resolved`` names an asset that is there (a file, or a file in a package)."""
    return bool(resolved) and asset_problem(resolved) is None


def beside(resolved: str, relative: str) -> str:
    """``relative`` (a path written in the asset ``resolved``, e.g. a texture a ``.mtlx``
    document names) anchored to ``resolved``'s folder, inside its package if it is in one."""
    if os.path.isabs(relative) or _is_uri(relative):
        return relative
    if _is_uri(resolved):  # scheme://host/path: posix joins keep the "//"
        head, _, tail = resolved.rpartition("/")
        return f"{head}/{posixpath.normpath(relative)}" if head else relative
    if Ar.IsPackageRelativePath(resolved):
        outer, inner = Ar.SplitPackageRelativePathInner(resolved)
        joined = posixpath.normpath(posixpath.join(posixpath.dirname(inner), relative))
        return Ar.JoinPackageRelativePath(outer, joined)
    return os.path.normpath(os.path.join(os.path.dirname(resolved), relative))


def _is_uri(path: str) -> bool:
    # `scheme:` of two letters at least (not a drive letter)
    head, colon, _ = path.partition(":")
    return bool(colon) and len(head) > 1 and head[0].isalpha() and "/" not in head


def asset_problem(resolved: str, *, max_bytes: int = MAX_ASSET_BYTES) -> str | None:
    """Why ``resolved`` cannot be read (``"file not found"``, ``"not a regular file (a
    FIFO)"``, ...), or None. Checked with ``os.stat`` on the file holding it before anything
    opens it: opening a FIFO blocks until a writer comes, and ``/dev/zero`` never ends. A
    relative path is no resolved path: it names no file (it would be read against the
    current directory)."""
    path = str(resolved)
    if not path:
        return "does not resolve"
    outer = outer_file(path)
    if outer is None:
        return None if _is_uri(path) else "does not resolve (a relative path anchors nowhere)"
    try:
        info = os.stat(outer)
    except FileNotFoundError:
        return "file not found"
    except OSError as error:
        return f"cannot look at the file ({error.strerror or error})"
    if not stat.S_ISREG(info.st_mode):
        kind = _FILE_KINDS.get(stat.filemode(info.st_mode)[0], "unknown")
        return f"not a regular file ({kind})"
    if outer == path and info.st_size > max_bytes:
        return f"{info.st_size} bytes, more than the {max_bytes} read at most"
    if outer == path and not info.st_size:
        return "file is empty"
    if outer != path and not Ar.GetResolver().Resolve(path):
        return f"not in the package {os.path.basename(outer)}"
    return None


#: how :func:`asset_problem` begins when there is no asset at all (not: one of a wrong kind)
MISSING = ("file not found", "does not resolve", "not in the package")


def is_missing(problem: str | None) -> bool:
    """True for an :func:`asset_problem` that says nothing is there."""
    return bool(problem) and problem.startswith(MISSING)


def _open(resolved: str, max_bytes: int):
    """``(ArAsset, size)`` of ``resolved`` opened through the resolver, after
    :func:`asset_problem`'s checks; AssetError when it cannot be opened or is too big."""
    problem = asset_problem(resolved, max_bytes=max_bytes)
    if problem:
        raise AssetError(problem)
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(str(resolved)))
    if asset is None:
        raise AssetError("the resolver cannot open it")
    size = asset.GetSize()
    if size > max_bytes:
        raise AssetError(f"{size} bytes, more than the {max_bytes} read at most")
    return asset, size


def read_asset(resolved: str, *, max_bytes: int = MAX_ASSET_BYTES) -> AssetBytes:
    """The bytes of ``resolved`` read through ``Ar.GetResolver().OpenAsset``.

    Raises AssetError with :func:`asset_problem`'s reason, or when the resolver cannot open
    or read it, or it holds more than ``max_bytes`` or nothing."""
    asset, size = _open(resolved, max_bytes)
    if not size:
        raise AssetError("file is empty")
    data = bytes(asset.GetBuffer())
    if len(data) != size:
        raise AssetError(f"read {len(data)} of its {size} bytes")
    return AssetBytes(str(resolved), data, hashlib.sha256(data).hexdigest())


#: bytes hashed per read in :func:`asset_digest` (memory stays flat)
DIGEST_CHUNK = 8 << 20


def asset_digest(resolved: str, *, max_bytes: int = MAX_ASSET_BYTES) -> str:
    """sha256 hex of the bytes ``OpenAsset(resolved)`` reads, in chunks (the whole asset is
    never in memory); AssetError as :func:`read_asset`."""
    asset, size = _open(resolved, max_bytes)
    digest = hashlib.sha256()
    for offset in range(0, size, DIGEST_CHUNK):
        chunk = asset.Read(min(DIGEST_CHUNK, size - offset), offset)
        if not chunk:
            raise AssetError(f"read {offset} of its {size} bytes")
        digest.update(chunk)
    return digest.hexdigest()


def fingerprint(resolved: str) -> tuple[int, int, int] | None:
    """(mtime ns, size, inode) of the file holding ``resolved`` (the package of a packaged
    asset), None if there is none or it cannot be stat'ed: what "changed on disk" compares."""
    outer = outer_file(resolved) if resolved else None
    if outer is None:
        return None
    try:
        info = os.stat(outer)
    except OSError:
        return None
    return info.st_mtime_ns, info.st_size, info.st_ino


@contextmanager
def local_file(data: bytes, suffix: str = "") -> Iterator[str]:
    """A path to a private file holding ``data``, removed on exit: for decoders that read only
    from a path (the OpenImageIO Python binding offers no IOProxy). On Linux an anonymous
    memory file (``memfd_create``: never on disk); elsewhere a temp file named ``*suffix``."""
    if sys.platform.startswith("linux") and hasattr(os, "memfd_create"):
        fd = os.memfd_create("usdwear-asset", os.MFD_CLOEXEC)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            del data, view  # the caller may drop its bytes now
            yield f"/proc/self/fd/{fd}"
        finally:
            os.close(fd)
        return
    handle, path = tempfile.mkstemp(prefix="usdwear-asset-", suffix=suffix)
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        del data
        yield path
    finally:
        os.unlink(path)
