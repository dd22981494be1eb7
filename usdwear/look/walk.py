"""The look of walked surfaces and stairs (thesis 3.2.4, 4.1 box E):
:mod:`usdwear.wear.layers.walk`."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.look.rules import (
    _AMOUNT,
    _UP,
    _amount,
    _LookPart,
    _non_negative,
    _part,
    _positive,
    _weights,
    _window,
)


@dataclass(frozen=True)
class RubLook(_LookPart):
    """Contact on steep faces: hands, shoulders, bags and shoe tips rub walls, doors, risers
    and cabinet sides where use is high. Where feet abrade floors, contact burnishes and scuffs:
    mostly a sheen (lower roughness) in patches, rubbed through to the under-material only
    where the rubbing peaks, and dirt from hands (``look.dirt.wall_contact``) comes with it."""

    #: usage (slope-blurred) at which rubbing starts and where it is full
    use_range: tuple[float, float] = _window(0.15, 0.9, _AMOUNT)
    #: size of the rub patches (fBm), fraction of pattern_scale
    grunge_size: float = _positive(0.35)
    #: input window that spreads the rub patches over [0, 1]
    grunge_window: tuple[float, float] = _window(0.3, 0.75)
    #: how far the patches push the rub threshold (as the walk's grunge_depth)
    grunge_depth: float = _non_negative(0.9)
    #: soft threshold of the rubbing (input window on use minus the patches' push)
    scan: tuple[float, float] = _window(0.0, 0.7)
    #: how far the walk grunge (chips and grain) pushes the rub-through threshold: the coat
    #: wears through only where rubbing is strong and the grunge peaks, in chips
    through_depth: float = _non_negative(0.9)
    #: soft threshold of the rub-through (input window on the rubbed mask minus that push)
    through_scan: tuple[float, float] = _window(0.3, 0.45)


@dataclass(frozen=True)
class WalkLook(_LookPart):
    """Walked surfaces (3.2.4: "worn off paint stay tight to the high amount of use"): feet
    abrade up-facing floors and treads too, not only edges."""

    #: up_facing range that makes a walked floor or tread
    up_range: tuple[float, float] = _window(0.5, 0.8, _UP)
    #: usage (slope-blurred) at which abrasion starts and where it is full
    use_range: tuple[float, float] = _window(0.3, 0.95, _AMOUNT)
    #: how far grunge pushes the abrasion threshold: at full use only the deepest grunge valleys
    #: keep paint, near the lane's border only grunge peaks wear through
    grunge_depth: float = _non_negative(1.8)
    #: mix of the walk grunge: large blotches/chips, grain-following specks, under-material relief
    grunge_mix: tuple[float, float, float] = _weights(0.6, 0.25, 0.15)
    #: input window that spreads the mixed walk grunge over [0, 1]
    grunge_window: tuple[float, float] = _window(0.4, 0.88)
    #: curvature boost: convex edges (nosings) inside a lane wear this much sooner
    edge_boost: float = _non_negative(2.5)
    #: soft threshold of the abrasion (input window on use minus grunge push)
    scan: tuple[float, float] = _window(0.05, 0.3)
    #: contact on steep faces (burnish, scuffs, rub-through)
    rub: RubLook = _part(RubLook)


@dataclass(frozen=True)
class StairsLook(_LookPart):
    """The stairs switch (box E): extra wear on up-facing convex edges, own pattern, settings
    near the low look."""

    #: up_facing and curvature ranges that make a step edge
    up_range: tuple[float, float] = _window(0.5, 0.8, _UP)
    curvature_range: tuple[float, float] = _window(0.05, 0.35, _UP)
    #: size of the stairs grunge, fraction of pattern_scale, and its input window
    grunge_size: float = _positive(0.25)
    grunge_window: tuple[float, float] = _window(0.3, 0.7)
    #: grunge never removes more than this fraction of the step-edge mask
    grunge_floor: float = _amount(0.3)
    #: histogram scan of the stairs look
    level: float = _amount(0.55)
    contrast: float = _amount(0.5)
