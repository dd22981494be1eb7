"""Per-sample surface attributes: position, shading and geometric normal, up-facing, texel size.

All functions take the triangle and barycentric of each sample (see
:class:`usdwear.bake.lookup.TexelLookup`) and return one value per sample.
"""

from __future__ import annotations

import numpy as np

#: samples interpolated per chunk
CHUNK = 1 << 20


def corner_weights(barycentric: np.ndarray) -> np.ndarray:
    """(k, 3) float64 corner weights ``(1 - b1 - b2, b1, b2)`` from (k, 2) barycentrics."""
    b = np.asarray(barycentric, dtype=np.float64)
    return np.column_stack([1.0 - b[:, 0] - b[:, 1], b[:, 0], b[:, 1]])


def interpolate_corners(corner_values: np.ndarray, triangle, barycentric) -> np.ndarray:
    """(k, d) float32 per-sample value from per-corner values (m, 3, d).

    Interpolated in float64, in chunks of :data:`CHUNK` samples (bounded temporaries).
    """
    corner_values = np.asarray(corner_values)
    out = np.empty((len(triangle), corner_values.shape[-1]), dtype=np.float32)
    for lo in range(0, len(triangle), CHUNK):
        hi = min(len(triangle), lo + CHUNK)
        weights = corner_weights(barycentric[lo:hi])
        out[lo:hi] = np.einsum("kc,kcd->kd", weights, corner_values[triangle[lo:hi]])
    return out


def unit(vectors: np.ndarray) -> np.ndarray:
    """Rows of ``vectors`` (k, 3) scaled to unit length (zero rows stay zero)."""
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.where(length > 0, length, 1.0)


def shading_normals(corner_normals, triangle, barycentric) -> np.ndarray:
    """(k, 3) float32 unit interpolated shading normal per sample."""
    corner_normals = np.asarray(corner_normals)
    out = np.empty((len(triangle), 3), dtype=np.float32)
    for lo in range(0, len(triangle), CHUNK):
        hi = min(len(triangle), lo + CHUNK)
        weights = corner_weights(barycentric[lo:hi])
        blended = np.einsum("kc,kcd->kd", weights, corner_normals[triangle[lo:hi]])
        out[lo:hi] = unit(blended)
    return out


def geometric_normals(corner_positions, corner_normals) -> np.ndarray:
    """(m, 3) float64 unit face normal per triangle, flipped to the side of its shading normals.

    Meshes whose winding disagrees with their authored normals still get a geometric normal on
    the shaded side (used for ray offsets).
    """
    p = np.asarray(corner_positions, dtype=np.float64)
    face = unit(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    shading = np.asarray(corner_normals, dtype=np.float64).sum(axis=1)
    flip = np.einsum("md,md->m", face, shading) < 0
    face[flip] *= -1.0
    return face


def texel_sizes(corner_positions, uvs, resolution: int, meters_per_unit: float) -> np.ndarray:
    """(m,) float64 surface length of one texel on each triangle, in metres.

    The UV -> surface Jacobian ``J`` (3 x 2) of a triangle maps a texel (``1/N`` square in UV)
    to a parallelogram of area ``sqrt(det(J^T J)) / N^2``; its square root is the texel's edge
    length (the geometric mean of the stretch along u and t). Triangles with no UV area get
    ``inf`` (they own no texel).
    """
    p = np.asarray(corner_positions, dtype=np.float64)
    uv = np.asarray(uvs, dtype=np.float64)
    world_area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        stretch = np.where(uv_area > 0, world_area / uv_area, np.inf)
    return np.sqrt(stretch) / resolution * meters_per_unit
