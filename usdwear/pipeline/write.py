"""Phase 4, write: the texture files of one (mesh, story), each atomic, each dropped from
memory as soon as it is on disk (``usdwear.files.textures`` encodes and writes them)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from usdwear.files.textures import write_texture
from usdwear.output import contract
from usdwear.output.folder import prepare_write


def write_channels(
    channels: Iterable[tuple[str, np.ndarray]], folder: Path, relative: dict, texture_format: str
) -> None:
    """Write the four texture files of one (mesh, story) atomically.

    ``channels``: ``(channel, array)`` pairs (``usdwear.pipeline.derive.channel_arrays``);
    ``relative``: channel -> path under ``folder`` (``contract.texture_paths``); ``folder``:
    the texture folder as it resolves.
    """
    for channel, array in channels:
        kind, depth = contract.CHANNEL_KINDS[channel]
        # EXR: per channel (normals float); tx: the PNG's values, tiled and mipmapped
        bit_depth = contract.EXR_BIT_DEPTHS[channel] if texture_format == "exr" else depth
        # through no link inside the folder (usdwear.output.folder.prepare_write)
        path = prepare_write(folder, relative[channel])
        write_texture(path, array, kind=kind, bit_depth=bit_depth)
        del array
