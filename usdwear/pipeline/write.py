"""Phase 4, write: the texture files of one (mesh, story), each atomic, each dropped from
memory as soon as it is on disk (``usdwear.files.textures`` encodes and writes them).

Encoding a 4096^2 PNG takes up to two seconds (the 16-bit normal map) and OpenImageIO releases
the GIL while it compresses, so the files are written by :data:`WRITERS` threads
(:class:`Writers`) while the caller derives the next channel, or the next story of the mesh:
the files' bytes do not depend on the order they are written in.
"""

from __future__ import annotations

from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path

import numpy as np

from usdwear.files.textures import write_texture
from usdwear.output import contract
from usdwear.output.folder import prepare_write
from usdwear.progress import report

#: texture files encoded at once
WRITERS = 2


def _write_one(folder: Path, relative: str, channel: str, array, texture_format: str) -> None:
    kind, depth = contract.CHANNEL_KINDS[channel]
    # EXR: per channel (normals float); tx: the PNG's values, tiled and mipmapped
    bit_depth = contract.EXR_BIT_DEPTHS[channel] if texture_format == "exr" else depth
    # through no link inside the folder (usdwear.output.folder.prepare_write)
    path = prepare_write(folder, relative)
    write_texture(path, array, kind=kind, bit_depth=bit_depth)


class Writers:
    """Texture writes on ``count`` threads, at most ``count`` running and one more array
    waiting (memory stays bounded however fast the channels come).

    :meth:`submit` raises the first failed write seen so far; :meth:`finish` waits for every
    write and raises the first failure. As a context manager it waits for the writes started
    even when the block fails, so no half-written file is left to a crashed writer.
    """

    def __init__(self, count: int = WRITERS):
        self.count = max(1, int(count))
        self._pool = ThreadPoolExecutor(self.count, thread_name_prefix="usdwear-write")
        self._running: set[Future] = set()
        self._submitted = self._written = 0

    def _settle(self, block: bool) -> None:
        """Drop the finished writes (raising a failure); ``block``: wait for one to finish."""
        if not self._running:
            return
        if block:  # a sliding window: the next file starts as soon as any write is done
            done, self._running = wait(self._running, return_when=FIRST_COMPLETED)
        else:
            done, self._running = wait(self._running, timeout=0)
        for future in done:
            future.result()  # a failed write stops the caller here
        self._written += len(done)
        if done:
            report("encode", self._written, self._submitted)

    def submit(self, folder: Path, relative: str, channel: str, array, texture_format: str):
        self._settle(block=False)
        while len(self._running) >= self.count:
            self._settle(block=True)
        self._running.add(
            self._pool.submit(_write_one, folder, relative, channel, array, texture_format)
        )
        self._submitted += 1

    def finish(self) -> None:
        """Wait for every write; raise the first that failed."""
        running, self._running = self._running, set()
        done, _ = wait(running)
        for future in done:
            future.result()
        self._written += len(done)
        if done:
            report("encode", self._written, self._submitted)

    def __enter__(self) -> Writers:
        return self

    def __exit__(self, *exc) -> None:
        self._pool.shutdown(wait=True)


def write_channels(
    channels: Iterable[tuple[str, np.ndarray]],
    folder: Path,
    relative: dict,
    texture_format: str,
    *,
    writers: Writers | int = WRITERS,
) -> None:
    """Write the texture files of one (mesh, story) atomically.

    ``channels``: ``(channel, array)`` pairs (``usdwear.pipeline.derive.channel_arrays``);
    ``relative``: channel -> path under ``folder`` (``contract.texture_paths``); ``folder``:
    the texture folder as it resolves. ``writers``: a :class:`Writers` the caller finishes
    (the files may still be written when this returns), or a thread count (then every file
    is on disk when this returns). A failed write is raised and no channel is derived after
    it.
    """
    if isinstance(writers, Writers):
        for channel, array in channels:
            writers.submit(folder, relative[channel], channel, array, texture_format)
            del array
        return
    if writers <= 1:
        for channel, array in channels:
            _write_one(folder, relative[channel], channel, array, texture_format)
            del array
        return
    with Writers(writers) as own:
        write_channels(channels, folder, relative, texture_format, writers=own)
        own.finish()
