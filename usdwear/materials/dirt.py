"""Dirt in three levels and dust (thesis 3.2.4, 4.1 box D): tints, roughness and thickness.

From the reference: near heavy use the paint is *stained* (never seen clean); further out a
faint *film* barely visible sits on the paint; where almost nobody goes a dark, thick *deposit*.
Dust is the light grey layer of places nobody touches. Masks come from
:mod:`usdwear.wear.masks`; these functions only say what each layer looks like, from its
:class:`usdwear.look.GrimeLayerLook` (colour, swing, roughness, thickness, clump size).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.kernels import noise, seeds
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.look import DEFAULT_LOOK, DIRT_LEVELS, DUST, GrimeLayerLook, GrimeLook
from usdwear.materials.sample import MaterialSample, check_position, tint

__all__ = ["DIRT_LEVELS", "DUST", "ClumpLayer", "clump_options", "dirt", "dust"]

#: smallest relief depth of a layer, metres (a stain has no thickness; relief() divides by it)
MIN_RELIEF_DEPTH = 1e-5


def clump_options(
    kind: str, *, pattern_scale: float, seed: int, look: GrimeLook = DEFAULT_LOOK.materials.grime
) -> dict:
    """Keyword options of :func:`usdwear.kernels.noise.fbm` for the clump noise of ``kind`` (a
    dirt level or ``'dust'``): the one noise a :class:`ClumpLayer` is made from."""
    if kind != DUST and kind not in DIRT_LEVELS:
        raise ValueError(f"dirt level must be one of {DIRT_LEVELS}, got {kind!r}")
    scale = pattern_scale * look.layer(kind).clump_size
    if kind == DUST:
        return {"scale": scale, "seed": seeds.stream(seed, "grime.dust"), "octaves": 2}
    return {"scale": scale, "seed": seeds.stream(seed, f"grime.{kind}"), "octaves": 3}


@dataclass(frozen=True, eq=False)
class ClumpLayer:
    """A dirt level or dust as kept between stories: its clump noise and its look.

    Colour, roughness and height are per-texel functions of the clumps, recomputed row block by
    row block (:meth:`rows`) with the same float32 arithmetic, so they are the same bytes as a
    :class:`MaterialSample` made at once, for a fifth of the memory (one map instead of five).

    Attributes
    ----------
    clumps : (N, N) float32 in [0, 1]
        The fBm of :func:`clump_options` on object-space position.
    kind : str
        ``'stain'``, ``'film'``, ``'deposit'`` or ``'dust'``.
    look : GrimeLayerLook
        What the layer looks like (``GrimeLook.layer(kind)``).
    """

    clumps: np.ndarray
    kind: str
    look: GrimeLayerLook

    def __post_init__(self):
        if self.kind != DUST and self.kind not in DIRT_LEVELS:
            raise ValueError(f"kind must be one of {(*DIRT_LEVELS, DUST)}, got {self.kind!r}")

    @property
    def relief_depth(self) -> float:
        return max(self.look.thickness, MIN_RELIEF_DEPTH)

    def rows(self, rows: slice = slice(None)) -> MaterialSample:
        """The layer's MaterialSample on rows ``rows`` ((R, N[, 3]) float32)."""
        clumps = np.asarray(self.clumps[rows], dtype=np.float32)
        look = self.look
        base = tint(clumps, look.color, look.variation)
        height = np.float32(look.thickness) * (np.float32(0.5) + clumps)
        roughness = np.full(clumps.shape, look.roughness, dtype=np.float32)
        return MaterialSample(base, roughness, height.astype(np.float32), self.relief_depth)

    @property
    def base_color(self) -> np.ndarray:
        return self.rows().base_color

    @property
    def roughness(self) -> np.ndarray:
        return self.rows().roughness

    @property
    def height(self) -> np.ndarray:
        return self.rows().height

    def relief(self) -> np.ndarray:
        return self.rows().relief()


def dirt(
    position: np.ndarray,
    *,
    level: str,
    pattern_scale: float,
    seed: int,
    look: GrimeLook = DEFAULT_LOOK.materials.grime,
    workers: int = DEFAULT_WORKERS,
) -> MaterialSample:
    """One dirt level (``'stain'``, ``'film'`` or ``'deposit'``) on (N, N, 3) metres positions.

    Height is the layer's own thickness (metres, >= 0), clumpy for the deposit. ``workers``:
    noise threads (the result does not depend on it).
    """
    options = clump_options(level, pattern_scale=pattern_scale, seed=seed, look=look)
    position = check_position(position)
    clumps = noise.fbm(position, **options, workers=workers)
    return ClumpLayer(clumps, level, look.layer(level)).rows()


def dust(
    position: np.ndarray,
    *,
    pattern_scale: float,
    seed: int,
    look: GrimeLook = DEFAULT_LOOK.materials.grime,
    workers: int = DEFAULT_WORKERS,
) -> MaterialSample:
    """Dust layer on (N, N, 3) metres positions: light grey, very rough, a fraction of a mm.

    The same :class:`ClumpLayer` the wear stack layers (``usdwear.wear.layers.dust``), made at
    once on whole positions (for looking at the material alone)."""
    position = check_position(position)
    options = clump_options(DUST, pattern_scale=pattern_scale, seed=seed, look=look)
    clumps = noise.fbm(position, **options, workers=workers)
    return ClumpLayer(clumps, DUST, look.layer(DUST)).rows()
