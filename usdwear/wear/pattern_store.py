"""On-disk store of story-independent wear patterns (``PatternCache``), beside the bake cache.

Patterns (3D noise, materials, filtered geometry masks) depend only on the baked maps and the
wear parameters, never on usage: computing them is most of the cost of a mesh's first story,
so a story change must load them instead (DESIGN: a story change in about a second per mesh).

An entry is one file: the raw arrays, then a JSON footer describing the PatternCache tree and
where each array lies, then a 16-byte trailer (footer length, magic). Nothing is unpickled, so
a store shared on a farm (``$USDWEAR_CACHE``) can never run code from a file someone else wrote.
Arrays stay on disk: :func:`precompute_patterns` writes its row blocks straight into the file
and a loaded entry reads rows with ``os.pread`` when the story step asks for them (no memory
mapping, whose resident pages would count as the process's memory), so a 4096^2 mesh never
holds its ~1.8 GB of patterns. Writes are atomic renames (a reader keeps the file it opened);
an unreadable or foreign entry is recomputed with a warning. Rows read back are bit-identical
to computed ones, so outputs do not depend on whether the store hit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import struct
import weakref
from dataclasses import asdict
from pathlib import Path

import numpy as np

from usdwear.atomic import replacing
from usdwear.bake.maps import BakedMaps
from usdwear.wear.masks import (
    PATTERNS_FORMAT,
    PatternCache,
    WearParameters,
    precompute_patterns,
)

log = logging.getLogger(__name__)

#: bump when precompute_patterns changes what it returns
PATTERN_VERSION = "5"
_SUFFIX = ".patterns.bin"
_MAGIC = b"USDWPAT1"
_TRAILER = 16
_ALIGN = 64
#: the only array dtypes an entry may hold
_DTYPES = {"<f4", "<f2", "<i4", "|b1"}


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

    def __init__(self, handle, offset: int, shape: tuple, dtype):
        self._handle = handle
        self.offset = int(offset)
        self.shape = tuple(int(d) for d in shape)
        self.dtype = np.dtype(dtype)
        self.ndim = len(self.shape)
        self._row_items = int(np.prod(self.shape[1:], dtype=np.int64))
        self.nbytes = self.shape[0] * self._row_items * self.dtype.itemsize

    def __len__(self) -> int:
        return self.shape[0]

    def _rows(self, index) -> tuple[int, int]:
        if not isinstance(index, slice):
            raise TypeError("a StoredArray is read by row slices: use np.asarray() for others")
        first, last, step = index.indices(self.shape[0])
        if step != 1:
            raise TypeError("a StoredArray is read by contiguous row slices")
        return first, max(first, last)

    def __getitem__(self, index) -> np.ndarray:
        if not isinstance(index, slice):
            return np.asarray(self)[index]
        first, last = self._rows(index)
        row_bytes = self._row_items * self.dtype.itemsize
        size = (last - first) * row_bytes
        buffer = bytearray(size)
        view = memoryview(buffer)
        done = 0
        while done < size:  # pread may return less than asked for
            got = os.preadv(self._handle.fd, [view[done:]], self.offset + first * row_bytes + done)
            if got <= 0:
                raise OSError(f"{self._handle.path}: truncated pattern entry")
            done += got
        return np.frombuffer(buffer, dtype=self.dtype).reshape((last - first,) + self.shape[1:])

    def __setitem__(self, index, value) -> None:
        first, last = self._rows(index)
        block = np.ascontiguousarray(
            np.broadcast_to(np.asarray(value, dtype=self.dtype), (last - first,) + self.shape[1:])
        )
        row_bytes = self._row_items * self.dtype.itemsize
        data = memoryview(block.reshape(-1).view(np.uint8))
        done = 0
        while done < len(data):
            done += os.pwrite(self._handle.fd, data[done:], self.offset + first * row_bytes + done)

    def __array__(self, dtype=None, copy=None):
        whole = self[:]
        return whole if dtype is None else whole.astype(dtype)


class _Handle:
    """An open entry file; closed when no StoredArray refers to it any more."""

    def __init__(self, path: Path, flags: int):
        self.path = path
        self.fd = os.open(path, flags)
        weakref.finalize(self, os.close, self.fd)


class _EntryWriter:
    """Lays arrays out in a new entry file (``allocate``) and writes the footer (``finish``)."""

    def __init__(self, path: Path):
        self.handle = _Handle(path, os.O_RDWR)
        self.arrays: dict[str, dict] = {}
        self.end = 0

    def allocate(self, name: str, shape: tuple, dtype) -> StoredArray:
        dtype = np.dtype(dtype).newbyteorder("<") if np.dtype(dtype).itemsize > 1 else dtype
        array = StoredArray(self.handle, self.end, shape, dtype)
        self.arrays[name] = {"offset": array.offset, "shape": list(array.shape),
                             "dtype": array.dtype.str}  # fmt: skip
        self.end += -(-array.nbytes // _ALIGN) * _ALIGN
        return array

    def finish(self, structure: dict) -> None:
        structure = dict(structure, arrays=self.arrays)
        footer = json.dumps(structure).encode()
        trailer = struct.pack("<Q", len(footer)) + _MAGIC
        os.pwrite(self.handle.fd, footer + trailer, self.end)
        os.ftruncate(self.handle.fd, self.end + len(footer) + len(trailer))


def pattern_key(bake_key: str, params: WearParameters) -> str:
    """sha256 hex of what :func:`precompute_patterns` reads: the bake and the parameters."""
    text = repr((PATTERN_VERSION, bake_key, sorted(asdict(params).items())))
    return hashlib.sha256(text.encode()).hexdigest()


def _known_types() -> dict[str, type]:
    from usdwear.materials import MaterialSample
    from usdwear.materials.dirt import ClumpLayer
    from usdwear.wear.ops import SlopeWarp

    # the only classes an entry may describe: nothing else is ever constructed on load
    return {cls.__name__: cls for cls in (PatternCache, MaterialSample, ClumpLayer, SlopeWarp)}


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
    """A folder of :class:`PatternCache` entries (``.npz``) keyed by :func:`pattern_key`."""

    def __init__(self, directory):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path_for(self, key: str) -> Path:
        return self.directory / f"{key}{_SUFFIX}"

    def load(self, key: str) -> PatternCache | None:
        path = self.path_for(key)
        if not path.exists():
            return None
        try:
            handle = _Handle(path, os.O_RDONLY)
            size = os.fstat(handle.fd).st_size
            trailer = os.pread(handle.fd, _TRAILER, size - _TRAILER) if size >= _TRAILER else b""
            if len(trailer) != _TRAILER or trailer[8:] != _MAGIC:
                raise ValueError("not a usdwear pattern entry")
            (length,) = struct.unpack("<Q", trailer[:8])
            start = size - _TRAILER - length
            if start < 0:
                raise ValueError("truncated footer")
            header = json.loads(os.pread(handle.fd, length, start).decode())
            if header.get("key") != key:
                raise ValueError("entry does not hold this key")
            arrays = {}
            for name, info in header["arrays"].items():
                if info["dtype"] not in _DTYPES:
                    raise ValueError(f"array {name} has dtype {info['dtype']!r}")
                array = StoredArray(handle, info["offset"], info["shape"], info["dtype"])
                if array.offset < 0 or array.offset + array.nbytes > start:
                    raise ValueError(f"array {name} lies outside the entry")
                arrays[name] = array
            patterns = _rebuild(header["patterns"], arrays, _known_types())
            if not isinstance(patterns, PatternCache):
                raise ValueError("entry does not hold a PatternCache")
            if patterns.format_version != PATTERNS_FORMAT:
                raise ValueError(
                    f"made by filters {patterns.format_version!r}, now {PATTERNS_FORMAT!r}"
                )
        except Exception as error:  # unreadable entries are recomputed, never trusted
            log.warning("pattern cache entry %s is unusable (%s): computing again", path, error)
            return None
        return patterns

    def store(self, key: str, patterns: PatternCache) -> Path:
        """Write computed ``patterns`` (in memory or another entry's) under ``key``."""
        path = self.path_for(key)
        with replacing(path) as temporary:
            writer = _EntryWriter(temporary)
            arrays: dict = {}
            structure = {"key": key, "patterns": _flatten(patterns, "p", arrays)}
            for name, value in arrays.items():
                writer.allocate(name, value.shape, value.dtype)[:] = np.asarray(value)
            writer.finish(structure)
        return path

    def get_or_compute(
        self, maps: BakedMaps, params: WearParameters, bake_key: str, *, block_rows=None
    ) -> tuple[PatternCache, bool]:
        """``(patterns, hit)``: the stored patterns of these inputs, computed on a miss
        (straight into a new entry, block by block) and read back from it."""
        key = pattern_key(bake_key, params)
        patterns = self.load(key)
        if patterns is not None:
            return patterns, True
        path = self.path_for(key)
        with replacing(path) as temporary:
            writer = _EntryWriter(temporary)
            patterns = precompute_patterns(
                maps, params, block_rows=block_rows, allocate=writer.allocate
            )
            names = {}
            structure = {"key": key, "patterns": _flatten(patterns, "p", names)}
            # the arrays were laid out under the names precompute_patterns gave them
            by_offset = {info["offset"]: name for name, info in writer.arrays.items()}
            renamed = {n: writer.arrays[by_offset[a.offset]] for n, a in names.items()}
            writer.arrays = renamed
            writer.finish(structure)
            del patterns
        patterns = self.load(key)
        if patterns is None:
            raise OSError(f"{path}: the pattern entry just written cannot be read back")
        return patterns, False
