"""Imperfection masks from baked maps and usage: edge wear, dirt x3, dust (thesis 3.2, 4.1).

Two phases, so a story change costs only the second:

1. :func:`precompute_patterns` (once per mesh and seed): every 3D noise, the materials, and the
   story-independent parts of the filters (edge-wear looks, dirt base, dust base, the slope
   blur of the usage map). Noise is evaluated on object-space position, so patterns neither
   repeat nor break at UV seams (the limitations of the thesis's Substance filters, 3.2.1-3.2.3).
2. :func:`compute_masks` (per story): usage enters, masks come out, all cheap array ops.

Where each filter comes from:

- *edge wear* (4.1, custom scratch filter): box A slope-blurs the usage map and makes a high and
  a low variation of it (multiplied with exposure, broken up by grunge); box B fades wear on
  steep faces by darkening their AO and gives them the low-use (grain) look; box C adds the
  under-material's relief to curvature and AO so paint breaks along pores / grain; box D has two
  metal-edge-wear looks (high use: large standard grunge, higher level and contrast; low use:
  grain-following grunge, lower level and contrast); box E the stairs switch (up-facing convex
  texels only, own pattern); box F overlays the high variation of usage on the high look, adds
  the low look masked by the low variation, adds stairs, then a histogram scan.
- *dirt* (3.2.1 + 4.1 custom dirt filter): occlusion from AO brightened on steep faces (box B),
  minus curvature (dirt avoids edges), times a dirt grunge; three usage bands with thresholds
  :data:`DIRT_THRESHOLDS` (box C), broken up by the overlay of the high and low wear results;
  stain near heavy use, faint film at medium, dark deposit where use is low and occlusion high.
- *dust* (3.2.2): usage near zero, up-facing, accessible (AO high), noisy; "one or the other" with
  dirt (3.2.4): on every texel only the stronger of dust and dirt stays.

All masks are (N, N) float32 in [0, 1], row 0 = top, like the maps.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, fields

import numpy as np

from usdwear.bake.maps import BakedMaps
from usdwear.kernels import noise, ops
from usdwear.materials import UNDER_MATERIALS, MaterialSample, paint
from usdwear.materials.dirt import DIRT_LEVELS, DUST, ClumpLayer, clump_options
from usdwear.materials.sample import ALBEDO_RANGE
from usdwear.wear.usage import UsageInputError

log = logging.getLogger(__name__)

# --- usage bands (thesis 4.1 box C) ------------------------------------------------------------
#: usage at or above which dirt is a stain / a film / a deposit (below the last: dust country)
DIRT_THRESHOLDS = (0.46, 0.24, 0.08)
#: half-width of the soft transition around each threshold (smaller than the gaps between them)
DIRT_BAND_SOFTNESS = 0.05

# --- slope blur of the usage map (box A) ------------------------------------------------------
#: slope blur distance as a fraction of pattern_scale (converted to texels per mesh)
USAGE_SLOPE_DISTANCE = 0.06
USAGE_SLOPE_SAMPLES = 3
#: size of the grunge that drives the slope blur, fraction of pattern_scale
USAGE_SLOPE_GRUNGE_SIZE = 0.4

# --- exposure (AO) and steep faces (box B) ------------------------------------------------------
#: AO at or below which a texel counts as sheltered (no impact wear), at 1 fully exposed
EXPOSURE_AO_RANGE = (0.45, 0.95)
#: |up_facing| below the first value is a wall (steep) face, above the second a floor/ceiling
WALL_UP_RANGE = (0.35, 0.7)
#: factor on AO of wall faces for edge wear (fades scratches there, box B)
WALL_AO_FADE = 0.65
#: how much of the low-use (grain) grunge walls use instead of the standard one
WALL_PATTERN_MIX = 0.7
#: up_facing below the first value holds no dirt, above the second holds it fully
DIRT_HOLD_UP_RANGE = (0.3, 0.65)
#: up_facing range for dust (flatter than for dirt: dust slides off sooner)
DUST_UP_RANGE = (0.55, 0.85)

# --- edge shape (boxes A, C) -------------------------------------------------------------------
#: curvature at which a convex edge counts fully
CURVATURE_FULL = 0.5
#: wear spreads out from edges (thesis 3.2.3): blur radius of the convex mask, fraction of
#: pattern_scale, and the weight of the spread part
EDGE_SPREAD = 0.08
EDGE_SPREAD_WEIGHT = 0.6
#: how much the under-material's relief adds to curvature (peaks break first, box C)
RELIEF_TO_CURVATURE = 0.5
#: how much the under-material's relief multiplies exposure (pits are sheltered, box C)
RELIEF_TO_EXPOSURE = 0.35
#: grunge never removes more than this fraction of the edge mask
GRUNGE_FLOOR = 0.3

# --- the two metal-edge-wear looks (box D) -----------------------------------------------------
#: high use: standard grunge, scaled larger, higher level and contrast (sharp chips)
HIGH_GRUNGE_SIZE = 0.5
HIGH_WEAR_LEVEL = 0.62
HIGH_WEAR_CONTRAST = 0.75
#: low use: grain-following grunge, smaller, lower level and contrast (natural fall-off)
LOW_GRUNGE_SIZE = 0.12
LOW_GRAIN_STRETCH = 6.0
LOW_WEAR_LEVEL = 0.45
LOW_WEAR_CONTRAST = 0.5
#: stairs (box E): own pattern, settings near the low look
STAIRS_GRUNGE_SIZE = 0.25
STAIRS_WEAR_LEVEL = 0.55
STAIRS_WEAR_CONTRAST = 0.5
#: up_facing and curvature ranges that make a step edge
STAIRS_UP_RANGE = (0.5, 0.8)
STAIRS_CURVATURE_RANGE = (0.05, 0.35)

# --- usage variations and the final mix (boxes A, F) -------------------------------------------
#: high variation: starts at this usage, peaks below 1 so overlay keeps the filter's shape
HIGH_USE_START = 0.35
HIGH_USE_PEAK = 0.8
#: low variation: ramps over this usage range
LOW_USE_RANGE = (0.12, 0.6)
#: how much grunge breaks up the usage variations
USAGE_BREAKUP = 0.6
# --- walked surfaces (3.2.4: "worn off paint stay tight to the high amount of use") ----------
#: feet abrade up-facing floors and treads too, not only edges: usage at which abrasion starts
#: and where it is full (on the slope-blurred usage)
WALK_USE_RANGE = (0.3, 0.95)
#: how far grunge pushes the abrasion threshold: at full use only the deepest grunge valleys
#: keep paint, near the lane's border only grunge peaks wear through (smaller, more separated)
WALK_GRUNGE_DEPTH = 1.8
#: mix of the walk grunge: large blotches/chips, grain-following specks, under-material relief
WALK_GRUNGE_MIX = (0.6, 0.25, 0.15)
#: input window that spreads the mixed walk grunge over [0, 1]
WALK_GRUNGE_WINDOW = (0.4, 0.88)
#: curvature boost: convex edges (nosings) inside a lane wear this much sooner
WALK_EDGE_BOOST = 2.5
#: soft threshold of the abrasion (input window on use - grunge push)
WALK_SCAN = (0.05, 0.3)

#: final histogram scan (its window starts above 0, so no usage keeps no wear)
EDGE_SCAN_POSITION = 0.55
EDGE_SCAN_CONTRAST = 0.4

# --- dirt (3.2.1, 4.1) ------------------------------------------------------------------------
#: occlusion (1 - adjusted AO) that counts as fully occluded
OCCLUSION_FULL = 0.5
#: how strongly convex curvature removes dirt
DIRT_EDGE_MASKING = 1.0
DIRT_GRUNGE_SIZE = 0.2
DIRT_GRUNGE_AMOUNT = 0.6
#: how much dirt grunge and wear results shift the usage bands (break-up, box C)
DIRT_BAND_BREAKUP = 0.5
DIRT_WEAR_PUSH = 0.35
#: per level, heavy to low use: histogram scan (level, contrast) of the dirt base and amount
DIRT_LEVEL_SCAN = {"stain": (0.8, 0.3), "film": (0.7, 0.2), "deposit": (0.55, 0.45)}
DIRT_AMOUNT = {"stain": 0.8, "film": 0.5, "deposit": 0.95}
#: fraction of each level laid over its whole band regardless of occlusion (3.2.4: the stain
#: covers the used area, "the original clean paint is never fully seen"; a film sits on the
#: paint at medium use; the deposit is thick only where occlusion traps it)
DIRT_COVER = {"stain": 0.7, "film": 0.55, "deposit": 0.12}

# --- dust (3.2.2) -----------------------------------------------------------------------------
DUST_NOISE_SIZE = 0.3
DUST_NOISE_RANGE = (-0.5, 1.2)  # gentle variation: a film, not clouds
DUST_AMOUNT = 0.6  # dust greys the paint; it never hides it


#: changes whenever the filters change what a PatternCache holds, so stored caches recompute
PATTERNS_FORMAT = "walk-abrasion-3-compact"
#: the (N, N) float32 maps of a PatternCache besides materials and the slope warp
_PATTERN_MAPS = (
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
    "dirt_grunge",
    "dust_base",
)


class PatternMismatchError(UsageInputError):
    """A :class:`PatternCache` was built for other maps or other parameters."""


@dataclass(frozen=True)
class WearParameters:
    """The artist's parameters of one mesh (thesis 3.3: only what is needed).

    Attributes
    ----------
    under_material : str
        ``'cement'`` or ``'wood'``: what the paint covers and worn paint reveals.
    paint_color : (3,) float
        Linear Rec.709 albedo of the paint, each in [0.02, 0.9].
    stairs : bool
        Extra wear along up-facing convex edges (steps).
    pattern_scale : float
        Material and grunge scale in metres, > 0.
    seed : int
        Pattern seed, >= 0.
    grain_axis : int
        Object-space axis (0 X, 1 Y, 2 Z) the wood grain runs along.
    """

    under_material: str = "cement"
    paint_color: tuple[float, float, float] = (0.42, 0.45, 0.40)
    stairs: bool = False
    pattern_scale: float = 0.25
    seed: int = 0
    grain_axis: int = 0

    def __post_init__(self):
        if self.under_material not in UNDER_MATERIALS:
            raise UsageInputError(
                "under_material", self.under_material, f"must be one of {sorted(UNDER_MATERIALS)}"
            )
        color = tuple(float(c) for c in self.paint_color)
        if len(color) != 3 or not all(ALBEDO_RANGE[0] <= c <= ALBEDO_RANGE[1] for c in color):
            raise UsageInputError(
                "paint_color", self.paint_color, f"needs 3 components in {list(ALBEDO_RANGE)}"
            )
        object.__setattr__(self, "paint_color", color)
        if not (np.isfinite(self.pattern_scale) and self.pattern_scale > 0):
            raise UsageInputError("pattern_scale", self.pattern_scale, "must be > 0 metres")
        if int(self.seed) != self.seed or self.seed < 0:
            raise UsageInputError("seed", self.seed, "must be an integer >= 0")
        if self.grain_axis not in (0, 1, 2):
            raise UsageInputError("grain_axis", self.grain_axis, "must be 0 (X), 1 (Y) or 2 (Z)")


@dataclass(frozen=True, eq=False)
class PatternCache:
    """Story-independent arrays of one mesh for one :class:`WearParameters` (see module doc).

    Every (N, N) array is float32 in [0, 1] unless said otherwise.
    """

    key: tuple
    resolution: int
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
    dirt_grunge: np.ndarray
    dust_base: np.ndarray
    #: what the filters computed when these arrays were made (see :data:`PATTERNS_FORMAT`)
    format_version: str = field(default="")

    def __setstate__(self, state):
        # a pickled cache (usdwear.cache.patterns) of older filters must not be trusted
        if state.get("format_version") != PATTERNS_FORMAT:
            raise ValueError(
                f"pattern cache format {state.get('format_version')!r}, expected "
                f"{PATTERNS_FORMAT!r}: recompute with precompute_patterns"
            )
        self.__dict__.update(state)

    def debug_layers(self) -> dict[str, np.ndarray]:
        """Every (N, N) intermediate by name (prefixed ``pattern_``)."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if getattr(value, "ndim", 0) == 2:  # in memory or a pattern store's StoredArray
                out[f"pattern_{f.name}"] = np.asarray(value)
        out["pattern_under_relief"] = self.under.rows().relief()
        return out


@dataclass(frozen=True, eq=False)
class WearMasks:
    """The imperfection masks of one mesh in one story; each (N, N) float32 in [0, 1].

    Attributes
    ----------
    usage : slope-blurred usage the masks were derived from.
    edge_wear_high, edge_wear_low : the high- and low-use wear results (box G outputs).
    stairs_wear : extra step-edge wear (zero when the stairs switch is off).
    edge_wear : combined, histogram-scanned: where paint is worn through.
    dirt_stain, dirt_film, dirt_deposit : the three dirt levels, heavy to low use.
    dust : dust; never non-zero on a texel where any dirt level is.
    extras : further named (N, N) intermediates for the debug view.
    """

    usage: np.ndarray
    edge_wear_high: np.ndarray
    edge_wear_low: np.ndarray
    stairs_wear: np.ndarray
    edge_wear: np.ndarray
    dirt_stain: np.ndarray
    dirt_film: np.ndarray
    dirt_deposit: np.ndarray
    dust: np.ndarray
    extras: dict = field(default_factory=dict)

    def dirt(self, level: str) -> np.ndarray:
        """Mask of one dirt level by name (``'stain'``, ``'film'``, ``'deposit'``)."""
        return getattr(self, f"dirt_{level}")


def _pattern_key(maps: BakedMaps, params: WearParameters) -> tuple:
    return (
        maps.resolution,
        params.under_material,
        params.paint_color,
        float(params.pattern_scale),
        int(params.seed),
        int(params.grain_axis),
    )


def _texels_per_metre(maps: BakedMaps) -> float:
    sizes = maps.texel_size[maps.coverage] if maps.coverage.any() else maps.texel_size.ravel()
    sizes = sizes[np.isfinite(sizes) & (sizes > 0)]
    return 1.0 / float(np.median(sizes)) if sizes.size else 0.0


#: skip the noise on unused texels only when at least this fraction of the map is unused (below
#: it, scattering the results back costs about what the skipped noise would)
NOISE_SKIP_MIN_FRACTION = 0.1


def _material_in_chunks(fn, points: np.ndarray, **options) -> MaterialSample:
    """``fn(points, **options)`` for a per-texel material, evaluated on :data:`noise.CHUNK`
    texels at a time; ``points`` (R, C, 3) float32, the result's arrays (R, C[, 3])."""
    rows, cols = points.shape[:2]
    flat = points.reshape(-1, 3)
    base_color = np.empty((rows * cols, 3), dtype=np.float32)
    roughness = np.empty(rows * cols, dtype=np.float32)
    height = np.empty(rows * cols, dtype=np.float32)
    depths = set()

    def work(start: int, stop: int) -> None:
        sample = fn(flat[start:stop][None], **options)
        base_color[start:stop] = sample.base_color[0]
        roughness[start:stop] = sample.roughness[0]
        height[start:stop] = sample.height[0]
        depths.add(sample.relief_depth)

    noise.for_each_chunk(rows * cols, work)
    (relief_depth,) = depths  # a constant of the material and its options
    return MaterialSample(
        base_color=base_color.reshape(rows, cols, 3),
        roughness=roughness.reshape(rows, cols),
        height=height.reshape(rows, cols),
        relief_depth=relief_depth,
    )


class _NoiseTexels:
    """The texels a mesh's noise is evaluated on, and how results go back onto the map.

    Texels no triangle samples (``triangle < 0``, beyond the dilation margin) hold the same
    position (the baker fills them with one value), so their noise is one value: it is evaluated
    once, on one extra point, and every other texel exactly as before. Noise is a pure function
    of position, so the expanded maps are the very bytes a full evaluation gives.
    """

    def __init__(self, position: np.ndarray, triangle: np.ndarray):
        self.position = position
        self.used = None
        unused = np.asarray(triangle) < 0
        if unused.mean() < NOISE_SKIP_MIN_FRACTION:
            return
        rest = position[unused]
        if not (rest == rest[0]).all():
            return
        self.used = ~unused
        self.points = np.concatenate([position[self.used], rest[:1]])[None]

    def expand(self, values: np.ndarray) -> np.ndarray:
        """(1, m + 1, ...) values of :attr:`points` -> (N, N, ...) values of every texel."""
        if self.used is None:
            return values
        flat = values[0]
        out = np.empty(self.used.shape + flat.shape[1:], flat.dtype)
        out[...] = flat[-1]  # the one value of the unused texels
        if flat.shape[0] == 1:  # a row block without a used texel
            return out
        if flat.ndim == 1:
            out[self.used] = flat[:-1]
        else:  # whole texels as opaque items: one boolean scatter instead of one per channel
            item = np.dtype((np.void, flat.dtype.itemsize * int(np.prod(flat.shape[1:]))))
            rows = np.ascontiguousarray(flat[:-1]).reshape(flat.shape[0] - 1, -1)
            texels = out.reshape(self.used.shape + (-1,)).view(item)[..., 0]
            texels[self.used] = rows.view(item)[:, 0]
        return out

    def material(self, fn, **options) -> MaterialSample:
        """A material function of position evaluated on the used texels, expanded.

        Materials are per-texel functions of position, so they run chunk by chunk (noise and
        arithmetic together, in cache, on the noise threads) and give the same bytes.
        """
        points = self.position if self.used is None else self.points
        sample = _material_in_chunks(fn, points, **options)
        if self.used is None:
            return sample
        return MaterialSample(
            base_color=self.expand(sample.base_color),
            roughness=self.expand(sample.roughness),
            height=self.expand(sample.height),
            relief_depth=sample.relief_depth,
        )

    def fbm(self, **options) -> np.ndarray:
        if self.used is None:
            return noise.fbm(self.position, **options)
        return self.expand(noise.fbm(self.points, **options))

    def worley(self, **options) -> np.ndarray:
        if self.used is None:
            return noise.worley(self.position, **options)
        return self.expand(noise.worley(self.points, **options))


def _allocate_in_memory(name: str, shape: tuple, dtype) -> np.ndarray:
    return np.empty(shape, dtype=dtype)


#: storage dtype of material colour and roughness in a PatternCache: float16 keeps ~3 decimal
#: digits in [0, 1], far finer than the 8-bit textures they end up in, for half the bytes
MATERIAL_STORAGE_DTYPE = np.float16


class _BlockTexels(_NoiseTexels):
    """:class:`_NoiseTexels` of one row block, with the skip decision made on the whole map
    (``used`` rows of the block, ``unused_point`` the one position of every unused texel)."""

    def __init__(self, position, used, unused_point):
        self.position = position
        self.used = used
        if used is not None:
            self.points = np.concatenate([position[used], unused_point])[None]


def _unused_texels(position: np.ndarray, triangle: np.ndarray):
    """``(used (N, N) bool, (1, 3) position of every unused texel)`` when the noise may skip
    the unused texels (see :class:`_NoiseTexels`), else ``(None, None)``."""
    unused = np.asarray(triangle) < 0
    if unused.mean() < NOISE_SKIP_MIN_FRACTION:
        return None, None
    rest = position[unused]
    if not (rest == rest[0]).all():
        return None, None
    return ~unused, rest[:1].copy()


def precompute_patterns(
    maps: BakedMaps,
    params: WearParameters,
    *,
    block_rows: int | None = None,
    allocate=None,
) -> PatternCache:
    """Everything of the wear filters that does not depend on the story (see module doc).

    Costs a handful of 3D noise evaluations over the texels; reuse the result for every story
    of the mesh (:mod:`usdwear.cache.patterns` keeps it on disk). Per-texel work (noise,
    materials, their combinations) runs in row blocks of ``block_rows`` rows (default about
    :data:`BLOCK_TEXELS` texels) on the noise threads, each block written straight into its
    rows of the results; only the filters that need whole maps (the edge-spread blur, the
    slope warp's gradient, the mean under-material roughness) hold an (N, N) float32 map. The
    bytes do not depend on ``block_rows`` or the thread count.

    ``allocate(name, shape, dtype)`` makes each result array (default: ``np.empty``); it may
    return any object that takes ``out[rows] = block`` and gives ``out[rows]`` back (a file
    region, so a 4096^2 mesh never holds its patterns in memory).
    """
    allocate = allocate or _allocate_in_memory
    n = maps.resolution
    position = np.asarray(maps.position, dtype=np.float32)
    s = float(params.pattern_scale)
    seed = int(params.seed)
    one = np.float32(1.0)
    floor = np.float32(GRUNGE_FLOOR)
    used, unused_point = _unused_texels(position, maps.triangle)
    step = int(block_rows) if block_rows else max(1, BLOCK_TEXELS // max(n, 1))
    if step < 1:
        raise UsageInputError("block_rows", block_rows, "must be >= 1")

    under_fn = UNDER_MATERIALS[params.under_material]
    texels_per_metre = _texels_per_metre(maps)
    texel_size = 1.0 / texels_per_metre if texels_per_metre > 0 else 0.0
    under_options = {"pattern_scale": s, "seed": seed, "texel_size": texel_size}
    if params.under_material == "wood":
        under_options["grain_axis"] = params.grain_axis
        low_stretch = tuple(LOW_GRAIN_STRETCH if a == params.grain_axis else 1.0 for a in range(3))
    else:
        low_stretch = (1.0, 1.0, 1.0)

    # whole-map filter 1: wear spreads out from convex edges (a blur, normalised by its max)
    convex_map = ops.levels(
        np.clip(np.asarray(maps.curvature, dtype=np.float32), -1.0, 1.0),
        in_low=0.0,
        in_high=CURVATURE_FULL,
    )
    spread_map = ops.gaussian_blur(convex_map, EDGE_SPREAD * s * texels_per_metre)
    del convex_map
    spread_map *= np.float32(EDGE_SPREAD_WEIGHT / max(float(spread_map.max()), 1e-6))

    color_dtype = MATERIAL_STORAGE_DTYPE
    out = {
        "under.base_color": allocate("under.base_color", (n, n, 3), color_dtype),
        "under.roughness": allocate("under.roughness", (n, n), color_dtype),
        "under.height": allocate("under.height", (n, n), np.float32),
    }
    clump_kinds = (*DIRT_LEVELS, DUST)
    for kind in clump_kinds:
        out[f"clumps.{kind}"] = allocate(f"clumps.{kind}", (n, n), np.float32)
    for name in _PATTERN_MAPS:
        out[name] = allocate(name, (n, n), np.float32)
    # whole-map inputs of the later filters: the paint reads the mean under roughness, the
    # slope warp the gradient of its grunge
    under_roughness = np.empty((n, n), dtype=np.float32)
    slope_grunge = np.empty((n, n), dtype=np.float32)
    relief_depths = set()

    def texels_of(rows: slice) -> _BlockTexels:
        return _BlockTexels(position[rows], None if used is None else used[rows], unused_point)

    def filters(first: int, last: int) -> None:
        rows = slice(first, last)
        texels = texels_of(rows)
        under = texels.material(under_fn, **under_options)
        relief_depths.add(under.relief_depth)
        out["under.base_color"][rows] = under.base_color
        out["under.roughness"][rows] = under.roughness
        out["under.height"][rows] = under.height
        under_roughness[rows] = under.roughness
        relief = under.relief()
        del under
        for kind in clump_kinds:
            out[f"clumps.{kind}"][rows] = texels.fbm(
                **clump_options(kind, pattern_scale=s, seed=seed)
            )

        ao = np.clip(np.asarray(maps.ao[rows], dtype=np.float32), 0.0, 1.0)
        curvature = np.clip(np.asarray(maps.curvature[rows], dtype=np.float32), -1.0, 1.0)
        up = np.clip(np.asarray(maps.up_facing[rows], dtype=np.float32), -1.0, 1.0)
        convex = ops.levels(curvature, in_low=0.0, in_high=CURVATURE_FULL)

        # box B: steep faces. Walls by |up|; dirt and dust need an up-facing surface to rest on.
        wall = one - ops.smoothstep(np.abs(up), *WALL_UP_RANGE)
        dirt_hold = ops.smoothstep(up, *DIRT_HOLD_UP_RANGE)

        # boxes A-C: exposure and edge shape, the under-material's relief shaping both
        ao_edge = ao * (one - np.float32(1.0 - WALL_AO_FADE) * wall)
        exposure = ops.levels(ao_edge, in_low=EXPOSURE_AO_RANGE[0], in_high=EXPOSURE_AO_RANGE[1])
        exposure *= one - np.float32(RELIEF_TO_EXPOSURE) * (one - relief)
        out["exposure"][rows] = exposure
        edge_core = np.maximum(convex, spread_map[rows])
        edge_shape = ops.clamp01(
            edge_core + np.float32(RELIEF_TO_CURVATURE) * (relief - np.float32(0.5))
        )
        edge_base = edge_shape * exposure

        # box D: grunges (standard for high use, grain-following for low use, own one for stairs)
        blotches = texels.fbm(scale=s * HIGH_GRUNGE_SIZE, seed=seed + 101, octaves=4)
        chips = texels.worley(scale=s * HIGH_GRUNGE_SIZE * 0.3, seed=seed + 102)
        grunge_high = ops.levels(
            np.float32(0.65) * blotches + np.float32(0.35) * chips, in_low=0.3, in_high=0.7
        )
        del blotches, chips
        out["grunge_high"][rows] = grunge_high
        grain = texels.fbm(
            scale=s * LOW_GRUNGE_SIZE, seed=seed + 103, octaves=3, stretch=low_stretch
        )
        grunge_low = ops.levels(
            np.float32(0.55) * grain + np.float32(0.45) * relief, in_low=0.25, in_high=0.75
        )
        del grain
        out["grunge_low"][rows] = grunge_low
        grunge_stairs = ops.levels(
            texels.fbm(scale=s * STAIRS_GRUNGE_SIZE, seed=seed + 104, octaves=3),
            in_low=0.3,
            in_high=0.7,
        )
        high_pattern = ops.lerp(grunge_high, grunge_low, wall * np.float32(WALL_PATTERN_MIX))
        out["edge_filter_high"][rows] = ops.histogram_scan(
            edge_base * (floor + (one - floor) * high_pattern),
            position=HIGH_WEAR_LEVEL,
            contrast=HIGH_WEAR_CONTRAST,
        )
        del high_pattern, wall
        out["edge_filter_low"][rows] = ops.histogram_scan(
            edge_base * (floor + (one - floor) * grunge_low),
            position=LOW_WEAR_LEVEL,
            contrast=LOW_WEAR_CONTRAST,
        )
        del edge_base
        # walked surfaces: up-facing floors and treads, and the edges beside them (nosings);
        # the stories read only the sum of the field and the edge boost
        walk_field = np.maximum(ops.smoothstep(up, *STAIRS_UP_RANGE), edge_shape)
        walk_field *= exposure
        mix_high, mix_low, mix_relief = (np.float32(w) for w in WALK_GRUNGE_MIX)
        out["walk_grunge"][rows] = ops.levels(
            mix_high * grunge_high + mix_low * grunge_low + mix_relief * relief,
            in_low=WALK_GRUNGE_WINDOW[0],
            in_high=WALK_GRUNGE_WINDOW[1],
        )
        walk_edge = np.float32(WALK_EDGE_BOOST) * edge_core * exposure
        out["walk_reach"][rows] = walk_field + walk_edge
        del walk_field, walk_edge, edge_core, edge_shape, exposure, relief

        # box E: step edges = up-facing AND convex; raw AO (its own AO input), exactly 0 elsewhere
        step_edge = ops.smoothstep(up, *STAIRS_UP_RANGE) * ops.smoothstep(
            curvature, *STAIRS_CURVATURE_RANGE
        )
        stairs_exposure = ops.levels(ao, in_low=EXPOSURE_AO_RANGE[0], in_high=EXPOSURE_AO_RANGE[1])
        out["stairs_filter"][rows] = step_edge * ops.histogram_scan(
            step_edge * stairs_exposure * (floor + (one - floor) * grunge_stairs),
            position=STAIRS_WEAR_LEVEL,
            contrast=STAIRS_WEAR_CONTRAST,
        )
        del step_edge, stairs_exposure, grunge_stairs

        # dirt: AO brightened on steep faces (box B), occlusion, minus curvature, times grunge
        ao_dirt = ao + (one - ao) * (one - dirt_hold)
        occlusion = ops.levels(one - ao_dirt, in_low=0.0, in_high=OCCLUSION_FULL)
        dirt_grunge = texels.fbm(scale=s * DIRT_GRUNGE_SIZE, seed=seed + 105, octaves=4)
        out["dirt_grunge"][rows] = dirt_grunge
        dirt_edge_keep = ops.clamp01(one - np.float32(DIRT_EDGE_MASKING) * convex)
        dirt_breakup = one - np.float32(DIRT_GRUNGE_AMOUNT) * (
            one - ops.levels(dirt_grunge, in_low=0.3, in_high=0.7)
        )
        out["dirt_base"][rows] = occlusion * dirt_edge_keep * dirt_breakup
        # what every dirt level is multiplied with (box E)
        out["dirt_keep"][rows] = dirt_hold * dirt_edge_keep * dirt_breakup

        # dust: up-facing, accessible, noisy
        dust_noise = ops.levels(
            texels.fbm(scale=s * DUST_NOISE_SIZE, seed=seed + 106, octaves=3),
            in_low=DUST_NOISE_RANGE[0],
            in_high=DUST_NOISE_RANGE[1],
        )
        accessible = ops.levels(ao, in_low=EXPOSURE_AO_RANGE[0], in_high=EXPOSURE_AO_RANGE[1])
        dust_base = ops.smoothstep(up, *DUST_UP_RANGE) * accessible * dust_noise
        dust_base *= np.float32(DUST_AMOUNT)
        out["dust_base"][rows] = dust_base

        # box A: the grunge that drives the slope blur of the usage map (warped whole below)
        slope_grunge[rows] = texels.fbm(
            scale=s * USAGE_SLOPE_GRUNGE_SIZE, seed=seed + 107, octaves=3
        )

    noise.for_each_chunk(n, filters, step=step)

    # whole-map filter 2: slope blur of the usage map along a grunge, distance in texels
    distance_px = USAGE_SLOPE_DISTANCE * s * texels_per_metre
    distance_px = float(np.clip(distance_px, 0.0, n / 8.0))
    warp = ops.slope_warp(slope_grunge, distance_px=distance_px, samples=USAGE_SLOPE_SAMPLES)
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
        )
        out["paint.base_color"][rows] = sample.base_color
        out["paint.roughness"][rows] = sample.roughness
        out["paint.height"][rows] = sample.height

    noise.for_each_chunk(n, coat, step=step)
    under_roughness = None  # freed

    def sample_of(prefix: str) -> MaterialSample:
        return MaterialSample(
            base_color=out[f"{prefix}.base_color"],
            roughness=out[f"{prefix}.roughness"],
            height=out[f"{prefix}.height"],
            relief_depth=relief_depth,
        )

    return PatternCache(
        key=_pattern_key(maps, params),
        resolution=n,
        under=sample_of("under"),
        paint=sample_of("paint"),
        dirt={level: ClumpLayer(out[f"clumps.{level}"], level) for level in DIRT_LEVELS},
        dust=ClumpLayer(out[f"clumps.{DUST}"], DUST),
        usage_warp=usage_warp,
        format_version=PATTERNS_FORMAT,
        **{name: out[name] for name in _PATTERN_MAPS},
    )


class _PatternRows:
    """Rows ``rows`` of every (N, N) array of a PatternCache, by attribute name (views)."""

    def __init__(self, patterns: PatternCache, rows: slice):
        self._patterns = patterns
        self._rows = rows

    def __getattr__(self, name: str) -> np.ndarray:
        return getattr(self._patterns, name)[self._rows]


def _check_usage(usage: np.ndarray, n: int) -> np.ndarray:
    usage = np.asarray(usage, dtype=np.float32)
    if usage.shape != (n, n):
        raise UsageInputError("usage", usage.shape, f"must be ({n}, {n}) like the baked maps")
    if not np.isfinite(usage).all():
        raise UsageInputError("usage", "non-finite values", "must be finite")
    return np.clip(usage, 0.0, 1.0)


def compute_masks(
    maps: BakedMaps,
    usage: np.ndarray,
    params: WearParameters,
    *,
    patterns: PatternCache | None = None,
) -> WearMasks:
    """Derive the imperfection masks of one mesh in one story.

    Parameters
    ----------
    maps : BakedMaps
    usage : (N, N) float32 in [0, 1]
        Usage per texel (:func:`usdwear.wear.usage.remap_usage`), row 0 = top.
    params : WearParameters
    patterns : PatternCache, optional
        From :func:`precompute_patterns` with the same maps and parameters; computed if omitted.

    Returns
    -------
    WearMasks
        Edge wear is 0 wherever the slope-blurred usage is 0 and never decreases when usage rises;
        dirt is 0 on faces that cannot hold it; dust and dirt never share a texel.
    """
    if patterns is None:
        patterns = precompute_patterns(maps, params)
    elif patterns.key != _pattern_key(maps, params):
        raise PatternMismatchError(
            "patterns",
            patterns.key,
            f"were built for other maps/parameters; expected "
            f"{_pattern_key(maps, params)}: call precompute_patterns(maps, params)",
        )
    used = patterns.usage_warp.apply(_check_usage(usage, maps.resolution))
    return story_masks(used, patterns, stairs=params.stairs)


#: texels per row block of :func:`usdwear.layer.story_channels` (about 1 MB per float32 map)
BLOCK_TEXELS = 1 << 18


def story_masks(
    used: np.ndarray,
    patterns: PatternCache,
    *,
    stairs: bool,
    rows: slice = slice(None),
    extras: bool = True,
) -> WearMasks:
    """The masks of rows ``rows`` of the map from the slope-blurred usage of those rows.

    Every step after the slope blur is per texel, so a map can be done in row blocks (what
    :func:`usdwear.layer.story_channels` does to keep a 4096^2 map's temporaries small): the
    blocks give the same bytes as the whole map. ``used`` : (R, N) float32, rows ``rows`` of
    ``usage_warp.apply(usage)``. ``extras=False`` drops the debug intermediates.
    """
    one = np.float32(1.0)
    p = _PatternRows(patterns, rows)
    # box A: high and low variations of usage, broken up by grunge, high one times exposure
    usage_high = ops.levels(used, in_low=HIGH_USE_START, in_high=1.0, out_high=HIGH_USE_PEAK)
    usage_high *= one - np.float32(USAGE_BREAKUP) * (one - p.grunge_high)
    usage_high *= p.exposure
    usage_low = ops.levels(used, in_low=LOW_USE_RANGE[0], in_high=LOW_USE_RANGE[1])
    usage_low *= one - np.float32(USAGE_BREAKUP) * (one - p.grunge_low)

    # box F: overlay the high usage on the high look, add the low look and the stairs, scan
    edge_wear_high = ops.overlay(usage_high, p.edge_filter_high)
    edge_wear_low = usage_low * p.edge_filter_low
    combined = ops.screen(edge_wear_high, edge_wear_low)
    # walked surfaces: use (boosted at edges) minus the grunge's push, softly thresholded
    walk_use = ops.levels(used, in_low=WALK_USE_RANGE[0], in_high=WALK_USE_RANGE[1])
    walk_drive = walk_use * p.walk_reach - np.float32(WALK_GRUNGE_DEPTH) * (one - p.walk_grunge)
    walk_wear = ops.smoothstep(walk_drive, *WALK_SCAN)
    combined = ops.screen(combined, walk_wear)
    if stairs:
        stairs_wear = usage_low * p.stairs_filter
        combined = ops.screen(combined, stairs_wear)
    else:
        stairs_wear = np.zeros_like(combined)
    edge_wear = ops.histogram_scan(
        combined, position=EDGE_SCAN_POSITION, contrast=EDGE_SCAN_CONTRAST
    )

    # box C: usage bands for dirt, broken up by dirt grunge and the overlay of the wear results
    wear_mix = ops.overlay(edge_wear_high, edge_wear_low)
    breakup = ops.clamp01(
        np.float32(0.5)
        + np.float32(DIRT_BAND_BREAKUP) * (p.dirt_grunge - np.float32(0.5))
        + np.float32(DIRT_WEAR_PUSH) * wear_mix
    )
    usage_dirt = ops.overlay(used, breakup)
    soft = DIRT_BAND_SOFTNESS
    above = [ops.smoothstep(usage_dirt, t - soft, t + soft) for t in DIRT_THRESHOLDS]
    bands = {
        "stain": above[0],
        "film": above[1] - above[0],
        "deposit": above[2] - above[1],
    }
    dust_band = one - above[2]

    # box E: each band times its own scan of the dirt base, on faces that can hold dirt
    dirt_masks = {}
    for level in DIRT_LEVELS:
        position, contrast = DIRT_LEVEL_SCAN[level]
        scanned = ops.histogram_scan(p.dirt_base, position=position, contrast=contrast)
        cover = np.float32(DIRT_COVER[level])
        mask = np.clip(bands[level], 0.0, 1.0) * (cover + (one - cover) * scanned)
        mask *= p.dirt_keep
        mask *= np.float32(DIRT_AMOUNT[level])
        dirt_masks[level] = mask

    # 3.2.4 "one or the other": the stronger of dust and dirt takes the texel
    dust_wanted = dust_band * p.dust_base
    dirt_any = np.maximum(
        np.maximum(dirt_masks["stain"], dirt_masks["film"]), dirt_masks["deposit"]
    )
    dust_wins = dust_wanted > dirt_any
    dust_mask = np.where(dust_wins, dust_wanted, np.float32(0.0))
    for level in DIRT_LEVELS:
        dirt_masks[level] = np.where(dust_wins, np.float32(0.0), dirt_masks[level])

    extras = (
        {
            "usage_high": usage_high,
            "usage_low": usage_low,
            "walk_wear": walk_wear,
            "wear_combined": combined,
            "wear_mix": wear_mix,
            "usage_dirt": usage_dirt,
            "band_stain": bands["stain"],
            "band_film": bands["film"],
            "band_deposit": bands["deposit"],
            "band_dust": dust_band,
            "dust_wanted": dust_wanted,
        }
        if extras
        else {}
    )
    return WearMasks(
        usage=used,
        edge_wear_high=edge_wear_high,
        edge_wear_low=edge_wear_low,
        stairs_wear=stairs_wear,
        edge_wear=edge_wear,
        dirt_stain=dirt_masks["stain"],
        dirt_film=dirt_masks["film"],
        dirt_deposit=dirt_masks["deposit"],
        dust=dust_mask,
        extras=extras,
    )


def debug_layers(masks: WearMasks, patterns: PatternCache | None = None) -> dict[str, np.ndarray]:
    """Every mask and intermediate by name: ``{name: (N, N) float32 in [0, 1]}``.

    Pass ``patterns`` to include the story-independent intermediates (``pattern_*``) too.
    Names are stable identifiers, safe as file names.
    """
    out = {}
    for f in fields(masks):
        if f.name == "extras":
            continue
        out[f.name] = getattr(masks, f.name)
    for name, value in masks.extras.items():
        out[name] = value
    if patterns is not None:
        out.update(patterns.debug_layers())
    return {name: np.clip(np.asarray(v, np.float32), 0.0, 1.0) for name, v in out.items()}
