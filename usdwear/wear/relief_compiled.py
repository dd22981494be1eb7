""":func:`usdwear.wear.relief.normal_from_height` with the island test, compiled by numba:
one pass per texel instead of ~30 full-map array passes (the story's normal map, on the main
thread while the writers encode, was ~1.2 s of a 4096^2 story change).

The reference's float32 steps in its order, no fused multiply-add (no fastmath), so the very
bytes on every CPU (``tests/test_compiled_kernels.py`` compares them, the cross-CPU children
force numba's target). Without a working numba the numpy reference runs.
"""

from __future__ import annotations

import math

import numpy as np

from usdwear.kernels.jit import FOUND, Compiled

#: whether numba can be found here (imported on the first call only; if that fails,
#: :func:`ready` is False and the numpy reference runs)
AVAILABLE = FOUND

_HALF = np.float32(0.5)
_ONE = np.float32(1.0)


def _distance(p, r0, c0, r1, c1):
    """``|p[r1, c1] - p[r0, c0]|`` as the reference sums it: ((dx² + dy²) + dz²)."""
    dx = p[r1, c1, 0] - p[r0, c0, 0]
    dy = p[r1, c1, 1] - p[r0, c0, 1]
    dz = p[r1, c1, 2] - p[r0, c0, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _slope(here, prev, nxt, has_prev, has_next):
    if has_prev and has_next:
        return (nxt - prev) * _HALF
    if has_next:
        return nxt - here
    if has_prev:
        return here - prev
    return np.float32(0.0)


def _normals(height, size, position, jump, out):
    """Fill ``out`` (R, C, 3) float32 with the reference's unit normals (see module doc)."""
    rows, cols = height.shape
    for r in range(rows):
        for c in range(cols):
            s = size[r, c]
            limit = jump * s
            h = height[r, c]
            up = r > 0 and np.float32(_distance(position, r - 1, c, r, c)) <= limit
            down = r + 1 < rows and np.float32(_distance(position, r, c, r + 1, c)) <= limit
            left = c > 0 and np.float32(_distance(position, r, c - 1, r, c)) <= limit
            right = c + 1 < cols and np.float32(_distance(position, r, c, r, c + 1)) <= limit
            d_row = _slope(
                h, height[r - 1, c] if r > 0 else h, height[r + 1, c] if down else h, up, down
            )
            d_col = _slope(
                h, height[r, c - 1] if c > 0 else h, height[r, c + 1] if right else h, left, right
            )
            inv = _ONE / s
            x = -d_col * inv
            y = d_row * inv
            length = np.float32(math.sqrt(x * x + y * y + _ONE))
            out[r, c, 0] = x / length
            out[r, c, 1] = y / length
            out[r, c, 2] = _ONE / length


def _build(numba, cache: bool = True):
    global _distance, _slope
    _distance = numba.njit(inline="always")(_distance)
    _slope = numba.njit(inline="always")(_slope)
    return numba.njit(nogil=True, cache=cache, fastmath=False, error_model="numpy")(_normals)


#: the compiled loop, built on first use (None: numba failed, warned once)
KERNEL = Compiled("usdwear normal map", _build)


def ready() -> bool:
    """Whether the compiled loop runs here (imports and compiles it on the first call)."""
    return KERNEL.get() is not None


def normals(height, size, position, jump) -> np.ndarray:
    """(R, C, 3) float32 normals of ``height`` (R, C) with texel sizes ``size`` (R, C, clamped,
    float32), ``position`` (R, C, 3) float32 and the island jump (texels); call only when
    :func:`ready`."""
    if size.shape != height.shape or position.shape != height.shape + (3,):
        raise ValueError(f"shapes {height.shape}, {size.shape}, {position.shape} do not agree")
    out = np.empty(height.shape + (3,), dtype=np.float32)
    KERNEL.get()(height, size, position, np.float32(jump), out)
    return out
