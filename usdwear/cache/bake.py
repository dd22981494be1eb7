"""On-disk bake cache keyed by a content hash of everything a bake reads.

The key (:func:`bake_key`, sha256 hex) covers the digest of the bake code
(``usdwear.code_version.BAKE_CODE``), the resolved settings, the mesh arrays the bake reads
and the occluder triangles within AO reach, so moving a neighbour misses while editing a
far-away mesh does not. Entries are uncompressed ``.npz`` files (fast to
load: a story change re-reads them) written to a temporary file and renamed into place, so a
reader never sees a half-written entry. Each entry stores its key and a sha256 of its arrays;
an entry that fails to load or verify is logged and rebuilt.
"""

from __future__ import annotations

import hashlib
import logging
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


def _content_checksum(arrays: dict) -> str:
    digest = hashlib.sha256()
    for name in BakedMaps.ARRAY_FIELDS:
        _hash_array(digest, name, arrays[name])
    return digest.hexdigest()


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

    def load(self, key: str) -> BakedMaps | None:
        """The cached maps of ``key``, or None if absent or unusable (corrupt ones are logged)."""
        path = self.path_for(key)
        if not path.exists():
            return None
        try:
            # open the file ourselves: np.load leaks its handle when the content is not npz
            with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as entry:
                arrays = {name: entry[name] for name in BakedMaps.ARRAY_FIELDS}
                stored_key = str(entry["key"])
                checksum = str(entry["checksum"])
                resolution = int(entry["resolution"])
                meters_per_unit = float(entry["meters_per_unit"])
            if stored_key != key:
                raise ValueError(f"entry holds key {stored_key[:12]}...")
            if checksum != _content_checksum(arrays):
                raise ValueError("array checksum mismatch")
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
                checksum=np.array(_content_checksum(arrays)),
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
    ) -> tuple[BakedMaps, bool]:
        """Cached maps of these inputs, baking (and storing) them on a miss.

        ``workers`` are the ray-tracing threads of a bake (see :func:`usdwear.bake.bake_mesh`);
        they change no byte of the maps, so they are not part of the key.
        Returns ``(maps, hit)``; ``hit`` is True when nothing was baked.
        """
        settings = BakeSettings() if settings is None else settings
        key, resolved, corners = _key_and_inputs(geometry, occluders, settings)
        cached = self.load(key)
        if cached is not None:
            log.debug("%s: bake cache hit %s", geometry.prim_path, key[:12])
            return cached, True
        maps = bake_resolved(geometry, corners, resolved, workers=workers)
        self.store(key, maps)
        return maps, False
