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

from usdwear.atomic import replacing
from usdwear.bake.unwrap import automatic_uvs, unwrap_settings
from usdwear.code_version import code_digest
from usdwear.geometry import MeshGeometry

log = logging.getLogger(__name__)

#: the code whose digest enters the key (the unwrap kernel and its child process)
UNWRAP_CODE = ("bake/unwrap.py", "bake/xatlas_child.py")
_ENTRY_SUFFIX = ".uv.npz"


def unwrap_key(geometry: MeshGeometry) -> str:
    """sha256 hex of everything :func:`usdwear.bake.unwrap.automatic_uvs` reads."""
    digest = hashlib.sha256()
    settings = json.dumps(unwrap_settings(), sort_keys=True)
    digest.update(f"usdwear-unwrap:{code_digest(UNWRAP_CODE)};{settings};".encode())
    for name in ("object_points", "triangles"):
        array = np.ascontiguousarray(getattr(geometry, name))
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
            geometry.object_points, geometry.triangles, prim_path=geometry.prim_path
        )
        if path is not None and self.store:
            self.directory.mkdir(parents=True, exist_ok=True)
            with replacing(path) as temporary, open(temporary, "wb") as stream:
                np.savez(stream, key=np.array(key), uvs=uvs)
        return uvs, False
