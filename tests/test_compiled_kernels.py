"""The compiled loops (numba) make the very bytes of their numpy references: the noise
(usdwear.kernels.noise_compiled: every fbm and worley a look uses, on points where the
lattice arithmetic is delicate: cell borders, signed zeros, negative cells, far offsets) and
the normal map's island-aware slopes (usdwear.wear.relief_compiled). The UV raster's:
tests/test_uv_raster_batch.py. The same on CPUs without AVX-512 or AVX2:
tests/test_cpu_identity.py (NUMBA_CPU_NAME)."""

from __future__ import annotations

import numpy as np
import pytest

from usdwear.kernels import noise, noise_compiled
from usdwear.wear import relief

pytestmark = pytest.mark.skipif(not noise_compiled.AVAILABLE, reason="numba not importable")


def _points() -> np.ndarray:
    rng = np.random.default_rng(22)
    spread = rng.standard_normal((200_000, 3)) * (4.0, 0.6, 30.0)
    near_zero = rng.uniform(-1e-6, 1e-6, (20_000, 3))
    # points on lattice planes of the first octave at scale 0.01 (fractions of exactly 0)
    on_cells = np.round(rng.uniform(-50.0, 50.0, (20_000, 3))) * 0.01
    signed_zeros = np.array([[0.0, -0.0, 0.0], [-0.0, -0.0, -0.0], [1e-30, -1e-30, 0.5]])
    return np.concatenate([spread, near_zero, on_cells, signed_zeros]).astype(np.float32)


def _both(monkeypatch, fn):
    assert noise_compiled.ready()  # numba works here: the comparison is a real one
    monkeypatch.setattr(noise, "USE_COMPILED", False)
    reference = fn()
    monkeypatch.setattr(noise, "USE_COMPILED", True)
    compiled = fn()
    return reference, compiled


@pytest.mark.parametrize(
    "options",
    [
        dict(scale=0.01, seed=0, octaves=1),
        dict(scale=0.07, seed=5, octaves=4, stretch=(20.0, 1.0, 1.0)),
        dict(scale=1.3, seed=123_456_789, octaves=6, lacunarity=2.2, gain=0.6),
        dict(scale=0.002, seed=-7, octaves=3, stretch=(1.0, 0.25, 4.0)),
    ],
)
def test_compiled_fbm_is_the_reference_byte_for_byte(monkeypatch, options):
    points = _points()
    reference, compiled = _both(monkeypatch, lambda: noise.fbm(points, **options))
    assert compiled.dtype == reference.dtype == np.float32
    assert np.array_equal(compiled.view(np.uint32), reference.view(np.uint32))
    assert 0.05 < float(reference.std()) < 0.3  # a real pattern, not a constant


@pytest.mark.parametrize("scale, seed", [(0.01, 0), (0.03, 9), (2.5, 2**31 + 11)])
def test_compiled_worley_is_the_reference_byte_for_byte(monkeypatch, scale, seed):
    points = _points()
    reference, compiled = _both(monkeypatch, lambda: noise.worley(points, scale=scale, seed=seed))
    assert np.array_equal(compiled.view(np.uint32), reference.view(np.uint32))
    assert float(reference.min()) < 0.2 and float(reference.max()) > 0.8


def test_compiled_noise_does_not_depend_on_the_threads_or_the_shape(monkeypatch):
    monkeypatch.setattr(noise, "USE_COMPILED", True)
    points = _points()[:150_001]
    whole = noise.fbm(points, scale=0.05, seed=1, workers=2)
    assert np.array_equal(noise.fbm(points, scale=0.05, seed=1, workers=1), whole)
    grid = noise.fbm(points[:150_000].reshape(300, 500, 3), scale=0.05, seed=1)
    assert np.array_equal(grid.ravel(), whole[:150_000])


def test_compiled_normals_are_the_reference_byte_for_byte(monkeypatch):
    """Island borders (a 5 m jump), a jump right at the 3-texel limit, texels without a size
    (clamped), uneven sizes, a sliver of one row and of one column."""
    rng = np.random.default_rng(3)
    n = 300
    rows, cols = np.mgrid[0:n, 0:n].astype(np.float32)
    position = np.stack([cols * 0.002, rows * 0.002, np.sin(cols * 0.01) * 0.01], -1)
    position = position.astype(np.float32)
    position[:, n // 2 :] += np.float32(5.0)
    position[n // 3, :] += np.float32(0.006)  # exactly 3 texels of 0.002 m away, about
    height = rng.random((n, n), dtype=np.float32) * np.float32(1e-4)
    size = np.full((n, n), 0.002, np.float32)
    size[::7] = 0.0
    size[:, ::11] = np.float32(0.0013)
    for rows_cols in (slice(None), slice(0, 2)):
        block = (rows_cols, slice(None))
        for h, s, p in ((height, size, position), (height.T, size.T, position.transpose(1, 0, 2))):
            monkeypatch.setattr(relief, "USE_COMPILED", False)
            reference = relief.normal_from_height(h[block], s[block], p[block])
            monkeypatch.setattr(relief, "USE_COMPILED", True)
            compiled = relief.normal_from_height(h[block], s[block], p[block])
            assert np.array_equal(compiled.view(np.uint32), reference.view(np.uint32))
    assert (reference[..., 2] < 0.999).any()  # slopes, not a flat map


def test_a_numba_that_fails_runs_the_numpy_reference_with_one_warning(monkeypatch, caplog):
    """numba installed but not importable (built for another numpy) or unable to compile: one
    warning, then the numpy reference of every compiled loop, the same bytes."""
    import logging

    from usdwear.bake import uv_raster, uv_raster_compiled
    from usdwear.kernels.jit import Compiled
    from usdwear.wear import relief_compiled

    def broken(numba, cache=True):
        raise ImportError("Numba needs NumPy 2.3 or less")

    points = _points()[:50_000]
    monkeypatch.setattr(noise, "USE_COMPILED", False)
    reference = noise.fbm(points, scale=0.05, seed=2), noise.worley(points, scale=0.02, seed=2)
    uvs = np.random.default_rng(4).uniform(0.0, 1.0, (50, 3, 2))
    monkeypatch.setattr(uv_raster, "USE_COMPILED", False)
    raster = uv_raster.covering_triangles(uvs, 64)
    monkeypatch.setattr(noise, "USE_COMPILED", True)
    monkeypatch.setattr(uv_raster, "USE_COMPILED", True)
    monkeypatch.setattr(relief, "USE_COMPILED", True)
    for module in (noise_compiled, uv_raster_compiled, relief_compiled):
        name = "KERNELS" if module is noise_compiled else "KERNEL"
        monkeypatch.setattr(module, name, Compiled(f"test {module.__name__}", broken))
    with caplog.at_level(logging.WARNING, logger="usdwear.kernels.jit"):
        for _ in range(2):
            got = noise.fbm(points, scale=0.05, seed=2), noise.worley(points, scale=0.02, seed=2)
            assert all(np.array_equal(a, b) for a, b in zip(got, reference, strict=True))
            again = uv_raster.covering_triangles(uvs, 64)
            assert all(np.array_equal(a, b) for a, b in zip(again, raster, strict=True))
            height = np.zeros((8, 8), np.float32)
            size = np.full((8, 8), 0.01, np.float32)
            position = np.zeros((8, 8, 3), np.float32)
            assert relief.normal_from_height(height, size, position).shape == (8, 8, 3)
    warned = [r for r in caplog.records if "compiled loops are not available" in r.getMessage()]
    assert len(warned) == 3  # once per set of loops, not once per call
    assert "NumPy 2.3" in warned[0].getMessage()


def test_without_a_writable_numba_cache_the_loops_compile_in_the_process(caplog):
    """numba raises at decoration when no cache folder is writable: built again uncached."""
    import logging

    from usdwear.kernels.jit import Compiled

    calls = []

    def build(numba, cache=True):
        calls.append(cache)
        if cache:
            raise RuntimeError("cannot cache function '_normals': no locator available")
        return ("kernel",)

    with caplog.at_level(logging.INFO, logger="usdwear.kernels.jit"):
        compiled = Compiled("test", build)
        assert compiled.get() == ("kernel",) and compiled.get() == ("kernel",)
    assert calls == [True, False]
    assert "no writable cache" in caplog.text
