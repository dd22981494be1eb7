"""``process`` = collect → bake → derive → write → author → sweep, each a function here.

Incremental by construction: each (mesh, story) gets an *inputs hash*
(:mod:`usdwear.pipeline.provenance`). Texture files carry a short form of it in their names, so

- a re-run whose hashes match the overlay's recorded ones writes nothing;
- new textures never overwrite the files the previous overlay points at: until the new
  overlay is renamed into place (atomically) the previous output stays complete and usable;
- files no longer referenced are removed only after the new overlay is in place, and what a
  killed run wrote without authoring it is swept once no other run is active.

A Python user can run the phases one by one (``tests/test_pipeline_phases.py`` does)::

    run = open_run("shot.usda", ProcessOptions())
    roots, errors = collect_meshes(run)
    active = folder.ActiveRun(run.real_folder)      # the activity lock, then the journal
    run.journal = folder.Journal(run.real_folder)
    for root in roots:
        for task in root.meshes:
            key = mesh_bake_key(run, task)
            baked = bake_mesh_maps(run, task, key)
            for story in root.stories:
                plan = plan_story(run, root, task, story, key)
                write_story(run, plan, derive_story(run, task, story, baked))
                records[task.mesh_path, story] = plan.result
    with folder.overlay_lock(run.overlay):
        author_output(run, roots, records)
    run.journal.close()
    sweep_folder(run, active)
    active.close()

A story that ages (a time-sampled usageScale) is planned, derived and written once per task of
``aging.story_samples(task, story)`` and gathered by ``aging.story_result`` (what
:func:`process_mesh` does).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import logging
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from pxr import Usd

from usdwear.arrays.baked import BakedMaps
from usdwear.arrays.udim import tile_files, tile_path
from usdwear.cache import CACHE_ENTRY_NAME
from usdwear.cache.bake import BakeCache, bake_key
from usdwear.cache.patterns import PatternEntryError, PatternStore, pattern_key
from usdwear.cache.unwrap import UnwrapCache
from usdwear.errors import (
    EnvironmentFailure,
    GeometryError,
    InputsChangedError,
    OutputError,
    RunCancelled,
    UsageError,
    UsageMapError,
    UsdwearError,
)
from usdwear.files.assets import fingerprint
from usdwear.files.atomic import remove_stale_temp_files
from usdwear.look import Look
from usdwear.output import author, contract, folder
from usdwear.output.overlay_memo import OverlayMemo
from usdwear.pipeline import aging, derive, live, overlay_output, provenance, scaleout
from usdwear.pipeline.bound import optional_channels, read_bound_layers
from usdwear.pipeline.inputs import read_usage
from usdwear.pipeline.overlay_output import CORRUPT_SUFFIX, merged_records
from usdwear.pipeline.results import ProcessResult, StoryResult
from usdwear.pipeline.tasks import (
    TEXTURE_FORMATS,
    MeshTask,
    ProcessOptions,
    RootTask,
    bake_settings_for,
    cache_directory,
    collect,
    detail_capped,
    extract_geometry,
    material_uv_set,
    occluders_for,
    tiles_of,
)
from usdwear.pipeline.write import WRITERS, Writers, write_channels
from usdwear.progress import Progress, reporting
from usdwear.schema import require_registered
from usdwear.schema.targets import skipped_message
from usdwear.source import memo
from usdwear.threads import noise_threads_from_environment, ray_threads_from_environment
from usdwear.usd.stage_io import open_stage, require_resolved_dependencies

log = logging.getLogger(__name__)


# --- the run's context ---------------------------------------------------------------------------


@dataclass
class Run:
    """What every phase of one run reads: the stage, where the output goes, the caches."""

    stage: Usd.Stage
    #: the source's root layer file (None: anonymous, the overlay sublayers nothing)
    source: Path | None
    overlay: Path
    options: ProcessOptions
    #: (mesh path, story) -> what the overlay on disk recorded when the run started
    previous: dict
    bake_cache: BakeCache
    pattern_store: PatternStore
    ray_threads: int
    noise_threads: int
    scene: list = field(default_factory=list)
    #: set on Ctrl-C or a failure elsewhere: meshes stop before their next story
    aborted: threading.Event = field(default_factory=threading.Event)
    #: where the meshes' work is reported (usdwear.progress.reporting); None on a Dask worker
    progress: Progress | None = None
    #: mesh path -> bake key of the mesh alone, hashed once per run when a record needs it
    mesh_keys: dict = field(default_factory=dict)
    #: file -> (mtime ns, size, inode) of every layer and usage map the run reads, taken when
    #: it read them: compared again before authoring (:func:`changed_inputs`)
    fingerprint: dict = field(default_factory=dict)
    #: the journal of the textures this run writes (set by :func:`process`; None: not kept)
    journal: folder.Journal | None = None
    #: a live stage's own copy of the overlay (a DCC put it into its layer stack), muted
    #: while the run reads the stage: unmuted and reloaded by :func:`release_live_overlay`
    muted_overlay: str | None = None
    #: mesh path -> why it was skipped (helper meshes: usdwear.schema.targets)
    skipped: dict = field(default_factory=dict)
    #: (fingerprint, records) of the overlay as open_run read it: authoring reuses the records
    #: while the file is unchanged (reading a layout's overlay again takes seconds)
    overlay_seen: tuple | None = None

    @property
    def folder(self) -> Path:
        """The texture folder beside the overlay (as the overlay's paths name it)."""
        return contract.texture_folder(self.overlay)

    @functools.cached_property
    def real_folder(self) -> Path:
        """The texture folder as it resolves (it may be a link to farm storage), created once
        per run (every story's write goes there)."""
        return folder.real_folder(self.overlay)


def _refuse_overwriting_inputs(stage: Usd.Stage, overlay: Path) -> None:
    """UsageError if ``overlay`` is any layer the stage is built from (root or sublayer)."""
    target = os.path.realpath(overlay)
    for layer in stage.GetUsedLayers():
        if stage.IsLayerMuted(layer.identifier):
            continue  # a live stage's own view of the overlay, muted for the run
        if layer.realPath and os.path.realpath(layer.realPath) == target:
            raise UsageError(
                f"{overlay}: is a layer of the source stage ({layer.identifier}); the output "
                "would overwrite it: pick another -o"
            )


def open_run(stage: Usd.Stage | str | os.PathLike, options: ProcessOptions | None = None) -> Run:
    """Open (or take) the stage, read the overlay on disk and set up the caches."""
    require_registered()
    options = options or ProcessOptions()
    stage_arg = stage
    if isinstance(stage, Usd.Stage):
        source = live.source_of(stage, options)
    else:
        source = Path(stage)
        stage = open_stage(source)
    require_resolved_dependencies(stage)  # a missing sublayer/reference: exit 1, as validate
    overlay = Path(options.output) if options.output else contract.default_overlay_path(source)
    if overlay.suffix.lower() not in contract.LAYER_SUFFIXES:
        raise UsageError(
            f"{overlay}: the overlay is a USD layer: name it .usda, .usdc or .usd (a usdz "
            "package cannot be written in place; usdwear package makes one for delivery)"
        )
    if overlay.is_dir():
        raise OutputError(
            f"{overlay}: is a folder, the overlay would go there: remove it or pick another -o"
        )
    seen = fingerprint(os.path.abspath(overlay))  # before the read: a change reads again
    # the records of an overlay this usdwear authored are remembered beside the caches (not
    # through a link: a linked default cache folder is refused below)
    memo_folder = cache_directory(options, overlay)
    remembered = None if os.path.islink(memo_folder) else OverlayMemo(memo_folder).records(overlay)
    on_disk, problem = (None, None) if remembered else author.overlay_on_disk(overlay)
    previous = remembered[0] if remembered else author.previous_records(on_disk)
    if problem:
        log.warning(
            "%s cannot be read (%s): it will be written anew and its old bytes kept as %s",
            overlay,
            problem,
            overlay.name + CORRUPT_SUFFIX,
        )
    _check_options(options)
    if options.keep_instances is None:  # as the overlay on disk chose (an --only run, say)
        kept = remembered[1] if remembered else author.recorded_keep_instances(on_disk)
        options = dataclasses.replace(options, keep_instances=kept)
    if options.look is None:  # the look the overlay on disk was made with, if not the default
        options = dataclasses.replace(options, look=_recorded_look(previous))
    muted = live.mute_overlay(stage, overlay) if isinstance(stage_arg, Usd.Stage) else None
    _refuse_overwriting_inputs(stage, overlay)
    textures = contract.texture_folder(overlay)
    if os.path.lexists(textures) and not textures.is_dir():
        raise OutputError(
            f"{textures}: exists and is not a folder; usdwear writes the textures of "
            f"{overlay.name} there: move it away or write the overlay elsewhere with -o"
        )
    cache_folder = cache_directory(options, overlay)
    if cache_folder.exists() and not cache_folder.is_dir():
        raise OutputError(
            f"{cache_folder}: the cache folder (--cache-dir, $USDWEAR_CACHE or "
            f"{contract.texture_folder_name(overlay)}/{contract.CACHE_FOLDER}) is a file: "
            "point it at a folder"
        )
    if (
        os.path.islink(cache_folder)
        and not options.cache_dir
        and not os.environ.get("USDWEAR_CACHE")
    ):
        raise OutputError(
            f"{cache_folder}: the default cache folder is a symbolic link inside the texture "
            "folder; usdwear does not follow it: remove it, or name a cache with --cache-dir"
        )
    stale = remove_stale_temp_files(cache_folder, entries=CACHE_ENTRY_NAME)
    if stale:
        log.info("removed %d temp file(s) killed cache writers left", stale)
    run = Run(
        overlay_seen=(seen, dict(previous)) if seen is not None and not problem else None,
        muted_overlay=muted,
        stage=stage,
        source=source,
        overlay=overlay,
        options=options,
        # --force re-derives, but keeps what it does not touch
        previous=previous,
        bake_cache=BakeCache(cache_folder),
        pattern_store=PatternStore(cache_folder),
        ray_threads=options.ray_threads or ray_threads_from_environment(),
        noise_threads=options.noise_threads or noise_threads_from_environment(),
    )
    if source is not None and not isinstance(stage_arg, Usd.Stage):
        # a live stage is its own truth (a DCC edits it in memory); files are only read here
        layers = [layer.realPath for layer in stage.GetUsedLayers() if layer.realPath]
        run.fingerprint.update(_fingerprint(layers))
    return run


def release_live_overlay(run: Run) -> None:
    """Unmute a live stage's overlay again, reloaded from what the run wrote."""
    if run.muted_overlay is not None:
        live.unmute_overlay(run.stage, run.muted_overlay)
        run.muted_overlay = None


def _check_options(options: ProcessOptions) -> None:
    """UsageError for options no run could use (the CLI checks its flags the same way)."""
    if options.texture_format not in TEXTURE_FORMATS:
        raise UsageError(
            f"ProcessOptions.texture_format = {options.texture_format!r}: must be one of "
            f"{', '.join(TEXTURE_FORMATS)}"
        )
    for name in ("ray_threads", "noise_threads"):
        value = getattr(options, name)
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int) or value < 1
        ):
            raise UsageError(f"ProcessOptions.{name} = {value!r}: must be a whole number >= 1")
    if options.look is not None and not isinstance(options.look, Look):
        raise UsageError(
            f"ProcessOptions.look = {type(options.look).__name__}: must be a usdwear.look.Look "
            "(Look.from_dict(mapping) makes one from a mapping)"
        )
    scaleout.check_options(options)  # dask: an address, and distributed installed


def _recorded_look(previous: dict) -> Look | None:
    """The look an overlay's materials record (``previous``: its records; None: the
    default, or no overlay)."""
    for prior in previous.values():
        if prior.options.get("look"):
            return provenance.recorded_options({"options": prior.options}).look
    return None


def _fingerprint(paths) -> dict[str, tuple | None]:
    """path -> (mtime ns, size, inode) of the file holding it (the package of a packaged
    asset: :func:`usdwear.files.assets.fingerprint`), None if it cannot be stat'ed."""
    return {path: fingerprint(path) for path in sorted(set(paths))}


def changed_inputs(run: Run) -> list[str]:
    """The files the run read (layers, usage maps) that changed on disk since it read them."""
    now = _fingerprint(run.fingerprint)
    return [path for path, seen in run.fingerprint.items() if now[path] != seen]


# --- phases --------------------------------------------------------------------------------------


def collect_meshes(run: Run) -> tuple[list[RootTask], list[str]]:
    """Phase 1: wear roots, meshes and their geometry; ``(roots, errors)`` (a mesh whose
    geometry cannot be baked is left out with its error)."""
    roots = collect(run.stage, run.options)
    if not roots:
        where = run.source or run.stage.GetRootLayer().identifier
        raise UsdwearError(
            f"{where}: no prim carries WearAPI; apply it first: usdwear apply PRIM {where}"
        )
    errors = [
        f"<{root.path}> carries WearAPI but has no wear mesh (guide, proxy and invisible "
        "meshes are skipped): apply WearAPI to an asset with render meshes, or remove it"
        for root in roots
        if not root.meshes and not run.options.only
    ]
    run.scene, geometry_errors = extract_geometry(
        run.stage, roots, run.options.only, UnwrapCache(run.bake_cache.directory)
    )
    run.skipped = {path: why for root in roots for path, why in root.skipped.items()}
    for root in roots:
        for task in root.meshes:
            capped = detail_capped(task, run.options)
            if capped:
                log.warning("%s", capped)
                root.warnings.append(capped)
    maps = [
        path
        for r in roots
        for t in r.meshes
        for s in t.stories.values()
        if s.usage_map
        for path in tile_files(s.usage_map, provenance.mesh_tiles(t))
    ]
    looks = [t.look_file for r in roots for t in r.meshes]  # wear:look files too
    run.fingerprint.update(_fingerprint(m for m in maps + looks if m))
    return roots, errors + geometry_errors


def mesh_bake_key(run: Run, task: MeshTask, tile: int | None = None) -> str:
    """The bake key of one mesh (a hash of what its bake reads; no ray is cast); ``tile``:
    of one UDIM tile's bake (without: the key of the whole mesh, which the records hold)."""
    return bake_key(
        task.geometry, occluders_for(task, run.scene), bake_settings_for(task, run.options, tile)
    )


class MeshBake(NamedTuple):
    """Phase 2's result for one mesh: its maps, its patterns, and whether the bake was cached."""

    maps: BakedMaps
    patterns: object  # usdwear.wear PatternCache (arrays read back by rows from the store)
    cached: bool
    #: the asset's own materials in the layering (usdwear.wear.layers.bound.BoundLayers), or None
    bound: object = None


#: bake maps only the patterns read (curvature, the world normal, up-facing): a story never
PATTERN_ONLY_MAPS = ("curvature", "world_normal", "up_facing")


def bake_mesh_maps(
    run: Run, task: MeshTask, key: str, *, fresh: bool = False, tile: int | None = None
) -> MeshBake:
    """Phase 2: the mesh's bake maps and story-independent patterns, from the caches when they
    hold them (``fresh``: patterns computed again whatever the store holds). ``tile``: the
    maps of one UDIM tile, ``key`` that tile's bake key."""
    params = derive.wear_parameters(task)
    # patterns stored: the bake's PATTERN_ONLY_MAPS (335 MB at 4096^2) are not even read
    patterns = None if fresh else run.pattern_store.load(pattern_key(key, params))
    maps, cached = run.bake_cache.get_or_bake(
        task.geometry,
        occluders_for(task, run.scene),
        bake_settings_for(task, run.options, tile),
        workers=run.ray_threads,
        skip=PATTERN_ONLY_MAPS if patterns is not None else (),
    )
    if patterns is None:  # no usable entry (just tried): computed, not loaded again
        patterns, _ = run.pattern_store.get_or_compute(
            maps, params, key, fresh=True, workers=run.noise_threads
        )
    # before the bake's lookup is dropped; kept beside the bakes
    bound = read_bound_layers(run.stage, task, maps, run.bake_cache.directory, key)
    maps = dataclasses.replace(maps, **dict.fromkeys(PATTERN_ONLY_MAPS))  # not while stories run
    return MeshBake(maps, patterns, cached, bound)


class StoryPlan(NamedTuple):
    """What one (mesh, story) will be: its result record, and whether textures must be
    written (False: the overlay on disk already has these very inputs, files present)."""

    result: StoryResult
    #: channel -> path under the texture folder
    relative: dict
    needs_write: bool


def plan_story(run: Run, root: RootTask, task: MeshTask, story: str, key: str) -> StoryPlan:
    """The inputs hash of one (mesh, story), its texture names and whether to write them."""
    record = provenance.inputs_record(task, story, key, run.options)
    digest = provenance.record_digest(record)
    tiles = tiles_of(task) or ()
    relative = contract.texture_paths(
        root.root_id,
        story,
        task.mesh_id,
        digest,
        run.options.texture_format,
        optional_channels(task),
        tiled=bool(tiles),
    )
    texture_folder = run.folder
    folder_name = texture_folder.name
    prior = run.previous.get((task.mesh_path, story))
    # the record of the texture set with this hash (the default time's or, for a story that
    # ages, a time sample's); None: the overlay on disk has no such set
    known = prior.record_for(digest) if prior else None
    if known:
        record_text = known  # same inputs: the same record (a warm run)
    else:
        mesh_key = run.mesh_keys.get(task.mesh_path)
        if mesh_key is None:
            mesh_key = bake_key(task.geometry, [], bake_settings_for(task, run.options))
            run.mesh_keys[task.mesh_path] = mesh_key
        record_text = json.dumps(dict(record, mesh_bake=mesh_key), sort_keys=True, default=str)
    unchanged = (
        known is not None
        and not run.options.force
        and all((texture_folder / p).is_file() for p in contract.texture_files(relative, tiles))
    )
    result = StoryResult(
        task.mesh_path,
        story,
        digest,
        {c: f"{folder_name}/{p}" for c, p in relative.items()},
        not unchanged,
        uv_set=material_uv_set(task),
        options=provenance.recorded_options_of(run.options),
        record=record_text,
        tiles=tiles,
    )
    return StoryPlan(result, relative, not unchanged)


def derive_story(run: Run, task: MeshTask, story: str, baked: MeshBake, tile: int | None = None):
    """Phase 3: the (channel, array) pairs of one (mesh, story), one at a time (``tile``: of
    one UDIM tile, from that tile's maps and usage map)."""
    painted = read_usage(task, story, baked.maps.resolution, tile)
    return derive.channel_arrays(
        task,
        story,
        baked.maps,
        painted,
        baked.patterns,
        workers=run.noise_threads,
        bound=baked.bound,
    )


def write_story(
    run: Run, plan: StoryPlan, channels, tile: int | None = None, *, writers=WRITERS
) -> None:
    """Phase 4: write the story's textures (atomic, each dropped once on disk), named in the
    run's journal before the first byte is written (``tile``: one UDIM tile's files;
    ``writers``: a ``Writers`` of the mesh, finished by the caller, or a thread count)."""
    relative = {c: tile_path(p, tile) for c, p in plan.relative.items()} if tile else plan.relative
    if run.journal is not None:
        run.journal.add(relative.values())
    write_channels(channels, run.real_folder, relative, run.options.texture_format, writers=writers)


def process_mesh(run: Run, root: RootTask, task: MeshTask) -> tuple[list[StoryResult], object]:
    """Phases 2-4 of one mesh (:func:`_process_mesh`), its work reported to the run's
    progress (bake rays, pattern and derive rows, encodes) under the mesh's path."""
    with reporting(run.progress, task.mesh_path):
        return _process_mesh(run, root, task)


def _process_mesh(run: Run, root: RootTask, task: MeshTask) -> tuple[list[StoryResult], object]:
    """Phases 2-4 for every story of one mesh; baked only if some story must be written, one
    UDIM tile after the other for a mesh laid out in tiles (each tile's maps are dropped
    before the next is baked). Every story sample (one per distinct usage scale of a story
    that ages, the story itself otherwise) is planned first; each tile then writes its files
    of every sample that must be written.

    Returns ``(story results, bake cached: True/False, None when nothing was baked)``.
    """
    key = mesh_bake_key(run, task)
    plans = []  # (story, story sample, plan), story by story, samples in time order
    for story in root.stories:
        for sample in aging.story_samples(task, story):
            if run.aborted.is_set():  # Ctrl-C or a failure elsewhere: write nothing more
                return [], None
            plans.append((story, sample, plan_story(run, root, sample, story, key)))
    pending = [(story, sample, plan) for story, sample, plan in plans if plan.needs_write]
    cached = None
    tiles = (tiles_of(task) or (None,)) if pending else ()
    # one set of writer threads for the mesh: a story's last files are still encoded while
    # the next story is derived
    with Writers() as writers:
        for tile in tiles:
            tile_key = key if tile is None else mesh_bake_key(run, task, tile)
            baked = bake_mesh_maps(run, task, tile_key, tile=tile)
            cached = baked.cached if cached is None else cached and baked.cached
            tiled = () if tile is None else (tile,)  # a single-tile mesh: the phases as before
            for story, sample, plan in pending:
                if run.aborted.is_set():  # aborted while this mesh was baked or written
                    return [], cached
                try:
                    channels = derive_story(run, sample, story, baked, *tiled)
                    write_story(run, plan, channels, *tiled, writers=writers)
                except PatternEntryError as error:
                    # a damaged pattern entry (now removed): compute the patterns again and
                    # derive the story once more (its textures are rewritten whole)
                    log.warning("<%s>: %s", task.mesh_path, error)
                    fresh = bake_mesh_maps(run, task, tile_key, fresh=True, tile=tile)
                    baked = fresh._replace(cached=baked.cached)
                    channels = derive_story(run, sample, story, baked, *tiled)
                    write_story(run, plan, channels, *tiled, writers=writers)
            writers.finish()  # this tile's files on disk before its maps are dropped
            del baked
    results = [
        aging.story_result(task, story, [plan.result for s, _, plan in plans if s == story])
        for story in root.stories
    ]
    return results, cached


def author_output(run: Run, roots: list[RootTask], records: dict) -> set[str]:
    """Phase 5 (call under :func:`usdwear.output.folder.overlay_lock`): merge with the overlay
    on disk, author and save it, and delete the textures it no longer references (and no
    sibling overlay does). A corrupt overlay on disk is kept as ``<overlay>.corrupt``.

    Returns the texture paths (relative to the overlay's folder) the new overlay references.
    Files of killed runs are :func:`sweep_folder`'s business, under the activity lock.
    """
    current = overlay_output.overlay_records_now(run)  # again: under the lock now
    everything, merged = merged_records(run, roots, records, current)
    kept = {p for r in merged.values() for p in r.texture_files()}
    previous = {p for prior in current.values() for p in prior.texture_files()}
    if run.journal is not None:
        # before the rename: killed between it and remove_replaced, the next run that is
        # alone still knows (from this journal) which files the previous overlay referenced
        dropped = (folder.in_folder(run.overlay, p) for p in previous - kept)
        run.journal.add(sorted(r for r in dropped if r is not None))
    overlay_output.author_if_changed(run, roots, everything, merged, current)
    folder.remove_replaced(run.overlay, previous, kept, run.stage)
    return kept


def sweep_folder(run: Run, active: folder.ActiveRun) -> int:
    """Phase 6: delete what journals name and no overlay references (a killed run's files, or
    this run's own after a failure), only if no other run is writing into the folder.

    Exclusive first: no other run (of this overlay or a sibling) can be between writing and
    authoring once we hold it, so every journal found is finished and the overlays on disk
    are final. Otherwise the journals stay for the next run that is alone.
    """
    if not active.alone():
        return 0
    folder.sweep_overlay_temps(run.overlay)  # a save killed before its rename (SIGKILL)
    if not folder.journals_pending(run.overlay):
        return 0  # no journal: nothing a run wrote is left unaccounted for
    records = overlay_output.overlay_records_for_sweep(run)
    kept = {p for r in records.values() for p in r.texture_files()}
    return len(folder.sweep_journals(run.overlay, kept, run.stage))


def _inputs_changed_error(run: Run, changed: list[str]) -> InputsChangedError:
    shown = ", ".join(changed[:3]) + (f" and {len(changed) - 3} more" if len(changed) > 3 else "")
    return InputsChangedError(
        f"{shown} changed on disk while this run was processing: its output would be stale, "
        f"so {run.overlay.name} was not updated; run usdwear process again"
    )


# --- process -------------------------------------------------------------------------------------


def process(
    stage: Usd.Stage | str | os.PathLike,
    options: ProcessOptions | None = None,
    progress: Progress | None = None,
) -> ProcessResult:
    """Run every phase on one stage (a path, or a live ``Usd.Stage``); see the module doc."""
    started = time.monotonic()
    run = open_run(stage, options)
    try:
        return _run_phases(run, progress or Progress(), started)
    finally:
        release_live_overlay(run)


def _run_phases(run: Run, progress: Progress, started: float) -> ProcessResult:
    where = str(run.source) if run.source else run.stage.GetRootLayer().identifier
    result = ProcessResult(source=where, overlay=str(run.overlay))
    with memo.reading_once(budget=0):  # each .mtlx parsed once, however many meshes read it
        roots, errors = collect_meshes(run)
    result.errors.extend(errors)
    result.warnings = [skipped_message(p, why) for p, why in run.skipped.items()]
    result.warnings += [warning for root in roots for warning in root.warnings]  # WearAutoUV
    tasks = [(root, task) for root in roots for task in root.meshes]
    result.roots = len(roots)
    result.meshes = len(tasks)
    result.stories = len({s for r in roots for s in r.stories})
    records: dict = {}

    # threads of this process, or the workers of a Dask cluster (--dask): pipeline.scaleout
    run.progress = progress
    pool = scaleout.mesh_pool(run, progress, open_run, collect_meshes)
    progress.start("process", len(tasks))
    # the activity lock before the journal, the journal before the first texture write
    active = folder.ActiveRun(run.real_folder)
    run.journal = folder.Journal(run.real_folder)
    try:
        futures = [pool.submit(process_mesh, run, root, task) for root, task in tasks]
        for (_, task), future in zip(tasks, futures, strict=True):
            try:
                story_results, cached = future.result()
            except (OutputError, EnvironmentFailure, RunCancelled):
                # the folder itself is unsafe, or the storage or a worker failed: no mesh
                # can be written, stop the run (exit 2 / 3, not one mesh's content)
                raise
            except (GeometryError, UsageMapError, UsdwearError) as error:
                named = str(error) if task.mesh_path in str(error) else None
                result.errors.append(named or f"<{task.mesh_path}> not processed: {error}")
                # told once, at the end of the run (result.errors); -v shows it as it happens
                log.info("failed: %s", error)
                pool.advance()
                continue
            if cached is True:
                result.bakes_cached += 1
            elif cached is False:
                result.bakes_computed += 1
            for r in story_results:
                records[(r.mesh_path, r.story)] = r
                result.results.append(r)
                written, skipped = r.texture_counts()
                result.textures_written += written
                result.textures_skipped += skipped
            pool.advance()
            progress.check()  # a host's cancel between meshes
    except BaseException as failure:
        # Ctrl-C or a failure: meshes not started yet are dropped, running ones stop before
        # their next story (a worker may already have picked up the next mesh); on Ctrl-C the
        # journal stays, so the next run that is alone removes what this one wrote; on a
        # failure (a full disk, an unsafe folder) the run waits for its writers and sweeps
        # what it wrote itself, so no texture or journal is left behind
        run.aborted.set()
        if not isinstance(failure, Exception):
            pool.shutdown(wait=False, cancel_futures=True)
            active.close_when_done(pool)
            raise
        try:
            pool.shutdown(wait=True, cancel_futures=True)
            run.journal.close()
            with contextlib.suppress(Exception):
                sweep_folder(run, active)
        finally:
            active.close()
        raise
    pool.shutdown()
    progress.finish()

    try:
        try:
            if not result.errors or run.options.keep_going:
                # with errors the previous overlay stays: writing one without the failed meshes
                # would drop their materials from every shot that uses it (summary: NOT
                # updated); --keep-going authors the rest, a failed mesh keeps its material on
                # disk (merged_records), and sweeps keep what the new overlay references
                with folder.overlay_lock(run.overlay):
                    changed = changed_inputs(run)
                    if changed:  # a later run may already have authored fresher output
                        result.errors.append(str(_inputs_changed_error(run, changed)))
                    else:
                        author_output(run, roots, records)
                        result.overlay_written = True
        except Exception:
            # the overlay could not be written (a full disk, a read-only folder): what this run
            # wrote is swept now, by the overlays on disk, not left for the next run
            run.journal.close()
            with contextlib.suppress(Exception):
                sweep_folder(run, active)
            raise
        run.journal.close()
        # a failed run's new textures are removed now: no partial output stays behind
        result.files_removed = sweep_folder(run, active)
    finally:
        run.journal.close()
        active.close()
    result.seconds = time.monotonic() - started
    return result
