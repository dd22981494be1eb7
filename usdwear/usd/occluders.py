"""The stage's visible meshes as occluders, for stage-aware AO."""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping

from pxr import Sdf, Usd, UsdGeom

from usdwear.arrays.mesh import MeshGeometry
from usdwear.errors import GeometryError
from usdwear.usd.geometry_codes import GEOMETRY_LOGGER
from usdwear.usd.mesh_extraction import read_mesh
from usdwear.usd.stage import stage_meters_per_unit, stage_up_axis
from usdwear.usd.uv_sets import DEFAULT_UV_SET

logger = logging.getLogger(GEOMETRY_LOGGER)


def instancer_above(prim: Usd.Prim) -> Usd.Prim | None:
    """The nearest UsdGeom.PointInstancer above ``prim`` (its prototypes live there), or None.

    A mesh under a PointInstancer is not drawn where it is authored: the instancer draws its
    prototypes once per instance, elsewhere. So it occludes nothing at its own place
    (:func:`scene_meshes` leaves it out), and a prototype's wear is baked alone (one material
    per prototype mesh, shared by every instance).
    """
    above = prim.GetParent()
    while above and not above.IsPseudoRoot():
        if above.IsA(UsdGeom.PointInstancer):
            return above
        above = above.GetParent()
    return None


def scene_meshes(
    stage: Usd.Stage,
    *,
    exclude: Iterable[str | Sdf.Path] = (),
    xform_cache: UsdGeom.XformCache | None = None,
    purposes: Iterable[str] = ("default", "render"),
    time: Usd.TimeCode = Usd.TimeCode.Default(),  # noqa: B008 - immutable value type
    smooth_normals: bool = False,
    known: Mapping[str, MeshGeometry] | None = None,
) -> list[MeshGeometry]:
    """Every visible mesh of ``stage`` as an occluder, for stage-aware AO.

    Includes instance proxies; skips meshes that are invisible (``ComputeVisibility``), whose
    computed purpose is not in ``purposes`` (guide and proxy by default), that lie under a
    path of ``exclude`` (the prim and its descendants) or under a PointInstancer (its
    prototypes are not drawn where they are authored; its instances do not occlude either:
    a scatter's copies are not read as geometry). Meshes are read with
    ``require_uvs=False``. A mesh that cannot be read is skipped with the warning
    ``WearOccluderSkipped``; prims with unloaded payloads are reported as
    ``WearUnloadedPayload`` warnings (their geometry cannot shadow anything).

    ``known``: prim path -> the MeshGeometry already extracted for that mesh with the same
    ``xform_cache`` and ``time`` (the wear meshes: ``extract_mesh`` gives the very points and
    triangles an occluder read does), used in place of reading it again.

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
        if prim.IsA(UsdGeom.PointInstancer):
            iterator.PruneChildren()  # prototypes: not drawn at their own place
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
        if known and str(prim_path) in known:
            result.append(known[str(prim_path)])
            continue
        try:
            result.append(
                read_mesh(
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
