"""The look parts of the wear filters: surface reading, usage, edge wear, walking, stairs, dirt,
dust and layering (thesis 3.2, 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.errors import UsageInputError
from usdwear.look.rules import (
    _AMOUNT,
    _UP,
    DIRT_LEVELS,
    _amount,
    _count,
    _field,
    _LookPart,
    _non_negative,
    _part,
    _positive,
    _Real,
    _weights,
    _window,
)

# --- how the baked maps read ------------------------------------------------------------------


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


# --- edge wear (thesis 4.1 custom scratch filter) ---------------------------------------------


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


# --- dirt and dust masks ----------------------------------------------------------------------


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


@dataclass(frozen=True)
class LayerLook(_LookPart):
    """Layering into PBR channels (4.1 box D) and the relief of the normal map."""

    #: how much the micro relief's cavities darken the baked AO (0 = baked AO only)
    micro_occlusion: float = _amount(0.25)
    #: width (Gaussian sigma) in metres the combined height is filtered with before it becomes
    #: the normal map; never below :data:`usdwear.layer.MIN_FILTER_TEXELS` texels, so detail finer
    #: than two texels is removed instead of aliasing into texel noise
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
