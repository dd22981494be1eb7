"""Wood: the second under-material (thesis 3.1.2, fig. 3.6b), with a grain direction.

**Grain axis**: the grain (fibres, long axis of the growth rings) runs along the object-space
axis ``grain_axis`` (0 = X, the default, 1 = Y, 2 = Z). Growth rings are concentric around a
virtual log axis parallel to it, so a board cut along X shows long bands on its faces and arcs
on its end grain, continuously across every UV seam.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import noise, ops
from usdwear.materials.sample import MaterialSample, check_position, resolved

#: light earlywood and dark latewood, linear albedo
EARLYWOOD_COLOR = (0.42, 0.27, 0.15)
LATEWOOD_COLOR = (0.20, 0.11, 0.055)
#: sizes as fractions of pattern_scale
RING_SPACING = 0.035
FIBRE_SIZE = 0.01
WARP_SIZE = 0.3
#: how much longer features are along the grain than across it
GRAIN_STRETCH = 25.0
#: distance of the virtual log centre from the object origin, in pattern_scale units
LOG_OFFSET = 2.5
#: ring warp strength, in rings
RING_WARP = 1.5
#: depth of the latewood grooves and of the fibres, metres
RING_DEPTH = 0.00025
FIBRE_DEPTH = 0.0001
ROUGHNESS = 0.62
RELIEF_DEPTH = RING_DEPTH + FIBRE_DEPTH
#: default grain axis (object-space X)
GRAIN_AXIS = 0


def grain_stretch(grain_axis: int) -> tuple[float, float, float]:
    """Per-axis stretch for :func:`usdwear.kernels.noise.fbm` that elongates along the grain."""
    if grain_axis not in (0, 1, 2):
        raise ValueError(f"grain_axis must be 0 (X), 1 (Y) or 2 (Z), got {grain_axis!r}")
    stretch = [1.0, 1.0, 1.0]
    stretch[grain_axis] = GRAIN_STRETCH
    return tuple(stretch)


def wood(
    position: np.ndarray,
    *,
    pattern_scale: float,
    seed: int,
    grain_axis: int = GRAIN_AXIS,
    texel_size: float = 0.0,
) -> MaterialSample:
    """Wood under-material with grain along object-space ``grain_axis`` (metres in, see module).

    Parameters
    ----------
    position : (N, N, 3) float32
        Object-space position in metres.
    pattern_scale : float
        Material scale in metres.
    seed : int
    grain_axis : int
        0, 1 or 2: the object-space axis the grain runs along.
    texel_size : float
        Metres per texel (0 = unknown): grooves and fibres too fine for the map fade out.

    Returns
    -------
    MaterialSample with albedo within ~0.05-0.45 linear, height in metres.
    """
    position = check_position(position)
    s = float(pattern_scale)
    stretch = grain_stretch(grain_axis)
    across = [a for a in range(3) if a != grain_axis]
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x600D])
    angle = rng.uniform(0, 2 * np.pi)
    centre = (LOG_OFFSET * s * np.array([np.cos(angle), np.sin(angle)])).astype(np.float32)
    a = position[..., across[0]] - centre[0]
    b = position[..., across[1]] - centre[1]
    radius = np.sqrt(a * a + b * b)
    warp = noise.fbm(position, scale=s * WARP_SIZE, seed=seed + 11, octaves=3, stretch=stretch)
    rings = radius * np.float32(1.0 / (s * RING_SPACING)) + np.float32(RING_WARP) * warp
    phase = rings - np.floor(rings)
    # latewood: a narrow dark band at the end of each year (asymmetric profile)
    latewood = ops.smoothstep(phase, 0.55, 0.85) * (1.0 - ops.smoothstep(phase, 0.9, 1.0))
    fibres = noise.fbm(position, scale=s * FIBRE_SIZE, seed=seed + 12, octaves=2, stretch=stretch)
    mix = np.clip(np.float32(0.8) * latewood + np.float32(0.4) * (fibres - np.float32(0.5)), 0, 1)
    base = ops.lerp(
        np.broadcast_to(np.asarray(EARLYWOOD_COLOR, np.float32), position.shape),
        np.broadcast_to(np.asarray(LATEWOOD_COLOR, np.float32), position.shape),
        mix,
    )
    # latewood bands are about a third of a ring wide; fibres are FIBRE_SIZE across the grain
    ring_depth = RING_DEPTH * resolved(s * RING_SPACING / 3.0, texel_size)
    fibre_depth = FIBRE_DEPTH * resolved(s * FIBRE_SIZE, texel_size)
    height = -np.float32(ring_depth) * latewood + np.float32(fibre_depth) * (
        fibres - np.float32(0.5)
    )
    height += np.float32(0.5 * ring_depth)
    roughness = np.float32(ROUGHNESS) + np.float32(0.1) * latewood
    return MaterialSample(
        base_color=np.clip(base, 0.02, 0.9).astype(np.float32),
        roughness=np.clip(roughness, 0.0, 1.0).astype(np.float32),
        height=height.astype(np.float32),
        relief_depth=RELIEF_DEPTH,
    )
