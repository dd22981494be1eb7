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
from usdwear.output import contract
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


def optional_channels(task) -> tuple[str, ...]:
    """The optional texture channels of a mesh task (``contract.OPTIONAL_CHANNELS``):
    ``metallic`` where the asset's own material wears (it may be a metal, or textured)."""
    return ("metallic",) if task.bound is not None and task.bound.any else ()


def _ignored(root_path: str) -> str:
    """usdwear's own materials under the wear root: once an overlay binds them they are the
    composed binding, but never the asset's material."""
    return contract.materials_scope(str(root_path))


def source_digests(mesh: Usd.Prim, bound: BoundMaterials | None, root_path: str) -> dict | None:
    """``{role: {"material": named path or None, "digest": sha256}}``, None without a bound
    role (``root_path``: the wear root's)."""
    roles = _roles(bound)
    if not roles:
        return None
    return {
        role: {
            "material": path,
            "digest": source_inputs_digest(
                mesh, purpose=PURPOSE, material=path, ignore=_ignored(root_path)
            ),
        }
        for role, path in roles
    }


def read_looks(
    mesh: Usd.Prim, geometry, maps, bound: BoundMaterials | None, root_path: str
) -> dict:
    """``{role: SourceLook}`` of every bound role of ``mesh`` at the wear resolution."""
    ignore = _ignored(root_path)
    return {
        role: read_source_look(mesh, geometry, maps, purpose=PURPOSE, material=path, ignore=ignore)
        for role, path in _roles(bound)
    }


def as_surface(look: SourceLook) -> ArtistSurface:
    return ArtistSurface(
        base_color=look.base_color,
        roughness=look.roughness,
        normal=look.normal,
        metallic=look.metallic,
    )


def read_bound_layers(stage: Usd.Stage, task, maps) -> BoundLayers | None:
    """The layering's :class:`BoundLayers` of one mesh task (None without a bound role);
    every warning of the read is logged with the mesh (``validate`` reports them too)."""
    if task.bound is None or not task.bound.any:
        return None
    mesh = stage.GetPrimAtPath(task.mesh_path)
    looks = read_looks(mesh, task.geometry, maps, task.bound, task.root_path)
    for role, look in looks.items():
        for message in look.warnings:
            log.warning("<%s> wear %s material: %s", task.mesh_path, role, message)
    return BoundLayers(
        finish=as_surface(looks["finish"]) if "finish" in looks else None,
        under=as_surface(looks["under"]) if "under" in looks else None,
    )
