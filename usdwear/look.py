"""The look as data: every tunable of the wear filters and the procedural materials.

One frozen :class:`Look` gathers the parts below; each part is a frozen dataclass whose fields
say unit and meaning (thesis sections as in the filters that read them). The defaults are the
look of the thesis reproduction (:data:`DEFAULT_LOOK`). A look is hashable, compares by value,
and is JSON-able: :meth:`Look.as_dict` gives nested plain values, :meth:`Look.from_dict` reads
them back (missing fields keep their defaults), and :meth:`Look.digest` is the sha256 of its
canonical JSON, which is what enters the pattern cache keys (so patterns made with another look
are never reused, without version numbers bumped by hand).

``look.replace(dirt={"stain": {"amount": 0.6}})`` changes nested fields (a mapping merges into
the part it names; a part object replaces it). Invalid values raise
:class:`usdwear.errors.UsageInputError` naming the field (``DirtLevelLook.amount``, or the path
from the part ``replace`` was called on: ``Look.dirt.stain.amount``).

Parts: :class:`SurfaceLook` (how the baked maps read), :class:`UsageLook` (slope blur of the
usage map), :class:`EdgeWearLook` (with :class:`HighWearLook`, :class:`LowWearLook`),
:class:`WalkLook`, :class:`StairsLook`, :class:`DirtLook` (with one :class:`DirtLevelLook` per
level), :class:`DustLook`, :class:`LayerLook` and :class:`MaterialsLook` (:class:`CementLook`,
:class:`WoodLook`, :class:`PaintLook`, :class:`GrimeLook` with :class:`GrimeLayerLook`).

Fractions "of pattern_scale" are multiplied by ``wear:patternScale`` (metres); "amounts" and
histogram-scan settings are in [0, 1]; windows are ``(low, high)`` with ``low < high``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field

from usdwear.errors import UsageInputError

#: dirt levels from heavy use to low use (the per-level fields of DirtLook and GrimeLook)
DIRT_LEVELS = ("stain", "film", "deposit")
#: the grime layer that is not a dirt level
DUST = "dust"


# --- field rules ------------------------------------------------------------------------------


class _Real:
    """A finite float in ``[low, high]`` (ends excluded where ``open_low``/``open_high``)."""

    def __init__(self, low=-math.inf, high=math.inf, *, open_low=False, open_high=False):
        self.low, self.high = low, high
        self.open_low, self.open_high = open_low, open_high
        left = "(" if open_low else "["
        right = ")" if open_high else "]"
        if math.isinf(high):
            self.requirement = f"must be a number {'>' if open_low else '>='} {low:g}"
        else:
            self.requirement = f"must be a number in {left}{low:g}, {high:g}{right}"

    def accepts(self, value) -> bool:
        if self.open_low and value <= self.low or value < self.low:
            return False
        return not (self.open_high and value >= self.high or value > self.high)

    def normalise(self, name: str, value) -> float:
        if isinstance(value, bool):
            raise UsageInputError(name, value, self.requirement)
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise UsageInputError(name, value, self.requirement) from None
        if not math.isfinite(number) or not self.accepts(number):
            raise UsageInputError(name, value, self.requirement)
        return number


class _Count:
    """A whole number >= ``low``."""

    def __init__(self, low: int = 1):
        self.low = low
        self.requirement = f"must be an integer >= {low}"

    def normalise(self, name: str, value) -> int:
        if isinstance(value, bool):
            raise UsageInputError(name, value, self.requirement)
        try:
            whole = int(value)
        except (TypeError, ValueError, OverflowError):
            raise UsageInputError(name, value, self.requirement) from None
        if whole != value or whole < self.low:
            raise UsageInputError(name, value, self.requirement)
        return whole


class _Numbers:
    """A tuple of ``length`` floats each within ``item``; ``ordered``: strictly increasing."""

    def __init__(self, length: int, item: _Real, *, ordered: bool = False):
        self.length, self.item, self.ordered = length, item, ordered
        bounded = math.isfinite(item.low) or math.isfinite(item.high)
        each = f", each {item.requirement.replace('must be a number ', '')}" if bounded else ""
        shape = "(low, high) with low < high" if ordered else f"{length} numbers"
        self.requirement = f"must be {shape}{each}"

    def normalise(self, name: str, value) -> tuple[float, ...]:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise UsageInputError(name, value, self.requirement)
        if len(value) != self.length:
            raise UsageInputError(name, value, self.requirement)
        try:
            numbers = tuple(self.item.normalise(name, v) for v in value)
        except UsageInputError:
            raise UsageInputError(name, value, self.requirement) from None
        if self.ordered and not all(a < b for a, b in zip(numbers, numbers[1:], strict=False)):
            raise UsageInputError(name, value, self.requirement)
        return numbers


class _Nested:
    """A part of the look: an instance of ``cls``, or a mapping merged into ``default()``."""

    def __init__(self, cls: type, default):
        self.cls, self.default = cls, default
        self.requirement = f"must be a {cls.__name__} or a mapping of its fields"

    def normalise(self, name: str, value):
        if isinstance(value, self.cls):
            return value
        if isinstance(value, Mapping):
            return _prefixed(name, lambda: self.default().replace(**value))
        raise UsageInputError(name, value, self.requirement)


def _prefixed(name: str, make):
    """``make()``, an error of the part it builds renamed from ``Part.field`` to
    ``name.field`` (so a nested replace names the whole path)."""
    try:
        return make()
    except UsageInputError as error:
        inner = error.argument.split(".", 1)[-1]
        raise UsageInputError(f"{name}.{inner}", error.value, error.requirement) from None


_ANY = _Real()
_AMOUNT = _Real(0.0, 1.0)
_UP = _Real(-1.0, 1.0)


def _field(default, rule):
    """A checked field; ``default`` MISSING makes it required."""
    return field(default=default, metadata={"rule": rule})


def _amount(default: float = MISSING):
    """A float in [0, 1]."""
    return _field(default, _AMOUNT)


def _positive(default: float = MISSING):
    """A float > 0 (a size)."""
    return _field(default, _Real(0.0, open_low=True))


def _non_negative(default: float = MISSING):
    """A float >= 0 (a depth, a gain)."""
    return _field(default, _Real(0.0))


def _window(low: float, high: float, within: _Real = _ANY):
    """``(low, high)`` with ``low < high``, both within ``within``."""
    return _field((low, high), _Numbers(2, within, ordered=True))


def _weights(*weights: float):
    """A mix: one amount per input."""
    return _field(tuple(weights), _Numbers(len(weights), _AMOUNT))


def _color(*rgb: float):
    """Linear Rec.709 albedo, 3 floats in [0, 1] (no default: required)."""
    return _field(tuple(rgb) if rgb else MISSING, _Numbers(3, _AMOUNT))


def _count(default: int):
    return _field(default, _Count(1))


def _part(cls: type, **defaults):
    """A nested part; ``defaults`` are this field's own defaults of ``cls``."""
    make = functools.partial(cls, **defaults) if defaults else cls
    return field(default_factory=make, metadata={"rule": _Nested(cls, make)})


@dataclass(frozen=True)
class _LookPart:
    """Shared behaviour of every part: checked fields, replace, as_dict, digest."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            name = f"{type(self).__name__}.{f.name}"
            object.__setattr__(
                self, f.name, f.metadata["rule"].normalise(name, getattr(self, f.name))
            )
        self._check_together()

    def _check_together(self) -> None:
        """Checks that need several fields (none by default)."""

    def replace(self, **changes):
        """A copy with ``changes``; a mapping for a nested part merges into that part."""
        rules = {f.name: f.metadata["rule"] for f in dataclasses.fields(self)}
        resolved = {}
        for name, value in changes.items():
            path = f"{type(self).__name__}.{name}"
            if name not in rules:
                raise UsageInputError(path, value, f"not a field; valid: {sorted(rules)}")
            rule = rules[name]
            if isinstance(rule, _Nested) and isinstance(value, Mapping):
                current = getattr(self, name)
                value = _prefixed(path, functools.partial(current.replace, **value))
            resolved[name] = value
        return dataclasses.replace(self, **resolved)

    def as_dict(self) -> dict:
        """Nested ``{field: value}`` of plain floats, ints and tuples (JSON-able)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping):
        """The part from :meth:`as_dict` output (or its JSON): missing fields keep their
        defaults, lists become tuples."""
        names = [f.name for f in dataclasses.fields(cls)]
        for name in values:
            if name not in names:
                raise UsageInputError(
                    f"{cls.__name__}.{name}", values[name], f"not a field; valid: {names}"
                )
        for f in dataclasses.fields(cls):
            if f.default is MISSING and f.default_factory is MISSING and f.name not in values:
                raise UsageInputError(f"{cls.__name__}.{f.name}", None, "is required")
        return cls(**values)

    def digest(self) -> str:
        """sha256 hex of the canonical JSON of :meth:`as_dict` (keys sorted)."""
        text = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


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
    band_softness: float = _positive(0.05)
    #: up_facing below the first value holds no dirt, above the second holds it fully (box B)
    hold_up_range: tuple[float, float] = _window(0.3, 0.65, _UP)
    #: how much of a floor's stain and film steep faces hold where they are used: hands soil
    #: doors, stiles and handles, shoes scuff risers and kick plates (3.2.1: dirt forms from
    #: use, not only by settling). Only the used bands bring it, so unused walls stay clean;
    #: the deposit settles, so it stays on up-facing surfaces
    wall_contact: float = _amount(0.5)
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
class LayerLook(_LookPart):
    """Layering into PBR channels (4.1 box D)."""

    #: how much the micro relief's cavities darken the baked AO (0 = baked AO only)
    micro_occlusion: float = _amount(0.25)


# --- procedural materials ---------------------------------------------------------------------


@dataclass(frozen=True)
class CementLook(_LookPart):
    """Cement (3.1.2, fig. 3.6a): pores, aggregate grains, large-scale colour variation."""

    #: mean linear albedo of grey cement
    color: tuple[float, float, float] = _color(0.34, 0.33, 0.31)
    #: relative colour swing of the large-scale variation and of the aggregate grains
    color_variation: float = _amount(0.18)
    aggregate_contrast: float = _amount(0.12)
    #: how much darker an open pore is (pores catch shadow and grime)
    pore_darkening: float = _amount(0.35)
    #: feature sizes, fractions of pattern_scale
    pore_size: float = _positive(0.03)
    aggregate_size: float = _positive(0.08)
    variation_size: float = _positive(1.5)
    grit_size: float = _positive(0.012)
    #: Worley F1 distance (0..1) below which a pore is open
    pore_radius: float = _field(0.28, _Real(0.0, 1.0, open_low=True))
    #: Worley F1 distance over which an aggregate grain fades out (inside: the grain)
    aggregate_window: tuple[float, float] = _window(0.2, 0.7, _AMOUNT)
    #: relief depths in metres
    pore_depth: float = _non_negative(0.0004)
    aggregate_height: float = _non_negative(0.0003)
    grit_height: float = _non_negative(0.00015)
    #: roughness and its swing with the grit
    roughness: float = _amount(0.88)
    roughness_variation: float = _amount(0.06)

    @property
    def relief_depth(self) -> float:
        """Typical peak-to-valley relief in metres (what ``relief()`` normalises by)."""
        return self.pore_depth + self.aggregate_height

    def _check_together(self) -> None:
        if not self.relief_depth > 0:
            raise UsageInputError(
                "CementLook.pore_depth",
                self.pore_depth,
                "pore_depth + aggregate_height must be > 0",
            )


@dataclass(frozen=True)
class WoodLook(_LookPart):
    """Wood (3.1.2, fig. 3.6b): growth rings around a virtual log, fibres along the grain."""

    #: light earlywood and dark latewood, linear albedo
    earlywood_color: tuple[float, float, float] = _color(0.42, 0.27, 0.15)
    latewood_color: tuple[float, float, float] = _color(0.20, 0.11, 0.055)
    #: sizes, fractions of pattern_scale
    ring_spacing: float = _positive(0.035)
    fibre_size: float = _positive(0.01)
    warp_size: float = _positive(0.3)
    #: how much longer features are along the grain than across it
    grain_stretch: float = _positive(25.0)
    #: distance of the virtual log centre from the object origin, in pattern_scale units
    log_offset: float = _non_negative(2.5)
    #: ring warp strength, in rings
    ring_warp: float = _non_negative(1.5)
    #: latewood profile over a ring's phase (0..1): rises over the first window, falls over the
    #: second (a narrow dark band at the end of each year)
    latewood_rise: tuple[float, float] = _window(0.55, 0.85, _AMOUNT)
    latewood_fall: tuple[float, float] = _window(0.9, 1.0, _AMOUNT)
    #: colour mix weights of the latewood bands and of the fibres
    latewood_tone: float = _non_negative(0.8)
    fibre_tone: float = _non_negative(0.4)
    #: depth of the latewood grooves and of the fibres, metres
    ring_depth: float = _non_negative(0.00025)
    fibre_depth: float = _non_negative(0.0001)
    #: roughness, and how much rougher latewood is
    roughness: float = _amount(0.62)
    latewood_roughness: float = _amount(0.1)

    @property
    def relief_depth(self) -> float:
        """Typical peak-to-valley relief in metres (what ``relief()`` normalises by)."""
        return self.ring_depth + self.fibre_depth

    def _check_together(self) -> None:
        if not self.relief_depth > 0:
            raise UsageInputError(
                "WoodLook.ring_depth", self.ring_depth, "ring_depth + fibre_depth must be > 0"
            )


@dataclass(frozen=True)
class PaintLook(_LookPart):
    """Paint coat (3.1.2, fig. 3.6c): takes the surface quality of what it covers."""

    #: fraction of the under-material's relief that shows through the coat
    relief_kept: float = _amount(0.75)
    #: coat thickness in metres (what a worn-through edge steps down by)
    thickness: float = _non_negative(0.0001)
    #: orange-peel relief in metres and its size, fraction of pattern_scale
    orange_peel_depth: float = _non_negative(0.00002)
    orange_peel_size: float = _positive(0.02)
    #: relative colour variation of the coat (brush/roller unevenness) and its size
    color_variation: float = _amount(0.04)
    variation_size: float = _positive(0.8)
    #: satin paint
    roughness: float = _amount(0.45)
    #: how much of the under-material's roughness variation shows through
    roughness_kept: float = _non_negative(0.25)


@dataclass(frozen=True)
class GrimeLayerLook(_LookPart):
    """What a dirt level or dust looks like (3.2.4, 4.1 box D)."""

    #: linear albedo
    color: tuple[float, float, float] = _color()
    #: relative colour swing with the clumps
    variation: float = _amount()
    roughness: float = _amount()
    #: layer thickness in metres (a stain is in the paint, a deposit sits on top)
    thickness: float = _non_negative()
    #: clump size, fraction of pattern_scale
    clump_size: float = _positive()


def _grime(color, *, roughness, thickness, variation=0.12, clump_size=0.05):
    """A grime layer field; dirt levels share their colour swing (0.12) and all layers
    their clump size."""
    return _part(
        GrimeLayerLook,
        color=color,
        variation=variation,
        roughness=roughness,
        thickness=thickness,
        clump_size=clump_size,
    )


@dataclass(frozen=True)
class GrimeLook(_LookPart):
    """The three dirt levels (dark browns) and dust (light grey-beige)."""

    stain: GrimeLayerLook = _grime((0.16, 0.13, 0.095), roughness=0.7, thickness=0.0)
    film: GrimeLayerLook = _grime((0.15, 0.13, 0.10), roughness=0.75, thickness=0.00002)
    deposit: GrimeLayerLook = _grime((0.055, 0.045, 0.032), roughness=0.8, thickness=0.0004)
    dust: GrimeLayerLook = _grime(
        (0.52, 0.48, 0.42), roughness=0.92, thickness=0.00008, variation=0.06
    )

    def layer(self, kind: str) -> GrimeLayerLook:
        """The look of a dirt level or dust by name."""
        if kind != DUST and kind not in DIRT_LEVELS:
            raise UsageInputError("kind", kind, f"must be one of {(*DIRT_LEVELS, DUST)}")
        return getattr(self, kind)


@dataclass(frozen=True)
class MaterialsLook(_LookPart):
    """The procedural materials (3.1.2): under-materials, paint, grime."""

    cement: CementLook = _part(CementLook)
    wood: WoodLook = _part(WoodLook)
    paint: PaintLook = _part(PaintLook)
    grime: GrimeLook = _part(GrimeLook)

    def under(self, name: str) -> CementLook | WoodLook:
        """The look of under-material ``name`` (``'cement'`` or ``'wood'``)."""
        if name not in UNDER_MATERIAL_LOOKS:
            raise UsageInputError("under_material", name, f"must be one of {UNDER_MATERIAL_LOOKS}")
        return getattr(self, name)


#: under-material tokens that have a look (fields of MaterialsLook)
UNDER_MATERIAL_LOOKS = ("cement", "wood")


@dataclass(frozen=True)
class Look(_LookPart):
    """Every tunable of the wear filters and the materials (see the module doc)."""

    surface: SurfaceLook = _part(SurfaceLook)
    usage: UsageLook = _part(UsageLook)
    edge_wear: EdgeWearLook = _part(EdgeWearLook)
    walk: WalkLook = _part(WalkLook)
    stairs: StairsLook = _part(StairsLook)
    dirt: DirtLook = _part(DirtLook)
    dust: DustLook = _part(DustLook)
    layer: LayerLook = _part(LayerLook)
    materials: MaterialsLook = _part(MaterialsLook)


def part_types(root: type = Look) -> tuple[type, ...]:
    """Every part class in the tree of ``root`` (``root`` first), each once."""
    found = [root]
    for f in dataclasses.fields(root):
        rule = f.metadata["rule"]
        if isinstance(rule, _Nested):
            found += [cls for cls in part_types(rule.cls) if cls not in found]
    return tuple(found)


#: the thesis reproduction's look
DEFAULT_LOOK = Look()
