"""Digests of usdwear's own derivation code, in place of version numbers bumped by hand.

A cache entry or a recorded inputs hash is only as good as the code that made it. The numbers
of the look are values and enter the keys as such (``usdwear.look.Look.digest``); what is left
is the code itself, so each key also covers the sha256 of the source files that compute it.
Any edit there recomputes (a comment too: better a needless recompute than a stale texture);
an installed release's files never change, so its caches stay warm. Read once per process.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent

#: what a bake reads: extraction's array contract, the bake kernels, the ray engine, the cache
BAKE_CODE = ("geometry.py", "bake", "raytrace", "cache/bake.py")
#: what the story-independent patterns are computed by
PATTERN_CODE = ("look.py", "kernels", "materials", "wear", "cache/patterns.py")
#: what a (mesh, story)'s texture pixels are derived by, patterns included
STORY_CODE = (*PATTERN_CODE, "layer.py", "textures.py", "pipeline/derive.py")


@functools.cache
def code_digest(parts: tuple[str, ...]) -> str:
    """sha256 hex over the ``.py`` files of ``parts`` (files or folders of the package)."""
    digest = hashlib.sha256()
    for part in parts:
        path = _PACKAGE / part
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for file in files:
            digest.update(file.relative_to(_PACKAGE).as_posix().encode() + b"\0")
            digest.update(file.read_bytes() + b"\0")
    return digest.hexdigest()
