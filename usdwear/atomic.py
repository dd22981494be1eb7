"""Atomic file replacement: a file under its final name is always complete.

Every writer in usdwear (overlay layers, bake and pattern caches, reports) goes through
:func:`replacing`: the content is written to a temp file in the target's folder (``os.replace``
must not cross file systems) and renamed over the target only when writing succeeded. On any
failure, including ``KeyboardInterrupt``, the temp file is removed and an older target stays
intact. (``usdwear.textures`` names its temp files itself, so OpenImageIO sees the extension.)
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path: str | os.PathLike, *, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temp path beside ``path``; on success it is renamed to ``path``.

    ``suffix`` lets a writer that picks its format from the extension (``Sdf.Layer.Export``)
    see the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(handle)
    temporary = Path(temporary)
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
