"""Cement: the default under-material (thesis 3.1.2, fig. 3.6a), procedural and seam-free.

Evaluated on object-space position (metres), so it never tiles and never breaks at UV seams.
Three features, all scaled by ``pattern_scale``: pores (small round pits), aggregate (grains of
slightly different colour standing a little proud) and a low-frequency colour variation. Every
number of the look is a field of :class:`usdwear.look.CementLook`.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import noise, ops, seeds
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.look import DEFAULT_LOOK, CementLook
from usdwear.materials.sample import MaterialSample, check_position, resolved, tint


def cement(
    position: np.ndarray,
    *,
    pattern_scale: float,
    seed: int,
    texel_size: float = 0.0,
    look: CementLook = DEFAULT_LOOK.materials.cement,
    workers: int = DEFAULT_WORKERS,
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
    look : CementLook
        Colours, feature sizes, depths and roughness.
    workers : int
        Noise threads (>= 1); the result does not depend on it.

    Returns
    -------
    MaterialSample with albedo within ~0.2-0.45 linear, roughness ~0.85, height in metres.
    """
    position = check_position(position)
    s = float(pattern_scale)
    pores = 1.0 - ops.smoothstep(
        noise.worley(
            position,
            scale=s * look.pore_size,
            seed=seeds.stream(seed, "cement.pores"),
            workers=workers,
        ),
        0.0,
        look.pore_radius,
    )
    aggregate = noise.worley(
        position,
        scale=s * look.aggregate_size,
        seed=seeds.stream(seed, "cement.aggregate"),
        workers=workers,
    )
    grains = 1.0 - ops.smoothstep(aggregate, *look.aggregate_window)
    variation = noise.fbm(
        position,
        scale=s * look.variation_size,
        seed=seeds.stream(seed, "cement.variation"),
        octaves=3,
        workers=workers,
    )
    grit = noise.fbm(
        position,
        scale=s * look.grit_size,
        seed=seeds.stream(seed, "cement.grit"),
        octaves=2,
        workers=workers,
    )

    base = tint(variation, look.color, look.color_variation)
    grain_tone = np.float32(1.0) + np.float32(look.aggregate_contrast) * (grains - np.float32(0.5))
    # pores catch shadow and grime
    pore_tone = np.float32(1.0) - np.float32(look.pore_darkening) * pores
    base = np.clip(base * (grain_tone * pore_tone)[..., None], 0.02, 0.9).astype(np.float32)

    aggregate_height = look.aggregate_height * resolved(s * look.aggregate_size, texel_size)
    pore_depth = look.pore_depth * resolved(s * look.pore_size, texel_size)
    grit_height = look.grit_height * resolved(s * look.grit_size, texel_size)
    height = (
        np.float32(aggregate_height) * grains
        - np.float32(pore_depth) * pores
        + np.float32(grit_height) * (grit - np.float32(0.5))
    )
    height -= np.float32(0.5 * aggregate_height - 0.5 * pore_depth)  # centre the relief
    roughness = np.float32(look.roughness) + np.float32(look.roughness_variation) * (
        np.float32(2.0) * grit - np.float32(1.0)
    )
    return MaterialSample(
        base_color=base,
        roughness=np.clip(roughness, 0.0, 1.0).astype(np.float32),
        height=height.astype(np.float32),
        relief_depth=look.relief_depth,
    )
