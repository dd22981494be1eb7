"""The imperfection masks of one mesh in one story (thesis 3.2, 4.1): what
:func:`usdwear.wear.stack.story_masks` gives, each wear layer's masks (:mod:`usdwear.wear.layers`)
gathered in one typed value; and the usage check every story phase starts with.

All masks are (N, N) float32 in [0, 1], row 0 = top, like the maps.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from usdwear.errors import UsageInputError


@dataclass(frozen=True, eq=False)
class WearMasks:
    """The imperfection masks of one mesh in one story; each (N, N) float32 in [0, 1].

    Attributes
    ----------
    usage : slope-blurred usage the masks were derived from.
    edge_wear_high, edge_wear_low : the high- and low-use wear results (box G outputs).
    stairs_wear : extra step-edge wear (zero when the stairs switch is off).
    edge_wear : combined, histogram-scanned: where paint is worn through.
    dirt_stain, dirt_film, dirt_deposit : the three dirt levels, heavy to low use.
    dust : dust; never non-zero on a texel where any dirt level is.
    scratches : scratch grooves (2.1.1): raise roughness, groove the relief, cut the paint
        where strong (already in ``edge_wear`` there).
    polish : where walking polishes the flats it abrades (lowers roughness).
    extras : further named (N, N) intermediates for the debug view.
    """

    usage: np.ndarray
    edge_wear_high: np.ndarray
    edge_wear_low: np.ndarray
    stairs_wear: np.ndarray
    edge_wear: np.ndarray
    dirt_stain: np.ndarray
    dirt_film: np.ndarray
    dirt_deposit: np.ndarray
    dust: np.ndarray
    scratches: np.ndarray
    polish: np.ndarray
    extras: dict = field(default_factory=dict)

    def dirt_levels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The dirt levels' masks in :data:`usdwear.look.DIRT_LEVELS` order."""
        return (self.dirt_stain, self.dirt_film, self.dirt_deposit)


def check_usage(usage: np.ndarray, n: int) -> np.ndarray:
    """(N, N) float32 usage clipped to [0, 1]; :class:`UsageInputError` if it is not (n, n)
    or not finite."""
    usage = np.asarray(usage, dtype=np.float32)
    if usage.shape != (n, n):
        raise UsageInputError("usage", usage.shape, f"must be ({n}, {n}) like the baked maps")
    if not np.isfinite(usage).all():
        raise UsageInputError("usage", "non-finite values", "must be finite")
    return np.clip(usage, 0.0, 1.0)


def debug_layers(masks: WearMasks, patterns=None) -> dict[str, np.ndarray]:
    """Every mask and intermediate by name: ``{name: (N, N) float32 in [0, 1]}``.

    Pass ``patterns`` to include the story-independent intermediates (``pattern_*``) too.
    Names are stable identifiers, safe as file names.
    """
    out = {}
    for f in fields(masks):
        if f.name == "extras":
            continue
        out[f.name] = getattr(masks, f.name)
    for name, value in masks.extras.items():
        out[name] = value
    if patterns is not None:
        out.update(patterns.debug_layers())
    return {name: np.clip(np.asarray(v, np.float32), 0.0, 1.0) for name, v in out.items()}
