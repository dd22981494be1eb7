"""The asset's own materials in the layering (``wear:finish = bound`` / ``wear:underMaterial =
bound``): an :class:`ArtistSurface` replaces the paint coat (its colour and roughness; the
coat's height stays the under-material's plus the paint's thickness) or the under-material
(colour and roughness; no height of its own: its relief is its normal map). Its normal map,
metallic, opacity and occlusion travel through the layers as their own channels
(:class:`usdwear.wear.layers.base.Surface`). Read by ``usdwear.source`` into the wear UV space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.materials import MaterialSample


@dataclass(frozen=True, eq=False)
class ArtistSurface:
    """A material of the asset read at every wear texel (``usdwear.source.SourceLook``'s maps).

    base_color : (N, N, 3) float32 linear Rec.709; roughness, metallic, opacity, occlusion :
    (N, N) float32 (metallic None: 0, opacity None: 1, occlusion None: the wear's own);
    normal : (N, N, 3) float32 unit tangent-space (+Y up) or None (flat).
    """

    base_color: np.ndarray
    roughness: np.ndarray
    normal: np.ndarray | None = None
    metallic: np.ndarray | None = None
    opacity: np.ndarray | None = None
    occlusion: np.ndarray | None = None

    def channel_rows(self, channel: str, rows: slice, default: float) -> np.ndarray | float:
        """Rows ``rows`` of the map ``channel`` (``metallic``, ``opacity``) in [0, 1];
        ``default`` where the material has none."""
        values = getattr(self, channel)
        if values is None:
            return np.float32(default)
        return np.clip(np.asarray(values[rows], dtype=np.float32), 0.0, 1.0)

    def sample(self, rows: slice, height: np.ndarray, relief_depth: float) -> MaterialSample:
        """Rows ``rows`` as a MaterialSample of the given height (metres)."""
        return MaterialSample(
            base_color=np.clip(np.asarray(self.base_color[rows], dtype=np.float32), 0.0, 1.0),
            roughness=np.clip(np.asarray(self.roughness[rows], dtype=np.float32), 0.0, 1.0),
            height=np.asarray(height, dtype=np.float32),
            relief_depth=relief_depth,
        )

    def normal_rows(self, rows: slice) -> np.ndarray | None:
        return None if self.normal is None else np.asarray(self.normal[rows], dtype=np.float32)


@dataclass(frozen=True, eq=False)
class BoundLayers:
    """The asset's materials in the layering: ``finish`` replaces the paint coat, ``under``
    the procedural under-material (either may be None). ``opacity``: the story has an opacity
    channel (a material of the mesh is not opaque; paint, cement and wood are)."""

    finish: ArtistSurface | None = None
    under: ArtistSurface | None = None
    opacity: bool = False

    @property
    def has_normal(self) -> bool:
        return any(s is not None and s.normal is not None for s in (self.finish, self.under))


def samples(patterns, rows: slice, bound: BoundLayers | None):
    """(under, coat) MaterialSamples of rows ``rows``: the patterns', with the asset's
    materials in place of the procedural ones where ``bound`` says so."""
    under, coat = patterns.under.rows(rows), patterns.paint.rows(rows)
    if bound is None:
        return under, coat
    procedural_height = under.height
    if bound.under is not None:
        # the paint's height (from the procedural stand-in) keeps the coat's step; the
        # asset's own relief is in its normal map
        under = bound.under.sample(rows, np.zeros_like(under.height), under.relief_depth)
    if bound.finish is not None:
        # the coat's height: the under-material's plus a thickness, as for paint
        thick = coat.height - procedural_height
        coat = bound.finish.sample(rows, under.height + thick, coat.relief_depth)
    return under, coat
