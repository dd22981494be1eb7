"""The artist's look of one mesh in its wear UV space: :class:`SourceLook`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class SourceLook:
    """The bound material(s) of a mesh read at every wear texel.

    Maps are ``(N, N[, C])`` float32 in the wear UV space at the wear resolution, row 0 = top
    (the layout of :class:`usdwear.arrays.baked.BakedMaps`). Texels no triangle covers hold
    UsdPreviewSurface's defaults.

    Attributes
    ----------
    base_color : (N, N, 3) float32
        Scene-linear Rec.709 albedo (UsdPreviewSurface diffuseColor; MaterialX base_color
        times base / base_weight).
    roughness, metallic, opacity : (N, N) float32
        In [0, 1] as authored (not clamped).
    normal : (N, N, 3) float32 or None
        Unit tangent-space normal (+Y up, OpenGL), (0, 0, 1) where the material has none;
        None when no material of the mesh has a normal map.
    occlusion : (N, N) float32 or None
        UsdPreviewSurface occlusion (1 = open); None when no material authors one.
    material : (N, N) int16
        Index into ``materials`` of the material each texel read, -1 for none.
    materials : list of str
        Bound material paths, in the order of first use.
    warnings : list of str
        Each names the shader prim (or .mtlx node), the node or input and the fallback used.
    files : dict
        Every texture and .mtlx file read (absolute path -> sha256 hex).
    """

    base_color: np.ndarray
    roughness: np.ndarray
    metallic: np.ndarray
    normal: np.ndarray | None
    occlusion: np.ndarray | None
    opacity: np.ndarray
    material: np.ndarray
    materials: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    files: dict = field(default_factory=dict)
