"""Layering into PBR channels: ranges, normals from height, layer order."""

from __future__ import annotations

import numpy as np
import pytest
from wear_maps import flat_maps, stair_maps, step_usage

from usdwear.materials import ALBEDO_RANGE, cement, dirt, dust, paint, wood
from usdwear.materials.dirt import DIRT_LEVELS
from usdwear.wear.parameters import WearParameters
from usdwear.wear.relief import normal_from_height
from usdwear.wear.stack import compute_masks, derive, layer, precompute_patterns, story_channels

N = 64


@pytest.mark.parametrize("under_material", ["cement", "wood"])
def test_channels_finite_in_range_and_normals_unit(under_material):
    maps = stair_maps(N)
    usage = np.tile(np.linspace(0, 1, N, dtype=np.float32)[None, :], (N, 1))
    params = WearParameters(under_material=under_material, stairs=True)
    _, channels = derive(maps, usage, params)
    assert channels.base_color.shape == (N, N, 3) and channels.base_color.dtype == np.float32
    lo, hi = ALBEDO_RANGE
    assert channels.base_color.min() >= lo - 1e-6 and channels.base_color.max() <= hi + 1e-6
    for value in (channels.roughness, channels.occlusion):
        assert value.shape == (N, N) and np.isfinite(value).all()
        assert value.min() >= 0 and value.max() <= 1
    assert np.allclose(np.linalg.norm(channels.normal, axis=-1), 1.0, atol=1e-5)
    assert (channels.normal[..., 2] > 0).all()
    assert channels.metallic == 0.0
    assert (channels.occlusion <= maps.ao + 1e-6).all()


def test_material_albedos_in_documented_ranges():
    position = flat_maps(N).position
    checks = {
        "cement": (cement(position, pattern_scale=0.25, seed=0), 0.15, 0.55),
        "wood": (wood(position, pattern_scale=0.25, seed=0), 0.04, 0.5),
        "dust": (dust(position, pattern_scale=0.25, seed=0), 0.4, 0.6),
    }
    # stain: a dark warm brown the paint is discoloured by (its transmittance keeps the
    # paint's hue); film: a thin greasy veil, lighter; deposit: a dark crust
    ranges = {"stain": (0.06, 0.13), "film": (0.1, 0.2), "deposit": (0.03, 0.08)}
    for level in DIRT_LEVELS:
        checks[level] = (dirt(position, level=level, pattern_scale=0.25, seed=0), *ranges[level])
    for name, (sample, lo, hi) in checks.items():
        tone = sample.base_color.mean(axis=-1)
        assert tone.min() >= lo and tone.max() <= hi, name
        assert sample.base_color.min() >= ALBEDO_RANGE[0], name
        assert np.isfinite(sample.height).all() and np.isfinite(sample.roughness).all(), name
    # dirt is darker than dust, deposit darker than stain, stain darker than the film
    tone = {name: checks[name][0].base_color.mean() for name in (*DIRT_LEVELS, "dust")}
    assert tone["deposit"] < tone["stain"] < tone["film"] < tone["dust"]


def test_paint_covers_the_under_material_and_keeps_its_relief():
    position = stair_maps(N).position
    under = cement(position, pattern_scale=0.25, seed=0)
    coat = paint(under, (0.5, 0.1, 0.1), position, pattern_scale=0.25, seed=0)
    assert (coat.height > under.height).all()  # the coat lies on top everywhere
    assert np.corrcoef(coat.height.ravel(), under.height.ravel())[0, 1] > 0.9
    assert np.allclose(coat.base_color.mean(axis=(0, 1)), (0.5, 0.1, 0.1), rtol=0.05)


def test_no_usage_floor_shows_paint_and_dust_only():
    maps = flat_maps(N)
    params = WearParameters(paint_color=(0.5, 0.1, 0.1))
    patterns = precompute_patterns(maps, params)
    masks, channels = derive(maps, step_usage(N, 0.0), params, patterns=patterns)
    # nothing but paint under a film of dust: no wear, no dirt
    assert masks.edge_wear.max() == 0
    assert max(masks.dirt_stain.max(), masks.dirt_film.max(), masks.dirt_deposit.max()) == 0
    dust = masks.dust[..., None]
    dust_color = patterns.dust.clump_layer(patterns.look.materials.grime).base_color
    expected = patterns.paint.base_color * (1 - dust) + dust_color * dust
    assert np.allclose(channels.base_color, expected, atol=1e-5)
    assert masks.dust.min() > 0  # an untouched open floor gathers dust all over
    dusty = masks.dust > 0.5 * masks.dust.max()  # (its normal amount: corners gather more)
    assert dusty.any()
    lighter = channels.base_color.mean(axis=-1) > patterns.paint.base_color.mean(axis=-1)
    assert lighter[dusty].all()  # dust lightens the dark red paint


def _wood_stairs_in_full_use():
    """``(patterns, masks, channels)`` of painted-wood stairs at usage 1."""
    maps = stair_maps(N)
    params = WearParameters(under_material="wood")
    patterns = precompute_patterns(maps, params)
    masks = compute_masks(maps, step_usage(N, 1.0), params, patterns=patterns)
    return patterns, masks, layer(maps, masks, params, patterns=patterns)


def test_worn_through_paint_exposes_the_under_material():
    patterns, masks, channels = _wood_stairs_in_full_use()
    worn = masks.edge_wear == 1
    dirt = np.maximum(np.maximum(masks.dirt_stain, masks.dirt_film), masks.dirt_deposit)
    bare = worn & (dirt == 0)
    assert bare.any()
    dust_color = patterns.dust.clump_layer(patterns.look.materials.grime).base_color
    assert np.allclose(
        channels.base_color[bare],
        patterns.under.base_color[bare] * (1 - masks.dust[bare, None])
        + dust_color[bare] * masks.dust[bare, None],
        atol=1e-5,
    )


def test_dirt_lies_on_exposed_under_material_too():
    # what wears the paint off does not clean it: a worn, stained texel is the under-material
    # under the stain, not clean bare wood
    patterns, masks, channels = _wood_stairs_in_full_use()
    grimy = (masks.edge_wear == 1) & (masks.dirt_stain > 0.2) & (masks.dust == 0)
    assert grimy.any()
    grime = patterns.look.materials.grime
    stain = patterns.dirt.clump_layers(grime)[0].base_color[grimy]
    mask = masks.dirt_stain[grimy, None]
    # a stain lets grime.stain.transmittance of what is below through, filtered by its hue
    through = grime.stain.transmittance
    hue = np.asarray(grime.stain.color) / max(grime.stain.color)
    under = patterns.under.base_color[grimy]
    seen = under * (through * hue) + stain * (1 - through)
    expected = under * (1 - mask) + seen * mask
    assert np.allclose(channels.base_color[grimy], expected, atol=1e-5)


def test_normal_from_height_follows_opengl_convention():
    n = 32
    rows = np.arange(n, dtype=np.float32)[:, None].repeat(n, 1)
    cols = rows.T.copy()
    size = np.full((n, n), 0.001, dtype=np.float32)  # 1 mm texels
    # height rising towards increasing t (decreasing row) by 0.5 mm per texel
    up_t = normal_from_height(-0.0005 * rows, size)
    expected = np.array([0.0, -0.5, 1.0]) / np.sqrt(1.25)
    assert np.allclose(up_t, expected, atol=1e-5)
    # height rising towards increasing u (column): normal tilts to -X
    up_u = normal_from_height(0.0005 * cols, size)
    assert np.allclose(up_u, np.array([-0.5, 0.0, 1.0]) / np.sqrt(1.25), atol=1e-5)
    # the same height step over larger texels is a gentler slope
    gentle = normal_from_height(0.0005 * cols, size * 10)
    assert (gentle[..., 2] > up_u[..., 2]).all()
    assert np.allclose(normal_from_height(np.zeros((n, n), np.float32), size), (0, 0, 1))


def test_layering_is_deterministic():
    maps = stair_maps(N)
    usage = np.tile(np.linspace(0, 1, N, dtype=np.float32)[None, :], (N, 1))
    params = WearParameters(seed=9)
    _, a = derive(maps, usage, params)
    _, b = derive(maps, usage, params)
    for name in ("base_color", "roughness", "normal", "occlusion"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_normal_map_has_no_false_slope_across_island_borders():
    # two islands side by side in UV, far apart in 3D, each with the same gentle ramp: the
    # border column must get the ramp's normal, not a spike from differencing the two
    n = 16
    size = np.full((n, n), 0.01, np.float32)
    rows, cols = np.mgrid[0:n, 0:n].astype(np.float32)
    position = np.zeros((n, n, 3), np.float32)
    position[..., 0] = cols * 0.01
    position[..., 1] = rows * 0.01
    position[:, n // 2 :, 2] = 5.0  # right island lies 5 m away
    height = 0.0001 * (cols % (n // 2))  # same ramp on both islands, jump at the border
    normal = normal_from_height(height, size, position)
    assert np.allclose(normal, normal[0, 1], atol=1e-6)
    spiky = normal_from_height(height, size)  # without positions the border spikes
    assert not np.allclose(spiky, spiky[0, 1], atol=1e-3)


@pytest.mark.parametrize("material", [cement, wood])
def test_relief_finer_than_the_texel_fades_instead_of_aliasing(material):
    position = flat_maps(N, size=0.5).position
    fine = material(position, pattern_scale=0.3, seed=0, texel_size=0.0001)
    coarse = material(position, pattern_scale=0.3, seed=0, texel_size=0.05)
    assert np.ptp(coarse.height) < 0.05 * np.ptp(fine.height)
    if material is wood:
        # ring bands and fibres the map cannot hold fade to their mean colour (no stripes);
        # the board keeps its mean and its figure
        assert np.abs(fine.base_color.mean((0, 1)) - coarse.base_color.mean((0, 1))).max() < 0.03
        texel_to_texel = lambda c: np.abs(np.diff(c.mean(-1), axis=0)).mean()  # noqa: E731
        assert texel_to_texel(coarse.base_color) < 0.5 * texel_to_texel(fine.base_color)
    else:
        # cement's colour has no feature the map could alias: it does not depend on texel size
        assert np.array_equal(fine.base_color, coarse.base_color)


@pytest.mark.parametrize("material, deepest", [(cement, 0.0012), (wood, 0.0005)])
def test_relief_amplitude_is_sub_millimetre(material, deepest):
    sample = material(flat_maps(N, size=0.2).position, pattern_scale=0.3, seed=0)
    assert 0.0001 < np.ptp(sample.height) < deepest


@pytest.mark.parametrize("block_rows, workers", [(1, 1), (7, 3), (N, 2)])
def test_story_channels_in_row_blocks_match_layer_of_whole_masks(block_rows, workers):
    # the pipeline's low-memory path must be the very bytes of masks + layer on whole maps
    maps = stair_maps(N)
    usage = np.tile(np.linspace(0, 1, N, dtype=np.float32)[None, :], (N, 1))
    params = WearParameters(under_material="wood", stairs=True)
    patterns = precompute_patterns(maps, params)
    whole = layer(
        maps, compute_masks(maps, usage, params, patterns=patterns), params, patterns=patterns
    )
    blocks = story_channels(
        maps, usage, params, patterns=patterns, block_rows=block_rows, workers=workers
    )
    # no bound material: no metallic, opacity or artist normal channel
    assert (blocks.metallic, blocks.opacity, blocks.artist_normal) == (None, None, None)
    for name in ("base_color", "height", "occlusion", "roughness"):
        assert getattr(blocks, name).tobytes() == getattr(whole, name).tobytes(), name
