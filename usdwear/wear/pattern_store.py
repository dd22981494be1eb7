"""On-disk store of story-independent wear patterns (``PatternCache``), beside the bake cache.

Patterns (3D noise, materials, filtered geometry masks) depend only on the baked maps and the
wear parameters, never on usage: computing them is most of the cost of a mesh's first story,
so a story change must load them instead (DESIGN: a story change in about a second per mesh).

Entries are pickles in a folder the pipeline owns (never load a store someone else wrote);
writes are atomic renames and an unreadable entry is recomputed with a warning. A loaded entry
is bit-identical to a computed one, so outputs do not depend on whether the store hit.
"""

from __future__ import annotations

import hashlib
import logging
import pickle
from dataclasses import asdict
from pathlib import Path

from usdwear.atomic import replacing
from usdwear.bake.maps import BakedMaps
from usdwear.wear.masks import PatternCache, WearParameters, precompute_patterns

log = logging.getLogger(__name__)

#: bump when precompute_patterns changes what it returns
PATTERN_VERSION = "4"
_SUFFIX = ".patterns.pkl"


def pattern_key(bake_key: str, params: WearParameters) -> str:
    """sha256 hex of what :func:`precompute_patterns` reads: the bake and the parameters."""
    text = repr((PATTERN_VERSION, bake_key, sorted(asdict(params).items())))
    return hashlib.sha256(text.encode()).hexdigest()


class PatternStore:
    """A folder of pickled :class:`PatternCache` entries keyed by :func:`pattern_key`."""

    def __init__(self, directory):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path_for(self, key: str) -> Path:
        return self.directory / f"{key}{_SUFFIX}"

    def load(self, key: str) -> PatternCache | None:
        path = self.path_for(key)
        if not path.exists():
            return None
        try:
            with open(path, "rb") as stream:
                stored_key, patterns = pickle.load(stream)
            if stored_key != key or not isinstance(patterns, PatternCache):
                raise ValueError("entry does not hold this key")
        except Exception as error:  # unreadable entries are recomputed, never trusted
            log.warning("pattern cache entry %s is corrupt (%s): computing again", path, error)
            return None
        return patterns

    def store(self, key: str, patterns: PatternCache) -> Path:
        path = self.path_for(key)
        with replacing(path) as temporary, open(temporary, "wb") as stream:
            pickle.dump((key, patterns), stream, protocol=pickle.HIGHEST_PROTOCOL)
        return path

    def get_or_compute(
        self, maps: BakedMaps, params: WearParameters, bake_key: str
    ) -> tuple[PatternCache, bool]:
        """``(patterns, hit)``: the stored patterns of these inputs, computed on a miss."""
        key = pattern_key(bake_key, params)
        patterns = self.load(key)
        if patterns is not None:
            return patterns, True
        patterns = precompute_patterns(maps, params)
        self.store(key, patterns)
        return patterns, False
