"""How the baked maps read as exposure and edges, and the slope blur of the usage map (thesis
4.1 box A): the look fields every layer shares."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.look.rules import (
    _AMOUNT,
    _count,
    _field,
    _LookPart,
    _non_negative,
    _positive,
    _Real,
    _window,
)


@dataclass(frozen=True)
class SurfaceLook(_LookPart):
    """How baked AO and curvature read as exposure and edges (every filter shares these)."""

    #: AO at or below the first value counts as sheltered (no impact wear, no dust), at or above
    #: the second as fully exposed (thesis 4.1 box B; 3.2.2 for dust)
    exposure_ao_range: tuple[float, float] = _window(0.45, 0.95, _AMOUNT)
    #: curvature at which a convex edge counts fully (edge wear boxes A/C; dirt avoids edges)
    curvature_full: float = _field(0.5, _Real(0.0, 1.0, open_low=True))


@dataclass(frozen=True)
class UsageLook(_LookPart):
    """Slope blur of the usage map (thesis 4.1 box A): usage smears along a grunge."""

    #: slope blur distance, fraction of pattern_scale (converted to texels per mesh)
    slope_distance: float = _non_negative(0.06)
    #: samples of the slope blur along the grunge's gradient
    slope_samples: int = _count(3)
    #: size of the grunge that drives the slope blur, fraction of pattern_scale
    slope_grunge_size: float = _positive(0.4)
