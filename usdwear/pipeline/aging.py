"""Aging over a shot: a story whose ``usageScale`` is time-sampled.

Each distinct sample value is a *story sample*: the (mesh, story) with that usage scale, hashed,
derived and written exactly as a story that does not age (its record holds the value, never the
time code, so equal samples share one texture set, and a sample equal to a plain story's value
shares that story's hash). The material then gathers the per-time-code results
(:class:`~usdwear.pipeline.results.StorySample`) and the overlay authors ``inputs:file`` time
samples (:mod:`usdwear.output.author`). Its plain fields are the last sample's: what a reader
of the default time gets (:mod:`usdwear.schema.time_samples`).

A story that does not age is a single story sample: the task itself, its one result unchanged
(byte for byte what ``process`` wrote before stories could age).
"""

from __future__ import annotations

import dataclasses

from usdwear.pipeline.results import StoryResult, StorySample
from usdwear.pipeline.tasks import MeshTask


def ages(task: MeshTask, story: str) -> bool:
    """True where ``story``'s usageScale is time-sampled on ``task``'s mesh."""
    return bool(task.usage_scale_samples.get(story))


def with_usage_scale(task: MeshTask, story: str, usage_scale: float) -> MeshTask:
    """``task`` with ``story``'s usage scale set to ``usage_scale`` (one story sample),
    no longer aging in that story; the geometry and the other stories are shared."""
    chosen = dataclasses.replace(task.stories[story], usage_scale=usage_scale)
    aging = {s: v for s, v in task.usage_scale_samples.items() if s != story}
    return dataclasses.replace(
        task, stories={**task.stories, story: chosen}, usage_scale_samples=aging
    )


def story_samples(task: MeshTask, story: str) -> list[MeshTask]:
    """One task per distinct usage scale of ``story``, in the order of first appearance in
    time (``[task]`` for a story that does not age)."""
    if not ages(task, story):
        return [task]
    values = dict.fromkeys(value for _time, value in task.usage_scale_samples[story])
    return [with_usage_scale(task, story, value) for value in values]


def sample_at(task: MeshTask, story: str, time: float) -> MeshTask:
    """The story sample of ``story`` at ``time`` (held before the first sample and after the
    last, stepped in between: a texture set cannot be interpolated)."""
    samples = task.usage_scale_samples.get(story) or ()
    chosen = None
    for sample_time, value in samples:
        if chosen is None or sample_time <= time:
            chosen = value
    return task if chosen is None else with_usage_scale(task, story, chosen)


def story_result(task: MeshTask, story: str, sampled: list[StoryResult]) -> StoryResult:
    """The material's result from its story samples' results (as :func:`story_samples`
    ordered them): the single result itself for a story that does not age."""
    if not ages(task, story):
        return sampled[0]
    by_scale = {
        sample_task.stories[story].usage_scale: result
        for sample_task, result in zip(story_samples(task, story), sampled, strict=True)
    }
    samples = {
        time: StorySample(
            by_scale[value].inputs_hash,
            by_scale[value].textures,
            by_scale[value].record,
            by_scale[value].written,
        )
        for time, value in task.usage_scale_samples[story]
    }
    last = by_scale[task.stories[story].usage_scale]  # the default time's
    return dataclasses.replace(last, written=any(r.written for r in sampled), samples=samples)


def prior_samples(prior) -> dict[float, StorySample]:
    """The time samples an overlay on disk records for a (mesh, story)
    (:class:`usdwear.output.author.PriorRecord`), as results this run did not write."""
    return {
        time: StorySample(sample.inputs_hash, sample.textures, sample.record)
        for time, sample in (prior.samples or {}).items()
    }
