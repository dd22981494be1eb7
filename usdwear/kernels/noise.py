"""Seeded, deterministic 3D noise evaluated on object-space positions (metres).

Every function here is a pure function of the 3D point and the seed, continuous in 3D: two
texels at the same object-space position (the two sides of a UV seam) get the same value, and
a small step in 3D gives a small change. Nothing is tiled, so nothing repeats visibly: lattice
cells are hashed from their integer coordinates (no permutation table with a period), and every
octave is rotated and offset differently so lattice axes never line up.

Inputs are ``(..., 3)`` float32 points; outputs are float32 arrays of shape ``(...)``. Work runs
in chunks of :data:`CHUNK` points (temporaries stay in cache), each chunk written into its own
slice of the result by one of ``workers`` threads (an argument, default
:data:`DEFAULT_WORKERS`; this module reads no environment): every value is a function of its
point only, so the bytes never depend on the thread count.
"""

from __future__ import annotations

import functools
import numbers
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from usdwear.errors import UsageInputError
from usdwear.kernels import noise_compiled
from usdwear.kernels.fixedmath import integer_power
from usdwear.progress import report

#: number of points evaluated per chunk (keeps temporaries cache-resident); fixed, so chunk
#: boundaries never depend on the number of threads
CHUNK = 1 << 16
#: worker threads of a chunked evaluation unless the caller passes ``workers``
DEFAULT_WORKERS = 2
#: evaluate fbm and worley with the compiled loops of :mod:`usdwear.kernels.noise_compiled`
#: (the same bytes; False runs the numpy reference below, e.g. to compare the two)
USE_COMPILED = noise_compiled.AVAILABLE

# the spatial hash's constants: one definition, shared with the compiled loops
_HASH_X, _HASH_Y, _HASH_Z = noise_compiled.HASH_X, noise_compiled.HASH_Y, noise_compiled.HASH_Z
_HASH_MIX = noise_compiled.HASH_MIX
_SEED_MIX = 0x9E3779B9

#: gradient noise with corner gradients (±1, ±1, ±1) peaks near this magnitude; scales to ~[-1, 1]
_GRADIENT_NORM = np.float32(1.0 / 1.05)
#: gain on the RMS-normalised fBm sum before it is mapped into [0, 1]
FBM_CONTRAST = 0.9
#: standard deviation of :func:`fbm` around 0.5, whatever the octaves (measured: 0.1415-0.1417
#: for 2-4 octaves over 200,000 random points)
FBM_STD = 0.1416
#: jitter of worley feature points inside their cell. At <= 0.6 the nearest feature always lies
#: in the 2x2x2 cells nearest to the point (own cell feature <= 0.52 away, any other >= 0.7),
#: so the cheap 8-cell search is exact and the result continuous.
WORLEY_JITTER = 0.6
#: F1 distance that maps to 1 in :func:`worley` (the bound above)
_WORLEY_MAX_DISTANCE = np.float32(0.52)


def _seed_hash(seed: int, salt: int) -> np.uint32:
    value = (int(seed) * _SEED_MIX + salt * 0x85EBCA6B + 0x27D4EB2F) & 0xFFFFFFFF
    value ^= value >> 16
    value = (value * 0x7FEB352D) & 0xFFFFFFFF
    value ^= value >> 15
    return np.uint32(value)


def _finalise(h: np.ndarray) -> np.ndarray:
    """Avalanche a uint32 array in place and return it."""
    h ^= h >> np.uint32(13)
    h *= _HASH_MIX
    h ^= h >> np.uint32(15)
    return h


@functools.lru_cache(maxsize=256)
def _octave_frames(seed: int, octaves: int) -> tuple[tuple[np.ndarray, np.ndarray, np.uint32], ...]:
    """Per-octave random rotation (3, 3) float32, offset (3,) float32 and hash salt.

    Cached (materials run per chunk and ask for the same frames many times); read-only arrays.
    """
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x5EED])
    frames = []
    for octave in range(octaves):
        q = _orthonormal_columns(rng.standard_normal((3, 3)))  # a uniformly random orientation
        if _det3(q) < 0:  # a proper one
            q[:, 0] = -q[:, 0]
        offset = rng.uniform(-1000.0, 1000.0, 3)
        rotation, offset = q.astype(np.float32), offset.astype(np.float32)
        rotation.setflags(write=False)
        offset.setflags(write=False)
        frames.append((rotation, offset, _seed_hash(seed, octave + 1)))
    return tuple(frames)


def _orthonormal_columns(m: np.ndarray) -> np.ndarray:
    """Gram-Schmidt on the columns of a (3, 3) float64 matrix: the Q of its QR decomposition
    with R's diagonal positive, spelled out (LAPACK's QR rounds by the CPU's BLAS kernels)."""
    q = np.zeros((3, 3))
    for j in range(3):
        v = m[:, j].copy()
        for i in range(j):
            v -= (q[0, i] * v[0] + q[1, i] * v[1] + q[2, i] * v[2]) * q[:, i]
        q[:, j] = v / np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return q


def _det3(m: np.ndarray) -> float:
    return float(
        m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1])
        - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
        + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0])
    )


_SIGN_BIT = np.uint32(0x80000000)
_FLOAT_ONE = np.float32(1.0)


def _fade_into(t: np.ndarray) -> np.ndarray:
    """Quintic fade 6t^5 - 15t^4 + 10t^3 of ``t`` in a new array: C2-continuous across cells."""
    u = t * np.float32(6.0)
    u -= np.float32(15.0)
    u *= t
    u += np.float32(10.0)
    u *= t
    u *= t
    u *= t
    return u


def _lerp_into(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``a + (b - a) t`` written into ``b`` (all (k,) float32)."""
    b -= a
    b *= t
    b += a
    return b


def _axis_lattice(
    q: np.ndarray, multiplier: np.uint32
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cell hash parts and fractions of one rotated coordinate; ``q`` becomes its fraction.

    Returns ``(h0, h1, f0, f1)``: ``h0 = floor(q) * multiplier`` (uint32), ``h1`` the same for
    the next cell (so neighbouring cells agree on shared corners), ``f0 = q - floor(q)`` and
    ``f1 = f0 - 1`` (float32, the offsets from the two corners).
    """
    cell = np.floor(q)
    h0 = cell.astype(np.int32).view(np.uint32)
    h0 *= multiplier
    h1 = h0 + multiplier
    q -= cell
    return h0, h1, q, q - _FLOAT_ONE


def _gradient_chunk(x: np.ndarray, y: np.ndarray, z: np.ndarray, salt: np.uint32) -> np.ndarray:
    """Gradient noise of contiguous (k,) float32 coordinates (overwritten), lattice spacing 1.

    Returns (k,) float32 in about [-1.05, 1.05]. Corner gradients are (+-1, +-1, +-1), the sign
    of each component one bit of the corner's hash; every step runs in place on float32/uint32.
    """
    hx0, hx1, fx, mx = _axis_lattice(x, _HASH_X)
    hy0, hy1, fy, my = _axis_lattice(y, _HASH_Y)
    hz0, hz1, fz, mz = _axis_lattice(z, _HASH_Z)
    hx0 ^= salt
    hx1 ^= salt
    ux, uy, uz = _fade_into(fx), _fade_into(fy), _fade_into(fz)
    gx = (fx.view(np.uint32), mx.view(np.uint32))
    gy = (fy.view(np.uint32), my.view(np.uint32))
    gz = (fz.view(np.uint32), mz.view(np.uint32))
    hz = (hz0, hz1)
    hxy = {(i, j): hx ^ hy for i, hx in enumerate((hx0, hx1)) for j, hy in enumerate((hy0, hy1))}
    shift = np.uint32(13)

    def corner(i: int, j: int, k: int) -> np.ndarray:
        h = hxy[i, j] ^ hz[k]
        # avalanche: only the top three bits are read (the gradient signs), so the finaliser's
        # last xor-shift (which never reaches them) is left out
        h ^= h >> shift
        h *= _HASH_MIX
        value = h & _SIGN_BIT
        value ^= gx[i]
        h += h  # h << 1: the y sign bit at the top
        y_term = h & _SIGN_BIT
        y_term ^= gy[j]
        h += h  # h << 2: the z sign bit at the top
        h &= _SIGN_BIT
        h ^= gz[k]
        out = value.view(np.float32)
        out += y_term.view(np.float32)
        out += h.view(np.float32)
        return out

    layers = []
    for k in (0, 1):
        rows = [_lerp_into(corner(0, j, k), corner(1, j, k), ux) for j in (0, 1)]
        layers.append(_lerp_into(rows[0], rows[1], uy))
    return _lerp_into(layers[0], layers[1], uz)


def _rotate(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, matrix: np.ndarray, offset: np.ndarray
) -> list[np.ndarray]:
    """Columns of ``[x y z] @ matrix + offset`` as three new contiguous (k,) float32 arrays."""
    cols = []
    for axis in range(3):
        c = x * matrix[0, axis]
        t = y * matrix[1, axis]
        c += t
        np.multiply(z, matrix[2, axis], out=t)
        c += t
        c += offset[axis]
        cols.append(c)
    return cols


def _columns(flat: np.ndarray, start: int, stop: int) -> tuple[np.ndarray, ...]:
    return tuple(np.ascontiguousarray(flat[start:stop, axis]) for axis in range(3))


def _as_points(points: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    points = np.asarray(points)
    if points.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {points.shape}")
    flat = np.ascontiguousarray(points.reshape(-1, 3), dtype=np.float32)
    return flat, points.shape[:-1]


_pools: dict[tuple[int, int], ThreadPoolExecutor] = {}
_pools_lock = threading.Lock()


def _pool(workers: int) -> ThreadPoolExecutor:
    # keyed by process id too: a forked child must not use its parent's (dead) threads
    key = (os.getpid(), workers)
    with _pools_lock:
        pool = _pools.get(key)
        if pool is None:
            pool = _pools[key] = ThreadPoolExecutor(workers, thread_name_prefix="usdwear-noise")
        return pool


_in_worker = threading.local()


def _run_marked(work, start: int, stop: int) -> None:
    """``work(start, stop)`` marked as running inside a chunk, so chunked calls it makes run
    serially in this thread (restored after: a serial nested call must not unmark its caller)."""
    outer = getattr(_in_worker, "active", False)
    _in_worker.active = True
    try:
        work(start, stop)
    finally:
        _in_worker.active = outer


def check_workers(workers) -> int:
    """``workers`` as an int; :class:`UsageInputError` unless it is an integer >= 1."""
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or int(workers) < 1:
        raise UsageInputError("workers", workers, "must be an integer >= 1")
    return int(workers)


def chunk_size() -> int:
    """The current :data:`CHUNK` (points per chunk)."""
    return int(CHUNK)


def for_each_chunk(
    count: int,
    work,
    *,
    step: int | None = None,
    workers: int = DEFAULT_WORKERS,
    label: str | None = None,
) -> None:
    """Call ``work(start, stop)`` for every ``step`` (default :data:`CHUNK`) of ``range(count)``,
    on ``workers`` threads.

    ``work`` must write its result only into ``[start, stop)`` slices of preallocated arrays,
    so the result does not depend on ``workers``. numpy releases the GIL inside its loops,
    so the threads run in parallel. Called from inside a ``work`` (a material evaluated per
    chunk calls the noise), it runs serially in that thread whatever its ``workers``.
    ``label``: the rows done are reported under it (:func:`usdwear.progress.report`) as the
    blocks finish.
    """
    workers = check_workers(workers)
    step = int(CHUNK if step is None else step)
    bounds = [(start, min(start + step, count)) for start in range(0, count, step)]
    workers = min(workers, len(bounds))
    nested = getattr(_in_worker, "active", False)
    if nested:
        label = None  # the outer loop reports
    if workers <= 1 or nested:
        for start, stop in bounds:
            _run_marked(work, start, stop)
            if label:
                report(label, stop, count)
        return
    pool = _pool(workers)
    futures = [pool.submit(_run_marked, work, start, stop) for start, stop in bounds]
    try:
        for future, (_, stop) in zip(futures, bounds, strict=True):
            future.result()
            if label:
                report(label, stop, count)
    except BaseException:
        for future in futures:  # a failed block: the rest is not worth computing
            future.cancel()
        raise


def fbm(
    points: np.ndarray,
    *,
    scale: float,
    seed: int,
    octaves: int = 4,
    lacunarity: float = 2.03,
    gain: float = 0.5,
    stretch: tuple[float, float, float] = (1.0, 1.0, 1.0),
    workers: int = DEFAULT_WORKERS,
) -> np.ndarray:
    """Fractal sum of gradient noise, mapped to [0, 1] (0.5 on average).

    Parameters
    ----------
    points : (..., 3) float32
        Object-space positions in metres.
    scale : float
        Feature size of the first octave in metres (one lattice cell).
    seed : int
        Changes the pattern; the same seed always gives the same values.
    octaves, lacunarity, gain : int, float, float
        Number of octaves, frequency ratio (non-integer so octaves never align), amplitude ratio.
    stretch : (3,) float
        Per-axis divisor of the frequency before the octave rotations: ``(20, 1, 1)`` makes
        features 20x longer along object-space X (wood grain).
    workers : int
        Threads of the chunked evaluation (>= 1); the result does not depend on it.

    Returns
    -------
    (...) float32 in [0, 1].
    """
    if scale <= 0:
        raise ValueError(f"scale must be > 0 metres, got {scale!r}")
    flat, shape = _as_points(points)
    frames = _octave_frames(int(seed), int(octaves))
    inv = 1.0 / (scale * np.asarray(stretch, dtype=np.float64))
    amplitudes = np.array([integer_power(gain, k) for k in range(octaves)], dtype=np.float64)
    # normalise by the RMS amplitude so the result has a usable contrast (std ~0.14) whatever
    # the octave count; rare tails are clipped
    norm = FBM_CONTRAST * 0.5 / np.sqrt((amplitudes**2).sum())
    # per octave one matrix: frequency scale (stretch, octave frequency) then rotation, and the
    # weight of the octave with the gradient normalisation folded in
    octave_terms = []
    for octave, (rot, offset, salt) in enumerate(frames):
        frequency = integer_power(lacunarity, octave)
        matrix = (inv[:, None] * rot.astype(np.float64) * frequency).astype(np.float32)
        weight = np.float32(amplitudes[octave] * norm * float(_GRADIENT_NORM))
        octave_terms.append((matrix, offset, salt, weight))
    out = np.empty(flat.shape[0], dtype=np.float32)
    if USE_COMPILED and octave_terms and noise_compiled.ready():
        matrices, offsets, salts, weights = (
            np.ascontiguousarray(np.stack([term[i] for term in octave_terms])) for i in range(4)
        )

        def compiled(start: int, stop: int) -> None:
            noise_compiled.fbm_points(
                flat[start:stop], out[start:stop], matrices, offsets, salts, weights
            )

        for_each_chunk(flat.shape[0], compiled, workers=workers)
        return out.reshape(shape)

    def work(start: int, stop: int) -> None:
        x, y, z = _columns(flat, start, stop)
        acc = np.full(stop - start, 0.5, dtype=np.float32)
        for matrix, offset, salt, weight in octave_terms:
            value = _gradient_chunk(*_rotate(x, y, z, matrix, offset), salt)
            value *= weight
            acc += value
        np.clip(acc, 0.0, 1.0, out=out[start:stop])

    for_each_chunk(flat.shape[0], work, workers=workers)
    return out.reshape(shape)


def gradient_noise(
    points: np.ndarray, *, scale: float, seed: int, workers: int = DEFAULT_WORKERS
) -> np.ndarray:
    """One octave of gradient noise in [0, 1]; ``scale`` is the feature size in metres."""
    return fbm(points, scale=scale, seed=seed, octaves=1, workers=workers)


def _worley_axis(
    q: np.ndarray, multiplier: np.uint32
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Hash parts and feature offsets of one rotated coordinate for the two cells searched.

    Returns ``((h_own, h_side), (base_own, base_side))``: uint32 hash parts of the point's own
    cell and of its neighbour on the nearer side, and ``step + centre - fraction`` (float32),
    the feature offset of each cell before its jitter.
    """
    cell = np.floor(q)
    q -= cell  # fraction in [0, 1)
    own = cell.astype(np.int32)
    step = np.where(q >= np.float32(0.5), np.int32(1), np.int32(-1))
    side = own + step
    h_own = own.view(np.uint32) * multiplier
    h_side = side.view(np.uint32)
    h_side *= multiplier
    centre = np.float32(0.5 - WORLEY_JITTER / 2.0)
    base_own = np.float32(centre) - q
    base_side = step.astype(np.float32)
    base_side += base_own
    return (h_own, h_side), (base_own, base_side)


#: a worley lattice's frame is drawn from its seed plus this (so a worley and an fbm of one
#: seed do not share their rotation); usdwear.kernels.seeds keeps clear of it
WORLEY_LATTICE_SALT = 7919


def worley(
    points: np.ndarray, *, scale: float, seed: int, workers: int = DEFAULT_WORKERS
) -> np.ndarray:
    """Cellular (Worley F1) noise: distance to the nearest feature point, mapped to [0, 1].

    One jittered feature point per lattice cell of size ``scale`` metres; 0 at a feature point,
    growing towards cell borders. ``1 - worley`` gives round spots (pores, aggregate), thresholds
    of it give chips. The lattice is rotated and offset per seed. ``workers`` as in :func:`fbm`.

    Returns
    -------
    (...) float32 in [0, 1].
    """
    if scale <= 0:
        raise ValueError(f"scale must be > 0 metres, got {scale!r}")
    flat, shape = _as_points(points)
    ((rot, offset, salt),) = _octave_frames(int(seed) + WORLEY_LATTICE_SALT, 1)
    matrix = rot * np.float32(1.0 / scale)
    out = np.empty(flat.shape[0], dtype=np.float32)
    jitter = np.float32(WORLEY_JITTER / 255.0)
    byte_mask = np.uint32(0xFF)
    inv_max = np.float32(1.0) / _WORLEY_MAX_DISTANCE
    if USE_COMPILED and noise_compiled.ready():
        centre = np.float32(0.5 - WORLEY_JITTER / 2.0)

        def compiled(start: int, stop: int) -> None:
            noise_compiled.worley_points(
                flat[start:stop], out[start:stop], matrix, offset, salt, jitter, centre, inv_max
            )

        for_each_chunk(flat.shape[0], compiled, workers=workers)
        return out.reshape(shape)

    def work(start: int, stop: int) -> None:
        qx, qy, qz = _rotate(*_columns(flat, start, stop), matrix, offset)
        hx, bx = _worley_axis(qx, _HASH_X)
        hy, by = _worley_axis(qy, _HASH_Y)
        hz, bz = _worley_axis(qz, _HASH_Z)
        for h in hx:
            h ^= salt
        best = None
        # search the 2x2x2 cells nearest to the point (own cell and the closer neighbour)
        for i in (0, 1):
            for j in (0, 1):
                hxy = hx[i] ^ hy[j]
                for k in (0, 1):
                    h = _finalise(hxy ^ hz[k])
                    d2 = None
                    for bits, base in ((0, bx[i]), (8, by[j]), (16, bz[k])):
                        byte = (h >> np.uint32(bits)) if bits else h.copy()
                        byte &= byte_mask
                        delta = byte.view(np.int32).astype(np.float32)
                        delta *= jitter
                        delta += base
                        delta *= delta
                        if d2 is None:
                            d2 = delta
                        else:
                            d2 += delta
                    best = d2 if best is None else np.minimum(best, d2, out=best)
        np.sqrt(best, out=best)
        best *= inv_max
        np.clip(best, 0.0, 1.0, out=out[start:stop])

    for_each_chunk(flat.shape[0], work, workers=workers)
    return out.reshape(shape)
