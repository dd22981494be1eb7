"""Phase 5's reading and authoring of the overlay, for :func:`usdwear.pipeline.run.author_output`.

- :func:`overlay_records_now`: the records of the overlay on disk (those the run read while
  the file is unchanged);
- :func:`merged_records`: this run's records plus what the overlay on disk keeps of the
  meshes and stories the run did not produce (their tiles, time samples and UV set too);
- :func:`author_if_changed`: author and save the overlay unless the memo beside the caches
  (:mod:`usdwear.output.overlay_memo`) shows the file already holds the very layer these
  inputs author, the automatic UVs (``primvars:wear:st``) included.
"""

from __future__ import annotations

import logging
import os

from usdwear.files.assets import fingerprint
from usdwear.output import author, hand_edits
from usdwear.output.overlay_memo import OverlayMemo, authoring_digest
from usdwear.pipeline import aging, provenance
from usdwear.pipeline.auto_uv import AUTO_UV_SET, auto_uv_values
from usdwear.pipeline.results import StoryResult
from usdwear.pipeline.tasks import MeshTask, ProcessOptions, collect, material_uv_set, mesh_task
from usdwear.usd.stage_io import save_layer_atomically

log = logging.getLogger(__name__)

#: a corrupt overlay's bytes are kept beside it under this suffix when it is written anew
CORRUPT_SUFFIX = ".corrupt"


def overlay_records_now(run) -> dict:
    """The records of the overlay on disk now: those open_run read while the file is unchanged,
    else read again (a corrupt overlay is moved to ``<overlay>.corrupt``: none)."""
    if (
        run.overlay_seen is not None
        and fingerprint(os.path.abspath(run.overlay)) == run.overlay_seen[0]
    ):
        return dict(run.overlay_seen[1])
    on_disk, problem = author.overlay_on_disk(run.overlay)
    if problem:
        kept_as = run.overlay.with_name(run.overlay.name + CORRUPT_SUFFIX)
        os.replace(run.overlay, kept_as)
        log.warning("%s could not be read (%s): written anew; old bytes in %s",
                    run.overlay, problem, kept_as.name)  # fmt: skip
    return author.previous_records(on_disk)


def _uv_set_of(run, task: MeshTask) -> str:
    """The UV set of a mesh whose overlay record names none (an overlay of an older usdwear);
    an outline task's settings are read here, for that mesh alone."""
    if task.settings is None:
        prim = run.stage.GetPrimAtPath(task.mesh_path)
        root = run.stage.GetPrimAtPath(task.root_path)
        task = mesh_task(prim, root, task.mesh_id, [], run.options.look)
    return material_uv_set(task)


def merged_records(run, roots: list, records: dict, current: dict):
    """This run's records plus, for every (mesh, story) it did not produce (``--only``,
    ``--story``, or another run that finished meanwhile), what the overlay on disk records,
    if its files are all there. Returns ``(every root, merged records)``."""
    merged = dict(records)
    everything = roots
    options = run.options
    if options.only or options.stories or current.keys() - records.keys():
        # paths and ids only: the meshes this run did not process keep what the overlay
        # records of them (tiles and time samples too), nothing of theirs is read again
        everything = collect(
            run.stage,
            ProcessOptions(keep_instances=options.keep_instances, look=options.look),
            outline=True,
        )
    for root in everything:
        for task in root.meshes:
            for story in root.stories:
                prior = current.get((task.mesh_path, story))
                if (task.mesh_path, story) in merged or prior is None:
                    continue
                if task.mesh_path in run.skipped:  # a helper mesh now: no material
                    continue
                if all((run.overlay.parent / p).is_file() for p in prior.texture_files()):
                    merged[(task.mesh_path, story)] = StoryResult(
                        task.mesh_path,
                        story,
                        prior.inputs_hash,
                        prior.textures,
                        False,
                        uv_set=prior.uv_set or _uv_set_of(run, task),
                        options=prior.options or provenance.recorded_options_of(options),
                        record=prior.record,
                        tiles=prior.tiles,
                        samples=aging.prior_samples(prior),
                    )
    return everything, merged


def author_if_changed(run, roots: list, everything: list, merged: dict, current: dict) -> None:
    """Author the overlay of ``everything`` and ``merged`` (``roots``: this run's, whose
    automatic UVs it authors) and save it, unless the overlay on disk already holds that very
    layer (the memo, or the same bytes). ``current``: the records of the overlay on disk."""
    keep_instances = bool(run.options.keep_instances)
    auto_uvs = auto_uv_values(roots, merged, None)  # this run's unwraps
    # meshes whose material reads automatic UVs this run did not make: the overlay on disk's
    wanted = {r.mesh_path for r in merged.values() if r.uv_set == AUTO_UV_SET}
    kept_uvs = sorted(wanted - auto_uvs.keys())
    authoring = (run.stage.GetRootLayer(), run.source, run.overlay, everything, merged)
    memo = OverlayMemo(run.bake_cache.directory)
    digest = authoring_digest(
        *authoring, keep_instances=keep_instances, auto_uvs=auto_uvs, kept_auto_uvs=kept_uvs
    )
    held, with_records = memo.state(run.overlay, digest)
    if held:  # the file holds this very layer
        if not with_records:  # remembered by a run that kept no records
            memo.remember(run.overlay, digest, current, keep_instances)
        return
    if kept_uvs:  # what the overlay on disk authored of them (parsed only then)
        on_disk, _ = author.overlay_on_disk(run.overlay)
        auto_uvs = auto_uv_values(roots, merged, on_disk)
    layer = author.author_overlay(*authoring, keep_instances=keep_instances, auto_uvs=auto_uvs)
    hand_edits.stamp(layer)
    if run.overlay.is_file():  # edited by hand since usdwear wrote it: say what is dropped
        on_disk, _ = author.overlay_on_disk(run.overlay)
        warning = hand_edits.find_hand_edits(run.overlay, on_disk, layer)
        if warning:
            log.warning("%s", warning)
    if run.overlay.suffix == ".usda" and run.overlay.is_file():
        unchanged = run.overlay.read_bytes() == layer.ExportToString().encode()
    else:
        unchanged = False
    if not unchanged:
        save_layer_atomically(layer, run.overlay)
    written = author.previous_records(layer)
    memo.remember(run.overlay, digest, written, keep_instances)
    # what the overlay on disk holds now, for the sweep (while nothing else replaces it)
    run.overlay_seen = (fingerprint(os.path.abspath(run.overlay)), written)


def overlay_records_for_sweep(run) -> dict:
    """The records of the overlay on disk: as this run read or wrote it while the file is
    unchanged, else read again."""
    now = fingerprint(os.path.abspath(run.overlay))
    if run.overlay_seen is not None and now is not None and now == run.overlay_seen[0]:
        return run.overlay_seen[1]
    on_disk, _ = author.overlay_on_disk(run.overlay)
    return author.previous_records(on_disk)
