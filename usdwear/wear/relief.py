"""Normal maps: the wear relief's, from the combined height in metres, and the asset's own
normal map combined with it.

Normal maps are tangent space, OpenGL convention: +X towards increasing ``u`` (increasing
column), +Y towards increasing ``t`` (decreasing row, row 0 is the top), +Z towards the viewer.
They come from the gradient of the combined height (metres) in texture space, divided by
``maps.texel_size`` (metres per texel), i.e. from the UV layout itself, after the height is
filtered with a width in world units and exaggerated by ``look.layer.normal_strength``
(:func:`relief_normal`). The height holds the coat's step and lip where paint is worn through,
the under-material's relief where it shows (and softened through the coat), scratch grooves and
the thickness of dirt and dust. The artist's normal map (the finish's where the finish holds,
the under-material's where it is worn through, flattened under dust) is combined with the wear
relief by reoriented normal mapping (:func:`reoriented_normal`) rather than replaced.
"""

from __future__ import annotations

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.kernels import ops
from usdwear.look import Look
from usdwear.wear import relief_compiled
from usdwear.wear.texels import texels_per_metre

#: the normals of a height with positions by the compiled per-texel loop (the same bytes;
#: False: the numpy reference below)
USE_COMPILED = relief_compiled.AVAILABLE

#: smallest texel size used for the normal map, metres (guards empty texels)
MIN_TEXEL_SIZE = 1e-6


#: lowest tangent-space z of an artist normal the reoriented blend takes (about 87 degrees)
MIN_BASE_Z = np.float32(0.05)


def reoriented_normal(base: np.ndarray, detail: np.ndarray) -> np.ndarray:
    """``detail`` (..., 3) unit tangent-space normals rotated onto ``base`` (..., 3): reoriented
    normal mapping (Barre-Brisebois and Hill, 2012).

    Chosen over the UDN blend (``normalize(base.xy + detail.xy, base.z)``), which drops the
    detail's z and so flattens a strong wear relief on a tilted artist normal; this is the
    rotation that takes +Z to ``base`` applied to ``detail``: a flat base returns the detail, a
    flat detail returns the base, and both slopes add on a gently curved one.
    """
    base = np.asarray(base, dtype=np.float32)
    detail = np.asarray(detail, dtype=np.float32)
    t = base.copy()
    # a tangent-space normal faces out of the surface: one turned below the horizon (a broken
    # texel, a wrongly packed map) is lifted to MIN_BASE_Z, where the rotation stays defined
    # (at z = -1 it divides by 0)
    low = t[..., 2] < MIN_BASE_Z
    if low.any():
        t[low, 2] = MIN_BASE_Z
        t[low] /= np.sqrt(np.einsum("...i,...i->...", t[low], t[low]))[..., None]
    t[..., 2] += np.float32(1.0)
    u = detail * np.float32([-1.0, -1.0, 1.0])
    scale = np.einsum("...i,...i->...", t, u) / np.maximum(t[..., 2], np.float32(1e-6))
    out = t * scale[..., None] - u
    # a steep artist normal and a relief leaning the other way can turn below the surface:
    # kept at the horizon's MIN_BASE_Z (tangent-space normals face out: z > 0)
    np.maximum(out[..., 2], MIN_BASE_Z * np.sqrt(np.einsum("...i,...i->...", out, out)),
               out=out[..., 2])  # fmt: skip
    out /= np.maximum(np.sqrt(np.einsum("...i,...i->...", out, out)), np.float32(1e-12))[..., None]
    return out.astype(np.float32)


#: a neighbour texel farther than this many texel sizes in 3D lies on another UV island
ISLAND_JUMP_TEXELS = 3.0


def _axis_slope(height, valid_prev, valid_next, axis: int) -> np.ndarray:
    """dh per texel along ``axis``: central difference where both neighbours are on the same
    surface, one-sided where only one is, 0 where neither (an isolated texel). Written in
    place under masks (two shifted copies of the map, no other full-size temporaries)."""
    prev = np.roll(height, 1, axis=axis)
    nxt = np.roll(height, -1, axis=axis)
    out = np.zeros(height.shape, dtype=np.float32)
    both = valid_prev & valid_next
    np.subtract(nxt, prev, out=out, where=both)
    np.multiply(out, np.float32(0.5), out=out, where=both)
    np.subtract(nxt, height, out=out, where=valid_next & ~valid_prev)
    np.subtract(height, prev, out=out, where=valid_prev & ~valid_next)
    return out


#: rows of the neighbour-distance pass at a time (bounds its (rows, N, 3) temporaries)
SAME_SURFACE_ROWS = 256


def _same_surface(position, texel_size, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(valid_prev, valid_next) (N, N) bool: is the neighbour along ``axis`` a continuation
    of this texel's surface (not across a UV island border, not past the map edge).

    The distance between two neighbours is the same seen from either, so it is computed once
    per pair (``|p[i+1] - p[i]|`` in the order ``np.linalg.norm`` sums), in blocks of
    :data:`SAME_SURFACE_ROWS` rows, and compared with each texel's own limit.
    """
    limit = np.float32(ISLAND_JUMP_TEXELS) * np.asarray(texel_size, dtype=np.float32)
    rows, cols = limit.shape
    valid_prev = np.zeros(limit.shape, dtype=bool)
    valid_next = np.zeros(limit.shape, dtype=bool)
    pairs = rows - 1 if axis == 0 else rows  # row pairs (i, i+1), or rows of column pairs
    for first in range(0, pairs, SAME_SURFACE_ROWS):
        last = min(pairs, first + SAME_SURFACE_ROWS)
        if axis == 0:
            step = position[first + 1 : last + 1] - position[first:last]
        else:
            step = position[first:last, 1:] - position[first:last, :-1]
        step *= step
        distance = np.sqrt(step.sum(axis=-1))
        del step
        if axis == 0:
            valid_prev[first + 1 : last + 1] = distance <= limit[first + 1 : last + 1]
            valid_next[first:last] = distance <= limit[first:last]
        else:
            valid_prev[first:last, 1:] = distance <= limit[first:last, 1:]
            valid_next[first:last, :-1] = distance <= limit[first:last, :-1]
    return valid_prev, valid_next


def normal_from_height(
    height: np.ndarray, texel_size: np.ndarray, position: np.ndarray | None = None
) -> np.ndarray:
    """Tangent-space unit normals (N, N, 3) float32 from a height map.

    Parameters
    ----------
    height : (N, N) float32, metres.
    texel_size : (N, N) float32, metres per texel.
    position : (N, N, 3) float32, metres, optional
        Surface position of each texel (``BakedMaps.position``). Neighbours more than
        :data:`ISLAND_JUMP_TEXELS` texels away in 3D belong to another UV island and are not
        differenced across, so island borders get no false slopes (seam lines in the normal map).

    ``n = normalize(-dh/dx, -dh/dy, 1)`` with ``x`` along increasing column and ``y`` along
    increasing ``t`` = decreasing row (so ``-dh/dy = +dh/drow / texel_size``).
    """
    height = np.asarray(height, dtype=np.float32)
    size = np.maximum(np.asarray(texel_size, dtype=np.float32), np.float32(MIN_TEXEL_SIZE))
    compiled = position is not None and min(height.shape) > 1 and np.shape(size) == height.shape
    if USE_COMPILED and compiled and relief_compiled.ready():
        position = np.ascontiguousarray(position, dtype=np.float32)
        return relief_compiled.normals(
            np.ascontiguousarray(height), np.ascontiguousarray(size), position,
            ISLAND_JUMP_TEXELS,
        )  # fmt: skip
    inv = np.float32(1.0) / size
    if min(height.shape) > 1:
        if position is None:
            d_row, d_col = np.gradient(height)
        else:
            position = np.asarray(position, dtype=np.float32)
            d_row = _axis_slope(height, *_same_surface(position, size, 0), axis=0)
            d_col = _axis_slope(height, *_same_surface(position, size, 1), axis=1)
    else:
        d_row = d_col = np.zeros_like(height)
    normal = np.empty(height.shape + (3,), dtype=np.float32)
    normal[..., 0] = -d_col * inv
    normal[..., 1] = d_row * inv
    normal[..., 2] = 1.0
    length = np.sqrt(np.einsum("...i,...i->...", normal, normal))
    normal /= length[..., None]
    return normal


#: the relief filter's sigma is never below this many texels: what is finer than about two
#: texels is removed instead of aliasing into texel noise
MIN_FILTER_TEXELS = 0.75


def relief_normal(height: np.ndarray, maps: BakedMaps, look: Look) -> np.ndarray:
    """The normal map of a combined height (metres): filtered with a Gaussian of
    ``look.layer.relief_filter`` metres (at least :data:`MIN_FILTER_TEXELS` texels), scaled by
    ``look.layer.normal_strength``, then :func:`normal_from_height` (no slope across UV islands);
    flat on texels no triangle samples.
    """
    layer_look = look.layer
    per_metre = texels_per_metre(maps)
    sigma = max(layer_look.relief_filter * per_metre, MIN_FILTER_TEXELS)
    relief = ops.gaussian_blur(np.asarray(height, dtype=np.float32), sigma)
    relief *= np.float32(layer_look.normal_strength)
    normal = normal_from_height(relief, maps.texel_size, maps.position)
    # texels no triangle samples have no size: the blur's tails there would be cliffs
    normal[np.asarray(maps.triangle) < 0] = (0.0, 0.0, 1.0)
    return normal


def wear_normal(
    height: np.ndarray, maps: BakedMaps, look: Look, artist_normal: np.ndarray | None = None
) -> np.ndarray:
    """The story's normal map: the relief's (:func:`relief_normal`), combined with the
    artist's normal map when there is one by :func:`reoriented_normal`."""
    normal = relief_normal(height, maps, look)
    return normal if artist_normal is None else reoriented_normal(artist_normal, normal)
