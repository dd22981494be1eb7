"""Dirt in three levels and dust (thesis 3.2.4, 4.1 box D): tints, roughness and thickness.

From the reference: near heavy use the paint is *stained* (never seen clean); further out a
faint *film* barely visible sits on the paint; where almost nobody goes a dark, thick *deposit*.
Dust is the light grey layer of places nobody touches. Masks come from
:mod:`usdwear.wear.masks`; these functions only say what each layer looks like.
"""

from __future__ import annotations

import numpy as np

from usdwear.materials.sample import MaterialSample, check_position, tint
from usdwear.wear import noise

#: dirt levels from heavy use to low use
DIRT_LEVELS = ("stain", "film", "deposit")
#: linear albedo of each level (dark browns) and of dust (light grey)
DIRT_COLORS = {
    "stain": (0.16, 0.13, 0.095),
    "film": (0.15, 0.13, 0.10),
    "deposit": (0.055, 0.045, 0.032),
}
#: light grey-beige
DUST_COLOR = (0.52, 0.48, 0.42)
#: relative colour swing of each layer
DIRT_VARIATION = 0.12
DUST_VARIATION = 0.06
DIRT_ROUGHNESS = {"stain": 0.7, "film": 0.75, "deposit": 0.8}
DUST_ROUGHNESS = 0.92
#: layer thickness in metres (a stain is in the paint, a deposit sits on top)
DIRT_THICKNESS = {"stain": 0.0, "film": 0.00002, "deposit": 0.0004}
DUST_THICKNESS = 0.00008
#: clump size as a fraction of pattern_scale
CLUMP_SIZE = 0.05


def dirt(position: np.ndarray, *, level: str, pattern_scale: float, seed: int) -> MaterialSample:
    """One dirt level (``'stain'``, ``'film'`` or ``'deposit'``) on (N, N, 3) metres positions.

    Height is the layer's own thickness (metres, >= 0), clumpy for the deposit.
    """
    if level not in DIRT_LEVELS:
        raise ValueError(f"dirt level must be one of {DIRT_LEVELS}, got {level!r}")
    position = check_position(position)
    index = DIRT_LEVELS.index(level)
    clumps = noise.fbm(
        position, scale=pattern_scale * CLUMP_SIZE, seed=seed + 31 + index, octaves=3
    )
    base = tint(clumps, DIRT_COLORS[level], DIRT_VARIATION)
    height = np.float32(DIRT_THICKNESS[level]) * (np.float32(0.5) + clumps)
    roughness = np.full(position.shape[:2], DIRT_ROUGHNESS[level], dtype=np.float32)
    return MaterialSample(
        base, roughness, height.astype(np.float32), relief_depth=max(DIRT_THICKNESS[level], 1e-5)
    )


def dust(position: np.ndarray, *, pattern_scale: float, seed: int) -> MaterialSample:
    """Dust layer on (N, N, 3) metres positions: light grey, very rough, a fraction of a mm."""
    position = check_position(position)
    clumps = noise.fbm(position, scale=pattern_scale * CLUMP_SIZE, seed=seed + 41, octaves=2)
    base = tint(clumps, DUST_COLOR, DUST_VARIATION)
    height = np.float32(DUST_THICKNESS) * (np.float32(0.5) + clumps)
    roughness = np.full(position.shape[:2], DUST_ROUGHNESS, dtype=np.float32)
    return MaterialSample(base, roughness, height.astype(np.float32), relief_depth=DUST_THICKNESS)
