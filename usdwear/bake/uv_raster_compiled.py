"""The winner search of :func:`usdwear.bake.uv_raster.covering_triangles`, compiled by numba:
one pass over every kept triangle's box, no (triangle, texel) candidate arrays.

The weights are the reference's float64 expressions in the reference's order (numba emits no
fused multiply-add without fastmath), and a texel goes to the candidate the reference's total
order picks (largest smallest weight, then the lowest triangle index), so the triangle and
barycentric maps are the reference's bytes on every CPU (``tests/test_uv_raster_batch.py``).
Without a working numba the numpy reference runs.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels.jit import FOUND, Compiled

#: whether numba can be found here (imported on the first call only; if that fails,
#: :func:`ready` is False and the numpy reference runs)
AVAILABLE = FOUND


def _smallest(a, b):
    """``np.minimum`` of two float64 scalars (a NaN wins, as in numpy)."""
    if a != a or b != b:
        return a + b
    return a if a <= b else b


def _best_cover(tri, n, keep, kept_area, lo, width, pairs, best_score, best_triangle, weights):
    """Every kept triangle's box of texel centres against the best so far (arrays of N*N,
    updated in place), as ``_chunk_candidates`` and ``merge`` compute it."""
    for j in range(keep.shape[0]):
        k = keep[j]
        ta0, ta1 = tri[k, 0, 0], tri[k, 0, 1]
        tb0, tb1 = tri[k, 1, 0], tri[k, 1, 1]
        tc0, tc1 = tri[k, 2, 0], tri[k, 2, 1]
        area = kept_area[j]
        w = width[j]
        for local in range(pairs[j]):
            x = lo[j, 0] + local % w
            y = lo[j, 1] + local // w
            px = np.float64(x) + 0.5
            py = np.float64(y) + 0.5
            w_a = ((tb0 - px) * (tc1 - py) - (tb1 - py) * (tc0 - px)) / area
            w_b = ((tc0 - px) * (ta1 - py) - (tc1 - py) * (ta0 - px)) / area
            w_c = ((ta0 - px) * (tb1 - py) - (ta1 - py) * (tb0 - px)) / area
            score = _smallest(_smallest(w_a, w_b), w_c)
            if not score >= 0.0:
                continue
            texel = (n - 1 - y) * n + x
            held = best_score[texel]
            if score > held or (score == held and k < best_triangle[texel]):
                best_score[texel] = score
                best_triangle[texel] = k
                weights[texel, 0] = w_b
                weights[texel, 1] = w_c


def _build(numba, cache: bool = True):
    global _smallest
    _smallest = numba.njit(inline="always")(_smallest)
    return numba.njit(nogil=True, cache=cache, fastmath=False, error_model="numpy")(_best_cover)


#: the compiled loop, built on first use (None: numba failed, warned once)
KERNEL = Compiled("usdwear UV raster", _build)


def ready() -> bool:
    """Whether the compiled loop runs here (imports and compiles it on the first call)."""
    return KERNEL.get() is not None


def best_cover(tri, n, keep, kept_area, lo, width, pairs, best_score, best_triangle, weights):
    """Compiled :func:`_best_cover` (see there); call only when :func:`ready`."""
    KERNEL.get()(tri, n, keep, kept_area, lo, width, pairs, best_score, best_triangle, weights)
