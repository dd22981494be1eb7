"""Wear texels as points on the mesh: primvars and other UV sets read at each texel.

Every wear texel ``(r, c)`` of a :class:`~usdwear.arrays.baked.BakedMaps` names the triangle it
samples (``triangle``) and where on it (``barycentric`` ``(b1, b2)``, ``b0 = 1 - b1 - b2``).
Any per-corner attribute of that triangle is therefore known at the texel by barycentric
interpolation. Triangles of a :class:`~usdwear.arrays.mesh.MeshGeometry` come from
``face_indices`` faces; a face-varying primvar needs the face-vertex index of each triangle
corner, which the geometry does not keep, so :func:`corner_layout` rebuilds it with the same
fan triangulation, winding flip and degenerate-triangle drop as
:mod:`usdwear.usd.mesh_extraction` (and checks the result against the geometry's triangles).

A texture read through another UV set than the wear's is sampled at that set's UV of each
wear texel; its filter footprint comes from the per-triangle Jacobian of the texture UV with
respect to the wear UV (exact inside a triangle and free of the jumps finite differences
across neighbouring texels would see at UV seams).
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from usdwear.arrays.baked import BakedMaps
from usdwear.arrays.mesh import MeshGeometry
from usdwear.errors import GeometryError
from usdwear.usd.primvars import as_array, corner_primvar, find_primvar
from usdwear.usd.triangulation import fan_triangulate
from usdwear.usd.uv_sets import FALLBACK_UV_SETS


def corner_layout(prim: Usd.Prim, geometry: MeshGeometry) -> dict:
    """The triangulation of ``geometry`` as :func:`usdwear.usd.primvars.expand_to_corners`
    keyword arguments (``corner_ids`` (m, 3) face-vertex index of each triangle corner, ...).

    Raises GeometryError ``WearBadTopology`` if the prim's topology no longer gives the
    geometry's triangles (the geometry was extracted from another state of the prim)."""
    mesh = UsdGeom.Mesh(prim)
    time = geometry.time
    time = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    counts = as_array(mesh.GetFaceVertexCountsAttr().Get(time), np.int64)
    indices = as_array(mesh.GetFaceVertexIndicesAttr().Get(time), np.int64)
    holes = as_array(mesh.GetHoleIndicesAttr().Get(time), np.int64)
    keep = np.ones(counts.size, dtype=bool)
    keep[holes[(holes >= 0) & (holes < counts.size)]] = False
    corner_ids, faces = fan_triangulate(counts, keep)
    left_handed = geometry.orientation == UsdGeom.Tokens.leftHanded
    if left_handed != geometry.mirrored:
        corner_ids = corner_ids[:, [0, 2, 1]]
    triangles = indices[corner_ids]
    wanted = geometry.triangles.astype(np.int64)
    if triangles.shape != wanted.shape or not np.array_equal(triangles, wanted):
        keep_rows = _kept_rows(faces, triangles, geometry.face_indices, wanted)
        if keep_rows is None:
            raise GeometryError(
                geometry.prim_path,
                "WearBadTopology",
                "the mesh's faces no longer give the extracted triangles (re-extract the mesh)",
            )
        corner_ids = corner_ids[keep_rows]
    return {
        "corner_ids": corner_ids,
        "triangles": wanted,
        "face_indices": geometry.face_indices.astype(np.int64),
        "face_count": int(counts.size),
        "point_count": int(geometry.object_points.shape[0]),
        "corner_count": int(indices.size),
    }


#: dropped triangles :func:`_greedy_rows` looks for one by one before sorting every row
GREEDY_DROPS = 32


def _greedy_rows(full: np.ndarray, kept: np.ndarray) -> np.ndarray | None:
    """The rows of ``full`` that ``kept`` is, matched in order (each kept row to the first
    equal row after the previous match); None if more than :data:`GREEDY_DROPS` rows were
    dropped or ``kept`` is no subsequence. One array comparison per dropped row: a mesh drops
    a handful of zero-area triangles, where sorting all rows cost ~0.2 s a 50 k-face mesh."""
    offset = np.zeros(len(kept), dtype=np.int64)
    shift = start = 0
    while True:
        if shift + len(kept) > len(full):
            return None
        differs = np.flatnonzero(
            (full[start + shift : shift + len(kept)] != kept[start:]).any(axis=1)
        )
        if not differs.size:
            return np.arange(len(kept), dtype=np.int64) + offset
        start += int(differs[0])
        shift += 1
        if shift > min(GREEDY_DROPS, len(full) - len(kept)):
            return None
        offset[start:] += 1


def _kept_rows(all_faces, all_triangles, faces, triangles) -> np.ndarray | None:
    """Rows of the full triangulation that the geometry kept (it drops zero-area triangles,
    keeping order), or None if the geometry's triangles are not such a subsequence."""
    full = np.column_stack([all_faces, all_triangles])
    kept = np.column_stack([faces, triangles])
    rows = _greedy_rows(full, kept)
    if rows is not None:
        return rows
    # one 64-bit key per row (np.unique of rows sorts them as byte strings: ~30x slower); a
    # collision could only pair rows that differ, which the last check below refuses
    both = _row_keys(np.concatenate([full, kept]))
    full_keys, kept_keys = both[: len(full)], both[len(full) :]
    if len(full_keys) == 0:
        return None
    order = np.argsort(full_keys, kind="stable")
    first = np.searchsorted(full_keys[order], kept_keys)
    # identical triangles of one face: the n-th kept copy is the n-th full copy
    rank = _rank_within_groups(kept_keys)
    position = first + rank
    if np.any(position >= len(order)):
        return None
    rows = order[position]
    if not np.array_equal(full[rows], kept) or np.any(np.diff(rows) <= 0):
        return None
    return rows


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """A uint64 hash of each (n, k) int64 row (a multiply-xorshift mix of its columns)."""
    key = np.zeros(len(rows), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for column in rows.T:
            key ^= column.astype(np.uint64)
            key *= np.uint64(0x9E3779B97F4A7C15)
            key ^= key >> np.uint64(29)
    return key


def _rank_within_groups(keys: np.ndarray) -> np.ndarray:
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    starts = np.r_[0, np.nonzero(np.diff(sorted_keys))[0] + 1]
    group_start = np.repeat(starts, np.diff(np.r_[starts, len(keys)]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(keys)) - group_start
    return rank


class MeshSamples:
    """What the material networks read of one mesh at its wear texels.

    Parameters
    ----------
    prim : Usd.Prim
        The Mesh prim ``geometry`` was extracted from.
    geometry : MeshGeometry
        Its extracted geometry (``uvs`` are the wear UV set, ``uv_set`` its name).
    maps : BakedMaps
        The wear bake: ``triangle`` and ``barycentric`` per texel.

    Attributes
    ----------
    texels : (k,) int64
        Flat indices (``row * N + col``) of the texels that sample a triangle.
    triangle : (k,) int64
    weights : (k, 3) float64
        Barycentric ``(b0, b1, b2)``.
    face : (k,) int64
        Source face of each texel (what GeomSubsets select).
    """

    def __init__(self, prim: Usd.Prim, geometry: MeshGeometry, maps: BakedMaps):
        self.prim = prim
        self.geometry = geometry
        self.resolution = int(maps.resolution)
        triangle = np.asarray(maps.triangle).reshape(-1).astype(np.int64)
        self.texels = np.nonzero(triangle >= 0)[0]
        self.triangle = triangle[self.texels]
        b12 = np.asarray(maps.barycentric, dtype=np.float64).reshape(-1, 2)[self.texels]
        self.weights = np.column_stack([1.0 - b12.sum(axis=1), b12])
        self.face = geometry.face_indices.astype(np.int64)[self.triangle]
        self.wear_uv_set = geometry.uv_set
        self._layout: dict | None = None
        self._corner_cache: dict = {}
        time = geometry.time
        self.time = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)

    @property
    def layout(self) -> dict:
        if self._layout is None:
            self._layout = corner_layout(self.prim, self.geometry)
        return self._layout

    def corner_values(self, name: str, width: int | None):
        """(m, 3[, width]) float64 values of ``primvars:<name>`` per triangle corner, or None
        when the primvar is missing (GeometryError ``WearBadPrimvar`` when it is unusable)."""
        key = (name, width)
        if key not in self._corner_cache:
            if name == self.wear_uv_set and width == 2 and self.geometry.uvs is not None:
                values = self.geometry.uvs.astype(np.float64)
            else:
                primvar = find_primvar(UsdGeom.PrimvarsAPI(self.prim), name)
                values = None
                if primvar is not None:
                    values = corner_primvar(
                        primvar, width, self.time, self.layout, self.geometry.prim_path
                    )
            self._corner_cache[key] = values
        return self._corner_cache[key]

    def interpolate(self, corners: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(len(rows), ...) barycentric interpolation of (m, 3, ...) corner values."""
        picked = corners[self.triangle[rows]]
        return np.einsum("kj,kj...->k...", self.weights[rows], picked)

    def default_uv_set(self) -> str | None:
        """The set a texture without a texcoord reads: ``st`` (or the usual other names)."""
        for name in FALLBACK_UV_SETS:
            if self.corner_values(name, 2) is not None:
                return name
        return self.wear_uv_set

    def uv_jacobian(self, name: str) -> np.ndarray | None:
        """(m, 2, 2) d(uv of ``name``) / d(wear uv) per triangle (zero where the wear UV
        triangle is degenerate), or None when the set is missing."""
        key = ("jacobian", name)
        if key not in self._corner_cache:
            target = self.corner_values(name, 2)
            jacobian = None
            if target is not None:
                wear = self.geometry.uvs.astype(np.float64)
                wear_edges = np.stack([wear[:, 1] - wear[:, 0], wear[:, 2] - wear[:, 0]], axis=2)
                edges = np.stack([target[:, 1] - target[:, 0], target[:, 2] - target[:, 0]], 2)
                # 2 x 2 determinant, inverse and product spelled out (LAPACK and BLAS round
                # by the CPU)
                w = wear_edges
                determinant = w[:, 0, 0] * w[:, 1, 1] - w[:, 0, 1] * w[:, 1, 0]
                usable = np.abs(determinant) > 1e-14
                scale = np.divide(1.0, determinant, out=np.zeros_like(determinant), where=usable)
                inverse = (
                    np.stack(
                        [
                            np.stack([w[:, 1, 1], -w[:, 0, 1]], axis=1),
                            np.stack([-w[:, 1, 0], w[:, 0, 0]], axis=1),
                        ],
                        axis=1,
                    )
                    * scale[:, None, None]
                )
                jacobian = (
                    edges[:, :, 0:1] * inverse[:, None, 0, :]
                    + edges[:, :, 1:2] * inverse[:, None, 1, :]
                )
            self._corner_cache[key] = jacobian
        return self._corner_cache[key]
