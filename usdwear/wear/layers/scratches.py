"""Scratches (thesis 2.1.1): fine grooves along the direction of use. Look fields:
``look.scratches`` (:mod:`usdwear.look.scratches`).

- *patterns*: :func:`scratch_lines` (below) and the depth a full-strength groove has on this
  map (:func:`groove_depth`);
- *masks*: the lines times the story's usage (heavy use scratches); the deep ones cut through
  the coat (``cut``, taken into the edge wear by :func:`.edge.combine`);
- *layer*: scratches roughen and groove the surface (roughness up, height down).

A scratch family is a 3D gradient noise stretched ``look.scratches.length`` times along one
object-space direction; its zero crossings are long thin lines, kept where a coarser noise says
a patch of scratches is (they come and go). Lines are evaluated on object-space position like
every other pattern, so they cross UV seams unbroken.

Directions (``look.scratches``):

- **a flight** (the stairs switch on, and the mesh's up-facing texels rise with their horizontal
  position by more than ``climb_slope``): its treads take two families either side of the
  climb direction, so scratches run front to back over the tread, the way feet drag,
  perpendicular to the nosings;
- **anything else** (floors, landings, counters, doors): three families in directions drawn from
  the seed, each weighted by how much it lies in the surface (a family seen end-on would make
  dots, not lines).

The result, :func:`scratch_lines`, is (R, N) float32 in [0, 1]: groove strength times where use
can scratch (flats fully, steep faces ``wall_amount``, sheltered places less). The stories scale
it by usage (:func:`masks`). Grooves narrower than two texels are widened to two
and made shallower by as much (:func:`groove_depth`), so a coarse map shows a faint wide line
instead of aliased dashes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usdwear.kernels import fixedmath, ops, seeds
from usdwear.look import Look
from usdwear.wear.layers.base import LayerMaps, PatternBlock, StoryRows, Surface, map_field
from usdwear.wear.texels import NoiseTexels, rotate_points

#: zero crossings per lattice cell of a two-octave fbm, and its slope (per cell) at them; they
#: turn ``spacing`` and ``width`` in metres into a noise scale and a threshold (measured over
#: 200 cells of the noise kernel)
CROSSINGS_PER_CELL = 1.05
SLOPE_AT_CROSSING = 1.14
#: a groove is never narrower than this many texels
MIN_GROOVE_TEXELS = 2.0
#: every n-th row and column is sampled to find a mesh's up axis and climb in object space
FRAME_SAMPLES = 192
#: up_facing above which a texel counts as a flat for the climb fit
FLAT_UP = 0.9


@dataclass(frozen=True)
class ScratchFrames:
    """The scratch directions of one mesh: each a (3, 3) rotation whose first row is the
    object-space direction the lines run along. ``climb`` is empty unless the mesh is a
    flight."""

    climb: tuple[np.ndarray, ...]
    random: tuple[np.ndarray, ...]


def _frame(direction: np.ndarray) -> np.ndarray:
    """Rotation (rows: ``direction``, two unit vectors perpendicular to it)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    helper = np.eye(3)[int(np.argmin(np.abs(d)))]
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    return np.stack([d, e1, e2]).astype(np.float32)


def _sampled_normals(position: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Object-space unit normals (sign arbitrary) at every ``stride``-th interior texel from the
    cross product of the position map's central differences, and those texels' (row, col)."""
    n = position.shape[0]
    rows = np.arange(1, n - 1, stride)
    cols = np.arange(1, n - 1, stride)
    r, c = np.meshgrid(rows, cols, indexing="ij")
    d_col = position[r, c + 1] - position[r, c - 1]
    d_row = position[r + 1, c] - position[r - 1, c]
    normal = np.cross(d_col, d_row)
    length = np.linalg.norm(normal, axis=-1)
    ok = length > 0
    normal[ok] /= length[ok, None]
    normal[~ok] = 0.0
    return normal, np.stack([r, c], axis=-1)


def object_up(position: np.ndarray, up_facing: np.ndarray, coverage: np.ndarray):
    """The stage's up axis in the mesh's object space, (3,) unit (sign arbitrary), from the
    normals of its flats; None if it has none."""
    n = position.shape[0]
    if n < 3:
        return None
    stride = max(1, n // FRAME_SAMPLES)
    normal, index = _sampled_normals(position, stride)
    r, c = index[..., 0], index[..., 1]
    flat = (up_facing[r, c] > FLAT_UP) & coverage[r, c] & (np.abs(normal).sum(-1) > 0)
    if flat.sum() < 8:
        return None
    flats = normal[flat].astype(np.float64)
    # principal direction of n n^T: the common normal whatever each texel's sign (spelled
    # out, as LAPACK's eigh rounds by the CPU)
    return fixedmath.principal_axis(fixedmath.gram3(flats))


def climb_direction(position, up_facing, coverage, up, min_slope: float):
    """Object-space unit direction (3,) in which a mesh's flats rise, or None when they rise by
    less than ``min_slope`` (rise over run) or there are too few: least squares of height
    along ``up`` over the two horizontal coordinates of the flats."""
    n = position.shape[0]
    stride = max(1, n // FRAME_SAMPLES)
    sample = (slice(None, None, stride), slice(None, None, stride))
    flat = (up_facing[sample] > FLAT_UP) & coverage[sample]
    if flat.sum() < 16:
        return None
    points = position[sample][flat].astype(np.float64)
    a = _frame(up)[1].astype(np.float64)
    b = np.cross(up, a)
    design = np.stack(
        [fixedmath.dot3(points, a), fixedmath.dot3(points, b), np.ones(len(points))], 1
    )
    height = fixedmath.dot3(points, up)
    # normal equations, spelled out (LAPACK's lstsq rounds by the CPU)
    rhs = np.array([float(np.sum(design[:, k] * height)) for k in range(3)])
    ga, gb, _ = fixedmath.solve3(fixedmath.gram3(design), rhs)
    slope = math.hypot(ga, gb)
    if not slope > min_slope:
        return None
    return (ga * a + gb * b) / slope


def scratch_frames(maps, look: Look, *, seed: int, stairs: bool) -> ScratchFrames:
    """The scratch families of one mesh (see the module doc); deterministic for its maps and
    seed."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x5C7A])
    directions = rng.normal(size=(3, 3))
    random = tuple(_frame(d) for d in directions)
    climb = ()
    if stairs:
        position = np.asarray(maps.position, dtype=np.float32)
        up_facing = np.asarray(maps.up_facing, dtype=np.float32)
        coverage = np.asarray(maps.coverage, dtype=bool)
        up = object_up(position, up_facing, coverage)
        if up is not None:
            along = climb_direction(position, up_facing, coverage, up, look.scratches.climb_slope)
            if along is not None:
                half = math.radians(look.scratches.climb_spread) / 2.0
                side = np.cross(up, along)
                climb = tuple(
                    _frame(math.cos(angle) * along + math.sin(angle) * side)
                    for angle in (-half, half)
                )
    return ScratchFrames(climb=climb, random=random)


def groove_width(look: Look, pattern_scale: float, texel_size: float) -> tuple[float, float]:
    """(width in metres the grooves are drawn with, depth factor in [0, 1]): the look's width,
    widened to :data:`MIN_GROOVE_TEXELS` texels where the map is coarser, shallower by as much."""
    scratches = look.scratches
    wanted = scratches.width * scratches.spacing * pattern_scale
    drawn = max(wanted, MIN_GROOVE_TEXELS * texel_size) if texel_size > 0 else wanted
    return drawn, wanted / drawn


def groove_depth(look: Look, pattern_scale: float, texel_size: float) -> float:
    """Depth in metres of a full-strength groove on this map (after the prefilter)."""
    return look.scratches.depth * groove_width(look, pattern_scale, texel_size)[1]


def _surface_normals(position: np.ndarray, first: int, last: int) -> np.ndarray:
    """(R, N, 3) object-space unit normals (sign arbitrary) of rows first..last, from central
    differences of the position map (one-sided at the map border)."""
    n = position.shape[0]
    lo, hi = max(first - 1, 0), min(last + 1, n)
    halo = np.asarray(position[lo:hi], dtype=np.float32)
    d_row = np.gradient(halo, axis=0)[first - lo : first - lo + (last - first)]
    d_col = np.gradient(halo[first - lo : first - lo + (last - first)], axis=1)
    normal = np.cross(d_col, d_row)
    length = np.sqrt(normal[..., 0] ** 2 + normal[..., 1] ** 2 + normal[..., 2] ** 2)
    np.maximum(length, np.float32(1e-12), out=length)
    normal /= length[..., None]
    return normal


def _family(
    texels: NoiseTexels, frame, *, scale, width_threshold, patch_scale, look, seed, kind, k
):
    """Groove strength (R, N) in [0, 1] of family ``k`` of ``kind`` (``random`` or ``climb``):
    lines along ``frame[0]``, in patches."""
    scratches = look.scratches
    rotated = texels.rotated(frame)
    lines_seed = seeds.stream(seed, f"scratches.{kind}.lines", k)
    field = rotated.fbm(
        scale=scale, seed=lines_seed, octaves=2, stretch=(scratches.length, 1.0, 1.0)
    )
    distance = np.abs(np.float32(2.0) * field - np.float32(1.0))
    groove = np.float32(1.0) - ops.smoothstep(distance, 0.0, width_threshold)
    patches_seed = seeds.stream(seed, f"scratches.{kind}.patches", k)
    patches = rotated.fbm(scale=patch_scale, seed=patches_seed, octaves=2, stretch=(3.0, 1.0, 1.0))
    groove *= ops.levels(
        patches, in_low=scratches.patch_window[0], in_high=scratches.patch_window[1]
    )
    return groove


def scratch_lines(
    texels: NoiseTexels,
    block,
    frames: ScratchFrames,
    look: Look,
    *,
    position: np.ndarray,
    rows: slice,
    pattern_scale: float,
    texel_size: float,
    seed: int,
) -> np.ndarray:
    """Scratch strength before usage of a row block, (R, N) float32 in [0, 1] (module doc).

    ``block`` holds the block's ``ao``, ``up`` and ``wall`` (R, N); ``position`` is the whole
    (N, N, 3) position map (the surface normals need the rows either side of the block).
    """
    one = np.float32(1.0)
    scratches = look.scratches
    s = float(pattern_scale)
    spacing = scratches.spacing * s
    scale = spacing * CROSSINGS_PER_CELL
    drawn, _ = groove_width(look, s, texel_size)
    threshold = float(min(0.9, drawn * SLOPE_AT_CROSSING / (2.0 * scale)))
    options = {
        "scale": scale,
        "width_threshold": threshold,
        "patch_scale": scratches.patch_size * s,
        "look": look,
    }
    normal = _surface_normals(position, rows.start, rows.stop)
    flats = ops.smoothstep(block.up, *scratches.up_range)
    lines = np.zeros(block.up.shape, dtype=np.float32)
    for k, frame in enumerate(frames.random):
        along = rotate_points(normal, frame)[..., 0]
        in_surface = one - along * along
        family = _family(texels, frame, seed=seed, kind="random", k=k, **options)
        np.maximum(lines, family * in_surface, out=lines)
    if frames.climb:
        treads = np.zeros_like(lines)
        for k, frame in enumerate(frames.climb):
            family = _family(texels, frame, seed=seed, kind="climb", k=k, **options)
            np.maximum(treads, family, out=treads)
        lines = ops.lerp(lines, treads, flats)
    reach = np.maximum(flats, np.float32(scratches.wall_amount) * block.wall)
    exposure_range = look.surface.exposure_ao_range
    reach *= ops.levels(block.ao, in_low=exposure_range[0] * 0.5, in_high=exposure_range[1])
    return lines * reach


@dataclass(frozen=True, eq=False)
class ScratchPatterns(LayerMaps):
    """Story-independent scratches: the groove strength before usage, (N, N) float32 in
    [0, 1], and the depth in metres of a full-strength groove on this map (prefiltered)."""

    scratch_lines: np.ndarray = map_field()
    scratch_depth: float


def patterns(block: PatternBlock, frames: ScratchFrames, position: np.ndarray) -> ScratchPatterns:
    """The scratch lines of one row block (``position``: the whole map's, for the normals)."""
    lines = scratch_lines(
        block.texels,
        block,
        frames,
        block.look,
        position=position,
        rows=block.rows,
        pattern_scale=block.pattern_scale,
        texel_size=block.texel_size,
        seed=block.seed,
    )
    depth = groove_depth(block.look, block.pattern_scale, block.texel_size)
    return ScratchPatterns(lines, depth)


@dataclass(frozen=True, eq=False)
class ScratchMasks:
    """Of one row block of one story, (R, N) float32 in [0, 1]: the grooves, and where they
    cut through the coat."""

    scratches: np.ndarray
    cut: np.ndarray


def masks(used: np.ndarray, p: ScratchPatterns, look: Look) -> ScratchMasks:
    """2.1.1: scratches come with heavy use; the deep ones cut through the coat."""
    scratch_look = look.scratches
    scratches = p.scratch_lines * ops.levels(
        used, in_low=scratch_look.use_range[0], in_high=scratch_look.use_range[1]
    )
    # (a groove the map had to widen and flatten cuts as much less deep: no cuts from aliasing)
    depth_kept = np.float32(p.scratch_depth / max(scratch_look.depth, 1e-12))
    cut = ops.smoothstep(scratches * depth_kept, *scratch_look.cut_range)
    return ScratchMasks(scratches, cut)


def layer(surface: Surface, story: StoryRows) -> None:
    """Scratches roughen and groove the surface."""
    grooves = story.masks.scratches
    surface.roughness[...] += np.float32(story.look.scratches.roughness) * grooves
    surface.height[...] -= np.float32(story.patterns.scratches.scratch_depth) * grooves
