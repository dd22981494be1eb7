"""What the CPU-independent complex product costs the wide (FFT) Gaussian blur.

    python benchmarks/bench_fft_blur.py

numpy's complex multiply fuses with FMA3 on AVX2 and up, so the same blur differed in the last
bit between CPUs (issue 21 regression, a kitchen handle's normal map); usdwear.kernels.ops
multiplies the spectra with four real products and two sums instead. Both are timed here in
one run on a 4096^2 map at sigma 12 (best of 3).
"""

from __future__ import annotations

import time

import numpy as np

from usdwear.kernels import ops


def _fused(a, b):
    return a * b


def main() -> None:
    image = np.random.default_rng(0).random((4096, 4096), dtype=np.float32)
    ours = ops._complex_product
    for name, product in (("unfused (usdwear)", ours), ("numpy complex *", _fused)):
        ops._complex_product = product
        try:
            times = []
            for _ in range(3):
                start = time.perf_counter()
                ops.gaussian_blur(image, 12.0)
                times.append(time.perf_counter() - start)
        finally:
            ops._complex_product = ours
        print(f"{name}: gaussian_blur 4096^2 sigma 12: best {min(times):.3f} s of 3")


if __name__ == "__main__":
    main()
