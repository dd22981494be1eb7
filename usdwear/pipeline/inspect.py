"""Looking at what ``process`` computes: every bake map (``usdwear bake``) and every map, mask
and channel of one mesh and story (``usdwear preview --maps``). Both read the caches
``process`` uses, so looking at a processed stage costs no ray work."""

from __future__ import annotations

import logging
import os
from dataclasses import fields
from pathlib import Path

import numpy as np

from usdwear.bake import bake_mesh
from usdwear.cache.bake import BakeCache, bake_key
from usdwear.errors import UsageError, UsdwearError
from usdwear.files.textures import write_texture
from usdwear.output import contract
from usdwear.pipeline import derive
from usdwear.pipeline.bound import read_bound_layers
from usdwear.pipeline.inputs import read_usage
from usdwear.pipeline.tasks import (
    MeshTask,
    ProcessOptions,
    bake_settings_for,
    cache_directory,
    collect,
    extract_geometry,
    occluders_for,
    tiles_of,
)
from usdwear.progress import Progress
from usdwear.schema import require_registered
from usdwear.threads import noise_threads_from_environment, ray_threads_from_environment
from usdwear.usd.stage_io import open_stage
from usdwear.wear.masks import debug_layers

log = logging.getLogger(__name__)


def _map_images(maps) -> dict[str, np.ndarray]:
    """Baked maps as displayable arrays in [0, 1] (signed maps remapped from [-1, 1])."""
    return {
        "ao": maps.ao,
        "curvature": maps.curvature * 0.5 + 0.5,
        "world_normal": maps.world_normal * 0.5 + 0.5,
        "up_facing": maps.up_facing * 0.5 + 0.5,
        "position": _normalise_position(maps.position),
        "coverage": maps.coverage.astype(np.float32),
    }


def _normalise_position(position: np.ndarray) -> np.ndarray:
    lo = position.reshape(-1, 3).min(axis=0)
    hi = position.reshape(-1, 3).max(axis=0)
    return ((position - lo) / np.maximum(hi - lo, 1e-12)).astype(np.float32)


def _prepare(stage_path, options: ProcessOptions):
    require_registered()
    stage = open_stage(stage_path)
    roots = collect(stage, options)
    scene, errors = extract_geometry(stage, roots, options.only)  # --only targets helpers
    return roots, scene, errors, stage


def _bake_task(task: MeshTask, scene, options: ProcessOptions, stage_path, tile=None):
    """The mesh's bake maps, from the cache ``process`` uses when there is one (``--cache-dir``,
    ``$USDWEAR_CACHE`` or an existing ``shot_wear/.cache``); a fresh bake is kept there.
    ``tile``: one UDIM tile's maps."""
    settings = bake_settings_for(task, options, tile)
    occluders = occluders_for(task, scene)
    workers = options.ray_threads or ray_threads_from_environment()
    overlay = Path(options.output) if options.output else contract.default_overlay_path(stage_path)
    folder = cache_directory(options, overlay)
    if not (options.cache_dir or os.environ.get("USDWEAR_CACHE") or folder.is_dir()):
        return bake_mesh(task.geometry, occluders=occluders, settings=settings, workers=workers)
    key = bake_key(task.geometry, occluders, settings)
    maps = BakeCache(folder).load(key) if folder.is_dir() else None
    if maps is None:
        maps = bake_mesh(task.geometry, occluders=occluders, settings=settings, workers=workers)
        try:  # keeping it for the next process is a bonus: looking must not fail on it
            BakeCache(folder).store(key, maps)
        except OSError as error:
            log.warning("%s: bake not cached in %s (%s)", task.mesh_path, folder, error)
    return maps


def bake_to_images(
    stage_path,
    out_dir: Path,
    options: ProcessOptions | None = None,
    progress: Progress | None = None,
) -> tuple[list[Path], list[str]]:
    """``usdwear bake``: bake every wear mesh and write each map as a PNG under ``out_dir``.

    Returns ``(written files, errors)``.
    """
    options = options or ProcessOptions()
    progress = progress or Progress()
    roots, scene, errors, _ = _prepare(stage_path, options)
    tasks = [(root, task) for root in roots for task in root.meshes]
    written = []
    progress.start("bake", len(tasks))
    for root, task in tasks:
        folder = Path(out_dir) / root.root_id
        folder.mkdir(parents=True, exist_ok=True)
        for tile in tiles_of(task) or (None,):  # UDIM: one image per tile
            maps = _bake_task(task, scene, options, Path(stage_path), tile)
            suffix = f".{tile}" if tile else ""
            for name, image in _map_images(maps).items():
                path = folder / f"{task.mesh_id}.{name}{suffix}.png"
                written.append(write_texture(path, image, kind="data", bit_depth=8))
        progress.advance()
    progress.finish()
    return written, errors


def debug_maps(
    stage_path,
    mesh_path: str,
    story: str | None = None,
    resolution: int | None = None,
    options: ProcessOptions | None = None,
) -> dict:
    """Every bake map, wear mask and PBR channel of one mesh and story, for looking at (a mesh
    laid out in UDIM tiles: its first tile's).

    Returns an ordered ``{name: (N, N) or (N, N, 3) float32 in [0, 1]}``.
    """
    options = options or ProcessOptions()
    options.only = [mesh_path]
    if resolution:
        options.resolution = resolution
    try:
        roots, scene, errors, stage = _prepare(stage_path, options)
    except UsageError as error:  # name the option the user gave (preview --maps)
        raise UsageError(
            str(error).replace(f"--only {mesh_path}:", f"--maps {mesh_path}:")
        ) from error
    found = [(r, t) for r in roots for t in r.meshes if t.mesh_path == mesh_path]
    if not found:
        raise UsdwearError(
            errors[0] if errors else f"<{mesh_path}> is not a wear mesh of {stage_path}"
        )
    root, task = found[0]
    story = story or root.default_story
    if story not in task.stories:
        raise UsageError(
            f"--story {story}: <{mesh_path}> has no such story; stories: {root.stories}"
        )
    tile = (tiles_of(task) or (None,))[0]  # UDIM: the first tile's maps
    maps = _bake_task(task, scene, options, Path(stage_path), tile)
    painted = read_usage(task, story, maps.resolution, tile)
    workers = options.noise_threads or noise_threads_from_environment()
    bound = read_bound_layers(stage, task, maps)  # the asset's own material, if it wears
    masks, channels = derive.derive_whole(task, story, maps, painted, workers=workers, bound=bound)
    images = _map_images(maps)
    images["usage"] = derive.story_usage(task, story, maps, painted)
    images.update(debug_layers(masks))
    for f in fields(channels):
        value = getattr(channels, f.name)
        if isinstance(value, np.ndarray):
            if f.name == "normal":
                value = value * 0.5 + 0.5
            elif f.name == "height":  # metres: stretch its range to be visible
                value = (value - value.min()) / max(float(np.ptp(value)), 1e-12)
            images[f.name] = value
    return images
