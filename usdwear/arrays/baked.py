"""The baked geometry maps of one mesh: what every wear filter reads.

All maps are ``(N, N[, C])`` arrays in the mesh's UV space, **row 0 = top of the image**
(``t`` near 1), column 0 = ``u`` near 0; texel ``(r, c)`` has its centre at
``u = (c + 0.5) / N``, ``t = 1 - (r + 0.5) / N``. Every map is dilated past UV island
borders so filtering and mip-mapping never pull in empty texels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class BakedMaps:
    """Geometry maps of one mesh at one resolution.

    Attributes
    ----------
    resolution : int
        ``N``, the width and height of every map.
    coverage : (N, N) bool
        True where the texel centre lies on the surface (before dilation).
    triangle : (N, N) int32
        Triangle each texel samples (after dilation: the nearest covered texel's), -1 if none.
    barycentric : (N, N, 2) float32
        Barycentric ``(b1, b2)`` of the sample point in ``triangle`` (``b0 = 1 - b1 - b2``);
        lets callers rasterise any per-corner attribute (``corner_usage``) consistently.
    ao : (N, N) float32
        Ambient occlusion in [0, 1], 1 = fully open (cosine-weighted, stage-aware).
    curvature : (N, N) float32
        Signed curvature in [-1, 1]: > 0 convex edges, < 0 concave corners, 0 flat.
    world_normal : (N, N, 3) float32
        Unit world-space shading normal.
    up_facing : (N, N) float32
        ``dot(world_normal, up_axis)`` in [-1, 1]: 1 faces up, -1 faces down.
    position : (N, N, 3) float32
        Object-space position in **metres** (for seam-free 3D patterns).
    texel_size : (N, N) float32
        Surface length covered by one texel, in metres (to scale height into normals).
    meters_per_unit : float
        The stage's ``metersPerUnit`` the mesh was baked with.
    """

    resolution: int
    coverage: np.ndarray
    triangle: np.ndarray
    barycentric: np.ndarray
    ao: np.ndarray
    curvature: np.ndarray
    world_normal: np.ndarray
    up_facing: np.ndarray
    position: np.ndarray
    texel_size: np.ndarray
    meters_per_unit: float

    #: names of the array maps, in a stable order (used by the cache and the debug writer)
    ARRAY_FIELDS = (
        "coverage",
        "triangle",
        "barycentric",
        "ao",
        "curvature",
        "world_normal",
        "up_facing",
        "position",
        "texel_size",
    )
