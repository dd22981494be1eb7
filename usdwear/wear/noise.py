"""Seeded, deterministic 3D noise evaluated on object-space positions (metres).

Every function here is a pure function of the 3D point and the seed, continuous in 3D: two
texels at the same object-space position (the two sides of a UV seam) get the same value, and
a small step in 3D gives a small change. Nothing is tiled, so nothing repeats visibly: lattice
cells are hashed from their integer coordinates (no permutation table with a period), and every
octave is rotated and offset differently so lattice axes never line up.

Inputs are ``(..., 3)`` float32 points; outputs are float32 arrays of shape ``(...)``. Work runs
in chunks small enough to stay in cache, which is what makes numpy fast here.
"""

from __future__ import annotations

import numpy as np

#: number of points evaluated per chunk (keeps temporaries cache-resident)
CHUNK = 1 << 15

# Large odd constants of a spatial hash (Teschner-style primes) and a murmur-like finaliser.
_HASH_X = np.uint32(0x8DA6B343)
_HASH_Y = np.uint32(0xD8163841)
_HASH_Z = np.uint32(0xCB1AB31F)
_HASH_MIX = np.uint32(0x5BD1E995)
_SEED_MIX = 0x9E3779B9

#: gradient noise with corner gradients (±1, ±1, ±1) peaks near this magnitude; scales to ~[-1, 1]
_GRADIENT_NORM = np.float32(1.0 / 1.05)
#: gain on the RMS-normalised fBm sum before it is mapped into [0, 1]
FBM_CONTRAST = 0.9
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


def _octave_frames(seed: int, octaves: int) -> list[tuple[np.ndarray, np.ndarray, np.uint32]]:
    """Per-octave random rotation (3, 3) float32, offset (3,) float32 and hash salt."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x5EED])
    frames = []
    for octave in range(octaves):
        q, r = np.linalg.qr(rng.standard_normal((3, 3)))
        q = q * np.sign(np.diag(r))  # a proper, uniformly random orientation
        if np.linalg.det(q) < 0:
            q[:, 0] = -q[:, 0]
        offset = rng.uniform(-1000.0, 1000.0, 3)
        frames.append(
            (q.astype(np.float32), offset.astype(np.float32), _seed_hash(seed, octave + 1))
        )
    return frames


_SIGN_BIT = np.uint32(0x80000000)


def _signed(value: np.ndarray, bits: np.ndarray) -> np.ndarray:
    """``value`` with its sign flipped where the top bit of ``bits`` (uint32) is set."""
    return (value.view(np.uint32) ^ (bits & _SIGN_BIT)).view(np.float32)


def _fade(t: np.ndarray) -> np.ndarray:
    """Quintic fade 6t^5 - 15t^4 + 10t^3: C2-continuous across lattice cells."""
    return t * t * t * (t * (t * np.float32(6.0) - np.float32(15.0)) + np.float32(10.0))


def _gradient_chunk(x: np.ndarray, y: np.ndarray, z: np.ndarray, salt: np.uint32) -> np.ndarray:
    """Gradient noise of contiguous (k,) float32 coordinates at lattice spacing 1, ~[-1, 1]."""
    cx, cy, cz = np.floor(x), np.floor(y), np.floor(z)
    fx, fy, fz = x - cx, y - cy, z - cz
    hx0 = cx.astype(np.int32).view(np.uint32) * _HASH_X
    hy0 = cy.astype(np.int32).view(np.uint32) * _HASH_Y
    hz0 = cz.astype(np.int32).view(np.uint32) * _HASH_Z
    hx1 = hx0 + _HASH_X  # (ix + 1) * HX: neighbouring cells agree on their shared corners
    hy1 = hy0 + _HASH_Y
    hz1 = hz0 + _HASH_Z
    hx0 ^= salt
    hx1 ^= salt
    one = np.float32(1.0)
    gx = (fx, fx - one)
    gy = (fy, fy - one)
    gz = (fz, fz - one)
    hxs, hys, hzs = (hx0, hx1), (hy0, hy1), (hz0, hz1)
    ux, uy, uz = _fade(fx), _fade(fy), _fade(fz)

    def corner(i, j, k):
        h = _finalise(hxs[i] ^ hys[j] ^ hzs[k])
        # gradient (±1, ±1, ±1): the sign of each component is one hash bit
        out = _signed(gx[i], h)
        out += _signed(gy[j], h << np.uint32(1))
        out += _signed(gz[k], h << np.uint32(2))
        return out

    layers = []
    for k in (0, 1):
        rows = []
        for j in (0, 1):
            a = corner(0, j, k)
            b = corner(1, j, k)
            b -= a
            b *= ux
            b += a
            rows.append(b)
        rows[1] -= rows[0]
        rows[1] *= uy
        rows[1] += rows[0]
        layers.append(rows[1])
    layers[1] -= layers[0]
    layers[1] *= uz
    layers[1] += layers[0]
    layers[1] *= _GRADIENT_NORM
    return layers[1]


def _rotate(p: np.ndarray, rot: np.ndarray, offset: np.ndarray) -> list[np.ndarray]:
    """Columns of ``p @ rot + offset`` as three contiguous (k,) float32 arrays."""
    x, y, z = p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy()
    cols = []
    for axis in range(3):
        c = x * rot[0, axis]
        c += y * rot[1, axis]
        c += z * rot[2, axis]
        c += offset[axis]
        cols.append(c)
    return cols


def _as_points(points: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    points = np.asarray(points)
    if points.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {points.shape}")
    flat = np.ascontiguousarray(points.reshape(-1, 3), dtype=np.float32)
    return flat, points.shape[:-1]


def fbm(
    points: np.ndarray,
    *,
    scale: float,
    seed: int,
    octaves: int = 4,
    lacunarity: float = 2.03,
    gain: float = 0.5,
    stretch: tuple[float, float, float] = (1.0, 1.0, 1.0),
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

    Returns
    -------
    (...) float32 in [0, 1].
    """
    if scale <= 0:
        raise ValueError(f"scale must be > 0 metres, got {scale!r}")
    flat, shape = _as_points(points)
    frames = _octave_frames(seed, octaves)
    inv = (1.0 / (scale * np.asarray(stretch, dtype=np.float64))).astype(np.float32)
    amplitudes = gain ** np.arange(octaves)
    # normalise by the RMS amplitude so the result has a usable contrast (std ~0.14) whatever
    # the octave count; rare tails are clipped
    norm = np.float32(FBM_CONTRAST * 0.5 / np.sqrt((amplitudes**2).sum()))
    out = np.empty(flat.shape[0], dtype=np.float32)
    for start in range(0, flat.shape[0], CHUNK):
        p = flat[start : start + CHUNK] * inv
        acc = np.zeros(p.shape[0], dtype=np.float32)
        freq = 1.0
        for (rot, offset, salt), amp in zip(frames, amplitudes, strict=True):
            qx, qy, qz = _rotate(p, rot * np.float32(freq), offset)
            acc += np.float32(amp) * _gradient_chunk(qx, qy, qz, salt)
            freq *= lacunarity
        acc *= norm
        acc += np.float32(0.5)
        out[start : start + CHUNK] = acc
    np.clip(out, 0.0, 1.0, out=out)
    return out.reshape(shape)


def gradient_noise(points: np.ndarray, *, scale: float, seed: int) -> np.ndarray:
    """One octave of gradient noise in [0, 1]; ``scale`` is the feature size in metres."""
    return fbm(points, scale=scale, seed=seed, octaves=1)


def worley(points: np.ndarray, *, scale: float, seed: int) -> np.ndarray:
    """Cellular (Worley F1) noise: distance to the nearest feature point, mapped to [0, 1].

    One jittered feature point per lattice cell of size ``scale`` metres; 0 at a feature point,
    growing towards cell borders. ``1 - worley`` gives round spots (pores, aggregate), thresholds
    of it give chips. The lattice is rotated and offset per seed.

    Returns
    -------
    (...) float32 in [0, 1].
    """
    if scale <= 0:
        raise ValueError(f"scale must be > 0 metres, got {scale!r}")
    flat, shape = _as_points(points)
    ((rot, offset, salt),) = _octave_frames(seed + 7919, 1)
    rot = rot * np.float32(1.0 / scale)
    out = np.empty(flat.shape[0], dtype=np.float32)
    jitter = np.float32(WORLEY_JITTER / 255.0)
    centre = np.float32(0.5 - WORLEY_JITTER / 2.0)
    for start in range(0, flat.shape[0], CHUNK):
        p = flat[start : start + CHUNK] @ rot + offset
        cell = np.floor(p)
        f = p - cell
        ci = cell.astype(np.int32)
        # search the 2x2x2 cells nearest to the point (own cell and the closer neighbour)
        side = np.where(f >= 0.5, 1, -1).astype(np.int32)
        best = np.full(p.shape[0], np.inf, dtype=np.float32)
        for corner in range(8):
            pick = np.array([(corner >> a) & 1 for a in range(3)], dtype=np.int32)
            step = side * pick
            c = (ci + step).view(np.uint32)
            h = _finalise((c[:, 0] * _HASH_X) ^ (c[:, 1] * _HASH_Y) ^ (c[:, 2] * _HASH_Z) ^ salt)
            d2 = np.zeros(p.shape[0], dtype=np.float32)
            for axis in range(3):
                byte = ((h >> np.uint32(8 * axis)) & np.uint32(0xFF)).astype(np.float32)
                feature = step[:, axis].astype(np.float32) + centre + byte * jitter
                delta = feature - f[:, axis]
                d2 += delta * delta
            np.minimum(best, d2, out=best)
        np.sqrt(best, out=best)
        best *= np.float32(1.0) / _WORLEY_MAX_DISTANCE
        out[start : start + CHUNK] = best
    np.clip(out, 0.0, 1.0, out=out)
    return out.reshape(shape)
