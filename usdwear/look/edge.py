"""The look of edge wear (thesis 4.1, the custom scratch filter):
:mod:`usdwear.wear.layers.edge`."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.look.rules import (
    _AMOUNT,
    _amount,
    _field,
    _LookPart,
    _non_negative,
    _part,
    _positive,
    _Real,
    _weights,
    _window,
)


@dataclass(frozen=True)
class HighWearLook(_LookPart):
    """The high-use metal-edge-wear look (box D): standard grunge, larger, higher level and
    contrast (sharp chips); and the high variation of usage (box A)."""

    #: size of the standard grunge, fraction of pattern_scale
    grunge_size: float = _positive(0.5)
    #: mix of the grunge: blotches (fBm), chips (Worley)
    grunge_mix: tuple[float, float] = _weights(0.65, 0.35)
    #: size of the chips, fraction of grunge_size
    chip_size: float = _positive(0.3)
    #: input window that spreads the mixed grunge over [0, 1]
    grunge_window: tuple[float, float] = _window(0.3, 0.7)
    #: histogram scan of the high look
    level: float = _amount(0.62)
    contrast: float = _amount(0.75)
    #: the high variation of usage starts at this usage ...
    use_start: float = _field(0.35, _Real(0.0, 1.0, open_high=True))
    #: ... and peaks at this value at full usage (below 1, so overlay keeps the filter's shape)
    use_peak: float = _amount(0.8)


@dataclass(frozen=True)
class LowWearLook(_LookPart):
    """The low-use look (box D): grain-following grunge, smaller, lower level and contrast
    (natural fall-off); and the low variation of usage (box A)."""

    #: size of the grain grunge, fraction of pattern_scale
    grunge_size: float = _positive(0.12)
    #: how much longer the grunge is along the wood grain (wood only)
    grain_stretch: float = _positive(6.0)
    #: mix of the grunge: grain noise, under-material relief (box C: paint breaks along pores)
    grunge_mix: tuple[float, float] = _weights(0.55, 0.45)
    #: input window that spreads the mixed grunge over [0, 1]
    grunge_window: tuple[float, float] = _window(0.25, 0.75)
    #: histogram scan of the low look
    level: float = _amount(0.45)
    contrast: float = _amount(0.5)
    #: usage range over which the low variation of usage ramps from 0 to 1
    use_range: tuple[float, float] = _window(0.12, 0.6, _AMOUNT)


@dataclass(frozen=True)
class EdgeWearLook(_LookPart):
    """Worn paint along edges (thesis 4.1 boxes A-D, F; 3.2.3: wear spreads from edges)."""

    #: |up_facing| below the first value is a wall (steep) face, above the second a
    #: floor/ceiling (box B)
    wall_up_range: tuple[float, float] = _window(0.35, 0.7, _AMOUNT)
    #: factor on the AO of wall faces (fades scratches there, box B)
    wall_ao_fade: float = _amount(0.65)
    #: how much of the low-use (grain) grunge walls use instead of the standard one
    wall_pattern_mix: float = _amount(0.7)
    #: blur radius of the convex mask (wear spreads out from edges), fraction of pattern_scale
    spread: float = _non_negative(0.08)
    #: weight of the spread part of the edge mask
    spread_weight: float = _amount(0.6)
    #: how much the under-material's relief adds to curvature (peaks break first, box C)
    relief_to_curvature: float = _non_negative(0.5)
    #: how much the under-material's relief multiplies exposure (pits are sheltered, box C)
    relief_to_exposure: float = _amount(0.35)
    #: grunge never removes more than this fraction of the edge mask
    grunge_floor: float = _amount(0.3)
    high: HighWearLook = _part(HighWearLook)
    low: LowWearLook = _part(LowWearLook)
    #: how much grunge breaks up the usage variations (box A)
    usage_breakup: float = _amount(0.6)
    #: final histogram scan (its window starts above 0, so no usage keeps no wear; box F)
    scan_position: float = _amount(0.55)
    scan_contrast: float = _amount(0.4)
