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

from usdwear.version import __version__

_PACKAGE = Path(__file__).resolve().parent

#: what computes a bake: the array contract, the bake kernels, the ray engine and the
#: fixed-order math they use (the cache's file layout is not here: an entry that does not load
#: or verify is baked again anyway)
BAKE_CODE = ("arrays", "bake", "raytrace", "kernels/fixedmath.py")
#: what computes the story-independent patterns (the look's numbers enter the key as values)
PATTERN_CODE = (
    "kernels",
    "materials",
    "wear/parameters.py",
    "wear/layers",
    "wear/patterns.py",
    "wear/stack.py",
    "wear/texels.py",
    "cache/patterns.py",
)
#: what reads the asset's own material into the wear UV space (wear:finish = bound)
SOURCE_CODE = ("source", "pipeline/bound.py", "files/assets.py", "files/textures.py")
#: what derives and encodes a (mesh, story)'s texture pixels, patterns included (the channels'
#: kinds and bit depths enter the inputs record as values)
STORY_CODE = (
    *PATTERN_CODE,
    "wear/masks.py",
    "wear/usage.py",
    "wear/relief.py",
    "files/textures.py",
    "pipeline/derive.py",
    "pipeline/inputs.py",
    "pipeline/write.py",
    *SOURCE_CODE,
)


@functools.cache
def code_digest(parts: tuple[str, ...]) -> str:
    """sha256 hex over the ``.py`` files of ``parts`` (files or folders of the package), line
    endings normalised (a CRLF checkout shares a cache with an LF one).

    An install without sources (``.pyc`` only) has nothing to read: the package version
    stands in, so its keys still change with every release.
    """
    digest = hashlib.sha256()
    found = 0
    for part in parts:
        path = _PACKAGE / part
        if not path.exists() and (_PACKAGE / "__init__.py").is_file():
            # a moved or renamed module left behind in a digest list would silently drop out
            # of every key (an installed release without sources has no __init__.py either)
            raise FileNotFoundError(f"code_digest: {part} is not part of the package")
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for file in files:
            if not file.is_file():
                continue
            found += 1
            digest.update(file.relative_to(_PACKAGE).as_posix().encode() + b"\0")
            digest.update(file.read_bytes().replace(b"\r\n", b"\n") + b"\0")
    if not found:
        digest.update(f"usdwear {__version__} (no sources)".encode())
    return digest.hexdigest()
