"""Dust (thesis 3.2.2, 3.2.4): where nobody goes. Look fields: ``look.dust``
(:mod:`usdwear.look.dust`); what dust looks like (colour, roughness, thickness, clumps):
``look.materials.grime.dust``.

- *patterns*: dust before usage: up-facing, a normal amount on open floor (``open_floor``)
  rising to the full amount where sheltered (low AO: against walls, in corners, where nothing
  scrapes it off), broken up by a noise; and its clump noise.
- *masks*: the band of usage below the lowest dirt level (:mod:`.dirt`) times the dust base;
  "one or the other" with dirt (3.2.4): on every texel only the stronger of dust and dirt stays.
- *layer*: the top of the stack: dust's colour and roughness blended in, its thickness added;
  it flattens the asset's own normal map and, like grime, is a dielectric and opaque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.kernels import ops, seeds
from usdwear.look import DUST
from usdwear.look.materials import GrimeLook
from usdwear.materials.dirt import ClumpLayer, clump_options
from usdwear.wear.layers.base import (
    FLAT,
    LayerMaps,
    PatternBlock,
    StoryRows,
    Surface,
    blend,
    cover,
    map_field,
)


@dataclass(frozen=True, eq=False)
class DustPatterns(LayerMaps):
    """Story-independent dust, (N, N) float32 in [0, 1]."""

    dust_base: np.ndarray = map_field()
    clumps: np.ndarray = map_field(debug=False)

    def clump_layer(self, grime: GrimeLook) -> ClumpLayer:
        """Dust's material."""
        return ClumpLayer(self.clumps, DUST, grime.layer(DUST))


def patterns(block: PatternBlock) -> DustPatterns:
    """Dust before usage (3.2.2) on one row block: up-facing, more where sheltered, noisy."""
    look = block.look
    dust = look.dust
    one = np.float32(1.0)
    s, seed = block.pattern_scale, block.seed
    dust_noise = ops.levels(
        block.texels.fbm(
            scale=s * dust.noise_size, seed=seeds.stream(seed, "dust.noise"), octaves=3
        ),
        in_low=dust.noise_range[0],
        in_high=dust.noise_range[1],
    )
    sheltered = ops.smoothstep(one - block.ao, *dust.shelter_range)
    open_floor = np.float32(dust.open_floor)
    gathered = open_floor + (one - open_floor) * sheltered
    dust_base = ops.smoothstep(block.up, *dust.up_range) * gathered * dust_noise
    dust_base *= np.float32(dust.amount)
    options = clump_options(DUST, pattern_scale=s, seed=seed, look=look.materials.grime)
    return DustPatterns(dust_base, block.texels.fbm(**options))


@dataclass(frozen=True, eq=False)
class DustMasks:
    """Of one row block of one story: the dust wanted before dirt is asked, the dust kept,
    and the dirt levels with dust's texels taken out (DIRT_LEVELS order), (R, N) float32."""

    wanted: np.ndarray
    dust: np.ndarray
    dirt_levels: tuple[np.ndarray, np.ndarray, np.ndarray]


def masks(p: DustPatterns, *, dust_band: np.ndarray, dirt_levels) -> DustMasks:
    """3.2.4 "one or the other": the stronger of dust and dirt takes the texel."""
    wanted = dust_band * p.dust_base
    stain, film, deposit = dirt_levels
    dirt_any = np.maximum(np.maximum(stain, film), deposit)
    dust_wins = wanted > dirt_any
    zero = np.float32(0.0)
    kept = tuple(np.where(dust_wins, zero, level) for level in dirt_levels)
    return DustMasks(wanted, np.where(dust_wins, wanted, zero), kept)


def layer(surface: Surface, story: StoryRows) -> None:
    """Dust over everything below it."""
    mask = story.masks.dust
    if surface.artist_normal is not None:
        blend(surface.artist_normal, FLAT, mask)  # dust hides the asset's own relief
    grime = story.look.materials.grime
    cover(surface, story.patterns.dust.clump_layer(grime).rows(), mask, grime.layer(DUST))
