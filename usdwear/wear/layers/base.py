"""What every wear layer works with: its maps, one row block of the patterns' inputs, one row
block of a story, and the surface it is layered onto (see :mod:`usdwear.wear.layers`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from usdwear.look import Look
from usdwear.materials import MaterialSample
from usdwear.wear.texels import NoiseTexels


def map_field(*, debug: bool = True):
    """A field holding an (N, N) float32 map (``debug``: shown by ``preview --maps``)."""
    return field(metadata={"map": True, "debug": debug})


def map_fields(cls) -> tuple[dataclasses.Field, ...]:
    """The :func:`map_field` fields of a layer's patterns class."""
    return tuple(f for f in dataclasses.fields(cls) if f.metadata.get("map"))


@dataclass(frozen=True, eq=False)
class LayerMaps:
    """Base of a layer's story-independent maps: every :func:`map_field` is (N, N) float32
    (in memory or a pattern store's file region); other fields are scalars of the mesh."""

    @classmethod
    def allocate(cls, prefix: str, n: int, allocate, **scalars):
        """An instance whose maps are made by ``allocate(name, (n, n), float32)``."""
        maps = {f.name: allocate(f"{prefix}.{f.name}", (n, n), np.float32) for f in map_fields(cls)}
        return cls(**maps, **scalars)

    def rows(self, rows: slice):
        """The same maps, rows ``rows`` of each ((R, N) float32)."""
        return dataclasses.replace(
            self,
            **{f.name: np.asarray(getattr(self, f.name)[rows]) for f in map_fields(type(self))},
        )

    def write(self, rows: slice, block) -> None:
        """Rows ``rows`` of every map from ``block`` (the same class, (R, N) maps)."""
        for f in map_fields(type(self)):
            getattr(self, f.name)[rows] = getattr(block, f.name)

    def debug_maps(self) -> dict[str, np.ndarray]:
        """``{pattern_<field>: (N, N)}`` of the maps ``preview --maps`` shows."""
        return {
            f"pattern_{f.name}": np.asarray(getattr(self, f.name))
            for f in map_fields(type(self))
            if f.metadata["debug"]
        }


@dataclass(frozen=True, eq=False)
class PatternBlock:
    """One row block of what every layer's patterns are made from: the baked maps' rows,
    clipped to their ranges, each (R, N) float32, and the mesh's pattern settings."""

    rows: slice
    texels: NoiseTexels
    look: Look
    pattern_scale: float  # metres
    seed: int  # the mesh's pattern seed (usdwear.kernels.seeds draws every noise from it)
    texel_size: float  # metres per texel (median), 0 when unknown
    ao: np.ndarray  # [0, 1]
    curvature: np.ndarray  # [-1, 1], > 0 convex
    up: np.ndarray  # [-1, 1], 1 = floor
    convex: np.ndarray  # [0, 1], convex edges (curvature ramped to surface.curvature_full)
    relief: np.ndarray  # [0, 1], the under-material's relief (0 pits, 1 peaks)
    spread: np.ndarray  # [0, edge_wear.spread_weight], wear spread out from convex edges
    wall: np.ndarray  # [0, 1], steep faces (|up| below edge_wear.wall_up_range), box B


@dataclass(frozen=True, eq=False)
class Surface:
    """The channels layering builds, named once: (R, N[, 3]) float32 views of a story's maps.

    ``base_color`` linear Rec.709; ``roughness``, ``occlusion`` in [0, 1]; ``height`` metres
    (the normal map is derived from it); ``metallic``, ``opacity`` and ``artist_normal`` only
    where the asset's own material needs them (None otherwise). The USD input names these
    become are mapped once, in :mod:`usdwear.output.contract` (``SURFACE_CHANNELS``).
    """

    base_color: np.ndarray
    roughness: np.ndarray
    occlusion: np.ndarray
    height: np.ndarray
    metallic: np.ndarray | None = None
    opacity: np.ndarray | None = None
    artist_normal: np.ndarray | None = None

    @classmethod
    def allocate(
        cls, n: int, *, metallic: bool = False, opacity: bool = False, artist_normal: bool = False
    ) -> Surface:
        def empty(*shape):
            return np.empty((n, n, *shape), dtype=np.float32)

        return cls(
            base_color=empty(3),
            roughness=empty(),
            occlusion=empty(),
            height=empty(),
            metallic=empty() if metallic else None,
            opacity=empty() if opacity else None,
            artist_normal=empty(3) if artist_normal else None,
        )

    def rows(self, rows: slice) -> Surface:
        """Views of rows ``rows`` of every channel."""
        return Surface(
            **{
                f.name: None if getattr(self, f.name) is None else getattr(self, f.name)[rows]
                for f in dataclasses.fields(self)
            }
        )


@dataclass(frozen=True, eq=False)
class StoryRows:
    """One row block of one story, as the layers composite it.

    ``masks``: the :class:`usdwear.wear.masks.WearMasks` of these rows; ``under`` and ``coat``:
    the under-material and the finish on these rows (the asset's own where ``bound`` says so,
    :mod:`usdwear.wear.layers.bound`); ``patterns``: these rows of every layer's maps
    (:class:`usdwear.wear.stack.LayerRows`).
    """

    rows: slice
    look: Look
    masks: object
    under: MaterialSample
    coat: MaterialSample
    patterns: object
    bound: object = None


def blend(into: np.ndarray, top, mask: np.ndarray) -> None:
    """``into = lerp(into, top, mask)`` in place (same float32 arithmetic as ops.lerp)."""
    step = np.subtract(top, into, dtype=np.float32)
    step *= mask[..., None] if into.ndim == mask.ndim + 1 else mask
    into += step


def cover(surface: Surface, grime, mask: np.ndarray, look) -> None:
    """Grime (a dirt level or dust: ``grime`` its MaterialSample on these rows, ``look`` its
    :class:`usdwear.look.GrimeLayerLook`) over the surface by ``mask``: its colour blended in
    (``look.transmittance`` of what is below showing through, filtered by the grime's hue),
    its roughness blended in, its thickness added; it is a dielectric and opaque where it is
    (metallic 0, opacity 1: it covers glass)."""
    for channel, own in ((surface.metallic, 0.0), (surface.opacity, 1.0)):
        if channel is not None:
            blend(channel, np.full_like(channel, own), mask)
    through = float(look.transmittance)
    if through > 0.0:
        colour = np.asarray(look.color, dtype=np.float32)
        hue = colour / np.float32(max(float(colour.max()), 1e-6))
        seen = surface.base_color * (np.float32(through) * hue)
        seen += grime.base_color * np.float32(1.0 - through)
        blend(surface.base_color, seen, mask)
    else:  # an opaque layer: its own colour
        blend(surface.base_color, grime.base_color, mask)
    blend(surface.roughness, grime.roughness, mask)
    surface.height[...] += grime.height * mask


#: a tangent-space normal pointing straight out of the surface
FLAT = np.float32([0.0, 0.0, 1.0])
