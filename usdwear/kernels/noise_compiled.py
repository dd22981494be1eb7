"""The per-point loops of :mod:`usdwear.kernels.noise`, compiled by numba: the very bytes of
the numpy reference, in one pass over a chunk instead of ~60 array passes, without the GIL.

Each kernel spells out the reference's operations on float32 and uint32 scalars in the
reference's order. That keeps every byte on every CPU:

* IEEE float32 ``+ - * /``, ``sqrt``, ``floor``, ``min`` and integer arithmetic round the same
  on every CPU and in SIMD lanes; numba emits no fused multiply-add unless fastmath allows it
  (it is off here), so LLVM compiling for the host's vector units changes no result;
* no transcendental function (``exp``, ``pow``, ...) is called: libm and SIMD libm differ;
* every integer step is truncated to uint32 (numba widens small integers), as numpy's uint32
  arrays wrap.

``tests/test_compiled_kernels.py`` compares them with the numpy reference byte for byte;
``tests/test_cpu_identity.py`` compiles them for Haswell and x86-64-v2 in child processes
(``NUMBA_CPU_NAME``, ``NUMBA_CPU_FEATURES``). Without a working numba the reference runs.
"""

from __future__ import annotations

import math

import numpy as np

from usdwear.kernels.jit import FOUND, Compiled

#: whether numba can be found here (it is a dependency). numba itself is imported on the first
#: compiled call: a run that evaluates no noise (a story change, validate) never pays its import;
#: if it fails there, :func:`kernels` is None and the numpy reference runs
AVAILABLE = FOUND

# Large odd constants of a spatial hash (Teschner-style primes) and a murmur-like finaliser;
# the numpy reference (usdwear.kernels.noise) takes them from here
HASH_X = np.uint32(0x8DA6B343)
HASH_Y = np.uint32(0xD8163841)
HASH_Z = np.uint32(0xCB1AB31F)
HASH_MIX = np.uint32(0x5BD1E995)
_ONE = np.float32(1.0)
_ZERO = np.float32(0.0)
_HALF = np.float32(0.5)
_SIX = np.float32(6.0)
_FIFTEEN = np.float32(15.0)
_TEN = np.float32(10.0)
_TWO = np.float32(2.0)


def _floor(value):
    """``floor(value)`` as float32: the same value as ``np.floor`` for every float32 below
    2**63 in magnitude (numba's ``np.floor`` on a scalar is a library call that stops the loop
    from vectorising; ``math.floor`` is the CPU's rounding instruction)."""
    return np.float32(math.floor(value))


def _fade(t):
    u = t * _SIX
    u = u - _FIFTEEN
    u = u * t
    u = u + _TEN
    u = u * t
    u = u * t
    u = u * t
    return u


def _lerp(a, b, t):
    d = b - a
    d = d * t
    return d + a


def _signed(value, bit):
    """``value`` with its sign flipped when ``bit`` is 1 (the reference xors the sign bit):
    a product with +-1 is exact, signed zeros included, and needs no branch."""
    return value * (_ONE - _TWO * np.float32(bit))


def _corner(hxy, hz, fx, fy, fz):
    h = np.uint32(hxy ^ hz)
    h = np.uint32(h ^ (h >> np.uint32(13)))
    h = np.uint32(h * HASH_MIX)
    out = _signed(fx, (h >> np.uint32(31)) & np.uint32(1))
    out = out + _signed(fy, (h >> np.uint32(30)) & np.uint32(1))
    return out + _signed(fz, (h >> np.uint32(29)) & np.uint32(1))


def _gradient(x, y, z, salt):
    """One gradient-noise value of a rotated point (lattice spacing 1), as the reference's
    ``_gradient_chunk`` computes it."""
    cx, cy, cz = _floor(x), _floor(y), _floor(z)
    hx0 = np.uint32(np.uint32(np.int32(cx)) * HASH_X)
    hy0 = np.uint32(np.uint32(np.int32(cy)) * HASH_Y)
    hz0 = np.uint32(np.uint32(np.int32(cz)) * HASH_Z)
    hx1 = np.uint32(hx0 + HASH_X)
    hy1 = np.uint32(hy0 + HASH_Y)
    hz1 = np.uint32(hz0 + HASH_Z)
    hx0 = np.uint32(hx0 ^ salt)
    hx1 = np.uint32(hx1 ^ salt)
    fx, fy, fz = x - cx, y - cy, z - cz
    mx, my, mz = fx - _ONE, fy - _ONE, fz - _ONE
    ux, uy, uz = _fade(fx), _fade(fy), _fade(fz)
    h00, h01 = np.uint32(hx0 ^ hy0), np.uint32(hx0 ^ hy1)
    h10, h11 = np.uint32(hx1 ^ hy0), np.uint32(hx1 ^ hy1)
    row0 = _lerp(_corner(h00, hz0, fx, fy, fz), _corner(h10, hz0, mx, fy, fz), ux)
    row1 = _lerp(_corner(h01, hz0, fx, my, fz), _corner(h11, hz0, mx, my, fz), ux)
    layer0 = _lerp(row0, row1, uy)
    row0 = _lerp(_corner(h00, hz1, fx, fy, mz), _corner(h10, hz1, mx, fy, mz), ux)
    row1 = _lerp(_corner(h01, hz1, fx, my, mz), _corner(h11, hz1, mx, my, mz), ux)
    layer1 = _lerp(row0, row1, uy)
    return _lerp(layer0, layer1, uz)


def _rotated(x, y, z, matrix, offset, axis):
    c = x * matrix[0, axis]
    c = c + y * matrix[1, axis]
    c = c + z * matrix[2, axis]
    return c + offset[axis]


def _fbm_points(points, out, matrices, offsets, salts, weights):
    """``out[i]`` = the reference fbm of ``points[i]`` ((n, 3) float32, contiguous). Octave by
    octave over columns of the points, the matrix in scalars: the inner loop runs in the
    CPU's vector lanes."""
    n = points.shape[0]
    xs = np.ascontiguousarray(points[:, 0])
    ys = np.ascontiguousarray(points[:, 1])
    zs = np.ascontiguousarray(points[:, 2])
    acc = np.full(n, _HALF, dtype=np.float32)
    for o in range(matrices.shape[0]):
        _octave(xs, ys, zs, acc, matrices[o], offsets[o], salts[o], weights[o])
    for i in range(n):
        out[i] = min(max(acc[i], _ZERO), _ONE)


def _octave(xs, ys, zs, acc, m, off, salt, weight):
    m00, m01, m02 = m[0, 0], m[0, 1], m[0, 2]
    m10, m11, m12 = m[1, 0], m[1, 1], m[1, 2]
    m20, m21, m22 = m[2, 0], m[2, 1], m[2, 2]
    o0, o1, o2 = off[0], off[1], off[2]
    for i in range(xs.shape[0]):
        x, y, z = xs[i], ys[i], zs[i]
        qx = x * m00 + y * m10 + z * m20 + o0
        qy = x * m01 + y * m11 + z * m21 + o1
        qz = x * m02 + y * m12 + z * m22 + o2
        acc[i] = acc[i] + _gradient(qx, qy, qz, salt) * weight


def _worley_axis(q, multiplier):
    """Hash parts of a rotated coordinate's own cell and of its nearer neighbour, its
    fraction and the step to that neighbour (as float32), as the reference's ``_worley_axis``."""
    cell = _floor(q)
    frac = q - cell
    own = np.int32(cell)
    step = np.int32(1) if frac >= _HALF else np.int32(-1)
    h_own = np.uint32(np.uint32(own) * multiplier)
    h_side = np.uint32(np.uint32(np.int32(own + step)) * multiplier)
    return h_own, h_side, frac, np.float32(step)


def _feature_d2(h, base_x, base_y, base_z, jitter):
    d = np.float32(np.int32(h & np.uint32(0xFF))) * jitter + base_x
    d2 = d * d
    d = np.float32(np.int32((h >> np.uint32(8)) & np.uint32(0xFF))) * jitter + base_y
    d2 = d2 + d * d
    d = np.float32(np.int32((h >> np.uint32(16)) & np.uint32(0xFF))) * jitter + base_z
    return d2 + d * d


def _cell_d2(hxy, hz, bx, by, bz, jitter):
    """Squared distance to the feature point of one searched cell (the reference's order)."""
    h = np.uint32(hxy ^ hz)
    h = np.uint32(h ^ (h >> np.uint32(13)))
    h = np.uint32(h * HASH_MIX)
    h = np.uint32(h ^ (h >> np.uint32(15)))
    return _feature_d2(h, bx, by, bz, jitter)


def _worley_points(points, out, matrix, offset, salt, jitter, centre, inv_max):
    """``out[i]`` = the reference worley F1 of ``points[i]`` ((n, 3) float32, contiguous),
    the 2x2x2 cells searched in the reference's order."""
    m00, m01, m02 = matrix[0, 0], matrix[0, 1], matrix[0, 2]
    m10, m11, m12 = matrix[1, 0], matrix[1, 1], matrix[1, 2]
    m20, m21, m22 = matrix[2, 0], matrix[2, 1], matrix[2, 2]
    o0, o1, o2 = offset[0], offset[1], offset[2]
    xs = np.ascontiguousarray(points[:, 0])
    ys = np.ascontiguousarray(points[:, 1])
    zs = np.ascontiguousarray(points[:, 2])
    for i in range(xs.shape[0]):
        x, y, z = xs[i], ys[i], zs[i]
        hx0, hx1, fx, sx = _worley_axis(x * m00 + y * m10 + z * m20 + o0, HASH_X)
        hy0, hy1, fy, sy = _worley_axis(x * m01 + y * m11 + z * m21 + o1, HASH_Y)
        hz0, hz1, fz, sz = _worley_axis(x * m02 + y * m12 + z * m22 + o2, HASH_Z)
        hx0, hx1 = np.uint32(hx0 ^ salt), np.uint32(hx1 ^ salt)
        bx0, by0, bz0 = centre - fx, centre - fy, centre - fz
        bx1, by1, bz1 = sx + bx0, sy + by0, sz + bz0
        h00, h01 = np.uint32(hx0 ^ hy0), np.uint32(hx0 ^ hy1)
        h10, h11 = np.uint32(hx1 ^ hy0), np.uint32(hx1 ^ hy1)
        best = _cell_d2(h00, hz0, bx0, by0, bz0, jitter)
        best = min(best, _cell_d2(h00, hz1, bx0, by0, bz1, jitter))
        best = min(best, _cell_d2(h01, hz0, bx0, by1, bz0, jitter))
        best = min(best, _cell_d2(h01, hz1, bx0, by1, bz1, jitter))
        best = min(best, _cell_d2(h10, hz0, bx1, by0, bz0, jitter))
        best = min(best, _cell_d2(h10, hz1, bx1, by0, bz1, jitter))
        best = min(best, _cell_d2(h11, hz0, bx1, by1, bz0, jitter))
        best = min(best, _cell_d2(h11, hz1, bx1, by1, bz1, jitter))
        value = np.sqrt(best) * inv_max
        out[i] = min(max(value, _ZERO), _ONE)


def _build(numba, cache: bool = True):
    """``(fbm_points, worley_points)`` compiled (loaded from numba's on-disk cache when this
    machine compiled them before)."""
    inline = numba.njit(inline="always")
    names = ("_floor", "_fade", "_lerp", "_signed", "_corner", "_gradient")
    names += ("_worley_axis", "_feature_d2", "_cell_d2")
    scope = dict(globals())
    for name in names:  # the scalar helpers inlined into the loops that call them
        scope[name] = inline(scope[name])
    globals().update(scope)
    # nogil: the noise threads run in parallel; cache: compiled once per machine and source;
    # no fastmath: no contraction into FMA, no reassociation (the bytes of the reference)
    jit = numba.njit(nogil=True, cache=cache, fastmath=False, error_model="numpy")
    globals()["_octave"] = jit(_octave)
    return jit(_fbm_points), jit(_worley_points)


#: the compiled loops, built on first use (None: numba failed, warned once)
KERNELS = Compiled("usdwear noise", _build)


def ready() -> bool:
    """Whether the compiled loops run here (imports and compiles them on the first call)."""
    return KERNELS.get() is not None


def fbm_points(points, out, matrices, offsets, salts, weights) -> None:
    """Compiled :func:`_fbm_points` (see there); call only when :func:`ready`."""
    KERNELS.get()[0](points, out, matrices, offsets, salts, weights)


def worley_points(points, out, matrix, offset, salt, jitter, centre, inv_max) -> None:
    """Compiled :func:`_worley_points` (see there); call only when :func:`ready`."""
    KERNELS.get()[1](points, out, matrix, offset, salt, jitter, centre, inv_max)
