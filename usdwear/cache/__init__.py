"""The two on-disk caches of ``process``, side by side under ``shot_wear/.cache/``.

- :mod:`usdwear.cache.bake`: baked maps (``BakedMaps``) per content hash of everything a bake
  reads (geometry, occluders in reach, bake settings).
- :mod:`usdwear.cache.patterns`: the story-independent wear patterns of one mesh per bake key
  and wear parameters (the look's numbers included), stored as raw arrays read back by rows.

Both keys are digests of values, so changing a number can never serve a stale entry.
"""

from usdwear.cache.bake import BakeCache, bake_key
from usdwear.cache.patterns import PatternEntryError, PatternStore, pattern_key

__all__ = ["BakeCache", "PatternEntryError", "PatternStore", "bake_key", "pattern_key"]
