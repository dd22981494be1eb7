"""The texture folder beside an overlay: locks between concurrent runs, and the clean-up.

Two locks, both ``flock`` on files in the texture folder (they stay: deleting a locked file
lets a waiting run lock a different inode):

- the *overlay lock* (``.<overlay name>.lock``), exclusive: one run at a time re-reads the
  overlay on disk, merges into it and renames the new one into place;
- the *activity lock* (:data:`contract.ACTIVE_LOCK`), shared by every run writing into the
  folder from before its first texture write to its end: a run that can turn it exclusive
  knows nobody else is writing there, so unreferenced files can only be left by killed runs.
"""

from __future__ import annotations

import fcntl
import logging
import os
import threading
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

from pxr import Usd

from usdwear.output import contract
from usdwear.textures import remove_temp_files

log = logging.getLogger(__name__)


@contextmanager
def overlay_lock(overlay: Path) -> Iterator[None]:
    """Exclusive lock of one overlay between concurrent ``process`` runs (farm scale-out with
    ``--only``): each re-reads the overlay under the lock and merges into it."""
    # the lock file lives in the run's own output folder, not beside the artist's stage
    folder = contract.texture_folder(overlay)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f".{Path(overlay).name}.lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


class ActiveRun:
    """The shared activity lock of one run in one texture folder (see the module doc)."""

    def __init__(self, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        # "a": a warm run leaves the file untouched
        self._handle = open(folder / contract.ACTIVE_LOCK, "a")
        fcntl.flock(self._handle, fcntl.LOCK_SH)

    def alone(self) -> bool:
        """Try (without waiting) to hold the lock exclusively: True if no other run is active.

        Converting may drop the shared lock first; call it only when this run writes no more.
        """
        try:
            fcntl.flock(self._handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False
        return True

    def close(self) -> None:
        self._handle.close()  # releases the lock

    def close_when_done(self, pool: ThreadPoolExecutor) -> None:
        """Release only after ``pool``'s running meshes stopped writing (an aborted run: Ctrl-C
        returns at once, the lock stays held until the threads end or the process exits)."""

        def wait_then_close():
            pool.shutdown(wait=True)
            self.close()

        threading.Thread(target=wait_then_close, name="usdwear-release", daemon=True).start()


def folder_shared(overlay: Path, stage: Usd.Stage) -> bool:
    """True if another overlay may write into this overlay's texture folder.

    ``x.wear.usda``, ``x.wear.usdc``, ``x.usda`` ... beside each other all use ``x_wear``; any
    of them that exists and is not a layer of the source stage (``x.usda`` usually *is* the
    source) is taken for another overlay, whose textures are not this run's to sweep.
    """
    overlay = Path(overlay)
    stem = contract.texture_folder_name(overlay)[: -len("_wear")]
    source_layers = {
        os.path.realpath(layer.realPath) for layer in stage.GetUsedLayers() if layer.realPath
    }
    for base in (stem, stem + ".wear"):
        for suffix in contract.LAYER_SUFFIXES:
            sibling = overlay.parent / (base + suffix)
            if sibling.name == overlay.name or not sibling.exists():
                continue
            if os.path.realpath(sibling) not in source_layers:
                return True
    return False


def remove_replaced(overlay: Path, previous: Iterable[str], kept: set[str]) -> None:
    """Delete the textures the previous overlay referenced (``previous``, paths relative to the
    overlay's folder) that the new one (``kept``) no longer does."""
    for path in previous:
        if path not in kept and contract.is_texture_path(path):
            (Path(overlay).parent / path).unlink(missing_ok=True)


def sweep_orphans(overlay: Path, kept: set[str]) -> list[Path]:
    """Delete what killed or superseded runs left in the overlay's texture folder.

    Only usdwear's own names are touched: textures ``<mesh_id>.<hash12>.<channel>.<ext>`` that
    ``kept`` (paths relative to the overlay's folder, as authored) does not list, and temp files
    of interrupted writes; then story / root folders left empty. The bake cache, the lock files
    and anything an artist put there stay. Call it only while no other run is active.
    """
    overlay = Path(overlay)
    folder = contract.texture_folder(overlay)
    if not folder.is_dir():
        return []
    keep = {os.path.normpath(overlay.parent / p) for p in kept}
    removed: list[Path] = []
    top = [p for p in folder.iterdir() if p.name != contract.CACHE_FOLDER and not p.is_symlink()]
    for root_dir in sorted(p for p in top if p.is_dir()):
        emptied: set[Path] = set()  # folders this sweep took something out of
        # never into a linked folder (another show's output linked in stays untouched)
        for directory, _subdirs, files in os.walk(root_dir, topdown=False, followlinks=False):
            here = Path(directory)
            before = len(removed)
            removed.extend(remove_temp_files(here))
            for name in sorted(files):
                path = here / name
                stray = contract.TEXTURE_NAME.match(name) and os.path.normpath(path) not in keep
                if stray and not path.is_symlink():
                    path.unlink(missing_ok=True)
                    removed.append(path)
            if len(removed) > before or here in emptied:
                try:
                    here.rmdir()  # only succeeds when empty
                    emptied.add(here.parent)
                except OSError:
                    pass
    if removed:
        log.info("removed %d texture file(s) no overlay references in %s", len(removed), folder)
    return removed
