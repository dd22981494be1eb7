"""One ``UsdGeom.Mesh`` prim to a :class:`~usdwear.arrays.mesh.MeshGeometry`.

:func:`extract_mesh` checks the prim, reads its attributes at one time, triangulates, places
the points in world space, drops degenerate triangles and gathers UVs, normals and usage per
triangle corner (the steps, time handling and codes are documented in
:mod:`usdwear.usd.geometry`). :func:`read_mesh` is the same without the prim checks, for
:func:`usdwear.usd.occluders.scene_meshes`, which reads the stage's units once.
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from usdwear.arrays.mesh import MeshGeometry
from usdwear.errors import GeometryError
from usdwear.kernels.fixedmath import inverse3, matmul3
from usdwear.usd.geometry_codes import MAX_WORLD_COORDINATE, IssueLog, geometry_error
from usdwear.usd.normals import (
    WELD_RELATIVE_TOLERANCE,
    face_corner_normals,
    read_authored_normals,
    smooth_corner_normals,
)
from usdwear.usd.primvars import as_array, corner_primvar, find_primvar
from usdwear.usd.stage import stage_meters_per_unit, stage_up_axis
from usdwear.usd.triangulation import check_topology, fan_triangulate, triangle_cross
from usdwear.usd.uv_sets import DEFAULT_UV_SET, read_uvs

#: painted usage read per corner when present (DESIGN: usage from vertex colour)
USAGE_PRIMVAR = "wear:usage"
#: a triangle is degenerate when twice its area is below this times the squared bounds diagonal
DEGENERATE_RELATIVE_AREA = 1e-14
#: a transform is degenerate when |det| is below this times its largest entry cubed
DEGENERATE_RELATIVE_DETERMINANT = 1e-12


def _resolve_time(points_attr: Usd.Attribute, time: Usd.TimeCode, issues: IssueLog):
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


def _mesh_prim_checks(prim: Usd.Prim) -> str:
    path = str(prim.GetPath()) if prim else "<invalid prim>"
    if not prim:
        raise geometry_error(path, "WearNotAMesh", "the prim does not exist")
    if not prim.IsLoaded():
        raise geometry_error(
            path,
            "WearUnloadedPayload",
            "the prim has, or sits inside, a payload that is not loaded",
        )
    if not prim.IsA(UsdGeom.Mesh):
        raise geometry_error(
            path, "WearNotAMesh", f"type {prim.GetTypeName() or 'none'!r} is not Mesh"
        )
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
    unusable_uvs_ok: bool = False,
) -> MeshGeometry:
    """Triangulated world-space geometry of one ``UsdGeom.Mesh`` prim (instance proxies too).

    Parameters
    ----------
    prim : Usd.Prim
        A Mesh prim, possibly an instance proxy (from a ``Usd.PrimRange`` with
        ``Usd.TraverseInstanceProxies``): it is placed with its instance's transform.
    uv_set : str
        Primvar name (without ``primvars:``) of the UVs, usually ``wear:uvSet``. If missing,
        the fallbacks of :mod:`usdwear.usd.geometry` apply; ``uv_set`` of the result says
        which was used.
    xform_cache : UsdGeom.XformCache, optional
        Shared cache for many meshes (its own time is used); a new one at ``time`` otherwise.
    time : Usd.TimeCode
        When to read the mesh (see *Time samples* in :mod:`usdwear.usd.geometry`).
    require_uvs : bool
        False for occluders: UVs and usage are not read, ``uvs`` and ``corner_usage`` are None.
    smooth_normals : bool
        Compute crease-split smooth normals when none are authored (else face normals).
    strict : bool
        Raise warnings (``WearTimeSampledPoints``, ``WearDegenerateTriangles``, ...) as errors.
    unusable_uvs_ok : bool
        For a mesh that gets automatic UVs: UVs that cannot address a wear texture (no UV
        set, no area, tiling: ``GeometryError.unusable_uvs``) give ``uvs = None`` and
        ``uv_problem`` (the error's message) instead of the error.

    Returns
    -------
    MeshGeometry
        With its typed provenance: ``uv_set``, ``normals_source``, ``orientation``, ``time``,
        ``mirrored``, ``warnings``, ``corner_ids`` and ``corner_count`` (to author
        face-varying primvars); see :class:`usdwear.arrays.mesh.MeshGeometry`.

    Raises
    ------
    GeometryError
        With one of the error codes of :data:`~usdwear.usd.geometry_codes.GEOMETRY_CODES`.
    """
    path = _mesh_prim_checks(prim)
    stage = prim.GetStage()
    return read_mesh(
        prim,
        path,
        uv_set=uv_set,
        xform_cache=xform_cache,
        time=time,
        require_uvs=require_uvs,
        smooth_normals=smooth_normals,
        strict=strict,
        unusable_uvs_ok=unusable_uvs_ok,
        up_axis=stage_up_axis(stage),
        meters_per_unit=stage_meters_per_unit(stage),
    )


def read_mesh(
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
    unusable_uvs_ok=False,
) -> MeshGeometry:
    """:func:`extract_mesh` of a prim known to be a loaded Mesh at ``path``, with the stage's
    ``up_axis`` and ``meters_per_unit`` given (a caller reading many meshes reads them once)."""
    issues = IssueLog(path, strict)
    mesh = UsdGeom.Mesh(prim)
    time = _resolve_time(mesh.GetPointsAttr(), time, issues)

    object_points = as_array(mesh.GetPointsAttr().Get(time), np.float64, 3)
    counts = as_array(mesh.GetFaceVertexCountsAttr().Get(time), np.int64)
    indices = as_array(mesh.GetFaceVertexIndicesAttr().Get(time), np.int64)
    holes = as_array(mesh.GetHoleIndicesAttr().Get(time), np.int64)
    orientation = str(mesh.GetOrientationAttr().Get(time))

    _check_points(path, object_points)
    check_topology(path, counts, indices, holes, object_points.shape[0])

    keep = np.ones(counts.size, dtype=bool)
    keep[holes] = False
    too_small = int(np.count_nonzero(keep & (counts < 3)))
    corner_ids, face_indices = fan_triangulate(counts, keep)

    if xform_cache is None:
        xform_cache = UsdGeom.XformCache(time)
    matrix = np.array(xform_cache.GetLocalToWorldTransform(prim), dtype=np.float64)
    linear, translation = matrix[:3, :3], matrix[3, :3]
    determinant = _check_transform(path, matrix)
    points = _world_points(path, object_points, linear, translation, meters_per_unit)
    mirrored = determinant < 0.0
    if (orientation == UsdGeom.Tokens.leftHanded) != mirrored:
        corner_ids = corner_ids[:, [0, 2, 1]]
    triangles = indices[corner_ids]

    corner_ids, face_indices, triangles, extent = _drop_degenerate(
        path, points, counts, holes, too_small, (corner_ids, face_indices, triangles), issues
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
    uv_name, uvs, corner_usage, uv_problem = None, None, None, None
    if require_uvs:
        try:
            uv_name, uvs = read_uvs(prim, primvars, uv_set, time, layout, issues)
        except GeometryError as error:
            if not (unusable_uvs_ok and error.unusable_uvs):
                raise
            uv_problem = str(error)
        usage = find_primvar(primvars, USAGE_PRIMVAR)
        if usage is not None:
            corner_usage = corner_primvar(usage, None, time, layout, path).astype(np.float32)

    normals, normals_source = _corner_normals(
        mesh, primvars, time, layout, (linear, points, extent), smooth_normals, issues
    )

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
        uv_set=uv_name,
        uv_problem=uv_problem or None,
        normals_source=normals_source,
        orientation=orientation,
        mirrored=bool(mirrored),
        time=None if time.IsDefault() else float(time.GetValue()),
        warnings=tuple(issues.items),
        corner_ids=corner_ids.astype(np.int32),
        corner_count=int(indices.size),
    )


def _check_points(path: str, object_points: np.ndarray) -> None:
    """GeometryError naming the first point that is NaN or infinite, if one is."""
    if not np.isfinite(object_points).all():
        bad_rows = ~np.isfinite(object_points).all(axis=1)
        raise geometry_error(
            path,
            "WearNonFinitePoints",
            f"points[{int(np.argmax(bad_rows))}] = {object_points[np.argmax(bad_rows)].tolist()}: "
            f"{int(bad_rows.sum())} of {object_points.shape[0]} points are NaN or infinite",
        )


def _drop_degenerate(path, points, counts, holes, too_small, kept, issues):
    """``(corner_ids, face_indices, triangles, extent)`` without the zero-area triangles
    (relative to the size of the mesh, so units do not matter); ``kept``: the three before.
    GeometryError when no triangle is left; a warning names what was dropped."""
    corner_ids, face_indices, triangles = kept
    cross = triangle_cross(points, triangles)
    twice_area = np.linalg.norm(cross, axis=1)
    extent = points.max(axis=0) - points.min(axis=0) if points.size else np.zeros(3)
    threshold = DEGENERATE_RELATIVE_AREA * float(extent @ extent)
    solid = twice_area > threshold
    dropped = int(np.count_nonzero(~solid))
    if not solid.any():
        raise geometry_error(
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
    return corner_ids, face_indices, triangles, extent


def _corner_normals(mesh, primvars, time, layout, world, smooth_normals, issues):
    """``(normals, normals_source)``: the authored normals where usable, computed (smooth or
    per face) elsewhere; ``world``: (linear part of the transform, world points, extent)."""
    linear, points, extent = world
    triangles = layout["triangles"]
    linear_inverse_t = _inverse_transpose(linear, issues.prim_path)
    authored, usable, normals_source = read_authored_normals(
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

    return normals, normals_source


def _check_transform(path: str, matrix: np.ndarray) -> float:
    """The determinant of the local-to-world transform's linear part, after checking the
    transform is finite and not degenerate (GeometryError otherwise)."""
    if not np.isfinite(matrix).all():
        raise geometry_error(
            path, "WearNonFinitePoints", "the local-to-world transform is not finite"
        )
    linear = matrix[:3, :3]
    with np.errstate(over="ignore", invalid="ignore"):
        determinant = float(np.linalg.det(linear))
    if not np.isfinite(determinant):
        raise geometry_error(
            path,
            "WearPointsOutOfRange",
            f"the local-to-world transform scales by more than float64 can hold (largest "
            f"entry {float(np.abs(linear).max()):g}, determinant overflows)",
        )
    # relative to the transform's own size: a scale of 1e-20 is as flat as a scale of 0
    if abs(determinant) <= DEGENERATE_RELATIVE_DETERMINANT * float(np.abs(linear).max()) ** 3:
        raise geometry_error(
            path,
            "WearDegenerateMesh",
            f"the local-to-world transform is degenerate (determinant {determinant:g}: a zero "
            "scale flattens the mesh)",
        )
    return determinant


def _world_points(path, object_points, linear, translation, meters_per_unit) -> np.ndarray:
    """(n, 3) float64 world-space points, or GeometryError ``WearPointsOutOfRange`` if some
    |coordinate| exceeds MAX_WORLD_COORDINATE stage units (or metres, when a unit is longer)."""
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is checked right below
        points = matmul3(object_points, linear) + translation
    largest = float(np.abs(points).max(initial=0.0)) if np.isfinite(points).all() else np.inf
    limit = MAX_WORLD_COORDINATE / max(1.0, meters_per_unit)
    if largest > limit:
        row = int(np.argmax(~np.isfinite(points).all(axis=1) | (np.abs(points) > limit).any(1)))
        shown = [", ".join(f"{v:g}" for v in p) for p in (object_points[row], points[row])]
        raise geometry_error(
            path,
            "WearPointsOutOfRange",
            f"points[{row}] = ({shown[0]}) is at ({shown[1]}) in world space: largest "
            f"|coordinate| {largest:g} > limit {limit:g} stage units (metersPerUnit "
            f"{meters_per_unit:g})",
        )
    return points


def _inverse_transpose(linear: np.ndarray, path: str) -> np.ndarray:
    """Matrix that maps row-vector normals to world space for row-vector points ``p @ linear``."""
    try:
        return inverse3(linear).T
    except np.linalg.LinAlgError:
        raise geometry_error(
            path, "WearDegenerateMesh", "the local-to-world transform is singular (zero scale)"
        ) from None
