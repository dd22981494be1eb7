"""Normals per triangle corner: authored ones read into world space, or computed.

Computed normals are area-weighted averages over the triangles around each *welded* vertex
(points at the same position, so UV seams do not show), split at creases
(:data:`CREASE_ANGLE_DEGREES`); :func:`face_corner_normals` is the cheap faceted variant.
Everything but :func:`read_authored_normals` is an array kernel.
"""

from __future__ import annotations

import math

import numpy as np

from usdwear.kernels.fixedmath import matmul3
from usdwear.usd.primvars import as_array, expand_to_corners, find_primvar
from usdwear.usd.triangulation import triangle_cross

#: points closer than this fraction of the bounds diagonal are the same vertex for smoothing
WELD_RELATIVE_TOLERANCE = 1e-6
#: faces meeting at a sharper dihedral angle keep a hard edge in computed normals
CREASE_ANGLE_DEGREES = 60.0
#: (corner, neighbour) pairs formed per pass in normal smoothing, bounds memory on big fans
SMOOTHING_PAIR_CHUNK = 4_000_000


def weld_vertices(points: np.ndarray, tolerance: float) -> np.ndarray:
    """(n,) int64 id shared by points that fall into the same ``tolerance``-sized grid cell.

    ``tolerance <= 0`` welds exact duplicates only. Points closer than ``tolerance`` can
    straddle a cell border and stay apart: that costs a visible seam in computed normals,
    never wrong geometry.
    """
    if points.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    if tolerance <= 0:
        _, welded = np.unique(points, axis=0, return_inverse=True)
        return welded.reshape(-1).astype(np.int64)
    cells = np.floor((points - points.min(axis=0)) / tolerance).astype(np.int64)
    span = cells.max(axis=0) + 1
    if float(np.prod(span.astype(np.float64))) < 2.0**62:
        # one int64 key per cell: a 1-D unique is much faster than a row-wise one
        keys = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
        _, welded = np.unique(keys, return_inverse=True)
    else:
        _, welded = np.unique(cells, axis=0, return_inverse=True)
    return welded.reshape(-1).astype(np.int64)


def _sum_per_index(index: np.ndarray, vectors: np.ndarray, size: int) -> np.ndarray:
    """(size, 3) float64 sum of the (k, 3) ``vectors`` rows sharing each value of ``index``."""
    return np.stack(
        [np.bincount(index, weights=vectors[:, axis], minlength=size) for axis in range(3)],
        axis=1,
    )


def smooth_corner_normals(
    points: np.ndarray,
    triangles: np.ndarray,
    *,
    crease_angle_degrees: float = CREASE_ANGLE_DEGREES,
    weld_tolerance: float = 0.0,
) -> np.ndarray:
    """Area-weighted smooth normals per triangle corner, split at creases.

    The normal at corner ``(t, v)`` is the normalised sum of ``triangle_cross`` (area-weighted
    face normal) over every triangle ``s`` touching the welded vertex of ``v`` whose unit
    normal is within ``crease_angle_degrees`` of triangle ``t``'s. A cube stays faceted; a
    finely tessellated sphere is smooth; UV seams (split points at one position) are welded.

    Vertices whose faces all lie within half the crease angle of their mean normal need no
    pairwise test (every pair is then within the crease angle) and take the plain
    area-weighted vertex normal; only the corners of the other vertices are compared pairwise
    (cost: the sum of their valences squared).

    Parameters
    ----------
    points : (n, 3) float64
    triangles : (m, 3) int, no degenerate triangles (zero-area ones get zero normals).
    crease_angle_degrees : float
        Dihedral angle above which an edge stays hard.
    weld_tolerance : float
        Points within this distance (stage units) count as one vertex; 0 welds only exact
        duplicates.

    Returns
    -------
    (m, 3, 3) float32 unit normals.
    """
    cross = triangle_cross(points, triangles)
    unit_face, _ = normalise_rows(cross)
    welded = weld_vertices(points, weld_tolerance)
    vertex_count = int(welded.max(initial=-1)) + 1
    corner_vertex = welded[triangles].reshape(-1)
    corner_triangle = np.repeat(np.arange(triangles.shape[0], dtype=np.int64), 3)
    corner_face = np.repeat(cross, 3, axis=0)
    corner_unit_face = np.repeat(unit_face, 3, axis=0)

    vertex_mean, _ = normalise_rows(_sum_per_index(corner_vertex, corner_face, vertex_count))
    half_crease = math.cos(math.radians(crease_angle_degrees) / 2.0)
    spread = np.einsum("ij,ij->i", corner_unit_face, vertex_mean[corner_vertex]) < half_crease
    crease_vertex = np.zeros(vertex_count, dtype=bool)
    crease_vertex[corner_vertex[spread]] = True
    summed = vertex_mean[corner_vertex]  # fast path; crease corners are replaced below

    creased = np.flatnonzero(crease_vertex[corner_vertex])
    if creased.size:
        order = creased[np.argsort(corner_vertex[creased], kind="stable")]
        sorted_vertex = corner_vertex[order]
        group_start = np.searchsorted(sorted_vertex, sorted_vertex, side="left")
        group_size = np.searchsorted(sorted_vertex, sorted_vertex, side="right") - group_start
        cos_limit = math.cos(math.radians(crease_angle_degrees))
        crease_sum = np.zeros((order.size, 3), dtype=np.float64)
        pair_ends = np.cumsum(group_size)
        begin = 0
        while begin < order.size:
            # sorted corners [begin, end): their pair count stays near the chunk size
            limit = (pair_ends[begin - 1] if begin else 0) + SMOOTHING_PAIR_CHUNK
            end = max(int(np.searchsorted(pair_ends, limit, side="right")), begin + 1)
            sizes = group_size[begin:end]
            source = np.repeat(np.arange(begin, end, dtype=np.int64), sizes)
            first_pair = np.cumsum(sizes) - sizes
            offset = np.arange(source.size, dtype=np.int64) - np.repeat(first_pair, sizes)
            partner = group_start[source] + offset
            tri_a = corner_triangle[order[source]]
            tri_b = corner_triangle[order[partner]]
            smooth = np.einsum("ij,ij->i", unit_face[tri_a], unit_face[tri_b]) >= cos_limit
            crease_sum += _sum_per_index(source[smooth], cross[tri_b[smooth]], order.size)
            begin = end
        summed[order] = crease_sum
    unit, _ = normalise_rows(summed)
    return unit.reshape(-1, 3, 3).astype(np.float32)


def face_corner_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m, 3, 3) float32 unit face normal repeated at each corner (zero for zero area)."""
    cross = triangle_cross(points, triangles)
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    unit = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
    return np.repeat(unit[:, None, :], 3, axis=1).astype(np.float32)


def normalise_rows(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit rows of (k, 3) ``vectors`` and a (k,) mask of rows that could be normalised."""
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    usable = np.isfinite(length[..., 0]) & (length[..., 0] > 0)
    unit = np.divide(vectors, length, out=np.zeros_like(vectors), where=usable[..., None])
    return unit, usable


def read_authored_normals(mesh, primvars, time, layout, linear_inverse_t, issues):
    """Authored normals per corner in world space (None if none), with an unusable mask."""
    primvar = find_primvar(primvars, "normals")
    if primvar is not None and primvar.GetAttr().GetPrim() == mesh.GetPrim():
        source = primvar.GetName()
        values, interpolation = primvar.ComputeFlattened(time), primvar.GetInterpolation()
        element_size = primvar.GetElementSize()
    else:
        attribute = mesh.GetNormalsAttr()
        if not attribute.HasValue():
            return None, None, "computed"
        source = "normals"
        values, interpolation = attribute.Get(time), mesh.GetNormalsInterpolation()
        element_size = 1
    try:
        if values is None or element_size != 1:
            raise ValueError("no values, or elementSize is not 1")
        local = expand_to_corners(as_array(values, np.float64, 3), interpolation, **layout)
    except ValueError as exc:
        issues.warn("WearBadNormals", f"{source}: {exc}; computing normals instead")
        return None, None, "computed"
    world = matmul3(local.reshape(-1, 3), linear_inverse_t)
    unit, usable = normalise_rows(world)
    if not usable.all():
        issues.warn(
            "WearBadNormals",
            f"{source}: {int((~usable).sum())} corners have zero or non-finite normals; "
            "computed ones are used there",
        )
    return unit.reshape(-1, 3, 3), usable.reshape(-1, 3), source
