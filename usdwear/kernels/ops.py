"""Vectorised float32 image operations of the wear filters (the Substance nodes of thesis 4.1).

Every function takes ``(N, N)`` (or any-shape, where noted) float32 arrays, returns a new array of
the same shape and dtype, and never produces NaN or infinity for finite input. Values are meant
to live in [0, 1]; functions whose name says so clamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import fft as sp_fft
from scipy import special

from usdwear.kernels import fixedmath
from usdwear.kernels.noise import DEFAULT_WORKERS, for_each_chunk
from usdwear.kernels.noise import chunk_size as noise_chunk

_EPS = np.float32(1e-6)


def _f32(image) -> np.ndarray:
    return np.asarray(image, dtype=np.float32)


def clamp01(image: np.ndarray) -> np.ndarray:
    """Clamp to [0, 1] (any shape, float32)."""
    return np.clip(_f32(image), 0.0, 1.0)


def smoothstep(image: np.ndarray, edge0: float, edge1: float) -> np.ndarray:
    """Hermite step: exactly 0 at or below ``edge0``, exactly 1 at or above ``edge1``.

    Any shape, float32. ``edge0 < edge1`` is required; for a falling step swap the arguments of
    the result (``1 - smoothstep``).
    """
    if not edge0 < edge1:
        raise ValueError(f"smoothstep needs edge0 < edge1, got {edge0!r}, {edge1!r}")
    t = _f32(image) - np.float32(edge0)
    t *= np.float32(1.0 / (edge1 - edge0))
    np.clip(t, 0.0, 1.0, out=t)
    out = t * t
    t *= np.float32(-2.0)
    t += np.float32(3.0)  # 3 - 2t, exactly
    out *= t
    return out


def levels(
    image: np.ndarray,
    *,
    in_low: float = 0.0,
    in_high: float = 1.0,
    gamma: float = 1.0,
    out_low: float = 0.0,
    out_high: float = 1.0,
) -> np.ndarray:
    """Levels: map ``[in_low, in_high]`` to ``[out_low, out_high]`` with a midtone gamma.

    Input is clamped to the input range first, so the result lies between ``out_low`` and
    ``out_high``. Monotone non-decreasing when ``out_low <= out_high``.
    """
    if not in_low < in_high:
        raise ValueError(f"levels needs in_low < in_high, got {in_low!r}, {in_high!r}")
    if gamma <= 0:
        raise ValueError(f"levels needs gamma > 0, got {gamma!r}")
    t = (_f32(image) - np.float32(in_low)) * np.float32(1.0 / (in_high - in_low))
    np.clip(t, 0.0, 1.0, out=t)
    if gamma != 1.0:
        t[...] = fixedmath.power(t, 1.0 / gamma)
    if out_low != 0.0 or out_high != 1.0:
        t *= np.float32(out_high - out_low)
        t += np.float32(out_low)
    return t


def histogram_scan_window(position: float, contrast: float) -> tuple[float, float]:
    """Input window ``(low, high)`` of :func:`histogram_scan` for these settings."""
    width = max(1.0 - float(contrast), 1e-4)
    low = (1.0 - float(position)) * (1.0 + width) - width
    return low, low + width


def histogram_scan(image: np.ndarray, *, position: float, contrast: float) -> np.ndarray:
    """Histogram scan as in Substance: threshold a mask with a soft window.

    A linear ramp of width ``1 - contrast`` slides over the input as ``position`` goes from 0
    (everything black) to 1 (everything white); ``position = 0.5, contrast = 0`` is the identity
    and ``contrast = 1`` a hard threshold at ``1 - position``. Output in [0, 1], monotone
    non-decreasing in the input and in ``position``. Inputs at or below the window's low end map
    to exactly 0, so a window with ``low >= 0`` keeps 0 at 0.
    """
    if not 0.0 <= contrast <= 1.0 or not 0.0 <= position <= 1.0:
        raise ValueError(
            f"histogram_scan needs position and contrast in [0, 1], got {position!r}, {contrast!r}"
        )
    low, high = histogram_scan_window(position, contrast)
    t = (_f32(image) - np.float32(low)) * np.float32(1.0 / (high - low))
    np.clip(t, 0.0, 1.0, out=t)
    return t


def multiply(base: np.ndarray, blend: np.ndarray) -> np.ndarray:
    """``base * blend`` (any shape)."""
    return _f32(base) * _f32(blend)


def screen(base: np.ndarray, blend: np.ndarray) -> np.ndarray:
    """``1 - (1 - base)(1 - blend)``: lightens, 0 stays 0 only where both are 0 (any shape)."""
    base, blend = _f32(base), _f32(blend)
    return base + blend - base * blend


def overlay(base: np.ndarray, blend: np.ndarray) -> np.ndarray:
    """Overlay blend: multiply where ``base < 0.5``, screen where ``base >= 0.5`` (thesis 4.1 F).

    ``2 base blend`` below one half, ``1 - 2 (1 - base)(1 - blend)`` above; continuous, monotone
    non-decreasing in both arguments on [0, 1], ``overlay(0, x) = 0``, ``overlay(b, 0.5) = b``.
    """
    base, blend = _f32(base), _f32(blend)
    low = np.float32(2.0) * base * blend
    high = np.float32(1.0) - np.float32(2.0) * (np.float32(1.0) - base) * (np.float32(1.0) - blend)
    return np.where(base < np.float32(0.5), low, high)


def equalise(noise_values: np.ndarray, std: float) -> np.ndarray:
    """A noise of mean 0.5 and standard deviation ``std`` (about normal, as fBm is) mapped to
    an about uniform [-1, 1]: ``erf((x - 0.5) / (std sqrt 2))`` = 2 CDF - 1. Thresholds moved by
    it spread evenly over their range, with no pile-up at clipped ends."""
    x = _f32(noise_values) - np.float32(0.5)
    x *= np.float32(1.0 / (std * np.sqrt(2.0)))
    return special.erf(x).astype(np.float32, copy=False)


def lerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``a + (b - a) t``. ``t`` broadcasts: an (N, N) mask blends (N, N, 3) colours."""
    a, b, t = _f32(a), _f32(b), _f32(t)
    if a.ndim == t.ndim + 1:
        t = t[..., None]
    return a + (b - a) * t


def gaussian_blur(image: np.ndarray, sigma_px: float) -> np.ndarray:
    """Separable Gaussian blur of an (N, N) map, ``sigma_px`` in texels.

    Borders repeat the edge texel (maps are dilated past UV islands, so nothing dark bleeds in).
    """
    image = _f32(image)
    if sigma_px <= 0:
        return image.copy()
    if sigma_px < FFT_BLUR_MIN_SIGMA or image.ndim != 2:
        return fixedmath.gaussian_filter(
            image, sigma=float(sigma_px), mode="nearest", truncate=BLUR_TRUNCATE
        )
    # wide kernels: the same truncated, normalised kernel applied through FFTs (the direct
    # filter costs 2 * (6 sigma + 1) multiply-adds per texel)
    out = image
    for axis in (0, 1):
        out = _fft_blur_axis(out, float(sigma_px), axis)
    return out


#: kernels reach BLUR_TRUNCATE sigmas; from FFT_BLUR_MIN_SIGMA texels on they run through FFTs
BLUR_TRUNCATE = 3.0
FFT_BLUR_MIN_SIGMA = 6.0


def _fft_blur_axis(image: np.ndarray, sigma_px: float, axis: int) -> np.ndarray:
    """Gaussian blur of a 2D float32 map along one axis, edge texels repeated (FFT, float32)."""
    radius = int(BLUR_TRUNCATE * sigma_px + 0.5)
    taps = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = fixedmath.exp(-0.5 * (taps / sigma_px) ** 2)
    kernel /= math.fsum(kernel.tolist())
    pad = [(0, 0), (0, 0)]
    pad[axis] = (radius, radius)
    padded = np.pad(image, pad, mode="edge")
    length = image.shape[axis]
    size = sp_fft.next_fast_len(length + 4 * radius, real=True)
    spectrum = sp_fft.rfft(padded, size, axis=axis)
    kernel_spectrum = sp_fft.rfft(kernel.astype(np.float32), size)
    factor = kernel_spectrum[:, None] if axis == 0 else kernel_spectrum[None, :]
    full = sp_fft.irfft(_complex_product(spectrum, factor), size, axis=axis)
    index = [slice(None), slice(None)]
    index[axis] = slice(2 * radius, 2 * radius + length)
    out = np.ascontiguousarray(full[tuple(index)], dtype=np.float32)
    return out


def _complex_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a * b`` for complex arrays, each real product and sum rounded on its own.

    numpy's complex multiply is picked per CPU: with FMA3 (AVX2 and up) it fuses
    ``ar br - ai bi`` into one rounding, without it rounds twice, so the same blur differed in
    the last bit between an AVX2 and an older x86-64 CPU (a kitchen handle's normal map, issue
    21). Four real multiplies and two adds are IEEE-754 the same everywhere."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out.real = a.real * b.real - a.imag * b.imag
    out.imag = a.real * b.imag + a.imag * b.real
    return out


@dataclass(frozen=True, eq=False)
class SlopeWarp:
    """A precomputed slope blur: bilinear taps that follow the gradient of a slope map.

    Built once per (mesh, pattern) by :func:`slope_warp`, applied to any number of maps (one per
    story) by :meth:`apply`. Only the normalised gradient is kept (two (N, N) float32 maps, not
    ``samples x 4`` index and weight maps: at 4096^2 that is 134 MB instead of 1.6 GB); the taps
    are rebuilt row block by row block on the noise threads with the same float32 arithmetic,
    so the result is the same bytes.

    Attributes
    ----------
    grad_r, grad_c : (N, N) float32
        Gradient of the slope map along rows / columns, normalised and clipped to [-1.5, 1.5].
    distance_px : float
        Distance of the farthest sample, texels at a typical slope.
    samples : int
    shape : (int, int)
    """

    grad_r: np.ndarray
    grad_c: np.ndarray
    distance_px: float
    samples: int
    shape: tuple[int, int]

    def _taps(self, first: int, last: int, sample: int, grads):
        """Flat indices (4, m) int32 and weights (4, m) float32 of rows ``[first, last)``;
        ``grads``: ``(grad_r, grad_c)`` of those rows."""
        rows, cols = self.shape
        grad_r, grad_c = grads
        step = np.float32(self.distance_px * (sample + 1) / self.samples)
        base_r = np.arange(first, last, dtype=np.float32)[:, None]
        base_c = np.arange(cols, dtype=np.float32)[None, :]
        r0, gr, fr = _tap_axis(grad_r, base_r, rows, step)
        c0, gc, fc = _tap_axis(grad_c, base_c, cols, step)
        # the upper tap is low + 1 (low <= length - 2), clamped for 1-texel maps
        r_step = min(1, rows - 1) * cols
        c_step = min(1, cols - 1)
        idx = np.empty((4,) + r0.shape, dtype=np.int32)
        w = np.empty((4,) + r0.shape, dtype=np.float32)
        np.multiply(r0, cols, out=idx[0])
        idx[0] += c0
        np.add(idx[0], c_step, out=idx[1])
        np.add(idx[0], r_step, out=idx[2])
        np.add(idx[2], c_step, out=idx[3])
        np.multiply(gr, gc, out=w[0])
        np.multiply(gr, fc, out=w[1])
        np.multiply(fr, gc, out=w[2])
        np.multiply(fr, fc, out=w[3])
        return idx.reshape(4, -1), w.reshape(4, -1)

    def apply(self, image: np.ndarray, *, workers: int = DEFAULT_WORKERS) -> np.ndarray:
        """Average of ``image`` sampled along the slope; (N, N) float32, same shape.

        Row blocks run on ``workers`` threads; the result does not depend on it."""
        image = _f32(image)
        if image.shape != self.shape:
            raise ValueError(f"slope warp built for {self.shape}, got an image {image.shape}")
        rows, cols = self.shape
        flat = image.reshape(-1)
        out = np.zeros(self.shape, dtype=np.float32)
        inverse = np.float32(1.0 / self.samples)

        def work(first: int, last: int) -> None:
            acc = out[first:last].reshape(-1)
            # read once per block, not per sample (a pattern store reads them from disk)
            grads = (np.asarray(self.grad_r[first:last]), np.asarray(self.grad_c[first:last]))
            for sample in range(self.samples):
                taps, weights = self._taps(first, last, sample, grads)
                for tap, weight in zip(taps, weights, strict=True):
                    acc += flat[tap] * weight
            acc *= inverse

        # stored gradients are checked in chunks of rows: blocks of whole chunks read each once
        step = getattr(self.grad_r, "chunk_rows", None) or max(1, noise_chunk() // max(cols, 1))
        for_each_chunk(rows, work, step=step, workers=workers)
        return out


def _tap_axis(grad, base, length, step):
    """Lower tap (int32), its float32 weight complement and the fraction along one axis."""
    pos = grad * step
    pos += base
    np.clip(pos, 0, length - 1, out=pos)
    low = np.floor(pos)
    np.clip(low, 0, max(length - 2, 0), out=low)
    pos -= low
    np.clip(pos, 0, 1, out=pos)
    return low.astype(np.int32), np.float32(1.0) - pos, pos


def slope_warp(slope: np.ndarray, *, distance_px: float, samples: int = 4) -> SlopeWarp:
    """Prepare a slope blur driven by the gradient of ``slope`` ((N, N) float32).

    Each texel averages ``samples`` points spaced evenly up to ``distance_px`` texels along the
    (unnormalised) gradient of the slope map, so steep parts of the slope map smear and displace
    the image while flat parts leave it untouched (Substance's Slope Blur, "average" mode).
    Being an average of samples, the result is linear and monotone in the image.
    """
    slope = _f32(slope)
    if slope.ndim != 2:
        raise ValueError(f"slope map must be (N, N), got {slope.shape}")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples!r}")
    grad_r, grad_c = (np.asarray(g, dtype=np.float32) for g in np.gradient(slope))
    # normalise by a robust gradient magnitude so distance_px means texels at a typical slope
    # (in place: at 4096^2 every extra map is 67 MB)
    magnitude = np.hypot(grad_r, grad_c)
    scale = np.float32(np.percentile(magnitude, 90, overwrite_input=True) + 1e-12)
    del magnitude
    grad_r /= scale
    grad_c /= scale
    np.clip(grad_r, -1.5, 1.5, out=grad_r)
    np.clip(grad_c, -1.5, 1.5, out=grad_c)
    return SlopeWarp(grad_r, grad_c, float(distance_px), int(samples), slope.shape)


def slope_blur(
    image: np.ndarray,
    slope: np.ndarray,
    *,
    distance_px: float,
    samples: int = 4,
    workers: int = DEFAULT_WORKERS,
) -> np.ndarray:
    """One-shot slope blur of ``image`` by the gradient of ``slope`` (both (N, N) float32)."""
    warp = slope_warp(slope, distance_px=distance_px, samples=samples)
    return warp.apply(image, workers=workers)
