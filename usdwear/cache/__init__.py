"""The on-disk caches of ``process``, side by side under ``shot_wear/.cache/``.

- :mod:`usdwear.cache.bake`: baked maps (``BakedMaps``) per content hash of everything a bake
  reads (geometry, occluders in reach, bake settings).
- :mod:`usdwear.cache.unwrap`: the automatic UVs (xatlas) of meshes without usable UVs, and
  the UV overlap check's result per UV set (``<key>.overlap``).
- :mod:`usdwear.cache.patterns`: the story-independent wear patterns of one mesh per bake key
  and wear parameters (the look's numbers included), stored as raw arrays read back by rows.

Every key is a digest of values, so changing a number can never serve a stale entry.
"""

import re

from usdwear.cache.bake import BakeCache, bake_key
from usdwear.cache.patterns import PatternEntryError, PatternStore, pattern_key

#: the name of every cache entry (a sha256 key and the cache's suffix): the only targets whose
#: temp files a cache clean-up may delete (``usdwear.files.atomic.remove_stale_temp_files``)
CACHE_ENTRY_NAME = re.compile(r"[0-9a-f]{64}\.(npz|uv\.npz|overlap|patterns\.bin)")

__all__ = [
    "CACHE_ENTRY_NAME",
    "BakeCache",
    "PatternEntryError",
    "PatternStore",
    "bake_key",
    "pattern_key",
]
