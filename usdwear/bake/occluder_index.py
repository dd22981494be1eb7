"""The stage's occluders indexed by their world-space bounds, built once per stage.

Stage-aware AO reads the occluder triangles within ``reach`` of a mesh's bounds
(:func:`usdwear.bake.baker.occluder_triangles`). Testing every triangle of the stage for
every mesh is O(meshes x scene triangles); on a layout of a thousand props that is minutes
for nothing. :class:`OccluderIndex` holds each occluder's bounds once, finds the meshes that
can be within reach through a KD-tree over their bound centres (``scipy.spatial.cKDTree``),
and keeps each occluder's triangle corners and their boxes so they are computed once.

The selection is *exact*, not approximate: a triangle's box lies inside its mesh's box, so a
mesh whose box misses the grown bounds holds no triangle that meets them. The triangles
returned are the very ones, in the very order (occluders in the order given, then their
triangles), that testing every triangle gives: same bytes, same bake key.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from usdwear.arrays.mesh import MeshGeometry

#: an occluder whose bound radius exceeds this many times the median is tested against every
#: query directly (a floor or a terrain would otherwise widen every KD-tree search)
LARGE_RADIUS_FACTOR = 8.0


def _finite_bounds(geometry: MeshGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the corners of ``geometry``'s triangles, NaN coordinates left out: every
    triangle a box test can select (NaN compares false) lies inside them."""
    used = geometry.points[np.unique(geometry.triangles)]
    nan = np.isnan(used)
    return np.where(nan, np.inf, used).min(axis=0), np.where(nan, -np.inf, used).max(axis=0)


class OccluderIndex:
    """Occluders of one stage and their world-space bounds (stage units).

    Parameters
    ----------
    occluders : sequence of MeshGeometry
        Every mesh that may shade another (``usdwear.usd.geometry.scene_meshes``), in a
        deterministic order; meshes without triangles are never selected.

    The index is read-only once built, safe to share between threads (``--jobs``) and
    picklable (a worker process rebuilds its corner cache).
    """

    def __init__(self, occluders: Sequence[MeshGeometry]):
        self.occluders = tuple(occluders)
        count = len(self.occluders)
        self.lo = np.full((count, 3), np.inf)
        self.hi = np.full((count, 3), -np.inf)
        for k, geometry in enumerate(self.occluders):
            if geometry.triangle_count:
                self.lo[k], self.hi[k] = _finite_bounds(geometry)
        self._path_index = {g.prim_path: k for k, g in enumerate(self.occluders)}
        filled = np.flatnonzero(np.all(self.lo <= self.hi, axis=1))
        centres = (self.lo[filled] + self.hi[filled]) / 2
        radii = np.linalg.norm(self.hi[filled] - self.lo[filled], axis=1) / 2
        limit = LARGE_RADIUS_FACTOR * float(np.median(radii)) if len(radii) else 0.0
        large = radii > limit
        #: indices tested against every query (large meshes), ascending
        self._large = filled[large]
        self._small = filled[~large]
        self._small_radius = float(radii[~large].max()) if (~large).any() else 0.0
        self._tree = cKDTree(centres[~large]) if (~large).any() else None
        self._corners: dict[int, tuple] = {}
        self._lock = threading.Lock()

    def __getstate__(self) -> dict:
        # picklable for process pools and Dask workers: the lock and the corner cache stay
        state = dict(self.__dict__)
        del state["_lock"]
        state["_corners"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self.occluders)

    def __iter__(self):
        return iter(self.occluders)

    def __getitem__(self, k: int) -> MeshGeometry:
        return self.occluders[k]

    def index_of(self, prim_path: str) -> int | None:
        """Position of the occluder read from ``prim_path``, or None."""
        return self._path_index.get(str(prim_path))

    def near(self, lo, hi, reach: float) -> np.ndarray:
        """(k,) int64 ascending indices of the occluders whose bounds meet the box
        ``[lo - reach, hi + reach]`` (``lo``, ``hi``: (3,) world-space corners)."""
        lo = np.asarray(lo, dtype=np.float64) - reach
        hi = np.asarray(hi, dtype=np.float64) + reach
        candidates = [self._large]
        if self._tree is not None:
            # any box that meets the grown box has its centre within this distance of its centre
            radius = float(np.linalg.norm(hi - lo)) / 2 + self._small_radius
            found = self._tree.query_ball_point((lo + hi) / 2, r=radius * (1 + 1e-9))
            candidates.append(self._small[np.asarray(found, dtype=np.int64)])
        chosen = np.concatenate(candidates).astype(np.int64)
        meets = np.all((self.hi[chosen] >= lo) & (self.lo[chosen] <= hi), axis=1)
        return np.sort(chosen[meets])

    def corners(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(corners, tri_lo, tri_hi)`` of occluder ``k``: (m, 3, 3) float64 triangle corners
        and each triangle's (m, 3) bounds, computed once per index."""
        found = self._corners.get(k)
        if found is None:
            corners = self.occluders[k].corner_positions()
            found = (corners, corners.min(axis=1), corners.max(axis=1))
            with self._lock:
                found = self._corners.setdefault(k, found)
        return found

    def triangles(
        self, geometry: MeshGeometry, reach: float, *, exclude: str | None = None
    ) -> np.ndarray:
        """(k, 3, 3) float64 corners of the occluder triangles whose box meets ``geometry``'s
        bounds grown by ``reach``, occluders in index order, then their triangles. Skips
        ``geometry`` itself and the occluder read from ``exclude`` (a prim path)."""
        lo, hi = geometry.bounds()
        grown_lo, grown_hi = lo - reach, hi + reach
        skipped = self.index_of(exclude) if exclude is not None else None
        kept = []
        for k in self.near(lo, hi, reach):
            if k == skipped or self.occluders[k] is geometry:
                continue
            corners, tri_lo, tri_hi = self.corners(int(k))
            meets = np.all((tri_hi >= grown_lo) & (tri_lo <= grown_hi), axis=1)
            if meets.any():
                kept.append(corners[meets])
        if not kept:
            return np.zeros((0, 3, 3), dtype=np.float64)
        return np.concatenate(kept)

    def excluding(self, prim_path: str) -> OccludersOf:
        """This index seen from the mesh at ``prim_path``: every occluder but that mesh."""
        return OccludersOf(self, str(prim_path))


class OccludersOf:
    """An :class:`OccluderIndex` without one mesh (the mesh being baked): what
    :func:`usdwear.pipeline.tasks.occluders_for` hands the bake and its key."""

    def __init__(self, index: OccluderIndex, exclude: str):
        self.index = index
        self.exclude = exclude

    def triangles(self, geometry: MeshGeometry, reach: float) -> np.ndarray:
        """See :meth:`OccluderIndex.triangles`."""
        return self.index.triangles(geometry, reach, exclude=self.exclude)

    def __iter__(self):
        return (g for g in self.index.occluders if g.prim_path != self.exclude)

    def __len__(self) -> int:
        return len(self.index) - (self.index.index_of(self.exclude) is not None)
