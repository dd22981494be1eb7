"""The texture folder beside an overlay: safe writes, locks, journals and the clean-up.

What usdwear may delete, and where (docs/output_contract.md says the same for users):

- only **regular files** it can **prove it wrote**: the textures its own previous overlay
  references, or the files a **journal** names. A journal is a run's list of the textures it
  is about to write (:class:`Journal`). It is kept in the texture folder and written before the
  textures, so the leftovers of a killed run are known. A name matching usdwear's pattern is
  not proof;
- only **inside the texture folder**. ``shot_wear`` itself may be a symbolic link (farm
  storage): usdwear then writes into the folder it resolves to. A link *inside* it is never
  followed to write or delete, and lock and journal files are opened with ``O_NOFOLLOW``;
- never a file another overlay that writes into the same folder (``shot.wear.usda`` beside
  ``shot.wear.usdc``) references.

Two locks, both on files in the texture folder (:mod:`usdwear.files.file_lock`). The files
stay, because deleting a locked file lets a waiting run lock a different inode:

- the *overlay lock* (``.<overlay name>.lock``), exclusive: one run at a time re-reads the
  overlay on disk, merges into it and renames the new one into place;
- the *activity lock* (:data:`contract.ACTIVE_LOCK`), shared by every run writing into the
  folder from before its journal exists to its end. A run that can turn it exclusive knows that
  nobody else is writing there, so every journal it finds is a finished or killed run's.
"""

from __future__ import annotations

import errno
import logging
import os
import re
import socket
import stat
import threading
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

from pxr import Usd

from usdwear.errors import OutputError, StorageError
from usdwear.files import file_lock
from usdwear.files.atomic import os_error_reason
from usdwear.files.textures import TEMP_MARKER
from usdwear.output import author, contract

log = logging.getLogger(__name__)

#: journal files in the texture folder: ``.run-<host>-<pid>-<ns>.journal``
JOURNAL_PREFIX = ".run-"
JOURNAL_SUFFIX = ".journal"
_OPEN_FLAGS = file_lock.OPEN_FLAGS | os.O_APPEND


def real_folder(overlay: Path) -> Path:
    """The texture folder of ``overlay`` as it resolves (it may be a link to farm storage),
    created if missing. Raises OutputError if the path exists and is not a folder."""
    lexical = contract.texture_folder(overlay)
    try:
        lexical.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(
            f"{lexical}: exists and is not a folder; usdwear writes the textures of "
            f"{Path(overlay).name} there: move it away or write the overlay elsewhere with -o"
        ) from None
    return Path(os.path.realpath(lexical))


def _open_no_follow(path: Path, what: str) -> int:
    try:
        return os.open(path, _OPEN_FLAGS, 0o666)
    except OSError as error:
        if error.errno in (errno.ELOOP, errno.EMLINK):
            raise OutputError(
                f"{path}: the {what} is a symbolic link; usdwear never follows links inside "
                "its texture folder: delete the link"
            ) from None
        raise


# --- locks ---------------------------------------------------------------------------------


@contextmanager
def overlay_lock(overlay: Path) -> Iterator[None]:
    """Exclusive lock of one overlay between concurrent ``process`` runs (farm scale-out with
    ``--only``): each re-reads the overlay under the lock and merges into it."""
    folder = real_folder(overlay)
    fd = _open_no_follow(folder / f".{Path(overlay).name}.lock", "overlay lock")
    try:
        file_lock.lock_exclusive(fd)
        yield
    finally:
        file_lock.release(fd)


class ActiveRun:
    """The shared activity lock of one run in one texture folder (see the module doc)."""

    def __init__(self, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        self._fd = _open_no_follow(folder / contract.ACTIVE_LOCK, "activity lock")
        file_lock.lock_shared(self._fd)

    def alone(self) -> bool:
        """Try (without waiting) to hold the lock exclusively: True if no other run is active.

        Converting may drop the shared lock first; call it only when this run writes no more.
        """
        try:
            return file_lock.try_upgrade(self._fd)
        except OSError:
            return False

    def close(self) -> None:
        if self._fd >= 0:
            file_lock.release(self._fd)
            self._fd = -1

    def close_when_done(self, pool: ThreadPoolExecutor) -> None:
        """Release only after ``pool``'s running meshes stopped writing (an aborted run: Ctrl-C
        returns at once, the lock stays held until the threads end or the process exits)."""

        def wait_then_close():
            pool.shutdown(wait=True)
            self.close()

        threading.Thread(target=wait_then_close, name="usdwear-release", daemon=True).start()


# --- paths inside the folder -----------------------------------------------------------------


def _parts(relative: str) -> tuple[str, ...] | None:
    """The components of a texture path relative to the texture folder, if it has usdwear's
    own shape (``root/story/<mesh_id>.<hash12>.<channel>.<ext>``), else None."""
    if not contract.is_texture_path(relative):
        return None
    parts = PurePosixPath(relative).parts
    if len(parts) != 3 or any(p in ("", ".", "..") for p in parts):
        return None
    channel = contract.texture_channel(parts[-1])
    return parts if channel in contract.CHANNEL_KINDS else None


def prepare_write(folder: Path, relative: str) -> Path:
    """The path to write texture ``relative`` at, its folders created: every folder below the
    texture folder ``folder`` (real path) must be a real folder, not a link.

    Raises OutputError for a link on the way or a path not of usdwear's shape.
    """
    parts = _parts(relative)
    if parts is None:
        raise OutputError(f"{relative}: not a texture path usdwear writes (internal error)")
    here = folder
    for name in parts[:-1]:
        here = here / name
        try:
            os.mkdir(here)
        except FileExistsError:
            pass
        if not stat.S_ISDIR(os.lstat(here).st_mode):
            raise OutputError(
                f"{here}: is a symbolic link or a file inside the texture folder; usdwear "
                "neither writes nor deletes through links there: remove it and run again"
            )
    target = here / parts[-1]
    if os.path.islink(target):
        raise OutputError(
            f"{target}: is a symbolic link inside the texture folder; remove it and run again"
        )
    return target


def _owned_file(folder: Path, relative: str) -> Path | None:
    """The regular file ``relative`` names below ``folder`` without crossing a link, if it
    has usdwear's shape; else None."""
    parts = _parts(relative)
    if parts is None:
        return None
    here = folder
    for name in parts[:-1]:
        here = here / name
        try:
            if not stat.S_ISDIR(os.lstat(here).st_mode):
                return None
        except OSError:
            return None
    target = here / parts[-1]
    try:
        return target if stat.S_ISREG(os.lstat(target).st_mode) else None
    except OSError:
        return None


def in_folder(overlay: Path, overlay_relative: str, *, name: str | None = None) -> str | None:
    """A texture path as an overlay records it (relative to the overlay's folder:
    ``shot_wear/Root/story/x...png``) as a path relative to the texture folder; None if it
    does not lie in this overlay's texture folder (``name``: its name, if already known)."""
    parts = PurePosixPath(overlay_relative).parts
    if len(parts) < 2 or parts[0] != (name or contract.texture_folder_name(overlay)):
        return None
    return PurePosixPath(*parts[1:]).as_posix()


def _remove(
    folder: Path, relative: str, *, temps: bool = False, listings: dict | None = None
) -> list[Path]:
    """Delete the texture ``relative`` if it is an owned regular file (and, ``temps``, the
    temp files a killed writer of that very name left beside it); return what went."""
    removed = []
    target = _owned_file(folder, relative)
    if target is not None:
        target.unlink(missing_ok=True)
        removed.append(target)
    if temps:
        removed.extend(_remove_temps(folder, relative, listings))
    return removed


def _temp_names(parent: Path) -> list[str]:
    """The names in ``parent`` that may be temp files (``.<stem>.tmp-...``), never through a
    link."""
    try:
        names = os.listdir(parent) if not os.path.islink(parent) else []
    except OSError:
        names = []
    return [name for name in names if name.startswith(".") and TEMP_MARKER in name]


def _remove_temps(folder: Path, relative: str, listings: dict | None = None) -> list[Path]:
    """Delete the temp files killed writers of texture ``relative`` left beside it (regular
    files named ``.<stem>.tmp-<pid>-<thread><suffix>``, never through a link).

    ``listings`` (folder -> its temp names), shared by the calls of one sweep: a story folder
    holds every mesh's textures, so listing it once per texture was quadratic in the meshes
    (3,000 meshes: 12,000 listings of 12,000 names)."""
    removed = []
    if _parts(relative) is not None:
        parent = folder / PurePosixPath(relative).parent
        stem, suffix = os.path.splitext(PurePosixPath(relative).name)
        prefix = f".{stem}{TEMP_MARKER}"
        if listings is None:
            names = _temp_names(parent)
        elif parent in listings:
            names = listings[parent]
        else:
            names = listings[parent] = _temp_names(parent)
        for name in names:
            counters = name[len(prefix) : -len(suffix)].split("-") if suffix else []
            mine = name.startswith(prefix) and name.endswith(suffix) and len(counters) == 2
            if mine and all(c.isdigit() for c in counters):
                path = parent / name
                try:
                    regular = stat.S_ISREG(os.lstat(path).st_mode)
                except FileNotFoundError:  # gone since the folder was listed
                    continue
                if regular:
                    path.unlink(missing_ok=True)
                    removed.append(path)
    return removed


def _prune(folder: Path, relatives: Iterable[str]) -> None:
    """Remove the story and root folders of ``relatives`` that are left empty."""
    for relative in sorted(set(relatives), reverse=True):
        here = folder / PurePosixPath(relative).parent
        for _ in range(2):
            if here == folder or os.path.islink(here):
                break
            try:
                here.rmdir()  # only succeeds when empty
            except OSError:
                break
            here = here.parent


# --- journals --------------------------------------------------------------------------------


class Journal:
    """One run's list of the texture files it is about to write (paths relative to the
    texture folder), one per line, written before each file is, so a killed run's files are
    known to the next run. Made while holding the activity lock; the file is created with the
    first entry (a run that writes nothing leaves nothing)."""

    def __init__(self, folder: Path):
        name = f"{JOURNAL_PREFIX}{socket.gethostname()}-{os.getpid()}-{time.time_ns()}"
        self.path = folder / (name.replace("/", "_") + JOURNAL_SUFFIX)
        self._fd = -1
        self._lock = threading.Lock()

    def add(self, relatives: Iterable[str]) -> None:
        data = "".join(f"{r}\n" for r in relatives).encode()
        if not data:
            return  # nothing to name: no journal file for it
        with self._lock:  # one write per story: O_APPEND keeps whole lines together
            try:
                if self._fd < 0:
                    self._fd = _open_no_follow(self.path, "journal")
                while data:  # a short write (a nearly full disk) is finished or fails
                    data = data[os.write(self._fd, data) :]
            except OSError as error:
                # no texture may be written that the journal does not name: stop the run
                reason = os_error_reason(error, self.path.parent)
                raise StorageError(
                    f"{self.path}: the run's journal cannot be written ({reason})"
                ) from error

    def close(self) -> None:
        with self._lock:
            if self._fd >= 0:
                os.close(self._fd)
                self._fd = -1


def _journals(folder: Path) -> list[Path]:
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    found = []
    for name in sorted(names):
        if name.startswith(JOURNAL_PREFIX) and name.endswith(JOURNAL_SUFFIX):
            path = folder / name
            if stat.S_ISREG(os.lstat(path).st_mode):
                found.append(path)
    return found


def journals_pending(overlay: Path) -> bool:
    """Whether the overlay's texture folder holds any journal (a run's, finished or killed):
    without one, :func:`sweep_journals` has nothing to do."""
    return bool(_journals(real_folder(overlay)))


def _journal_entries(path: Path) -> list[str]:
    try:
        text = path.read_bytes().decode("utf-8", errors="replace")
    except OSError:
        return []
    return [line for line in text.splitlines() if line]


def sibling_overlays(overlay: Path, stage: Usd.Stage) -> list[Path]:
    """Other overlays that write into this overlay's texture folder.

    ``x.wear.usda``, ``x.wear.usdc``, ``x.usda`` ... beside each other all use ``x_wear``; any
    of them that exists and is not a layer of the source stage (``x.usda`` usually *is* the
    source) is taken for another overlay, whose textures are not this run's to delete.
    """
    overlay = Path(overlay)
    stem = contract.texture_folder_name(overlay)[: -len("_wear")]
    source_layers = {
        os.path.realpath(layer.realPath) for layer in stage.GetUsedLayers() if layer.realPath
    }
    found = []
    for base in (stem, stem + ".wear"):
        for suffix in contract.LAYER_SUFFIXES:
            sibling = overlay.parent / (base + suffix)
            if sibling.name == overlay.name or not sibling.is_file():
                continue
            if os.path.realpath(sibling) not in source_layers:
                found.append(sibling)
    return found


def referenced_elsewhere(overlay: Path, stage: Usd.Stage) -> set[str] | None:
    """The texture paths (relative to the texture folder) sibling overlays reference; None if
    a sibling cannot be read (what it references is unknown: delete nothing then)."""
    kept = set()
    for sibling in sibling_overlays(overlay, stage):
        layer, problem = author.overlay_on_disk(sibling)
        if problem:
            log.warning(
                "%s shares the texture folder but cannot be read (%s): nothing is deleted "
                "there until it can",
                sibling,
                problem,
            )
            return None
        for prior in author.previous_records(layer).values():
            for path in prior.texture_files():
                relative = in_folder(overlay, path)
                if relative is not None:
                    kept.add(relative)
    return kept


def _kept(overlay: Path, kept: Iterable[str], stage: Usd.Stage) -> set[str] | None:
    """What must stay, relative to the texture folder: ``kept`` (relative to the overlay's
    folder) and what sibling overlays reference; None if a sibling cannot be read."""
    elsewhere = referenced_elsewhere(overlay, stage)
    if elsewhere is None:
        return None
    name = contract.texture_folder_name(overlay)
    return {r for r in (in_folder(overlay, p, name=name) for p in kept) if r is not None} | (
        elsewhere
    )


def remove_replaced(overlay: Path, previous: Iterable[str], kept: set[str], stage) -> int:
    """Delete the textures the previous overlay referenced (``previous``, paths relative to the
    overlay's folder) that the new one (``kept``, likewise) and no sibling overlay references.
    Only files inside the texture folder, of usdwear's shape, never through a link."""
    folder = real_folder(overlay)
    if not set(previous) - set(kept):
        return 0  # nothing the previous overlay referenced is dropped
    keep = _kept(overlay, kept, stage)
    if keep is None:
        return 0
    gone = []
    for path in set(previous) - set(kept):
        relative = in_folder(overlay, path)
        if relative is None:
            log.warning("%s: a texture path outside %s: not deleted", path, folder)
            continue
        if relative not in keep and _remove(folder, relative):
            gone.append(relative)
    _prune(folder, gone)
    return len(gone)


def sweep_journals(overlay: Path, kept: set[str], stage: Usd.Stage) -> list[Path]:
    """Delete what the journals in the texture folder name and no overlay references, then the
    journals. ``kept``: texture paths (relative to the overlay's folder) the overlay on disk
    references. Call it only while holding the activity lock exclusively."""
    folder = real_folder(overlay)
    keep = _kept(overlay, kept, stage)
    if keep is None:
        return []
    removed: list[Path] = []
    touched = []
    listings: dict = {}  # each story folder listed once (no writer runs: the lock is ours)
    for journal in _journals(folder):
        for relative in _journal_entries(journal):
            if relative not in keep:
                removed.extend(_remove(folder, relative, temps=True, listings=listings))
                touched.append(relative)
            else:  # kept, but a killed writer of it (a Dask worker, say) left its temp file
                removed.extend(_remove_temps(folder, relative, listings))
        journal.unlink(missing_ok=True)
    _prune(folder, touched)
    if removed:
        log.info("removed %d file(s) no overlay references in %s", len(removed), folder)
    return removed


def sweep_overlay_temps(overlay: Path) -> list[Path]:
    """Delete the temp files a killed save of ``overlay`` left beside it (SIGKILL or a power
    cut between the temp file and its rename): regular files named exactly as
    :func:`usdwear.files.atomic.replacing` names them, ``.<overlay name>.<8 random>.<suffix>``.
    Call it only while holding the activity lock exclusively: every save of the overlay is
    made under the shared lock, so no save is under way then."""
    overlay = Path(overlay)
    shape = re.compile(re.escape(f".{overlay.name}.") + r"[a-z0-9_]{8}" + re.escape(overlay.suffix))
    removed = []
    try:
        names = os.listdir(overlay.parent)
    except OSError:
        return []
    for name in names:
        path = overlay.parent / name
        if shape.fullmatch(name) and stat.S_ISREG(os.lstat(path).st_mode):
            path.unlink(missing_ok=True)
            removed.append(path)
    if removed:
        log.info("removed %d temp file(s) of a killed save of %s", len(removed), overlay.name)
    return removed
