"""Paint: the coat over the under-material (thesis 3.1.2, fig. 3.6c).

"Paint typically takes the surface quality of what it is covering": the paint's own relief is
only a faint orange peel; its height follows the under-material's, a little levelled (the coat
fills the deepest pores), and it sits ``look.thickness`` above it. Every number of the look is
a field of :class:`usdwear.look.PaintLook`.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import noise, seeds
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.look import DEFAULT_LOOK, PaintLook
from usdwear.materials.sample import ALBEDO_RANGE, MaterialSample, check_position, tint


def paint(
    under: MaterialSample,
    paint_color,
    position: np.ndarray,
    *,
    pattern_scale: float,
    seed: int,
    mean_under_roughness: float | None = None,
    look: PaintLook = DEFAULT_LOOK.materials.paint,
    workers: int = DEFAULT_WORKERS,
) -> MaterialSample:
    """Paint coat of linear RGB ``paint_color`` over ``under`` (each component clamped to albedo).

    Returns a MaterialSample whose height is measured from the same nominal surface as
    ``under`` (so ``paint.height - under.height`` is the coat thickness, >= 0).
    The coat's roughness follows ``under.roughness`` around its mean; pass the mean of the
    whole map as ``mean_under_roughness`` when ``under`` and ``position`` are a row block.
    ``look`` gives thickness, relief, colour variation and roughness; ``workers`` the noise
    threads (the result does not depend on it).
    """
    position = check_position(position)
    color = np.clip(np.asarray(paint_color, dtype=np.float32).reshape(3), *ALBEDO_RANGE)
    s = float(pattern_scale)
    variation = noise.fbm(
        position,
        scale=s * look.variation_size,
        seed=seeds.stream(seed, "paint.variation"),
        octaves=2,
        workers=workers,
    )
    peel = noise.fbm(
        position,
        scale=s * look.orange_peel_size,
        seed=seeds.stream(seed, "paint.orange_peel"),
        octaves=2,
        workers=workers,
    )
    roller = noise.fbm(
        position,
        scale=s * look.roller_size,
        seed=seeds.stream(seed, "paint.roller"),
        octaves=2,
        workers=workers,
    )
    mix = np.float32(look.roller_mix)
    variation = (np.float32(1.0) - mix) * variation + mix * roller
    del roller
    base = tint(variation, color, look.color_variation)
    # the coat levels the relief it covers: it keeps relief_kept of it and fills the rest up to
    # the relief's nominal peak (relief() = 1), so grains show through as a faint texture and
    # the coat is thickest in the pores; a grain above that peak is still covered by a film
    kept = np.float32(look.relief_kept)
    peak = np.float32(0.5 * under.relief_depth)
    height = under.height * kept + (np.float32(1.0) - kept) * peak
    height += np.float32(look.orange_peel_depth) * (peel - np.float32(0.5))
    height = np.maximum(height + np.float32(look.thickness), under.height + np.float32(1e-6))
    if mean_under_roughness is not None:
        mean_under = np.float32(mean_under_roughness)
    else:
        mean_under = np.float32(under.roughness.mean()) if under.roughness.size else np.float32(0)
    roughness = np.float32(look.roughness) + np.float32(look.roughness_kept) * (
        under.roughness - mean_under
    )
    # uneven coat, uneven sheen: where the roller laid more paint it dried glossier
    roughness -= np.float32(look.roughness_variation) * (np.float32(2.0) * variation - 1)
    return MaterialSample(
        base_color=base,
        roughness=np.clip(roughness, 0.0, 1.0).astype(np.float32),
        height=height.astype(np.float32),
        relief_depth=under.relief_depth,
    )
