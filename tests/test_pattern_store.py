"""The on-disk pattern store: exact round trip, no pickle, stale and foreign entries refused."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
from wear_maps import stair_maps

from usdwear.wear.masks import WearParameters
from usdwear.wear.pattern_store import PatternStore, pattern_key

N = 32


@pytest.fixture
def stored(tmp_path):
    maps, params = stair_maps(N), WearParameters(seed=2)
    store = PatternStore(tmp_path)
    patterns, hit = store.get_or_compute(maps, params, "bake-key")
    assert not hit
    return store, maps, params, patterns


def test_round_trip_is_bit_identical(stored):
    store, maps, params, patterns = stored
    loaded, hit = store.get_or_compute(maps, params, "bake-key")
    assert hit
    assert pickle.dumps(loaded) == pickle.dumps(patterns)  # every array, every field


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
