"""The asset's own material in the pipeline (``wear:finish`` / ``wear:underMaterial = bound``).

:func:`source_digests` is what the inputs record holds of it (``usdwear.source``'s digest of
every network value, texture and ``.mtlx`` file it reads, per role), so editing the artist's
texture re-derives and makes ``validate`` report the output stale. :func:`read_bound_layers`
reads it into the wear UV space once per mesh, for the layering (``usdwear.layer.BoundLayers``).
"""

from __future__ import annotations

import logging

from pxr import Usd

from usdwear.layer import ArtistSurface, BoundLayers
from usdwear.schema.finish import BoundMaterials
from usdwear.source import SourceLook, read_source_look, source_inputs_digest

log = logging.getLogger(__name__)

#: the material purpose read: a final render's look (falls back to allPurpose)
PURPOSE = "full"


def _roles(bound: BoundMaterials | None) -> list[tuple[str, str | None]]:
    """``(role, named Material path or None)`` of every bound role."""
    if bound is None:
        return []
    roles = []
    if bound.finish:
        roles.append(("finish", bound.finish_material))
    if bound.under:
        roles.append(("under", bound.under_material))
    return roles


def source_digests(mesh: Usd.Prim, bound: BoundMaterials | None) -> dict | None:
    """``{role: {"material": named path or None, "digest": sha256}}``, None without a bound
    role."""
    roles = _roles(bound)
    if not roles:
        return None
    return {
        role: {
            "material": path,
            "digest": source_inputs_digest(mesh, purpose=PURPOSE, material=path),
        }
        for role, path in roles
    }


def read_looks(mesh: Usd.Prim, geometry, maps, bound: BoundMaterials | None) -> dict:
    """``{role: SourceLook}`` of every bound role of ``mesh`` at the wear resolution."""
    return {
        role: read_source_look(mesh, geometry, maps, purpose=PURPOSE, material=path)
        for role, path in _roles(bound)
    }


def as_surface(look: SourceLook) -> ArtistSurface:
    return ArtistSurface(base_color=look.base_color, roughness=look.roughness, normal=look.normal)


def read_bound_layers(stage: Usd.Stage, task, maps) -> BoundLayers | None:
    """The layering's :class:`BoundLayers` of one mesh task (None without a bound role);
    every warning of the read is logged with the mesh (``validate`` reports them too)."""
    if task.bound is None or not task.bound.any:
        return None
    looks = read_looks(stage.GetPrimAtPath(task.mesh_path), task.geometry, maps, task.bound)
    for role, look in looks.items():
        for message in look.warnings:
            log.warning("<%s> wear %s material: %s", task.mesh_path, role, message)
    return BoundLayers(
        finish=as_surface(looks["finish"]) if "finish" in looks else None,
        under=as_surface(looks["under"]) if "under" in looks else None,
    )
