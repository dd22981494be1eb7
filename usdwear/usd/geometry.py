"""Read ``UsdGeom.Mesh`` prims into pure-array :class:`~usdwear.arrays.mesh.MeshGeometry`.

Callers import from here. The package :mod:`usdwear.usd` is the only code that touches
``pxr`` for geometry; the work is split over its modules:

* :mod:`~usdwear.usd.mesh_extraction`: :func:`extract_mesh`, one prim (steps 1-7 below);
* :mod:`~usdwear.usd.occluders`: :func:`scene_meshes`, every visible mesh of a stage;
* :mod:`~usdwear.usd.triangulation`: topology checks, :func:`fan_triangulate`,
  :func:`triangle_cross`;
* :mod:`~usdwear.usd.primvars`: primvar values per triangle corner (:func:`expand_to_corners`);
* :mod:`~usdwear.usd.uv_sets`: which UV set is used (:func:`material_uv_sets`,
  :data:`FALLBACK_UV_SETS`) and its checks;
* :mod:`~usdwear.usd.normals`: authored normals, :func:`smooth_corner_normals`;
* :mod:`~usdwear.usd.geometry_codes`: :data:`GEOMETRY_CODES` and how issues are reported.

The pxr-facing functions read attributes and hand plain numpy arrays to the array kernels
(:func:`fan_triangulate`, :func:`expand_to_corners`, :func:`triangle_cross`,
:func:`smooth_corner_normals`, ...), which know nothing of prims.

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
   ``UVMap``, ``map1``; the name used is ``MeshGeometry.uv_set``.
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
warning ``WearTimeSampledPoints`` naming the time used. ``MeshGeometry.time`` is the time code
read (``None`` for the default).

Errors and warnings
-------------------
Errors raise :class:`usdwear.errors.GeometryError` with a stable ``code``; warnings are
logged and listed in ``MeshGeometry.warnings`` as ``(code, message)`` tuples; ``strict=True``
raises them as errors too. The codes, shared with ``usdwear validate``, are listed in
:data:`GEOMETRY_CODES`. With ``require_uvs=False`` (meshes read only as occluders) UVs and
usage are not read at all: their codes cannot occur and ``uvs`` / ``corner_usage`` are None.
"""

from __future__ import annotations

from usdwear.usd.geometry_codes import (
    ERROR,
    GEOMETRY_CODES,
    UV_RANGE_TOLERANCE,
    WARNING,
    GeometryCode,
)
from usdwear.usd.mesh_extraction import (
    DEGENERATE_RELATIVE_AREA,
    USAGE_PRIMVAR,
    extract_mesh,
)
from usdwear.usd.normals import (
    CREASE_ANGLE_DEGREES,
    SMOOTHING_PAIR_CHUNK,
    WELD_RELATIVE_TOLERANCE,
    face_corner_normals,
    smooth_corner_normals,
    weld_vertices,
)
from usdwear.usd.occluders import instancer_above, scene_meshes
from usdwear.usd.primvars import expand_to_corners
from usdwear.usd.stage import stage_meters_per_unit, stage_up_axis
from usdwear.usd.triangulation import fan_triangulate, triangle_cross
from usdwear.usd.uv_sets import (
    AUTO_UV_SET,
    DEFAULT_UV_SET,
    FALLBACK_UV_SETS,
    PRIMVAR_READER_ID,
    ZERO_UV_AREA,
    material_uv_sets,
    uv_triangle_areas,
)

__all__ = [
    "GEOMETRY_CODES",
    "GeometryCode",
    "extract_mesh",
    "instancer_above",
    "scene_meshes",
    "stage_meters_per_unit",
    "stage_up_axis",
    "fan_triangulate",
    "expand_to_corners",
    "triangle_cross",
    "smooth_corner_normals",
    "material_uv_sets",
    # the rest of what this module has always offered
    "AUTO_UV_SET",
    "CREASE_ANGLE_DEGREES",
    "DEFAULT_UV_SET",
    "DEGENERATE_RELATIVE_AREA",
    "ERROR",
    "FALLBACK_UV_SETS",
    "PRIMVAR_READER_ID",
    "SMOOTHING_PAIR_CHUNK",
    "USAGE_PRIMVAR",
    "UV_RANGE_TOLERANCE",
    "WARNING",
    "WELD_RELATIVE_TOLERANCE",
    "ZERO_UV_AREA",
    "face_corner_normals",
    "uv_triangle_areas",
    "weld_vertices",
]
