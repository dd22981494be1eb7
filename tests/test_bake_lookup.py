"""Texel -> surface lookup: coverage, conservative borders, dilation, UV errors."""

from __future__ import annotations

import dataclasses

import meshes
import numpy as np
import pytest

from usdwear.bake.lookup import BORDER_REACH_TEXELS, texel_centres, texel_lookup
from usdwear.errors import GeometryError


def _texel_uv_of_samples(geometry, lookup):
    """UV of every sample point (k, 2) from its triangle and barycentric."""
    b = lookup.sample_barycentric.astype(np.float64)
    w = np.column_stack([1 - b[:, 0] - b[:, 1], b[:, 0], b[:, 1]])
    return np.einsum("kc,kcd->kd", w, geometry.uvs[lookup.sample_triangle].astype(np.float64))


def test_covered_texels_sample_their_own_centre():
    n = 32
    geometry = meshes.retriangulated_quad(interior_points=60)
    lookup = texel_lookup(geometry, n)
    # the quad fills [0, 1]^2: every texel centre is inside
    assert lookup.coverage.all()
    u, t = texel_centres(n)
    sampled_uv = _texel_uv_of_samples(geometry, lookup).reshape(n, n, 2)
    np.testing.assert_allclose(sampled_uv[..., 0], u, atol=1e-5)
    np.testing.assert_allclose(sampled_uv[..., 1], t, atol=1e-5)


def test_row_zero_is_the_top_of_the_image():
    # only the upper half of UV space (t > 0.5) is covered
    geometry = meshes.plane()
    uvs = geometry.uvs.copy()
    uvs[..., 1] = 0.5 + 0.5 * uvs[..., 1]
    lookup = texel_lookup(dataclasses.replace(geometry, uvs=uvs), 16, dilation=0)
    assert lookup.coverage[:8].all()
    assert not lookup.coverage[8:].any()


def test_border_texels_within_reach_are_sampled_inside_the_island():
    n, inset = 40, 0.1
    geometry = meshes.plane(uv_inset=inset)
    lookup = texel_lookup(geometry, n, dilation=0)
    u, t = texel_centres(n)
    inside = (u > inset) & (u < 1 - inset) & (t > inset) & (t < 1 - inset)
    np.testing.assert_array_equal(lookup.coverage, inside)
    # distance (texels) of each centre outside the island square
    du = np.maximum(np.maximum(inset - u, u - (1 - inset)), 0) * n
    dt = np.maximum(np.maximum(inset - t, t - (1 - inset)), 0) * n
    outside_distance = np.hypot(du, dt)
    sampled = lookup.source >= 0
    np.testing.assert_array_equal(sampled, outside_distance <= BORDER_REACH_TEXELS)
    uv = _texel_uv_of_samples(geometry, lookup)
    assert (uv >= inset - 1e-6).all() and (uv <= 1 - inset + 1e-6).all()


def test_seam_texels_on_both_sides_of_an_island_border_are_covered_after_dilation():
    n = 64
    geometry = meshes.box(subdivisions=2)
    lookup = texel_lookup(geometry, n, dilation=8)
    # the gaps between islands are narrower than 2 x 8 texels: after dilation nothing in
    # the 3 x 2 atlas (t below its top edge) is empty, though the gaps are not covered
    _, t = texel_centres(n)
    atlas_top = 3 * meshes.ISLAND_MARGIN + 2 * (1 - 4 * meshes.ISLAND_MARGIN) / 3
    in_atlas = t < atlas_top
    assert (lookup.source[in_atlas] >= 0).all()
    assert not lookup.coverage[in_atlas].all()
    # a texel on each side of the first vertical island border, in the same row
    row = n - n // 4
    border = np.flatnonzero(np.diff(lookup.coverage[row].astype(int)) == -1)[0]
    assert lookup.coverage[row, border] and not lookup.coverage[row, border + 1]
    assert lookup.source[row, border + 1] >= 0
    assert lookup.source[row, border + 2] >= 0


def test_dilation_distance_is_respected_and_none_fills_everything():
    n, dilation = 64, 8
    geometry = meshes.plane(uv_inset=0.35)
    sampled = texel_lookup(geometry, n, dilation=0).source >= 0
    limited = texel_lookup(geometry, n, dilation=dilation)
    full = texel_lookup(geometry, n, dilation=None)
    assert (full.source >= 0).all()
    texels = np.argwhere(np.ones((n, n), dtype=bool))
    nearest = np.sqrt(
        ((texels[:, None, :] - np.argwhere(sampled)[None, :, :]) ** 2).sum(axis=2)
    ).min(axis=1)
    np.testing.assert_array_equal(limited.source.ravel() >= 0, nearest <= dilation)


def test_missing_uvs():
    geometry = dataclasses.replace(meshes.plane(), uvs=None)
    with pytest.raises(GeometryError) as error:
        texel_lookup(geometry, 8)
    assert error.value.code == "WearMissingUVs"


@pytest.mark.parametrize("bad_value", [1.5, -0.2, np.nan])
def test_uvs_out_of_range(bad_value):
    geometry = meshes.plane()
    uvs = geometry.uvs.copy()
    uvs[0, 1, 0] = bad_value
    with pytest.raises(GeometryError) as error:
        texel_lookup(dataclasses.replace(geometry, uvs=uvs), 8)
    assert error.value.code == "WearUVOutOfRange"


def test_uvs_within_tolerance_are_accepted():
    geometry = meshes.plane()
    uvs = geometry.uvs.copy()
    uvs[uvs == 1.0] = 1.0 + 5e-5
    assert texel_lookup(dataclasses.replace(geometry, uvs=uvs), 8).coverage.all()


def test_zero_uv_area():
    geometry = meshes.plane(subdivisions=3)
    uvs = np.full_like(geometry.uvs, 0.25)
    with pytest.raises(GeometryError) as error:
        texel_lookup(dataclasses.replace(geometry, uvs=uvs), 8)
    assert error.value.code == "WearZeroUVArea"
