"""Polygon faces to triangles: topology checks, fan triangulation and triangle cross products.

Array kernels (numpy in, numpy out) apart from :func:`check_topology`, which asks
``UsdGeom.Mesh.ValidateTopology``.
"""

from __future__ import annotations

import numpy as np
from pxr import UsdGeom, Vt

from usdwear.usd.geometry_codes import geometry_error


def fan_triangulate(
    face_vertex_counts: np.ndarray, keep_faces: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygon faces, vectorised.

    Parameters
    ----------
    face_vertex_counts : (f,) int
        Vertices per face (USD ``faceVertexCounts``).
    keep_faces : (f,) bool, optional
        Faces to triangulate; others (holes) give no triangles. Faces with fewer than three
        vertices never give triangles.

    Returns
    -------
    corner_ids : (m, 3) int64
        Index of each triangle corner into the face-vertex list (``faceVertexIndices``, and
        any faceVarying primvar): face ``f`` with corners ``c0..c(k-1)`` gives the triangles
        ``(c0, c(i), c(i+1))`` for ``i = 1..k-2``, keeping the face's winding.
    face_indices : (m,) int32
        Face each triangle comes from.
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64)
    starts = np.cumsum(counts) - counts
    per_face = np.maximum(counts - 2, 0)
    if keep_faces is not None:
        per_face = np.where(keep_faces, per_face, 0)
    face_indices = np.repeat(np.arange(counts.size, dtype=np.int64), per_face)
    first_of_face = np.cumsum(per_face) - per_face
    fan_step = np.arange(face_indices.size, dtype=np.int64) - first_of_face[face_indices]
    apex = starts[face_indices]
    corner_ids = np.stack([apex, apex + fan_step + 1, apex + fan_step + 2], axis=1)
    return corner_ids, face_indices.astype(np.int32)


def triangle_cross(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m, 3) float64 ``(b - a) × (c - a)`` per triangle: direction of the right-handed face
    normal, length twice the area. ``points`` (n, 3), ``triangles`` (m, 3) int."""
    corners = points[triangles]
    return np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])


def check_topology(path, counts, indices, holes, point_count) -> None:
    """``WearBadTopology`` unless the (f,) counts, (k,) indices and (h,) holes (int arrays)
    fit together and ``point_count`` points."""
    if counts.size and counts.min() < 0:
        message = f"faceVertexCounts holds a negative count {counts.min()}"
        raise geometry_error(path, "WearBadTopology", message)
    valid, reason = UsdGeom.Mesh.ValidateTopology(
        _vt_ints(indices), _vt_ints(counts), int(point_count)
    )
    if not valid:
        raise geometry_error(
            path, "WearBadTopology", f"faceVertexIndices / faceVertexCounts: {reason.rstrip('.')}"
        )
    outside = holes[(holes < 0) | (holes >= counts.size)]
    if outside.size:
        raise geometry_error(
            path,
            "WearBadTopology",
            f"holeIndices holds face {int(outside[0])} but the mesh has {counts.size} faces",
        )


def _vt_ints(values: np.ndarray) -> Vt.IntArray:
    return Vt.IntArray.FromNumpy(np.ascontiguousarray(values, dtype=np.int32))
