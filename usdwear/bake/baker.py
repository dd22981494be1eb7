"""``bake_mesh``: every geometry map of one mesh, from arrays to :class:`BakedMaps`.

Phases: texel lookup (UV -> triangle, barycentric) -> surface attributes at the sampled texels
-> stage-aware AO -> curvature -> spread onto the dilated map. Every kernel runs only on the
sampled texels (covered + border); dilated texels copy their nearest sample.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.arrays.mesh import MeshGeometry
from usdwear.bake.ao import OcclusionTracer
from usdwear.bake.curvature import CurvatureCloud
from usdwear.bake.lookup import texel_lookup, validate_uvs
from usdwear.bake.normals import (
    geometric_normals,
    interpolate_corners,
    shading_normals,
    texel_sizes,
)
from usdwear.bake.occluder_index import OccluderIndex, OccludersOf
from usdwear.bake.texel_grid import TexelGrid, grid_step
from usdwear.errors import SettingError
from usdwear.kernels.fixedmath import dot3
from usdwear.raytrace import RayScene

log = logging.getLogger(__name__)

#: default AO reach: this fraction of the mesh's bounding-box diagonal
AO_DISTANCE_FRACTION = 0.10
#: default curvature radius: this fraction of the bounding diagonal ...
CURVATURE_RADIUS_FRACTION = 0.02
#: ... but never wider than this many metres (edge-wear bands are centimetres wide)
CURVATURE_RADIUS_METRES = 0.03
#: ... and never narrower than this many texels (finer detail cannot show in the map)
CURVATURE_RADIUS_TEXELS = 2.0
#: ray origins are lifted off the surface by this fraction of the bounding diagonal ...
SELF_HIT_OFFSET_FRACTION = 1e-4
#: ... and by at least this many float32 ulps of the largest coordinate (far from the origin)
SELF_HIT_FLOAT32_ULPS = 64.0


@dataclass(frozen=True)
class BakeSettings:
    """What to bake and how finely.

    Attributes
    ----------
    resolution : int
        Width and height ``N`` of every map (texels).
    ao_rays : int
        AO rays per texel.
    ao_distance : float or None
        AO reach in stage units; ``None`` = :data:`AO_DISTANCE_FRACTION` of the mesh's bounding
        diagonal. Occluders farther than this from the mesh are ignored.
    curvature_radius : float or None
        Curvature neighbourhood radius in stage units; ``None`` = the smaller of
        :data:`CURVATURE_RADIUS_FRACTION` of the diagonal and :data:`CURVATURE_RADIUS_METRES`,
        but at least :data:`CURVATURE_RADIUS_TEXELS` texels.
    dilation : int or None
        Texels to fill past UV island borders; ``None`` fills the whole map.
    seed : int
        Seed of the AO and curvature sampling (same seed, same maps).
    bake_alone : bool
        Ignore the stage's other meshes (AO of the mesh by itself).
    tile : int or None
        The UDIM tile whose texels are baked (:mod:`usdwear.arrays.udim`; the whole mesh still
        shades and occludes); None: the 0-1 square of a single-tile layout.
    """

    resolution: int = 1024
    ao_rays: int = 64
    ao_distance: float | None = None
    curvature_radius: float | None = None
    dilation: int | None = 8
    seed: int = 0
    bake_alone: bool = False
    tile: int | None = None


@dataclass(frozen=True)
class ResolvedBake:
    """Settings with every automatic value fixed for one mesh (all lengths in stage units)."""

    resolution: int
    ao_rays: int
    ao_distance: float
    curvature_radius: float
    offset: float
    dilation: int | None
    seed: int
    bake_alone: bool
    tile: int | None = None
    ao_step: int = 1


def _check_settings(geometry: MeshGeometry, settings: BakeSettings) -> None:
    def fail(attribute, value, requirement):
        raise SettingError(geometry.prim_path, attribute, value, requirement)

    if not isinstance(settings.resolution, (int, np.integer)) or settings.resolution < 1:
        fail("wear:resolution", settings.resolution, "must be an integer >= 1")
    if not isinstance(settings.ao_rays, (int, np.integer)) or settings.ao_rays < 1:
        fail("BakeSettings.ao_rays", settings.ao_rays, "must be an integer >= 1")
    for name in ("ao_distance", "curvature_radius"):
        value = getattr(settings, name)
        if value is not None and not (np.isfinite(value) and value > 0):
            fail(
                f"BakeSettings.{name}", value, "must be a positive distance in stage units or None"
            )
    if settings.dilation is not None and settings.dilation < 0:
        fail("BakeSettings.dilation", settings.dilation, "must be >= 0 texels or None")


def bounding_diagonal(geometry: MeshGeometry) -> float:
    """Length of the diagonal of the mesh's world bounds, stage units."""
    lo, hi = geometry.bounds()
    return float(np.linalg.norm(hi - lo))


def mean_texel_length(geometry: MeshGeometry, resolution: int) -> float:
    """Average surface length of one texel, stage units: sqrt(world area / UV area) / N."""
    corners = geometry.corner_positions()
    world = np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    uv = np.asarray(geometry.uvs, dtype=np.float64)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    return float(np.sqrt(world.sum() / max(uv_area, 1e-300)) / resolution)


def resolve_settings(geometry: MeshGeometry, settings: BakeSettings) -> ResolvedBake:
    """Fix the automatic distances of ``settings`` for ``geometry`` (both validated).

    Raises the ``GeometryError`` of :func:`usdwear.bake.lookup.validate_uvs` or a
    ``SettingError``.
    """
    _check_settings(geometry, settings)
    validate_uvs(geometry)
    diagonal = bounding_diagonal(geometry)
    if settings.ao_distance is None:
        ao_distance = AO_DISTANCE_FRACTION * diagonal
    else:
        ao_distance = float(settings.ao_distance)
    if settings.curvature_radius is None:
        radius = max(
            min(
                CURVATURE_RADIUS_FRACTION * diagonal,
                CURVATURE_RADIUS_METRES / geometry.meters_per_unit,
            ),
            CURVATURE_RADIUS_TEXELS * mean_texel_length(geometry, settings.resolution),
        )
    else:
        radius = float(settings.curvature_radius)
    magnitude = float(np.abs(geometry.points).max()) if len(geometry.points) else 0.0
    offset = max(
        SELF_HIT_OFFSET_FRACTION * diagonal,
        SELF_HIT_FLOAT32_ULPS * float(np.finfo(np.float32).eps) * magnitude,
    )
    return ResolvedBake(
        resolution=int(settings.resolution),
        ao_rays=int(settings.ao_rays),
        ao_distance=float(ao_distance),
        curvature_radius=float(radius),
        offset=float(offset),
        dilation=None if settings.dilation is None else int(settings.dilation),
        seed=int(settings.seed),
        bake_alone=bool(settings.bake_alone),
        tile=None if settings.tile is None else int(settings.tile),
        ao_step=grid_step(
            mean_texel_length(geometry, settings.resolution) * geometry.meters_per_unit
        ),
    )


def occluder_triangles(
    geometry: MeshGeometry, occluders: Sequence[MeshGeometry] | OccluderIndex, reach: float
) -> np.ndarray:
    """(k, 3, 3) float64 corners of the occluder triangles that can shade ``geometry``.

    A triangle is kept when its bounding box overlaps the mesh's bounds grown by ``reach``
    (stage units). ``geometry`` itself is skipped if it appears in ``occluders``. Order
    follows ``occluders`` and their triangles, so the result is deterministic.
    ``occluders`` may be an :class:`~usdwear.bake.occluder_index.OccluderIndex` (or one seen
    from a mesh, ``index.excluding(path)``) built once per stage: only the meshes whose bounds
    are within reach are looked at then, with the same result.
    """
    if not isinstance(occluders, (OccluderIndex, OccludersOf)):
        occluders = OccluderIndex(occluders)
    return occluders.triangles(geometry, reach)


def _scene(
    geometry: MeshGeometry, occluder_corners: np.ndarray, workers: int | None = None
) -> RayScene:
    meshes = [(geometry.points, geometry.triangles)]
    if len(occluder_corners):
        meshes.append(
            (
                occluder_corners.reshape(-1, 3),
                np.arange(len(occluder_corners) * 3, dtype=np.int32).reshape(-1, 3),
            )
        )
    return RayScene(meshes, workers=workers)


class _Laps:
    """``lap(name)`` stores the wall and process CPU seconds since the last lap in ``timings``
    (``name``, ``<name>_cpu``)."""

    def __init__(self, timings: dict):
        self.timings = timings
        self.clock, self.cpu_clock = time.perf_counter(), time.process_time()

    def __call__(self, name: str) -> None:
        now, cpu_now = time.perf_counter(), time.process_time()
        self.timings[name] = now - self.clock
        self.timings[f"{name}_cpu"] = cpu_now - self.cpu_clock
        self.clock, self.cpu_clock = now, cpu_now


def _finite_texel_sizes(geometry: MeshGeometry, corners, resolution: int) -> np.ndarray:
    """(m,) float64 metres per texel of each triangle (:func:`texel_sizes`), finite."""
    sizes = texel_sizes(corners, geometry.uvs, resolution, geometry.meters_per_unit)
    finite = np.isfinite(sizes)
    # a degenerate-UV triangle owns no texel centre; keep its value finite all the same
    sizes[~finite] = np.median(sizes[finite]) if finite.any() else 0.0
    return sizes


def _reader_at(read, points: np.ndarray, normals: np.ndarray):
    """``read(points, normals)`` of the samples at given indices (None: every sample), for
    :meth:`usdwear.bake.texel_grid.TexelGrid.values`."""

    def at(indices):
        if indices is None:
            return read(points, normals)
        return read(points[indices], normals[indices])

    return at


def _surface_maps(geometry: MeshGeometry, lookup, normals, sizes) -> dict:
    """The maps of the surface itself at each texel: up-facing, world normal, object-space
    position (metres) and texel size (metres per texel, ``sizes`` per triangle)."""
    tri, bary = lookup.sample_triangle, lookup.sample_barycentric
    maps = {}
    up = np.asarray(geometry.up_axis, dtype=np.float64)
    up_facing = dot3(normals, (up / np.linalg.norm(up)).astype(np.float32))
    maps["up_facing"] = lookup.expand(up_facing, 0.0)
    maps["world_normal"] = lookup.expand(normals, 0.0)
    object_corners = geometry.object_points[geometry.triangles] * geometry.meters_per_unit
    maps["position"] = lookup.expand(interpolate_corners(object_corners, tri, bary), 0.0)
    maps["texel_size"] = lookup.expand(sizes.astype(np.float32)[tri], 0.0)
    return maps


def bake_resolved(
    geometry: MeshGeometry,
    occluder_corners: np.ndarray,
    resolved: ResolvedBake,
    *,
    workers: int | None = None,
    timings: dict | None = None,
) -> BakedMaps:
    """Bake with fixed settings and pre-selected occluder triangles (see :func:`bake_mesh`).

    ``workers`` are the ray-tracing threads (see :func:`bake_mesh`).

    ``timings``, if given, receives the wall seconds of each phase (``lookup``, ``points``
    (sample points, normals, ray scene), ``ao``, ``curvature``, ``surface``), the process CPU
    seconds of each (``<phase>_cpu``, all threads) and the ``samples`` and ``rays`` counts.
    """
    timings = {} if timings is None else timings
    started = time.perf_counter()
    lap = _Laps(timings)
    lookup = texel_lookup(
        geometry,
        resolved.resolution,
        dilation=resolved.dilation,
        workers=workers,
        tile=resolved.tile,
    )
    lap("lookup")
    # every per-sample array is float32 and is spread onto its map and dropped as soon as it
    # is done: a 4096^2 bake holds ~10 M samples
    tri, bary = lookup.sample_triangle, lookup.sample_barycentric
    maps = {
        "coverage": lookup.coverage,
        "triangle": lookup.expand(tri, -1),
        "barycentric": lookup.expand(bary, 0.0),
    }
    corners = geometry.corner_positions()
    positions = interpolate_corners(corners, tri, bary)
    normals = shading_normals(geometry.normals, tri, bary)
    ao_seed, curvature_seed = np.random.SeedSequence(resolved.seed).spawn(2)
    scene = _scene(geometry, occluder_corners, workers)
    lap("points")
    tracer = OcclusionTracer(
        positions,
        normals,
        scene,
        rays=resolved.ao_rays,
        max_distance=resolved.ao_distance,
        offset=resolved.offset,
        rng=np.random.default_rng(ao_seed),
        offset_normals=geometric_normals(corners, geometry.normals).astype(np.float32)[tri],
    )
    sizes = _finite_texel_sizes(geometry, corners, resolved.resolution)
    texel_length = (sizes / geometry.meters_per_unit).astype(np.float32)[tri]

    grid = TexelGrid(
        lookup.sample_texel,
        resolved.resolution,
        positions,
        normals,
        texel_length,
        resolved.ao_step,
    )
    ao, timings["ao_traced"] = grid.values(tracer.trace)
    del scene, tracer
    maps["ao"] = lookup.expand(ao, 1.0)
    del ao
    lap("ao")
    cloud = CurvatureCloud(
        corners,
        geometry.normals,
        lookup.sample_count,
        radius=resolved.curvature_radius,
        rng=np.random.default_rng(curvature_seed),
    )
    curvature, timings["curvature_evaluated"] = grid.values(
        _reader_at(cloud.at, positions, normals)
    )
    del positions, texel_length, cloud, grid
    maps["curvature"] = lookup.expand(curvature, 0.0)
    del curvature
    lap("curvature")
    maps.update(_surface_maps(geometry, lookup, normals, sizes))
    del normals
    maps = BakedMaps(
        resolution=resolved.resolution, meters_per_unit=float(geometry.meters_per_unit), **maps
    )
    lap("surface")
    timings["samples"] = lookup.sample_count
    timings["rays"] = lookup.sample_count * resolved.ao_rays
    log.info(
        "%s: baked %d^2 (%d samples, %d rays/texel, %d occluder triangles) in %.2f s (AO %.2f s)",
        geometry.prim_path,
        resolved.resolution,
        lookup.sample_count,
        resolved.ao_rays,
        len(occluder_corners),
        time.perf_counter() - started,
        timings["ao"],
    )
    return maps


def bake_mesh(
    geometry: MeshGeometry,
    *,
    occluders: Sequence[MeshGeometry] = (),
    settings: BakeSettings,
    workers: int | None = None,
) -> BakedMaps:
    """Bake every geometry map of ``geometry``.

    Parameters
    ----------
    geometry : MeshGeometry
        The mesh to bake (needs UVs inside [0, 1]).
    occluders : sequence of MeshGeometry
        Other meshes of the stage that may shade it (the whole stage is fine: only triangles
        within the AO reach of the mesh's bounds are used; ``geometry`` itself is skipped).
    settings : BakeSettings
    workers : int or None
        Ray-tracing threads (UV lookup and AO); ``None`` = every core this process may run on.
        The maps are the same bytes for any count, so it is not part of a bake's key.

    Returns
    -------
    BakedMaps
        Texels beyond the dilation distance have triangle -1, AO 1 and zeros elsewhere.

    Raises
    ------
    GeometryError
        ``WearMissingUVs``, ``WearUVOutOfRange``, ``WearZeroUVArea``.
    SettingError
        A setting out of range.
    """
    resolved = resolve_settings(geometry, settings)
    chosen = () if resolved.bake_alone else occluders
    corners = occluder_triangles(geometry, chosen, resolved.ao_distance + resolved.offset)
    return bake_resolved(geometry, corners, resolved, workers=workers)
