"""Automatic UVs (``wear:autoUV``, default on): which wear meshes get an xatlas unwrap, and the
geometry they are baked with.

A wear mesh gets automatic UVs when its own UVs cannot carry a wear texture and
``wear:autoUV`` (nearest ancestor-or-self) is not ``false``:

- *unusable* UVs (``GeometryError.unusable_uvs``: no UV set, no UV area, UVs that tile or
  wrap across tile borders), on a mesh that is not a helper mesh of the scene
  (:mod:`usdwear.schema.targets`: an untargeted ground grid or backplane stays skipped);
- *overlapping* UVs in the 0-1 square: more than :data:`OVERLAP_TOLERANCE` of the covered
  texels shared by two triangles (``usdwear.bake.uv_raster``, the check validate's
  ``WearUVOverlap`` makes). Overlapping UDIM layouts keep their UVs (``WearUVOverlap``).

The unwrap (:mod:`usdwear.bake.unwrap`, cached by :mod:`usdwear.cache.unwrap`) is authored in
the overlay as ``primvars:wear:st`` (:data:`AUTO_UV_SET`, texCoord2f, faceVarying) and read by
the wear material's primvar readers; the mesh's own UVs stay as they are. Overlapping UVs are
still the mesh's own layout for reading: its usage maps are looked up through them
(``MeshGeometry.auto_uv.source_uvs``). A mesh without UVs takes its usage from
``primvars:wear:usage`` or from ``usageScale`` alone. Each such mesh gets a ``WearAutoUV``
warning saying why.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pxr import Sdf, Usd

from usdwear.arrays.mesh import AutoUV, MeshGeometry
from usdwear.arrays.udim import layout_tiles
from usdwear.bake import uv_raster
from usdwear.cache.unwrap import UnwrapCache
from usdwear.errors import GeometryError
from usdwear.pipeline.results import AUTO_UV_CODE
from usdwear.schema import targets
from usdwear.usd.geometry import AUTO_UV_SET

#: the attribute the automatic UVs are authored as
AUTO_UV_PRIMVAR = f"primvars:{AUTO_UV_SET}"
#: fraction of covered texels shared by two UV triangles above which UVs overlap (validate's
#: WearUVOverlap uses the same; a few texels along island borders come from rasterising)
OVERLAP_TOLERANCE = 0.002
#: face-varying UVs of one face-vertex from different triangles of its face may differ by
#: this much (UV units) before the unwrap is refused for the face
_FACE_VARYING_TOLERANCE = 1e-6


def auto_uv_enabled(prim: Usd.Prim) -> bool:
    """``wear:autoUV`` as authored on the mesh or its nearest ancestor; True unauthored."""
    return targets.auto_uv_setting(prim)


def overlap(uvs: np.ndarray) -> float:
    """Fraction of covered texels two UV triangles share (0 for a UDIM layout: not checked)."""
    if layout_tiles(uvs) is not None:
        return 0.0
    return uv_raster.overlap_fraction(uvs)


def overlap_reason(geometry: MeshGeometry, cache: UnwrapCache) -> str | None:
    """Why a mesh whose UVs extracted fine still gets automatic UVs (overlap), else None;
    the check's result is kept in ``cache``."""
    shared = cache.overlap(geometry.uvs, overlap)
    if shared <= OVERLAP_TOLERANCE:
        return None
    return (
        f"primvars:{geometry.uv_set}: {shared:.1%} of the UV-covered texels are "
        "shared by two or more triangles"
    )


def with_auto_uvs(geometry: MeshGeometry, cache: UnwrapCache, reason: str) -> MeshGeometry:
    """``geometry`` with xatlas's UVs (from ``cache``) as the UV set :data:`AUTO_UV_SET`;
    its ``auto_uv`` keeps its own UVs, if any, for the usage lookup, and the face-varying
    values the overlay authors (:func:`face_varying_uvs`, whose GeometryError this raises)."""
    uvs, _ = cache.get_or_unwrap(geometry)
    unwrapped = dataclasses.replace(
        geometry,
        uvs=uvs,
        uv_set=AUTO_UV_SET,
        warnings=(*geometry.warnings, (AUTO_UV_CODE, message(reason))),
    )
    # what the overlay authors, made now: a layout it cannot author fails this mesh alone
    values = face_varying_uvs(unwrapped)
    return dataclasses.replace(
        unwrapped,
        auto_uv=AutoUV(
            reason=reason, source_uvs=geometry.uvs, source_uv_set=geometry.uv_set, values=values
        ),
    )


def message(reason: str) -> str:
    """The ``WearAutoUV`` warning of a mesh whose UVs are unusable for ``reason``."""
    why = reason.split("; fix: ", 1)[0]
    return (
        f"{why}: it gets automatic UVs (xatlas), authored as primvars:{AUTO_UV_SET} in the "
        "overlay, its own UVs untouched (with wear:autoUV = false it keeps its own UVs: "
        "unusable ones are then an error)"
    )


def face_varying_uvs(geometry: MeshGeometry) -> np.ndarray:
    """(k, 2) float32 automatic UVs per face-vertex of the source mesh (k = its face-vertex
    count; face-vertices of dropped faces get (0, 0)), to author as a faceVarying primvar.

    Raises GeometryError ``WearAutoUVFailed`` when the two triangles of a polygon disagree
    on a shared face-vertex (xatlas cut the polygon between two charts).
    """
    corner_ids = geometry.corner_ids
    values = np.zeros((int(geometry.corner_count), 2), np.float32)
    flat_ids, flat_uvs = corner_ids.reshape(-1), geometry.uvs.reshape(-1, 2)
    values[flat_ids] = flat_uvs
    differs = np.abs(values[flat_ids] - flat_uvs).max(axis=1) > _FACE_VARYING_TOLERANCE
    if differs.any():
        face = int(geometry.face_indices[int(np.argmax(differs)) // 3])
        raise GeometryError(
            geometry.prim_path,
            "WearAutoUVFailed",
            f"the automatic UVs split face {face} between two charts, and a faceVarying "
            "primvar holds one UV per face-vertex; triangulate the mesh or give it UVs of "
            "its own",
        )
    return values


def auto_uv_values(roots, records: dict, on_disk: Sdf.Layer | None) -> dict[str, object]:
    """mesh path -> the ``primvars:wear:st`` values to author (a (k, 2) array, or the value an
    overlay on disk holds) for every mesh whose material in ``records`` reads
    :data:`AUTO_UV_SET`: this run's unwraps, else (a mesh this run did not process, whose
    material it keeps) what the overlay on disk authored."""
    wanted = {r.mesh_path for r in records.values() if r.uv_set == AUTO_UV_SET}
    values: dict[str, object] = {}
    for root in roots:
        for task in root.meshes:
            geometry = task.geometry
            if task.mesh_path in wanted and geometry is not None and geometry.auto_uv:
                values[task.mesh_path] = geometry.auto_uv.values
    for path in sorted(wanted - values.keys()):
        spec = on_disk.GetAttributeAtPath(f"{path}.{AUTO_UV_PRIMVAR}") if on_disk else None
        if spec is not None and spec.HasDefaultValue():
            values[path] = spec.default
    return values
