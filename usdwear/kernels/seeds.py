"""Named noise streams: the one table every noise of the materials and wear layers draws from.

A mesh has one pattern seed (``wear:seed`` hashed with its path under the root); each noise
takes ``stream(seed, name)`` = that seed plus its name's offset below, so two noises never draw
the same stream by accident (``tests/test_wear_noise_ops.py`` proves the offsets distinct, the
worley lattice's own salt included). Add a noise: add a name with an offset nobody uses.
The offsets are the ones the look was tuned with; changing one changes that noise's pattern.
"""

from __future__ import annotations

#: offset from the mesh's pattern seed of each single noise
STREAMS: dict[str, int] = {
    # materials (usdwear.materials)
    "cement.pores": 0,
    "cement.aggregate": 1,
    "cement.variation": 2,
    "cement.grit": 3,
    "wood.warp": 11,
    "wood.fibres": 12,
    "paint.variation": 21,
    "paint.orange_peel": 22,
    "paint.roller": 23,
    "grime.stain": 31,
    "grime.film": 32,
    "grime.deposit": 33,
    "grime.dust": 41,
    # wear layers (usdwear.wear.layers)
    "edge.blotches": 101,
    "edge.chips": 102,
    "edge.grain": 103,
    "stairs.grunge": 104,
    "dirt.grunge": 105,
    "dust.noise": 106,
    "usage.slope_grunge": 107,
    "dirt.band_shift": 108,
    "walk.rub": 109,
}

#: families of noises: (first offset, stride, most members); member k of a family takes
#: ``first + stride * k``; a scratch family's patch noise is its line noise's offset + 1
FAMILIES: dict[str, tuple[int, int, int]] = {
    "scratches.random.lines": (110, 2, 3),
    "scratches.random.patches": (111, 2, 3),
    "scratches.climb.lines": (120, 2, 2),
    "scratches.climb.patches": (121, 2, 2),
}


def stream(seed: int, name: str, member: int = 0) -> int:
    """The seed of the noise ``name`` (a key of :data:`STREAMS`, or of :data:`FAMILIES` with
    ``member`` in ``range(most)``) for a mesh whose pattern seed is ``seed``."""
    if name in STREAMS:
        if member:
            raise ValueError(f"noise stream {name!r} is a single noise, not a family")
        return int(seed) + STREAMS[name]
    try:
        first, stride, most = FAMILIES[name]
    except KeyError:
        raise KeyError(f"no noise stream {name!r} in usdwear.kernels.seeds") from None
    if not 0 <= member < most:
        raise ValueError(f"noise family {name!r} has members 0..{most - 1}, not {member}")
    return int(seed) + first + stride * member


def offsets() -> dict[tuple[str, int], int]:
    """Every stream's offset by (name, member): what the test checks for clashes."""
    found = {(name, 0): offset for name, offset in STREAMS.items()}
    for name, (first, stride, most) in FAMILIES.items():
        for member in range(most):
            found[(name, member)] = first + stride * member
    return found
