"""The files a (mesh, story) reads besides the stage: its painted usage map.

Kept apart from :mod:`.derive` (which touches no file) and from :mod:`.run` (orchestration):
this is derivation input, so its code enters the inputs record's code digest.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usdwear.errors import UsageMapError
from usdwear.pipeline.tasks import MeshTask
from usdwear.textures import read_usage_map


def read_usage(task: MeshTask, story: str, resolution: int) -> np.ndarray | None:
    """The story's painted usage map (N, N) float32, read by ``usdwear.textures``; None when
    the story has no map (derive then falls back to the primvar)."""
    s = task.stories[story]
    if not s.usage_map:
        return None
    attribute = s.usage_map_attribute
    if not Path(s.usage_map).exists():  # a FIFO or device: read_usage_map names it
        raise UsageMapError(
            f"<{task.mesh_path}> {attribute} = @{s.usage_map_authored}@: file not found "
            f"(looked for {s.usage_map}); paint the map or fix the path"
        )
    return read_usage_map(
        s.usage_map, resolution=resolution, prim_path=task.mesh_path, attribute=attribute
    )
