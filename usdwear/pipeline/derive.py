"""Phase 3, derive: a (mesh, story)'s usage and its PBR channels, from arrays only.

The usage map arrives as pixels (``usdwear.files.textures`` reads it, in the run phase); the bake
maps and the story-independent patterns come from the caches. Nothing here touches a file.
A kernel error names the kernel's parameter; here it becomes the schema attribute the artist
set (``pattern_scale`` -> ``wear:patternScale``) on the mesh it came from.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Iterator

import numpy as np
from pxr import Sdf

from usdwear.errors import SettingError, UsageInputError
from usdwear.output.contract import SURFACE_CHANNELS
from usdwear.pipeline.tasks import MeshTask, grain_axis_of
from usdwear.schema import settings as wear_settings
from usdwear.wear.parameters import WearParameters
from usdwear.wear.relief import wear_normal
from usdwear.wear.stack import derive as stack_derive
from usdwear.wear.stack import story_channels
from usdwear.wear.usage import remap_usage, usage_from_corners, usage_through_uvs

log = logging.getLogger(__name__)

#: kernel parameter -> the schema attribute it comes from
KERNEL_ATTRIBUTES = {
    "under_material": "wear:underMaterial",
    "paint_color": "wear:paintColor",
    "stairs": "wear:stairs",
    "pattern_scale": "wear:patternScale",
    "seed": "wear:seed",
    "min_usage": "wear:minUsage",
    "max_usage": "wear:maxUsage",
    "min_usage, max_usage": "wear:minUsage, wear:maxUsage",
    "corner_usage": wear_settings.USAGE_PRIMVAR,
}


def _story_attributes(task: MeshTask, story: str) -> dict[str, str]:
    """The kernel parameters whose attribute depends on the story and where usage came from."""
    s = task.stories[story]
    painted = s.usage_map_attribute if s.usage_map else wear_settings.USAGE_PRIMVAR
    return {
        "painted": painted,
        "usage": painted,
        "usage_scale": wear_settings.story_attribute(story, "usageScale"),
    }


def as_setting_error(
    task: MeshTask, error: UsageInputError, story: str | None = None
) -> SettingError:
    """A kernel's error restated for the artist: prim, attribute, value, requirement."""
    names = dict(KERNEL_ATTRIBUTES, **(_story_attributes(task, story) if story else {}))
    attribute = names.get(error.argument, error.argument)
    return SettingError(task.mesh_path, attribute, error.value, error.requirement)


def pattern_seed(seed: int, mesh_path: str, root_path: str) -> int:
    """The seed of one mesh's patterns: a stable hash of ``wear:seed`` and the mesh's path
    under its wear root, in [0, 2**31 - 1024).

    Copies of one mesh (references, de-instanced instances, duplicated props) share their
    object space, so one seed would stamp the same chips, grunge and grain on every copy: the
    repetition the thesis sets out to break (3.1.1, the repeated steps). The path makes each
    copy its own; ``wear:seed`` still changes them all. Stable across runs, machines and
    Python versions (sha256, not ``hash()``); the head room below 2**31 keeps the kernels'
    per-pattern seed offsets in range.
    """
    relative = str(Sdf.Path(mesh_path).MakeRelativePath(Sdf.Path(root_path)))
    digest = hashlib.sha256(f"usdwear-pattern-seed:{int(seed)}:{relative}".encode()).digest()
    return int.from_bytes(digest[:8], "little") % (2**31 - 1024)


def wear_parameters(task: MeshTask) -> WearParameters:
    """The wear kernels' parameters of one mesh, from its effective settings."""
    s = task.settings
    try:
        bound = task.bound
        roles = () if bound is None else ("finish",) * bound.finish + ("under",) * bound.under
        return WearParameters(
            # a bound under-material keeps cement as the procedural stand-in of the coat's relief
            under_material="cement" if s.under_material == "bound" else s.under_material,
            bound=roles,
            paint_color=s.paint_color,
            stairs=s.stairs,
            pattern_scale=s.pattern_scale,
            seed=pattern_seed(s.seed, task.mesh_path, task.root_path),
            grain_axis=grain_axis_of(task),
            look=task.look,
        )
    except UsageInputError as error:
        raise as_setting_error(task, error) from error


def story_usage(task: MeshTask, story: str, maps, painted: np.ndarray | None) -> np.ndarray:
    """Usage in [0, 1] per texel for one story.

    ``painted``: the story's usage map as read (N, N) float32, or None. Without one the
    mesh's ``primvars:wear:usage`` is rasterised; without that, the mesh is untouched (0).
    A mesh with automatic UVs (``geometry.auto_uv``) reads its map through its own UVs
    (:func:`~usdwear.wear.usage.usage_through_uvs`); without own UVs it has no map to read.
    """
    try:
        if painted is not None and task.geometry.auto_uv is not None:
            source_uvs = task.geometry.auto_uv.source_uvs
            if source_uvs is None:
                log.info(
                    "<%s> has automatic UVs and no UVs of its own: its usage map in story %s "
                    "cannot be looked up (primvars:wear:usage or usageScale alone apply)",
                    task.mesh_path,
                    story,
                )
                painted = None
            else:
                painted = usage_through_uvs(painted, source_uvs, maps)
        if painted is None and task.geometry.corner_usage is not None:
            painted = usage_from_corners(task.geometry.corner_usage, maps)
        elif painted is None:
            log.warning(
                "<%s> has no usage map and no %s primvar in story %s: treated as untouched "
                "(usage 0)",
                task.mesh_path,
                wear_settings.USAGE_PRIMVAR,
                story,
            )
            painted = np.zeros((maps.resolution, maps.resolution), np.float32)
        return remap_usage(
            painted,
            min_usage=task.settings.min_usage,
            max_usage=task.settings.max_usage,
            usage_scale=task.stories[story].usage_scale,
        )
    except UsageInputError as error:
        raise as_setting_error(task, error, story) from error


def channel_arrays(
    task: MeshTask, story: str, maps, painted, patterns, *, workers: int, bound=None
) -> Iterator[tuple[str, np.ndarray]]:
    """``(channel, array)`` of one (mesh, story), one at a time, for the write phase.

    Base colour, roughness and occlusion come from ``usdwear.wear.stack.story_channels`` (masks in
    row blocks); the normal map is derived only after they were handed out, so a caller that
    drops each array once it is written holds no more than the surface maps, the arrays its
    writers encode and one normal (the writers take each array at once and encode it while
    the normal is derived).
    ``bound``: the asset's own materials (``usdwear.wear.layers.bound.BoundLayers``,
    pipeline/bound.py); their normal map is combined with the relief normal.
    """
    usage = story_usage(task, story, maps, painted)
    try:
        surface = story_channels(
            maps, usage, wear_parameters(task), patterns=patterns, workers=workers, bound=bound
        )
    except UsageInputError as error:
        raise as_setting_error(task, error, story) from error
    del usage
    height, artist_normal = surface.height, surface.artist_normal
    # metallic, opacity: only where the asset's material needs them (None otherwise)
    channels = [
        (channel, getattr(surface, name))
        for channel, name in SURFACE_CHANNELS.items()
        if getattr(surface, name) is not None
    ]
    del surface
    while channels:  # handed out one by one, held by nobody here once yielded
        yield channels.pop(0)
    normal = wear_normal(height, maps, patterns.look, artist_normal)
    del height, artist_normal
    yield "normal", normal


def derive_whole(
    task: MeshTask, story: str, maps, painted, patterns=None, *, workers: int = 1, bound=None
):
    """``(WearMasks, PBRChannels)`` of one (mesh, story), masks whole (for looking at them)."""
    usage = story_usage(task, story, maps, painted)
    try:
        return stack_derive(
            maps, usage, wear_parameters(task), patterns=patterns, workers=workers, bound=bound
        )
    except UsageInputError as error:
        raise as_setting_error(task, error) from error
