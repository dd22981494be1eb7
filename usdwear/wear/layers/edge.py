"""Edge wear (thesis 4.1, the custom scratch filter, boxes A-D and F): where the coat wears
through at exposed edges and on used surfaces. Look fields: ``look.edge_wear``
(:mod:`usdwear.look.edge`), the exposure window in ``look.surface``.

- *patterns*: box B fades wear on steep faces by darkening their AO and gives them the low-use
  (grain) look; box C adds the under-material's relief to curvature and AO so paint breaks
  along pores / grain; box D has two metal-edge-wear looks (high use: large standard grunge,
  higher level and contrast; low use: grain-following grunge, lower level and contrast).
- *masks*: box A makes a high and a low variation of the slope-blurred usage (broken up by
  grunge, the high one times exposure); box F overlays the high variation on the high look,
  adds the low look masked by the low variation, then (:func:`combine`) the walked surfaces and
  stairs (:mod:`.walk`), a histogram scan, and the scratches deep enough to cut the coat.
- *layer*: none of its own: its ``edge_wear`` mask is where :mod:`.under` shows through.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.kernels import ops, seeds
from usdwear.wear.layers.base import LayerMaps, PatternBlock, map_field


@dataclass(frozen=True, eq=False)
class EdgeShape:
    """Of one row block, (R, N) float32: how exposed each texel is (AO, faded on steep faces,
    times the relief) and the convex-edge shape the wear follows (``core``: convex edges and
    the wear spread out from them; ``shape``: that plus the relief, box C). :mod:`.walk`
    reads them too."""

    exposure: np.ndarray
    core: np.ndarray
    shape: np.ndarray


def edge_shape(block: PatternBlock) -> EdgeShape:
    one = np.float32(1.0)
    edge = block.look.edge_wear
    ao_edge = block.ao * (one - np.float32(1.0 - edge.wall_ao_fade) * block.wall)
    exposure_range = block.look.surface.exposure_ao_range
    exposure = ops.levels(ao_edge, in_low=exposure_range[0], in_high=exposure_range[1])
    exposure *= one - np.float32(edge.relief_to_exposure) * (one - block.relief)
    core = np.maximum(block.convex, block.spread)
    relief = np.float32(edge.relief_to_curvature) * (block.relief - np.float32(0.5))
    shape = ops.clamp01(core + relief)
    return EdgeShape(exposure, core, shape)


@dataclass(frozen=True, eq=False)
class EdgePatterns(LayerMaps):
    """Story-independent maps of edge wear, (N, N) float32 in [0, 1]."""

    exposure: np.ndarray = map_field()
    grunge_high: np.ndarray = map_field()  # box D, high use: blotches and chips
    grunge_low: np.ndarray = map_field()  # box D, low use: grain-following
    edge_filter_high: np.ndarray = map_field()  # the high-use look, histogram-scanned
    edge_filter_low: np.ndarray = map_field()  # the low-use look, histogram-scanned


def patterns(block: PatternBlock, shape: EdgeShape, *, low_stretch) -> EdgePatterns:
    """Edge wear's maps on one row block (boxes B-D)."""
    one = np.float32(1.0)
    look = block.look
    edge, high, low = look.edge_wear, look.edge_wear.high, look.edge_wear.low
    s, seed, texels = block.pattern_scale, block.seed, block.texels
    floor = np.float32(edge.grunge_floor)
    edge_base = shape.shape * shape.exposure

    blotches = texels.fbm(
        scale=s * high.grunge_size, seed=seeds.stream(seed, "edge.blotches"), octaves=4
    )
    chips = texels.worley(
        scale=s * high.grunge_size * high.chip_size, seed=seeds.stream(seed, "edge.chips")
    )
    blotch_weight, chip_weight = (np.float32(w) for w in high.grunge_mix)
    grunge_high = ops.levels(
        blotch_weight * blotches + chip_weight * chips,
        in_low=high.grunge_window[0],
        in_high=high.grunge_window[1],
    )
    del blotches, chips
    grain = texels.fbm(
        scale=s * low.grunge_size,
        seed=seeds.stream(seed, "edge.grain"),
        octaves=3,
        stretch=low_stretch,
    )
    grain_weight, relief_weight = (np.float32(w) for w in low.grunge_mix)
    grunge_low = ops.levels(
        grain_weight * grain + relief_weight * block.relief,
        in_low=low.grunge_window[0],
        in_high=low.grunge_window[1],
    )
    del grain
    high_pattern = ops.lerp(grunge_high, grunge_low, block.wall * np.float32(edge.wall_pattern_mix))
    filter_high = ops.histogram_scan(
        edge_base * (floor + (one - floor) * high_pattern),
        position=high.level,
        contrast=high.contrast,
    )
    del high_pattern
    filter_low = ops.histogram_scan(
        edge_base * (floor + (one - floor) * grunge_low),
        position=low.level,
        contrast=low.contrast,
    )
    return EdgePatterns(shape.exposure, grunge_high, grunge_low, filter_high, filter_low)


@dataclass(frozen=True, eq=False)
class EdgeMasks:
    """Of one row block of one story, (R, N) float32: the high and low variations of usage
    (box A) and the high- and low-use wear results (box F)."""

    usage_high: np.ndarray
    usage_low: np.ndarray
    high: np.ndarray
    low: np.ndarray


def masks(used: np.ndarray, p: EdgePatterns, look) -> EdgeMasks:
    """Boxes A and F on the slope-blurred usage ``used`` of a row block (``p``: its rows)."""
    one = np.float32(1.0)
    edge = look.edge_wear
    breakup_amount = np.float32(edge.usage_breakup)
    usage_high = ops.levels(
        used, in_low=edge.high.use_start, in_high=1.0, out_high=edge.high.use_peak
    )
    usage_high *= one - breakup_amount * (one - p.grunge_high)
    usage_high *= p.exposure
    usage_low = ops.levels(used, in_low=edge.low.use_range[0], in_high=edge.low.use_range[1])
    usage_low *= one - breakup_amount * (one - p.grunge_low)
    high = ops.overlay(usage_high, p.edge_filter_high)
    low = usage_low * p.edge_filter_low
    return EdgeMasks(usage_high, usage_low, high, low)


def combine(edge: EdgeMasks, terms, look, cut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(combined, edge_wear)``: the high and low wear screened with the walk and stairs
    ``terms`` (in order, None skipped), histogram-scanned, then at least the scratches' ``cut``
    (where paint is worn through)."""
    combined = ops.screen(edge.high, edge.low)
    for term in terms:
        if term is not None:
            combined = ops.screen(combined, term)
    edge_look = look.edge_wear
    edge_wear = ops.histogram_scan(
        combined, position=edge_look.scan_position, contrast=edge_look.scan_contrast
    )
    np.maximum(edge_wear, cut, out=edge_wear)
    return combined, edge_wear
