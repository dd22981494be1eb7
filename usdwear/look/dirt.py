"""Where the three dirt levels lie (thesis 3.2.1, 4.1 the custom dirt filter):
:mod:`usdwear.wear.layers.dirt`. What each level looks like (colour, roughness, thickness,
clumps) is ``look.materials.grime.<level>`` (:class:`usdwear.look.materials.GrimeLayerLook`)."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.errors import UsageInputError
from usdwear.look.rules import (
    _UP,
    DIRT_LEVELS,
    _amount,
    _field,
    _LookPart,
    _non_negative,
    _part,
    _positive,
    _Real,
    _window,
)


@dataclass(frozen=True)
class DirtLevelLook(_LookPart):
    """One dirt level's mask (4.1 boxes C, E)."""

    #: usage at or above which dirt is this level (below the deposit's: dust country)
    threshold: float = _amount()
    #: histogram scan (level, contrast) of the dirt base for this level
    scan_level: float = _amount()
    scan_contrast: float = _amount()
    #: fraction laid over the whole band regardless of occlusion (3.2.4: the stain covers the
    #: used area, "the original clean paint is never fully seen"; a film sits on the paint at
    #: medium use; the deposit is thick only where occlusion traps it)
    cover: float = _amount()
    #: strength of the level's mask
    amount: float = _amount()


@dataclass(frozen=True)
class DirtLook(_LookPart):
    """Dirt in three usage bands (3.2.1 + 4.1 custom dirt filter): stain near heavy use, faint
    film at medium, dark deposit where use is low and occlusion high."""

    stain: DirtLevelLook = _part(
        DirtLevelLook, threshold=0.46, scan_level=0.8, scan_contrast=0.3, cover=0.7, amount=0.8
    )
    film: DirtLevelLook = _part(
        DirtLevelLook, threshold=0.24, scan_level=0.7, scan_contrast=0.2, cover=0.55, amount=0.5
    )
    deposit: DirtLevelLook = _part(
        DirtLevelLook, threshold=0.08, scan_level=0.55, scan_contrast=0.45, cover=0.12, amount=0.95
    )
    #: half-width of the soft transition around each threshold (smaller than their gaps)
    band_softness: float = _positive(0.07)
    #: how far the dirt grunge moves each texel's thresholds, in usage (never more than the
    #: texel's own usage, so unused places stay dust): a painted gradient then changes level
    #: over about twice this much usage, broken up by the grunge, never along a contour line
    #: (4.1 box F's histogram scan with grunge)
    band_spread: float = _field(0.15, _Real(0.0, 0.5))
    #: size of the noise that moves them, fraction of pattern_scale (fine: a breakup of specks
    #: and flecks, not of blotches)
    band_noise_size: float = _positive(0.06)
    #: up_facing below the first value holds no dirt, above the second holds it fully (box B)
    hold_up_range: tuple[float, float] = _window(0.3, 0.65, _UP)
    #: how much of a floor's stain and film steep faces hold where they are used: hands soil
    #: doors, stiles and handles, shoes scuff risers and kick plates (3.2.1: dirt forms from
    #: use, not only by settling). Only the used bands bring it, so unused walls stay clean;
    #: the deposit settles, so it stays on up-facing surfaces
    wall_contact: float = _amount(0.5)
    #: the same for faces that look down (the underside of a counter lip, a table top, a
    #: handle): fingers grip them, so used undersides soil a little too
    underside_contact: float = _amount(0.3)
    #: occlusion (1 - adjusted AO) that counts as fully occluded
    occlusion_full: float = _field(0.5, _Real(0.0, 1.0, open_low=True))
    #: how strongly convex curvature removes dirt
    edge_masking: float = _non_negative(1.0)
    #: size of the dirt grunge, fraction of pattern_scale, its input window and how much of
    #: the dirt it removes
    grunge_size: float = _positive(0.2)
    grunge_window: tuple[float, float] = _window(0.3, 0.7)
    grunge_amount: float = _amount(0.6)
    #: how much dirt grunge and wear results shift the usage bands (break-up, box C)
    band_breakup: float = _non_negative(0.5)
    wear_push: float = _non_negative(0.35)

    def _check_together(self) -> None:
        levels = [self.level(name) for name in DIRT_LEVELS]
        for name, heavier, lighter in zip(DIRT_LEVELS[1:], levels[:-1], levels[1:], strict=True):
            if not lighter.threshold < heavier.threshold:
                raise UsageInputError(
                    f"DirtLook.{name}.threshold",
                    lighter.threshold,
                    f"must be below the heavier level's ({heavier.threshold}): levels run "
                    f"{', '.join(DIRT_LEVELS)} from heavy to low use",
                )

    def level(self, name: str) -> DirtLevelLook:
        """The look of dirt level ``name`` (one of :data:`DIRT_LEVELS`)."""
        if name not in DIRT_LEVELS:
            raise UsageInputError("level", name, f"must be one of {DIRT_LEVELS}")
        return getattr(self, name)
