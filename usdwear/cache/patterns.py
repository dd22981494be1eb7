"""On-disk store of story-independent wear patterns (``PatternCache``), beside the bake cache.

Patterns (3D noise, materials, filtered geometry masks) depend only on the baked maps and the
wear parameters with their look, never on usage: computing them is most of the cost of a mesh's
first story, so a story change must load them instead (DESIGN: a story change in about a second
per mesh). An entry also records the look it was made with (in its footer).

An entry is one file: the raw arrays, then a JSON footer describing the PatternCache tree and
where each array lies, then a 16-byte trailer (footer length, magic). Nothing is unpickled, so
a store shared on a farm (``$USDWEAR_CACHE``) can never run code from a file someone else wrote.
Arrays stay on disk: :func:`precompute_patterns` writes its row blocks straight into the file
and a loaded entry reads rows at their offsets when the story step asks for them
(``usdwear.files.positional``: ``os.pread`` on POSIX, a seek and a read under the descriptor's
lock on Windows; no memory mapping, whose resident pages would count as the process's memory),
so a 4096^2 mesh never holds its ~1.8 GB of patterns. Writes are atomic renames (a reader keeps
the file it opened). Windows renames and deletes no file that is open: there the writer closes
its entry before the rename and reads it back by its path, a damaged entry is closed before it
is removed, and a run that finds another process's entry of the same key in the way of its
rename uses that entry (same key, same rows).
Every array carries a CRC-32 per chunk of rows (the story step's row block) in the footer; a
loaded entry checks its shapes and dtypes at once and each chunk as it is read, so an entry is
read once, not twice. A truncated or foreign entry is recomputed on load; a zero-filled (a
crash before the data reached the disk) or bit-flipped chunk raises
:class:`PatternEntryError` when read and removes the entry (``process`` then recomputes the
mesh's patterns and derives its story again): damaged data is never used. Rows read back are
bit-identical to computed ones, so outputs do not depend on whether the store hit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import struct
import sys
import weakref
import zlib
from dataclasses import asdict
from pathlib import Path

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.code_version import PATTERN_CODE, code_digest
from usdwear.errors import UsdwearError
from usdwear.files import positional
from usdwear.files.atomic import replacing
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.kernels.ops import SlopeWarp
from usdwear.look import part_types
from usdwear.materials import MaterialSample
from usdwear.wear.layers.dirt import DirtPatterns
from usdwear.wear.layers.dust import DustPatterns
from usdwear.wear.layers.edge import EdgePatterns
from usdwear.wear.layers.scratches import ScratchPatterns
from usdwear.wear.layers.walk import WalkPatterns
from usdwear.wear.parameters import WearParameters
from usdwear.wear.patterns import PatternCache
from usdwear.wear.stack import precompute_patterns
from usdwear.wear.texels import rows_per_block

log = logging.getLogger(__name__)

_SUFFIX = ".patterns.bin"
#: the entry file layout's version (trailer magic); what the arrays hold is in the key
_MAGIC = b"USDWPAT1"
_TRAILER = 16
_ALIGN = 64
#: the only array dtypes an entry may hold
_DTYPES = {"<f4", "<f2", "<i4", "|b1"}
#: whether the platform renames and deletes a file that is open (not Windows)
RENAMES_OPEN_FILES = sys.platform != "win32"


class PatternEntryError(UsdwearError):
    """A pattern cache entry could not be read while a story used it: damaged (a row chunk
    does not match its checksum: the entry is then removed, so the next load recomputes),
    removed or replaced under a running process, or a network file system error."""


def _chunk_rows(shape: tuple) -> int:
    """Rows per checksummed chunk: the story step's row block (``BLOCK_TEXELS`` texels), so
    the reads it makes are whole chunks."""
    return rows_per_block(shape[1] if len(shape) > 1 else 1)


class StoredArray:
    """One array of a pattern entry, on disk: ``a[rows]`` reads those rows (a new array),
    ``a[rows] = block`` writes them; ``np.asarray(a)`` reads it whole.

    Parameters
    ----------
    handle : _Handle
        The open entry file (shared by its arrays; closed when the last one goes).
    offset : int
        Byte offset of row 0; rows are C-contiguous, ``shape[1:]`` items each.
    shape : tuple of int
    dtype : numpy dtype (little-endian float32/float16/int32 or bool)
    """

    def __init__(self, handle, offset: int, shape: tuple, dtype, checksums=None):
        self._handle = handle
        self.offset = int(offset)
        self.shape = tuple(int(d) for d in shape)
        self.dtype = np.dtype(dtype)
        self.ndim = len(self.shape)
        self._row_items = int(np.prod(self.shape[1:], dtype=np.int64))
        self.nbytes = self.shape[0] * self._row_items * self.dtype.itemsize
        self.chunk_rows = _chunk_rows(self.shape)
        #: CRC-32 of each chunk of :attr:`chunk_rows` rows; None while being written
        self.checksums = None if checksums is None else [int(c) for c in checksums]

    def __len__(self) -> int:
        return self.shape[0]

    def _rows(self, index) -> tuple[int, int]:
        if not isinstance(index, slice):
            raise TypeError("a StoredArray is read by row slices: use np.asarray() for others")
        first, last, step = index.indices(self.shape[0])
        if step != 1:
            raise TypeError("a StoredArray is read by contiguous row slices")
        return first, max(first, last)

    def _read(self, first: int, last: int) -> bytearray:
        """The bytes of rows ``[first, last)`` as stored (no checking)."""
        row_bytes = self._row_items * self.dtype.itemsize
        size = (last - first) * row_bytes
        buffer = bytearray(size)
        view = memoryview(buffer)
        done = 0
        while done < size:  # pread may return less than asked for
            try:
                got = positional.pread_into(
                    self._handle.fd, view[done:], self.offset + first * row_bytes + done
                )
            except OSError as error:
                raise PatternEntryError(
                    f"{self._handle.path}: pattern cache entry unreadable ({error}); "
                    "run again (it is recomputed if it is gone)"
                ) from error
            if got <= 0:
                raise PatternEntryError(
                    f"{self._handle.path}: pattern cache entry truncated while in use; run again"
                )
            done += got
        return buffer

    def __getitem__(self, index) -> np.ndarray:
        if not isinstance(index, slice):
            return np.asarray(self)[index]
        first, last = self._rows(index)
        rows = self.shape[1:]
        if self.checksums is None or first == last:
            buffer = self._read(first, last)
            return np.frombuffer(buffer, dtype=self.dtype).reshape((last - first,) + rows)
        # whole chunks, each checked against its checksum as it comes off the disk
        step = self.chunk_rows
        start, stop = first // step * step, min(self.shape[0], -(-last // step) * step)
        buffer = self._read(start, stop)
        chunk_bytes = step * self._row_items * self.dtype.itemsize
        view = memoryview(buffer)
        for k, at in enumerate(range(0, len(buffer), chunk_bytes)):
            chunk = start // step + k
            if zlib.crc32(view[at : at + chunk_bytes]) != self.checksums[chunk]:
                gone = self._handle.discard()
                raise PatternEntryError(
                    f"{self._handle.path}: pattern cache entry damaged (rows "
                    f"{chunk * step}-{min(self.shape[0], (chunk + 1) * step) - 1} do not match "
                    "their checksum): "
                    + ("removed, it is recomputed" if gone else "delete it; it is recomputed")
                )
        whole = np.frombuffer(buffer, dtype=self.dtype).reshape((stop - start,) + rows)
        return whole[first - start : last - start]

    def __setitem__(self, index, value) -> None:
        first, last = self._rows(index)
        block = np.ascontiguousarray(
            np.broadcast_to(np.asarray(value, dtype=self.dtype), (last - first,) + self.shape[1:])
        )
        row_bytes = self._row_items * self.dtype.itemsize
        data = memoryview(block.reshape(-1).view(np.uint8))
        done = 0
        while done < len(data):
            at = self.offset + first * row_bytes + done
            done += positional.pwrite(self._handle.fd, data[done:], at)

    def __array__(self, dtype=None, copy=None):
        whole = self[:]
        return whole if dtype is None else whole.astype(dtype)

    def chunk_checksums(self) -> list[int]:
        """CRC-32 of each chunk of :attr:`chunk_rows` rows as stored now (for the footer)."""
        out = []
        for first in range(0, self.shape[0], self.chunk_rows):
            last = min(self.shape[0], first + self.chunk_rows)
            out.append(zlib.crc32(self._read(first, last)))
        return out


def _close_descriptor(fd: int) -> None:
    positional.forget(fd)  # first: a descriptor opened after the close gets a lock of its own
    os.close(fd)


class _Handle:
    """An open entry file; closed when no StoredArray refers to it any more."""

    def __init__(self, path: Path, flags: int):
        self.path = path
        self.fd = os.open(path, flags | positional.BINARY)
        self._close = weakref.finalize(self, _close_descriptor, self.fd)

    def close(self) -> None:
        """Close now (a failed write: do not hold a deleted temp file's space until the
        exception is gone); arrays still referring to it then fail instead of reading."""
        self._close()
        self.fd = -1

    def discard(self) -> bool:
        """Remove the damaged entry this handle reads, if the path still names this file (a
        fresh entry another process put there meanwhile stays); True if it is gone."""
        try:
            mine, there = os.fstat(self.fd), os.stat(self.path)
        except FileNotFoundError:
            return True  # another reader removed it first
        except OSError as error:
            log.warning("%s: damaged pattern cache entry not removed (%s)", self.path, error)
            return False
        if (mine.st_dev, mine.st_ino) != (there.st_dev, there.st_ino):
            return True  # already replaced by a fresh entry
        if not RENAMES_OPEN_FILES:
            self.close()  # Windows deletes no open file (the entry is damaged: nothing reads on)
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            return True
        except OSError as error:
            log.warning("%s: damaged pattern cache entry not removed (%s)", self.path, error)
            return False
        log.warning("%s: damaged pattern cache entry removed", self.path)
        return True


class _EntryWriter:
    """Lays arrays out in a new entry file (``allocate``) and writes the footer (``finish``)."""

    def __init__(self, path: Path):
        self.handle = _Handle(path, os.O_RDWR)
        self.allocated: dict[int, StoredArray] = {}  # id -> array (kept alive, ids stay unique)
        self.end = 0

    def allocate(self, name: str, shape: tuple, dtype) -> StoredArray:
        dtype = np.dtype(dtype).newbyteorder("<") if np.dtype(dtype).itemsize > 1 else dtype
        array = StoredArray(self.handle, self.end, shape, dtype)
        self.allocated[id(array)] = array
        size = -(-array.nbytes // _ALIGN) * _ALIGN
        positional.reserve(self.handle.fd, self.end, size)  # blocks now, writes only copy
        self.end += size
        return array

    def finish(self, structure: dict, arrays: dict[str, StoredArray]) -> None:
        """Write the footer: ``structure`` plus where each of ``arrays`` (name -> an array
        :meth:`allocate` made) lies, with its checksum."""
        layout = {}
        for name, array in arrays.items():
            if self.allocated.get(id(array)) is not array:
                raise ValueError(f"{name}: not an array of this entry")
            layout[name] = {
                "offset": array.offset,
                "shape": list(array.shape),
                "dtype": array.dtype.str,
                "chunk_rows": array.chunk_rows,
                "crc32": array.chunk_checksums(),
            }
        structure = dict(structure, arrays=layout)
        footer = json.dumps(structure).encode()
        trailer = struct.pack("<Q", len(footer)) + _MAGIC
        data = memoryview(footer + trailer)
        done = 0
        while done < len(data):
            done += positional.pwrite(self.handle.fd, data[done:], self.end + done)
        os.ftruncate(self.handle.fd, self.end + len(footer) + len(trailer))


def pattern_key(bake_key: str, params: WearParameters) -> str:
    """sha256 hex of what :func:`precompute_patterns` reads: the bake, every parameter and
    every field of the look (canonical JSON, keys sorted), the entry layout (``_MAGIC``) and
    the digest of the code that computes patterns (``usdwear.code_version.PATTERN_CODE``).

    The key is made of values, not of version numbers: a changed look value is a new entry,
    and so is an edited filter.
    """
    inputs = {
        "layout": _MAGIC.decode(),
        "code": code_digest(PATTERN_CODE),
        "bake": bake_key,
        "parameters": asdict(params),
    }
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


#: the only classes an entry may describe (the patterns and the look they were made with):
#: nothing else is ever constructed on load
_KNOWN_TYPES = {
    cls.__name__: cls
    for cls in (
        PatternCache,
        MaterialSample,
        SlopeWarp,
        EdgePatterns,
        WalkPatterns,
        ScratchPatterns,
        DirtPatterns,
        DustPatterns,
        *part_types(),
    )
}


def _flatten(value, name: str, arrays: dict) -> object:
    """JSON description of ``value``; its arrays go into ``arrays`` under dotted names."""
    if isinstance(value, (np.ndarray, StoredArray)):
        arrays[name] = value
        return {"array": name}
    if dataclasses.is_dataclass(value):
        return {
            "type": type(value).__name__,
            "fields": {
                f.name: _flatten(getattr(value, f.name), f"{name}.{f.name}", arrays)
                for f in dataclasses.fields(value)
            },
        }
    if isinstance(value, dict):
        return {"dict": {k: _flatten(v, f"{name}.{k}", arrays) for k, v in value.items()}}
    if isinstance(value, tuple):
        return {"tuple": [_flatten(v, f"{name}.{i}", arrays) for i, v in enumerate(value)]}
    if value is None or isinstance(value, (bool, int, float, str)):
        return {"value": value}
    if isinstance(value, (np.generic,)):
        return {"value": value.item()}
    raise TypeError(f"cannot store {type(value).__name__} at {name}")


def _rebuild(description, arrays, types: dict[str, type]):
    if "array" in description:
        return arrays[description["array"]]
    if "type" in description:
        cls = types[description["type"]]  # KeyError: not a class we store
        return cls(**{k: _rebuild(v, arrays, types) for k, v in description["fields"].items()})
    if "dict" in description:
        return {k: _rebuild(v, arrays, types) for k, v in description["dict"].items()}
    if "tuple" in description:
        return tuple(_rebuild(v, arrays, types) for v in description["tuple"])
    return description["value"]


class PatternStore:
    """A folder of :class:`PatternCache` entries (``<key>.patterns.bin``) keyed by
    :func:`pattern_key`."""

    def __init__(self, directory):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path_for(self, key: str) -> Path:
        return self.directory / f"{key}{_SUFFIX}"

    def load(self, key: str) -> PatternCache | None:
        """The entry of ``key``, checked; None if there is none or it is unusable."""
        path = self.path_for(key)
        if not path.exists():
            return None
        try:
            return _read_entry(_Handle(path, os.O_RDONLY), key)
        except Exception as error:  # unreadable entries are recomputed, never trusted
            log.warning("pattern cache entry %s is unusable (%s): computing again", path, error)
            return None

    def _write(self, key: str, make) -> _Handle | None:
        """Write a new entry of ``key`` atomically; return the descriptor that wrote it, or
        None where the platform renames no open file (Windows): the entry was closed before
        its rename (or another process's entry of ``key`` was in its way), read it by its path.

        ``make(allocate)`` returns the PatternCache, every array made with ``allocate(name,
        shape, dtype)`` (so it lies in the entry); a failure closes the temp file at once.
        """
        written = False
        try:
            with replacing(self.path_for(key)) as temporary:
                writer = _EntryWriter(temporary)
                try:
                    arrays: dict = {}
                    patterns = _flatten(make(writer.allocate), "p", arrays)
                    writer.finish({"key": key, "patterns": patterns}, arrays)
                except BaseException:
                    writer.handle.close()
                    raise
                written = True
                if not RENAMES_OPEN_FILES:
                    writer.handle.close()
        except PermissionError:
            # Windows: another process reads its entry of this key, so ours cannot replace it
            if RENAMES_OPEN_FILES or not written or not self.path_for(key).exists():
                raise
            return None
        return writer.handle if RENAMES_OPEN_FILES else None

    def store(self, key: str, patterns: PatternCache) -> Path:
        """Write computed ``patterns`` (in memory or another entry's) under ``key``."""

        def copy(allocate):
            values: dict = {}
            description = _flatten(patterns, "p", values)
            stored = {}
            for name, value in values.items():
                stored[name] = allocate(name, value.shape, value.dtype)
                stored[name][:] = np.asarray(value)
            return _rebuild(description, stored, _KNOWN_TYPES)

        handle = self._write(key, copy)
        if handle is not None:
            handle.close()
        return self.path_for(key)

    def get_or_compute(
        self,
        maps: BakedMaps,
        params: WearParameters,
        bake_key: str,
        *,
        block_rows=None,
        fresh: bool = False,
        workers: int = DEFAULT_WORKERS,
    ) -> tuple[PatternCache, bool]:
        """``(patterns, hit)``: the stored patterns of these inputs, computed on a miss
        (straight into a new entry, block by block, on ``workers`` noise threads) and read back
        from it. ``fresh``: compute (and replace the entry) even if one loads, e.g. after its
        rows proved damaged."""
        key = pattern_key(bake_key, params)
        patterns = None if fresh else self.load(key)
        if patterns is not None:
            return patterns, True
        handle = self._write(
            key,
            lambda allocate: precompute_patterns(
                maps, params, block_rows=block_rows, allocate=allocate, workers=workers
            ),
        )
        # read back through the descriptor that wrote it: the entry stays ours even if another
        # process replaces or a clean-up removes the path meanwhile. Windows (None): by its
        # path, checked, since the file there may be another process's entry of this key
        try:
            if handle is None:
                return _read_entry(_Handle(self.path_for(key), os.O_RDONLY), key), False
            return _read_entry(handle, key, verify=False), False
        except Exception as error:
            raise OSError(
                f"{self.path_for(key)}: the pattern entry just written cannot be read back"
            ) from error


def _read_entry(handle: _Handle, key: str, *, verify: bool = True) -> PatternCache:
    """Rebuild the PatternCache of an open entry; ValueError (or OSError) if it is not a
    complete, intact entry of ``key``. ``verify=False`` skips the checksums (an entry this
    process has just written through ``handle``)."""
    size = os.fstat(handle.fd).st_size
    trailer = positional.pread(handle.fd, _TRAILER, size - _TRAILER) if size >= _TRAILER else b""
    if len(trailer) != _TRAILER or trailer[8:] != _MAGIC:
        raise ValueError("not a usdwear pattern entry")
    (length,) = struct.unpack("<Q", trailer[:8])
    start = size - _TRAILER - length
    if start < 0:
        raise ValueError("truncated footer")
    header = json.loads(positional.pread(handle.fd, length, start).decode())
    if header.get("key") != key:
        raise ValueError("entry does not hold this key")
    n = header["patterns"]["fields"]["resolution"]["value"]
    arrays = {}
    for name, info in header["arrays"].items():
        if info["dtype"] not in _DTYPES:
            raise ValueError(f"array {name} has dtype {info['dtype']!r}")
        shape = tuple(info["shape"])
        if shape[:2] != (n, n) or len(shape) not in (2, 3) or shape[2:] not in ((), (3,)):
            raise ValueError(f"array {name} has shape {shape}, expected ({n}, {n}[, 3])")
        checksums = info.get("crc32")
        array = StoredArray(handle, info["offset"], shape, info["dtype"], checksums=[])
        chunks = -(-shape[0] // array.chunk_rows)
        if info.get("chunk_rows") != array.chunk_rows or not isinstance(checksums, list):
            raise ValueError(f"array {name} has no checksums of {array.chunk_rows}-row chunks")
        if len(checksums) != chunks:
            raise ValueError(f"array {name} has {len(checksums)} checksums, expected {chunks}")
        if array.offset < 0 or array.offset + array.nbytes > start:
            raise ValueError(f"array {name} lies outside the entry")
        # checked as rows are read (one read, not two); an entry this process just wrote
        # through ``handle`` needs none
        array.checksums = [int(c) for c in checksums] if verify else None
        arrays[name] = array
    patterns = _rebuild(header["patterns"], arrays, _KNOWN_TYPES)
    if not isinstance(patterns, PatternCache):
        raise ValueError("entry does not hold a PatternCache")
    return patterns
