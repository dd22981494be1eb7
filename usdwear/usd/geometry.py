"""Read ``UsdGeom.Mesh`` prims into pure-array :class:`~usdwear.geometry.MeshGeometry`.

This is the only module that touches ``pxr`` for geometry. The pxr-facing functions
(:func:`extract_mesh`, :func:`scene_meshes`) read attributes and hand plain numpy arrays to
the array kernels below them (:func:`fan_triangulate`, :func:`expand_to_corners`,
:func:`triangle_cross`, :func:`smooth_corner_normals`, ...), which know nothing of prims.

What extraction does, in order:

1. Points, ``faceVertexCounts``, ``faceVertexIndices``, ``holeIndices`` and ``orientation``
   are read at ``time`` (see *Time samples* below); ``UsdGeom.Mesh.ValidateTopology`` checks
   them (``WearBadTopology``), non-finite points raise ``WearNonFinitePoints``.
2. Faces are fan-triangulated (corner 0 with every following edge, as Hydra does by default:
   concave n-gons triangulate wrongly there too). Faces in ``holeIndices`` and faces with fewer
   than three vertices are dropped.
3. Winding is made right-handed (counter-clockwise seen from the normal's side): flipped for
   ``orientation = "leftHanded"`` and flipped again when the local-to-world transform mirrors
   (negative determinant), as renderers do.
4. Points go to world space through ``UsdGeom.XformCache``. Triangles with (near) zero world
   area are dropped with a warning (``WearDegenerateTriangles``); none left raises
   ``WearDegenerateMesh``.
5. UVs (``primvars:<uv_set>``, any interpolation, indexed or not) become one (u, v) per
   triangle corner. When the primvar is missing the set is looked up, in order, in the
   ``UsdPrimvarReader_float2`` ``varname`` inputs of the bound material, then ``st``, ``st0``,
   ``UVMap``, ``map1``; the name used is ``extras["uv_set"]``.
6. Normals: ``primvars:normals`` (wins, as in UsdGeom) or ``normals``, any interpolation,
   transformed by the inverse transpose of the world transform. Otherwise (or where authored
   normals are zero or not finite) they are computed: area-weighted averages over the
   triangles around each *welded* vertex (points at the same position, so UV seams do not
   show), split at creases: a triangle only contributes to a corner when its face normal is
   within :data:`CREASE_ANGLE_DEGREES` of the corner's own face. ``smooth_normals=False``
   gives plain face normals (cheaper; occluders need no more).
7. ``primvars:wear:usage`` (float, any interpolation, inherited from ancestors too) gives
   ``corner_usage``.

The mesh is read as its control cage: subdivision (``subdivisionScheme``) is not applied.

Time samples
------------
Geometry is baked at one instant. Points are read at ``time``; when ``time`` is the default
time code and the points have no default value, the earliest time sample is used instead
(USD itself would return nothing). Points that really vary (two or more samples) give the
warning ``WearTimeSampledPoints`` naming the time used. ``extras["time"]`` is the time code
read (``None`` for the default).

Errors and warnings
-------------------
Errors raise :class:`usdwear.errors.GeometryError` with a stable ``code``; warnings are
logged and listed in ``extras["warnings"]`` as ``(code, message)`` tuples; ``strict=True``
raises them as errors too. The codes, shared with ``usdwear validate``, are listed in
:data:`GEOMETRY_CODES`. With ``require_uvs=False`` (meshes read only as occluders) UVs and
usage are not read at all: their codes cannot occur and ``uvs`` / ``corner_usage`` are None.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade, Vt

from usdwear.errors import GeometryError
from usdwear.geometry import MeshGeometry
from usdwear.usd.stage import stage_meters_per_unit, stage_up_axis

__all__ = [
    "GEOMETRY_CODES",
    "GeometryCode",
    "extract_mesh",
    "scene_meshes",
    "stage_meters_per_unit",
    "stage_up_axis",
    "fan_triangulate",
    "expand_to_corners",
    "triangle_cross",
    "smooth_corner_normals",
    "material_uv_sets",
]

logger = logging.getLogger(__name__)

#: the primvar name tried first, and the UV set names real assets use (USD_NOTES)
DEFAULT_UV_SET = "st"
FALLBACK_UV_SETS = ("st", "st0", "UVMap", "map1")
#: painted usage read per corner when present (DESIGN: usage from vertex colour)
USAGE_PRIMVAR = "wear:usage"
#: UVs may stray this far outside [0, 1] (float round-off in DCC exports) before it is an error
UV_RANGE_TOLERANCE = 1e-4
#: total UV area (in units of the whole [0, 1]² square) at or below which nothing can be baked
ZERO_UV_AREA = 1e-10
#: a triangle is degenerate when twice its area is below this times the squared bounds diagonal
DEGENERATE_RELATIVE_AREA = 1e-14
#: points closer than this fraction of the bounds diagonal are the same vertex for smoothing
WELD_RELATIVE_TOLERANCE = 1e-6
#: faces meeting at a sharper dihedral angle keep a hard edge in computed normals
CREASE_ANGLE_DEGREES = 60.0
#: (corner, neighbour) pairs formed per pass in normal smoothing, bounds memory on big fans
SMOOTHING_PAIR_CHUNK = 4_000_000
#: shader id of the reader that names a material's UV set
PRIMVAR_READER_ID = "UsdPrimvarReader_float2"

ERROR = "error"
WARNING = "warning"


@dataclass(frozen=True)
class GeometryCode:
    """One stable issue code: whether it stops a bake, what it means and how to fix it."""

    code: str
    severity: str
    description: str
    fix: str


_CODES = (
    GeometryCode(
        "WearNotAMesh", ERROR, "the prim is not a defined UsdGeom.Mesh", "point wear at a mesh"
    ),
    GeometryCode(
        "WearUnloadedPayload",
        ERROR,
        "the prim sits in (or is) a payload that is not loaded, so its geometry is unknown",
        "load the payload (Usd.Stage.Open(..., Usd.Stage.LoadAll) or stage.Load(path))",
    ),
    GeometryCode(
        "WearBadTopology",
        ERROR,
        "faceVertexCounts / faceVertexIndices / holeIndices do not fit together or the points",
        "re-export the mesh; UsdGeom.Mesh.ValidateTopology names the first inconsistency",
    ),
    GeometryCode(
        "WearNonFinitePoints",
        ERROR,
        "points (or the world transform) hold NaN or infinity",
        "fix or re-export the points; check the transforms above the mesh",
    ),
    GeometryCode(
        "WearDegenerateMesh",
        ERROR,
        "no triangle with a non-zero area is left after triangulation and hole removal",
        "give the mesh real faces, or exclude it from wear",
    ),
    GeometryCode(
        "WearMissingUVs",
        ERROR,
        "no UV set found: neither the requested primvar, the material's reader nor the "
        "usual names (st, st0, UVMap, map1)",
        "author a float2 primvar (faceVarying texCoord2f[] primvars:st) or set wear:uvSet",
    ),
    GeometryCode(
        "WearBadPrimvar",
        ERROR,
        "a primvar (UVs or wear:usage) has an unknown interpolation, element size, or a number "
        "of values that does not match its interpolation",
        "re-author the primvar with as many values as its interpolation needs",
    ),
    GeometryCode(
        "WearUVOutOfRange",
        ERROR,
        f"UVs lie outside [0, 1] by more than {UV_RANGE_TOLERANCE:g} (or are not finite); "
        "wear textures are single-tile",
        "lay the UV set out inside the 0-1 square (no UDIM tiles, no wrapping)",
    ),
    GeometryCode(
        "WearZeroUVArea",
        ERROR,
        "all triangles have zero area in UV space, so no texel maps onto the surface",
        "unwrap the mesh (every face collapsed to a point or a line in UV space)",
    ),
    GeometryCode(
        "WearTimeSampledPoints",
        WARNING,
        "points vary over time; the bake uses one instant (extras['time'])",
        "author a default (rest) value for points: process bakes that, else the earliest sample",
    ),
    GeometryCode(
        "WearDegenerateTriangles",
        WARNING,
        "some faces have fewer than three vertices or triangles have zero area; they are dropped",
        "clean the mesh (merge by distance, delete degenerate faces)",
    ),
    GeometryCode(
        "WearUVSetFallback",
        WARNING,
        "the requested UV set is missing; another one was used (extras['uv_set'])",
        "set wear:uvSet to the UV set the asset really uses",
    ),
    GeometryCode(
        "WearBadNormals",
        WARNING,
        "authored normals are unusable (wrong count, zero or not finite); computed ones are used",
        "re-author normals or remove them",
    ),
    GeometryCode(
        "WearOccluderSkipped",
        WARNING,
        "a mesh of the stage could not be read as an occluder and does not shadow others",
        "fix the mesh (see the code of the underlying error)",
    ),
)

#: every code extraction can report, keyed by code; stable identifiers shared with validation
GEOMETRY_CODES: dict[str, GeometryCode] = {entry.code: entry for entry in _CODES}


# --------------------------------------------------------------------------------------------
# array kernels (no pxr)
# --------------------------------------------------------------------------------------------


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


#: interpolations whose values are given per point
_PER_POINT = (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying)


def expand_to_corners(
    values: np.ndarray,
    interpolation: str,
    *,
    corner_ids: np.ndarray,
    triangles: np.ndarray,
    face_indices: np.ndarray,
    face_count: int,
    point_count: int,
    corner_count: int,
) -> np.ndarray:
    """Expand (already flattened) primvar values to one value per triangle corner.

    Parameters
    ----------
    values : (k, ...) array
        Flattened primvar values (indices applied).
    interpolation : str
        ``constant``, ``uniform`` (per face), ``vertex`` / ``varying`` (per point) or
        ``faceVarying`` (per face-vertex).
    corner_ids : (m, 3) int
        Face-vertex index of each triangle corner (from :func:`fan_triangulate`).
    triangles : (m, 3) int
        Point index of each triangle corner.
    face_indices : (m,) int
        Source face of each triangle.
    face_count, point_count, corner_count : int
        Number of faces, points and face-vertices of the mesh, to check ``k``.

    Returns
    -------
    (m, 3, ...) array, same dtype as ``values``.

    Raises
    ------
    ValueError
        Unknown interpolation or a number of values that does not match it.
    """
    values = np.asarray(values)
    if interpolation == UsdGeom.Tokens.constant:
        if values.shape[0] < 1:
            raise ValueError("constant interpolation needs one value, got none")
        shape = (corner_ids.shape[0], 3, *values.shape[1:])
        return np.broadcast_to(values[0], shape).copy()
    if interpolation == UsdGeom.Tokens.uniform:
        needed, lookup = face_count, np.repeat(face_indices[:, None], 3, axis=1)
    elif interpolation in _PER_POINT:
        needed, lookup = point_count, triangles
    elif interpolation == UsdGeom.Tokens.faceVarying:
        needed, lookup = corner_count, corner_ids
    else:
        raise ValueError(f"unknown interpolation {interpolation!r}")
    if values.shape[0] != needed:
        got = values.shape[0]
        raise ValueError(f"{interpolation} interpolation needs {needed} values, got {got}")
    return values[lookup]


def triangle_cross(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m, 3) float64 ``(b - a) × (c - a)`` per triangle: direction of the right-handed face
    normal, length twice the area. ``points`` (n, 3), ``triangles`` (m, 3) int."""
    corners = points[triangles]
    return np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])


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
    unit_face, _ = _normalise_rows(cross)
    welded = weld_vertices(points, weld_tolerance)
    vertex_count = int(welded.max(initial=-1)) + 1
    corner_vertex = welded[triangles].reshape(-1)
    corner_triangle = np.repeat(np.arange(triangles.shape[0], dtype=np.int64), 3)
    corner_face = np.repeat(cross, 3, axis=0)
    corner_unit_face = np.repeat(unit_face, 3, axis=0)

    vertex_mean, _ = _normalise_rows(_sum_per_index(corner_vertex, corner_face, vertex_count))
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
    unit, _ = _normalise_rows(summed)
    return unit.reshape(-1, 3, 3).astype(np.float32)


def face_corner_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m, 3, 3) float32 unit face normal repeated at each corner (zero for zero area)."""
    cross = triangle_cross(points, triangles)
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    unit = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
    return np.repeat(unit[:, None, :], 3, axis=1).astype(np.float32)


def uv_triangle_areas(uvs: np.ndarray) -> np.ndarray:
    """(m,) float64 unsigned UV-space area of each triangle; ``uvs`` (m, 3, 2)."""
    uv = uvs.astype(np.float64)
    edge_1 = uv[:, 1] - uv[:, 0]
    edge_2 = uv[:, 2] - uv[:, 0]
    return 0.5 * np.abs(edge_1[:, 0] * edge_2[:, 1] - edge_1[:, 1] * edge_2[:, 0])


def _normalise_rows(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit rows of (k, 3) ``vectors`` and a (k,) mask of rows that could be normalised."""
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    usable = np.isfinite(length[..., 0]) & (length[..., 0] > 0)
    unit = np.divide(vectors, length, out=np.zeros_like(vectors), where=usable[..., None])
    return unit, usable


# --------------------------------------------------------------------------------------------
# USD side
# --------------------------------------------------------------------------------------------


class _Issues:
    """Collects the warnings of one extraction; raises them at once in strict mode."""

    def __init__(self, prim_path: str, strict: bool):
        self.prim_path = prim_path
        self.strict = strict
        self.items: list[tuple[str, str]] = []

    def warn(self, code: str, message: str) -> None:
        if self.strict:
            raise _error(self.prim_path, code, message)
        logger.warning("<%s> %s: %s", self.prim_path, code, message)
        self.items.append((code, message))


def _error(prim_path: str, code: str, message: str) -> GeometryError:
    """A GeometryError whose message ends with the documented fix for ``code``."""
    entry = GEOMETRY_CODES[code]
    return GeometryError(prim_path, code, f"{message}; fix: {entry.fix}")


def _array(value, dtype, width: int | None = None) -> np.ndarray:
    """A Vt array (or None) as a numpy array of ``dtype``; (k, width) when ``width`` is set."""
    if value is None:
        shape = (0,) if width is None else (0, width)
        return np.zeros(shape, dtype=dtype)
    result = np.asarray(value, dtype=dtype)
    if width is not None:
        result = result.reshape(-1, width)
    return result


def _resolve_time(points_attr: Usd.Attribute, time: Usd.TimeCode, issues: _Issues):
    """The time code to read the mesh at, and a warning when points vary over time."""
    samples = points_attr.GetTimeSamples()
    if not samples:
        return time
    used = time
    if time.IsDefault() and points_attr.Get(time) is None:
        used = Usd.TimeCode(samples[0])
    if len(samples) > 1:
        shown = "default" if used.IsDefault() else f"{used.GetValue():g}"
        issues.warn(
            "WearTimeSampledPoints",
            f"points has {len(samples)} time samples ({samples[0]:g}..{samples[-1]:g}); "
            f"baking at time {shown}",
        )
    return used


def material_uv_sets(prim: Usd.Prim) -> list[str]:
    """UV set names the material bound to ``prim`` reads, in the material's prim order.

    Looks at every ``UsdPrimvarReader_float2`` in the bound material (interface connections
    resolved) and returns its ``inputs:varname`` values, without duplicates.
    """
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not material:
        return []
    names: list[str] = []
    shaders = Usd.PrimRange(material.GetPrim(), Usd.TraverseInstanceProxies())
    for shader_prim in shaders:
        shader = UsdShade.Shader(shader_prim)
        if not shader or shader.GetShaderId() != PRIMVAR_READER_ID:
            continue
        varname = shader.GetInput("varname")
        if not varname:
            continue
        for attribute in varname.GetValueProducingAttributes():
            value = attribute.Get()
            if value and str(value) not in names:
                names.append(str(value))
    return names


def _find_primvar(primvars: UsdGeom.PrimvarsAPI, name: str) -> UsdGeom.Primvar | None:
    """The primvar ``name`` on the prim or inherited (constant) from an ancestor, if valued."""
    if not UsdGeom.Primvar.IsValidPrimvarName("primvars:" + name):
        return None
    primvar = primvars.FindPrimvarWithInheritance(name)
    if primvar and primvar.HasValue():
        return primvar
    return None


def _resolve_uv_primvar(
    prim: Usd.Prim, primvars: UsdGeom.PrimvarsAPI, uv_set: str, issues: _Issues
) -> tuple[str, UsdGeom.Primvar]:
    primvar = _find_primvar(primvars, uv_set)
    if primvar is not None:
        return uv_set, primvar
    candidates = [*material_uv_sets(prim), *FALLBACK_UV_SETS]
    for name in candidates:
        if name == uv_set:
            continue
        primvar = _find_primvar(primvars, name)
        if primvar is not None:
            message = f"primvars:{uv_set} not found; using primvars:{name}"
            if uv_set == DEFAULT_UV_SET:
                logger.info("<%s> %s", issues.prim_path, message)
            else:
                issues.warn("WearUVSetFallback", message)
            return name, primvar
    tried = ", ".join(dict.fromkeys([uv_set, *candidates]))
    message = f"primvars:{uv_set} = None: no UV set found (tried {tried})"
    raise _error(issues.prim_path, "WearMissingUVs", message)


def _corner_primvar(primvar: UsdGeom.Primvar, width: int | None, time, layout: dict, path: str):
    """Flatten ``primvar`` and expand it per triangle corner; GeometryError on mismatch."""
    name = primvar.GetName()
    interpolation = primvar.GetInterpolation()
    if primvar.GetElementSize() != 1:
        raise _error(
            path, "WearBadPrimvar", f"{name} elementSize = {primvar.GetElementSize()}: must be 1"
        )
    flattened = primvar.ComputeFlattened(time)
    if flattened is None:
        raise _error(path, "WearBadPrimvar", f"{name}: indices do not fit its values")
    try:
        values = _array(flattened, np.float64, width)
    except (TypeError, ValueError) as exc:
        kind = primvar.GetTypeName()
        raise _error(path, "WearBadPrimvar", f"{name} of type {kind}: not usable ({exc})") from None
    try:
        return expand_to_corners(values, interpolation, **layout)
    except ValueError as exc:
        raise _error(path, "WearBadPrimvar", f"{name}: {exc}") from None


def _read_uvs(prim, primvars, uv_set, time, layout, issues) -> tuple[str, np.ndarray]:
    path = issues.prim_path
    name, primvar = _resolve_uv_primvar(prim, primvars, uv_set, issues)
    uvs = _corner_primvar(primvar, 2, time, layout, path)
    low, high = -UV_RANGE_TOLERANCE, 1.0 + UV_RANGE_TOLERANCE
    bad = ~np.all(np.isfinite(uvs) & (uvs >= low) & (uvs <= high), axis=(1, 2))
    if bad.any():
        first = int(np.argmax(bad))
        face = int(layout["face_indices"][first])
        finite = uvs[np.isfinite(uvs)]
        span = f"[{finite.min():.4g}, {finite.max():.4g}]" if finite.size else "[nan]"
        raise _error(
            path,
            "WearUVOutOfRange",
            f"primvars:{name} spans {span}: {int(bad.sum())} triangles outside [0, 1] "
            f"(first from face {face})",
        )
    if uv_triangle_areas(uvs).sum() <= ZERO_UV_AREA:
        raise _error(path, "WearZeroUVArea", f"primvars:{name}: total UV area is zero")
    return name, uvs.astype(np.float32)


def _read_normals(mesh, primvars, time, layout, linear_inverse_t, issues):
    """Authored normals per corner in world space (None if none), with an unusable mask."""
    primvar = _find_primvar(primvars, "normals")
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
        local = expand_to_corners(_array(values, np.float64, 3), interpolation, **layout)
    except ValueError as exc:
        issues.warn("WearBadNormals", f"{source}: {exc}; computing normals instead")
        return None, None, "computed"
    world = local.reshape(-1, 3) @ linear_inverse_t
    unit, usable = _normalise_rows(world)
    if not usable.all():
        issues.warn(
            "WearBadNormals",
            f"{source}: {int((~usable).sum())} corners have zero or non-finite normals; "
            "computed ones are used there",
        )
    return unit.reshape(-1, 3, 3), usable.reshape(-1, 3), source


def _check_topology(path, counts, indices, holes, point_count) -> None:
    if counts.size and counts.min() < 0:
        message = f"faceVertexCounts holds a negative count {counts.min()}"
        raise _error(path, "WearBadTopology", message)
    valid, reason = UsdGeom.Mesh.ValidateTopology(
        _vt_ints(indices), _vt_ints(counts), int(point_count)
    )
    if not valid:
        raise _error(
            path, "WearBadTopology", f"faceVertexIndices / faceVertexCounts: {reason.rstrip('.')}"
        )
    outside = holes[(holes < 0) | (holes >= counts.size)]
    if outside.size:
        raise _error(
            path,
            "WearBadTopology",
            f"holeIndices holds face {int(outside[0])} but the mesh has {counts.size} faces",
        )


def _vt_ints(values: np.ndarray) -> Vt.IntArray:
    return Vt.IntArray.FromNumpy(np.ascontiguousarray(values, dtype=np.int32))


def _mesh_prim_checks(prim: Usd.Prim) -> str:
    path = str(prim.GetPath()) if prim else "<invalid prim>"
    if not prim:
        raise _error(path, "WearNotAMesh", "the prim does not exist")
    if not prim.IsLoaded():
        raise _error(
            path,
            "WearUnloadedPayload",
            "the prim has, or sits inside, a payload that is not loaded",
        )
    if not prim.IsA(UsdGeom.Mesh):
        raise _error(path, "WearNotAMesh", f"type {prim.GetTypeName() or 'none'!r} is not Mesh")
    return path


def extract_mesh(
    prim: Usd.Prim,
    *,
    uv_set: str = DEFAULT_UV_SET,
    xform_cache: UsdGeom.XformCache | None = None,
    time: Usd.TimeCode = Usd.TimeCode.Default(),  # noqa: B008 - immutable value type
    require_uvs: bool = True,
    smooth_normals: bool = True,
    strict: bool = False,
) -> MeshGeometry:
    """Triangulated world-space geometry of one ``UsdGeom.Mesh`` prim (instance proxies too).

    Parameters
    ----------
    prim : Usd.Prim
        A Mesh prim, possibly an instance proxy (from a ``Usd.PrimRange`` with
        ``Usd.TraverseInstanceProxies``): it is placed with its instance's transform.
    uv_set : str
        Primvar name (without ``primvars:``) of the UVs, usually ``wear:uvSet``. If missing,
        the fallbacks of the module docstring apply; ``extras["uv_set"]`` says which was used.
    xform_cache : UsdGeom.XformCache, optional
        Shared cache for many meshes (its own time is used); a new one at ``time`` otherwise.
    time : Usd.TimeCode
        When to read the mesh (see *Time samples* in the module docstring).
    require_uvs : bool
        False for occluders: UVs and usage are not read, ``uvs`` and ``corner_usage`` are None.
    smooth_normals : bool
        Compute crease-split smooth normals when none are authored (else face normals).
    strict : bool
        Raise warnings (``WearTimeSampledPoints``, ``WearDegenerateTriangles``, ...) as errors.

    Returns
    -------
    MeshGeometry
        ``extras`` holds ``uv_set`` (str or None), ``normals_source`` (attribute name or
        ``computed``), ``orientation``, ``time`` (float or None), ``mirrored`` (bool: the world
        transform has a negative determinant) and ``warnings`` (list of (code, message)).

    Raises
    ------
    GeometryError
        With one of the error codes of :data:`GEOMETRY_CODES`.
    """
    path = _mesh_prim_checks(prim)
    stage = prim.GetStage()
    return _extract(
        prim,
        path,
        uv_set=uv_set,
        xform_cache=xform_cache,
        time=time,
        require_uvs=require_uvs,
        smooth_normals=smooth_normals,
        strict=strict,
        up_axis=stage_up_axis(stage),
        meters_per_unit=stage_meters_per_unit(stage),
    )


def _extract(
    prim,
    path,
    *,
    uv_set,
    xform_cache,
    time,
    require_uvs,
    smooth_normals,
    strict,
    up_axis,
    meters_per_unit,
) -> MeshGeometry:
    issues = _Issues(path, strict)
    mesh = UsdGeom.Mesh(prim)
    time = _resolve_time(mesh.GetPointsAttr(), time, issues)

    object_points = _array(mesh.GetPointsAttr().Get(time), np.float64, 3)
    counts = _array(mesh.GetFaceVertexCountsAttr().Get(time), np.int64)
    indices = _array(mesh.GetFaceVertexIndicesAttr().Get(time), np.int64)
    holes = _array(mesh.GetHoleIndicesAttr().Get(time), np.int64)
    orientation = str(mesh.GetOrientationAttr().Get(time))

    if not np.isfinite(object_points).all():
        bad_rows = ~np.isfinite(object_points).all(axis=1)
        raise _error(
            path,
            "WearNonFinitePoints",
            f"points[{int(np.argmax(bad_rows))}] = {object_points[np.argmax(bad_rows)].tolist()}: "
            f"{int(bad_rows.sum())} of {object_points.shape[0]} points are NaN or infinite",
        )
    _check_topology(path, counts, indices, holes, object_points.shape[0])

    keep = np.ones(counts.size, dtype=bool)
    keep[holes] = False
    too_small = int(np.count_nonzero(keep & (counts < 3)))
    corner_ids, face_indices = fan_triangulate(counts, keep)

    if xform_cache is None:
        xform_cache = UsdGeom.XformCache(time)
    matrix = np.array(xform_cache.GetLocalToWorldTransform(prim), dtype=np.float64)
    linear, translation = matrix[:3, :3], matrix[3, :3]
    if not np.isfinite(matrix).all():
        raise _error(path, "WearNonFinitePoints", "the local-to-world transform is not finite")
    points = object_points @ linear + translation
    determinant = float(np.linalg.det(linear))
    mirrored = determinant < 0.0
    if (orientation == UsdGeom.Tokens.leftHanded) != mirrored:
        corner_ids = corner_ids[:, [0, 2, 1]]
    triangles = indices[corner_ids]

    # degenerate triangles: relative to the size of the mesh, so units do not matter
    cross = triangle_cross(points, triangles)
    twice_area = np.linalg.norm(cross, axis=1)
    extent = points.max(axis=0) - points.min(axis=0) if points.size else np.zeros(3)
    threshold = DEGENERATE_RELATIVE_AREA * float(extent @ extent)
    solid = twice_area > threshold
    dropped = int(np.count_nonzero(~solid))
    if not solid.any():
        raise _error(
            path,
            "WearDegenerateMesh",
            f"faceVertexCounts: {counts.size} faces ({int(holes.size)} holes) give no triangle "
            "with a non-zero area",
        )
    if dropped or too_small:
        issues.warn(
            "WearDegenerateTriangles",
            f"dropped {dropped} zero-area triangles and {too_small} faces with fewer than "
            "3 vertices",
        )
        corner_ids, face_indices, triangles = (
            corner_ids[solid],
            face_indices[solid],
            triangles[solid],
        )

    layout = {
        "corner_ids": corner_ids,
        "triangles": triangles,
        "face_indices": face_indices,
        "face_count": int(counts.size),
        "point_count": int(object_points.shape[0]),
        "corner_count": int(indices.size),
    }
    primvars = UsdGeom.PrimvarsAPI(prim)
    uv_name, uvs, corner_usage = None, None, None
    if require_uvs:
        uv_name, uvs = _read_uvs(prim, primvars, uv_set, time, layout, issues)
        usage = _find_primvar(primvars, USAGE_PRIMVAR)
        if usage is not None:
            corner_usage = _corner_primvar(usage, None, time, layout, path).astype(np.float32)

    linear_inverse_t = _inverse_transpose(linear, path)
    authored, usable, normals_source = _read_normals(
        mesh, primvars, time, layout, linear_inverse_t, issues
    )
    if authored is not None and usable.all():
        normals = authored.astype(np.float32)
    else:
        if smooth_normals:
            weld = WELD_RELATIVE_TOLERANCE * float(np.linalg.norm(extent))
            normals = smooth_corner_normals(points, triangles, weld_tolerance=weld)
        else:
            normals = face_corner_normals(points, triangles)
        if authored is not None:
            normals = np.where(usable[..., None], authored, normals).astype(np.float32)

    extras = {
        "uv_set": uv_name,
        "normals_source": normals_source,
        "orientation": orientation,
        "time": None if time.IsDefault() else float(time.GetValue()),
        "mirrored": mirrored,
        "warnings": issues.items,
    }
    return MeshGeometry(
        prim_path=path,
        points=points,
        triangles=triangles.astype(np.int32),
        uvs=uvs,
        normals=normals,
        object_points=object_points,
        up_axis=up_axis,
        meters_per_unit=meters_per_unit,
        face_indices=face_indices.astype(np.int32),
        corner_usage=corner_usage,
        extras=extras,
    )


def _inverse_transpose(linear: np.ndarray, path: str) -> np.ndarray:
    """Matrix that maps row-vector normals to world space for row-vector points ``p @ linear``."""
    try:
        return np.linalg.inv(linear).T
    except np.linalg.LinAlgError:
        raise _error(
            path, "WearDegenerateMesh", "the local-to-world transform is singular (zero scale)"
        ) from None


# --------------------------------------------------------------------------------------------
# the whole stage as occluders
# --------------------------------------------------------------------------------------------


def scene_meshes(
    stage: Usd.Stage,
    *,
    exclude: Iterable[str | Sdf.Path] = (),
    xform_cache: UsdGeom.XformCache | None = None,
    purposes: Iterable[str] = ("default", "render"),
    time: Usd.TimeCode = Usd.TimeCode.Default(),  # noqa: B008 - immutable value type
    smooth_normals: bool = False,
) -> list[MeshGeometry]:
    """Every visible mesh of ``stage`` as an occluder, for stage-aware AO.

    Includes instance proxies; skips meshes that are invisible (``ComputeVisibility``), whose
    computed purpose is not in ``purposes`` (guide and proxy by default), or that lie under a
    path of ``exclude`` (the prim and its descendants). Meshes are read with
    ``require_uvs=False``. A mesh that cannot be read is skipped with the warning
    ``WearOccluderSkipped``; prims with unloaded payloads are reported as
    ``WearUnloadedPayload`` warnings (their geometry cannot shadow anything).

    Returns
    -------
    list of MeshGeometry, in stage traversal order (deterministic).
    """
    excluded = [Sdf.Path(str(path)) for path in exclude]
    wanted = {str(purpose) for purpose in purposes}
    if xform_cache is None:
        xform_cache = UsdGeom.XformCache(time)
    up_axis, meters_per_unit = stage_up_axis(stage), stage_meters_per_unit(stage)
    predicate = Usd.TraverseInstanceProxies(
        Usd.PrimIsActive & Usd.PrimIsDefined & ~Usd.PrimIsAbstract
    )
    result: list[MeshGeometry] = []
    iterator = iter(Usd.PrimRange.Stage(stage, predicate))
    for prim in iterator:
        prim_path = prim.GetPath()
        if any(prim_path.HasPrefix(path) for path in excluded):
            iterator.PruneChildren()
            continue
        if not prim.IsLoaded():
            logger.warning(
                "<%s> WearUnloadedPayload: payload not loaded; its meshes do not occlude",
                prim_path,
            )
            iterator.PruneChildren()
            continue
        imageable = UsdGeom.Imageable(prim)
        if not imageable:
            continue
        if imageable.GetVisibilityAttr().Get(time) == UsdGeom.Tokens.invisible:
            iterator.PruneChildren()  # visibility is inherited: nothing below can show
            continue
        if not prim.IsA(UsdGeom.Mesh):
            continue
        if str(imageable.ComputePurpose()) not in wanted:
            continue
        if imageable.ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        try:
            result.append(
                _extract(
                    prim,
                    str(prim_path),
                    uv_set=DEFAULT_UV_SET,
                    xform_cache=xform_cache,
                    time=time,
                    require_uvs=False,
                    smooth_normals=smooth_normals,
                    strict=False,
                    up_axis=up_axis,
                    meters_per_unit=meters_per_unit,
                )
            )
        except GeometryError as exc:
            logger.warning("<%s> WearOccluderSkipped: %s", prim_path, exc)
    return result
