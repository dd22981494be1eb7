"""Measures of a mesh that turn settings into numbers: the texture resolution a texel density
asks for, and the long axis wood grain follows.

Pure functions on a :class:`~usdwear.arrays.mesh.MeshGeometry` (or its arrays); deterministic
(float64 throughout, fixed summation order, ties broken by axis order).
"""

from __future__ import annotations

import math

import numpy as np

from usdwear.arrays.mesh import MeshGeometry
from usdwear.arrays.udim import shift_into_first_tile
from usdwear.errors import UsageInputError

#: the range a density-derived resolution is clamped to (texels a side)
DENSITY_RESOLUTION_RANGE = (256, 8192)
#: object axes by name, in tie-breaking order
AXES = ("x", "y", "z")
#: principal moments (or axis components) closer than this, relative, count as a tie
_TIE = 1e-6
#: slack on "next power of two at or above" so 512.0000001 (float noise) stays 512
_POWER_SLACK = 1e-9


def _triangle_areas_3d(corners: np.ndarray) -> np.ndarray:
    """(m,) float64 area of each triangle of (m, 3, 3) corner positions."""
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return 0.5 * np.linalg.norm(cross, axis=1)


def _shoelace(polygons: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(k,) float64 unsigned area of polygons (k, v, 2) whose first ``counts`` vertices are
    used (the rest are ignored)."""
    k, v, _ = polygons.shape
    index = np.arange(v)
    following = (index[None, :] + 1) % np.maximum(counts[:, None], 1)
    nxt = np.take_along_axis(polygons, following[..., None].repeat(2, axis=2), axis=1)
    terms = polygons[..., 0] * nxt[..., 1] - nxt[..., 0] * polygons[..., 1]
    terms = np.where(index[None, :] < counts[:, None], terms, 0.0)
    return 0.5 * np.abs(terms.sum(axis=1))


def _clip_half_plane(polygons, counts, axis: int, bound: float, keep_below: bool):
    """Sutherland-Hodgman against ``uv[axis] <= bound`` (or ``>=``), every polygon at once."""
    k, v, _ = polygons.shape
    out = np.zeros((k, v + 1, 2))
    written = np.zeros(k, dtype=np.int64)
    rows = np.arange(k)
    sign = 1.0 if keep_below else -1.0
    for j in range(v):
        active = j < counts
        nj = np.where(counts > 0, (j + 1) % np.maximum(counts, 1), 0)
        cur, nxt = polygons[:, j], polygons[rows, nj]
        d_cur = sign * (bound - cur[:, axis])
        d_nxt = sign * (bound - nxt[:, axis])
        keep = active & (d_cur >= 0)
        out[rows[keep], written[keep]] = cur[keep]
        written += keep
        cross = active & ((d_cur >= 0) != (d_nxt >= 0))
        t = d_cur[cross] / (d_cur[cross] - d_nxt[cross])
        out[rows[cross], written[cross]] = cur[cross] + t[:, None] * (nxt[cross] - cur[cross])
        written += cross
    return out, written


def uv_area_in_tile(uvs: np.ndarray) -> float:
    """Sum of the unsigned areas of UV triangles (m, 3, 2), each clipped to the 0-1 tile, in
    units of the whole tile (overlapping islands count once per triangle). A triangle inside
    a UDIM tile counts in its own tile (:func:`usdwear.arrays.udim.shift_into_first_tile`), so
    a UDIM layout's area is the mean per tile times the tile count."""
    uvs = shift_into_first_tile(uvs)
    inside = np.all((uvs >= 0.0) & (uvs <= 1.0), axis=(1, 2))
    areas = _shoelace(uvs, np.full(len(uvs), 3))
    if not inside.all():
        polygons, counts = uvs[~inside], np.full(int((~inside).sum()), 3)
        for axis, bound, keep_below in ((0, 0.0, False), (0, 1.0, True), (1, 0.0, False),
                                        (1, 1.0, True)):  # fmt: skip
            polygons, counts = _clip_half_plane(polygons, counts, axis, bound, keep_below)
        areas[~inside] = _shoelace(polygons, counts)
    return float(areas.sum())


def surface_area_m2(geometry: MeshGeometry) -> float:
    """World-space surface area of the mesh in square metres (its transforms and the stage's
    metersPerUnit count)."""
    area = _triangle_areas_3d(geometry.corner_positions()).sum()
    return float(area) * float(geometry.meters_per_unit) ** 2


def density_texels(geometry: MeshGeometry, texel_density: float) -> float:
    """Texels a side ``texel_density`` (texels per metre) asks for on ``geometry``'s UVs,
    unrounded and unclamped: density x sqrt(world area m² / UV area used); 0 without UV area."""
    if geometry.uvs is None:
        return 0.0
    uv_area = uv_area_in_tile(geometry.uvs)
    area = surface_area_m2(geometry)
    if not (uv_area > 0 and area > 0):
        return 0.0
    return texel_density * math.sqrt(area / uv_area)


def density_resolution(geometry: MeshGeometry, texel_density: float) -> int:
    """The resolution ``texel_density`` (texels per metre) asks for on ``geometry``: the next
    power of two at or above :func:`density_texels`, clamped to
    :data:`DENSITY_RESOLUTION_RANGE`. A mesh without UV area gets the lower end (the bake
    then reports why it cannot be baked)."""
    if not (math.isfinite(texel_density) and texel_density > 0):
        raise UsageInputError("texel_density", texel_density, "must be a number > 0")
    low, high = DENSITY_RESOLUTION_RANGE
    wanted = density_texels(geometry, texel_density)
    if not wanted > 0:
        return low
    exponent = math.ceil(math.log2(wanted) - _POWER_SLACK)
    return int(min(max(2 ** max(exponent, 0), low), high))


def _surface_second_moment(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(3, 3) covariance of the surface about its area-weighted centroid (exact for flat
    triangles, so it does not change when a face is split into more triangles)."""
    corners = points[triangles]
    areas = _triangle_areas_3d(corners)
    total = areas.sum()
    centroid = (areas[:, None] * corners.mean(axis=1)).sum(axis=0) / total
    local = corners - centroid
    summed = local.sum(axis=1)
    # integral of x x^T over a triangle: A/12 (sum_i v_i v_i^T + (sum_i v_i)(sum_i v_i)^T)
    own = np.einsum("mij,mik->mjk", local, local)
    pair = np.einsum("mj,mk->mjk", summed, summed)
    return np.einsum("m,mjk->jk", areas / 12.0, own + pair) / total


def principal_axis(points: np.ndarray, triangles: np.ndarray) -> int:
    """Object axis (0 x, 1 y, 2 z) nearest the surface's longest principal axis.

    ``points`` (n, 3) in object space, ``triangles`` (m, 3) int. PCA of the area-weighted
    surface; where the two largest moments tie (a square panel, a cube) the direction is not
    defined, and the object axis with the largest spread wins instead. Ties go to x, then y,
    then z, so the answer is stable.
    """
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles)
    if len(triangles) == 0 or _triangle_areas_3d(points[triangles]).sum() <= 0:
        return 0
    moment = _surface_second_moment(points, triangles)
    values, vectors = np.linalg.eigh(moment)  # ascending
    scale = max(float(values[-1]), 1e-300)
    if values[-1] - values[-2] <= _TIE * scale:
        spread = np.diag(moment)
        return int(np.flatnonzero(spread >= spread.max() * (1 - _TIE))[0])
    direction = np.abs(vectors[:, -1])
    return int(np.flatnonzero(direction >= direction.max() * (1 - _TIE))[0])


def grain_axis_index(grain_axis: str, geometry: MeshGeometry | None) -> int:
    """``wear:grainAxis`` as the wood kernel's axis index: ``x``/``y``/``z`` directly, ``auto``
    the mesh's :func:`principal_axis` in object space (0 without geometry)."""
    if grain_axis in AXES:
        return AXES.index(grain_axis)
    if grain_axis != "auto":
        raise UsageInputError("grain_axis", grain_axis, "must be one of auto, x, y, z")
    if geometry is None:
        return 0
    return principal_axis(geometry.object_points, geometry.triangles)
