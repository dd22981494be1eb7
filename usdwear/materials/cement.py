"""Cement: the default under-material (thesis 3.1.2, fig. 3.6a), procedural and seam-free.

Evaluated on object-space position (metres), so it never tiles and never breaks at UV seams.
Three features, all scaled by ``pattern_scale``: pores (small round pits), aggregate (grains of
slightly different colour standing a little proud) and a low-frequency colour variation.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import noise, ops
from usdwear.materials.sample import MaterialSample, check_position, resolved, tint

#: mean linear albedo of grey cement
CEMENT_COLOR = (0.34, 0.33, 0.31)
#: relative colour swing of the large-scale variation and of the aggregate grains
COLOR_VARIATION = 0.18
AGGREGATE_CONTRAST = 0.12
#: feature sizes as fractions of pattern_scale
PORE_SIZE = 0.03
AGGREGATE_SIZE = 0.08
VARIATION_SIZE = 1.5
GRIT_SIZE = 0.012
#: depths in metres
PORE_DEPTH = 0.0004
AGGREGATE_HEIGHT = 0.0003
GRIT_HEIGHT = 0.00015
#: F1 distance (unitless, 0..1) below which a pore is open
PORE_RADIUS = 0.28
ROUGHNESS = 0.88
ROUGHNESS_VARIATION = 0.06
#: typical peak-to-valley relief (what relief() normalises by)
RELIEF_DEPTH = PORE_DEPTH + AGGREGATE_HEIGHT


def cement(
    position: np.ndarray, *, pattern_scale: float, seed: int, texel_size: float = 0.0
) -> MaterialSample:
    """Painted-cement under-material.

    Parameters
    ----------
    position : (N, N, 3) float32
        Object-space position in metres (``BakedMaps.position``).
    pattern_scale : float
        Material scale in metres (``wear:patternScale``).
    seed : int
    texel_size : float
        Metres per texel of the map (0 = unknown): relief features too fine for it fade out
        (:func:`usdwear.materials.sample.resolved`) instead of aliasing.

    Returns
    -------
    MaterialSample with albedo within ~0.2-0.45 linear, roughness ~0.85, height in metres.
    """
    position = check_position(position)
    s = float(pattern_scale)
    pores = 1.0 - ops.smoothstep(
        noise.worley(position, scale=s * PORE_SIZE, seed=seed), 0.0, PORE_RADIUS
    )
    aggregate = noise.worley(position, scale=s * AGGREGATE_SIZE, seed=seed + 1)
    grains = 1.0 - ops.smoothstep(aggregate, 0.2, 0.7)
    variation = noise.fbm(position, scale=s * VARIATION_SIZE, seed=seed + 2, octaves=3)
    grit = noise.fbm(position, scale=s * GRIT_SIZE, seed=seed + 3, octaves=2)

    base = tint(variation, CEMENT_COLOR, COLOR_VARIATION)
    grain_tone = np.float32(1.0) + np.float32(AGGREGATE_CONTRAST) * (grains - np.float32(0.5))
    pore_tone = np.float32(1.0) - np.float32(0.35) * pores  # pores catch shadow and grime
    base = np.clip(base * (grain_tone * pore_tone)[..., None], 0.02, 0.9).astype(np.float32)

    aggregate_height = AGGREGATE_HEIGHT * resolved(s * AGGREGATE_SIZE, texel_size)
    pore_depth = PORE_DEPTH * resolved(s * PORE_SIZE, texel_size)
    grit_height = GRIT_HEIGHT * resolved(s * GRIT_SIZE, texel_size)
    height = (
        np.float32(aggregate_height) * grains
        - np.float32(pore_depth) * pores
        + np.float32(grit_height) * (grit - np.float32(0.5))
    )
    height -= np.float32(0.5 * aggregate_height - 0.5 * pore_depth)  # centre the relief
    roughness = np.float32(ROUGHNESS) + np.float32(ROUGHNESS_VARIATION) * (
        np.float32(2.0) * grit - np.float32(1.0)
    )
    return MaterialSample(
        base_color=base,
        roughness=np.clip(roughness, 0.0, 1.0).astype(np.float32),
        height=height.astype(np.float32),
        relief_depth=RELIEF_DEPTH,
    )
