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


class _Grid:
    """The traced grid samples and the tests a sample between them must pass to be blended."""

    def __init__(self, sample_index, positions, normals, texel_length, step):
        n = sample_index.shape[0]
        self.n, self.step = n, step
        grid = sample_index[::step, ::step]
        # one row and column of "no sample" past the end: the far corners of the last cells
        self.index = np.full((grid.shape[0] + 1, grid.shape[1] + 1), -1, dtype=np.int32)
        self.index[: grid.shape[0], : grid.shape[1]] = grid
        self.positions, self.normals = positions, normals
        self.texel_length = texel_length
        self.values = np.zeros(len(positions), dtype=np.float32)

    def samples(self) -> np.ndarray:
        """Sample indices of the grid texels, ascending (row-major texel order)."""
        return self.index[self.index >= 0]

    def blend(self, samples: np.ndarray, texels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Blended values of ``samples`` (at flat ``texels``) and whether each may be blended."""
        step = self.step
        row, col = np.divmod(texels, self.n)
        g_row, f_row = np.divmod(row, step)
        g_col, f_col = np.divmod(col, step)
        a = f_row.astype(np.float32) / np.float32(step)
        b = f_col.astype(np.float32) / np.float32(step)
        one = np.float32(1.0)
        corners = (
            (g_row, g_col, (one - a) * (one - b)),
            (g_row, g_col + 1, (one - a) * b),
            (g_row + 1, g_col, a * (one - b)),
            (g_row + 1, g_col + 1, a * b),
        )
        p, normal = self.positions[samples], self.normals[samples]
        span = self.texel_length[samples] * np.float32(step)
        reach = span * np.float32(REACH_SPANS)
        reach2 = reach * reach
        plane = span * np.float32(PLANE_SPAN)
        ok = np.ones(len(samples), dtype=bool)
        blended = np.zeros(len(samples), dtype=np.float32)
        lo = np.full(len(samples), np.inf, dtype=np.float32)
        hi = np.full(len(samples), -np.inf, dtype=np.float32)
        for r, c, weight in corners:
            need = weight > 0
            corner = self.index[r, c]
            have = corner >= 0
            source = np.maximum(corner, 0)
            d = self.positions[source] - p
            same = (
                have
                & (_dot(d, d) <= reach2)
                & (_dot(self.normals[source], normal) >= NORMAL_COS)
                & (np.abs(_dot(d, normal)) <= plane)
            )
            ok &= same | ~need
            value = self.values[source]
            blended += np.where(need, weight * value, np.float32(0.0))
            lo = np.where(need, np.minimum(lo, value), lo)
            hi = np.where(need, np.maximum(hi, value), hi)
        ok &= hi - lo <= VALUE_RANGE
        return blended, ok


def grid_values(
    evaluate: Callable[[np.ndarray], np.ndarray],
    sample_texel: np.ndarray,
    n: int,
    positions: np.ndarray,
    normals: np.ndarray,
    texel_length: np.ndarray,
    step: int,
) -> tuple[np.ndarray, int]:
    """(k,) float32 value of every sample and how many samples were evaluated in full.

    ``evaluate(indices)``: (p,) float32 values of the samples at ``indices`` (ascending, or
    None for every sample; each value a function of its sample only, e.g.
    :meth:`usdwear.bake.ao.OcclusionTracer.trace`);
    ``sample_texel`` (k,) ascending flat texel index of each sample in the ``n x n`` map;
    ``positions``, ``normals`` (k, 3) float32 of the samples; ``texel_length`` (k,) float32
    texel edge length of each sample (stage units); ``step`` from :func:`grid_step`. With
    ``step`` 1 every sample is evaluated (the full bake).
    """
    count = len(sample_texel)
    if step <= 1 or count == 0:
        return np.asarray(evaluate(None), dtype=np.float32), count
    sample_index = np.full(n * n, -1, dtype=np.int32)
    sample_index[sample_texel] = np.arange(count, dtype=np.int32)
    grid = _Grid(sample_index.reshape(n, n), positions, normals, texel_length, step)
    del sample_index
    evaluated = grid.samples()
    grid.values[evaluated] = evaluate(evaluated)
    on_grid = np.zeros(count, dtype=bool)
    on_grid[evaluated] = True
    result = grid.values.copy()
    again = [np.zeros(0, dtype=np.int64)]
    between = np.flatnonzero(~on_grid)
    for start in range(0, len(between), BLOCK):
        samples = between[start : start + BLOCK]
        blended, ok = grid.blend(samples, sample_texel[samples].astype(np.int64))
        result[samples[ok]] = blended[ok]
        again.append(samples[~ok])
    again = np.concatenate(again)
    result[again] = evaluate(again)
    return result, len(evaluated) + len(again)
