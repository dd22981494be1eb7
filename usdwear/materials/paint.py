"""Paint: the coat over the under-material (thesis 3.1.2, fig. 3.6c).

"Paint typically takes the surface quality of what it is covering": the paint's own relief is
only a faint orange peel; its height follows the under-material's, a little levelled (the coat
fills the deepest pores), and it sits ``PAINT_THICKNESS`` above it.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import noise
from usdwear.materials.sample import ALBEDO_RANGE, MaterialSample, check_position, tint

#: fraction of the under-material's relief that shows through the coat
RELIEF_KEPT = 0.75
#: coat thickness in metres (what a worn-through edge steps down by)
PAINT_THICKNESS = 0.0001
#: orange-peel relief in metres and its size as a fraction of pattern_scale
ORANGE_PEEL_DEPTH = 0.00002
ORANGE_PEEL_SIZE = 0.02
#: relative colour variation of the coat (brush/roller unevenness)
COLOR_VARIATION = 0.04
VARIATION_SIZE = 0.8
#: satin paint
ROUGHNESS = 0.45
#: how much of the under-material's roughness variation shows through
ROUGHNESS_KEPT = 0.25


def paint(
    under: MaterialSample,
    paint_color,
    position: np.ndarray,
    *,
    pattern_scale: float,
    seed: int,
    mean_under_roughness: float | None = None,
) -> MaterialSample:
    """Paint coat of linear RGB ``paint_color`` over ``under`` (each component clamped to albedo).

    Returns a MaterialSample whose height is measured from the same nominal surface as
    ``under`` (so ``paint.height - under.height`` is the coat thickness, >= 0).
    The coat's roughness follows ``under.roughness`` around its mean; pass the mean of the
    whole map as ``mean_under_roughness`` when ``under`` and ``position`` are a row block.
    """
    position = check_position(position)
    color = np.clip(np.asarray(paint_color, dtype=np.float32).reshape(3), *ALBEDO_RANGE)
    s = float(pattern_scale)
    variation = noise.fbm(position, scale=s * VARIATION_SIZE, seed=seed + 21, octaves=2)
    peel = noise.fbm(position, scale=s * ORANGE_PEEL_SIZE, seed=seed + 22, octaves=2)
    base = tint(variation, color, COLOR_VARIATION)
    height = under.height * np.float32(RELIEF_KEPT) + np.float32(ORANGE_PEEL_DEPTH) * (
        peel - np.float32(0.5)
    )
    # never below the under-surface: the coat covers it
    height = np.maximum(height + np.float32(PAINT_THICKNESS), under.height + np.float32(1e-6))
    if mean_under_roughness is not None:
        mean_under = np.float32(mean_under_roughness)
    else:
        mean_under = np.float32(under.roughness.mean()) if under.roughness.size else np.float32(0)
    roughness = np.float32(ROUGHNESS) + np.float32(ROUGHNESS_KEPT) * (under.roughness - mean_under)
    return MaterialSample(
        base_color=base,
        roughness=np.clip(roughness, 0.0, 1.0).astype(np.float32),
        height=height.astype(np.float32),
        relief_depth=under.relief_depth,
    )
