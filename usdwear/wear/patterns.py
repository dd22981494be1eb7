"""The story-independent patterns of one mesh (thesis 3.2, 4.1), as kept between stories.

A :class:`PatternCache` holds each wear layer's maps (:mod:`usdwear.wear.layers`: its
``patterns`` part), the two materials and the slope warp of the usage map. It is made once per
mesh, parameters and look by :func:`usdwear.wear.stack.precompute_patterns` and kept on disk
by :mod:`usdwear.cache.patterns`; usage enters only in the story phase
(:func:`usdwear.wear.stack.story_masks`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.errors import UsageInputError
from usdwear.kernels import ops
from usdwear.look import Look
from usdwear.materials import MaterialSample
from usdwear.wear.layers.dirt import DirtPatterns
from usdwear.wear.layers.dust import DustPatterns
from usdwear.wear.layers.edge import EdgePatterns
from usdwear.wear.layers.scratches import ScratchPatterns
from usdwear.wear.layers.walk import WalkPatterns
from usdwear.wear.parameters import WearParameters

#: storage dtype of material colour and roughness in a PatternCache: float16 keeps ~3 decimal
#: digits in [0, 1], far finer than the 8-bit textures they end up in, for half the bytes
MATERIAL_STORAGE_DTYPE = np.float16


class PatternMismatchError(UsageInputError):
    """A :class:`PatternCache` was built for other maps, parameters or look."""


@dataclass(frozen=True, eq=False)
class PatternCache:
    """Story-independent arrays of one mesh for one :class:`WearParameters` (see module doc).

    ``under`` and ``paint``: the materials, colour and roughness stored as
    :data:`MATERIAL_STORAGE_DTYPE`; ``edge``, ``walk``, ``scratches``, ``dirt``, ``dust``:
    each layer's maps (float32). ``look`` is the look the arrays were made with; the story
    phase reads its remaining numbers from it.
    """

    key: tuple
    resolution: int
    look: Look
    under: MaterialSample
    paint: MaterialSample
    usage_warp: ops.SlopeWarp
    edge: EdgePatterns
    walk: WalkPatterns
    scratches: ScratchPatterns
    dirt: DirtPatterns
    dust: DustPatterns

    def layer_maps(self):
        """Every layer's maps, in layer order."""
        return (self.edge, self.walk, self.scratches, self.dirt, self.dust)

    def debug_layers(self) -> dict[str, np.ndarray]:
        """Every (N, N) intermediate by name (prefixed ``pattern_``)."""
        out = {}
        for maps in self.layer_maps():
            out.update(maps.debug_maps())
        out["pattern_under_relief"] = self.under.rows().relief()
        return out


def patterns_key(maps: BakedMaps, params: WearParameters) -> tuple:
    """What a :class:`PatternCache` is built from besides the maps' arrays: the resolution,
    the parameters the patterns read and the sha256 digest of the look (every field)."""
    return (
        maps.resolution,
        params.under_material,
        params.paint_color,
        float(params.pattern_scale),
        int(params.seed),
        bool(params.stairs),  # the scratches of a flight follow its climb
        int(params.grain_axis),
        params.look.digest(),
        params.bound,
    )


def check_patterns(patterns: PatternCache, maps: BakedMaps, params: WearParameters) -> None:
    """:class:`PatternMismatchError` unless ``patterns`` were built for these maps and
    parameters (and their look)."""
    expected = patterns_key(maps, params)
    if patterns.key != expected:
        raise PatternMismatchError(
            "patterns",
            patterns.key,
            f"were built for other maps/parameters/look; expected {expected}: "
            "call precompute_patterns(maps, params)",
        )
