"""3D noise and image ops: determinism, seeds, continuity (seam-free), shapes and ranges."""

from __future__ import annotations

import pickle
import threading

import numpy as np
import pytest
from wear_maps import cylinder_maps, stair_maps

from usdwear.errors import UsageInputError
from usdwear.kernels import noise, ops
from usdwear.materials import cement, wood
from usdwear.wear.parameters import WearParameters
from usdwear.wear.stack import precompute_patterns

RNG = np.random.default_rng(7)
POINTS = (RNG.random((20000, 3)) * 3.0 - 1.5).astype(np.float32)
SCALE = 0.1


@pytest.mark.parametrize("fn", [noise.fbm, noise.worley, noise.gradient_noise])
def test_noise_is_deterministic_seeded_and_in_range(fn):
    a = fn(POINTS, scale=SCALE, seed=3)
    assert a.dtype == np.float32 and a.shape == (POINTS.shape[0],)
    assert np.array_equal(a, fn(POINTS, scale=SCALE, seed=3))
    b = fn(POINTS, scale=SCALE, seed=4)
    assert np.abs(a - b).mean() > 0.05  # another seed, another pattern
    assert np.isfinite(a).all() and a.min() >= 0.0 and a.max() <= 1.0
    assert a.std() > 0.05  # not a constant


@pytest.mark.parametrize("fn", [noise.fbm, noise.worley])
def test_noise_is_continuous_in_3d(fn):
    # many points straddle lattice cell borders: a jump there would not shrink with the step
    base = fn(POINTS, scale=SCALE, seed=1)
    direction = RNG.normal(size=(3,)).astype(np.float32)
    direction /= np.linalg.norm(direction)
    worst = []
    for step in (1e-3 * SCALE, 1e-4 * SCALE):
        moved = fn(POINTS + np.float32(step) * direction, scale=SCALE, seed=1)
        worst.append(np.abs(moved - base).max())
    assert worst[0] < 0.02
    assert worst[1] < worst[0] * 0.5  # differences shrink with the step: no discontinuity


def test_noise_depends_only_on_position_not_on_layout():
    # equal 3D positions give equal values whatever array/texel they come from (UV seams)
    shuffled = RNG.permutation(POINTS.shape[0])
    a = noise.fbm(POINTS, scale=SCALE, seed=2)
    b = noise.fbm(POINTS[shuffled].reshape(100, 200, 3), scale=SCALE, seed=2)
    assert np.array_equal(a[shuffled].reshape(100, 200), b)


def test_noise_scale_is_metres():
    # scaling the points and the feature size together leaves the pattern unchanged
    a = noise.fbm(POINTS, scale=SCALE, seed=5)
    b = noise.fbm(POINTS * np.float32(4.0), scale=SCALE * 4.0, seed=5)
    assert np.abs(a - b).max() < 1e-3


@pytest.mark.parametrize("material", [cement, wood])
def test_materials_do_not_break_at_a_uv_seam(material):
    # a cylinder unwrapped around Z: columns 0 and N-1 are 3D neighbours across the seam
    maps = cylinder_maps(128)
    color = material(maps.position, pattern_scale=0.25, seed=0).base_color.mean(axis=-1)
    across_seam = np.abs(color[:, 0] - color[:, -1]).max()
    neighbours = np.abs(np.diff(color, axis=1)).max()
    assert across_seam <= neighbours + 1e-6


def test_histogram_scan_identity_threshold_and_monotone():
    x = np.linspace(0, 1, 101, dtype=np.float32)
    assert np.allclose(ops.histogram_scan(x, position=0.5, contrast=0.0), x, atol=1e-6)
    hard = ops.histogram_scan(x, position=0.3, contrast=1.0)
    assert set(np.unique(hard[np.abs(x - 0.7) > 0.01])) <= {0.0, 1.0}
    assert (hard[x > 0.71] == 1).all() and (hard[x < 0.69] == 0).all()
    assert (ops.histogram_scan(x, position=0.0, contrast=0.5) == 0).all()
    assert (ops.histogram_scan(x, position=1.0, contrast=0.5) == 1).all()
    for p in (0.2, 0.5, 0.8):
        assert (np.diff(ops.histogram_scan(x, position=p, contrast=0.4)) >= 0).all()


def test_blend_modes_analytic():
    a = RNG.random((32, 32)).astype(np.float32)
    b = RNG.random((32, 32)).astype(np.float32)
    assert np.allclose(ops.multiply(a, b), a * b)
    assert np.allclose(ops.screen(a, b), 1 - (1 - a) * (1 - b), atol=1e-6)
    assert np.allclose(ops.overlay(a, np.full_like(a, 0.5)), a, atol=1e-6)
    assert (ops.overlay(np.zeros_like(a), b) == 0).all()
    assert np.allclose(ops.overlay(np.ones_like(a), b), 1)
    assert np.allclose(ops.lerp(a, b, np.zeros_like(a)), a)
    assert np.allclose(ops.lerp(a, b, np.ones_like(a)), b, atol=1e-6)
    # overlay is monotone in both arguments
    grid = np.linspace(0, 1, 65, dtype=np.float32)
    table = ops.overlay(grid[:, None], grid[None, :])
    assert (np.diff(table, axis=0) >= -1e-6).all() and (np.diff(table, axis=1) >= -1e-6).all()


def test_levels_and_blur_preserve_shape_and_constants():
    x = RNG.random((40, 40)).astype(np.float32)
    out = ops.levels(x, in_low=0.2, in_high=0.6, gamma=2.0, out_low=0.1, out_high=0.9)
    assert out.shape == x.shape and out.dtype == np.float32
    assert out.min() >= 0.1 - 1e-6 and out.max() <= 0.9 + 1e-6
    const = np.full((40, 40), 0.3, dtype=np.float32)
    assert np.allclose(ops.gaussian_blur(const, 3.0), 0.3)
    blurred = ops.gaussian_blur(x, 2.0)
    assert blurred.shape == x.shape and blurred.std() < x.std()
    assert abs(float(blurred.mean()) - float(x.mean())) < 0.01


@pytest.mark.parametrize("sigma", [ops.FFT_BLUR_MIN_SIGMA, 15.0])
def test_wide_blur_is_the_truncated_gaussian_with_repeated_edges(sigma):
    # the FFT path against the direct definition: normalised kernel to 3 sigma, edges repeated
    x = RNG.random((50, 70)).astype(np.float32)
    radius = int(ops.BLUR_TRUNCATE * sigma + 0.5)
    taps = np.arange(-radius, radius + 1)
    kernel = np.exp(-0.5 * (taps / sigma) ** 2)
    kernel /= kernel.sum()
    padded = np.pad(x.astype(np.float64), radius, mode="edge")
    rows = sum(
        w * padded[radius + t : radius + t + 50, :] for t, w in zip(taps, kernel, strict=True)
    )
    expected = sum(
        w * rows[:, radius + t : radius + t + 70] for t, w in zip(taps, kernel, strict=True)
    )
    blurred = ops.gaussian_blur(x, sigma)
    assert blurred.dtype == np.float32 and blurred.shape == x.shape
    assert np.abs(blurred - expected).max() < 1e-5
    assert np.allclose(ops.gaussian_blur(np.full((30, 40), 0.3, np.float32), sigma), 0.3)


def test_slope_blur_keeps_constants_and_flat_slope_is_identity():
    x = RNG.random((48, 48)).astype(np.float32)
    flat = np.zeros((48, 48), dtype=np.float32)
    assert np.allclose(ops.slope_blur(x, flat, distance_px=5.0), x, atol=1e-6)
    slope = RNG.random((48, 48)).astype(np.float32)
    const = np.full((48, 48), 0.7, dtype=np.float32)
    assert np.allclose(ops.slope_blur(const, slope, distance_px=5.0), 0.7, atol=1e-6)
    moved = ops.slope_blur(x, slope, distance_px=5.0)
    assert moved.shape == x.shape and np.isfinite(moved).all()
    assert not np.allclose(moved, x)


def test_patterns_are_the_same_bytes_for_any_number_of_noise_threads(monkeypatch):
    # chunks have fixed bounds and each is written into its own slice: threads change nothing
    maps = stair_maps(96)
    params = WearParameters(under_material="wood", stairs=True, seed=3)
    monkeypatch.setattr(noise, "CHUNK", 1000)  # many chunks even at this small size
    results = []
    for workers in (1, 2, 5):
        # every array of the cache: masks, materials, slope-warp taps
        results.append(pickle.dumps(precompute_patterns(maps, params, workers=workers)))
    assert results[0] == results[1] == results[2]


@pytest.mark.parametrize("fn", [noise.fbm, noise.worley, noise.gradient_noise])
def test_noise_is_the_same_bytes_for_any_number_of_threads(monkeypatch, fn):
    monkeypatch.setattr(noise, "CHUNK", 999)
    one = fn(POINTS, scale=SCALE, seed=3, workers=1)
    for workers in (2, 7):
        assert fn(POINTS, scale=SCALE, seed=3, workers=workers).tobytes() == one.tobytes()


def test_nested_chunked_calls_run_serially_in_their_worker():
    outer_threads = set()

    def outer(start, stop):
        inner_threads = []
        # inside a chunk: serial, in this very thread, whatever workers it asks for
        noise.for_each_chunk(
            4, lambda a, b: inner_threads.append(threading.get_ident()), step=1, workers=4
        )
        assert inner_threads == [threading.get_ident()] * 4
        outer_threads.add(threading.get_ident())

    noise.for_each_chunk(6, outer, step=1, workers=1)
    assert outer_threads == {threading.get_ident()}  # one worker: the caller's thread
    outer_threads.clear()
    noise.for_each_chunk(6, outer, step=1, workers=3)
    assert threading.get_ident() not in outer_threads  # the pool's threads


@pytest.mark.parametrize("workers", [0, -1, 1.5, "2", True, None])
def test_invalid_workers_are_named_errors(workers):
    for call in (
        lambda: noise.for_each_chunk(4, lambda start, stop: None, workers=workers),
        lambda: noise.fbm(POINTS[:10], scale=SCALE, seed=1, workers=workers),
        lambda: precompute_patterns(stair_maps(8), WearParameters(), workers=workers),
    ):
        with pytest.raises(UsageInputError) as error:
            call()
        assert error.value.argument == "workers" and error.value.value is workers


def test_equalise_spreads_fbm_evenly_over_minus_one_to_one():
    points = np.random.default_rng(4).uniform(0, 40, (200_000, 3)).astype(np.float32)
    values = noise.fbm(points, scale=1.0, seed=9, octaves=3)
    even = ops.equalise(values, noise.FBM_STD)
    assert even.dtype == np.float32 and even.min() >= -1.0 and even.max() <= 1.0
    counts, _ = np.histogram(even, bins=10, range=(-1.0, 1.0))
    # an even spread: every tenth of the range holds 10 % of the texels, give or take 1.5 %
    assert np.abs(counts / len(even) - 0.1).max() < 0.015, counts / len(even)


def test_no_two_noises_draw_the_same_stream():
    """Every named noise stream has its own offset from the mesh's seed, and no worley
    lattice's salted seed lands on another stream (kernels/seeds.py)."""
    from usdwear.kernels import seeds
    from usdwear.kernels.noise import WORLEY_LATTICE_SALT

    offsets = seeds.offsets()
    by_offset: dict[int, list] = {}
    for key, offset in offsets.items():
        by_offset.setdefault(offset, []).append(key)
    shared = {offset: keys for offset, keys in by_offset.items() if len(keys) > 1}
    assert not shared, f"noises share a stream: {shared}"
    salted = {offset + WORLEY_LATTICE_SALT for offset in offsets.values()}
    assert not salted & set(offsets.values())
    assert seeds.stream(7, "scratches.climb.patches", 1) == 7 + 123
    with pytest.raises(ValueError):
        seeds.stream(7, "scratches.climb.lines", 2)
    with pytest.raises(KeyError):
        seeds.stream(7, "dust.nothing")


def test_no_literal_seed_offsets_in_the_package():
    """Noises take their seed from the table, never from a literal ``seed + N``."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "usdwear"
    literal = re.compile(r"\bseed\)?\s*\+\s*\d")
    found = [
        f"{path.relative_to(root)}:{number}"
        for path in sorted(root.rglob("*.py"))
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if literal.search(line)
    ]
    assert not found, found
