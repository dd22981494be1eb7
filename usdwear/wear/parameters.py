"""The artist's parameters of one mesh's wear (thesis 3.3: only what is needed), and its look."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.errors import UsageInputError
from usdwear.look import DEFAULT_LOOK, Look
from usdwear.materials import UNDER_MATERIALS
from usdwear.materials.sample import ALBEDO_RANGE


@dataclass(frozen=True)
class WearParameters:
    """The artist's parameters of one mesh (thesis 3.3: only what is needed).

    Attributes
    ----------
    under_material : str
        ``'cement'`` or ``'wood'``: what the paint covers and worn paint reveals.
    paint_color : (3,) float
        Linear Rec.709 albedo of the paint, each in [0.02, 0.9].
    stairs : bool
        Extra wear along up-facing convex edges (steps).
    pattern_scale : float
        Material and grunge scale in metres, > 0.
    seed : int
        Pattern seed, >= 0.
    grain_axis : int
        Object-space axis (0 X, 1 Y, 2 Z) the wood grain runs along.
    look : Look
        Every tunable of the filters and materials (:mod:`usdwear.look`).
    bound : tuple of str
        The roles the asset's own material takes (``"finish"``, ``"under"``;
        ``wear:finish`` / ``wear:underMaterial = bound``): the layering puts it in place of
        the paint / the under-material (``under_material`` is then the procedural stand-in
        whose relief the coat's height keeps). In the pattern key, so a bound finish never
        shares a paint finish's entry.
    """

    under_material: str = "cement"
    paint_color: tuple[float, float, float] = (0.42, 0.45, 0.40)
    stairs: bool = False
    pattern_scale: float = 0.25
    seed: int = 0
    grain_axis: int = 0
    look: Look = DEFAULT_LOOK
    bound: tuple[str, ...] = ()

    def __post_init__(self):
        if not set(self.bound) <= {"finish", "under"}:
            raise UsageInputError("bound", self.bound, "roles are 'finish' and 'under'")
        object.__setattr__(self, "bound", tuple(sorted(set(self.bound))))
        if self.under_material not in UNDER_MATERIALS:
            raise UsageInputError(
                "under_material", self.under_material, f"must be one of {sorted(UNDER_MATERIALS)}"
            )
        color = tuple(float(c) for c in self.paint_color)
        if len(color) != 3 or not all(ALBEDO_RANGE[0] <= c <= ALBEDO_RANGE[1] for c in color):
            raise UsageInputError(
                "paint_color", self.paint_color, f"needs 3 components in {list(ALBEDO_RANGE)}"
            )
        object.__setattr__(self, "paint_color", color)
        if not (np.isfinite(self.pattern_scale) and self.pattern_scale > 0):
            raise UsageInputError("pattern_scale", self.pattern_scale, "must be > 0 metres")
        if int(self.seed) != self.seed or self.seed < 0:
            raise UsageInputError("seed", self.seed, "must be an integer >= 0")
        if self.grain_axis not in (0, 1, 2):
            raise UsageInputError("grain_axis", self.grain_axis, "must be 0 (X), 1 (Y) or 2 (Z)")
        if not isinstance(self.look, Look):
            raise UsageInputError(
                "look", type(self.look).__name__, "must be a usdwear.look.Look (Look.from_dict)"
            )
