"""Usage remap and per-corner usage rasterisation."""

from __future__ import annotations

import numpy as np
import pytest
from wear_maps import flat_maps, uv_grid

from usdwear.errors import UsdwearError
from usdwear.wear.usage import remap_usage, usage_from_corners


def test_remap_respects_min_max_scale_and_clamps():
    painted = np.linspace(0, 1, 101, dtype=np.float32).reshape(1, -1).repeat(2, 0)
    out = remap_usage(painted, min_usage=0.2, max_usage=0.6, usage_scale=1.0)
    assert out.dtype == np.float32 and out.shape == painted.shape
    assert (out[painted <= 0.2] == 0).all() and (out[painted >= 0.6] == 1).all()
    mid = (painted > 0.2) & (painted < 0.6)
    assert np.allclose(out[mid], (painted[mid] - 0.2) / 0.4, atol=1e-6)
    half = remap_usage(painted, min_usage=0.2, max_usage=0.6, usage_scale=0.5)
    assert np.allclose(half, out * 0.5, atol=1e-6)
    big = remap_usage(painted, min_usage=0.0, max_usage=1.0, usage_scale=3.0)
    low = painted <= 0.3
    assert big.max() == 1.0 and np.allclose(big[low], 3 * painted[low], atol=1e-5)
    assert (remap_usage(painted, min_usage=0, max_usage=1, usage_scale=0) == 0).all()


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(min_usage=0.6, max_usage=0.2),
        dict(min_usage=0.5, max_usage=0.5),
        dict(min_usage=-0.1, max_usage=0.5),
        dict(min_usage=0.0, max_usage=1.0, usage_scale=-1.0),
    ],
)
def test_remap_rejects_bad_parameters(kwargs):
    with pytest.raises(UsdwearError):
        remap_usage(np.zeros((4, 4), np.float32), **kwargs)


def test_remap_rejects_nan_and_rgb():
    with pytest.raises(UsdwearError):
        remap_usage(np.full((4, 4), np.nan, np.float32), min_usage=0, max_usage=1)
    with pytest.raises(UsdwearError):
        remap_usage(np.zeros((4, 4, 3), np.float32), min_usage=0, max_usage=1)


def test_corner_usage_interpolates_a_linear_field_exactly():
    # usage = 0.2 + 0.5 u + 0.3 t is linear, so barycentric interpolation reproduces it
    n = 32
    maps = flat_maps(n)
    corner_uv = {0: [(0, 0), (1, 0), (1, 1)], 1: [(0, 0), (1, 1), (0, 1)]}
    corner_usage = np.array(
        [[0.2 + 0.5 * u + 0.3 * t for u, t in corner_uv[k]] for k in (0, 1)], np.float32
    )
    out = usage_from_corners(corner_usage, maps)
    u, t = uv_grid(n)
    assert out.shape == (n, n) and out.dtype == np.float32
    assert np.allclose(out, 0.2 + 0.5 * u + 0.3 * t, atol=1e-5)


def test_corner_usage_rejects_too_few_triangles():
    with pytest.raises(UsdwearError):
        usage_from_corners(np.zeros((1, 3), np.float32), flat_maps(8))
