"""The preview renderer: one ray-traced image of triangle meshes with UsdPreviewSurface materials.

Pure arrays in, a linear RGB image out; no prims (the stage side is
:mod:`usdwear.preview.scene`). Every ray of a block of image rows goes through
:class:`usdwear.raytrace.RayScene` at once; there is no per-pixel Python.

Shading model (physically plausible, deliberately simple):

* Lambert diffuse plus a GGX microfacet specular lobe (Smith-Schlick visibility, Schlick
  Fresnel; F0 = 0.04 for dielectrics, the base colour for metals, ``specularColor`` in the
  specular workflow), normal maps in tangent space (+Y) with per-triangle tangents from UV
  derivatives.
* An image-like environment: a procedural sky / horizon / ground gradient around the stage's
  up axis. Its diffuse light is integrated with stratified cosine-weighted samples around the
  shading normal: per hit with shadow rays (``environment_shadows``), or once into a table over
  ``dot(normal, up)`` when unshadowed (the gradient only varies with height). Its specular
  light is the environment in the mirror direction blended towards that diffuse average as
  roughness grows. ``occlusion``
  multiplies all environment light, as in real-time delegates.
* A directional key light with shadow rays.

Determinism: every random number comes from ``numpy.random.default_rng`` seeded with
``(seed, first row of the block)``, and ray batches give the same hits however they are split
over threads, so a seed gives the same image on every run.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from usdwear.arrays.mesh import MeshGeometry
from usdwear.preview.camera import ViewCamera, pixel_offsets, primary_rays
from usdwear.preview.shading import SurfaceNetwork, evaluate_surface
from usdwear.raytrace import RayScene

log = logging.getLogger(__name__)

#: primary rays traced per block (bounds memory: environment samples multiply it)
BLOCK_RAYS = 1 << 16
#: shadow-ray origins are pushed off the surface by this fraction of the scene's diagonal
SURFACE_OFFSET = 1e-5
#: F0 of dielectrics (index of refraction 1.5), as UsdPreviewSurface's metallic workflow
DIELECTRIC_F0 = 0.04
#: smallest GGX alpha (keeps the mirror-like limit finite)
MIN_ALPHA = 1e-3
#: width of the blend from the horizon colour into the ground colour, in dot(direction, up)
GROUND_BLEND = 0.06
#: entries of the unshadowed environment irradiance table (over dot(normal, up))
IRRADIANCE_BINS = 257
#: cosine-weighted samples per table entry, and their fixed seed
IRRADIANCE_TABLE_SAMPLES = 1024
IRRADIANCE_TABLE_SEED = 0
#: smallest |det| of a UV triangle for which a tangent frame is derived
MIN_UV_DET = 1e-12


@dataclass(frozen=True)
class Lighting:
    """The preview's light: a gradient environment and an optional directional key light.

    Attributes
    ----------
    up : (3,) float
        World up (the stage's ``upAxis``): orients the environment.
    sky_zenith, sky_horizon, ground : (3,) float
        Linear radiance of the environment straight up, at the horizon and below it.
    key_direction : (3,) float or None
        Unit direction *towards* the key light (world); None for no key light.
    key_irradiance : (3,) float
        Irradiance of the key light on a surface facing it.
    environment_samples : int
        Cosine-weighted environment samples (each with a shadow ray) per camera ray when
        ``environment_shadows`` is on. Without shadows the diffuse environment light is
        read from :func:`irradiance_table` instead (exact up to the table, noise-free).
    environment_shadows : bool
        Trace a shadow ray for each environment sample (ray-traced ambient occlusion on top
        of the material's ``occlusion``). Off by default, as real-time delegates render.
    specular : bool
        Include the specular lobe (off gives a pure Lambert render).
    """

    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    sky_zenith: tuple = (0.32, 0.45, 0.70)
    sky_horizon: tuple = (0.90, 0.90, 0.92)
    ground: tuple = (0.26, 0.24, 0.22)
    key_direction: np.ndarray | None = None
    key_irradiance: tuple = (2.4, 2.3, 2.1)
    environment_samples: int = 8
    environment_shadows: bool = False
    specular: bool = True

    @classmethod
    def uniform(cls, radiance: float = 1.0, *, up=(0.0, 1.0, 0.0), **options) -> Lighting:
        """A constant environment of ``radiance`` and no key light (a furnace test)."""
        colour = (radiance,) * 3
        return cls(
            up=np.asarray(up, np.float64), sky_zenith=colour, sky_horizon=colour,
            ground=colour, key_direction=None, **options,
        )  # fmt: skip

    @classmethod
    def studio(cls, up, camera: ViewCamera, **options) -> Lighting:
        """Default look: gradient sky plus a key light from above, left and behind the viewer."""
        up = np.asarray(up, np.float64)
        right, back = camera.basis[:, 0], camera.basis[:, 2]
        key = 1.0 * up - 0.55 * right + 0.6 * back
        return cls(up=up, key_direction=key / np.linalg.norm(key), **options)


def environment_radiance(directions: np.ndarray, lighting: Lighting) -> np.ndarray:
    """Radiance of the gradient environment seen along ``directions`` (..., 3) -> (..., 3)."""
    height = directions @ np.asarray(lighting.up, np.float32)
    zenith = np.asarray(lighting.sky_zenith, np.float32)
    horizon = np.asarray(lighting.sky_horizon, np.float32)
    ground = np.asarray(lighting.ground, np.float32)
    sky_weight = np.sqrt(np.clip(height, 0.0, 1.0))[..., None]
    ground_weight = np.clip(-height / GROUND_BLEND, 0.0, 1.0)[..., None]
    sky = horizon + (zenith - horizon) * sky_weight
    return (sky + (ground - sky) * ground_weight).astype(np.float32)


@dataclass(frozen=True, eq=False)
class RenderMesh:
    """One mesh to render: its world-space geometry and its material network."""

    geometry: MeshGeometry
    network: SurfaceNetwork


class _SceneArrays:
    """Per-triangle arrays of every mesh, concatenated (global triangle = offset + local)."""

    def __init__(self, meshes: Sequence[RenderMesh]):
        counts = [m.geometry.triangle_count for m in meshes]
        self.offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        corners = [m.geometry.corner_positions() for m in meshes]
        self.corners = np.concatenate(corners) if corners else np.zeros((0, 3, 3))
        normals = [m.geometry.normals for m in meshes]
        self.normals = np.concatenate(normals).astype(np.float32) if normals else self.corners
        uvs = [
            m.geometry.uvs if m.geometry.uvs is not None else np.zeros((c, 3, 2), np.float32)
            for m, c in zip(meshes, counts, strict=True)
        ]
        self.uvs = np.concatenate(uvs).astype(np.float64) if uvs else np.zeros((0, 3, 2))
        self.has_uvs = [m.geometry.uvs is not None for m in meshes]
        edge1 = self.corners[:, 1] - self.corners[:, 0]
        edge2 = self.corners[:, 2] - self.corners[:, 0]
        cross = np.cross(edge1, edge2)
        self.geometric_normals = _unit(cross)
        self.tangents, self.handedness = triangle_tangents(self.corners, self.uvs)
        if len(self.corners):
            lower, upper = self.corners.reshape(-1, 3).min(0), self.corners.reshape(-1, 3).max(0)
            self.extent = float(np.linalg.norm(upper - lower)) or 1.0
        else:
            self.extent = 1.0


def _unit(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.where(length > 0, length, 1.0)


def triangle_tangents(corners: np.ndarray, uvs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent (direction of increasing ``s``) of each triangle from its UV derivatives.

    Parameters
    ----------
    corners : (m, 3, 3) float
        World-space corner positions.
    uvs : (m, 3, 2) float
        Corner UVs.

    Returns
    -------
    tangents : (m, 3) float64
        Unit dP/ds (zero where the UV triangle is degenerate).
    handedness : (m,) float64
        +1 where the UV layout is counter-clockwise (dP/dt = N x T), -1 where it is mirrored.
    """
    edge1 = corners[:, 1] - corners[:, 0]
    edge2 = corners[:, 2] - corners[:, 0]
    duv1 = uvs[:, 1] - uvs[:, 0]
    duv2 = uvs[:, 2] - uvs[:, 0]
    det = duv1[:, 0] * duv2[:, 1] - duv2[:, 0] * duv1[:, 1]
    usable = np.abs(det) > MIN_UV_DET
    safe = np.where(usable, det, 1.0)[:, None]
    tangent = (edge1 * duv2[:, 1:2] - edge2 * duv1[:, 1:2]) / safe
    tangent = np.where(usable[:, None], _unit(tangent), 0.0)
    return tangent, np.where(det < 0, -1.0, 1.0)


def _tangent_frame_normals(
    normal: np.ndarray, tangent: np.ndarray, handedness: np.ndarray, mapped: np.ndarray
) -> np.ndarray:
    """World normal from a tangent-space ``mapped`` (k, 3) around ``normal`` (k, 3) unit."""
    tangent = tangent - normal * np.sum(tangent * normal, axis=1, keepdims=True)
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    fallback = _branchless_basis(normal)[0]
    tangent = np.where(length > 1e-6, tangent / np.where(length > 0, length, 1.0), fallback)
    bitangent = np.cross(normal, tangent) * handedness[:, None]
    world = tangent * mapped[:, :1] + bitangent * mapped[:, 1:2] + normal * mapped[:, 2:3]
    return _unit(world)


def _branchless_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing unit ``normal`` (k, 3) to an orthonormal basis."""
    sign = np.where(normal[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + normal[:, 2])
    b = normal[:, 0] * normal[:, 1] * a
    first = np.stack([1 + sign * normal[:, 0] ** 2 * a, sign * b, -sign * normal[:, 0]], axis=1)
    second = np.stack([b, sign + normal[:, 1] ** 2 * a, -normal[:, 1]], axis=1)
    return first, second


def cosine_directions(normal: np.ndarray, samples: int, rng: np.random.Generator) -> np.ndarray:
    """Stratified cosine-weighted directions around each unit ``normal`` (k, 3).

    A fixed ``ceil(sqrt(samples))``-square stratification of the unit square, shifted by one
    random offset per point (Cranley-Patterson rotation), mapped to the hemisphere with
    ``r = sqrt(u1)``. Returns (k, samples, 3) float32.
    """
    side = math.ceil(math.sqrt(samples))
    rows = math.ceil(samples / side)
    cells = np.arange(samples)
    grid = np.stack([(cells % side + 0.5) / side, (cells // side + 0.5) / rows], axis=1)
    shift = rng.random((len(normal), 1, 2))
    uv = np.mod(grid[None, :, :] + shift, 1.0)
    radius = np.sqrt(uv[..., 0])
    phi = 2 * math.pi * uv[..., 1]
    local = np.stack(
        [radius * np.cos(phi), radius * np.sin(phi), np.sqrt(np.clip(1 - uv[..., 0], 0, 1))], -1
    )
    first, second = _branchless_basis(normal)
    directions = (
        local[..., :1] * first[:, None] + local[..., 1:2] * second[:, None]
        + local[..., 2:] * normal[:, None]
    )  # fmt: skip
    return directions.astype(np.float32)


def irradiance_table(lighting: Lighting, *, bins: int = IRRADIANCE_BINS) -> np.ndarray:
    """Unshadowed diffuse environment light as a function of ``dot(normal, up)``.

    Entry ``i`` is the mean environment radiance over cosine-weighted directions around a
    normal with ``dot(normal, up) = -1 + 2 i / (bins - 1)`` (that mean is ``E / pi``, what a
    Lambert albedo multiplies), estimated with :data:`IRRADIANCE_TABLE_SAMPLES` stratified
    samples from a fixed seed. Returns (bins, 3) float32.
    """
    key = (
        tuple(np.asarray(lighting.up, float).tolist()), tuple(lighting.sky_zenith),
        tuple(lighting.sky_horizon), tuple(lighting.ground), bins,
    )  # fmt: skip
    if key not in _IRRADIANCE_TABLES:
        _IRRADIANCE_TABLES[key] = _compute_irradiance_table(lighting, bins)
    return _IRRADIANCE_TABLES[key]


#: tables already computed, by environment (a few entries per process)
_IRRADIANCE_TABLES: dict = {}


def _compute_irradiance_table(lighting: Lighting, bins: int) -> np.ndarray:
    heights = np.linspace(-1.0, 1.0, bins)
    up = np.asarray(lighting.up, np.float64) / np.linalg.norm(lighting.up)
    side = _any_unit_perpendicular(up)
    normals = heights[:, None] * up + np.sqrt(1 - heights**2)[:, None] * side
    directions = cosine_directions(
        normals, IRRADIANCE_TABLE_SAMPLES, np.random.default_rng(IRRADIANCE_TABLE_SEED)
    )
    radiance = environment_radiance(directions, lighting)
    return radiance.mean(axis=1, dtype=np.float64).astype(np.float32)


def _any_unit_perpendicular(vector: np.ndarray) -> np.ndarray:
    axis = np.eye(3)[int(np.argmin(np.abs(vector)))]
    perpendicular = np.cross(vector, axis)
    return perpendicular / np.linalg.norm(perpendicular)


def _lookup_irradiance(table: np.ndarray, height: np.ndarray) -> np.ndarray:
    """Linear interpolation of :func:`irradiance_table` at ``height`` (k,) -> (k, 3)."""
    position = (np.clip(height, -1.0, 1.0) + 1.0) * ((len(table) - 1) / 2.0)
    lower = np.minimum(position.astype(np.int64), len(table) - 2)
    weight = (position - lower)[:, None].astype(np.float32)
    return table[lower] * (1 - weight) + table[lower + 1] * weight


def _hit_materials(arrays, meshes, images, hits, triangle, st, normal, view, back):
    """``(diffuse, f0, emissive, roughness, occlusion)`` of the hits from each mesh's material
    network; ``normal`` is turned by the material's normal map in place."""
    count = len(triangle)
    diffuse = np.zeros((count, 3), np.float32)
    emissive = np.zeros((count, 3), np.float32)
    f0 = np.zeros((count, 3), np.float32)
    roughness = np.zeros(count, np.float32)
    occlusion = np.zeros(count, np.float32)
    for mesh_index in np.unique(hits.mesh):
        where = np.flatnonzero(hits.mesh == mesh_index)
        mesh = meshes[mesh_index]
        sample = evaluate_surface(
            mesh.network, st[where] if arrays.has_uvs[mesh_index] else None, len(where), images
        )
        metal = sample.metallic[:, None]
        specular_flow = sample.use_specular_workflow[:, None]
        diffuse[where] = np.where(
            specular_flow, sample.diffuse_color, sample.diffuse_color * (1 - metal)
        )
        f0[where] = np.where(
            specular_flow,
            sample.specular_color,
            DIELECTRIC_F0 * (1 - metal) + sample.diffuse_color * metal,
        )
        emissive[where] = sample.emissive_color
        roughness[where] = sample.roughness
        occlusion[where] = sample.occlusion
        if sample.normal is not None and arrays.has_uvs[mesh_index]:
            local = triangle[where]
            handedness = arrays.handedness[local] * np.where(back[where], -1.0, 1.0)
            mapped = _tangent_frame_normals(
                normal[where], arrays.tangents[local], handedness, sample.normal.astype(np.float64)
            )
            # a mapped normal must still face the viewer
            facing = np.sum(mapped * view[where], axis=1) > 0
            normal[where] = np.where(facing[:, None], mapped, normal[where])

    return diffuse, f0, emissive, roughness, occlusion


def _key_light(
    scene, lighting, lifted, normal32, geometric, view32, n_dot_v, diffuse, f0, roughness
):
    """Radiance (k, 3) float32 the key light adds to the hits (shadowed by the scene)."""
    out = np.zeros_like(diffuse)
    light = np.asarray(lighting.key_direction, np.float32)
    n_dot_l = normal32 @ light
    lit = np.flatnonzero((n_dot_l > 0) & (geometric @ light > 0))
    if len(lit):
        shadowed = scene.occluded(lifted[lit], np.broadcast_to(light, (len(lit), 3)))
        lit = lit[~shadowed]
    if len(lit):
        nl = n_dot_l[lit][:, None]
        term = diffuse[lit] / math.pi
        if lighting.specular:
            half = _unit(light[None, :] + view32[lit])
            n_dot_h = np.clip(np.sum(normal32[lit] * half, axis=1), 0, 1)[:, None]
            v_dot_h = np.clip(np.sum(view32[lit] * half, axis=1), 0, 1)[:, None]
            nv = n_dot_v[lit][:, None]
            alpha = np.maximum(roughness[lit] ** 2, MIN_ALPHA)[:, None]
            distribution = alpha**2 / (math.pi * (n_dot_h**2 * (alpha**2 - 1) + 1) ** 2)
            k = (roughness[lit][:, None] + 1) ** 2 / 8
            visibility = (nl / (nl * (1 - k) + k)) * (nv / (nv * (1 - k) + k))
            fresnel = f0[lit] + (1 - f0[lit]) * (1 - v_dot_h) ** 5
            term = term * (1 - fresnel) + distribution * visibility * fresnel / (4 * nl * nv)
        out[lit] = term * np.asarray(lighting.key_irradiance, np.float32) * nl
    return out


def _shade_hits(
    scene: RayScene,
    arrays: _SceneArrays,
    meshes: Sequence[RenderMesh],
    images,
    lighting: Lighting,
    origins: np.ndarray,
    directions: np.ndarray,
    hits,
    rng: np.random.Generator,
    irradiance_table: np.ndarray,
) -> np.ndarray:
    """Radiance (k, 3) float32 of hit rays (``hits`` already restricted to hits)."""
    count = len(origins)
    up32 = np.asarray(lighting.up, np.float32)
    triangle = arrays.offsets[hits.mesh] + hits.triangle
    b1 = hits.u.astype(np.float64)[:, None]
    b2 = hits.v.astype(np.float64)[:, None]
    b0 = 1.0 - b1 - b2
    corners = arrays.corners[triangle]
    position = b0 * corners[:, 0] + b1 * corners[:, 1] + b2 * corners[:, 2]
    corner_normals = arrays.normals[triangle].astype(np.float64)
    normal = _unit(
        b0 * corner_normals[:, 0] + b1 * corner_normals[:, 1] + b2 * corner_normals[:, 2]
    )
    geometric = arrays.geometric_normals[triangle]
    view = -directions.astype(np.float64)
    # double-sided: turn both normals towards the viewer
    back = np.sum(geometric * view, axis=1) < 0
    geometric = np.where(back[:, None], -geometric, geometric)
    normal = np.where(back[:, None], -normal, normal)
    normal = np.where((np.sum(normal * view, axis=1) > 0)[:, None], normal, geometric)
    corner_uvs = arrays.uvs[triangle]
    st = b0 * corner_uvs[:, 0] + b1 * corner_uvs[:, 1] + b2 * corner_uvs[:, 2]

    diffuse, f0, emissive, roughness, occlusion = _hit_materials(
        arrays, meshes, images, hits, triangle, st, normal, view, back
    )
    normal32 = normal.astype(np.float32)
    view32 = view.astype(np.float32)
    n_dot_v = np.clip(np.sum(normal32 * view32, axis=1), 1e-4, 1.0)
    offset = (SURFACE_OFFSET * arrays.extent) * geometric
    lifted = (position + offset).astype(np.float32)
    radiance = emissive.copy()

    # environment: diffuse by cosine-weighted samples, specular in the mirror direction
    if lighting.environment_shadows:
        samples = lighting.environment_samples
        env_dirs = cosine_directions(normal, samples, rng)
        blocked = scene.occluded(
            np.repeat(lifted, samples, axis=0), env_dirs.reshape(-1, 3)
        ).reshape(count, samples)
        env = environment_radiance(env_dirs, lighting) * (~blocked)[..., None]
        irradiance = env.mean(axis=1)  # = E / pi for a Lambert surface
    else:
        # unshadowed, the integral depends on dot(normal, up) only: a noise-free table
        irradiance = _lookup_irradiance(irradiance_table, normal32 @ up32)
    ambient = diffuse * irradiance
    if lighting.specular:
        fresnel_env = (
            f0 + (np.maximum(1 - roughness[:, None], f0) - f0) * ((1 - n_dot_v) ** 5)[:, None]
        )
        mirror = 2 * n_dot_v[:, None] * normal32 - view32
        reflected = environment_radiance(mirror, lighting)
        blur = roughness[:, None]
        ambient = ambient * (1 - fresnel_env) + fresnel_env * (
            reflected * (1 - blur) + irradiance * blur
        )
    radiance += occlusion[:, None] * ambient

    if lighting.key_direction is not None:
        radiance += _key_light(
            scene, lighting, lifted, normal32, geometric, view32, n_dot_v, diffuse, f0, roughness
        )
    return radiance


def render_image(
    meshes: Sequence[RenderMesh],
    camera: ViewCamera,
    *,
    width: int,
    height: int,
    samples: int = 4,
    seed: int = 0,
    lighting: Lighting | None = None,
    images=None,
    progress: Callable[[int, int], None] | None = None,
    ray_scene: RayScene | None = None,
    workers: int | None = None,
) -> np.ndarray:
    """Ray-trace one image.

    Parameters
    ----------
    meshes : sequence of RenderMesh
        World-space geometry with its material network.
    camera : ViewCamera
        Widened to ``width / height`` here.
    width, height : int
        Image size in pixels.
    samples : int
        Camera rays per pixel (stratified; 1 = the pixel centre).
    seed : int
        Seeds every random choice (sub-pixel positions, environment samples).
    lighting : Lighting, optional
        Default: :meth:`Lighting.studio` with Y up.
    images : mapping, optional
        Decoded textures by ``TextureInput.image_key``, from
        :func:`usdwear.preview.shading.load_images`.
    progress : callable(done_rows, total_rows), optional
        Called after each block of rows.
    ray_scene : RayScene, optional
        Prebuilt scene of ``meshes`` (same order), e.g. shared between stories.
    workers : int or None
        Ray-tracing threads of the scene built here (not of ``ray_scene``); ``None`` = every
        core this process may run on. The image is the same for any count.

    Returns
    -------
    (height, width, 3) float32
        Linear radiance, row 0 = top, not clamped.
    """
    if width < 1 or height < 1 or samples < 1:
        raise ValueError(f"size {width}x{height} and samples {samples} must be >= 1")
    camera = camera.fitted(width / height)
    lighting = lighting or Lighting.studio(np.array([0.0, 1.0, 0.0]), camera)
    images = images or {}
    arrays = _SceneArrays(meshes)
    scene = ray_scene or RayScene(
        [(m.geometry.points, m.geometry.triangles) for m in meshes], workers=workers
    )
    table = irradiance_table(lighting)
    image = np.zeros((height, width, 3), np.float32)
    rows_per_block = max(1, BLOCK_RAYS // (width * samples))
    for start in range(0, height, rows_per_block):
        rows = range(start, min(start + rows_per_block, height))
        rng = np.random.default_rng([seed, start])
        offsets = pixel_offsets(samples, len(rows) * width, rng)
        origins, directions = primary_rays(camera, width, height, rows, offsets)
        hits = scene.intersect(origins, directions)
        radiance = environment_radiance(directions, lighting)
        hit = np.flatnonzero(hits.triangle >= 0)
        if len(hit):
            subset = type(hits)(*(getattr(hits, f)[hit] for f in hits.__dataclass_fields__))
            radiance[hit] = _shade_hits(
                scene, arrays, meshes, images, lighting,
                origins[hit], directions[hit], subset, rng, table,
            )  # fmt: skip
        block = radiance.reshape(len(rows), width, samples, 3).mean(axis=2)
        image[rows.start : rows.stop] = block
        if progress is not None:
            progress(rows.stop, height)
    return image


def coverage_mask(
    meshes: Sequence[RenderMesh],
    camera: ViewCamera,
    *,
    width: int,
    height: int,
    workers: int | None = None,
) -> np.ndarray:
    """(height, width) bool: which pixel centres see a mesh (for framing checks).

    ``workers``: ray-tracing threads (``None`` = every core this process may run on).
    """
    camera = camera.fitted(width / height)
    scene = RayScene([(m.geometry.points, m.geometry.triangles) for m in meshes], workers=workers)
    offsets = pixel_offsets(1, width * height, np.random.default_rng(0))
    origins, directions = primary_rays(camera, width, height, range(height), offsets)
    return (scene.intersect(origins, directions).triangle >= 0).reshape(height, width)
