"""Walked surfaces and stairs (thesis 3.2.4, 4.1 box E): the wear of feet on floors, treads and
the nosings beside them, extra wear on up-facing step edges, and the polish walking leaves on
the flats it abrades. Look fields: ``look.walk`` and ``look.stairs`` (:mod:`usdwear.look.walk`),
the polish in ``look.layer``.

- *patterns*: the walk field (up-facing texels and the edges beside them, times exposure, with
  an edge boost), its grunge; box E's stairs filter (up-facing AND convex, on raw AO, its own
  grunge; exactly 0 elsewhere).
- *masks*: the walk wear (use times the walk field minus the grunge's push, softly
  thresholded), the stairs wear (low-use variation times the stairs filter, only with the stairs
  switch on) — both screened into the edge wear (:func:`.edge.combine`) — and the polish.
- *layer*: walked flats polish (lower roughness), stains included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.kernels import ops, seeds
from usdwear.wear.layers.base import LayerMaps, PatternBlock, StoryRows, Surface, map_field
from usdwear.wear.layers.edge import EdgePatterns, EdgeShape


@dataclass(frozen=True, eq=False)
class WalkPatterns(LayerMaps):
    """Story-independent maps of walking and stairs, (N, N) float32."""

    walk_reach: np.ndarray = map_field()  # the walk field plus the edge boost (>= 0)
    walk_grunge: np.ndarray = map_field()  # [0, 1]
    stairs_filter: np.ndarray = map_field()  # [0, 1], box E
    rub_reach: np.ndarray = map_field()  # [0, 1], steep faces that can be touched, times AO
    rub_grunge: np.ndarray = map_field()  # [0, 1], the rub patches


def patterns(block: PatternBlock, shape: EdgeShape, edge: EdgePatterns) -> WalkPatterns:
    """The walk field, its grunge and the stairs filter on one row block (``edge``: the edge
    wear's maps of the same rows, whose grunges the walk grunge mixes)."""
    walk = block.look.walk
    walk_field = np.maximum(ops.smoothstep(block.up, *walk.up_range), shape.shape)
    walk_field *= shape.exposure
    mix_high, mix_low, mix_relief = (np.float32(w) for w in walk.grunge_mix)
    walk_grunge = ops.levels(
        mix_high * edge.grunge_high + mix_low * edge.grunge_low + mix_relief * block.relief,
        in_low=walk.grunge_window[0],
        in_high=walk.grunge_window[1],
    )
    walk_edge = np.float32(walk.edge_boost) * shape.core * shape.exposure
    rub_reach, rub_grunge = _rub_field(block)
    return WalkPatterns(
        walk_field + walk_edge, walk_grunge, _stairs_filter(block), rub_reach, rub_grunge
    )


def _rub_field(block: PatternBlock) -> tuple[np.ndarray, np.ndarray]:
    """Where steep faces can be rubbed (the wall mask times exposure from raw AO: a recess
    nobody reaches into is not rubbed) and the rub patches, (R, N) float32."""
    rub = block.look.walk.rub
    exposure_range = block.look.surface.exposure_ao_range
    reach = block.wall * ops.levels(block.ao, in_low=exposure_range[0], in_high=exposure_range[1])
    noise = block.texels.fbm(
        scale=block.pattern_scale * rub.grunge_size,
        seed=seeds.stream(block.seed, "walk.rub"),
        octaves=4,
    )
    return reach, ops.levels(noise, in_low=rub.grunge_window[0], in_high=rub.grunge_window[1])


def _stairs_filter(block: PatternBlock) -> np.ndarray:
    """Box E: step edges = up-facing AND convex, on raw AO (its own AO input), own grunge;
    exactly 0 elsewhere. (R, N) float32."""
    one = np.float32(1.0)
    stairs = block.look.stairs
    floor = np.float32(stairs.grunge_floor)
    noise = block.texels.fbm(
        scale=block.pattern_scale * stairs.grunge_size,
        seed=seeds.stream(block.seed, "stairs.grunge"),
        octaves=3,
    )
    grunge = ops.levels(noise, in_low=stairs.grunge_window[0], in_high=stairs.grunge_window[1])
    step_edge = ops.smoothstep(block.up, *stairs.up_range) * ops.smoothstep(
        block.curvature, *stairs.curvature_range
    )
    exposure_range = block.look.surface.exposure_ao_range
    exposure = ops.levels(block.ao, in_low=exposure_range[0], in_high=exposure_range[1])
    return step_edge * ops.histogram_scan(
        step_edge * exposure * (floor + (one - floor) * grunge),
        position=stairs.level,
        contrast=stairs.contrast,
    )


@dataclass(frozen=True, eq=False)
class WalkMasks:
    """Of one row block of one story, (R, N) float32 in [0, 1]."""

    walk_wear: np.ndarray
    stairs_wear: np.ndarray  # zeros without the stairs switch
    rub_through: np.ndarray  # where contact on steep faces wears through the coat
    polish: np.ndarray


def masks(
    used: np.ndarray, p: WalkPatterns, look, *, usage_low: np.ndarray, stairs: bool
) -> WalkMasks:
    """The walk wear, stairs wear (from the edge wear's low variation of usage) and polish."""
    one = np.float32(1.0)
    walk = look.walk
    walk_use = ops.levels(used, in_low=walk.use_range[0], in_high=walk.use_range[1])
    walk_drive = walk_use * p.walk_reach - np.float32(walk.grunge_depth) * (one - p.walk_grunge)
    walk_wear = ops.smoothstep(walk_drive, *walk.scan)
    stairs_wear = usage_low * p.stairs_filter if stairs else np.zeros_like(used)
    # walking polishes the flats it abrades (the walk field without the edge boost, capped)
    polish = np.minimum(p.walk_reach, one) * ops.levels(
        used, in_low=look.layer.polish_range[0], in_high=look.layer.polish_range[1]
    )
    # contact burnishes steep faces in patches and rubs through where it peaks
    rub = walk.rub
    rub_use = ops.levels(used, in_low=rub.use_range[0], in_high=rub.use_range[1])
    rubbed = ops.smoothstep(
        rub_use * p.rub_reach - np.float32(rub.grunge_depth) * (one - p.rub_grunge), *rub.scan
    )
    rubbed *= p.rub_reach
    np.maximum(polish, rubbed, out=polish)
    rub_through = ops.smoothstep(
        rubbed - np.float32(rub.through_depth) * (one - p.walk_grunge), *rub.through_scan
    )
    return WalkMasks(walk_wear, stairs_wear, rub_through, polish)


def layer(surface: Surface, story: StoryRows) -> None:
    """Walked flats polish: roughness lowered by ``look.layer.polish`` times the polish mask."""
    polish = np.float32(story.look.layer.polish)
    surface.roughness[...] *= np.float32(1.0) - polish * story.masks.polish
