"""The asset's own material in the pipeline (``wear:finish`` / ``wear:underMaterial = bound``).

:func:`source_digests` is what the inputs record holds of it (``usdwear.source``'s digest of
every network value, texture and ``.mtlx`` file it reads, per role), so editing the artist's
texture re-derives and makes ``validate`` report the output stale. :func:`read_bound_layers`
reads it into the wear UV space once per mesh, for the layering
(``usdwear.wear.layers.bound.BoundLayers``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import zipfile
from pathlib import Path

import numpy as np
from pxr import Usd

from usdwear.code_version import SOURCE_CODE, code_digest
from usdwear.errors import UsdwearError
from usdwear.files.atomic import replacing
from usdwear.output import contract
from usdwear.schema.finish import BoundMaterials
from usdwear.source import SourceLook, read_source_look, source_inputs
from usdwear.source.density import artist_density
from usdwear.wear.layers.bound import ArtistSurface, BoundLayers

log = logging.getLogger(__name__)

#: the material purpose read: a final render's look (falls back to allPurpose)
PURPOSE = "full"
#: a cached read of the asset's materials in the bake cache's folder: ``<key>.source.npz``
CACHE_SUFFIX = ".source.npz"
_ROLES = ("finish", "under")
_MAPS = ("base_color", "roughness", "metallic", "normal", "opacity", "occlusion")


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
    ``metallic`` where the asset's own material wears (it may be a metal, or textured), and
    ``opacity`` where such a material is not opaque (:func:`source_digests`)."""
    if task.bound is None or not task.bound.any:
        return ()
    return ("metallic", "opacity") if translucent(task.source_digest) else ("metallic",)


def translucent(digests: dict | None) -> bool:
    """Whether a bound role's material is not opaque (:func:`source_digests`' records)."""
    return any(entry.get("opacity", False) for entry in (digests or {}).values())


def _ignored(root_path: str) -> str:
    """usdwear's own materials under the wear root: once an overlay binds them they are the
    composed binding, but never the asset's material."""
    return contract.materials_scope(str(root_path))


def source_digests(mesh: Usd.Prim, bound: BoundMaterials | None, root_path: str) -> dict | None:
    """``{role: {"material": named path or None, "digest": sha256}}`` (and ``"opacity":
    True`` where that material is not opaque), None without a bound role (``root_path``: the
    wear root's)."""
    roles = _roles(bound)
    if not roles:
        return None
    records = {}
    for role, path in roles:
        digest, not_opaque = source_inputs(
            mesh, purpose=PURPOSE, material=path, ignore=_ignored(root_path)
        )
        records[role] = {"material": path, "digest": digest}
        if not_opaque:  # only then: opaque materials keep the records (and hashes) they had
            records[role]["opacity"] = True
    return records


def artist_density_of(mesh: Usd.Prim, geometry, bound: BoundMaterials | None, root_path: str):
    """The densest :class:`usdwear.source.density.ArtistDensity` of the bound roles' materials
    on ``geometry``, None without a bound role or a measurable texture."""
    best = None
    for _role, path in _roles(bound):
        try:
            found = artist_density(
                mesh, geometry, purpose=PURPOSE, material=path, ignore=_ignored(root_path)
            )
        except (UsdwearError, ValueError, TypeError, IndexError) as error:
            # an odd value in the network only costs the measurement: the read itself reports
            # what it cannot read
            log.debug("<%s>: artist texel density not measured (%s)", mesh.GetPath(), error)
            continue
        if found is not None and (best is None or found.texels_per_metre > best.texels_per_metre):
            best = found
    return best


def read_looks(
    mesh: Usd.Prim, geometry, maps, bound: BoundMaterials | None, root_path: str
) -> dict:
    """``{role: SourceLook}`` of every bound role of ``mesh`` at the wear resolution."""
    ignore = _ignored(root_path)
    return {
        role: read_source_look(mesh, geometry, maps, purpose=PURPOSE, material=path, ignore=ignore)
        for role, path in _roles(bound)
    }


def as_surface(look: SourceLook, *, opacity: bool = False) -> ArtistSurface:
    """``opacity``: carry the material's opacity (the mesh has an opacity texture)."""
    return ArtistSurface(
        base_color=look.base_color,
        roughness=look.roughness,
        normal=look.normal,
        metallic=look.metallic,
        opacity=look.opacity if opacity else None,
        occlusion=look.occlusion,
    )


def _cache_key(task, bake_key: str) -> str:
    """What a read depends on: the bake (geometry, wear UV set, resolution), what the
    materials read (:func:`source_digests`) and the reader's code."""
    inputs = {"code": code_digest(SOURCE_CODE), "bake": bake_key, "source": task.source_digest}
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _load(path: Path) -> BoundLayers | None:
    try:
        with np.load(path, allow_pickle=False) as entry:
            arrays = {name: entry[name] for name in entry.files}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):  # a torn entry: read again
        return None
    roles = {}
    for role in _ROLES:
        if f"{role}.base_color" in arrays:
            roles[role] = ArtistSurface(
                **{m: arrays[f"{role}.{m}"] for m in _MAPS if f"{role}.{m}" in arrays}
            )
    if not roles:
        return None
    return BoundLayers(**roles, opacity=any(r.opacity is not None for r in roles.values()))


def _store(path: Path, layers: BoundLayers) -> None:
    arrays = {}
    for role in _ROLES:
        surface = getattr(layers, role)
        for name in _MAPS if surface is not None else ():
            value = getattr(surface, name)
            if value is not None:
                arrays[f"{role}.{name}"] = np.asarray(value, dtype=np.float32)
    try:
        with replacing(path, suffix=".npz") as temporary:
            np.savez(temporary, **arrays)
    except OSError as error:  # a cache is a bonus: the read stands
        log.warning("%s: the asset's material read is not cached (%s)", path, error)


def read_bound_layers(
    stage: Usd.Stage, task, maps, cache_dir=None, bake_key: str = ""
) -> BoundLayers | None:
    """The layering's :class:`BoundLayers` of one mesh task (None without a bound role);
    every warning of a fresh read is logged with the mesh (``validate`` reports them too).

    With ``cache_dir`` (the bake cache's folder) and the mesh's ``bake_key``, a read is kept
    there and served again while neither the bake nor the materials' inputs change, so a
    story change does not read every texture again.
    """
    if task.bound is None or not task.bound.any:
        return None
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / f"{_cache_key(task, bake_key)}{CACHE_SUFFIX}"
        cached = _load(path) if path.is_file() else None
        if cached is not None:
            return cached
    mesh = stage.GetPrimAtPath(task.mesh_path)
    looks = read_looks(mesh, task.geometry, maps, task.bound, task.root_path)
    for role, look in looks.items():
        for message in look.warnings:
            log.warning("<%s> wear %s material: %s", task.mesh_path, role, message)
    carry = translucent(task.source_digest)
    layers = BoundLayers(
        finish=as_surface(looks["finish"], opacity=carry) if "finish" in looks else None,
        under=as_surface(looks["under"], opacity=carry) if "under" in looks else None,
        opacity=carry,
    )
    if path is not None:
        _store(path, layers)
    return layers
