"""Imperfection masks from baked maps and usage: edge wear, dirt x3, dust (thesis 3.2, 4.1).

Two phases, so a story change costs only the second:

1. :func:`usdwear.wear.patterns.precompute_patterns` (once per mesh, parameters and look): every
   3D noise, the materials, and the story-independent parts of the filters (edge-wear looks,
   dirt base, dust base, the slope blur of the usage map).
2. :func:`compute_masks` / :func:`story_masks` (this module, per story): usage enters, masks
   come out, all cheap array ops.

Every number of both phases is a field of the parameters' :class:`usdwear.look.Look`
(``look.edge_wear``, ``look.walk``, ``look.stairs``, ``look.dirt``, ``look.dust``, ...).

Where each filter comes from:

- *edge wear* (4.1, custom scratch filter): box A slope-blurs the usage map and makes a high and
  a low variation of it (multiplied with exposure, broken up by grunge); box B fades wear on
  steep faces by darkening their AO and gives them the low-use (grain) look; box C adds the
  under-material's relief to curvature and AO so paint breaks along pores / grain; box D has two
  metal-edge-wear looks (high use: large standard grunge, higher level and contrast; low use:
  grain-following grunge, lower level and contrast); box E the stairs switch (up-facing convex
  texels only, own pattern); box F overlays the high variation of usage on the high look, adds
  the low look masked by the low variation, adds stairs, then a histogram scan.
- *dirt* (3.2.1 + 4.1 custom dirt filter): occlusion from AO brightened on steep faces (box B),
  minus curvature (dirt avoids edges), times a dirt grunge; three usage bands with thresholds
  ``look.dirt.<level>.threshold`` (box C), broken up by the overlay of the high and low wear
  results; stain near heavy use, faint film at medium, dark deposit where use is low and
  occlusion high.
- *dust* (3.2.2): usage near zero, up-facing, a normal amount on open floor and more where
  sheltered (low AO: against walls, in corners), noisy; "one or the other" with
  dirt (3.2.4): on every texel only the stronger of dust and dirt stays.

All masks are (N, N) float32 in [0, 1], row 0 = top, like the maps.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.errors import UsageInputError
from usdwear.kernels import ops
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.look import DIRT_LEVELS
from usdwear.wear.parameters import WearParameters
from usdwear.wear.patterns import PatternCache, check_patterns, precompute_patterns


@dataclass(frozen=True, eq=False)
class WearMasks:
    """The imperfection masks of one mesh in one story; each (N, N) float32 in [0, 1].

    Attributes
    ----------
    usage : slope-blurred usage the masks were derived from.
    edge_wear_high, edge_wear_low : the high- and low-use wear results (box G outputs).
    stairs_wear : extra step-edge wear (zero when the stairs switch is off).
    edge_wear : combined, histogram-scanned: where paint is worn through.
    dirt_stain, dirt_film, dirt_deposit : the three dirt levels, heavy to low use.
    dust : dust; never non-zero on a texel where any dirt level is.
    scratches : scratch grooves (2.1.1): raise roughness, groove the relief, cut the paint
        where strong (already in ``edge_wear`` there).
    polish : where walking polishes the flats it abrades (lowers roughness).
    extras : further named (N, N) intermediates for the debug view.
    """

    usage: np.ndarray
    edge_wear_high: np.ndarray
    edge_wear_low: np.ndarray
    stairs_wear: np.ndarray
    edge_wear: np.ndarray
    dirt_stain: np.ndarray
    dirt_film: np.ndarray
    dirt_deposit: np.ndarray
    dust: np.ndarray
    scratches: np.ndarray
    polish: np.ndarray
    extras: dict = field(default_factory=dict)

    def dirt(self, level: str) -> np.ndarray:
        """Mask of one dirt level by name (``'stain'``, ``'film'``, ``'deposit'``)."""
        return getattr(self, f"dirt_{level}")


class _PatternRows:
    """Rows ``rows`` of every (N, N) array of a PatternCache, by attribute name (views)."""

    def __init__(self, patterns: PatternCache, rows: slice):
        self._patterns = patterns
        self._rows = rows

    def __getattr__(self, name: str) -> np.ndarray:
        return getattr(self._patterns, name)[self._rows]


def check_usage(usage: np.ndarray, n: int) -> np.ndarray:
    """(N, N) float32 usage clipped to [0, 1]; :class:`UsageInputError` if it is not (n, n)
    or not finite."""
    usage = np.asarray(usage, dtype=np.float32)
    if usage.shape != (n, n):
        raise UsageInputError("usage", usage.shape, f"must be ({n}, {n}) like the baked maps")
    if not np.isfinite(usage).all():
        raise UsageInputError("usage", "non-finite values", "must be finite")
    return np.clip(usage, 0.0, 1.0)


def compute_masks(
    maps: BakedMaps,
    usage: np.ndarray,
    params: WearParameters,
    *,
    patterns: PatternCache | None = None,
    workers: int = DEFAULT_WORKERS,
) -> WearMasks:
    """Derive the imperfection masks of one mesh in one story.

    Parameters
    ----------
    maps : BakedMaps
    usage : (N, N) float32 in [0, 1]
        Usage per texel (:func:`usdwear.wear.usage.remap_usage`), row 0 = top.
    params : WearParameters
    patterns : PatternCache, optional
        From :func:`usdwear.wear.patterns.precompute_patterns` with the same maps and
        parameters (and look); computed if omitted.
    workers : int
        Threads of the slope blur (and of the patterns if computed); no byte depends on it.

    Returns
    -------
    WearMasks
        Edge wear is 0 wherever the slope-blurred usage is 0 and never decreases when usage rises;
        dirt is 0 on faces that cannot hold it; dust and dirt never share a texel.
    """
    if patterns is None:
        patterns = precompute_patterns(maps, params, workers=workers)
    else:
        check_patterns(patterns, maps, params)
    used = patterns.usage_warp.apply(check_usage(usage, maps.resolution), workers=workers)
    return story_masks(used, patterns, stairs=params.stairs)


def story_masks(
    used: np.ndarray,
    patterns: PatternCache,
    *,
    stairs: bool,
    rows: slice = slice(None),
    extras: bool = True,
) -> WearMasks:
    """The masks of rows ``rows`` of the map from the slope-blurred usage of those rows.

    Every step after the slope blur is per texel, so a map can be done in row blocks (what
    :func:`usdwear.layer.story_channels` does to keep a 4096^2 map's temporaries small): the
    blocks give the same bytes as the whole map. ``used`` : (R, N) float32, rows ``rows`` of
    ``usage_warp.apply(usage)``. ``extras=False`` drops the debug intermediates. The numbers
    come from ``patterns.look`` (the look the patterns were made with).
    """
    one = np.float32(1.0)
    look = patterns.look
    edge, walk, dirt = look.edge_wear, look.walk, look.dirt
    p = _PatternRows(patterns, rows)
    # box A: high and low variations of usage, broken up by grunge, high one times exposure
    breakup_amount = np.float32(edge.usage_breakup)
    usage_high = ops.levels(
        used, in_low=edge.high.use_start, in_high=1.0, out_high=edge.high.use_peak
    )
    usage_high *= one - breakup_amount * (one - p.grunge_high)
    usage_high *= p.exposure
    usage_low = ops.levels(used, in_low=edge.low.use_range[0], in_high=edge.low.use_range[1])
    usage_low *= one - breakup_amount * (one - p.grunge_low)

    # box F: overlay the high usage on the high look, add the low look and the stairs, scan
    edge_wear_high = ops.overlay(usage_high, p.edge_filter_high)
    edge_wear_low = usage_low * p.edge_filter_low
    combined = ops.screen(edge_wear_high, edge_wear_low)
    # walked surfaces: use (boosted at edges) minus the grunge's push, softly thresholded
    walk_use = ops.levels(used, in_low=walk.use_range[0], in_high=walk.use_range[1])
    walk_drive = walk_use * p.walk_reach - np.float32(walk.grunge_depth) * (one - p.walk_grunge)
    walk_wear = ops.smoothstep(walk_drive, *walk.scan)
    combined = ops.screen(combined, walk_wear)
    if stairs:
        stairs_wear = usage_low * p.stairs_filter
        combined = ops.screen(combined, stairs_wear)
    else:
        stairs_wear = np.zeros_like(combined)
    edge_wear = ops.histogram_scan(
        combined, position=edge.scan_position, contrast=edge.scan_contrast
    )
    # 2.1.1: scratches come with heavy use; the deep ones cut through the coat
    scratch_look = look.scratches
    scratches = p.scratch_lines * ops.levels(
        used, in_low=scratch_look.use_range[0], in_high=scratch_look.use_range[1]
    )
    # (a groove the map had to widen and flatten cuts as much less deep: no cuts from aliasing)
    depth_kept = np.float32(patterns.scratch_depth / max(scratch_look.depth, 1e-12))
    cut = ops.smoothstep(scratches * depth_kept, *scratch_look.cut_range)
    np.maximum(edge_wear, cut, out=edge_wear)
    del cut
    # walking polishes the flats it abrades (the walk field without the edge boost, capped)
    polish = np.minimum(p.walk_reach, one) * ops.levels(
        used, in_low=look.layer.polish_range[0], in_high=look.layer.polish_range[1]
    )

    # box C: usage bands for dirt, broken up by dirt grunge and the overlay of the wear results
    wear_mix = ops.overlay(edge_wear_high, edge_wear_low)
    breakup = ops.clamp01(
        np.float32(0.5)
        + np.float32(dirt.band_breakup) * (p.dirt_grunge - np.float32(0.5))
        + np.float32(dirt.wear_push) * wear_mix
    )
    usage_dirt = ops.overlay(used, breakup)
    # each texel's dirt thresholds move by the band-shift noise (at most by its own usage): the
    # level changes texel by texel across a gradient instead of along one contour
    spread = np.minimum(usage_dirt, np.float32(dirt.band_spread))
    spread *= np.float32(2.0) * p.band_shift - one
    usage_dirt += spread
    del spread
    soft = dirt.band_softness
    thresholds = [dirt.level(level).threshold for level in DIRT_LEVELS]
    above = [ops.smoothstep(usage_dirt, t - soft, t + soft) for t in thresholds]
    bands = {
        "stain": above[0],
        "film": above[1] - above[0],
        "deposit": above[2] - above[1],
    }
    dust_band = one - above[2]

    # box E: each band times its own scan of the dirt base, on faces that can hold dirt
    dirt_masks = {}
    for level in DIRT_LEVELS:
        level_look = dirt.level(level)
        scanned = ops.histogram_scan(
            p.dirt_base, position=level_look.scan_level, contrast=level_look.scan_contrast
        )
        cover = np.float32(level_look.cover)
        mask = np.clip(bands[level], 0.0, 1.0) * (cover + (one - cover) * scanned)
        # the deposit settles and needs a surface to rest on; stain and film come with
        # contact too, so steep faces people touch keep them (look.dirt.wall_contact)
        mask *= p.dirt_settle if level == "deposit" else p.dirt_keep
        mask *= np.float32(level_look.amount)
        dirt_masks[level] = mask

    # 3.2.4 "one or the other": the stronger of dust and dirt takes the texel
    dust_wanted = dust_band * p.dust_base
    dirt_any = np.maximum(
        np.maximum(dirt_masks["stain"], dirt_masks["film"]), dirt_masks["deposit"]
    )
    dust_wins = dust_wanted > dirt_any
    dust_mask = np.where(dust_wins, dust_wanted, np.float32(0.0))
    for level in DIRT_LEVELS:
        dirt_masks[level] = np.where(dust_wins, np.float32(0.0), dirt_masks[level])

    extras = (
        {
            "usage_high": usage_high,
            "usage_low": usage_low,
            "walk_wear": walk_wear,
            "wear_combined": combined,
            "wear_mix": wear_mix,
            "usage_dirt": usage_dirt,
            "band_stain": bands["stain"],
            "band_film": bands["film"],
            "band_deposit": bands["deposit"],
            "band_dust": dust_band,
            "dust_wanted": dust_wanted,
        }
        if extras
        else {}
    )
    return WearMasks(
        usage=used,
        edge_wear_high=edge_wear_high,
        edge_wear_low=edge_wear_low,
        stairs_wear=stairs_wear,
        edge_wear=edge_wear,
        dirt_stain=dirt_masks["stain"],
        dirt_film=dirt_masks["film"],
        dirt_deposit=dirt_masks["deposit"],
        dust=dust_mask,
        scratches=scratches,
        polish=polish,
        extras=extras,
    )


def debug_layers(masks: WearMasks, patterns: PatternCache | None = None) -> dict[str, np.ndarray]:
    """Every mask and intermediate by name: ``{name: (N, N) float32 in [0, 1]}``.

    Pass ``patterns`` to include the story-independent intermediates (``pattern_*``) too.
    Names are stable identifiers, safe as file names.
    """
    out = {}
    for f in fields(masks):
        if f.name == "extras":
            continue
        out[f.name] = getattr(masks, f.name)
    for name, value in masks.extras.items():
        out[name] = value
    if patterns is not None:
        out.update(patterns.debug_layers())
    return {name: np.clip(np.asarray(v, np.float32), 0.0, 1.0) for name, v in out.items()}
