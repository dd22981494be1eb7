"""AO and curvature evaluated on a coarse texel grid and brought up to every texel along
position and normal.

At the shipped density (512 texels a metre, 2 mm texels) ambient occlusion and the curvature
(measured over a 2-3 cm radius) change over centimetres except where two surfaces meet, so
tracing 64 rays (or querying the curvature cloud) at every texel spends most of the work
re-measuring what the neighbours already know. Here:

1. the samples on every ``step``-th texel row and column (the *grid*) are evaluated in full;
2. every other sample takes the bilinear blend of the (up to four) grid samples around it in
   UV, **if** all of them lie on the same smooth piece of surface: each within
   :data:`REACH_SPANS` grid spacings of it in 3D (no UV seam or island jump between them),
   its normal within :data:`NORMAL_COS` of theirs and off their tangent plane by at most
   :data:`PLANE_SPAN` grid spacings (no crease or step), and their values within
   :data:`VALUE_RANGE` of one another (no contact shadow or edge between them);
3. every sample that fails a test — at creases, nosings, seams, island borders, thin parts —
   is evaluated in full, as the full-resolution bake evaluates it (for AO with the direction
   set it would have given it, :class:`usdwear.bake.ao.OcclusionTracer`): creases stay as sharp
   as a full bake.

The grid ``step`` comes from the texel size: the largest power of two whose span stays within
:data:`GRID_METRES` (4 at 2 mm texels, 1 from 8 mm: coarse maps are traced in full, unchanged).
Every test and blend is elementwise float32 ``+ - * /`` in a fixed order: the same bytes on every
CPU and thread count.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: the grid's span stays within this many metres (AO is smooth over it away from contacts)
GRID_METRES = 0.008
#: the largest grid step (texels)
MAX_STEP = 4
#: a grid sample counts as the same surface within this many grid spacings (3D, texel lengths)
REACH_SPANS = 2.0
#: ... with a normal at least this close (cosine; 0.97 is about 14 degrees)
NORMAL_COS = np.float32(0.97)
#: ... and at most this fraction of the grid spacing off the sample's tangent plane
PLANE_SPAN = 0.25
#: grid samples whose values (AO; curvature in [-1, 1]) differ by more than this are not
#: blended between
VALUE_RANGE = np.float32(0.2)
#: samples blended per block (bounds the temporaries)
BLOCK = 1 << 20


def grid_step(texel_metres: float) -> int:
    """Grid step for texels ``texel_metres`` long: a power of two, 1 to :data:`MAX_STEP`."""
    step = 1
    while step * 2 <= MAX_STEP and step * 2 * texel_metres <= GRID_METRES:
        step *= 2
    return step


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


class TexelGrid:
    """The grid of one bake: which samples are grid samples, and which samples between them
    lie on one smooth piece of surface with all the grid corners their blend needs (the
    geometric tests, done once and used for AO and curvature alike).

    ``sample_texel`` (k,) ascending flat texel index of each sample in the ``n x n`` map;
    ``positions``, ``normals`` (k, 3) float32 of the samples; ``texel_length`` (k,) float32
    texel edge length of each sample (stage units); ``step`` from :func:`grid_step` (1: no
    grid, every sample is evaluated).
    """

    def __init__(self, sample_texel, n: int, positions, normals, texel_length, step: int):
        self.count = count = len(sample_texel)
        self.n, self.step = n, step
        if step <= 1 or count == 0:
            return
        sample_index = np.full(n * n, -1, dtype=np.int32)
        sample_index[sample_texel] = np.arange(count, dtype=np.int32)
        grid = sample_index.reshape(n, n)[::step, ::step]
        del sample_index
        # one row and column of "no sample" past the end: the far corners of the last cells
        self.index = np.full((grid.shape[0] + 1, grid.shape[1] + 1), -1, dtype=np.int32)
        self.index[: grid.shape[0], : grid.shape[1]] = grid
        self.grid_samples = self.index[self.index >= 0]
        on_grid = np.zeros(count, dtype=bool)
        on_grid[self.grid_samples] = True
        self.between = np.flatnonzero(~on_grid)
        self.texels = sample_texel
        self.smooth = np.zeros(len(self.between), dtype=bool)
        for start in range(0, len(self.between), BLOCK):
            samples = self.between[start : start + BLOCK]
            self.smooth[start : start + BLOCK] = self._smooth(
                samples, positions, normals, texel_length
            )

    def _corners(self, samples: np.ndarray):
        """((grid row, grid column, weight), ...) of the four corners of each sample's cell."""
        step = self.step
        row, col = np.divmod(self.texels[samples].astype(np.int64), self.n)
        g_row, f_row = np.divmod(row, step)
        g_col, f_col = np.divmod(col, step)
        a = f_row.astype(np.float32) / np.float32(step)
        b = f_col.astype(np.float32) / np.float32(step)
        one = np.float32(1.0)
        return (
            (g_row, g_col, (one - a) * (one - b)),
            (g_row, g_col + 1, (one - a) * b),
            (g_row + 1, g_col, a * (one - b)),
            (g_row + 1, g_col + 1, a * b),
        )

    def _smooth(self, samples, positions, normals, texel_length) -> np.ndarray:
        """Whether every corner a sample's blend needs is a grid sample on its surface."""
        p, normal = positions[samples], normals[samples]
        span = texel_length[samples] * np.float32(self.step)
        reach = span * np.float32(REACH_SPANS)
        reach2 = reach * reach
        plane = span * np.float32(PLANE_SPAN)
        ok = np.ones(len(samples), dtype=bool)
        for r, c, weight in self._corners(samples):
            corner = self.index[r, c]
            source = np.maximum(corner, 0)
            d = positions[source] - p
            same = (
                (corner >= 0)
                & (_dot(d, d) <= reach2)
                & (_dot(normals[source], normal) >= NORMAL_COS)
                & (np.abs(_dot(d, normal)) <= plane)
            )
            ok &= same | ~(weight > 0)
        return ok

    def _blend(self, samples: np.ndarray, values: np.ndarray):
        """Blended ``values`` of ``samples`` and whether their corners' values agree."""
        blended = np.zeros(len(samples), dtype=np.float32)
        lo = np.full(len(samples), np.inf, dtype=np.float32)
        hi = np.full(len(samples), -np.inf, dtype=np.float32)
        for r, c, weight in self._corners(samples):
            need = weight > 0
            value = values[np.maximum(self.index[r, c], 0)]
            blended += np.where(need, weight * value, np.float32(0.0))
            lo = np.where(need, np.minimum(lo, value), lo)
            hi = np.where(need, np.maximum(hi, value), hi)
        return blended, hi - lo <= VALUE_RANGE

    def values(self, evaluate: Callable[[np.ndarray | None], np.ndarray]):
        """(k,) float32 value of every sample and how many were evaluated in full.

        ``evaluate(indices)``: (p,) float32 values of the samples at ``indices`` (ascending,
        or None for every sample; each value a function of its sample only, e.g.
        :meth:`usdwear.bake.ao.OcclusionTracer.trace`).
        """
        if self.step <= 1 or self.count == 0:
            return np.asarray(evaluate(None), dtype=np.float32), self.count
        result = np.zeros(self.count, dtype=np.float32)
        result[self.grid_samples] = evaluate(self.grid_samples)
        again = [self.between[~self.smooth]]
        for start in range(0, len(self.between), BLOCK):
            smooth = self.smooth[start : start + BLOCK]
            samples = self.between[start : start + BLOCK][smooth]
            blended, agree = self._blend(samples, result)
            result[samples[agree]] = blended[agree]
            again.append(samples[~agree])
        again = np.sort(np.concatenate(again))
        result[again] = evaluate(again)
        return result, len(self.grid_samples) + len(again)
