"""Dirt in three levels (thesis 3.2.1, 4.1 the custom dirt filter, boxes B, C and E): stain near
heavy use, a faint film at medium use, a dark deposit where use is low and occlusion high.
Look fields: ``look.dirt`` (:mod:`usdwear.look.dirt`, one ``DirtLevelLook`` per level); what
each level looks like (colour, roughness, thickness, clumps): ``look.materials.grime``.

- *patterns*: the dirt base (occlusion from AO brightened on faces that cannot hold dirt, box
  B, minus curvature: dirt avoids edges, times a dirt grunge), where dirt is kept (faces that
  hold it, or that hands and shoes touch) and where the deposit can settle (up-facing), the
  noise that moves each texel's thresholds, and each level's clump noise.
- *masks*: three usage bands (box C: ``look.dirt.<level>.threshold``), broken up by the dirt
  grunge and the overlay of the high and low edge wear; each band times its own scan of the
  dirt base (box E). Dust then takes the texels where it is stronger (:mod:`.dust`).
- *layer*: each level, in :data:`usdwear.look.DIRT_LEVELS` order, over paint and exposed
  under-material alike (what wears the paint off does not clean it): its colour and
  roughness blended in, its thickness added to the height; it is a dielectric and opaque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.kernels import ops, seeds
from usdwear.kernels.noise import FBM_STD
from usdwear.look import DIRT_LEVELS
from usdwear.look.materials import GrimeLook
from usdwear.materials.dirt import ClumpLayer, clump_options
from usdwear.wear.layers.base import (
    LayerMaps,
    PatternBlock,
    StoryRows,
    Surface,
    cover,
    map_field,
)

#: the noise that moves the dirt thresholds has features of at least this many texels
SHIFT_MIN_TEXELS = 4.0


@dataclass(frozen=True, eq=False)
class DirtPatterns(LayerMaps):
    """Story-independent maps of the three dirt levels, (N, N) float32 in [0, 1]."""

    dirt_base: np.ndarray = map_field()
    dirt_keep: np.ndarray = map_field()  # what every level is multiplied with (box E)
    dirt_settle: np.ndarray = map_field()  # the deposit's: only where it can rest (up-facing)
    dirt_grunge: np.ndarray = map_field()
    band_shift: np.ndarray = map_field()  # moves each texel's thresholds, even in [0, 1]
    clumps_stain: np.ndarray = map_field(debug=False)
    clumps_film: np.ndarray = map_field(debug=False)
    clumps_deposit: np.ndarray = map_field(debug=False)

    def clump_layers(self, grime: GrimeLook) -> tuple[ClumpLayer, ClumpLayer, ClumpLayer]:
        """The three levels' materials, in :data:`DIRT_LEVELS` order."""
        stain, film, deposit = DIRT_LEVELS
        return (
            ClumpLayer(self.clumps_stain, stain, grime.layer(stain)),
            ClumpLayer(self.clumps_film, film, grime.layer(film)),
            ClumpLayer(self.clumps_deposit, deposit, grime.layer(deposit)),
        )


def patterns(block: PatternBlock) -> DirtPatterns:
    """Dirt base (3.2.1, 4.1 box B): AO brightened on faces that cannot hold dirt, occlusion,
    minus curvature, times a grunge; and the levels' clumps, on one row block."""
    one = np.float32(1.0)
    look = block.look
    dirt = look.dirt
    s, seed, texels = block.pattern_scale, block.seed, block.texels
    ao = block.ao
    # settled dirt needs an up-facing surface to rest on (box B); steep faces keep the grime
    # of contact where the usage bands put it (hands, shoes)
    dirt_hold = ops.smoothstep(block.up, *dirt.hold_up_range)
    contact_hold = np.maximum(dirt_hold, np.float32(dirt.wall_contact) * block.wall)
    underside = ops.smoothstep(-block.up, *look.edge_wear.wall_up_range)
    np.maximum(contact_hold, np.float32(dirt.underside_contact) * underside, out=contact_hold)
    ao_dirt = ao + (one - ao) * (one - dirt_hold)
    occlusion = ops.levels(one - ao_dirt, in_low=0.0, in_high=dirt.occlusion_full)
    dirt_grunge = texels.fbm(
        scale=s * dirt.grunge_size, seed=seeds.stream(seed, "dirt.grunge"), octaves=4
    )
    edge_keep = ops.clamp01(one - np.float32(dirt.edge_masking) * block.convex)
    breakup = one - np.float32(dirt.grunge_amount) * (
        one - ops.levels(dirt_grunge, in_low=dirt.grunge_window[0], in_high=dirt.grunge_window[1])
    )
    # what moves each texel's usage thresholds (masks), equalised to an even spread in [0, 1]
    # (never finer than SHIFT_MIN_TEXELS texels: finer, it aliases into stripes of texels)
    shift_size = max(s * dirt.band_noise_size, SHIFT_MIN_TEXELS * block.texel_size)
    shift = texels.fbm(scale=shift_size, seed=seeds.stream(seed, "dirt.band_shift"), octaves=2)
    band_shift = ops.equalise(shift, FBM_STD)
    band_shift += one
    band_shift *= np.float32(0.5)
    grime = look.materials.grime
    stain, film, deposit = (
        texels.fbm(**clump_options(level, pattern_scale=s, seed=seed, look=grime))
        for level in DIRT_LEVELS
    )
    return DirtPatterns(
        dirt_base=occlusion * edge_keep * breakup,
        dirt_keep=contact_hold * edge_keep * breakup,
        dirt_settle=dirt_hold * edge_keep * breakup,
        dirt_grunge=dirt_grunge,
        band_shift=band_shift,
        clumps_stain=stain,
        clumps_film=film,
        clumps_deposit=deposit,
    )


@dataclass(frozen=True, eq=False)
class DirtMasks:
    """Of one row block of one story, (R, N) float32: the dirt usage and its bands, the band
    dust may take (``dust_band``), and each level's mask before dust takes its texels."""

    wear_mix: np.ndarray
    usage_dirt: np.ndarray
    bands: tuple[np.ndarray, np.ndarray, np.ndarray]  # DIRT_LEVELS order
    dust_band: np.ndarray
    levels: tuple[np.ndarray, np.ndarray, np.ndarray]  # DIRT_LEVELS order


def masks(used: np.ndarray, p: DirtPatterns, look, *, wear_high, wear_low) -> DirtMasks:
    """Box C's usage bands, broken up by the dirt grunge and the overlay of the edge wear's
    high and low results (``wear_high``, ``wear_low``), and box E's levels."""
    one = np.float32(1.0)
    dirt = look.dirt
    wear_mix = ops.overlay(wear_high, wear_low)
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
    bands = (above[0], above[1] - above[0], above[2] - above[1])
    levels = []
    for level, band in zip(DIRT_LEVELS, bands, strict=True):
        level_look = dirt.level(level)
        scanned = ops.histogram_scan(
            p.dirt_base, position=level_look.scan_level, contrast=level_look.scan_contrast
        )
        cover = np.float32(level_look.cover)
        mask = np.clip(band, 0.0, 1.0) * (cover + (one - cover) * scanned)
        # the deposit settles and needs a surface to rest on; stain and film come with
        # contact too, so steep faces people touch keep them (look.dirt.wall_contact)
        mask *= p.dirt_settle if level == "deposit" else p.dirt_keep
        mask *= np.float32(level_look.amount)
        levels.append(mask)
    return DirtMasks(wear_mix, usage_dirt, bands, one - above[2], tuple(levels))


@dataclass(frozen=True)
class DirtLevel:
    """One dirt level in the layer order (:data:`usdwear.wear.layers.LAYER_ORDER`)."""

    index: int  # into DIRT_LEVELS

    @property
    def name(self) -> str:
        return DIRT_LEVELS[self.index]

    def layer(self, surface: Surface, story: StoryRows) -> None:
        """This level's colour and roughness blended in by its mask, its thickness added;
        grime is a dielectric and opaque (it covers glass)."""
        grime = story.look.materials.grime
        sample = story.patterns.dirt.clump_layers(grime)[self.index].rows()
        cover(surface, sample, story.masks.dirt_levels()[self.index], grime.layer(self.name))


STAIN, FILM, DEPOSIT = (DirtLevel(i) for i in range(len(DIRT_LEVELS)))
