"""Ambient occlusion: the cosine-weighted fraction of the hemisphere that is open.

Thesis 3.4/4.1: AO drives dirt (crevices) and dust (sheltered places); it is *stage-aware*
here, the ray scene holds the mesh and the neighbours that can shade it.

Sampling: a few jittered-stratified cosine-weighted patterns of ``rays`` directions are drawn
once from ``rng``, each under a few random azimuths (the *direction sets*); every point picks
one set, turned onto its normal. Points keep stratification (low noise at 64 rays) while
neighbouring texels decorrelate. Turning a set costs one small matmul per point; points on flat
panels share bit-identical normals, so their sets are turned once per normal and only looked
up. Ray generation thus stays a small fraction of the embree time, and runs in a background
thread while the previous batch is traced.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from usdwear.progress import report
from usdwear.raytrace import RayScene

#: number of distinct stratified direction patterns points choose from
PATTERN_COUNT = 32
#: random azimuths each pattern is turned by: PATTERN_COUNT * ROTATIONS direction sets
ROTATIONS = 8
SET_COUNT = PATTERN_COUNT * ROTATIONS
#: points sharing one normal needed before its direction sets are turned into world space once
MIN_SHARED_POINTS = 256
#: at most this many shared-normal tables (each SET_COUNT x rays x 3 floats)
MAX_SHARED_GROUPS = 256
#: shading normals closer than this (cosine) to the geometric normal need no mirroring
LEANING_COS = 0.999999
#: rays traced per batch (bounds memory; large enough to keep both embree threads busy)
BATCH_RAYS = 1 << 21


def _stratified_disc_patterns(rays: int, rng: np.random.Generator) -> np.ndarray:
    """(PATTERN_COUNT, rays, 3) float32 cosine-weighted unit directions around +Z.

    Jittered strata on the unit square (a ``nx x ny`` grid, ``nx * ny = rays`` for a square
    number, otherwise a Latin-hypercube pairing), mapped with Malley's method (uniform disc
    projected up onto the hemisphere, which is cosine-weighted).
    """
    nx = int(math.isqrt(rays))
    if nx * nx == rays:
        cell_x, cell_y = np.meshgrid(np.arange(nx), np.arange(nx), indexing="xy")
        cell_x = np.broadcast_to(cell_x.ravel(), (PATTERN_COUNT, rays))
        cell_y = np.broadcast_to(cell_y.ravel(), (PATTERN_COUNT, rays))
        scale_x = scale_y = nx
    else:
        cell_x = np.broadcast_to(np.arange(rays), (PATTERN_COUNT, rays))
        cell_y = np.argsort(rng.random((PATTERN_COUNT, rays)), axis=1)
        scale_x = scale_y = rays
    jitter = rng.random((PATTERN_COUNT, rays, 2))
    s1 = (cell_x + jitter[..., 0]) / scale_x
    s2 = (cell_y + jitter[..., 1]) / scale_y
    radius = np.sqrt(s1)
    angle = 2.0 * np.pi * s2
    local = np.stack(
        [radius * np.cos(angle), radius * np.sin(angle), np.sqrt(np.maximum(0.0, 1.0 - s1))],
        axis=-1,
    )
    return local.astype(np.float32)


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (k, 3) float32 each, orthogonal to unit ``normals`` (k, 3).

    Branch-free orthonormal basis (Duff et al. 2017, "Building an orthonormal basis, revisited").
    """
    n = np.asarray(normals, dtype=np.float32)
    sign = np.where(n[:, 2] >= 0, np.float32(1.0), np.float32(-1.0))
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    tangent = np.stack([1.0 + sign * n[:, 0] * n[:, 0] * a, sign * b, -sign * n[:, 0]], axis=1)
    bitangent = np.stack([b, sign + n[:, 1] * n[:, 1] * a, -n[:, 1]], axis=1)
    return tangent.astype(np.float32), bitangent.astype(np.float32)


def _direction_sets(rays: int, rng: np.random.Generator) -> np.ndarray:
    """(SET_COUNT, rays, 3) float32: every pattern under :data:`ROTATIONS` random azimuths."""
    patterns = _stratified_disc_patterns(rays, rng)
    angle = rng.random((PATTERN_COUNT, ROTATIONS)) * (2.0 * np.pi)
    cos_a, sin_a = np.cos(angle)[..., None], np.sin(angle)[..., None]
    x, y, z = (patterns[:, None, :, i] for i in range(3))
    turned = np.stack(
        [
            cos_a * x - sin_a * y,
            sin_a * x + cos_a * y,
            np.broadcast_to(z, cos_a.shape[:2] + z.shape[2:]),
        ],
        axis=-1,
    )
    return turned.reshape(SET_COUNT, rays, 3).astype(np.float32)


def _frames(normals: np.ndarray) -> np.ndarray:
    """(k, 3, 3) float32 rows (tangent, bitangent, normal): local -> world is ``local @ frame``."""
    tangent, bitangent = tangent_frames(normals)
    return np.stack([tangent, bitangent, np.asarray(normals, np.float32)], axis=1)


def _shared_normals(normals: np.ndarray):
    """Group points whose normals are bit-identical and common.

    Returns (k,) int group per point (-1: not in a group) and (g, 3) float32 group normals.
    Groups smaller than :data:`MIN_SHARED_POINTS` are not worth a table.
    """
    bits = np.ascontiguousarray(normals, dtype=np.float32).view(np.uint32)
    key = bits[:, 0].astype(np.uint64) << np.uint64(42)
    key ^= bits[:, 1].astype(np.uint64) << np.uint64(21)
    key ^= bits[:, 2]
    unique, first, inverse, counts = np.unique(
        key, return_index=True, return_inverse=True, return_counts=True
    )
    big = np.flatnonzero(counts >= MIN_SHARED_POINTS)[:MAX_SHARED_GROUPS]
    remap = np.full(len(unique), -1, dtype=np.int32)
    remap[big] = np.arange(len(big))
    group = remap[inverse.ravel()]
    group_normals = np.asarray(normals, np.float32)[first[big]]
    # a hash collision would hand a point another normal's table: check, and drop those
    member = group >= 0
    same = np.zeros(len(normals), dtype=bool)
    same[member] = (normals[member] == group_normals[group[member]]).all(axis=1)
    group[member & ~same] = -1
    return group, group_normals


class OcclusionTracer:
    """AO rays of a set of surface points, traced for any subset of them.

    Every point's direction set is chosen once, from ``rng``, when the tracer is made, so a
    point's AO is the same whether it is traced alone, with a subset or with all points (embree
    answers every ray on its own). Arguments as :func:`ambient_occlusion`.
    """

    def __init__(
        self,
        origins: np.ndarray,
        normals: np.ndarray,
        scene: RayScene,
        *,
        rays: int = 64,
        max_distance: float,
        offset: float,
        rng: np.random.Generator | int | None = 0,
        offset_normals: np.ndarray | None = None,
    ):
        if int(rays) < 1:
            raise ValueError(f"rays = {rays!r}: must be a positive integer")
        self.rays = rays = int(rays)
        self.scene, self.max_distance = scene, max_distance
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.normals = normals = np.asarray(normals, dtype=np.float32).reshape(-1, 3)
        origins = np.asarray(origins, dtype=np.float32).reshape(-1, 3)
        self.count = count = len(origins)
        if count == 0:
            return
        self.sets = _direction_sets(rays, rng)  # (SET_COUNT, rays, 3) around +Z
        self.choice = rng.integers(0, SET_COUNT, size=count, dtype=np.int32)
        lift = normals if offset_normals is None else np.asarray(offset_normals, np.float32)
        self.lift = lift
        self.start = origins + np.float32(offset) * lift
        # only points whose shading normal leans away from the geometric one need the mirror
        if offset_normals is None:
            self.leaning = np.zeros(count, dtype=bool)
        else:
            self.leaning = np.einsum("kd,kd->k", normals, lift) < LEANING_COS

    def _directions(self, points, own, tables):
        """Origins and directions of the rays of ``points`` (a slice or an index array);
        ``own``: their shared-normal group (-1: none), ``tables`` the groups' turned sets."""
        choice = self.choice[points]
        shared = own >= 0
        if shared.all():
            d = tables[own, choice]
        else:
            d = np.matmul(self.sets[choice], _frames(self.normals[points]))  # (p, rays, 3)
            if shared.any():
                d[shared] = tables[own[shared], choice[shared]]
        lean = np.flatnonzero(self.leaning[points])
        if len(lean):
            g = self.lift[points][lean][:, :, None]  # (q, 3, 1)
            sub = d[lean]
            below = np.minimum(np.matmul(sub, g), 0.0)  # (q, rays, 1)
            d[lean] = sub - 2.0 * below * g.transpose(0, 2, 1)
        return np.repeat(self.start[points], self.rays, axis=0), d.reshape(-1, 3)

    def trace(self, points: np.ndarray | None = None) -> np.ndarray:
        """(p,) float32 AO of ``points`` (indices; None = every point), 1 = fully open."""
        rays = self.rays
        total = self.count if points is None else len(points)
        result = np.empty(total, dtype=np.float32)
        if total == 0:
            return result
        per_batch = max(1, BATCH_RAYS // rays)
        batches = [(s, min(total, s + per_batch)) for s in range(0, total, per_batch)]
        # flat panels share normals: their direction sets are turned into world space once per
        # normal (of the points traced now), and a point then only looks its set up (no
        # per-ray arithmetic); the rays are the same either way
        group, group_normals = _shared_normals(
            self.normals if points is None else self.normals[points]
        )
        tables = (
            np.matmul(self.sets[None], _frames(group_normals)[:, None])
            if len(group_normals)
            else None
        )

        def directions(batch):
            lo, hi = batch
            chosen = slice(lo, hi) if points is None else points[lo:hi]
            return self._directions(chosen, group[lo:hi], tables)

        with ThreadPoolExecutor(1) as producer:
            pending = producer.submit(directions, batches[0])
            for index, (lo, hi) in enumerate(batches):
                o, d = pending.result()
                if index + 1 < len(batches):
                    pending = producer.submit(directions, batches[index + 1])
                hit = self.scene.occluded(o, d, self.max_distance).reshape(hi - lo, rays)
                result[lo:hi] = 1.0 - np.count_nonzero(hit, axis=1) / np.float32(rays)
                report("bake rays", hi * rays, total * rays)
        return result


def ambient_occlusion(
    origins: np.ndarray,
    normals: np.ndarray,
    scene: RayScene,
    *,
    rays: int = 64,
    max_distance: float,
    offset: float,
    rng: np.random.Generator | int | None = 0,
    offset_normals: np.ndarray | None = None,
) -> np.ndarray:
    """Cosine-weighted ambient occlusion at surface points, 1 = fully open.

    Parameters
    ----------
    origins : (k, 3) float
        Surface points, same space and units as ``scene``.
    normals : (k, 3) float
        Unit shading normals; rays are spread over the hemisphere around them.
    scene : RayScene
        Everything that can occlude (the mesh itself and its neighbours); its ``workers`` are
        the ray-tracing threads.
    rays : int
        Rays per point (>= 1). Perfect squares get a jittered grid.
    max_distance : float
        Occluders farther than this (stage units) do not count.
    offset : float
        Rays start this far off the surface (stage units) to avoid self-hits; scale it with the
        scene size (e.g. 1e-4 of its bounding diagonal).
    rng : numpy Generator or int seed
        Source of the sampling patterns; the same seed gives the same result.
    offset_normals : (k, 3) float, optional
        Unit geometric normals. When given, origins move along them (instead of ``normals``)
        and ray directions below the geometric tangent plane are mirrored above it, so smooth
        shading normals on coarse facets do not make a surface occlude itself.

    Returns
    -------
    (k,) float32 in [0, 1]
    """
    tracer = OcclusionTracer(
        origins,
        normals,
        scene,
        rays=rays,
        max_distance=max_distance,
        offset=offset,
        rng=rng,
        offset_normals=offset_normals,
    )
    return tracer.trace()
