"""Behaviour of the imperfection masks on analytic maps (stairs, floor, wall)."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
from wear_maps import flat_maps, stair_maps, step_usage

from usdwear.errors import UsdwearError
from usdwear.kernels import noise
from usdwear.look import DEFAULT_LOOK
from usdwear.materials import UNDER_MATERIALS
from usdwear.wear import texels
from usdwear.wear.masks import WearMasks, debug_layers
from usdwear.wear.parameters import WearParameters
from usdwear.wear.patterns import PatternMismatchError
from usdwear.wear.stack import compute_masks, precompute_patterns

N = 96
MASK_NAMES = (
    "usage edge_wear_high edge_wear_low stairs_wear edge_wear dirt_stain dirt_film "
    "dirt_deposit dust"
).split()


@pytest.fixture(scope="module")
def stairs():
    return stair_maps(N)


@pytest.fixture(scope="module", params=["cement", "wood"])
def setup(request, stairs):
    params = WearParameters(under_material=request.param, stairs=True, seed=3)
    return stairs, params, precompute_patterns(stairs, params)


def ramp(n=N):
    """Usage rising from 0 (left) to 1 (right)."""
    return np.tile(np.linspace(0, 1, n, dtype=np.float32)[None, :], (n, 1))


def masks_for(setup, usage) -> WearMasks:
    maps, params, patterns = setup
    return compute_masks(maps, usage, params, patterns=patterns)


def test_all_masks_finite_in_unit_range(setup):
    masks = masks_for(setup, ramp())
    for name, layer in debug_layers(masks, setup[2]).items():
        assert layer.shape == (N, N) and layer.dtype == np.float32, name
        assert np.isfinite(layer).all() and layer.min() >= 0 and layer.max() <= 1, name
    for name in MASK_NAMES:
        value = getattr(masks, name)
        assert value.min() >= 0 and value.max() <= 1, name


def test_no_usage_no_edge_wear(setup):
    masks = masks_for(setup, step_usage(N, 0.0))
    assert (masks.edge_wear == 0).all()
    assert (masks.edge_wear_high == 0).all() and (masks.edge_wear_low == 0).all()
    assert (masks.stairs_wear == 0).all()


def test_heavy_use_wears_paint_on_the_nosing_more_than_on_flat_treads(setup):
    maps = setup[0]
    masks = masks_for(setup, step_usage(N, 1.0))
    nosing = maps.curvature > 0.5
    flat_tread = (maps.up_facing == 1) & (np.abs(maps.curvature) < 1e-3)
    assert masks.edge_wear[nosing].mean() > 0.5
    assert masks.edge_wear[nosing].mean() > 1.5 * masks.edge_wear[flat_tread].mean()


def test_raising_usage_never_reduces_edge_wear(setup):
    rng = np.random.default_rng(0)
    low = rng.random((N, N)).astype(np.float32) * 0.7
    previous = masks_for(setup, low)
    for extra in (0.1, 0.2, 0.3):
        higher = np.clip(low + np.float32(extra) * rng.random((N, N)).astype(np.float32), 0, 1)
        current = masks_for(setup, np.maximum(higher, low))
        assert (current.edge_wear >= previous.edge_wear - 1e-6).all()
        previous = current
        low = np.maximum(higher, low)


def test_dust_only_on_up_facing_texels_and_never_with_dirt(setup):
    maps = setup[0]
    for usage in (ramp(), step_usage(N, 0.0), step_usage(N, 0.15)):
        masks = masks_for(setup, usage)
        dirt = masks.dirt_stain + masks.dirt_film + masks.dirt_deposit
        assert (maps.up_facing[masks.dust > 0] > 0).all()
        assert not ((masks.dust > 0) & (dirt > 0)).any()
    assert (masks_for(setup, step_usage(N, 0.0)).dust > 0).any()  # untouched floors get dust


def test_steep_faces_hold_contact_grime_only_where_used(setup):
    maps = setup[0]
    wall = maps.up_facing == 0
    for usage in (ramp(), step_usage(N, 0.15), step_usage(N, 0.6)):
        masks = masks_for(setup, usage)
        assert (masks.dirt_deposit[wall] == 0).all()  # the deposit settles: floors only
    # unused walls stay clean; hands and shoes soil used ones (stain at heavy use)
    quiet = masks_for(setup, step_usage(N, 0.05))
    assert (quiet.dirt_stain[wall] == 0).all() and (quiet.dirt_film[wall] == 0).all()
    busy = masks_for(setup, step_usage(N, 0.9))
    assert busy.dirt_stain[wall].mean() > 0.05


def test_dirt_levels_follow_usage_bands(setup):
    # heavy use stains, low use deposits in occluded corners, untouched is dust country
    maps = setup[0]
    corner = (maps.ao < 0.7) & (maps.up_facing == 1)
    heavy = masks_for(setup, step_usage(N, 0.9))
    low = masks_for(setup, step_usage(N, 0.15))
    assert heavy.dirt_stain.mean() > 0 and (heavy.dirt_deposit == 0).all()
    # (the band spread lifts a few corner texels at 0.15 into the film above the deposit)
    assert low.dirt_deposit[corner].mean() > 0.25 and (low.dirt_stain == 0).all()
    assert low.dirt_deposit[corner].mean() > heavy.dirt_deposit[corner].mean()


def test_dirt_avoids_convex_edges(setup):
    maps = setup[0]
    masks = masks_for(setup, step_usage(N, 0.9))
    nosing_top = (maps.curvature > 0.5) & (maps.up_facing == 1)
    open_tread = (maps.up_facing == 1) & (np.abs(maps.curvature) < 1e-3) & (maps.ao == 1)
    assert masks.dirt_stain[nosing_top].mean() < masks.dirt_stain[open_tread].mean()


def test_stairs_switch_changes_only_up_facing_step_edges(stairs):
    usage = ramp()
    on = WearParameters(stairs=True, seed=1)
    off = WearParameters(stairs=False, seed=1)
    m_on = compute_masks(stairs, usage, on)
    m_off = compute_masks(stairs, usage, off)
    changed = np.zeros((N, N), dtype=bool)
    for name in MASK_NAMES:
        changed |= getattr(m_on, name) != getattr(m_off, name)
    assert changed.any()
    assert (stairs.up_facing[changed] > 0).all() and (stairs.curvature[changed] > 0).all()
    assert (m_on.edge_wear >= m_off.edge_wear).all()


def test_walls_get_less_edge_wear_than_floors():
    usage = step_usage(N, 1.0)
    params = WearParameters(seed=2)
    floor = compute_masks(flat_maps(N, up=1.0), usage, params)
    wall = compute_masks(flat_maps(N, up=0.0), usage, params)
    assert wall.edge_wear.mean() < floor.edge_wear.mean()
    # dust needs a surface to rest on; contact grime on a used wall, less than on its floor
    assert (wall.dust == 0).all()
    assert 0 < wall.dirt_stain.mean() < floor.dirt_stain.mean()


def test_same_seed_same_masks_other_seed_other_pattern(stairs):
    usage = ramp()
    a = compute_masks(stairs, usage, WearParameters(seed=5))
    b = compute_masks(stairs, usage, WearParameters(seed=5))
    c = compute_masks(stairs, usage, WearParameters(seed=6))
    for name in MASK_NAMES:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.edge_wear, c.edge_wear)
    assert not np.array_equal(a.dirt_stain, c.dirt_stain)


def test_patterns_for_other_parameters_are_refused(setup):
    maps, params, patterns = setup
    other = WearParameters(under_material=params.under_material, seed=params.seed + 1)
    with pytest.raises(UsdwearError):
        compute_masks(maps, ramp(), other, patterns=patterns)
    with pytest.raises(UsdwearError):
        compute_masks(maps, np.zeros((N, N + 1), np.float32), params, patterns=patterns)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(under_material="marble"),
        dict(paint_color=(1.5, 0.2, 0.2)),
        dict(pattern_scale=0.0),
        dict(seed=-1),
        dict(grain_axis=3),
    ],
)
def test_bad_parameters_are_named_errors(kwargs):
    with pytest.raises(UsdwearError):
        WearParameters(**kwargs)


def test_skipping_the_noise_on_unused_texels_changes_no_byte(monkeypatch):
    # a third of the map beyond every UV island: no triangle, the baker's fill position
    full = stair_maps(72)
    unused = np.zeros((72, 72), dtype=bool)
    unused[:, 48:] = True
    maps = dataclasses.replace(
        full,
        coverage=full.coverage & ~unused,
        triangle=np.where(unused, -1, full.triangle).astype(np.int32),
        position=np.where(unused[..., None], np.float32(0.0), full.position),
    )
    assert texels.unused_texels(maps.position, maps.triangle)[0] is not None
    for under in ("cement", "wood"):
        params = WearParameters(under_material=under, seed=5)
        skipped = pickle.dumps(precompute_patterns(maps, params))
        monkeypatch.setattr(texels, "NOISE_SKIP_MIN_FRACTION", 2.0)  # never skip
        everything = pickle.dumps(precompute_patterns(maps, params))
        monkeypatch.undo()
        assert skipped == everything


@pytest.mark.parametrize("under", ["cement", "wood"])
def test_materials_evaluated_chunk_by_chunk_are_the_whole_map_bytes(monkeypatch, under):
    monkeypatch.setattr(noise, "CHUNK", 1500)  # chunks straddle rows
    position = stair_maps(64).position
    whole = UNDER_MATERIALS[under](position, pattern_scale=0.25, seed=4)
    chunked = texels.material_in_chunks(
        UNDER_MATERIALS[under], position, pattern_scale=0.25, seed=4
    )
    for name in ("base_color", "roughness", "height"):
        assert getattr(chunked, name).tobytes() == getattr(whole, name).tobytes(), name
    assert chunked.relief_depth == whole.relief_depth


@pytest.mark.parametrize("under", ["cement", "wood"])
def test_heavy_use_wears_a_flat_floor_through_in_patches_zero_use_never(under):
    """3.2.4: worn-off paint stays tight to heavy use, also on flat walked surfaces."""
    maps = flat_maps(N, up=1.0)
    params = WearParameters(under_material=under, seed=5)
    patterns = precompute_patterns(maps, params)
    heavy = compute_masks(maps, np.ones((N, N), np.float32), params, patterns=patterns)
    assert (heavy.edge_wear > 0.99).any()  # worn through to the under-material somewhere
    assert (heavy.edge_wear < 0.01).any()  # ... in patches: paint survives between them
    none = compute_masks(maps, np.zeros((N, N), np.float32), params, patterns=patterns)
    assert (none.edge_wear == 0).all()


def test_worn_patches_shrink_as_use_falls():
    maps = flat_maps(N, up=1.0)
    params = WearParameters(seed=2)
    patterns = precompute_patterns(maps, params)
    worn = [
        (compute_masks(maps, np.full((N, N), u, np.float32), params, patterns=patterns).edge_wear
         > 0.5).mean()
        for u in (0.5, 0.75, 1.0)
    ]  # fmt: skip
    assert worn[0] < worn[1] < worn[2]


def test_stain_covers_open_heavily_used_floor_not_only_corners():
    """3.2.4: where use is heavy the paint is never seen clean, even with nothing occluding."""
    maps = flat_maps(N, up=1.0)  # AO 1 everywhere
    masks = compute_masks(maps, np.full((N, N), 0.8, np.float32), WearParameters(seed=1))
    assert (masks.dirt_stain > 0).mean() > 0.5


def test_patterns_made_with_another_look_are_refused(stairs):
    params = WearParameters(seed=3)
    patterns = precompute_patterns(stairs, params)
    assert patterns.look == params.look == DEFAULT_LOOK
    other = dataclasses.replace(params, look=DEFAULT_LOOK.replace(dirt={"stain": {"cover": 0.5}}))
    with pytest.raises(PatternMismatchError, match="look"):
        compute_masks(stairs, ramp(), other, patterns=patterns)
