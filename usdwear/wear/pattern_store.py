"""On-disk store of story-independent wear patterns (``PatternCache``), beside the bake cache.

Patterns (3D noise, materials, filtered geometry masks) depend only on the baked maps and the
wear parameters, never on usage: computing them is most of the cost of a mesh's first story,
so a story change must load them instead (DESIGN: a story change in about a second per mesh).

Entries are ``.npz`` files read with ``allow_pickle=False``: the PatternCache dataclass tree is
flattened into named arrays plus a JSON description of its structure, so a store shared on a
farm (``$USDWEAR_CACHE``) can never run code from a file someone else wrote. Writes are atomic
renames; an unreadable or foreign entry is recomputed with a warning. A loaded entry is
bit-identical to a computed one, so outputs do not depend on whether the store hit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import asdict
from pathlib import Path

import numpy as np

from usdwear.atomic import replacing
from usdwear.bake.maps import BakedMaps
from usdwear.wear.masks import (
    PATTERNS_FORMAT,
    PatternCache,
    WearParameters,
    precompute_patterns,
)

log = logging.getLogger(__name__)

#: bump when precompute_patterns changes what it returns
PATTERN_VERSION = "4"
_SUFFIX = ".patterns.npz"


def pattern_key(bake_key: str, params: WearParameters) -> str:
    """sha256 hex of what :func:`precompute_patterns` reads: the bake and the parameters."""
    text = repr((PATTERN_VERSION, bake_key, sorted(asdict(params).items())))
    return hashlib.sha256(text.encode()).hexdigest()


def _known_types() -> dict[str, type]:
    from usdwear.materials import MaterialSample
    from usdwear.wear.ops import SlopeWarp

    # the only classes an entry may describe: nothing else is ever constructed on load
    return {cls.__name__: cls for cls in (PatternCache, MaterialSample, SlopeWarp)}


def _flatten(value, name: str, arrays: dict) -> object:
    """JSON description of ``value``; its arrays go into ``arrays`` under dotted names."""
    if isinstance(value, np.ndarray):
        arrays[name] = value
        return {"array": name}
    if dataclasses.is_dataclass(value):
        return {
            "type": type(value).__name__,
            "fields": {
                f.name: _flatten(getattr(value, f.name), f"{name}.{f.name}", arrays)
                for f in dataclasses.fields(value)
            },
        }
    if isinstance(value, dict):
        return {"dict": {k: _flatten(v, f"{name}.{k}", arrays) for k, v in value.items()}}
    if isinstance(value, tuple):
        return {"tuple": [_flatten(v, f"{name}.{i}", arrays) for i, v in enumerate(value)]}
    if value is None or isinstance(value, (bool, int, float, str)):
        return {"value": value}
    if isinstance(value, (np.generic,)):
        return {"value": value.item()}
    raise TypeError(f"cannot store {type(value).__name__} at {name}")


def _rebuild(description, arrays, types: dict[str, type]):
    if "array" in description:
        return arrays[description["array"]]
    if "type" in description:
        cls = types[description["type"]]  # KeyError: not a class we store
        return cls(**{k: _rebuild(v, arrays, types) for k, v in description["fields"].items()})
    if "dict" in description:
        return {k: _rebuild(v, arrays, types) for k, v in description["dict"].items()}
    if "tuple" in description:
        return tuple(_rebuild(v, arrays, types) for v in description["tuple"])
    return description["value"]


class PatternStore:
    """A folder of :class:`PatternCache` entries (``.npz``) keyed by :func:`pattern_key`."""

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
            with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as entry:
                header = json.loads(str(entry["__structure__"]))
                if header.get("key") != key:
                    raise ValueError("entry does not hold this key")
                arrays = {name: entry[name] for name in entry.files if name != "__structure__"}
            patterns = _rebuild(header["patterns"], arrays, _known_types())
            if not isinstance(patterns, PatternCache):
                raise ValueError("entry does not hold a PatternCache")
            if patterns.format_version != PATTERNS_FORMAT:
                raise ValueError(
                    f"made by filters {patterns.format_version!r}, now {PATTERNS_FORMAT!r}"
                )
        except Exception as error:  # unreadable entries are recomputed, never trusted
            log.warning("pattern cache entry %s is unusable (%s): computing again", path, error)
            return None
        return patterns

    def store(self, key: str, patterns: PatternCache) -> Path:
        path = self.path_for(key)
        arrays: dict[str, np.ndarray] = {}
        structure = {"key": key, "patterns": _flatten(patterns, "p", arrays)}
        with replacing(path) as temporary, open(temporary, "wb") as stream:
            np.savez(stream, __structure__=np.array(json.dumps(structure)), **arrays)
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
