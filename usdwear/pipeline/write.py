"""Phase 4, write: the texture files of one (mesh, story), each atomic, each dropped from
memory as soon as it is on disk (``usdwear.files.textures`` encodes and writes them).

Encoding a 4096^2 PNG takes about a second and OpenImageIO releases the GIL while it
compresses, so the channels are written by :data:`WRITERS` threads while the caller's
generator derives the next one (the normal map comes last): the files' bytes do not depend on
the order they are written in.
"""

from __future__ import annotations

from collections.abc import Iterable
from concurrent.futures import FIRST_EXCEPTION, Future, ThreadPoolExecutor, wait
from pathlib import Path

import numpy as np

from usdwear.files.textures import write_texture
from usdwear.output import contract
from usdwear.output.folder import prepare_write

#: texture files encoded at once
WRITERS = 2


def _write_one(folder: Path, relative: str, channel: str, array, texture_format: str) -> None:
    kind, depth = contract.CHANNEL_KINDS[channel]
    # EXR: per channel (normals float); tx: the PNG's values, tiled and mipmapped
    bit_depth = contract.EXR_BIT_DEPTHS[channel] if texture_format == "exr" else depth
    # through no link inside the folder (usdwear.output.folder.prepare_write)
    path = prepare_write(folder, relative)
    write_texture(path, array, kind=kind, bit_depth=bit_depth)


def write_channels(
    channels: Iterable[tuple[str, np.ndarray]],
    folder: Path,
    relative: dict,
    texture_format: str,
    *,
    writers: int = WRITERS,
) -> None:
    """Write the texture files of one (mesh, story) atomically, ``writers`` at a time.

    ``channels``: ``(channel, array)`` pairs (``usdwear.pipeline.derive.channel_arrays``);
    ``relative``: channel -> path under ``folder`` (``contract.texture_paths``); ``folder``:
    the texture folder as it resolves. The first failure is raised once every write started
    has ended; no channel is derived after it.
    """
    if writers <= 1:
        for channel, array in channels:
            _write_one(folder, relative[channel], channel, array, texture_format)
            del array
        return
    with ThreadPoolExecutor(writers, thread_name_prefix="usdwear-write") as pool:
        running: set[Future] = set()
        for channel, array in channels:
            running.add(
                pool.submit(_write_one, folder, relative[channel], channel, array, texture_format)
            )
            del array
            done, running = wait(running, timeout=0)
            for future in done:
                future.result()  # a failed write stops the derive here
            if len(running) >= writers:  # at most one array waits while the next is derived
                done, running = wait(running, return_when=FIRST_EXCEPTION)
                for future in done:
                    future.result()
        done, _ = wait(running)
        for future in done:
            future.result()
