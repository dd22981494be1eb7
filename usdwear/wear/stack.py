"""The wear stack: every layer of :mod:`usdwear.wear.layers` in order, from baked maps and a
story's usage to the PBR channels (thesis 3.2, 4.1).

Three phases, so a story change costs only the last two:

1. :func:`precompute_patterns` (once per mesh, parameters and look): each layer's ``patterns``
   (every 3D noise, the materials, the story-independent parts of the filters) and the slope
   warp of the usage map, in a :class:`usdwear.wear.patterns.PatternCache`.
2. :func:`story_masks` (per story): usage enters, each layer's ``masks`` come out, in the order
   the filters need one another: edge wear ▸ walk and stairs ▸ scratches ▸ their combination
   (the paint worn through) ▸ dirt ▸ dust.
3. :func:`layer` / :func:`story_channels`: each layer's ``layer`` step onto one
   :class:`usdwear.wear.layers.base.Surface`, bottom to top as :data:`LAYER_ORDER` lists them,
   then the occlusion and the normal map (:mod:`usdwear.wear.relief`).

Every number is a field of the parameters' :class:`usdwear.look.Look`; each layer's module doc
says which. Masks and layering are per texel, so they run in row blocks that give the same
bytes as the whole map.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.kernels import noise, ops, seeds
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.materials import MaterialSample
from usdwear.wear.layers import bound as bound_layers
from usdwear.wear.layers import dirt, dust, edge, paint, scratches, under, walk
from usdwear.wear.layers.base import PatternBlock, StoryRows, Surface, blend
from usdwear.wear.layers.bound import BoundLayers
from usdwear.wear.masks import WearMasks, check_usage
from usdwear.wear.parameters import WearParameters
from usdwear.wear.patterns import (
    MATERIAL_STORAGE_DTYPE,
    PatternCache,
    check_patterns,
    patterns_key,
)
from usdwear.wear.relief import wear_normal
from usdwear.wear.texels import NoiseTexels, rows_per_block, texels_per_metre, unused_texels


@dataclass(frozen=True)
class Layer:
    """One step of the stack: ``apply(surface, story)`` changes the surface's rows in place."""

    name: str
    apply: Callable[[Surface, StoryRows], None]


#: bottom to top, over the under-material the coat sits on: the coat, the under-material where
#: the coat is worn through, the three dirt levels, the polish of walked flats, scratches, dust
LAYER_ORDER = (
    Layer("paint", paint.layer),
    Layer("exposed", under.layer),
    Layer("stain", dirt.STAIN.layer),
    Layer("film", dirt.FILM.layer),
    Layer("deposit", dirt.DEPOSIT.layer),
    Layer("polish", walk.layer),
    Layer("scratches", scratches.layer),
    Layer("dust", dust.layer),
)


@dataclass(frozen=True, eq=False)
class PBRChannels:
    """UsdPreviewSurface inputs of one mesh in one story.

    Attributes
    ----------
    base_color : (N, N, 3) float32
        Linear Rec.709 albedo in [0, 1] (the texture writer converts to sRGB).
    roughness : (N, N) float32 in [0, 1].
    normal : (N, N, 3) float32
        Unit tangent-space normals, +Y = towards increasing t (OpenGL), z > 0.
    occlusion : (N, N) float32 in [0, 1].
    height : (N, N) float32
        Combined relief in metres (what the normal map was derived from).
    metallic : float or (N, N) float32
        0 where every layer is usdwear's own (dielectrics); a map where the asset's own
        material wears (``BoundLayers``).
    opacity : float or (N, N) float32
        1 where every layer is opaque; a map where the asset's own material is not.
    """

    base_color: np.ndarray
    roughness: np.ndarray
    normal: np.ndarray
    occlusion: np.ndarray
    height: np.ndarray
    metallic: float | np.ndarray = 0.0
    opacity: float | np.ndarray = 1.0


# --- phase 1: patterns -------------------------------------------------------------------------


def _allocate_in_memory(name: str, shape: tuple, dtype) -> np.ndarray:
    return np.empty(shape, dtype=dtype)


def _allocate_material(prefix: str, n: int, allocate, relief_depth: float = 0.0):
    """A MaterialSample of (n, n) maps made by ``allocate`` (colour and roughness stored as
    :data:`MATERIAL_STORAGE_DTYPE`, height float32)."""
    return MaterialSample(
        base_color=allocate(f"{prefix}.base_color", (n, n, 3), MATERIAL_STORAGE_DTYPE),
        roughness=allocate(f"{prefix}.roughness", (n, n), MATERIAL_STORAGE_DTYPE),
        height=allocate(f"{prefix}.height", (n, n), np.float32),
        relief_depth=relief_depth,
    )


def _edge_spread(maps: BakedMaps, look, pattern_scale: float, per_metre: float) -> np.ndarray:
    """Whole-map filter 1: wear spreads out from convex edges (a blur, normalised by its max)."""
    convex_map = ops.levels(
        np.clip(np.asarray(maps.curvature, dtype=np.float32), -1.0, 1.0),
        in_low=0.0,
        in_high=look.surface.curvature_full,
    )
    spread = ops.gaussian_blur(convex_map, look.edge_wear.spread * pattern_scale * per_metre)
    del convex_map
    spread *= np.float32(look.edge_wear.spread_weight / max(float(spread.max()), 1e-6))
    return spread


class _PatternJob:
    """One :func:`precompute_patterns` run: its inputs, the result arrays, and the two
    row-block passes (the layers' patterns, then the coat over the under-material)."""

    def __init__(self, maps: BakedMaps, params: WearParameters, allocate, *, step, workers):
        self.maps, self.params, self.step, self.workers = maps, params, step, workers
        self.look = look = params.look
        n = self.n = maps.resolution
        self.position = np.asarray(maps.position, dtype=np.float32)
        self.used, self.unused_point = unused_texels(self.position, maps.triangle)
        self.pattern_scale = s = float(params.pattern_scale)
        self.seed = int(params.seed)
        per_metre = texels_per_metre(maps)
        self.per_metre = per_metre
        self.texel_size = texel_size = 1.0 / per_metre if per_metre > 0 else 0.0
        self.under_options = under.material_options(params, texel_size)
        self.low_stretch = under.low_wear_stretch(params)
        self.spread = _edge_spread(maps, look, s, per_metre)
        self.allocate = allocate
        self.under = _allocate_material("under", n, allocate)
        self.edge = edge.EdgePatterns.allocate("edge", n, allocate)
        self.walk = walk.WalkPatterns.allocate("walk", n, allocate)
        depth = scratches.groove_depth(look, s, texel_size)
        self.scratches = scratches.ScratchPatterns.allocate(
            "scratches", n, allocate, scratch_depth=depth
        )
        self.dirt = dirt.DirtPatterns.allocate("dirt", n, allocate)
        self.dust = dust.DustPatterns.allocate("dust", n, allocate)
        # whole-map inputs of the later filters: the coat reads the mean under roughness, the
        # slope warp the gradient of its grunge
        self.under_roughness = np.empty((n, n), dtype=np.float32)
        self.slope_grunge = np.empty((n, n), dtype=np.float32)
        self.relief_depths: set[float] = set()
        self.frames = scratches.scratch_frames(maps, look, seed=self.seed, stairs=params.stairs)

    def _block(self, rows: slice, texels: NoiseTexels, relief: np.ndarray) -> PatternBlock:
        maps, look = self.maps, self.look
        curvature = np.clip(np.asarray(maps.curvature[rows], dtype=np.float32), -1.0, 1.0)
        up = np.clip(np.asarray(maps.up_facing[rows], dtype=np.float32), -1.0, 1.0)
        return PatternBlock(
            rows=rows,
            texels=texels,
            look=look,
            pattern_scale=self.pattern_scale,
            seed=self.seed,
            texel_size=self.texel_size,
            ao=np.clip(np.asarray(maps.ao[rows], dtype=np.float32), 0.0, 1.0),
            curvature=curvature,
            up=up,
            convex=ops.levels(curvature, in_low=0.0, in_high=look.surface.curvature_full),
            relief=relief,
            spread=self.spread[rows],
            wall=np.float32(1.0) - ops.smoothstep(np.abs(up), *look.edge_wear.wall_up_range),
        )

    def layers(self, first: int, last: int) -> None:
        """Pass 1 on rows ``first:last``: the under-material, then every layer's patterns."""
        rows = slice(first, last)
        used = None if self.used is None else self.used[rows]
        texels = NoiseTexels(self.position[rows], used, self.unused_point, workers=self.workers)
        material = under.patterns(texels, self.params, self.under_options)
        self.relief_depths.add(material.relief_depth)
        self.under.base_color[rows] = material.base_color
        self.under.roughness[rows] = material.roughness
        self.under.height[rows] = material.height
        self.under_roughness[rows] = material.roughness
        block = self._block(rows, texels, material.relief_for_wear())
        del material
        shape = edge.edge_shape(block)
        edge_maps = edge.patterns(block, shape, low_stretch=self.low_stretch)
        self.edge.write(rows, edge_maps)
        self.walk.write(rows, walk.patterns(block, shape, edge_maps))
        del shape, edge_maps
        self.scratches.write(rows, scratches.patterns(block, self.frames, self.position))
        self.dirt.write(rows, dirt.patterns(block))
        self.dust.write(rows, dust.patterns(block))
        del block
        # box A: the grunge that drives the slope blur of the usage map (warped whole after)
        self.slope_grunge[rows] = texels.fbm(
            scale=self.pattern_scale * self.look.usage.slope_grunge_size,
            seed=seeds.stream(self.seed, "usage.slope_grunge"),
            octaves=3,
        )

    def usage_warp(self) -> ops.SlopeWarp:
        """Whole-map filter 2: the slope blur of the usage map along a grunge (texels)."""
        n, usage_look = self.n, self.look.usage
        distance_px = usage_look.slope_distance * self.pattern_scale * self.per_metre
        distance_px = float(np.clip(distance_px, 0.0, n / 8.0))
        warp = ops.slope_warp(
            self.slope_grunge, distance_px=distance_px, samples=usage_look.slope_samples
        )
        self.slope_grunge = None  # freed (the blocks that wrote it are done)
        grad_r = self.allocate("usage_warp.grad_r", (n, n), np.float32)
        grad_c = self.allocate("usage_warp.grad_c", (n, n), np.float32)
        grad_r[:] = warp.grad_r
        grad_c[:] = warp.grad_c
        return ops.SlopeWarp(grad_r, grad_c, warp.distance_px, warp.samples, warp.shape)

    @property
    def relief_depth(self) -> float:
        (depth,) = self.relief_depths if self.relief_depths else {0.0}
        return depth

    def coats(self) -> MaterialSample:
        """Pass 2: the coat over the whole under-material (its roughness follows the mean of
        the under-material's map), per texel but not through the noise skip."""
        roughness = self.under_roughness
        mean_under = float(roughness.mean()) if roughness.size else 0.0
        relief_depth = self.relief_depth
        coat = _allocate_material("paint", self.n, self.allocate, relief_depth)
        height = self.under.height

        def work(first: int, last: int) -> None:
            rows = slice(first, last)
            below = MaterialSample(
                base_color=None,
                roughness=roughness[rows],
                height=np.asarray(height[rows], dtype=np.float32),
                relief_depth=relief_depth,
            )
            sample = paint.patterns(below, self.position[rows], self.params, mean_under=mean_under)
            coat.base_color[rows] = sample.base_color
            coat.roughness[rows] = sample.roughness
            coat.height[rows] = sample.height

        noise.for_each_chunk(self.n, work, step=self.step, workers=self.workers)
        self.under_roughness = None  # freed
        return coat


def precompute_patterns(
    maps: BakedMaps,
    params: WearParameters,
    *,
    block_rows: int | None = None,
    allocate=None,
    workers: int = DEFAULT_WORKERS,
) -> PatternCache:
    """Everything of the wear filters that does not depend on the story (module doc, phase 1).

    Costs a handful of 3D noise evaluations over the texels; reuse the result for every story
    of the mesh (:mod:`usdwear.cache.patterns` keeps it on disk). Per-texel work (noise,
    materials, their combinations) runs in row blocks of ``block_rows`` rows (default about
    :data:`usdwear.wear.texels.BLOCK_TEXELS` texels) on ``workers`` noise threads, each block
    written straight into its rows of the results; only the filters that need whole maps (the
    edge-spread blur, the slope warp's gradient, the mean under-material roughness) hold an
    (N, N) float32 map. The bytes do not depend on ``block_rows`` or ``workers``.

    ``allocate(name, shape, dtype)`` makes each result array (default: ``np.empty``); it may
    return any object that takes ``out[rows] = block`` and gives ``out[rows]`` back (a file
    region, so a 4096^2 mesh never holds its patterns in memory).
    """
    workers = noise.check_workers(workers)
    step = rows_per_block(maps.resolution, block_rows)
    job = _PatternJob(maps, params, allocate or _allocate_in_memory, step=step, workers=workers)
    noise.for_each_chunk(job.n, job.layers, step=step, workers=workers, label="patterns rows")
    usage_warp = job.usage_warp()
    coat = job.coats()
    material = job.under
    return PatternCache(
        key=patterns_key(maps, params),
        resolution=job.n,
        look=params.look,
        under=MaterialSample(
            material.base_color, material.roughness, material.height, job.relief_depth
        ),
        paint=coat,
        usage_warp=usage_warp,
        edge=job.edge,
        walk=job.walk,
        scratches=job.scratches,
        dirt=job.dirt,
        dust=job.dust,
    )


# --- phase 2: masks ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LayerRows:
    """Rows of every layer's pattern maps, read once for a row block's masks and layering."""

    edge: edge.EdgePatterns
    walk: walk.WalkPatterns
    scratches: scratches.ScratchPatterns
    dirt: dirt.DirtPatterns
    dust: dust.DustPatterns

    @classmethod
    def of(cls, patterns: PatternCache, rows: slice) -> LayerRows:
        return cls(*(maps.rows(rows) for maps in patterns.layer_maps()))


def compute_masks(
    maps: BakedMaps,
    usage: np.ndarray,
    params: WearParameters,
    *,
    patterns: PatternCache | None = None,
    workers: int = DEFAULT_WORKERS,
) -> WearMasks:
    """The imperfection masks of one mesh in one story, whole.

    ``usage``: (N, N) float32 in [0, 1] per texel (:func:`usdwear.wear.usage.remap_usage`), row
    0 = top; ``patterns`` from :func:`precompute_patterns` with the same maps and parameters
    (computed if omitted); ``workers``: threads of the slope blur (no byte depends on it).
    Edge wear is 0 wherever the slope-blurred usage is 0 and never decreases when usage rises;
    dirt is 0 on faces that cannot hold it; dust and dirt never share a texel.
    """
    if patterns is None:
        patterns = precompute_patterns(maps, params, workers=workers)
    else:
        check_patterns(patterns, maps, params)
    used = patterns.usage_warp.apply(check_usage(usage, maps.resolution), workers=workers)
    return story_masks(used, patterns, stairs=params.stairs)


def story_masks(
    used: np.ndarray,
    patterns: PatternCache,
    *,
    stairs: bool,
    rows: slice = slice(None),
    extras: bool = True,
    layer_rows: LayerRows | None = None,
) -> WearMasks:
    """The masks of rows ``rows`` of the map from the slope-blurred usage of those rows.

    ``used`` : (R, N) float32, rows ``rows`` of ``usage_warp.apply(usage)``; ``layer_rows``:
    the same rows of the layers' maps when already read. ``extras=False`` drops the debug
    intermediates. The numbers come from ``patterns.look``.
    """
    p = layer_rows or LayerRows.of(patterns, rows)
    look = patterns.look
    edge_masks = edge.masks(used, p.edge, look)
    walk_masks = walk.masks(used, p.walk, look, usage_low=edge_masks.usage_low, stairs=stairs)
    scratch_masks = scratches.masks(used, p.scratches, look)
    terms = (
        walk_masks.walk_wear,
        walk_masks.stairs_wear if stairs else None,
        walk_masks.rub_through,
    )
    combined, edge_wear = edge.combine(edge_masks, terms, look, scratch_masks.cut)
    dirt_masks = dirt.masks(used, p.dirt, look, wear_high=edge_masks.high, wear_low=edge_masks.low)
    dust_masks = dust.masks(p.dust, dust_band=dirt_masks.dust_band, dirt_levels=dirt_masks.levels)
    stain, film, deposit = dust_masks.dirt_levels
    debug = {
        "usage_high": edge_masks.usage_high,
        "usage_low": edge_masks.usage_low,
        "walk_wear": walk_masks.walk_wear,
        "rub_through": walk_masks.rub_through,
        "wear_combined": combined,
        "wear_mix": dirt_masks.wear_mix,
        "usage_dirt": dirt_masks.usage_dirt,
        "band_stain": dirt_masks.bands[0],
        "band_film": dirt_masks.bands[1],
        "band_deposit": dirt_masks.bands[2],
        "band_dust": dirt_masks.dust_band,
        "dust_wanted": dust_masks.wanted,
    }
    return WearMasks(
        usage=used,
        edge_wear_high=edge_masks.high,
        edge_wear_low=edge_masks.low,
        stairs_wear=walk_masks.stairs_wear,
        edge_wear=edge_wear,
        dirt_stain=stain,
        dirt_film=film,
        dirt_deposit=deposit,
        dust=dust_masks.dust,
        scratches=scratch_masks.scratches,
        polish=walk_masks.polish,
        extras=debug if extras else {},
    )


# --- phase 3: layering -------------------------------------------------------------------------


def allocate_surface(n: int, bound: BoundLayers | None = None) -> Surface:
    """The whole-map channels a story is layered into (metallic, opacity and the artist's
    normal only where ``bound`` needs them)."""
    return Surface.allocate(
        n,
        metallic=bound is not None,
        opacity=bound is not None and bound.opacity,
        artist_normal=bound is not None and bound.has_normal,
    )


def _finish(surface: Surface, story: StoryRows, maps: BakedMaps) -> None:
    """After the last layer: channels clipped to their ranges, the artist's normal unit
    length, and the occlusion (the bake's AO darkened in the visible material's cavities,
    never lighter than the artist's own occlusion)."""
    np.clip(surface.base_color, 0.0, 1.0, out=surface.base_color)
    np.clip(surface.roughness, 0.0, 1.0, out=surface.roughness)
    if surface.artist_normal is not None:
        n = surface.artist_normal
        n /= np.maximum(np.sqrt(np.einsum("...i,...i->...", n, n)), np.float32(1e-12))[..., None]
    relief = story.coat.relief()
    blend(relief, story.under.relief(), story.masks.edge_wear)
    cavity = ops.clamp01((np.float32(0.5) - relief) * np.float32(2.0))
    occlusion = np.clip(np.asarray(maps.ao[story.rows], dtype=np.float32), 0.0, 1.0)
    occlusion *= np.float32(1.0) - np.float32(story.look.layer.micro_occlusion) * cavity
    bound = story.bound
    for artist in (bound.finish, bound.under) if bound is not None else ():
        if artist is not None and artist.occlusion is not None:
            # the artist's occlusion is of the same geometry (often baked from a finer one):
            # the darker of the two, never their product (that would darken crevices twice)
            np.minimum(occlusion, artist.occlusion[story.rows], out=occlusion)
    np.clip(occlusion, 0.0, 1.0, out=surface.occlusion)


def _layer_rows(
    maps: BakedMaps,
    masks: WearMasks,
    patterns: PatternCache,
    rows: slice,
    out: Surface,
    bound: BoundLayers | None = None,
    layer_rows: LayerRows | None = None,
) -> None:
    """Every layer of :data:`LAYER_ORDER` on rows ``rows`` of ``out`` (whole-map channels);
    ``masks`` hold those rows only. Per texel, so blocks give the same bytes as the whole map."""
    under_rows, coat_rows = bound_layers.samples(patterns, rows, bound)
    story = StoryRows(
        rows=rows,
        look=patterns.look,
        masks=masks,
        under=under_rows,
        coat=coat_rows,
        patterns=layer_rows or LayerRows.of(patterns, rows),
        bound=bound,
    )
    surface = out.rows(rows)
    for step in LAYER_ORDER:
        step.apply(surface, story)
    _finish(surface, story, maps)


def layer(
    maps: BakedMaps,
    masks: WearMasks,
    params: WearParameters,
    *,
    patterns: PatternCache | None = None,
    workers: int = DEFAULT_WORKERS,
    bound: BoundLayers | None = None,
) -> PBRChannels:
    """Every layer of :data:`LAYER_ORDER` over the whole map through ``masks`` (from
    :func:`compute_masks` for the same maps and parameters), then the normal map.

    ``patterns``: the ones the masks were computed with (built if omitted, on ``workers``
    noise threads); ``bound``: the asset's own materials in place of paint or under-material.
    """
    if patterns is None:
        patterns = precompute_patterns(maps, params, workers=workers)
    else:
        check_patterns(patterns, maps, params)
    surface = allocate_surface(maps.resolution, bound)
    _layer_rows(maps, masks, patterns, slice(None), surface, bound)
    normal = wear_normal(surface.height, maps, patterns.look, surface.artist_normal)
    return PBRChannels(
        base_color=surface.base_color,
        roughness=surface.roughness,
        normal=normal,
        occlusion=surface.occlusion,
        height=surface.height,
        metallic=0.0 if surface.metallic is None else surface.metallic,
        opacity=1.0 if surface.opacity is None else surface.opacity,
    )


def story_channels(
    maps: BakedMaps,
    usage: np.ndarray,
    params: WearParameters,
    *,
    patterns: PatternCache,
    block_rows: int | None = None,
    workers: int = DEFAULT_WORKERS,
    bound: BoundLayers | None = None,
) -> Surface:
    """The layered :class:`Surface` of one story (normal map not yet derived), masks never
    held whole.

    The same bytes as ``layer(maps, compute_masks(maps, usage, ...), ...)`` but the masks and
    the layering run in row blocks of ``block_rows`` rows (default about
    :data:`usdwear.wear.texels.BLOCK_TEXELS` texels) on ``workers`` threads, so only the
    surface's maps are full-size (a 4096^2 story needs ~0.4 GB for them instead of ~3 GB of
    masks and temporaries). Derive the normal map with :func:`usdwear.wear.relief.wear_normal`
    from ``height`` and ``artist_normal`` (it needs the neighbours). No byte depends on
    ``block_rows`` or ``workers``.
    """
    check_patterns(patterns, maps, params)
    n = maps.resolution
    step = rows_per_block(n, block_rows)
    used = patterns.usage_warp.apply(check_usage(usage, n), workers=workers)
    surface = allocate_surface(n, bound)

    def work(first: int, last: int) -> None:
        rows = slice(first, last)
        p = LayerRows.of(patterns, rows)
        masks = story_masks(
            used[rows], patterns, stairs=params.stairs, rows=rows, extras=False, layer_rows=p
        )
        _layer_rows(maps, masks, patterns, rows, surface, bound, layer_rows=p)

    noise.for_each_chunk(n, work, step=step, workers=workers, label="derive rows")
    return surface


def derive(
    maps: BakedMaps,
    usage: np.ndarray,
    params: WearParameters,
    *,
    patterns: PatternCache | None = None,
    workers: int = DEFAULT_WORKERS,
    bound: BoundLayers | None = None,
) -> tuple[WearMasks, PBRChannels]:
    """Masks and PBR channels of one mesh in one story, whole (for looking at them).

    Pass the same ``patterns`` (from :func:`precompute_patterns`) for every story of a mesh so
    the noise and materials are evaluated once. ``workers``: noise threads (no byte depends
    on it).
    """
    if patterns is None:
        patterns = precompute_patterns(maps, params, workers=workers)
    masks = compute_masks(maps, usage, params, patterns=patterns, workers=workers)
    return masks, layer(maps, masks, params, patterns=patterns, bound=bound)
