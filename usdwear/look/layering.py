"""How the layers stack into the channels: the coat's lip, polish, micro-occlusion and the
normal map (:mod:`usdwear.wear.stack`, :mod:`usdwear.wear.relief`)."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.look.rules import (
    _AMOUNT,
    _amount,
    _field,
    _LookPart,
    _non_negative,
    _Real,
    _window,
)


@dataclass(frozen=True)
class LayerLook(_LookPart):
    """Layering into PBR channels (4.1 box D) and the relief of the normal map."""

    #: how much the micro relief's cavities darken the baked AO (0 = baked AO only)
    micro_occlusion: float = _amount(0.25)
    #: width (Gaussian sigma) in metres the combined height is filtered with before it becomes
    #: the normal map; never below :data:`usdwear.wear.relief.MIN_FILTER_TEXELS` texels, so
    #: detail finer than two texels is removed instead of aliasing into texel noise
    relief_filter: float = _non_negative(0.001)
    #: how much the normal map exaggerates the filtered relief (a height intensity, as in any
    #: texturing tool: real chips are a tenth of a millimetre, a render sees them as a rim)
    normal_strength: float = _field(4.0, _Real(0.0, 50.0))
    #: height of the lip a chipped paint edge lifts into, metres (the rim a worn-through patch
    #: shows in a close-up, on top of the coat's own step)
    chip_rim: float = _non_negative(0.00006)
    #: how much walking polishes the flats it abrades: a fraction the roughness of the exposed
    #: under-material and of stained paint goes down in the busiest lanes (a walked stair gets
    #: a sheen)
    polish: float = _amount(0.3)
    #: usage (slope-blurred) where polish starts and where it is full
    polish_range: tuple[float, float] = _window(0.55, 1.0, _AMOUNT)
