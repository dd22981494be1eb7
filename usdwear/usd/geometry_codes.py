"""The stable issue codes of geometry extraction, and how extraction reports them.

Errors raise :class:`usdwear.errors.GeometryError` (built by :func:`geometry_error`, whose
message ends with the code's documented fix); warnings go through an :class:`IssueLog`, which
logs them, keeps them for ``MeshGeometry.warnings`` and raises them instead in strict mode. The
codes are shared with ``usdwear validate``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from usdwear.errors import GeometryError

#: the logger of every geometry module: ``usdwear validate`` silences it while it turns the
#: same warnings into findings, so all of them must log here, whichever module they come from
GEOMETRY_LOGGER = "usdwear.usd.geometry"

#: UVs may stray this far outside [0, 1] (float round-off in DCC exports) before it is an error
UV_RANGE_TOLERANCE = 1e-4
#: largest |world-space coordinate| baked, in stage units and in metres (the smaller bound
#: wins). The bake works in float32 (largest value 3.4e38) and squares distances: within
#: +-1e15 a squared distance is at most 1.2e31, so sums of millions of them and a metres
#: conversion (metersPerUnit up to 1000) stay finite; runs overflowed from ~1e20 on. No real
#: asset comes near: the Earth's diameter is 1.3e10 mm, and float32 spacing at 1e15 is 6.7e7.
MAX_WORLD_COORDINATE = 1e15

ERROR = "error"
WARNING = "warning"

logger = logging.getLogger(GEOMETRY_LOGGER)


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
        "WearPointsOutOfRange",
        ERROR,
        "world-space points lie farther from the origin than usdwear can bake "
        f"({MAX_WORLD_COORDINATE:g} stage units, or metres when metersPerUnit > 1): squared "
        "distances would overflow float32",
        "fix the points or the scale of the transforms above the mesh (and metersPerUnit)",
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
        f"UVs lie outside [0, 1] and outside any single UDIM tile 1001-1100 by more than "
        f"{UV_RANGE_TOLERANCE:g} (triangles across tile borders, negative UVs: a tiling "
        "texture's layout), or are not finite; wear textures are one 0-1 tile or one per "
        "UDIM tile",
        "lay the UV set out inside the 0-1 square or inside UDIM tiles (no triangle across a "
        "tile border), or leave wear:autoUV on so usdwear unwraps the mesh itself",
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
        "points vary over time; the bake uses one instant (MeshGeometry.time)",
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
        "the requested UV set is missing; another one was used (MeshGeometry.uv_set)",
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


class IssueLog:
    """Collects the warnings of one extraction; raises them at once in strict mode."""

    def __init__(self, prim_path: str, strict: bool):
        self.prim_path = prim_path
        self.strict = strict
        self.items: list[tuple[str, str]] = []

    def warn(self, code: str, message: str) -> None:
        if self.strict:
            raise geometry_error(self.prim_path, code, message)
        logger.warning("<%s> %s: %s", self.prim_path, code, message)
        self.items.append((code, message))


def geometry_error(
    prim_path: str, code: str, message: str, *, unusable_uvs: bool = False
) -> GeometryError:
    """A GeometryError whose message ends with the documented fix for ``code``
    (``unusable_uvs``: see :class:`usdwear.errors.GeometryError`)."""
    entry = GEOMETRY_CODES[code]
    return GeometryError(prim_path, code, f"{message}; fix: {entry.fix}", unusable_uvs=unusable_uvs)
