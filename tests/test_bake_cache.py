"""Bake cache: hits without baking, misses when anything the bake reads changes, self-repairs."""

from __future__ import annotations

import logging

import meshes
import numpy as np
import pytest

from usdwear.bake import BakeSettings, bake_mesh
from usdwear.cache import BakeCache, bake_key
from usdwear.cache import bake as cache_module

SETTINGS = BakeSettings(resolution=16, ao_rays=8, ao_distance=0.3, curvature_radius=0.2)


def _floor():
    return meshes.plane(2.0, subdivisions=2, prim_path="/Floor")


def _crate(offset):
    return meshes.translated(meshes.box((0.3, 0.3, 0.3), prim_path="/Crate"), offset)


def _assert_same_maps(a, b):
    assert a.resolution == b.resolution and a.meters_per_unit == b.meters_per_unit
    for name in a.ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_rerun_hits_and_returns_the_same_maps(tmp_path, monkeypatch):
    cache = BakeCache(tmp_path / "bakes")
    occluders = [_crate((0.2, 0.0, 0.0))]
    first, hit = cache.get_or_bake(_floor(), occluders, SETTINGS)
    assert not hit
    _assert_same_maps(first, bake_mesh(_floor(), occluders=occluders, settings=SETTINGS))

    def refuse(*args, **kwargs):
        raise AssertionError("the cache baked although the inputs were unchanged")

    monkeypatch.setattr(cache_module, "bake_resolved", refuse)
    # fresh, equal inputs (not the same objects) and a fresh cache object on the same folder
    again, hit = BakeCache(tmp_path / "bakes").get_or_bake(
        _floor(), [_crate((0.2, 0, 0))], SETTINGS
    )
    assert hit
    _assert_same_maps(first, again)
    assert not list((tmp_path / "bakes").glob("*.tmp"))


def test_moving_a_close_neighbour_misses_a_far_one_does_not(tmp_path):
    floor = _floor()
    key = bake_key(floor, [_crate((0.2, 0, 0))], SETTINGS)
    assert bake_key(floor, [_crate((0.25, 0, 0))], SETTINGS) != key
    # beyond the AO reach (0.3) of the floor's bounds, a neighbour cannot shade it
    far = bake_key(floor, [_crate((0.2, 0, 0)), _crate((5.0, 0, 0))], SETTINGS)
    assert far == key
    assert bake_key(floor, [_crate((0.2, 0, 0)), _crate((6.0, 0, 0))], SETTINGS) == key
    # bake_alone ignores the neighbours entirely
    alone = BakeSettings(**{**SETTINGS.__dict__, "bake_alone": True})
    assert bake_key(floor, [_crate((0.2, 0, 0))], alone) == bake_key(floor, [], alone)


def test_key_covers_geometry_and_settings():
    floor = _floor()
    key = bake_key(floor, [], SETTINGS)
    assert bake_key(_floor(), [], SETTINGS) == key
    assert bake_key(meshes.translated(floor, (0, 0, 0.01)), [], SETTINGS) != key
    assert bake_key(floor, [], BakeSettings(**{**SETTINGS.__dict__, "seed": 1})) != key
    assert bake_key(floor, [], BakeSettings(**{**SETTINGS.__dict__, "resolution": 32})) != key
    moved_uvs = meshes.plane(2.0, subdivisions=2, uv_inset=0.01, prim_path="/Floor")
    assert bake_key(moved_uvs, [], SETTINGS) != key
    assert len(key) == 64 and int(key, 16) >= 0


def test_cache_miss_after_a_neighbour_moves(tmp_path):
    cache = BakeCache(tmp_path)
    _, hit = cache.get_or_bake(_floor(), [_crate((0.2, 0, 0))], SETTINGS)
    assert not hit
    moved, hit = cache.get_or_bake(_floor(), [_crate((-0.6, 0, 0))], SETTINGS)
    assert not hit
    _assert_same_maps(
        moved, bake_mesh(_floor(), occluders=[_crate((-0.6, 0, 0))], settings=SETTINGS)
    )


@pytest.mark.parametrize("damage", ["truncate", "garbage", "flip"])
def test_corrupt_entry_is_rebuilt_with_a_warning(tmp_path, caplog, damage):
    cache = BakeCache(tmp_path)
    maps, _ = cache.get_or_bake(_floor(), [], SETTINGS)
    path = cache.path_for(bake_key(_floor(), [], SETTINGS))
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"not a bake")
    else:
        # flip one byte in the middle of the array data (the member's zip CRC-32 catches it)
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1 :])
    with caplog.at_level(logging.WARNING, logger="usdwear.cache.bake"):
        rebuilt, hit = cache.get_or_bake(_floor(), [], SETTINGS)
    assert not hit
    assert any("corrupt" in record.getMessage() for record in caplog.records)
    _assert_same_maps(maps, rebuilt)
    # the repaired entry is good again
    _, hit = cache.get_or_bake(_floor(), [], SETTINGS)
    assert hit


def test_a_hit_can_leave_out_the_maps_only_patterns_read(tmp_path):
    """A story change reads no curvature, world normal or up-facing (patterns stored): the
    rest are the very arrays, every member still checked against its CRC-32."""
    from usdwear.pipeline.run import PATTERN_ONLY_MAPS

    cache = BakeCache(tmp_path)
    maps, _ = cache.get_or_bake(_floor(), [], SETTINGS)
    partial, hit = cache.get_or_bake(_floor(), [], SETTINGS, skip=PATTERN_ONLY_MAPS)
    assert hit
    for name in maps.ARRAY_FIELDS:
        if name in PATTERN_ONLY_MAPS:
            assert getattr(partial, name) is None
        else:
            np.testing.assert_array_equal(getattr(partial, name), getattr(maps, name))
    path = cache.path_for(bake_key(_floor(), [], SETTINGS))
    data = bytearray(path.read_bytes())
    data[data.index(b"ao.npy") + 200] ^= 0xFF  # inside the AO member's data
    path.write_bytes(bytes(data))
    assert cache.load(bake_key(_floor(), [], SETTINGS), skip=PATTERN_ONLY_MAPS) is None
