"""The wear meshes walkers walk on: rays cast down onto them, and their texels in the world.

Rays go through :class:`usdwear.raytrace.RayScene` (embree), as the bake's do; texels are
mapped to the surface by the bake's own UV lookup (:func:`usdwear.bake.lookup.texel_lookup`),
so a usage map lines up texel for texel with what ``process`` bakes at that resolution.
Everything here is in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.arrays.mesh import MeshGeometry
from usdwear.bake.lookup import texel_lookup
from usdwear.kernels.fixedmath import dot3
from usdwear.raytrace import RayScene

#: a footstep is cast down from this far above the route (routes run on or just above the
#: walked surfaces), metres
CAST_LIFT = 0.5
#: and finds the surface at most this far below the route
CAST_DROP = 0.6
#: a hand grip touches a surface within this distance, metres
GRIP_REACH = 0.1
#: directions a grip probes for a surface (the 6 axes and the 8 diagonals)
_PROBES = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
    + [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)],
    dtype=np.float64,
)
_PROBES /= np.linalg.norm(_PROBES, axis=1, keepdims=True)


@dataclass(frozen=True, eq=False)
class TexelPoints:
    """Where the texels of one mesh's ``resolution``-square map lie, in world metres.

    ``position`` (k, 3) of the lookup's samples; :meth:`expand` spreads (k,) values onto the
    (N, N) map, dilated past the UV islands like every bake map (row 0 = top).
    """

    position: np.ndarray
    lookup: object

    def expand(self, values: np.ndarray) -> np.ndarray:
        return self.lookup.expand(np.asarray(values, dtype=np.float32), 0.0)


def texel_points(geometry: MeshGeometry, resolution: int, *, workers=None) -> TexelPoints:
    """The world position in metres of every sampled texel of a ``resolution`` map."""
    lookup = texel_lookup(geometry, resolution, workers=workers)
    corners = geometry.points[geometry.triangles[lookup.sample_triangle]]  # (k, 3, 3)
    b1 = lookup.sample_barycentric[:, 0:1].astype(np.float64)
    b2 = lookup.sample_barycentric[:, 1:2].astype(np.float64)
    position = (1.0 - b1 - b2) * corners[:, 0] + b1 * corners[:, 1] + b2 * corners[:, 2]
    return TexelPoints(position * float(geometry.meters_per_unit), lookup)


class WalkedSurfaces:
    """Ray queries on a set of meshes, in metres.

    Parameters
    ----------
    geometries : sequence of MeshGeometry (world space, stage units)
    up : (3,) unit world up
    workers : ray threads (None: every core); results never depend on it
    """

    def __init__(self, geometries, up, *, workers=None):
        self.up = np.asarray(up, dtype=np.float64)
        self.scene = RayScene(
            [(g.points * float(g.meters_per_unit), g.triangles) for g in geometries],
            workers=workers,
        )

    def cast_down(self, points: np.ndarray) -> np.ndarray:
        """(k,) height along up of the first surface below each point (cast from
        :data:`CAST_LIFT` above it, found at most :data:`CAST_DROP` below it), NaN: none."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        origins = points + CAST_LIFT * self.up
        directions = np.broadcast_to(-self.up, origins.shape)
        hits = self.scene.intersect(origins, directions, CAST_LIFT + CAST_DROP)
        height = dot3(origins, self.up) - hits.distance.astype(np.float64)
        return np.where(hits.triangle >= 0, height, np.nan)

    def touched(self, points: np.ndarray, reach: float = GRIP_REACH) -> np.ndarray:
        """(k,) bool: a surface lies within ``reach`` of each point (probed along 14 rays)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not len(points):
            return np.zeros(0, dtype=bool)
        origins = np.repeat(points, len(_PROBES), axis=0)
        directions = np.tile(_PROBES, (len(points), 1))
        hit = self.scene.occluded(origins, directions, reach)
        return hit.reshape(len(points), len(_PROBES)).any(axis=1)
