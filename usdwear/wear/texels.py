"""Which texels the wear noise runs on, in which row blocks, and how results go back on the map.

Texels no triangle samples (``triangle < 0``, beyond the dilation margin) hold the same
position (the baker fills them with one value), so their noise is one value: it is evaluated
once, on one extra point, and every other texel exactly as before. Noise is a pure function of
position, so the expanded maps are the very bytes a full evaluation gives. Per-texel work runs
in row blocks of about :data:`BLOCK_TEXELS` texels, which changes no byte either.
"""

from __future__ import annotations

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.errors import UsageInputError
from usdwear.kernels import noise
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.materials import MaterialSample

#: texels per row block of the per-texel filters (256 KB per float32 map: a block's dozens of
#: temporaries stay in the CPU's caches; 1 << 18 made a 4096^2 story change 9.9 s against 7.5 s
#: here, 1 << 14 9.9 s again: Python's cost per numpy call); the pattern store checksums its
#: arrays in blocks of this size too
BLOCK_TEXELS = 1 << 16
#: skip the noise on unused texels only when at least this fraction of the map is unused (below
#: it, scattering the results back costs about what the skipped noise would)
NOISE_SKIP_MIN_FRACTION = 0.1


def rows_per_block(width: int, block_rows: int | None = None) -> int:
    """Rows of a row block of a map ``width`` texels wide: ``block_rows`` if given (>= 1), else
    about :data:`BLOCK_TEXELS` texels' worth."""
    if block_rows is None:
        return max(1, BLOCK_TEXELS // max(int(width), 1))
    if isinstance(block_rows, bool) or int(block_rows) != block_rows or block_rows < 1:
        raise UsageInputError("block_rows", block_rows, "must be an integer >= 1")
    return int(block_rows)


def texels_per_metre(maps: BakedMaps) -> float:
    """Median texels per metre over the covered texels (0 if the maps hold no size)."""
    sizes = maps.texel_size[maps.coverage] if maps.coverage.any() else maps.texel_size.ravel()
    sizes = sizes[np.isfinite(sizes) & (sizes > 0)]
    return 1.0 / float(np.median(sizes)) if sizes.size else 0.0


def material_in_chunks(
    fn, points: np.ndarray, *, workers: int = DEFAULT_WORKERS, **options
) -> MaterialSample:
    """``fn(points, **options)`` for a per-texel material, evaluated on :data:`noise.CHUNK`
    texels at a time on ``workers`` threads; ``points`` (R, C, 3) float32, the result's arrays
    (R, C[, 3]), the very bytes of one call on all points."""
    rows, cols = points.shape[:2]
    flat = points.reshape(-1, 3)
    base_color = np.empty((rows * cols, 3), dtype=np.float32)
    roughness = np.empty(rows * cols, dtype=np.float32)
    height = np.empty(rows * cols, dtype=np.float32)
    wear_relief = np.empty(rows * cols, dtype=np.float32)
    depths = set()

    def work(start: int, stop: int) -> None:
        # inside a chunk: the material's own noise runs serially in this thread
        sample = fn(flat[start:stop][None], **options)
        base_color[start:stop] = sample.base_color[0]
        roughness[start:stop] = sample.roughness[0]
        height[start:stop] = sample.height[0]
        wear_relief[start:stop] = sample.relief_for_wear()[0]
        depths.add(sample.relief_depth)

    noise.for_each_chunk(rows * cols, work, workers=workers)
    (relief_depth,) = depths  # a constant of the material and its options
    return MaterialSample(
        base_color=base_color.reshape(rows, cols, 3),
        roughness=roughness.reshape(rows, cols),
        height=height.reshape(rows, cols),
        relief_depth=relief_depth,
        wear_relief=wear_relief.reshape(rows, cols),  # computed once here, for every material
    )


def rotate_points(points: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """``points @ frame.T`` for (..., 3) float32 points, per texel in a fixed order (a BLAS
    product's rounding depends on the array's shape, which would make row blocks differ)."""
    out = np.empty(points.shape, dtype=np.float32)
    for axis in range(3):
        row = frame[axis].astype(np.float32)
        column = points[..., 0] * row[0]
        column += points[..., 1] * row[1]
        column += points[..., 2] * row[2]
        out[..., axis] = column
    return out


def unused_texels(position: np.ndarray, triangle: np.ndarray):
    """``(used (N, N) bool, (1, 3) float32 position of every unused texel)`` when the noise may
    skip the unused texels (see the module doc), else ``(None, None)``.

    ``position`` : (N, N, 3) float32 metres; ``triangle`` : (N, N) int32, -1 where unused.
    """
    unused = np.asarray(triangle) < 0
    if unused.mean() < NOISE_SKIP_MIN_FRACTION:
        return None, None
    rest = position[unused]
    if not (rest == rest[0]).all():
        return None, None
    return ~unused, rest[:1].copy()


class NoiseTexels:
    """The texels (a map or a row block of it) the noise of a mesh is evaluated on.

    Parameters
    ----------
    position : (R, N, 3) float32
        Object-space position of the texels, metres.
    used, unused_point : (R, N) bool and (1, 3) float32, or None
        From :func:`unused_texels` (rows of the block): the noise runs on the used texels and
        once on ``unused_point``; None evaluates every texel.
    workers : int
        Noise threads of evaluations made outside a chunk.
    """

    def __init__(self, position, used=None, unused_point=None, *, workers=DEFAULT_WORKERS):
        self.position = position
        self.used = used
        self.workers = workers
        if used is not None:
            self.points = np.concatenate([position[used], unused_point])[None]

    def expand(self, values: np.ndarray) -> np.ndarray:
        """(1, m + 1, ...) values of :attr:`points` -> (R, N, ...) values of every texel."""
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
        sample = material_in_chunks(fn, points, workers=self.workers, **options)
        if self.used is None:
            return sample
        return MaterialSample(
            base_color=self.expand(sample.base_color),
            roughness=self.expand(sample.roughness),
            height=self.expand(sample.height),
            relief_depth=sample.relief_depth,
            wear_relief=None if sample.wear_relief is None else self.expand(sample.wear_relief),
        )

    def rotated(self, frame: np.ndarray) -> NoiseTexels:
        """The same texels with positions in the frame ``frame`` ((3, 3) rows: the new axes in
        object space), for noise stretched along an arbitrary direction."""
        frame = np.asarray(frame, dtype=np.float32)
        out = NoiseTexels.__new__(NoiseTexels)
        out.used = self.used
        out.workers = self.workers
        if self.used is None:
            out.position = rotate_points(self.position, frame)
        else:
            out.position = None  # only the used points are evaluated
            out.points = rotate_points(self.points, frame)
        return out

    def fbm(self, **options) -> np.ndarray:
        """:func:`usdwear.kernels.noise.fbm` of every texel, (R, N) float32."""
        if self.used is None:
            return noise.fbm(self.position, workers=self.workers, **options)
        return self.expand(noise.fbm(self.points, workers=self.workers, **options))

    def worley(self, **options) -> np.ndarray:
        """:func:`usdwear.kernels.noise.worley` of every texel, (R, N) float32."""
        if self.used is None:
            return noise.worley(self.position, workers=self.workers, **options)
        return self.expand(noise.worley(self.points, workers=self.workers, **options))
