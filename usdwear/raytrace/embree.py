"""``RayScene``: batched occlusion and intersection queries on embree (via embreex).

embreex runs one batch single-threaded but releases the GIL, so a batch is split into chunks
run on a thread pool: on two cores this is about 1.7x one thread. The pool size is the
scene's ``workers`` argument (the commands get it from :mod:`usdwear.threads`); results
never depend on it.

Nor on the CPU: embree picks its kernels (SSE4.2, AVX, AVX2, AVX-512) by the CPU it runs on,
and their barycentrics and distances differ in the last bits (up to 2 ULP of float32), which
moved wood rings and normal maps by a code or two between machines. So embree only says which
triangle a ray hits; :meth:`RayScene.intersect` computes where, from that triangle's corners in
float64 with elementwise operations in a fixed order (IEEE-rounded the same everywhere).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from usdwear.threads import available_cores

#: rays per embree call; large enough to amortise the call, small enough to balance threads
CHUNK_RAYS = 1 << 16


def checked_workers(workers: int | None) -> int:
    """``workers`` as a thread count >= 1; ``None`` = every core this process may run on.

    Raises
    ------
    ValueError
        ``workers`` is neither None nor a whole number >= 1 (the message names ``workers``).
    """
    if workers is None:
        return available_cores()
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers = {workers!r}: must be a whole number >= 1 (threads) or None")
    return int(workers)


@dataclass(frozen=True)
class RayHits:
    """Closest hits of a ray batch.

    Attributes
    ----------
    triangle : (k,) int32
        Triangle index within its mesh, -1 for a miss.
    mesh : (k,) int32
        Index of the mesh (order of ``RayScene`` construction), -1 for a miss.
    u, v : (k,) float32
        Barycentrics of the hit: the point is ``(1-u-v)*p0 + u*p1 + v*p2``.
    distance : (k,) float32
        Ray parameter of the hit (in units of the direction's length), ``inf`` for a miss.

    ``u``, ``v`` and ``distance`` are the ray's crossing with the hit triangle's plane,
    computed in float64 from the float32 corners and ray, then rounded: the same bytes on every
    CPU (see the module).
    """

    triangle: np.ndarray
    mesh: np.ndarray
    u: np.ndarray
    v: np.ndarray
    distance: np.ndarray


class RayScene:
    """Static triangle scene for batched ray queries.

    Parameters
    ----------
    meshes : sequence of (vertices, triangles)
        ``vertices`` (n, 3) float, ``triangles`` (m, 3) int. Converted to float32 / int32.
    workers : int or None
        Threads for ray batches; ``None`` = every core this process may run on. Results are
        the same for any count.
    """

    def __init__(self, meshes, *, workers: int | None = None):
        self.workers = checked_workers(workers)
        self._scene = rtcore_scene.EmbreeScene()
        self._keep = []  # embree reads the buffers in place: keep them alive with the scene
        self.triangle_counts = []
        for vertices, triangles in meshes:
            vertices = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
            triangles = np.ascontiguousarray(triangles, dtype=np.int32).reshape(-1, 3)
            if len(triangles) == 0:
                # keep mesh numbering aligned with the caller's list
                vertices = np.zeros((3, 3), np.float32)
                triangles = np.zeros((0, 3), np.int32)
                self.triangle_counts.append(0)
                self._keep.append(None)
                continue
            TriangleMesh(self._scene, vertices, triangles)
            self._keep.append((vertices, triangles))
            self.triangle_counts.append(len(triangles))
        self._geom_to_mesh = np.array(
            [i for i, k in enumerate(self._keep) if k is not None] or [-1], dtype=np.int32
        )
        self._empty = all(k is None for k in self._keep)
        # every mesh's triangle corners, for the hit positions (built at the first intersect)
        self._corner_table = None
        offsets = np.cumsum([0] + [len(k[1]) for k in self._keep if k is not None])
        self._first_triangle = offsets[:-1].astype(np.int64)

    def _corners(self) -> np.ndarray:
        """(m, 3, 3) float32 corners of every triangle, meshes in construction order."""
        if self._corner_table is None:
            self._corner_table = np.concatenate(
                [v[t] for v, t in (k for k in self._keep if k is not None)]
            )
        return self._corner_table

    def _chunks(self, count: int):
        return [(s, min(s + CHUNK_RAYS, count)) for s in range(0, count, CHUNK_RAYS)]

    def _map(self, fn, count: int):
        chunks = self._chunks(count)
        if self.workers == 1 or len(chunks) == 1:
            for chunk in chunks:
                fn(*chunk)
            return
        with ThreadPoolExecutor(self.workers) as pool:
            list(pool.map(lambda c: fn(*c), chunks))

    @staticmethod
    def _rays(origins, directions, max_distance):
        """Contiguous float32 (k, 3) origins and directions and (k,) finite max distances."""
        origins = np.ascontiguousarray(origins, dtype=np.float32).reshape(-1, 3)
        directions = np.ascontiguousarray(directions, dtype=np.float32).reshape(-1, 3)
        dists = np.broadcast_to(np.asarray(max_distance, np.float32), (len(origins),))
        # embree wants a finite tfar
        return origins, directions, np.ascontiguousarray(np.minimum(dists, np.float32(1e30)))

    def occluded(self, origins, directions, max_distance=np.inf) -> np.ndarray:
        """(k,) bool: does each ray hit anything within ``max_distance``.

        ``origins``, ``directions`` : (k, 3); ``max_distance`` : float or (k,).
        """
        origins, directions, dists = self._rays(origins, directions, max_distance)
        count = len(origins)
        result = np.zeros(count, dtype=bool)
        if self._empty or count == 0:
            return result

        def run(start, stop):
            hit = self._scene.run(
                origins[start:stop],
                directions[start:stop],
                query="OCCLUDED",
                dists=dists[start:stop].copy(),
            )
            result[start:stop] = hit != -1

        self._map(run, count)
        return result

    def intersect(self, origins, directions, max_distance=np.inf) -> RayHits:
        """Closest hit of each ray within ``max_distance`` (see :class:`RayHits`)."""
        origins, directions, dists = self._rays(origins, directions, max_distance)
        count = len(origins)
        triangle = np.full(count, -1, np.int32)
        mesh = np.full(count, -1, np.int32)
        u = np.zeros(count, np.float32)
        v = np.zeros(count, np.float32)
        distance = np.full(count, np.inf, np.float32)
        if self._empty or count == 0:
            return RayHits(triangle, mesh, u, v, distance)
        table = self._corners()  # built here, not by the threads at once

        def run(start, stop):
            out = self._scene.run(
                origins[start:stop],
                directions[start:stop],
                output=1,
                dists=dists[start:stop].copy(),
            )
            prim = out["primID"]
            hit = prim != -1
            sl = slice(start, stop)
            triangle[sl] = prim
            geom = np.maximum(out["geomID"], 0)
            mesh[sl] = np.where(hit, self._geom_to_mesh[geom], -1)
            rows = np.flatnonzero(hit)
            corners = table[self._first_triangle[geom[rows]] + prim[rows]]
            hu, hv, ht = _crossing(origins[start:stop][rows], directions[start:stop][rows], corners)
            u[start + rows], v[start + rows], distance[start + rows] = hu, hv, ht

        self._map(run, count)
        return RayHits(triangle, mesh, u, v, distance)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) dot products of (k, 3) rows, summed x + y + z (a fixed order, no BLAS, no SIMD
    reduction)."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k, 3) cross products of (k, 3) rows, spelled out."""
    return np.stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ],
        axis=1,
    )


def _crossing(origins, directions, corners):
    """Barycentrics ``u``, ``v`` and ray parameter ``t`` (each (k,) float32) where rays
    ``origins + t directions`` (k, 3) cross the planes of triangles ``corners`` (k, 3, 3).

    Moeller-Trumbore in float64: only IEEE-rounded elementwise operations, so the same bytes
    on any CPU and numpy SIMD target. Embree found the hits, so no determinant is zero.
    """
    o = origins.astype(np.float64)
    d = directions.astype(np.float64)
    p = corners.astype(np.float64)
    e1, e2, s = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], o - p[:, 0]
    pv = _cross(d, e2)
    qv = _cross(s, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        det = _dot(e1, pv)
        u = _dot(s, pv) / det
        v = _dot(d, qv) / det
        t = _dot(e2, qv) / det
    return u.astype(np.float32), v.astype(np.float32), t.astype(np.float32)
