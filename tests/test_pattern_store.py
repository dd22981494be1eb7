"""The on-disk pattern store: exact round trip, no pickle, stale and foreign entries refused."""

from __future__ import annotations

import dataclasses
import json
import os
import pickle
import struct

import numpy as np
import pytest
from wear_maps import stair_maps

from usdwear.cache import patterns as pattern_store
from usdwear.cache.patterns import PatternEntryError, PatternStore, _flatten, pattern_key
from usdwear.look import DEFAULT_LOOK
from usdwear.wear.parameters import WearParameters
from usdwear.wear.stack import precompute_patterns

N = 32


@pytest.fixture
def stored(tmp_path):
    maps, params = stair_maps(N), WearParameters(seed=2)
    store = PatternStore(tmp_path)
    patterns, hit = store.get_or_compute(maps, params, "bake-key")
    assert not hit
    return store, maps, params, patterns


def _contents(patterns) -> tuple[dict, dict]:
    """(structure, {name: (dtype, bytes)}) of every field and array of a PatternCache."""
    arrays = {}
    structure = _flatten(patterns, "p", arrays)
    return structure, {
        name: (np.asarray(a).dtype.str, np.asarray(a).shape, np.asarray(a).tobytes())
        for name, a in arrays.items()
    }


def test_round_trip_is_bit_identical(stored):
    store, maps, params, patterns = stored
    loaded, hit = store.get_or_compute(maps, params, "bake-key")
    assert hit
    assert _contents(loaded) == _contents(patterns)  # every array, every field
    # and what the store computed block by block into its file is what memory holds
    assert _contents(precompute_patterns(maps, params)) == _contents(loaded)


def test_patterns_do_not_depend_on_block_size_or_threads(tmp_path):
    maps, params = stair_maps(N), WearParameters(under_material="wood", stairs=True, seed=5)
    # the top rows sample no triangle (one shared position): whole blocks skip their noise
    unused = np.zeros((N, N), bool)
    unused[:10] = True
    maps = dataclasses.replace(
        maps,
        triangle=np.where(unused, -1, maps.triangle).astype(np.int32),
        position=np.where(unused[..., None], maps.position[0, 0], maps.position),
    )
    reference = _contents(precompute_patterns(maps, params, block_rows=N))
    assert _contents(precompute_patterns(maps, params, block_rows=3, workers=1)) == reference
    store = PatternStore(tmp_path)
    stored, _ = store.get_or_compute(maps, params, "k", block_rows=7, workers=2)
    assert _contents(stored) == reference


def test_stored_rows_are_read_as_copies(stored):
    store, maps, params, patterns = stored
    loaded = store.load(pattern_key("bake-key", params))
    rows = loaded.dust.dust_base[2:5]
    assert isinstance(rows, np.ndarray) and rows.shape == (3, N) and rows.flags.writeable
    assert np.array_equal(rows, np.asarray(patterns.dust.dust_base)[2:5])


def test_a_pickle_in_the_store_is_never_executed(stored, tmp_path):
    store, maps, params, _ = stored
    path = store.path_for(pattern_key("bake-key", params))

    class Boom:
        def __reduce__(self):
            return (exec, ("raise SystemExit('pickle was executed')",))

    path.write_bytes(pickle.dumps(Boom()))
    patterns, hit = store.get_or_compute(maps, params, "bake-key")  # recomputed, not run
    assert not hit and patterns.resolution == N


def test_an_entry_keeps_its_look_and_another_look_is_another_entry(stored):
    store, maps, params, patterns = stored
    loaded = store.load(pattern_key("bake-key", params))
    assert loaded.look == params.look and loaded.key == patterns.key
    deposit = loaded.dirt.clump_layers(loaded.look.materials.grime)[2]
    assert deposit.look == params.look.materials.grime.deposit
    dusty = dataclasses.replace(params, look=DEFAULT_LOOK.replace(dust={"amount": 0.9}))
    other, hit = store.get_or_compute(maps, dusty, "bake-key")
    assert not hit and other.look == dusty.look
    assert not np.array_equal(np.asarray(other.dust.dust_base), np.asarray(patterns.dust.dust_base))
    assert len(list(store.directory.iterdir())) == 2  # the first entry stays for its look


def _footer(path):
    data = path.read_bytes()
    (length,) = struct.unpack("<Q", data[-16:-8])
    return data, json.loads(data[-16 - length : -16]), len(data) - 16 - length


def _with_footer(path, data, header, start):
    footer = json.dumps(header).encode()
    path.write_bytes(data[:start] + footer + struct.pack("<Q", len(footer)) + data[-8:])


def _damage(path, damage):
    data, header, start = _footer(path)
    first = header["arrays"]["p.dust.dust_base"]
    if damage == "flipped bytes":
        raw = bytearray(data)
        for i in range(10):
            raw[first["offset"] + 7 * i] ^= 0x5A
        path.write_bytes(bytes(raw))
    elif damage == "zero-filled data":  # a crash before the data reached the disk
        size = N * N * 4
        at = first["offset"]
        path.write_bytes(data[:at] + bytes(size) + data[at + size :])
    elif damage == "dtype changed":
        first["dtype"] = "<f2"
        _with_footer(path, data, header, start)
    elif damage == "shape changed":
        first["shape"] = [-N, N]
        _with_footer(path, data, header, start)
    elif damage == "checksums dropped":
        del first["crc32"]
        _with_footer(path, data, header, start)
    else:
        path.write_bytes(data[: len(data) // 2] + data[-16:])


@pytest.mark.parametrize("damage", ["shape changed", "checksums dropped", "truncated"])
def test_a_damaged_entry_layout_is_recomputed_on_load(stored, damage, caplog):
    store, maps, params, patterns = stored
    expected = _contents(patterns)  # read now: the damage below rewrites the file in place
    path = store.path_for(pattern_key("bake-key", params))
    _damage(path, damage)
    assert store.load(pattern_key("bake-key", params)) is None
    assert "unusable" in caplog.text
    again, hit = store.get_or_compute(maps, params, "bake-key")
    assert not hit and _contents(again) == expected


@pytest.mark.parametrize("damage", ["flipped bytes", "zero-filled data", "dtype changed"])
def test_damaged_rows_are_never_used_and_the_entry_goes(stored, damage):
    store, maps, params, patterns = stored
    expected = _contents(patterns)
    path = store.path_for(pattern_key("bake-key", params))
    _damage(path, damage)
    loaded = store.load(pattern_key("bake-key", params))  # the layout is fine ...
    with pytest.raises(PatternEntryError, match="checksum"):
        loaded.dust.dust_base[0:N]  # ... the rows are not: checked as they are read
    assert not path.exists()  # removed: the next load computes them again
    again, hit = store.get_or_compute(maps, params, "bake-key")
    assert not hit and _contents(again) == expected


def test_rows_are_checked_in_whole_chunks_whatever_slice_is_asked(stored):
    store, maps, params, patterns = stored
    loaded = store.load(pattern_key("bake-key", params))
    whole = np.asarray(patterns.edge.exposure)
    for rows in (slice(0, N), slice(3, 7), slice(N - 1, N), slice(5, 5)):
        assert np.array_equal(loaded.edge.exposure[rows], whole[rows])


def test_a_failed_compute_closes_its_temp_file(tmp_path, monkeypatch):
    def broken(*args, allocate, **kwargs):
        allocate("x", (N, N), np.float32)
        raise RuntimeError("filter bug")

    monkeypatch.setattr(pattern_store, "precompute_patterns", broken)
    before = len(os.listdir("/proc/self/fd"))
    errors = []
    for _ in range(5):
        try:
            PatternStore(tmp_path).get_or_compute(stair_maps(N), WearParameters(), "k")
        except RuntimeError as error:
            errors.append(error)  # keep the exceptions (and their frames) alive
    assert len(os.listdir("/proc/self/fd")) == before
    assert list(tmp_path.iterdir()) == []  # no temp file left either


def test_debug_layers_are_the_same_for_stored_and_computed_patterns(stored):
    store, maps, params, patterns = stored
    loaded = store.load(pattern_key("bake-key", params))
    fresh, kept = precompute_patterns(maps, params).debug_layers(), loaded.debug_layers()
    assert fresh.keys() == kept.keys() and len(kept) > 10
    assert all(np.array_equal(fresh[k], kept[k]) for k in fresh)
