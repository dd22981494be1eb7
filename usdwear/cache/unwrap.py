"""The automatic UVs of a mesh (``wear:autoUV``), cached beside the bakes.

The key hashes what the unwrap reads (the object-space points and the triangles), the unwrap
options, the xatlas version and the unwrap code's digest; an entry is an uncompressed ``.npz``
(``<key>.uv.npz``) written atomically, holding its key and the UVs. A bad entry is logged and
computed again. The UVs then enter the bake key like authored ones.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

import numpy as np

from usdwear.arrays.mesh import MeshGeometry
from usdwear.bake.unwrap import automatic_uvs, unwrap_settings
from usdwear.code_version import code_digest
from usdwear.files.atomic import replacing

log = logging.getLogger(__name__)

#: the code whose digest enters the key (the unwrap kernel and its child process)
UNWRAP_CODE = ("bake/unwrap.py", "bake/unwrap_polygons.py", "bake/xatlas_child.py")
#: the code of the overlap check whose results are kept (``<key>.overlap``)
OVERLAP_CODE = ("bake/uv_raster.py", "arrays/udim.py")
_ENTRY_SUFFIX = ".uv.npz"
_OVERLAP_SUFFIX = ".overlap"


def unwrap_key(geometry: MeshGeometry) -> str:
    """sha256 hex of everything :func:`usdwear.bake.unwrap.automatic_uvs` reads (the polygons
    as face-vertex ids: the layout keeps them whole)."""
    digest = hashlib.sha256()
    settings = json.dumps(unwrap_settings(), sort_keys=True)
    digest.update(f"usdwear-unwrap:{code_digest(UNWRAP_CODE)};{settings};".encode())
    for name in ("object_points", "triangles", "corner_ids"):
        value = getattr(geometry, name)
        if value is None:  # no face-vertices known: triangles unwrapped as they are
            digest.update(f"{name}:none;".encode())
            continue
        array = np.ascontiguousarray(value)
        digest.update(f"{name}:{array.dtype.str}:{array.shape};".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


class UnwrapCache:
    """A folder of automatic UV layouts (the bake cache's folder; None: none), and the
    layouts this object computed or read (one unwrap per mesh, however many stories).
    ``store`` False: read the folder, never write it (``validate``)."""

    def __init__(self, directory, *, store: bool = True):
        self.directory = Path(directory) if directory is not None else None
        self.store = store
        self._known: dict[str, np.ndarray] = {}
        self._overlaps: dict[str, float] = {}

    def overlap(self, uvs: np.ndarray, compute) -> float:
        """``compute(uvs)`` (the fraction of texels two UV triangles share), kept by a digest
        of the UVs: a warm run of many meshes reads one small file per mesh instead of
        rasterising every UV set again."""
        array = np.ascontiguousarray(uvs, dtype=np.float32)
        digest = hashlib.sha256(f"usdwear-overlap:{code_digest(OVERLAP_CODE)};".encode())
        digest.update(f"{array.shape};".encode() + array.tobytes())
        key = digest.hexdigest()
        if key in self._overlaps:
            return self._overlaps[key]
        path = self.directory / f"{key}{_OVERLAP_SUFFIX}" if self.directory else None
        value = None
        if path is not None and path.is_file():
            try:
                value = float(path.read_text())
            except (OSError, ValueError):
                value = None
        if value is None or not 0.0 <= value <= 1.0:
            value = float(compute(array))
            if path is not None and self.store:
                self.directory.mkdir(parents=True, exist_ok=True)
                with replacing(path) as temporary:
                    temporary.write_text(repr(value))
        self._overlaps[key] = value
        return value

    def get_or_unwrap(self, geometry: MeshGeometry) -> tuple[np.ndarray, bool]:
        """``(uvs (m, 3, 2) float32, hit)``: the cached layout, else xatlas's (stored)."""
        key = unwrap_key(geometry)
        if key in self._known:
            return self._known[key], True
        uvs, hit = self._load_or_unwrap(geometry, key)
        self._known[key] = uvs
        return uvs, hit

    def _load_or_unwrap(self, geometry: MeshGeometry, key: str) -> tuple[np.ndarray, bool]:
        path = self.directory / f"{key}{_ENTRY_SUFFIX}" if self.directory else None
        if path is not None and path.exists():
            try:
                with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as entry:
                    stored, uvs = str(entry["key"]), entry["uvs"]
                if stored == key and uvs.shape == (geometry.triangle_count, 3, 2):
                    return uvs, True
                raise ValueError("key or shape mismatch")
            except Exception as error:  # any unreadable entry is computed again
                log.warning("unwrap cache entry %s is corrupt (%s): unwrapping again", path, error)
        uvs = automatic_uvs(
            geometry.object_points,
            geometry.triangles,
            corners=geometry.corner_ids,
            prim_path=geometry.prim_path,
        )
        if path is not None and self.store:
            self.directory.mkdir(parents=True, exist_ok=True)
            with replacing(path) as temporary, open(temporary, "wb") as stream:
                np.savez(stream, key=np.array(key), uvs=uvs)
        return uvs, False
