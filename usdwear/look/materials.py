"""The look parts of the procedural materials: cement, wood, paint and grime (thesis 3.1.2)."""

from __future__ import annotations

from dataclasses import dataclass

from usdwear.errors import UsageInputError
from usdwear.look.rules import (
    _AMOUNT,
    DIRT_LEVELS,
    DUST,
    _amount,
    _color,
    _field,
    _LookPart,
    _non_negative,
    _part,
    _positive,
    _Real,
    _window,
)

# --- procedural materials ---------------------------------------------------------------------


@dataclass(frozen=True)
class CementLook(_LookPart):
    """Cement (3.1.2, fig. 3.6a): pores, aggregate grains, large-scale colour variation."""

    #: mean linear albedo of grey cement
    color: tuple[float, float, float] = _color(0.29, 0.28, 0.26)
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
    #: colour mix weight of the figure: long streaks along the grain at warp_size (what a board
    #: still shows where its rings and fibres are finer than the map and fade to their mean)
    figure_tone: float = _non_negative(0.6)
    #: depth of the latewood grooves and of the fibres, metres
    ring_depth: float = _non_negative(0.00025)
    fibre_depth: float = _non_negative(0.0001)
    #: roughness, and how much rougher latewood is
    roughness: float = _amount(0.62)
    latewood_roughness: float = _amount(0.1)
    #: share of the ring grooves' relief the wear reads (the rest of what it reads: fibres and
    #: the figure): paint wears through along the grain, not in bars a growth ring apart
    wear_rings: float = _amount(0.15)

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

    #: fraction of the under-material's relief that shows through the coat (the coat fills
    #: pores and levels grains: an eighth shows, "softened through the paint"; more reads as
    #: hammered metal once the normal map's height intensity exaggerates it)
    relief_kept: float = _amount(0.12)
    #: coat thickness in metres (what a worn-through edge steps down by)
    thickness: float = _non_negative(0.0001)
    #: orange-peel relief in metres and its size, fraction of pattern_scale
    orange_peel_depth: float = _non_negative(0.00002)
    orange_peel_size: float = _positive(0.02)
    #: relative colour variation of the coat (brush/roller unevenness) and its size
    color_variation: float = _amount(0.06)
    variation_size: float = _positive(0.8)
    #: the roller's own texture (its nap leaves a fine stipple) as a fraction of pattern_scale,
    #: and its share of the variation: hand-applied paint is never CG-even
    roller_size: float = _positive(0.06)
    roller_mix: float = _amount(0.35)
    #: satin paint, and how much its sheen varies with the same unevenness (+/-)
    roughness: float = _amount(0.45)
    roughness_variation: float = _amount(0.05)
    #: how much of the under-material's roughness variation shows through
    roughness_kept: float = _non_negative(0.25)
    #: the primer between coat and under-material (linear albedo, roughness): where the coat
    #: is worn through it shows as a pale ring along the patch's edge, the lip that tells a
    #: chip from a decal
    primer_color: tuple[float, float, float] = _color(0.6, 0.59, 0.56)
    primer_roughness: float = _amount(0.7)
    #: the worn-through mask's range over which the primer comes in, and the range over which
    #: the under-material then replaces it (the primer ring lies between the two)
    primer_edge: tuple[float, float] = _window(0.15, 0.4, _AMOUNT)
    exposed_edge: tuple[float, float] = _window(0.4, 0.8, _AMOUNT)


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
    #: share of what lies below that shows through the layer, filtered by the layer's hue
    #: (``color`` over its largest component): a stain or a film discolours the paint and
    #: keeps its hue, so dark paint darkens and browns instead of turning pale; 0 is an
    #: opaque layer of ``color`` (a crust)
    transmittance: float = _amount(0.0)


def _grime(color, *, roughness, thickness, variation=0.12, clump_size=0.05, transmittance=0.0):
    """A grime layer field; dirt levels share their colour swing (0.12) and all layers
    their clump size."""
    return _part(
        GrimeLayerLook,
        color=color,
        variation=variation,
        roughness=roughness,
        thickness=thickness,
        clump_size=clump_size,
        transmittance=transmittance,
    )


@dataclass(frozen=True)
class GrimeLook(_LookPart):
    """The three dirt levels and dust, each of its own colour and sheen (thesis 3.2.4, 4.1):

    - stain, heavy use: "the original clean paint is never fully seen": a warm grey-brown
      the paint is discoloured by (it keeps the paint's hue), a little glossier where shoes
      and hands polish it;
    - film, medium use: "a little color and is barely visible ... sitting on top the paint":
      a thin greasy veil that darkens the paint a little and gives it a sheen (not a pale
      frost);
    - deposit, low use: "much darker and thicker": a dark, matte crust;
    - dust (light grey-beige), where nobody goes.

    Low saturation throughout: brownish dirt over green paint reads as rust rings.
    """

    stain: GrimeLayerLook = _grime(
        (0.1, 0.092, 0.078), roughness=0.62, thickness=0.0, transmittance=0.65
    )
    film: GrimeLayerLook = _grime(
        (0.15, 0.145, 0.135), roughness=0.55, thickness=0.00002, transmittance=0.7
    )
    deposit: GrimeLayerLook = _grime((0.055, 0.048, 0.04), roughness=0.88, thickness=0.0004)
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
