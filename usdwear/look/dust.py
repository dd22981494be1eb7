"""Where dust gathers (thesis 3.2.2, 3.2.4): :mod:`usdwear.wear.layers.dust`. What dust looks
like (colour, roughness, thickness, clumps) is ``look.materials.grime.dust``
(:class:`usdwear.look.materials.GrimeLayerLook`)."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.look.rules import (
    _AMOUNT,
    _UP,
    _amount,
    _LookPart,
    _positive,
    _window,
)


@dataclass(frozen=True)
class DustLook(_LookPart):
    """Dust (3.2.2): usage near zero, up-facing, gathered where it is sheltered, noisy.

    Two phases (Hsu and Wong, as the thesis reads them): a "normal" amount every resting
    surface collects, then what sheltered places keep because nothing scrapes or blows it
    off: "ambient occlusion isolates where the dust would accumulate and stick the most", so
    dust gathers against walls and in corners (low AO) more than on open floor.
    """

    #: up_facing range for dust (flatter than for dirt: dust slides off sooner)
    up_range: tuple[float, float] = _window(0.55, 0.85, _UP)
    #: the normal amount an open, up-facing surface holds, as a fraction of a corner's
    open_floor: float = _amount(0.45)
    #: occlusion (1 - AO) at which sheltering starts adding dust, and where it is full
    shelter_range: tuple[float, float] = _window(0.04, 0.3, _AMOUNT)
    #: size of the dust noise, fraction of pattern_scale, and its input window (a gentle
    #: variation: a film, not clouds)
    noise_size: float = _positive(0.3)
    noise_range: tuple[float, float] = _window(-0.5, 1.2)
    #: strength of the dust mask (dust greys the paint; it never hides it)
    amount: float = _amount(0.6)
