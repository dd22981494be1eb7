"""Texel -> surface lookup: which triangle, and where in it, every texel of an N x N map samples.

Every texel centre is found in the UV layout by a float64 numpy raster (thesis 3.2: every
geometry map is evaluated at the same points), which gives the same bytes on every CPU.
Texels whose centre falls just outside an island border are *conservatively* attached to the
nearest boundary edge (clamped barycentrics), so a seam never shows an empty texel; then every
map is dilated past the islands by copying the nearest sampled texel.

Texel ``(r, c)`` has its centre at ``u = (c + 0.5) / N``, ``t = 1 - (r + 0.5) / N``: row 0 is
the top of the image (USD ``st`` convention, see :mod:`usdwear.arrays.baked`).

A UDIM layout (:mod:`usdwear.arrays.udim`) is looked up one tile at a time: the tile's triangles,
moved into the 0-1 square, are the only ones rasterised, attached at borders and dilated, so
a texel never samples an island of the neighbouring tile and dilation stops at the tile's own
image border.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from usdwear.arrays.baked import BakedMaps
from usdwear.arrays.mesh import MeshGeometry
from usdwear.arrays.udim import FIRST_TILE, LAST_TILE, layout_tiles, local_uvs, triangle_tiles
from usdwear.bake.uv_raster import covering_triangles
from usdwear.errors import GeometryError
from usdwear.raytrace.embree import checked_workers

log = logging.getLogger(__name__)

#: UVs may stray this far outside [0, 1] (float noise of exporters) and still count as inside
UV_RANGE_TOLERANCE = 1e-4
#: where the triangles of other UDIM tiles are put while one tile is looked up (no texel
#: centre, border walk or dilation reaches them there)
_AWAY = -8.0
#: a UV triangle with less area than this (UV units^2) is degenerate: it owns no texel
MIN_UV_TRIANGLE_AREA = 1e-12
#: total UV area below this means the UV set is collapsed (all islands of zero area)
MIN_TOTAL_UV_AREA = 1e-9
#: a texel whose centre lies within this many texels of an island border is sampled too
BORDER_REACH_TEXELS = 1.0
#: spacing of the sample points walked along boundary edges, in texels
BORDER_STEP_TEXELS = 0.5
#: border samples sit this many texels inside their triangle (toward its centroid)
BORDER_INSET_TEXELS = 0.5
#: border barycentrics are blended this much toward the centroid (keeps them strictly inside)
_INTERIOR_BLEND = 1e-3
#: UVs are snapped to this grid (1 / 2**20 UV units) to find edges shared by two triangles
UV_WELD_SCALE = float(1 << 20)


@dataclass(frozen=True, eq=False)
class TexelLookup:
    """Where each texel of an ``N x N`` map samples the surface.

    The *samples* are the texels that own a surface point: covered texels (centre inside a UV
    triangle) and border texels (centre within :data:`BORDER_REACH_TEXELS` of an island).
    Bake kernels evaluate only the samples; :meth:`expand` spreads per-sample values onto the
    full, dilated map.

    Attributes
    ----------
    resolution : int
        ``N``.
    coverage : (N, N) bool
        Texel centre inside a UV triangle (before border sampling and dilation).
    sample_triangle : (k,) int32
        Triangle of each sample.
    sample_barycentric : (k, 2) float32
        Barycentric ``(b1, b2)`` of each sample point in its triangle.
    source : (N, N) int32
        Sample each texel copies after dilation, -1 for texels beyond the dilation distance.
    sample_texel : (k,) int32
        Flat (row-major) texel index of each sample, ascending.
    """

    resolution: int
    coverage: np.ndarray
    sample_triangle: np.ndarray
    sample_barycentric: np.ndarray
    source: np.ndarray
    sample_texel: np.ndarray

    @property
    def sample_count(self) -> int:
        return int(self.sample_triangle.shape[0])

    def expand(self, values: np.ndarray, fill) -> np.ndarray:
        """(N, N, ...) map of per-sample ``values`` (k, ...); texels with no source get ``fill``."""
        values = np.asarray(values)
        # one gather straight into the output (no masked temporaries), then the fill
        out = np.take(values, np.maximum(self.source, 0), axis=0)
        out[self.source < 0] = fill
        return out


def validate_uvs(geometry: MeshGeometry) -> np.ndarray:
    """Check that ``geometry`` can be baked; return (m,) float64 unsigned UV area per triangle.

    Raises
    ------
    GeometryError
        ``WearMissingUVs`` if ``uvs`` is None, ``WearUVOutOfRange`` if a UV is not finite or
        a triangle lies in no single tile of 1001-1100 (by more than
        :data:`usdwear.arrays.udim.TILE_TOLERANCE`), ``WearZeroUVArea`` if the UV triangles have
        no area at all.
    """
    uvs = geometry.uvs
    if uvs is None:
        raise GeometryError(
            geometry.prim_path,
            "WearMissingUVs",
            "mesh has no UV set: add UVs (primvars:st) or set wear:uvSet to an existing set",
        )
    uvs = np.asarray(uvs, dtype=np.float64)
    if uvs.shape != (geometry.triangle_count, 3, 2):
        raise GeometryError(
            geometry.prim_path,
            "WearUVOutOfRange",
            f"uvs have shape {uvs.shape}, expected {(geometry.triangle_count, 3, 2)}",
        )
    tiles, fits = triangle_tiles(uvs)
    if not fits.all():
        bad = np.flatnonzero(~fits)
        worst = uvs[bad[0]]
        raise GeometryError(
            geometry.prim_path,
            "WearUVOutOfRange",
            f"{len(bad)} triangles have UVs outside [0, 1] and outside any single UDIM tile "
            f"{FIRST_TILE}-{LAST_TILE} (e.g. triangle {int(bad[0])}: "
            f"{worst.round(4).tolist()}): lay every triangle out inside one tile (tiling or "
            "wrapping UVs cannot address one texel per surface point)",
        )
    area = _uv_areas(uvs)
    if area.sum() < MIN_TOTAL_UV_AREA:
        raise GeometryError(
            geometry.prim_path,
            "WearZeroUVArea",
            f"the UV triangles cover no area (total {area.sum():.3g}): unwrap the mesh",
        )
    return area


def _uv_areas(uvs: np.ndarray) -> np.ndarray:
    """(m,) float64 unsigned area of UV triangles ``uvs`` (m, 3, 2)."""
    e1 = uvs[:, 1] - uvs[:, 0]
    e2 = uvs[:, 2] - uvs[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def texel_centres(resolution: int, rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(u, t)`` float64 texel-centre coordinates, each (rows, N), row 0 = top (t near 1)."""
    rows = rows or slice(0, resolution)
    r = np.arange(rows.start, rows.stop, dtype=np.float64)
    c = np.arange(resolution, dtype=np.float64)
    u = np.broadcast_to((c + 0.5) / resolution, (len(r), resolution))
    t = np.broadcast_to((1.0 - (r + 0.5) / resolution)[:, None], (len(r), resolution))
    return u, t


def _covered_texels(uvs: np.ndarray, resolution: int, workers: int = 1):
    """Texel centres on the flat UV mesh: (N, N) triangle int32 and (N, N, 2) bary float32.

    A numpy raster (:func:`usdwear.bake.uv_raster.covering_triangles`), not embree: rays cast
    at the flat UV mesh came back with barycentrics (and, on shared edges, triangles) that
    depended on the CPU's SIMD width, so textures differed by a code or two between machines.
    """
    return covering_triangles(np.asarray(uvs, dtype=np.float32), resolution, workers=workers)


def _boundary_edges(uvs: np.ndarray, usable: np.ndarray):
    """UV island border edges: (e,) triangle, (e,) corner a, (e,) corner b (corner indices 0-2).

    An edge is a border when no other usable triangle has the same two UV endpoints.
    """
    corner_a = np.array([0, 1, 2])
    corner_b = np.array([1, 2, 0])
    tri = np.repeat(np.flatnonzero(usable), 3)
    ca = np.tile(corner_a, int(usable.sum()))
    cb = np.tile(corner_b, int(usable.sum()))
    qa = np.round(uvs[tri, ca] * UV_WELD_SCALE).astype(np.int64)
    qb = np.round(uvs[tri, cb] * UV_WELD_SCALE).astype(np.int64)
    # order the two endpoints so an edge and its reverse get the same key
    swap = (qa[:, 0] > qb[:, 0]) | ((qa[:, 0] == qb[:, 0]) & (qa[:, 1] > qb[:, 1]))
    lo = np.where(swap[:, None], qb, qa)
    hi = np.where(swap[:, None], qa, qb)
    keys = np.concatenate([lo, hi], axis=1)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    border = counts[inverse.ravel()] == 1
    return tri[border], ca[border], cb[border]


def _barycentric_2d(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(j, 3) barycentric weights of 2D ``points`` (j, 2) in triangles ``corners`` (j, 3, 2)."""
    e1 = corners[:, 1] - corners[:, 0]
    e2 = corners[:, 2] - corners[:, 0]
    rel = points - corners[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    det = np.where(np.abs(det) > 0, det, 1e-30)
    b1 = (rel[:, 0] * e2[:, 1] - rel[:, 1] * e2[:, 0]) / det
    b2 = (e1[:, 0] * rel[:, 1] - e1[:, 1] * rel[:, 0]) / det
    return np.column_stack([1.0 - b1 - b2, b1, b2])


def _border_texels(uvs, usable, covered, resolution):
    """Texels just outside island borders, attached to the nearest border edge.

    Each is sampled :data:`BORDER_INSET_TEXELS` inside the triangle of its nearest border edge.
    Returns (j,) texel flat index int64, (j,) triangle int32 and (j, 2) barycentric float32.
    """
    n = resolution
    tri, ca, cb = _boundary_edges(uvs, usable)
    if len(tri) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros((0, 2), np.float32)
    # edges in texel coordinates (x = u * N, y = row coordinate = (1 - t) * N)
    a = uvs[tri, ca] * n
    b = uvs[tri, cb] * n
    a[:, 1] = n - a[:, 1]
    b[:, 1] = n - b[:, 1]
    length = np.linalg.norm(b - a, axis=1)
    steps = np.ceil(length / BORDER_STEP_TEXELS).astype(np.int64) + 1
    edge = np.repeat(np.arange(len(tri)), steps)
    first = np.repeat(np.cumsum(steps) - steps, steps)
    s = (np.arange(len(edge)) - first) / np.maximum(steps[edge] - 1, 1)
    walk = a[edge] + s[:, None] * (b - a)[edge]
    # candidate texels: the 3 x 3 block around every walked point
    reach = int(np.ceil(BORDER_REACH_TEXELS))
    offsets = np.arange(-reach, reach + 1)
    dc, dr = np.meshgrid(offsets, offsets, indexing="xy")
    col = np.floor(walk[:, 0])[:, None].astype(np.int64) + dc.ravel()[None, :]
    row = np.floor(walk[:, 1])[:, None].astype(np.int64) + dr.ravel()[None, :]
    edge = np.broadcast_to(edge[:, None], col.shape).ravel()
    col, row = col.ravel(), row.ravel()
    inside = (col >= 0) & (col < n) & (row >= 0) & (row < n)
    edge, col, row = edge[inside], col[inside], row[inside]
    flat = row * n + col
    keep = ~covered.ravel()[flat]
    edge, flat, col, row = edge[keep], flat[keep], col[keep], row[keep]
    # unique (texel, edge) pairs before the exact distance test
    pair = np.unique(flat * len(tri) + edge)
    flat, edge = pair // len(tri), pair % len(tri)
    centre = np.column_stack([flat % n + 0.5, flat // n + 0.5])
    ab = (b - a)[edge]
    denom = np.maximum((ab * ab).sum(axis=1), 1e-30)
    param = np.clip(((centre - a[edge]) * ab).sum(axis=1) / denom, 0.0, 1.0)
    distance = np.linalg.norm(a[edge] + param[:, None] * ab - centre, axis=1)
    near = distance <= BORDER_REACH_TEXELS
    flat, edge, param, distance = flat[near], edge[near], param[near], distance[near]
    # nearest edge per texel
    order = np.lexsort((distance, flat))
    flat, edge, param = flat[order], edge[order], param[order]
    first_of_texel = np.ones(len(flat), dtype=bool)
    first_of_texel[1:] = flat[1:] != flat[:-1]
    flat, edge, param = flat[first_of_texel], edge[first_of_texel], param[first_of_texel]
    # sample slightly *inside* the triangle: a point exactly on a border edge also lies in the
    # plane of the face across a box edge, where every ray would hit that face at t = 0
    triangle = tri[edge]
    corners = uvs[triangle] * n
    corners[..., 1] = n - corners[..., 1]
    on_edge = a[edge] + param[:, None] * (b - a)[edge]
    toward = corners.mean(axis=1) - on_edge
    toward_length = np.linalg.norm(toward, axis=1, keepdims=True)
    step = np.minimum(BORDER_INSET_TEXELS, 0.5 * toward_length)
    point = on_edge + toward / np.maximum(toward_length, 1e-30) * step
    weights = _barycentric_2d(point, corners)
    weights = np.clip(weights, 0.0, None)
    weights /= np.maximum(weights.sum(axis=1, keepdims=True), 1e-30)
    weights = (1.0 - _INTERIOR_BLEND) * weights + _INTERIOR_BLEND / 3.0
    return flat, triangle.astype(np.int32), weights[:, 1:].astype(np.float32)


def texel_lookup(
    geometry: MeshGeometry,
    resolution: int,
    *,
    dilation: int | None = 8,
    workers: int | None = None,
    tile: int | None = None,
) -> TexelLookup:
    """Find the surface point every texel of an ``resolution`` x ``resolution`` map samples.

    Parameters
    ----------
    geometry : MeshGeometry
        Mesh with ``uvs`` inside [0, 1].
    resolution : int
        ``N`` >= 1.
    dilation : int or None
        Texels farther than this (in texels) from every sampled texel get no source (-1);
        ``None`` fills the whole map.
    workers : int or None
        Threads of the UV raster (:func:`usdwear.bake.uv_raster.covering_triangles`);
        ``None`` = every core this process may run on. The result is the same for any count.
    tile : int or None
        The UDIM tile to look up (its triangles only, moved into the 0-1 square); None: the
        0-1 square, which must then hold every triangle.

    Raises
    ------
    GeometryError
        See :func:`validate_uvs`; ``WearUVOutOfRange`` for a UDIM layout without ``tile``;
        ``WearZeroUVArea`` when no texel centre of this resolution lands on (or next to) any
        UV triangle (of the tile).
    """
    if int(resolution) < 1:
        raise ValueError(f"resolution = {resolution!r}: must be a positive integer")
    n = int(resolution)
    areas = validate_uvs(geometry)
    uvs = np.asarray(geometry.uvs, dtype=np.float64)
    usable = areas >= MIN_UV_TRIANGLE_AREA
    if tile is None and layout_tiles(uvs) is not None:
        raise GeometryError(
            geometry.prim_path,
            "WearUVOutOfRange",
            f"the UVs are a UDIM layout (tiles {', '.join(map(str, layout_tiles(uvs)))}): "
            "look it up one tile at a time (tile=...)",
        )
    flat_uvs = geometry.uvs
    if tile is not None:
        in_tile = triangle_tiles(uvs)[0] == int(tile)
        uvs = np.where(in_tile[:, None, None], local_uvs(uvs, tile), _AWAY)
        usable &= in_tile
        flat_uvs = uvs.astype(np.float32)
    triangle, barycentric = _covered_texels(flat_uvs, n, checked_workers(workers))
    covered = triangle >= 0
    border_flat, border_triangle, border_bary = _border_texels(uvs, usable, covered, n)
    triangle.ravel()[border_flat] = border_triangle
    barycentric.reshape(-1, 2)[border_flat] = border_bary
    sampled = triangle >= 0
    if not sampled.any():
        raise GeometryError(
            geometry.prim_path,
            "WearZeroUVArea",
            f"no texel of a {n} x {n} map lands on the UV islands"
            + (f" of tile {int(tile)}" if tile is not None else "")
            + ": raise wear:resolution or scale the UV islands up",
        )
    sample_of_texel = np.full((n, n), -1, dtype=np.int32)
    sample_of_texel[sampled] = np.arange(int(sampled.sum()), dtype=np.int32)
    if dilation is not None and dilation <= 0:
        source = sample_of_texel
    else:
        distance, (near_r, near_c) = ndimage.distance_transform_edt(~sampled, return_indices=True)
        source = sample_of_texel[near_r, near_c]
        del near_r, near_c
        if dilation is not None:
            source[distance > dilation] = -1
    log.debug(
        "%s: %d x %d lookup, %d covered, %d border texels",
        geometry.prim_path,
        n,
        n,
        int(covered.sum()),
        len(border_flat),
    )
    return TexelLookup(
        resolution=n,
        coverage=covered,
        sample_triangle=triangle[sampled],
        sample_barycentric=barycentric[sampled],
        source=source.astype(np.int32, copy=False),
        sample_texel=np.flatnonzero(sampled).astype(np.int32),
    )


def lookup_only_maps(geometry: MeshGeometry, n: int, tile: int | None = None) -> BakedMaps:
    """A :class:`~usdwear.arrays.baked.BakedMaps` of ``n`` texels a side whose texel lookup
    (coverage, triangle, barycentric) is the real one and whose other maps are zeros: for
    readers that only map texels to the surface (the asset's own material, validate's check).
    ``tile``: one UDIM tile's (see :func:`texel_lookup`).
    """
    lookup = texel_lookup(geometry, n, tile=tile)
    zeros = np.zeros((n, n), dtype=np.float32)
    vectors = np.zeros((n, n, 3), dtype=np.float32)
    return BakedMaps(
        resolution=n,
        coverage=lookup.coverage,
        triangle=lookup.expand(lookup.sample_triangle, -1),
        barycentric=lookup.expand(lookup.sample_barycentric, 0.0),
        ao=zeros,
        curvature=zeros,
        world_normal=vectors,
        up_facing=zeros,
        position=vectors,
        texel_size=zeros,
        meters_per_unit=float(geometry.meters_per_unit),
    )
