"""On-disk bake cache keyed by a content hash of everything a bake reads.

The key (:func:`bake_key`, sha256 hex) covers the digest of the bake code
(``usdwear.code_version.BAKE_CODE``), the resolved settings, the mesh arrays the bake reads
and the occluder triangles within AO reach, so moving a neighbour misses while editing a
far-away mesh does not. Entries are uncompressed ``.npz`` files (fast to
load: a story change re-reads them, each member straight into its array) written to a
temporary file and renamed into place, so a reader never sees a half-written entry. Each entry
stores its key; every member is checked against its zip CRC-32 as it is read. An entry that
fails to load or verify is logged and rebuilt.
"""

from __future__ import annotations

import hashlib
import logging
import struct
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import astuple
from pathlib import Path

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.arrays.mesh import MeshGeometry
from usdwear.bake.baker import BakeSettings, bake_resolved, occluder_triangles, resolve_settings
from usdwear.code_version import BAKE_CODE, code_digest
from usdwear.files import positional
from usdwear.files.atomic import replacing

log = logging.getLogger(__name__)

_ENTRY_SUFFIX = ".npz"


def _hash_array(digest, name: str, array) -> None:
    array = np.ascontiguousarray(array)
    digest.update(f"{name}:{array.dtype.str}:{array.shape};".encode())
    digest.update(array.tobytes())


def _key_and_inputs(geometry, occluders, settings):
    resolved = resolve_settings(geometry, settings)
    chosen = () if resolved.bake_alone else occluders
    corners = occluder_triangles(geometry, chosen, resolved.ao_distance + resolved.offset)
    digest = hashlib.sha256()
    # the code's digest, not a version bumped by hand: any change to a bake kernel misses
    digest.update(f"usdwear-bake:{code_digest(BAKE_CODE)};{astuple(resolved)!r};".encode())
    for name in ("points", "triangles", "uvs", "normals", "object_points", "up_axis"):
        _hash_array(digest, name, getattr(geometry, name))
    digest.update(f"meters_per_unit:{float(geometry.meters_per_unit)!r};".encode())
    _hash_array(digest, "occluders", np.asarray(corners, dtype=np.float64))
    return digest.hexdigest(), resolved, corners


def bake_key(
    geometry: MeshGeometry, occluders: Sequence[MeshGeometry] = (), settings: BakeSettings = None
) -> str:
    """sha256 hex of everything :func:`usdwear.bake.bake_mesh` reads for these inputs.

    Usable as provenance: equal keys mean equal bakes.
    """
    settings = BakeSettings() if settings is None else settings
    return _key_and_inputs(geometry, occluders, settings)[0]


#: bytes of a stored member read (and checksummed) per call
READ_BYTES = 1 << 24


def _read_member(stream, info: zipfile.ZipInfo) -> np.ndarray:
    """One ``.npy`` member of an uncompressed ``.npz``, read straight into its array and
    checked against the member's CRC-32 (the zip's own checksum of header and data).

    ``np.load`` reads a member through Python byte strings and copies them into the array;
    here one ``readinto`` fills the array (a 4096^2 bake's 850 MB: 0.6 s against 2.6 s)."""
    if info.compress_type != zipfile.ZIP_STORED:
        raise ValueError(f"{info.filename} is compressed")
    stream.seek(info.header_offset)
    local = stream.read(30)
    if len(local) != 30 or local[:4] != b"PK\x03\x04":
        raise ValueError(f"{info.filename}: no local file header")
    name_length, extra_length = struct.unpack("<HH", local[26:30])
    start = info.header_offset + 30 + name_length + extra_length
    stream.seek(start)
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    else:
        raise ValueError(f"{info.filename}: .npy version {version}")
    if dtype.hasobject or fortran:
        raise ValueError(f"{info.filename}: not a C-ordered plain array")
    header_length = stream.tell() - start
    if header_length + int(np.prod(shape)) * dtype.itemsize != info.file_size:
        raise ValueError(f"{info.filename}: holds {info.file_size} bytes, not its array's")
    stream.seek(start)
    crc = zlib.crc32(stream.read(header_length))
    array = np.empty(shape, dtype=dtype)
    view = memoryview(array.reshape(-1).view(np.uint8))
    done = 0
    while done < len(view):
        got = stream.readinto(view[done : done + READ_BYTES])
        if not got:
            raise ValueError(f"{info.filename}: the file ends inside its data")
        crc = zlib.crc32(view[done : done + got], crc)
        done += got
    if crc != info.CRC:
        raise ValueError(f"{info.filename}: CRC-32 mismatch")
    return array


def _read_entry(stream, skip: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """Every member of an uncompressed ``.npz`` by name (without ``.npy``) but those named in
    ``skip``, each checked."""
    with zipfile.ZipFile(stream) as archive:
        members = archive.infolist()
    return {
        info.filename.removesuffix(".npy"): _read_member(stream, info)
        for info in members
        if info.filename.endswith(".npy") and info.filename.removesuffix(".npy") not in skip
    }


class BakeCache:
    """A folder of cached bakes.

    Parameters
    ----------
    directory : str or Path
        Created if missing. Safe to share between processes (writes are atomic renames).
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path_for(self, key: str) -> Path:
        """Where the entry of ``key`` lives."""
        return self.directory / f"{key}{_ENTRY_SUFFIX}"

    def load(self, key: str, *, skip: Sequence[str] = ()) -> BakedMaps | None:
        """The cached maps of ``key``, or None if absent or unusable (corrupt ones are logged).
        ``skip``: array fields not read (None in the maps; e.g. what only patterns read)."""
        path = self.path_for(key)
        if not path.exists():
            return None
        try:
            with open(path, "rb") as stream:
                entry = _read_entry(stream, skip=skip)
            arrays = {name: entry.get(name) for name in BakedMaps.ARRAY_FIELDS}
            if any(arrays[name] is None for name in BakedMaps.ARRAY_FIELDS if name not in skip):
                raise ValueError("arrays missing")
            stored_key = str(entry["key"])
            resolution = int(entry["resolution"])
            meters_per_unit = float(entry["meters_per_unit"])
            if stored_key != key:
                raise ValueError(f"entry holds key {stored_key[:12]}...")
            if arrays["coverage"].shape != (resolution, resolution):
                raise ValueError(f"maps are {arrays['coverage'].shape}, expected {resolution}^2")
        except Exception as error:  # any unreadable entry is rebuilt, never trusted
            log.warning("bake cache entry %s is corrupt (%s): baking again", path, error)
            return None
        return BakedMaps(resolution=resolution, meters_per_unit=meters_per_unit, **arrays)

    def store(self, key: str, maps: BakedMaps) -> Path:
        """Write ``maps`` under ``key`` atomically; returns the entry path."""
        arrays = {name: getattr(maps, name) for name in BakedMaps.ARRAY_FIELDS}
        path = self.path_for(key)
        with replacing(path) as temporary, open(temporary, "wb") as stream:
            # the blocks reserved first (the writes only copy), the rest cut off after
            reserve = sum(np.asarray(array).nbytes for array in arrays.values()) + (1 << 20)
            positional.reserve(stream.fileno(), 0, reserve)
            np.savez(
                stream,
                key=np.array(key),
                resolution=np.array(maps.resolution),
                meters_per_unit=np.array(maps.meters_per_unit),
                **arrays,
            )
            stream.truncate(stream.tell())
        return path

    def get_or_bake(
        self,
        geometry: MeshGeometry,
        occluders: Sequence[MeshGeometry] = (),
        settings: BakeSettings = None,
        *,
        workers: int | None = None,
        skip: Sequence[str] = (),
    ) -> tuple[BakedMaps, bool]:
        """Cached maps of these inputs, baking (and storing) them on a miss.

        ``workers`` are the ray-tracing threads of a bake (see :func:`usdwear.bake.bake_mesh`);
        they change no byte of the maps, so they are not part of the key. ``skip``: array
        fields a hit does not read (None in its maps); a fresh bake has them all.
        Returns ``(maps, hit)``; ``hit`` is True when nothing was baked.
        """
        settings = BakeSettings() if settings is None else settings
        key, resolved, corners = _key_and_inputs(geometry, occluders, settings)
        cached = self.load(key, skip=skip)
        if cached is not None:
            log.debug("%s: bake cache hit %s", geometry.prim_path, key[:12])
            return cached, True
        maps = bake_resolved(geometry, corners, resolved, workers=workers)
        self.store(key, maps)
        return maps, False
