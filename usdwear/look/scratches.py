"""The look of scratches (thesis 2.1.1): :mod:`usdwear.wear.layers.scratches`."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.look.rules import (
    _AMOUNT,
    _UP,
    _amount,
    _field,
    _LookPart,
    _non_negative,
    _positive,
    _Real,
    _window,
)


@dataclass(frozen=True)
class ScratchLook(_LookPart):
    """Scratches (2.1.1): fine grooves cut by use. They raise the roughness ("increasing their
    facet distribution value"), groove the normal map and, where deep, cut through the paint
    to the under-material. They run along the direction of use: on the treads of a flight (a
    mesh with the stairs switch whose up-facing texels climb), along the walking direction,
    perpendicular to the nosings; elsewhere in a few random directions. Heavy use only."""

    #: distance between neighbouring scratch lines across their direction, fraction of
    #: pattern_scale
    spacing: float = _positive(0.09)
    #: how many times longer than wide a scratch is (stretch of its noise along it)
    length: float = _positive(14.0)
    #: width of a groove, fraction of ``spacing``; a groove narrower than two texels is widened
    #: to two and made shallower by as much (prefiltered, never aliased)
    width: float = _field(0.12, _Real(0.0, 1.0, open_low=True))
    #: size of the patches scratches come in, fraction of pattern_scale, and the window of that
    #: noise that keeps them (scratches come and go along their length)
    patch_size: float = _positive(0.35)
    patch_window: tuple[float, float] = _window(0.42, 0.62)
    #: usage (slope-blurred) where scratches start and where they are full
    use_range: tuple[float, float] = _window(0.4, 1.0, _AMOUNT)
    #: up_facing range of the flats that get them fully (walked, wiped, things put down) ...
    up_range: tuple[float, float] = _window(0.5, 0.8, _UP)
    #: ... and how much steep faces get (keys, bags and shoes on doors, risers, kick plates)
    wall_amount: float = _amount(0.35)
    #: groove depth at full strength, metres
    depth: float = _non_negative(0.00012)
    #: scratch strength range over which a groove cuts through the paint (worn through)
    cut_range: tuple[float, float] = _window(0.35, 0.75, _AMOUNT)
    #: how much a full scratch raises the roughness
    roughness: float = _amount(0.22)
    #: rise over run of a mesh's up-facing texels above which they are a flight whose scratches
    #: follow its climb; below it (floors, counters, landings) they run in random directions
    climb_slope: float = _positive(0.2)
    #: angle in degrees between the two scratch directions either side of the walking direction
    climb_spread: float = _field(12.0, _Real(0.0, 90.0))
