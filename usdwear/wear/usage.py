"""Usage per texel: the painted map remapped by the min/max sliders and the story's usageScale.

``usage = clamp(remap(painted, min_usage, max_usage) * usage_scale, 0, 1)`` (DESIGN.md), where
``remap`` sends ``min_usage`` and below to 0 and ``max_usage`` and above to 1
(thesis 3.3: min and max sliders).
Pure array functions; reading image files happens in :mod:`usdwear.files.textures`.
"""

from __future__ import annotations

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.errors import UsageInputError  # re-exported: its home before usdwear.errors


def remap_usage(
    painted: np.ndarray, *, min_usage: float, max_usage: float, usage_scale: float = 1.0
) -> np.ndarray:
    """Turn a painted usage map into usage per texel.

    Parameters
    ----------
    painted : (N, N) float
        Painted usage, 0 = untouched, 1 = heavily used (row 0 = top, as every map).
    min_usage, max_usage : float
        Painted values at or below ``min_usage`` become 0, at or above ``max_usage`` become 1
        (before the scale). ``0 <= min_usage < max_usage <= 1``.
    usage_scale : float
        How busy this prim is in the story (``wear:story:<story>:usageScale``), ``>= 0``.

    Returns
    -------
    (N, N) float32 in [0, 1].
    """
    painted = np.asarray(painted)
    if painted.ndim != 2:
        raise UsageInputError("painted", painted.shape, "usage map must be one channel (N, N)")
    if not 0.0 <= min_usage < max_usage <= 1.0:
        raise UsageInputError(
            "min_usage, max_usage",
            (min_usage, max_usage),
            "need 0 <= min_usage < max_usage <= 1",
        )
    if not (np.isfinite(usage_scale) and usage_scale >= 0.0):
        raise UsageInputError("usage_scale", usage_scale, "must be a finite number >= 0")
    values = painted.astype(np.float32, copy=True)
    if not np.isfinite(values).all():
        raise UsageInputError("painted", "non-finite values", "usage map must be finite")
    values -= np.float32(min_usage)
    values *= np.float32(1.0 / (max_usage - min_usage))
    np.clip(values, 0.0, 1.0, out=values)  # the sliders: min -> 0, max -> 1
    values *= np.float32(usage_scale)  # then how busy the prim is in this story
    np.clip(values, 0.0, 1.0, out=values)
    return values


def usage_from_corners(corner_usage: np.ndarray, maps: BakedMaps) -> np.ndarray:
    """Rasterise per-corner usage (``primvars:wear:usage``) into an (N, N) painted map.

    Each texel interpolates the three corner values of ``maps.triangle`` with
    ``maps.barycentric`` (``b0 = 1 - b1 - b2``), so the result is exactly the primvar's linear
    interpolation at the texel's surface point. Texels without a triangle get 0. Feed the result
    to :func:`remap_usage` like a painted map.

    Parameters
    ----------
    corner_usage : (m, 3) float
        Usage at each triangle corner, in [0, 1] (values outside are clamped).
    maps : BakedMaps

    Returns
    -------
    (N, N) float32 in [0, 1].
    """
    corner_usage = np.asarray(corner_usage, dtype=np.float32)
    if corner_usage.ndim != 2 or corner_usage.shape[1] != 3:
        raise UsageInputError("corner_usage", corner_usage.shape, "must be (triangles, 3)")
    if not np.isfinite(corner_usage).all():
        raise UsageInputError("corner_usage", "non-finite values", "must be finite")
    triangle = maps.triangle
    valid = triangle >= 0
    if valid.any() and int(triangle.max()) >= corner_usage.shape[0]:
        raise UsageInputError(
            "corner_usage",
            corner_usage.shape,
            f"has fewer rows than the mesh's triangles (needs > {int(triangle.max())})",
        )
    tri = np.where(valid, triangle, 0)
    corners = corner_usage[tri]  # (N, N, 3)
    b1 = maps.barycentric[..., 0].astype(np.float32)
    b2 = maps.barycentric[..., 1].astype(np.float32)
    out = corners[..., 0] * (np.float32(1.0) - b1 - b2) + corners[..., 1] * b1
    out += corners[..., 2] * b2
    out[~valid] = 0.0
    np.clip(out, 0.0, 1.0, out=out)
    return out


def usage_through_uvs(painted: np.ndarray, source_uvs: np.ndarray, maps: BakedMaps) -> np.ndarray:
    """A usage map painted in a mesh's own UV layout, moved onto the texels of ``maps`` (baked
    in another layout: automatic UVs). Each texel samples ``painted`` bilinearly at its own
    surface point's source UV (``source_uvs`` interpolated with ``maps.triangle`` and
    ``maps.barycentric``), so overlapping source islands read the same paint, as they did.

    Parameters
    ----------
    painted : (H, W) float
        The map as read, row 0 = top (``t`` near 1), in the 0-1 square of ``source_uvs``.
    source_uvs : (m, 3, 2) float
        The mesh's own UVs per triangle corner.
    maps : BakedMaps

    Returns
    -------
    (N, N) float32 (texels without a triangle get 0).
    """
    painted = np.asarray(painted, dtype=np.float32)
    if painted.ndim != 2:
        raise UsageInputError("painted", painted.shape, "usage map must be one channel (N, N)")
    triangle = maps.triangle
    valid = triangle >= 0
    tri = np.where(valid, triangle, 0)
    corners = np.asarray(source_uvs, dtype=np.float64)[tri]  # (N, N, 3, 2)
    b1 = maps.barycentric[..., 0].astype(np.float64)[..., None]
    b2 = maps.barycentric[..., 1].astype(np.float64)[..., None]
    uv = corners[..., 0, :] * (1.0 - b1 - b2) + corners[..., 1, :] * b1 + corners[..., 2, :] * b2
    height, width = painted.shape
    x = np.clip(uv[..., 0], 0.0, 1.0) * width - 0.5
    y = (1.0 - np.clip(uv[..., 1], 0.0, 1.0)) * height - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0).astype(np.float32), (y - y0).astype(np.float32)
    c0 = np.clip(x0.astype(np.int64), 0, width - 1)
    c1 = np.clip(x0.astype(np.int64) + 1, 0, width - 1)
    r0 = np.clip(y0.astype(np.int64), 0, height - 1)
    r1 = np.clip(y0.astype(np.int64) + 1, 0, height - 1)
    top = painted[r0, c0] * (1 - fx) + painted[r0, c1] * fx
    bottom = painted[r1, c0] * (1 - fx) + painted[r1, c1] * fx
    out = (top * (1 - fy) + bottom * fy).astype(np.float32)
    out[~valid] = 0.0
    return out
