"""What a mesh's output was made from, as the output rules read it once per run.

:func:`current_inputs` is :func:`usdwear.pipeline.provenance.current_inputs` with the run's
memo, occluders and automatic UVs (process's cache, read only): WearOutputStale compares its
record with the recorded hash, and WearOutputOverridden takes the resolution a mesh gets
without ``--resolution`` from its task (:func:`natural_resolution`). USD runs the two rules on
two threads at once: :attr:`StageFacts.run_lock` lets one build a mesh's inputs while the
other waits and then finds them in the memo.
"""

from __future__ import annotations

from pathlib import Path

from pxr import Usd

from usdwear.bake.occluder_index import OccluderIndex
from usdwear.cache.unwrap import UnwrapCache
from usdwear.errors import SettingError, UsdwearError
from usdwear.pipeline import provenance
from usdwear.pipeline.tasks import (
    ProcessOptions,
    cache_directory,
    effective_resolution,
    resolution_with_source,
)
from usdwear.usd.geometry import scene_meshes
from usdwear.validate.facts import StageFacts


def unwrap_cache(stage: Usd.Stage) -> UnwrapCache:
    """The overlay's cache of automatic UVs, read only (none for an anonymous root layer)."""
    overlay = stage.GetRootLayer().realPath
    folder = cache_directory(ProcessOptions(), Path(overlay)) if overlay else None
    return UnwrapCache(folder, store=False)


def scene(facts: StageFacts) -> OccluderIndex:
    """The stage's occluders, read and indexed once per run for every material's bake key."""
    with facts.run_lock:
        return facts.per_run("occluders", lambda: OccluderIndex(scene_meshes(facts.stage)))


def current_inputs(facts: StageFacts, mesh, story: str, options: ProcessOptions):
    """:func:`provenance.current_inputs` of one (mesh, story) as the output was made
    (``options``), with the run's memo (each mesh's geometry, settings and bake keys once for
    all of its stories and every pass), occluders and automatic UVs as process cached them
    (read only). One thread at a time: WearOutputStale and WearOutputOverridden ask for the
    same meshes at once, and the second then finds the first's in the memo."""
    memo = facts.per_run("inputs memo", dict)
    with facts.run_lock:
        unwrap = facts.per_run("unwrap cache", lambda: unwrap_cache(facts.stage))
        return provenance.current_inputs(
            mesh, story, options=options, scene=scene(facts), memo=memo, unwrap_cache=unwrap
        )


def natural_resolution(
    facts: StageFacts, mesh, story: str, used: ProcessOptions
) -> tuple[int, str] | None:
    """``(resolution, where from)`` ``mesh`` gets without ``--resolution`` (authored, or from
    the density), None where it cannot be told (WearParameterOutOfRange, the geometry or
    look rules report why): :func:`effective_resolution`. Once per run for each mesh,
    settings and look, however many stories and passes ask; automatic UVs as process cached
    them. Where the mesh extracts (validate's own read of it), the task WearOutputStale
    builds of it is the very one effective_resolution would (the same extraction, automatic
    UVs and artist's density): it is taken from the shared inputs instead of read again."""
    look = used.look.digest() if used.look is not None else None
    try:
        settings = facts.settings(mesh)
    except SettingError:
        return None

    def measure():
        options = ProcessOptions(look=used.look)
        if facts.mesh(mesh).error is None:
            try:
                task = current_inputs(facts, mesh, story, used).task
                return resolution_with_source(task, mesh, options)
            except (UsdwearError, OSError):
                pass  # effective_resolution decides, as without the shared inputs
        unwrap = facts.per_run("unwrap cache", lambda: unwrap_cache(facts.stage))
        try:
            _task, resolution, source = effective_resolution(mesh, options, unwrap_cache=unwrap)
        except UsdwearError:
            return None
        return resolution, source

    return facts.per_run(("natural resolution", str(mesh.GetPath()), settings, look), measure)
