"""Analytic BakedMaps for the wear tests and the wear benchmark (no baker involved).

UV layout of every map: two triangles over the unit UV square, tri 0 = (0,0) (1,0) (1,1),
tri 1 = (0,0) (1,1) (0,1); texel centre ``u = (c + .5) / N``, ``t = 1 - (r + .5) / N``.
"""

from __future__ import annotations

import numpy as np

from usdwear.arrays.baked import BakedMaps

#: stair profile along t (arc length in metres, 1 m total): (length, kind)
STAIR_PROFILE = ((0.3, "tread"), (0.2, "riser"), (0.3, "tread"), (0.2, "riser"))
#: half-width of the curvature / AO features around the profile's corners, metres
EDGE_WIDTH = 0.015
CORNER_AO_WIDTH = 0.04


def uv_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, N) float64 u and t of texel centres (row 0 = top = t near 1)."""
    centres = (np.arange(n) + 0.5) / n
    u = np.broadcast_to(centres[None, :], (n, n))
    t = np.broadcast_to(1.0 - centres[:, None], (n, n))
    return u, t


def _two_triangle_lookup(u, t):
    lower = u >= t  # tri 0 = (0,0) (1,0) (1,1): b1 = u - t, b2 = t
    triangle = np.where(lower, 0, 1).astype(np.int32)
    b1 = np.where(lower, u - t, u)  # tri 1 = (0,0) (1,1) (0,1): b1 = u, b2 = t - u
    b2 = np.where(lower, t, t - u)
    return triangle, np.stack([b1, b2], axis=-1).astype(np.float32)


def make_maps(n, *, ao, curvature, world_normal, up_facing, position, texel_size) -> BakedMaps:
    u, t = uv_grid(n)
    triangle, bary = _two_triangle_lookup(u, t)
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    return BakedMaps(
        resolution=n,
        coverage=np.ones((n, n), dtype=bool),
        triangle=triangle,
        barycentric=bary,
        ao=f32(ao),
        curvature=f32(curvature),
        world_normal=f32(world_normal),
        up_facing=f32(up_facing),
        position=f32(position),
        texel_size=f32(np.broadcast_to(texel_size, (n, n))),
        meters_per_unit=1.0,
    )


def flat_maps(n: int, *, up: float = 1.0, size: float = 1.0) -> BakedMaps:
    """A flat open square (``size`` metres) with the given up_facing (1 floor, 0 wall)."""
    u, t = uv_grid(n)
    up = float(up)
    side = np.sqrt(max(0.0, 1.0 - up * up))
    normal = np.broadcast_to(np.array([0.0, -side, up]), (n, n, 3))
    # the surface spans u along X and t along the in-plane direction perpendicular to X
    tangent_t = np.array([0.0, up, side])
    position = u[..., None] * size * np.array([1.0, 0, 0]) + t[..., None] * size * tangent_t
    return make_maps(
        n,
        ao=np.ones((n, n)),
        curvature=np.zeros((n, n)),
        world_normal=normal,
        up_facing=np.full((n, n), up),
        position=position,
        texel_size=size / n,
    )


def stair_maps(n: int) -> BakedMaps:
    """Two steps unrolled along t (1 m), 1 m wide along u/X, Z up.

    Along t from the bottom: tread, riser (concave corner below it, convex nosing above it),
    tread, riser. Treads have up_facing 1, risers 0 (walls). Curvature is a smooth stripe of
    +0.8 at nosings and -0.8 at inner corners; AO dips to 0.45 in inner corners.
    """
    u, t = uv_grid(n)
    s = t * 1.0
    ends = np.cumsum([length for length, _ in STAIR_PROFILE])
    starts = ends - np.array([length for length, _ in STAIR_PROFILE])
    kinds = [kind for _, kind in STAIR_PROFILE]
    up = np.zeros((n, n))
    y = np.zeros((n, n))
    z = np.zeros((n, n))
    normal = np.zeros((n, n, 3))
    y0 = z0 = 0.0
    for start, end, kind in zip(starts, ends, kinds, strict=True):
        inside = (s >= start) & (s < end) if end < ends[-1] else (s >= start)
        along = s - start
        if kind == "tread":
            up[inside] = 1.0
            y[inside] = y0 + along[inside]
            z[inside] = z0
            normal[inside] = (0.0, 0.0, 1.0)
            y0 += end - start
        else:
            y[inside] = y0
            z[inside] = z0 + along[inside]
            normal[inside] = (0.0, -1.0, 0.0)
            z0 += end - start
    curvature = np.zeros((n, n))
    ao = np.ones((n, n))
    for corner, (before, after) in zip(
        ends[:-1], zip(kinds[:-1], kinds[1:], strict=True), strict=True
    ):
        bump = np.exp(-(((s - corner) / EDGE_WIDTH) ** 2))
        if before == "tread" and after == "riser":  # going up: inner corner
            curvature -= 0.8 * bump
            ao -= 0.55 * np.exp(-(((s - corner) / CORNER_AO_WIDTH) ** 2))
        else:  # riser to tread above: nosing
            curvature += 0.8 * bump
    position = np.stack([u * 1.0, y, z], axis=-1)
    return make_maps(
        n,
        ao=np.clip(ao, 0, 1),
        curvature=curvature,
        world_normal=normal,
        up_facing=up,
        position=position,
        texel_size=1.0 / n,
    )


def cylinder_maps(n: int, *, radius: float = 0.3, height: float = 1.0) -> BakedMaps:
    """An open vertical cylinder unwrapped around Z: column 0 and column N-1 meet at a seam."""
    u, t = uv_grid(n)
    angle = 2 * np.pi * u
    position = np.stack([radius * np.cos(angle), radius * np.sin(angle), t * height], axis=-1)
    normal = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(u)], axis=-1)
    return make_maps(
        n,
        ao=np.ones((n, n)),
        curvature=np.zeros((n, n)),
        world_normal=normal,
        up_facing=np.zeros((n, n)),
        position=position,
        texel_size=2 * np.pi * radius / n,
    )


def step_usage(n: int, value: float = 1.0) -> np.ndarray:
    """(N, N) float32 constant usage."""
    return np.full((n, n), value, dtype=np.float32)
