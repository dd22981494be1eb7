"""Phase 1 of the wear filters: the story-independent patterns of one mesh (thesis 3.2, 4.1).

:func:`precompute_patterns` runs once per mesh, parameters and look: every 3D noise, the
materials, and the story-independent parts of the filters (edge-wear looks, walk grunge, stairs
filter, dirt base, dust base, the slope blur of the usage map). Noise is evaluated on
object-space position, so patterns neither repeat nor break at UV seams (the limitations of the
thesis's Substance filters, 3.2.1-3.2.3). Usage enters in phase 2 (:mod:`usdwear.wear.masks`,
whose module doc says where each filter comes from). Every number of the filters is a field of
the parameters' :class:`usdwear.look.Look`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.errors import UsageInputError
from usdwear.kernels import noise, ops, seeds
from usdwear.kernels.noise import DEFAULT_WORKERS, FBM_STD
from usdwear.look import DIRT_LEVELS, DUST, Look
from usdwear.materials import UNDER_MATERIALS, MaterialSample, paint
from usdwear.materials.dirt import ClumpLayer, clump_options
from usdwear.materials.wood import grain_stretch
from usdwear.wear.parameters import WearParameters
from usdwear.wear.scratches import groove_depth, scratch_frames, scratch_lines
from usdwear.wear.texels import NoiseTexels, rows_per_block, texels_per_metre, unused_texels

log = logging.getLogger(__name__)

#: the (N, N) float32 maps of a PatternCache besides materials and the slope warp
PATTERN_MAPS = (
    "exposure",
    "walk_reach",
    "walk_grunge",
    "grunge_high",
    "grunge_low",
    "edge_filter_high",
    "edge_filter_low",
    "stairs_filter",
    "dirt_base",
    "dirt_keep",
    "dirt_settle",
    "dirt_grunge",
    "band_shift",
    "dust_base",
    "scratch_lines",
)
#: storage dtype of material colour and roughness in a PatternCache: float16 keeps ~3 decimal
#: digits in [0, 1], far finer than the 8-bit textures they end up in, for half the bytes
MATERIAL_STORAGE_DTYPE = np.float16


class PatternMismatchError(UsageInputError):
    """A :class:`PatternCache` was built for other maps, parameters or look."""


@dataclass(frozen=True, eq=False)
class PatternCache:
    """Story-independent arrays of one mesh for one :class:`WearParameters` (see module doc).

    Every (N, N) array is float32 in [0, 1] unless said otherwise; ``under`` and ``paint``
    colour and roughness are stored as :data:`MATERIAL_STORAGE_DTYPE`. ``look`` is the look the
    arrays were made with; the story phase reads its remaining numbers from it.
    """

    key: tuple
    resolution: int
    look: Look
    under: MaterialSample
    paint: MaterialSample
    dirt: dict[str, ClumpLayer]
    dust: ClumpLayer
    usage_warp: ops.SlopeWarp
    exposure: np.ndarray
    walk_reach: np.ndarray
    walk_grunge: np.ndarray
    grunge_high: np.ndarray
    grunge_low: np.ndarray
    edge_filter_high: np.ndarray
    edge_filter_low: np.ndarray
    stairs_filter: np.ndarray
    dirt_base: np.ndarray
    dirt_keep: np.ndarray
    dirt_settle: np.ndarray
    dirt_grunge: np.ndarray
    band_shift: np.ndarray
    dust_base: np.ndarray
    scratch_lines: np.ndarray
    #: depth in metres of a full-strength scratch groove on this map (prefiltered)
    scratch_depth: float

    def debug_layers(self) -> dict[str, np.ndarray]:
        """Every (N, N) intermediate by name (prefixed ``pattern_``)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if getattr(value, "ndim", 0) == 2:  # in memory or a pattern store's StoredArray
                out[f"pattern_{f.name}"] = np.asarray(value)
        out["pattern_under_relief"] = self.under.rows().relief()
        return out


def patterns_key(maps: BakedMaps, params: WearParameters) -> tuple:
    """What a :class:`PatternCache` is built from besides the maps' arrays: the resolution,
    the parameters the patterns read and the sha256 digest of the look (every field)."""
    return (
        maps.resolution,
        params.under_material,
        params.paint_color,
        float(params.pattern_scale),
        int(params.seed),
        bool(params.stairs),  # the scratches of a flight follow its climb
        int(params.grain_axis),
        params.look.digest(),
        params.bound,
    )


def check_patterns(patterns: PatternCache, maps: BakedMaps, params: WearParameters) -> None:
    """:class:`PatternMismatchError` unless ``patterns`` were built for these maps and
    parameters (and their look)."""
    expected = patterns_key(maps, params)
    if patterns.key != expected:
        raise PatternMismatchError(
            "patterns",
            patterns.key,
            f"were built for other maps/parameters/look; expected {expected}: "
            "call precompute_patterns(maps, params)",
        )


def _allocate_in_memory(name: str, shape: tuple, dtype) -> np.ndarray:
    return np.empty(shape, dtype=dtype)


@dataclass(frozen=True, eq=False)
class _Block:
    """The baked inputs of one row block, each (R, N) float32, clipped to their ranges."""

    ao: np.ndarray  # [0, 1]
    curvature: np.ndarray  # [-1, 1], > 0 convex
    up: np.ndarray  # [-1, 1], 1 = floor
    convex: np.ndarray  # [0, 1], convex edges (curvature ramped to surface.curvature_full)
    relief: np.ndarray  # [0, 1], the under-material's relief (0 pits, 1 peaks)
    spread: np.ndarray  # [0, edge_wear.spread_weight], wear spread out from convex edges
    wall: np.ndarray  # [0, 1], steep faces (|up| below edge_wear.wall_up_range), box B


def _edge_filters(texels: NoiseTexels, block: _Block, look: Look, *, s, seed, low_stretch):
    """Edge wear and walked surfaces of a block (4.1 boxes A-D, 3.2.4): ``{name: (R, N)}``."""
    one = np.float32(1.0)
    edge, high, low, walk = look.edge_wear, look.edge_wear.high, look.edge_wear.low, look.walk
    floor = np.float32(edge.grunge_floor)
    ao, up, relief = block.ao, block.up, block.relief
    out = {}
    # box B: steep faces, by |up|
    wall = block.wall
    # boxes A-C: exposure and edge shape, the under-material's relief shaping both
    ao_edge = ao * (one - np.float32(1.0 - edge.wall_ao_fade) * wall)
    exposure_range = look.surface.exposure_ao_range
    exposure = ops.levels(ao_edge, in_low=exposure_range[0], in_high=exposure_range[1])
    exposure *= one - np.float32(edge.relief_to_exposure) * (one - relief)
    out["exposure"] = exposure
    edge_core = np.maximum(block.convex, block.spread)
    edge_shape = ops.clamp01(
        edge_core + np.float32(edge.relief_to_curvature) * (relief - np.float32(0.5))
    )
    edge_base = edge_shape * exposure

    # box D: grunges (standard for high use, grain-following for low use)
    blotches = texels.fbm(
        scale=s * high.grunge_size, seed=seeds.stream(seed, "edge.blotches"), octaves=4
    )
    chips = texels.worley(
        scale=s * high.grunge_size * high.chip_size, seed=seeds.stream(seed, "edge.chips")
    )
    blotch_weight, chip_weight = (np.float32(w) for w in high.grunge_mix)
    grunge_high = ops.levels(
        blotch_weight * blotches + chip_weight * chips,
        in_low=high.grunge_window[0],
        in_high=high.grunge_window[1],
    )
    del blotches, chips
    out["grunge_high"] = grunge_high
    grain = texels.fbm(
        scale=s * low.grunge_size,
        seed=seeds.stream(seed, "edge.grain"),
        octaves=3,
        stretch=low_stretch,
    )
    grain_weight, relief_weight = (np.float32(w) for w in low.grunge_mix)
    grunge_low = ops.levels(
        grain_weight * grain + relief_weight * relief,
        in_low=low.grunge_window[0],
        in_high=low.grunge_window[1],
    )
    del grain
    out["grunge_low"] = grunge_low
    high_pattern = ops.lerp(grunge_high, grunge_low, wall * np.float32(edge.wall_pattern_mix))
    out["edge_filter_high"] = ops.histogram_scan(
        edge_base * (floor + (one - floor) * high_pattern),
        position=high.level,
        contrast=high.contrast,
    )
    del high_pattern, wall
    out["edge_filter_low"] = ops.histogram_scan(
        edge_base * (floor + (one - floor) * grunge_low),
        position=low.level,
        contrast=low.contrast,
    )
    del edge_base
    # walked surfaces: up-facing floors and treads, and the edges beside them (nosings);
    # the stories read only the sum of the field and the edge boost
    walk_field = np.maximum(ops.smoothstep(up, *walk.up_range), edge_shape)
    walk_field *= exposure
    mix_high, mix_low, mix_relief = (np.float32(w) for w in walk.grunge_mix)
    out["walk_grunge"] = ops.levels(
        mix_high * grunge_high + mix_low * grunge_low + mix_relief * relief,
        in_low=walk.grunge_window[0],
        in_high=walk.grunge_window[1],
    )
    walk_edge = np.float32(walk.edge_boost) * edge_core * exposure
    out["walk_reach"] = walk_field + walk_edge
    return out


def _stairs_filter(texels: NoiseTexels, block: _Block, look: Look, *, s, seed) -> np.ndarray:
    """Box E: step edges = up-facing AND convex, on raw AO (its own AO input), own grunge;
    exactly 0 elsewhere. (R, N) float32."""
    one = np.float32(1.0)
    stairs = look.stairs
    floor = np.float32(stairs.grunge_floor)
    grunge = ops.levels(
        texels.fbm(
            scale=s * stairs.grunge_size, seed=seeds.stream(seed, "stairs.grunge"), octaves=3
        ),
        in_low=stairs.grunge_window[0],
        in_high=stairs.grunge_window[1],
    )
    step_edge = ops.smoothstep(block.up, *stairs.up_range) * ops.smoothstep(
        block.curvature, *stairs.curvature_range
    )
    exposure_range = look.surface.exposure_ao_range
    exposure = ops.levels(block.ao, in_low=exposure_range[0], in_high=exposure_range[1])
    return step_edge * ops.histogram_scan(
        step_edge * exposure * (floor + (one - floor) * grunge),
        position=stairs.level,
        contrast=stairs.contrast,
    )


#: the noise that moves the dirt thresholds has features of at least this many texels
SHIFT_MIN_TEXELS = 4.0


def _dirt_filters(texels: NoiseTexels, block: _Block, look: Look, *, s, seed, texel_size):
    """Dirt base (3.2.1, 4.1 box B): AO brightened on faces that cannot hold dirt, occlusion,
    minus curvature, times a grunge. ``{name: (R, N)}``."""
    one = np.float32(1.0)
    dirt = look.dirt
    ao = block.ao
    # settled dirt needs an up-facing surface to rest on (box B); steep faces keep the grime
    # of contact where the usage bands put it (hands, shoes)
    dirt_hold = ops.smoothstep(block.up, *dirt.hold_up_range)
    wall = block.wall
    contact_hold = np.maximum(dirt_hold, np.float32(dirt.wall_contact) * wall)
    underside = ops.smoothstep(-block.up, *look.edge_wear.wall_up_range)
    np.maximum(contact_hold, np.float32(dirt.underside_contact) * underside, out=contact_hold)
    ao_dirt = ao + (one - ao) * (one - dirt_hold)
    occlusion = ops.levels(one - ao_dirt, in_low=0.0, in_high=dirt.occlusion_full)
    dirt_grunge = texels.fbm(
        scale=s * dirt.grunge_size, seed=seeds.stream(seed, "dirt.grunge"), octaves=4
    )
    edge_keep = ops.clamp01(one - np.float32(dirt.edge_masking) * block.convex)
    breakup = one - np.float32(dirt.grunge_amount) * (
        one - ops.levels(dirt_grunge, in_low=dirt.grunge_window[0], in_high=dirt.grunge_window[1])
    )
    # what moves each texel's usage thresholds (masks), equalised to an even spread in [0, 1]
    # (never finer than SHIFT_MIN_TEXELS texels: finer, it aliases into stripes of texels)
    shift_size = max(s * dirt.band_noise_size, SHIFT_MIN_TEXELS * texel_size)
    shift = texels.fbm(scale=shift_size, seed=seeds.stream(seed, "dirt.band_shift"), octaves=2)
    band_shift = ops.equalise(shift, FBM_STD)
    band_shift += one
    band_shift *= np.float32(0.5)
    return {
        "band_shift": band_shift,
        "dirt_grunge": dirt_grunge,
        "dirt_base": occlusion * edge_keep * breakup,
        # what every dirt level is multiplied with (box E)
        "dirt_keep": contact_hold * edge_keep * breakup,
        # the deposit (thick, sitting on top) only where it can rest: up-facing
        "dirt_settle": dirt_hold * edge_keep * breakup,
    }


def _dust_base(texels: NoiseTexels, block: _Block, look: Look, *, s, seed) -> np.ndarray:
    """Dust before usage (3.2.2): up-facing, more where sheltered (low AO), noisy.

    (R, N) float32: the normal amount of an open surface (``dust.open_floor``) rising to the
    full amount against walls and in corners, where nothing scrapes it off.
    """
    dust = look.dust
    one = np.float32(1.0)
    dust_noise = ops.levels(
        texels.fbm(scale=s * dust.noise_size, seed=seeds.stream(seed, "dust.noise"), octaves=3),
        in_low=dust.noise_range[0],
        in_high=dust.noise_range[1],
    )
    sheltered = ops.smoothstep(one - block.ao, *dust.shelter_range)
    open_floor = np.float32(dust.open_floor)
    gathered = open_floor + (one - open_floor) * sheltered
    dust_base = ops.smoothstep(block.up, *dust.up_range) * gathered * dust_noise
    dust_base *= np.float32(dust.amount)
    return dust_base


def precompute_patterns(
    maps: BakedMaps,
    params: WearParameters,
    *,
    block_rows: int | None = None,
    allocate=None,
    workers: int = DEFAULT_WORKERS,
) -> PatternCache:
    """Everything of the wear filters that does not depend on the story (see module doc).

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
    allocate = allocate or _allocate_in_memory
    look = params.look
    n = maps.resolution
    step = rows_per_block(n, block_rows)
    position = np.asarray(maps.position, dtype=np.float32)
    s = float(params.pattern_scale)
    seed = int(params.seed)
    used, unused_point = unused_texels(position, maps.triangle)

    under_fn = UNDER_MATERIALS[params.under_material]
    per_metre = texels_per_metre(maps)
    texel_size = 1.0 / per_metre if per_metre > 0 else 0.0
    under_options = {
        "pattern_scale": s,
        "seed": seed,
        "texel_size": texel_size,
        "look": look.materials.under(params.under_material),
    }
    if params.under_material == "wood":
        under_options["grain_axis"] = params.grain_axis
        low_stretch = grain_stretch(params.grain_axis, look.edge_wear.low.grain_stretch)
    else:
        low_stretch = (1.0, 1.0, 1.0)
    grime = look.materials.grime

    # whole-map filter 1: wear spreads out from convex edges (a blur, normalised by its max)
    curvature_full = look.surface.curvature_full
    convex_map = ops.levels(
        np.clip(np.asarray(maps.curvature, dtype=np.float32), -1.0, 1.0),
        in_low=0.0,
        in_high=curvature_full,
    )
    spread_map = ops.gaussian_blur(convex_map, look.edge_wear.spread * s * per_metre)
    del convex_map
    spread_map *= np.float32(look.edge_wear.spread_weight / max(float(spread_map.max()), 1e-6))

    color_dtype = MATERIAL_STORAGE_DTYPE
    out = {
        "under.base_color": allocate("under.base_color", (n, n, 3), color_dtype),
        "under.roughness": allocate("under.roughness", (n, n), color_dtype),
        "under.height": allocate("under.height", (n, n), np.float32),
    }
    clump_kinds = (*DIRT_LEVELS, DUST)
    for kind in clump_kinds:
        out[f"clumps.{kind}"] = allocate(f"clumps.{kind}", (n, n), np.float32)
    for name in PATTERN_MAPS:
        out[name] = allocate(name, (n, n), np.float32)
    # whole-map inputs of the later filters: the paint reads the mean under roughness, the
    # slope warp the gradient of its grunge
    under_roughness = np.empty((n, n), dtype=np.float32)
    slope_grunge = np.empty((n, n), dtype=np.float32)
    relief_depths = set()
    frames = scratch_frames(maps, look, seed=seed, stairs=params.stairs)

    def filters(first: int, last: int) -> None:
        rows = slice(first, last)
        block_used = None if used is None else used[rows]
        texels = NoiseTexels(position[rows], block_used, unused_point, workers=workers)
        under = texels.material(under_fn, **under_options)
        relief_depths.add(under.relief_depth)
        out["under.base_color"][rows] = under.base_color
        out["under.roughness"][rows] = under.roughness
        out["under.height"][rows] = under.height
        under_roughness[rows] = under.roughness
        relief = under.relief()
        del under
        for kind in clump_kinds:
            options = clump_options(kind, pattern_scale=s, seed=seed, look=grime)
            out[f"clumps.{kind}"][rows] = texels.fbm(**options)

        curvature = np.clip(np.asarray(maps.curvature[rows], dtype=np.float32), -1.0, 1.0)
        up = np.clip(np.asarray(maps.up_facing[rows], dtype=np.float32), -1.0, 1.0)
        block = _Block(
            ao=np.clip(np.asarray(maps.ao[rows], dtype=np.float32), 0.0, 1.0),
            curvature=curvature,
            up=up,
            convex=ops.levels(curvature, in_low=0.0, in_high=curvature_full),
            relief=relief,
            spread=spread_map[rows],
            wall=np.float32(1.0) - ops.smoothstep(np.abs(up), *look.edge_wear.wall_up_range),
        )
        del up
        results = _edge_filters(texels, block, look, s=s, seed=seed, low_stretch=low_stretch)
        results["stairs_filter"] = _stairs_filter(texels, block, look, s=s, seed=seed)
        results.update(_dirt_filters(texels, block, look, s=s, seed=seed, texel_size=texel_size))
        results["dust_base"] = _dust_base(texels, block, look, s=s, seed=seed)
        results["scratch_lines"] = scratch_lines(
            texels,
            block,
            frames,
            look,
            position=position,
            rows=rows,
            pattern_scale=s,
            texel_size=texel_size,
            seed=seed,
        )
        for name, value in results.items():
            out[name][rows] = value
        del results, block

        # box A: the grunge that drives the slope blur of the usage map (warped whole below)
        slope_grunge[rows] = texels.fbm(
            scale=s * look.usage.slope_grunge_size,
            seed=seeds.stream(seed, "usage.slope_grunge"),
            octaves=3,
        )

    noise.for_each_chunk(n, filters, step=step, workers=workers)

    # whole-map filter 2: slope blur of the usage map along a grunge, distance in texels
    distance_px = look.usage.slope_distance * s * per_metre
    distance_px = float(np.clip(distance_px, 0.0, n / 8.0))
    warp = ops.slope_warp(slope_grunge, distance_px=distance_px, samples=look.usage.slope_samples)
    slope_grunge = None  # freed (the blocks that wrote it are done)
    grad_r = allocate("usage_warp.grad_r", (n, n), np.float32)
    grad_c = allocate("usage_warp.grad_c", (n, n), np.float32)
    grad_r[:] = warp.grad_r
    grad_c[:] = warp.grad_c
    usage_warp = ops.SlopeWarp(grad_r, grad_c, warp.distance_px, warp.samples, warp.shape)
    del warp

    # the coat: its roughness follows the mean of the whole under-material map
    mean_under = float(under_roughness.mean()) if under_roughness.size else 0.0
    for name, dtype, shape in (
        ("paint.base_color", color_dtype, (n, n, 3)),
        ("paint.roughness", color_dtype, (n, n)),
        ("paint.height", np.float32, (n, n)),
    ):
        out[name] = allocate(name, shape, dtype)
    (relief_depth,) = relief_depths if relief_depths else {0.0}
    under_height = out["under.height"]

    def coat(first: int, last: int) -> None:
        rows = slice(first, last)
        under = MaterialSample(
            base_color=None,
            roughness=under_roughness[rows],
            height=np.asarray(under_height[rows], dtype=np.float32),
            relief_depth=relief_depth,
        )
        # per texel but not through the noise skip: the coat reads the under-material's rows
        sample = paint(
            under,
            params.paint_color,
            position[rows],
            pattern_scale=s,
            seed=seed,
            mean_under_roughness=mean_under,
            look=look.materials.paint,
        )
        out["paint.base_color"][rows] = sample.base_color
        out["paint.roughness"][rows] = sample.roughness
        out["paint.height"][rows] = sample.height

    noise.for_each_chunk(n, coat, step=step, workers=workers)
    under_roughness = None  # freed

    def sample_of(prefix: str) -> MaterialSample:
        return MaterialSample(
            base_color=out[f"{prefix}.base_color"],
            roughness=out[f"{prefix}.roughness"],
            height=out[f"{prefix}.height"],
            relief_depth=relief_depth,
        )

    return PatternCache(
        key=patterns_key(maps, params),
        resolution=n,
        look=look,
        under=sample_of("under"),
        paint=sample_of("paint"),
        dirt={
            level: ClumpLayer(out[f"clumps.{level}"], level, grime.layer(level))
            for level in DIRT_LEVELS
        },
        dust=ClumpLayer(out[f"clumps.{DUST}"], DUST, grime.layer(DUST)),
        usage_warp=usage_warp,
        **{name: out[name] for name in PATTERN_MAPS},
        scratch_depth=groove_depth(look, s, texel_size),
    )
