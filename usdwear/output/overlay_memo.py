"""What an overlay was authored from, remembered beside the caches, so a warm run that would
author the very same layer skips building it.

:func:`usdwear.output.author.author_overlay` reads only what :func:`authoring_digest` hashes:
the source root layer's metadata, the overlay's and the source's paths, the roots (paths,
stories, default selection, instances, meshes and their ids), the records (inputs hash,
record, texture paths, UV set, options), ``keep_instances``, usdwear's version and the
authoring code. Equal digests therefore mean equal layers. :class:`OverlayMemo` keeps, per
overlay, the digest it was last authored from, the sha256 of the bytes then saved and the
records those bytes hold (``author.previous_records`` of the layer, and whether it keeps
instances); the layer is rebuilt, and the file parsed, unless the file still has those bytes
(it is hashed again, so an overlay edited or replaced by anything else is always read and
authored anew). Nothing here changes a byte of the overlay itself.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdUtils

from usdwear.code_version import code_digest
from usdwear.files.atomic import replacing
from usdwear.output.author import PriorRecord, PriorSample
from usdwear.version import __version__

log = logging.getLogger(__name__)

#: what the overlay's bytes are authored by (a change in any of them authors anew)
AUTHOR_CODE = (
    "output/author.py",
    "output/contract.py",
    "schema/settings.py",
    "arrays/udim.py",
    "usd/uv_sets.py",
    "pipeline/auto_uv.py",
)
_MEMO_PREFIX = "overlay-"
_MEMO_SUFFIX = ".json"


def _metadata_text(source_layer: Sdf.Layer) -> str:
    copy = Sdf.Layer.CreateAnonymous(".usda")
    UsdUtils.CopyLayerMetadata(source_layer, copy)
    return copy.ExportToString()


def authoring_digest(
    source_layer: Sdf.Layer,
    source: Path | None,
    overlay: Path,
    roots: list,
    records: dict,
    *,
    keep_instances: bool,
    auto_uvs: dict | None = None,
    kept_auto_uvs: list | tuple = (),
) -> str:
    """sha256 hex of everything :func:`~usdwear.output.author.author_overlay` reads for
    these arguments (same arguments, same digest; any difference, another digest).
    ``auto_uvs``: mesh path -> the automatic UVs this run authors (``primvars:wear:st``);
    ``kept_auto_uvs``: the meshes whose automatic UVs are copied from the overlay on disk
    (what it holds is then read only when it is authored anew, and the memo's own check of
    the file's bytes covers those values)."""
    inputs = {
        "code": code_digest(AUTHOR_CODE),
        "version": __version__,
        "usd": list(Usd.GetVersion()),
        "metadata": _metadata_text(source_layer),
        "source": os.path.abspath(source) if source is not None else None,
        "overlay": os.path.abspath(overlay),
        "keep_instances": bool(keep_instances),
        "roots": [
            [
                root.path,
                list(root.stories),
                root.default_story,
                list(root.instances),
                [[task.mesh_path, task.mesh_id] for task in root.meshes],
            ]
            for root in roots
        ],
        "records": [
            [
                mesh,
                story,
                r.inputs_hash,
                r.record,
                r.textures,
                r.uv_set,
                r.options,
                list(r.tiles),
                [
                    [time, s.inputs_hash, s.record, s.textures]
                    for time, s in sorted((r.samples or {}).items())
                ],
            ]
            for (mesh, story), r in sorted(records.items())
        ],
        "autoUVs": {
            path: hashlib.sha256(np.ascontiguousarray(values, dtype=np.float32)).hexdigest()
            for path, values in sorted((auto_uvs or {}).items())
        },
        "keptAutoUVs": sorted(kept_auto_uvs),
    }
    text = json.dumps(inputs, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _record_fields(prior: PriorRecord) -> list:
    """A PriorRecord as JSON values (its time samples as [time, hash, textures, record])."""
    samples = None
    if prior.samples is not None:
        samples = [[t, *sample] for t, sample in sorted(prior.samples.items())]
    return [*prior[:5], list(prior.tiles), samples]


def _prior_record(fields: list) -> PriorRecord:
    """:func:`_record_fields` read back."""
    inputs_hash, textures, uv_set, options, record, tiles, samples = fields
    if samples is not None:
        samples = {float(s[0]): PriorSample(str(s[1]), dict(s[2]), str(s[3])) for s in samples}
    return PriorRecord(
        inputs_hash, dict(textures), uv_set, dict(options), record, tuple(tiles), samples
    )


def _records_of(entry: dict | None) -> tuple[dict, bool] | None:
    """A memo entry's ``(records, keep_instances)``; None without them, or when another
    usdwear wrote it (its records may read differently)."""
    if entry is None or entry.get("code") != code_digest(AUTHOR_CODE):
        return None
    try:
        records = {(r[0], r[1]): _prior_record(r[2:]) for r in entry["records"]}
        return records, bool(entry["keepInstances"])
    except (TypeError, KeyError, IndexError, ValueError):
        return None


def _file_sha256(path: Path) -> str | None:
    try:
        with open(path, "rb") as stream:
            return hashlib.file_digest(stream, "sha256").hexdigest()
    except OSError:
        return None


class OverlayMemo:
    """The digest each overlay was last authored from, in ``directory`` (the cache folder).

    Safe to share: entries are written atomically, and a missing, unreadable or mismatched
    entry only means the overlay is authored again.
    """

    def __init__(self, directory):
        self.directory = Path(directory)

    def _path(self, overlay: Path) -> Path:
        name = hashlib.sha256(os.path.abspath(overlay).encode()).hexdigest()[:32]
        return self.directory / f"{_MEMO_PREFIX}{name}{_MEMO_SUFFIX}"

    def _entry(self, overlay: Path) -> dict | None:
        """The memo of ``overlay`` if the file on disk still holds the bytes it names."""
        try:
            entry = json.loads(self._path(overlay).read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(entry, dict) or entry.get("sha256") is None:
            return None
        return entry if entry["sha256"] == _file_sha256(overlay) else None

    def state(self, overlay: Path, digest: str) -> tuple[bool, bool]:
        """``(unchanged, with records)``: whether ``overlay`` on disk holds the bytes last
        authored from ``digest``, and whether the memo keeps its records (one read of both)."""
        entry = self._entry(overlay)
        if entry is None or entry.get("digest") != digest:
            return False, False
        return True, _records_of(entry) is not None

    def records(self, overlay: Path) -> tuple[dict, bool] | None:
        """``(author.previous_records, keep_instances)`` of ``overlay`` on disk without
        parsing it, when its bytes are those last remembered; else None."""
        return _records_of(self._entry(overlay))

    def remember(
        self, overlay: Path, digest: str, records: dict | None, keep_instances: bool
    ) -> None:
        """Note that ``overlay`` on disk now holds what ``digest`` authors, and ``records``
        (``author.previous_records`` of it; None: not known, parse the file next time)."""
        entry = {
            "digest": digest,
            "sha256": _file_sha256(overlay),
            "code": code_digest(AUTHOR_CODE),
        }
        if records is not None:
            entry["keepInstances"] = bool(keep_instances)
            entry["records"] = [
                [*key, *_record_fields(prior)] for key, prior in sorted(records.items())
            ]
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            with replacing(self._path(overlay)) as temporary:
                Path(temporary).write_text(json.dumps(entry))
        except OSError as error:  # only a later run's speed depends on it
            log.debug("overlay memo for %s not written: %s", overlay, error)
