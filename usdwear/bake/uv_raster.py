"""UV overlap by rasterising UV triangles: a pure numpy kernel (no pxr, no paths).

Two UV islands that share texels would receive the same texture: wear painted on one shows
on the other. The check counts, for every texel centre of a modest ``N x N`` grid, how many
triangles cover it. A centre covered by two or more triangles is an overlap. Triangles that
merely share an edge do not overlap: a centre counts as covered only when it lies inside the
triangle by more than :data:`INSIDE_EPSILON` (in barycentric units), so centres on a shared
edge (or a shared corner) count for neither side.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from usdwear.bake import uv_raster_compiled

#: search the covering triangles with the compiled loop (the same bytes; False: the numpy
#: reference in chunks of candidate pairs)
USE_COMPILED = uv_raster_compiled.AVAILABLE
#: largest grid of the overlap check: 256^2 texels find overlaps larger than ~0.4 % of the UV
#: width, far below anything a 1024^2 wear texture would show, at CI speed
DEFAULT_RESOLUTION = 256
#: smallest grid :func:`check_resolution` picks (meshes with a handful of triangles)
MIN_RESOLUTION = 64
#: grid texels per side wanted per sqrt(triangle): islands of a mesh with m triangles are
#: about 1/sqrt(m) of the UV width, so this keeps ~16 texels across a typical island
TEXELS_PER_SQRT_TRIANGLE = 16
#: barycentric margin a texel centre must be inside a triangle by to count as covered
INSIDE_EPSILON = 1e-6
#: candidate (triangle, texel) pairs processed per chunk: bounds memory to ~100 MB
CHUNK_PAIRS = 2_000_000
#: UV triangles with a smaller doubled area are skipped (they cover no texel centre)
MIN_DOUBLE_AREA = 1e-14


def uv_coverage(uvs: np.ndarray, *, resolution: int = DEFAULT_RESOLUTION) -> np.ndarray:
    """How many triangles cover each texel centre.

    Parameters
    ----------
    uvs : (m, 3, 2) float
        UV of each triangle corner, ``st`` convention ((0, 0) = lower-left). Values outside
        [0, 1] are allowed; the parts outside the grid are ignored.
    resolution : int
        ``N``, texels per side.

    Returns
    -------
    (N, N) int32
        Coverage count per texel, row 0 = top (``t`` near 1), column 0 = ``u`` near 0.
    """
    n = int(resolution)
    counts = np.zeros(n * n, dtype=np.int64)
    tri = np.asarray(uvs, dtype=np.float64).reshape(-1, 3, 2) * n  # texel units
    _raster(counts, n, tri, np.zeros(tri.shape[0], dtype=np.int64))
    return counts.reshape(n, n).astype(np.int32)


def _raster(counts, n, tri, base) -> None:
    """Add the coverage of triangles ``tri`` ((m, 3, 2), texel units) to ``counts``; triangle
    k counts into ``counts[base[k] : base[k] + N*N]`` (one grid per mesh of a batch)."""
    if tri.shape[0] == 0:
        return
    keep, double_area, lo, width, pairs = _boxes(tri, n)
    tri, base = tri[keep], base[keep]
    start = 0
    order = np.arange(tri.shape[0])
    while start < order.size:
        # grow the chunk until it holds about CHUNK_PAIRS candidates (at least one triangle)
        cumulative = np.cumsum(pairs[start:])
        stop = start + max(1, int(np.searchsorted(cumulative, CHUNK_PAIRS, side="right")))
        _accumulate(
            counts, n, tri[start:stop], double_area[start:stop], lo[start:stop],
            width[start:stop], pairs[start:stop], base[start:stop],
        )  # fmt: skip
        start = stop


def _boxes(tri, n):
    """``(kept, double_area, lo, width, pairs)`` of triangles ``tri`` ((m, 3, 2), texel units):
    the indices of those with an area, and of each kept one its doubled signed area, the
    lower corner and width of the texel centres its bounding box holds (centres at i + 0.5)
    and how many those are."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    double_area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (
        c[:, 0] - a[:, 0]
    )
    kept = np.flatnonzero(np.isfinite(double_area) & (np.abs(double_area) > MIN_DOUBLE_AREA))
    lo = np.clip(np.ceil(tri[kept].min(axis=1) - 0.5), 0, n).astype(np.int64)  # (m, 2)
    hi = np.clip(np.floor(tri[kept].max(axis=1) - 0.5) + 1, 0, n).astype(np.int64)
    width = np.maximum(hi[:, 0] - lo[:, 0], 0)
    pairs = width * np.maximum(hi[:, 1] - lo[:, 1], 0)
    return kept, double_area[kept], lo, width, pairs


def _accumulate(counts, n, tri, double_area, lo, width, pairs, base) -> None:
    """Add the coverage of a chunk of triangles to ``counts`` (t-up rows of N*N texels from
    each triangle's ``base``)."""
    owner, index = _covered(n, tri, double_area, lo, width, pairs)
    if owner.size:
        counts += np.bincount(base[owner] + index, minlength=counts.size)


def _covered(n, tri, double_area, lo, width, pairs) -> tuple[np.ndarray, np.ndarray]:
    """``(triangle, texel)`` of every texel centre inside a triangle of a chunk: the
    triangle's index in the chunk and the texel's index in a t-up N*N grid."""
    total = int(pairs.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    owner = np.repeat(np.arange(tri.shape[0]), pairs)
    first = np.cumsum(pairs) - pairs
    local = np.arange(total) - first[owner]
    w = width[owner]
    x = lo[owner, 0] + local % w
    y = lo[owner, 1] + local // w
    px, py = x + 0.5, y + 0.5
    a, b, c = tri[owner, 0], tri[owner, 1], tri[owner, 2]
    # barycentric weights of the centre, sign-normalised by the triangle's orientation
    inv = 1.0 / double_area[owner]
    w_a = ((b[:, 0] - px) * (c[:, 1] - py) - (b[:, 1] - py) * (c[:, 0] - px)) * inv
    w_b = ((c[:, 0] - px) * (a[:, 1] - py) - (c[:, 1] - py) * (a[:, 0] - px)) * inv
    w_c = 1.0 - w_a - w_b
    inside = (w_a > INSIDE_EPSILON) & (w_b > INSIDE_EPSILON) & (w_c > INSIDE_EPSILON)
    # row 0 = top: texel row index is N - 1 - y
    return owner[inside], (n - 1 - y[inside]) * n + x[inside]


def shared_texels(uvs: np.ndarray, which: np.ndarray, *, resolution: int) -> np.ndarray:
    """(len(which),) bool: does triangle ``which[k]`` of ``uvs`` ((m, 3, 2)) cover a texel
    centre another triangle covers too (it overlaps another in UV space)."""
    n = int(resolution)
    counts = uv_coverage(uvs, resolution=n).reshape(-1)  # the t-up grid _covered indexes
    tri = np.asarray(uvs, dtype=np.float64).reshape(-1, 3, 2)[np.asarray(which)] * n
    shared = np.zeros(tri.shape[0], dtype=bool)
    keep, double_area, lo, width, pairs = _boxes(tri, n)
    owner, index = _covered(n, tri[keep], double_area, lo, width, pairs)
    shared[keep[np.unique(owner[counts[index] > 1])]] = True
    return shared


def check_resolution(triangle_count: int) -> int:
    """Grid size for the overlap check of a mesh with ``triangle_count`` triangles.

    The cost is ~(covered texels x 2), independent of the triangle count, so small meshes
    get a coarser grid: a power of two in [MIN_RESOLUTION, DEFAULT_RESOLUTION].
    """
    wanted = TEXELS_PER_SQRT_TRIANGLE * np.sqrt(max(int(triangle_count), 1))
    power = int(np.ceil(np.log2(wanted)))
    return int(np.clip(2**power, MIN_RESOLUTION, DEFAULT_RESOLUTION))


#: texel counters of one batch of :func:`overlap_fractions` (bounds its memory to ~32 MB)
BATCH_TEXELS = 4_000_000


def overlap_fractions(uv_sets, *, resolution: int | None = None) -> list[float]:
    """:func:`overlap_fraction` of each of ``uv_sets`` ((m_k, 3, 2) float each), computed in
    batches: the meshes of one grid size share one raster pass (one grid per mesh, so the
    values are those of one call per mesh), which saves the per-call cost on many small
    meshes."""
    results = [0.0] * len(uv_sets)
    groups: dict[int, list] = {}
    for k, uvs in enumerate(uv_sets):
        uvs = np.asarray(uvs, dtype=np.float64).reshape(-1, 3, 2)
        n = int(resolution) if resolution is not None else check_resolution(uvs.shape[0])
        groups.setdefault(n, []).append((k, uvs))
    for n, members in groups.items():
        step = max(1, BATCH_TEXELS // (n * n))
        for first in range(0, len(members), step):
            batch = members[first : first + step]
            counts = np.zeros(len(batch) * n * n, dtype=np.int64)
            tri = np.concatenate([uvs for _, uvs in batch]) * n
            sizes = [uvs.shape[0] for _, uvs in batch]
            base = np.repeat(np.arange(len(batch), dtype=np.int64) * n * n, sizes)
            _raster(counts, n, tri, base)
            for (k, _), grid in zip(batch, counts.reshape(len(batch), n * n), strict=True):
                covered = int(np.count_nonzero(grid))
                results[k] = int(np.count_nonzero(grid > 1)) / covered if covered else 0.0
    return results


def overlap_fraction(uvs: np.ndarray, *, resolution: int | None = None) -> float:
    """Fraction of covered texel centres that more than one triangle covers (0 = no overlap).

    Parameters
    ----------
    uvs : (m, 3, 2) float
        UV of each triangle corner.
    resolution : int, optional
        Grid size of :func:`uv_coverage`; by default :func:`check_resolution` of the mesh.

    Returns
    -------
    float in [0, 1]
    """
    if resolution is None:
        resolution = check_resolution(np.asarray(uvs).reshape(-1, 3, 2).shape[0])
    coverage = uv_coverage(uvs, resolution=resolution)
    covered = int(np.count_nonzero(coverage))
    if covered == 0:
        return 0.0
    return int(np.count_nonzero(coverage > 1)) / covered


#: candidate (triangle, texel) pairs per chunk of :func:`covering_triangles` (~200 MB peak)
LOOKUP_CHUNK_PAIRS = 1 << 21


def _chunk_candidates(tri, n, boxes, start: int, stop: int):
    """The best (texel, score, triangle, w_b, w_c) of each texel among candidate pairs
    ``start:stop`` (see :func:`covering_triangles`)."""
    keep, kept_area, lo, width, pairs, end = boxes
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    pair = np.arange(start, stop, dtype=np.int64)
    owner = np.searchsorted(end, pair, side="right")
    local = pair - (end[owner] - pairs[owner])
    x = lo[owner, 0] + local % width[owner]
    y = lo[owner, 1] + local // width[owner]
    k = keep[owner]
    px, py = x + 0.5, y + 0.5
    ta, tb, tc = a[k], b[k], c[k]
    area = kept_area[owner]
    w_a = ((tb[:, 0] - px) * (tc[:, 1] - py) - (tb[:, 1] - py) * (tc[:, 0] - px)) / area
    w_b = ((tc[:, 0] - px) * (ta[:, 1] - py) - (tc[:, 1] - py) * (ta[:, 0] - px)) / area
    w_c = ((ta[:, 0] - px) * (tb[:, 1] - py) - (ta[:, 1] - py) * (tb[:, 0] - px)) / area
    score = np.minimum(np.minimum(w_a, w_b), w_c)
    inside = np.flatnonzero(score >= 0.0)
    texel = (n - 1 - y[inside]) * n + x[inside]
    score, k = score[inside], k[inside]
    # the best candidate of each texel in this chunk
    order = np.lexsort((k, -score, texel))
    first = order[np.r_[True, texel[order][1:] != texel[order][:-1]]] if len(order) else order
    chosen = inside[first]
    return texel[first], score[first], k[first], w_b[chosen], w_c[chosen]


def _best_cover_in_chunks(tri, n, boxes, best, workers: int) -> None:
    """The numpy reference of the covering search: candidate (triangle, texel) pairs in
    chunks of :data:`LOOKUP_CHUNK_PAIRS` (on ``workers`` threads), merged into ``best``
    (``best_score``, ``best_triangle``, ``weights``) by the total order."""
    keep, kept_area, lo, width, pairs = boxes
    best_score, best_triangle, weights = best
    end = np.cumsum(pairs)
    chunk_boxes = (keep, kept_area, lo, width, pairs, end)
    total = int(end[-1]) if len(end) else 0
    chunks = [(s, min(total, s + LOOKUP_CHUNK_PAIRS)) for s in range(0, total, LOOKUP_CHUNK_PAIRS)]

    def merge(candidates) -> None:
        texel, score, k, w_b, w_c = candidates
        held = best_score[texel]
        better = (score > held) | ((score == held) & (k < best_triangle[texel]))
        texel = texel[better]
        best_score[texel] = score[better]
        best_triangle[texel] = k[better]
        weights[texel, 0] = w_b[better]
        weights[texel, 1] = w_c[better]

    if workers <= 1 or len(chunks) < 2:
        for start, stop in chunks:
            merge(_chunk_candidates(tri, n, chunk_boxes, start, stop))
    else:
        with ThreadPoolExecutor(workers) as pool:
            pending = deque()
            for start, stop in chunks:  # at most 2 * workers chunks in flight (memory)
                pending.append(pool.submit(_chunk_candidates, tri, n, chunk_boxes, start, stop))
                if len(pending) >= 2 * workers:
                    merge(pending.popleft().result())
            while pending:
                merge(pending.popleft().result())


def covering_triangles(
    uvs: np.ndarray, resolution: int, *, workers: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """The triangle whose UVs hold each texel centre, and the centre's barycentrics in it.

    The bake's UV lookup (:func:`usdwear.bake.lookup.texel_lookup`). Plain float64 numpy,
    elementwise in a fixed order, so the result is the same bytes on every CPU (the ray
    caster it replaces chose, and placed, by the CPU's SIMD width). A centre on a triangle's
    edge or corner (every weight >= 0) is covered; where several triangles hold one (a shared
    edge, overlapping UVs), the one it lies deepest in wins (largest smallest weight), then
    the lowest triangle index.

    Parameters
    ----------
    uvs : (m, 3, 2) float
        UV of each triangle corner, ``st`` convention; outside [0, 1] is ignored.
    resolution : int
        ``N``, texels per side.
    workers : int
        Threads that test the candidate (triangle, texel) chunks. The winner of a texel is the
        maximum of a total order, so the result is the same bytes for any count.

    Returns
    -------
    triangle : (N, N) int32
        Covering triangle, -1 for none; row 0 = top (``t`` near 1).
    barycentric : (N, N, 2) float32
        Weights of corners 1 and 2 at the centre (the point is ``(1-u-v) p0 + u p1 + v p2``).
    """
    n = int(resolution)
    tri = np.asarray(uvs, dtype=np.float64).reshape(-1, 3, 2) * n  # texel units
    best_score = np.full(n * n, -np.inf)
    best_triangle = np.full(n * n, -1, dtype=np.int64)
    weights = np.zeros((n * n, 2))
    boxes = _boxes(tri, n)
    best = (best_score, best_triangle, weights)
    if USE_COMPILED and uv_raster_compiled.ready():
        uv_raster_compiled.best_cover(tri, n, *boxes, *best)
    else:
        _best_cover_in_chunks(tri, n, boxes, best, workers)
    triangle = best_triangle.astype(np.int32).reshape(n, n)
    return triangle, weights.astype(np.float32).reshape(n, n, 2)
