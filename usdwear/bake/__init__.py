"""Bake the geometry maps of a mesh (pure arrays: ``MeshGeometry`` in, ``BakedMaps`` out).

``bake_mesh`` runs every kernel (``usdwear.cache.BakeCache`` keeps the results on disk).
The kernels are public for callers that need one map alone: ``texel_lookup``
(UV -> surface), ``ambient_occlusion``, ``surface_curvature``.
"""

from usdwear.arrays.baked import BakedMaps
from usdwear.bake.ao import ambient_occlusion
from usdwear.bake.baker import (
    BakeSettings,
    ResolvedBake,
    bake_mesh,
    occluder_triangles,
    resolve_settings,
)
from usdwear.bake.curvature import surface_curvature
from usdwear.bake.lookup import TexelLookup, texel_lookup, validate_uvs

__all__ = [
    "BakeSettings",
    "BakedMaps",
    "ResolvedBake",
    "TexelLookup",
    "ambient_occlusion",
    "bake_mesh",
    "occluder_triangles",
    "resolve_settings",
    "surface_curvature",
    "texel_lookup",
    "validate_uvs",
]
