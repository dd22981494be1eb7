"""Dirt in three levels and dust (thesis 3.2.4, 4.1 box D): tints, roughness and thickness.

From the reference: near heavy use the paint is *stained* (never seen clean); further out a
faint *film* barely visible sits on the paint; where almost nobody goes a dark, thick *deposit*.
Dust is the light grey layer of places nobody touches. Masks come from
:mod:`usdwear.wear.masks`; these functions only say what each layer looks like.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.kernels import noise
from usdwear.materials.sample import MaterialSample, check_position, tint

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


def clump_options(kind: str, *, pattern_scale: float, seed: int) -> dict:
    """Keyword options of :func:`usdwear.kernels.noise.fbm` for the clump noise of ``kind`` (a
    dirt level or ``'dust'``): the one noise a :class:`ClumpLayer` is made from."""
    if kind == DUST:
        return {"scale": pattern_scale * CLUMP_SIZE, "seed": seed + 41, "octaves": 2}
    if kind not in DIRT_LEVELS:
        raise ValueError(f"dirt level must be one of {DIRT_LEVELS}, got {kind!r}")
    index = DIRT_LEVELS.index(kind)
    return {"scale": pattern_scale * CLUMP_SIZE, "seed": seed + 31 + index, "octaves": 3}


#: the kind of a :class:`ClumpLayer` that is dust
DUST = "dust"


@dataclass(frozen=True, eq=False)
class ClumpLayer:
    """A dirt level or dust as kept between stories: only its clump noise.

    Colour, roughness and height are per-texel functions of the clumps, recomputed row block by
    row block (:meth:`rows`) with the same float32 arithmetic, so they are the same bytes as a
    :class:`MaterialSample` made at once, for a fifth of the memory (one map instead of five).

    Attributes
    ----------
    clumps : (N, N) float32 in [0, 1]
        The fBm of :func:`clump_options` on object-space position.
    kind : str
        ``'stain'``, ``'film'``, ``'deposit'`` or ``'dust'``.
    """

    clumps: np.ndarray
    kind: str

    def __post_init__(self):
        if self.kind != DUST and self.kind not in DIRT_LEVELS:
            raise ValueError(f"kind must be one of {(*DIRT_LEVELS, DUST)}, got {self.kind!r}")

    @property
    def relief_depth(self) -> float:
        if self.kind == DUST:
            return DUST_THICKNESS
        return max(DIRT_THICKNESS[self.kind], 1e-5)

    def rows(self, rows: slice = slice(None)) -> MaterialSample:
        """The layer's MaterialSample on rows ``rows`` ((R, N[, 3]) float32)."""
        clumps = np.asarray(self.clumps[rows], dtype=np.float32)
        if self.kind == DUST:
            color, variation, rough, thickness = (
                DUST_COLOR,
                DUST_VARIATION,
                DUST_ROUGHNESS,
                DUST_THICKNESS,
            )
        else:
            color, variation = DIRT_COLORS[self.kind], DIRT_VARIATION
            rough, thickness = DIRT_ROUGHNESS[self.kind], DIRT_THICKNESS[self.kind]
        base = tint(clumps, color, variation)
        height = np.float32(thickness) * (np.float32(0.5) + clumps)
        roughness = np.full(clumps.shape, rough, dtype=np.float32)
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


def dirt(position: np.ndarray, *, level: str, pattern_scale: float, seed: int) -> MaterialSample:
    """One dirt level (``'stain'``, ``'film'`` or ``'deposit'``) on (N, N, 3) metres positions.

    Height is the layer's own thickness (metres, >= 0), clumpy for the deposit.
    """
    options = clump_options(level, pattern_scale=pattern_scale, seed=seed)
    position = check_position(position)
    return ClumpLayer(noise.fbm(position, **options), level).rows()


def dust(position: np.ndarray, *, pattern_scale: float, seed: int) -> MaterialSample:
    """Dust layer on (N, N, 3) metres positions: light grey, very rough, a fraction of a mm."""
    position = check_position(position)
    options = clump_options(DUST, pattern_scale=pattern_scale, seed=seed)
    return ClumpLayer(noise.fbm(position, **options), DUST).rows()
