"""The result of every procedural material: linear colour, roughness and height per texel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: physically plausible range of linear albedo for dielectrics (charcoal .. fresh snow)
ALBEDO_RANGE = (0.02, 0.9)


@dataclass(frozen=True, eq=False)
class MaterialSample:
    """One material evaluated on the texels of a mesh.

    Attributes
    ----------
    base_color : (N, N, 3) float32
        Linear Rec.709 albedo, within :data:`ALBEDO_RANGE`.
    roughness : (N, N) float32
        Perceptual roughness in [0, 1].
    height : (N, N) float32
        Surface relief in **metres** around the nominal surface (0 = nominal, < 0 = pits).
    relief_depth : float
        Typical peak-to-valley depth of ``height`` in metres: ``height / relief_depth + 0.5``
        is a unitless [0, 1]-ish relief the wear filters read (thesis 4.1 box C).
    wear_relief : (N, N) float32 or None
        The [0, 1] relief the wear filters read instead of :meth:`relief`, where a material's
        relief has a periodic part the wear must not follow (wood's growth rings: paint wears
        where hands and feet go, not in bars along the rings). None: :meth:`relief`.
    """

    base_color: np.ndarray
    roughness: np.ndarray
    height: np.ndarray
    relief_depth: float
    wear_relief: np.ndarray | None = None

    def rows(self, rows: slice = slice(None)) -> MaterialSample:
        """Rows ``rows`` of every map as float32 (views when stored as float32)."""
        return MaterialSample(
            base_color=np.asarray(self.base_color[rows], dtype=np.float32),
            roughness=np.asarray(self.roughness[rows], dtype=np.float32),
            height=np.asarray(self.height[rows], dtype=np.float32),
            relief_depth=self.relief_depth,
            wear_relief=None if self.wear_relief is None else self.wear_relief[rows],
        )

    def relief(self) -> np.ndarray:
        """(N, N) float32 unitless relief in [0, 1]: 0 deep pits / grooves, 1 peaks."""
        out = self.height * np.float32(1.0 / self.relief_depth) + np.float32(0.5)
        return np.clip(out, 0.0, 1.0)

    def relief_for_wear(self) -> np.ndarray:
        """The relief the wear filters read: ``wear_relief`` if the material gives one, else
        :meth:`relief`."""
        return self.relief() if self.wear_relief is None else self.wear_relief


def tint(variation: np.ndarray, color, amount: float) -> np.ndarray:
    """(N, N, 3) float32 colour ``color * (1 + amount * (2 variation - 1))``, clipped to albedo.

    ``variation`` is an (N, N) [0, 1] noise with mean ~0.5; ``amount`` the relative swing.
    """
    color = np.asarray(color, dtype=np.float32)
    factor = np.float32(1.0) + np.float32(amount) * (np.float32(2.0) * variation - np.float32(1.0))
    out = np.asarray(factor, dtype=np.float32)[..., None] * color
    return np.clip(out, *ALBEDO_RANGE, out=out)


#: a relief feature fades in between these sizes in texels: finer ones would only alias into
#: texel noise in the normal map (what the texture cannot hold, it must not pretend to)
RESOLVE_TEXELS = (1.5, 4.0)


def resolved(feature_size: float, texel_size: float) -> float:
    """Amplitude factor in [0, 1] of a relief feature of ``feature_size`` metres on a map of
    ``texel_size`` metres per texel: 1 when it spans >= 4 texels, 0 below 1.5, 1 if unknown (0)."""
    if not texel_size > 0:
        return 1.0
    ratio = float(feature_size) / float(texel_size)
    low, high = RESOLVE_TEXELS
    t = min(max((ratio - low) / (high - low), 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def check_position(position: np.ndarray) -> np.ndarray:
    """Validate an (N, N, 3) object-space position map (metres) and return it as float32."""
    position = np.asarray(position, dtype=np.float32)
    if position.ndim != 3 or position.shape[-1] != 3:
        raise ValueError(f"position must be (N, N, 3) metres, got {position.shape}")
    return position
