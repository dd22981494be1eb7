"""Wood: the second under-material (thesis 3.1.2, fig. 3.6b), with a grain direction.

**Grain axis**: the grain (fibres, long axis of the growth rings) runs along the object-space
axis ``grain_axis`` (0 = X, the default, 1 = Y, 2 = Z). Growth rings are concentric around a
virtual log axis parallel to it, so a board cut along X shows long bands on its faces and arcs
on its end grain, continuously across every UV seam. Every number of the look is a field of
:class:`usdwear.look.WoodLook`.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import noise, ops, seeds
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.look import DEFAULT_LOOK, WoodLook
from usdwear.materials.sample import MaterialSample, check_position, resolved

#: default grain axis (object-space X)
GRAIN_AXIS = 0


def grain_stretch(grain_axis: int, stretch: float) -> tuple[float, float, float]:
    """Per-axis stretch for :func:`usdwear.kernels.noise.fbm` that makes features ``stretch``
    times longer along object-space axis ``grain_axis``."""
    if grain_axis not in (0, 1, 2):
        raise ValueError(f"grain_axis must be 0 (X), 1 (Y) or 2 (Z), got {grain_axis!r}")
    axes = [1.0, 1.0, 1.0]
    axes[grain_axis] = float(stretch)
    return tuple(axes)


def _mean_latewood(look: WoodLook) -> np.float32:
    """Mean of the latewood profile over one ring (what a texel wider than the rings sees)."""
    phase = (np.arange(1024, dtype=np.float32) + np.float32(0.5)) / np.float32(1024)
    profile = ops.smoothstep(phase, *look.latewood_rise) * (
        1.0 - ops.smoothstep(phase, *look.latewood_fall)
    )
    return np.float32(profile.mean())


def _wear_relief(fibres, latewood, warp, fibre_depth: float, ring_depth: float, look: WoodLook):
    """What the wear reads of wood (:attr:`MaterialSample.wear_relief`): the fibres and the
    figure, and only ``look.wear_rings`` of the ring grooves, so paint wears where hands and
    feet go, breaking along the grain, never in bars a growth ring apart. (N, N) in [0, 1]."""
    height = np.float32(fibre_depth) * (fibres - np.float32(0.5))
    height += np.float32(look.wear_rings * ring_depth) * (np.float32(0.5) - latewood)
    height += np.float32(0.5 * look.relief_depth) * (warp - np.float32(0.5))
    relief = height * np.float32(1.0 / look.relief_depth) + np.float32(0.5)
    return np.clip(relief, 0.0, 1.0).astype(np.float32)


def wood(
    position: np.ndarray,
    *,
    pattern_scale: float,
    seed: int,
    grain_axis: int = GRAIN_AXIS,
    texel_size: float = 0.0,
    look: WoodLook = DEFAULT_LOOK.materials.wood,
    workers: int = DEFAULT_WORKERS,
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
    look : WoodLook
        Colours, ring and fibre sizes, depths and roughness.
    workers : int
        Noise threads (>= 1); the result does not depend on it.

    Returns
    -------
    MaterialSample with albedo within ~0.05-0.45 linear, height in metres.
    """
    position = check_position(position)
    s = float(pattern_scale)
    stretch = grain_stretch(grain_axis, look.grain_stretch)
    across = [a for a in range(3) if a != grain_axis]
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x600D])
    angle = rng.uniform(0, 2 * np.pi)
    centre = (look.log_offset * s * np.array([np.cos(angle), np.sin(angle)])).astype(np.float32)
    a = position[..., across[0]] - centre[0]
    b = position[..., across[1]] - centre[1]
    radius = np.sqrt(a * a + b * b)
    warp = noise.fbm(
        position,
        scale=s * look.warp_size,
        seed=seeds.stream(seed, "wood.warp"),
        octaves=3,
        stretch=stretch,
        workers=workers,
    )
    rings = radius * np.float32(1.0 / (s * look.ring_spacing)) + np.float32(look.ring_warp) * warp
    phase = rings - np.floor(rings)
    # latewood: a narrow dark band at the end of each year (asymmetric profile)
    latewood = ops.smoothstep(phase, *look.latewood_rise) * (
        1.0 - ops.smoothstep(phase, *look.latewood_fall)
    )
    fibres = noise.fbm(
        position,
        scale=s * look.fibre_size,
        seed=seeds.stream(seed, "wood.fibres"),
        octaves=2,
        stretch=stretch,
        workers=workers,
    )
    # prefiltered colour: bands and fibres the map cannot hold fade to their mean (they would
    # alias into stripes), as their relief does below
    ring_visible = np.float32(resolved(s * look.ring_spacing / 3.0, texel_size))
    fibre_visible = np.float32(resolved(s * look.fibre_size, texel_size))
    shown = ring_visible * latewood + (np.float32(1.0) - ring_visible) * _mean_latewood(look)
    mix = np.clip(
        np.float32(look.latewood_tone) * shown
        + np.float32(look.fibre_tone) * fibre_visible * (fibres - np.float32(0.5))
        + np.float32(look.figure_tone) * (warp - np.float32(0.5)),
        0,
        1,
    )
    base = ops.lerp(
        np.broadcast_to(np.asarray(look.earlywood_color, np.float32), position.shape),
        np.broadcast_to(np.asarray(look.latewood_color, np.float32), position.shape),
        mix,
    )
    # latewood bands are about a third of a ring wide; fibres are fibre_size across the grain
    ring_depth = look.ring_depth * resolved(s * look.ring_spacing / 3.0, texel_size)
    fibre_depth = look.fibre_depth * resolved(s * look.fibre_size, texel_size)
    height = -np.float32(ring_depth) * latewood + np.float32(fibre_depth) * (
        fibres - np.float32(0.5)
    )
    height += np.float32(0.5 * ring_depth)
    roughness = np.float32(look.roughness) + np.float32(look.latewood_roughness) * shown
    wear_relief = _wear_relief(fibres, latewood, warp, fibre_depth, ring_depth, look)
    return MaterialSample(
        base_color=np.clip(base, 0.02, 0.9).astype(np.float32),
        roughness=np.clip(roughness, 0.0, 1.0).astype(np.float32),
        height=height.astype(np.float32),
        relief_depth=look.relief_depth,
        wear_relief=wear_relief,
    )
