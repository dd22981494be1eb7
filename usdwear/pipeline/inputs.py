"""The files a (mesh, story) reads besides the stage: its painted usage map.

Kept apart from :mod:`.derive` (which touches no file) and from :mod:`.run` (orchestration):
this is derivation input, so its code enters the inputs record's code digest.

The map is read through Ar (:func:`usdwear.files.assets.read_asset`: a file, a file inside a
``.usdz``, a custom resolver's asset) and decoded from those bytes, the same bytes its digest
in the inputs record is of.
"""

from __future__ import annotations

from pathlib import PurePosixPath

import numpy as np

from usdwear.arrays import udim
from usdwear.errors import AssetError, UsageMapError
from usdwear.files.assets import is_missing, local_file, read_asset
from usdwear.files.textures import MAX_IMAGE_FILE_BYTES, read_usage_map
from usdwear.pipeline.tasks import MeshTask


def _fix(problem: str) -> str:
    if is_missing(problem):
        return "paint the map or fix the path (relative paths resolve against the layer)"
    if problem.startswith("not a regular file"):
        return "point the asset path at an image file (PNG or EXR)"
    return "re-export it as an 8/16-bit PNG or an EXR"


def usage_map_tile(task: MeshTask, story: str, tile: int | None) -> str:
    """The usage map file of one tile: a tiled map (``<UDIM>`` in its path) names one file
    per tile, the 0-1 tile's for a single-tile mesh; a map without ``<UDIM>`` serves only a
    single-tile mesh (UsageMapError naming the tiles otherwise)."""
    s = task.stories[story]
    if udim.is_tiled(s.usage_map):
        return udim.tile_path(s.usage_map, tile or udim.FIRST_TILE)
    if tile is not None:
        tiles = ", ".join(map(str, udim.layout_tiles(task.geometry.uvs) or (tile,)))
        raise UsageMapError(
            f"<{task.mesh_path}> {s.usage_map_attribute} = @{s.usage_map_authored}@: the mesh's "
            f"UVs are laid out in UDIM tiles ({tiles}), one map cannot cover them; paint one "
            f"map per tile and name them with {udim.UDIM_TOKEN} in the path "
            f"(busy.{udim.UDIM_TOKEN}.png for busy.1001.png, busy.1002.png, ...)"
        )
    return s.usage_map


def read_usage(
    task: MeshTask, story: str, resolution: int, tile: int | None = None
) -> np.ndarray | None:
    """The story's painted usage map (N, N) float32, read by ``usdwear.files.textures``; None when
    the story has no map (derive then falls back to the primvar). ``tile``: the map of one
    UDIM tile (:func:`usage_map_tile`)."""
    s = task.stories[story]
    if not s.usage_map:
        return None
    attribute = s.usage_map_attribute
    wanted = usage_map_tile(task, story, tile)
    try:
        asset = read_asset(wanted, max_bytes=MAX_IMAGE_FILE_BYTES)
    except AssetError as error:
        problem = str(error)
        if is_missing(problem):  # the path as authored, and where it was looked for
            shown = f"@{s.usage_map_authored}@: {problem} (looked for {wanted})"
        else:  # the asset it resolved to, as textures.read_usage_map names it
            shown = f"@{wanted}@: {problem}"
        raise UsageMapError(f"<{task.mesh_path}> {attribute} = {shown}; {_fix(problem)}") from None
    suffix = PurePosixPath(wanted.rstrip("]")).suffix
    with local_file(asset.data, suffix) as path:
        del asset  # the copy is all the decoder needs
        return read_usage_map(
            path,
            resolution=resolution,
            prim_path=task.mesh_path,
            attribute=attribute,
            shown=wanted,
        )
