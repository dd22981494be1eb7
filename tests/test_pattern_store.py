"""The on-disk pattern store: exact round trip, no pickle, stale and foreign entries refused."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
from wear_maps import stair_maps

from usdwear.wear.masks import WearParameters, precompute_patterns
from usdwear.wear.pattern_store import PatternStore, _flatten, pattern_key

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


def test_patterns_do_not_depend_on_block_size_or_threads(tmp_path, monkeypatch):
    from usdwear.wear import noise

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
    monkeypatch.setattr(noise, "WORKERS", 1)
    assert _contents(precompute_patterns(maps, params, block_rows=3)) == reference
    monkeypatch.setattr(noise, "WORKERS", 2)
    stored, _ = PatternStore(tmp_path).get_or_compute(maps, params, "k", block_rows=7)
    assert _contents(stored) == reference


def test_stored_rows_are_read_as_copies(stored):
    store, maps, params, patterns = stored
    loaded = store.load(pattern_key("bake-key", params))
    rows = loaded.dust_base[2:5]
    assert isinstance(rows, np.ndarray) and rows.shape == (3, N) and rows.flags.writeable
    assert np.array_equal(rows, np.asarray(patterns.dust_base)[2:5])


def test_a_pickle_in_the_store_is_never_executed(stored, tmp_path):
    store, maps, params, _ = stored
    path = store.path_for(pattern_key("bake-key", params))

    class Boom:
        def __reduce__(self):
            return (exec, ("raise SystemExit('pickle was executed')",))

    path.write_bytes(pickle.dumps(Boom()))
    patterns, hit = store.get_or_compute(maps, params, "bake-key")  # recomputed, not run
    assert not hit and patterns.resolution == N


def test_entries_of_older_filters_are_recomputed(stored):
    store, maps, params, patterns = stored
    key = pattern_key("bake-key", params)
    store.store(key, dataclasses.replace(patterns, format_version="old"))
    assert store.load(key) is None
    assert np.array_equal(store.get_or_compute(maps, params, "bake-key")[0].dust_base,
                          patterns.dust_base)  # fmt: skip
