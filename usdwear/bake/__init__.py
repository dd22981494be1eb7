"""Bake the geometry maps of a mesh (pure arrays: ``MeshGeometry`` in, ``BakedMaps`` out).

``bake_mesh`` runs every kernel; ``BakeCache`` stores results on disk keyed by a content hash
(``bake_key``) of everything a bake reads.
"""

from usdwear.bake.baker import BakeSettings, bake_mesh, occluder_triangles, resolve_settings
from usdwear.bake.cache import BAKE_VERSION, BakeCache, bake_key
from usdwear.bake.maps import BakedMaps

__all__ = [
    "BAKE_VERSION",
    "BakeCache",
    "BakeSettings",
    "BakedMaps",
    "bake_key",
    "bake_mesh",
    "occluder_triangles",
    "resolve_settings",
]
