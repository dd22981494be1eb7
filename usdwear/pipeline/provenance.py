"""Provenance: the inputs record of one (mesh, story) and its hash.

The record lists everything the (mesh, story)'s textures are derived from — the bake key
(geometry, occluders in reach, bake settings), the usage map's bytes, the wear and story
settings, the look, the texture options and the digest of the derivation code — as JSON-able
values. Its sha256 is the material's ``inputsHash``: re-runs skip what is unchanged, texture
names carry it, and ``validate`` recomputes it (:func:`current_inputs`) to report stale output
and, from the record stored beside it, name what changed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import NamedTuple

import numpy as np
from pxr import Usd, UsdGeom

from usdwear.arrays import udim
from usdwear.cache.bake import bake_key
from usdwear.cache.unwrap import UnwrapCache
from usdwear.code_version import BAKE_CODE, STORY_CODE, code_digest
from usdwear.errors import AssetError, GeometryError
from usdwear.files import textures
from usdwear.files.assets import asset_digest
from usdwear.look import DEFAULT_LOOK, Look
from usdwear.output import contract
from usdwear.pipeline import aging
from usdwear.pipeline.bound import optional_channels
from usdwear.pipeline.tasks import (
    MeshTask,
    ProcessOptions,
    bake_settings_for,
    grain_axis_of,
    mesh_task,
    occluders_for,
    resolution_of,
    stories_of,
    tiles_of,
    wear_geometry,
)
from usdwear.schema import settings as wear_settings
from usdwear.usd.geometry import extract_mesh, scene_meshes


def file_digest(path: str | None) -> str:
    """sha256 hex of the bytes Ar reads for a resolved asset path (a file, a file inside a
    usdz, a resolver's asset: :func:`usdwear.files.assets.asset_digest`); ``none`` without a path,
    ``unreadable:PATH`` on an error."""
    if not path:
        return "none"
    try:  # a regular file only (a FIFO or /dev/zero must not hang the run)
        return asset_digest(path, max_bytes=textures.MAX_IMAGE_FILE_BYTES)
    except (OSError, AssetError):
        return f"unreadable:{path}"


def usage_map_digest(path: str | None, tiles) -> str:
    """:func:`file_digest` of a usage map; for a tiled one (``<UDIM>`` in its path) the
    digest of each tile's file the mesh uses (``tiles``; the 0-1 tile for a single-tile
    mesh), as ``1001:<sha256>,1002:<sha256>``."""
    if not path or not udim.is_tiled(path):
        return file_digest(path)
    return ",".join(f"{t}:{file_digest(udim.tile_path(path, t))}" for t in tiles)


def mesh_tiles(task: MeshTask) -> tuple[int, ...]:
    """The UDIM tiles a mesh's textures cover: its layout's, or ``(1001,)`` for one 0-1 tile."""
    tiles = tiles_of(task) if task.geometry is not None else None
    return tiles or (udim.FIRST_TILE,)


def array_digest(values) -> str:
    if values is None:
        return "none"
    values = np.ascontiguousarray(values)
    return hashlib.sha256(values.tobytes() + str(values.shape).encode()).hexdigest()


def record_digest(record: dict) -> str:
    """sha256 hex of an :func:`inputs_record` (its canonical JSON)."""
    text = json.dumps(record, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


#: settings the record holds by their effect instead: the resolution a mesh gets (from
#: wear:resolution or wear:texelDensity), the grain axis it resolves to, the look digest and
#: the [parameters] its preset / file give (so moving a look file, or a density that rounds
#: to the same power of two, re-derives nothing); wear:autoUV by the UVs it gives (bake key)
_BY_EFFECT = ("default_story", "texel_density", "look_preset", "look", "auto_uv")


def inputs_record(task: MeshTask, story: str, bake_key: str, options: ProcessOptions) -> dict:
    """Everything the (mesh, story) textures are derived from, as JSON-able values.

    Its digest is the material's ``inputsHash``; the record itself is kept beside it
    (``customData.usdwear.inputsRecord``) so ``validate`` can name what changed.
    """
    story_settings = task.stories[story]
    resolution = resolution_of(task, options)[0]
    settings = {
        k: v
        for k, v in task.settings.as_dict().items()
        if "usage_map" not in k and k not in _BY_EFFECT
    }
    settings.update(resolution=resolution, grain_axis=grain_axis_of(task))
    record = {
        "code": code_digest(STORY_CODE),
        # in the bake key too, but kept apart so validate can tell it from a geometry change
        "bake_code": code_digest(BAKE_CODE),
        "look": task.look.digest(),
        # what each texture is encoded as (kind, PNG bit depth, EXR pixel type): values, not code
        "channels": {
            c: [*contract.CHANNEL_KINDS[c], contract.EXR_BIT_DEPTHS[c]]
            for c in (*contract.TEXTURE_CHANNELS, *optional_channels(task))
        },
        "bake": bake_key,
        # the usage map enters by content below; the default story changes no texture
        "settings": settings,
        "usage_scale": story_settings.usage_scale,
        "usage_map": usage_map_digest(story_settings.usage_map, mesh_tiles(task)),
        # a mesh painted through primvars:wear:usage: its values are an input too
        "corner_usage": array_digest(task.geometry.corner_usage if task.geometry else None),
        "texture_format": options.texture_format,
        "resolution": resolution,
    }
    if task.source_digest is not None:
        # the asset's own material (wear:finish / wear:underMaterial = bound): its networks,
        # textures and .mtlx files by content
        record["source"] = task.source_digest
    return record


def inputs_hash(task: MeshTask, story: str, bake_key: str, options: ProcessOptions) -> str:
    """Hash of everything the (mesh, story) textures are derived from (:func:`inputs_record`)."""
    return record_digest(inputs_record(task, story, bake_key, options))


def recorded_options_of(options: ProcessOptions) -> dict:
    """The options a material records (what changes its output besides its inputs); a look
    other than the default is recorded whole, so validate and later partial runs use it."""
    recorded = {
        "resolution": int(options.resolution or 0),
        "aoRays": int(options.ao_rays),
        "textureFormat": options.texture_format,
    }
    if options.look is not None and options.look != DEFAULT_LOOK:
        recorded["look"] = json.dumps(options.look.as_dict(), sort_keys=True)
    return recorded


def recorded_options(record: dict | None) -> ProcessOptions:
    """The ProcessOptions a material's ``customData.usdwear`` says it was made with.

    ``process`` flags such as ``--resolution`` and ``--rays`` change the output, so staleness
    must be judged against the options actually used, not the defaults.
    """
    used = (record or {}).get("options") or {}
    look = Look.from_dict(json.loads(used["look"])) if used.get("look") else None
    return ProcessOptions(
        resolution=used.get("resolution") or None,
        ao_rays=int(used.get("aoRays", ProcessOptions.ao_rays)),
        texture_format=str(used.get("textureFormat", ProcessOptions.texture_format)),
        look=look,
    )


class CurrentInputs(NamedTuple):
    """What ``process`` would hash now for one (mesh, story) (:func:`current_inputs`)."""

    task: MeshTask
    bake_key: str
    #: the bake key of the mesh alone (no occluders): tells its own geometry from neighbours'
    mesh_bake_key: str
    record: dict


def current_inputs(
    mesh_prim: Usd.Prim,
    story: str,
    *,
    options: ProcessOptions | None = None,
    scene=None,
    memo: dict | None = None,
    unwrap_cache: UnwrapCache | None = None,
    time: float | None = None,
) -> CurrentInputs:
    """The :func:`inputs_record` of ``mesh_prim`` in ``story`` as the stage is now (at stage
    time ``time`` for a story that ages: that time's usage scale; None: the default time's,
    the last sample's).

    Pass the options the output was made with (:func:`recorded_options` of the material's
    ``customData.usdwear``). Extracts geometry (cheap) but never bakes: the bake key hashes
    the bake's inputs, not its result. ``scene`` is ``usd.geometry.scene_meshes(stage)``: pass
    it when checking many meshes of one stage so the occluders are read once (an
    ``OccluderIndex`` of them, so they are indexed once too). ``memo``: a dict the caller
    keeps while the stage does not change: a mesh's geometry, settings and bake keys are then
    read once for all of its stories. ``unwrap_cache`` where process keeps automatic UVs
    (else they are computed again).
    """
    options = options or ProcessOptions()
    look = options.look.digest() if options.look is not None else None
    memo_key = (str(mesh_prim.GetPath()), options.resolution, options.ao_rays, look)
    if memo is not None and memo_key in memo:
        task, key, alone = memo[memo_key]
        stories, samples = stories_of(mesh_prim, [story])
        task = dataclasses.replace(task, stories=stories, usage_scale_samples=samples)
        current = CurrentInputs(task, key, alone, inputs_record(task, story, key, options))
        return current if time is None else inputs_at(current, story, time, options)
    root = wear_settings.wear_root_of(mesh_prim)
    # the id names files only; the record does not hold it (no need for the root's other
    # meshes to tell colliding ids apart)
    mesh_id = contract.path_id(mesh_prim.GetPath().MakeRelativePath(root.GetPath()))
    task = mesh_task(mesh_prim, root, mesh_id, [story], options.look)
    cache = UsdGeom.XformCache()
    try:
        task.geometry = extract_mesh(mesh_prim, uv_set=task.settings.uv_set, xform_cache=cache)
        error = None
    except GeometryError as failed:
        error = failed
    # the geometry process bakes: automatic UVs where the mesh's own are unusable
    task.geometry = wear_geometry(
        mesh_prim, task, error, unwrap_cache or UnwrapCache(None), xform_cache=cache
    )
    if scene is None:
        scene = scene_meshes(mesh_prim.GetStage(), xform_cache=cache)
    settings = bake_settings_for(task, options)
    key = bake_key(task.geometry, occluders_for(task, scene), settings)
    alone = bake_key(task.geometry, [], settings)
    current = CurrentInputs(task, key, alone, inputs_record(task, story, key, options))
    if memo is not None:
        memo[memo_key] = (task, key, alone)
    return current if time is None else inputs_at(current, story, time, options)


def inputs_at(
    current: CurrentInputs, story: str, time: float, options: ProcessOptions | None = None
) -> CurrentInputs:
    """``current`` (of ``story``, made with ``options``) at stage time ``time``: the inputs of
    the story sample a story that ages shows then (:func:`usdwear.pipeline.aging.sample_at`);
    ``current`` itself for a story that does not age."""
    if not aging.ages(current.task, story):
        return current
    task = aging.sample_at(current.task, story, time)
    record = inputs_record(task, story, current.bake_key, options or ProcessOptions())
    return current._replace(task=task, record=record)


def expected_inputs_hash(
    mesh_prim: Usd.Prim,
    story: str,
    *,
    options: ProcessOptions | None = None,
    scene: list | None = None,
) -> str:
    """The inputs hash ``process`` would record now for ``mesh_prim`` in ``story``
    (see :func:`current_inputs`)."""
    return record_digest(current_inputs(mesh_prim, story, options=options, scene=scene).record)
