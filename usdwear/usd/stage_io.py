"""Opening stages and saving layers safely."""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path

from pxr import Sdf, Tf, Usd, UsdUtils

from usdwear.atomic import replacing
from usdwear.errors import StageError

log = logging.getLogger(__name__)


def _tf_reason(error: Tf.ErrorException) -> str:
    """The most useful line of a Tf error: a parser's ``file:line:col: message`` if there is
    one (a syntax error), else the last error, without USD's C++ location prefix."""
    reasons = []
    for line in str(error).splitlines():
        line = line.strip()
        if not line:
            continue
        # drop USD's "Error in '<function>' at line N in file <cpp> : " prefix
        reasons.append(line.rsplit(" : ", 1)[-1].strip().strip("'"))
    if not reasons:
        return "unknown error"
    located = [r for r in reasons if re.match(r".+:\d+:\d+: ", r)]
    return located[0] if located else reasons[-1]


def open_stage(path: str | os.PathLike, *, load_payloads: bool = True) -> Usd.Stage:
    """Open a stage from a file, or raise StageError naming the file and the reason."""
    path = Path(path)
    if not path.is_file():
        raise StageError(f"{path}: no such stage file; check the path")
    try:
        load = Usd.Stage.LoadAll if load_payloads else Usd.Stage.LoadNone
        stage = Usd.Stage.Open(str(path), load)
    except Tf.ErrorException as error:
        raise StageError(f"{path}: USD cannot open this stage: {_tf_reason(error)}") from error
    if stage is None:
        raise StageError(f"{path}: USD cannot open this stage")
    return stage


def save_layer_atomically(layer: Sdf.Layer, path: str | os.PathLike) -> Path:
    """Write ``layer`` to ``path`` through a temp file + rename: never a half-written file.

    The layer's own identifier is left untouched (it may be anonymous).
    """
    path = Path(path)
    with replacing(path, suffix=path.suffix) as temporary:
        if not layer.Export(str(temporary)):
            raise StageError(f"{path}: could not write the layer")
    return path


def reanchor_relative_paths(layer: Sdf.Layer, source_dir: Path, target_dir: Path) -> int:
    """Rewrite ``layer``'s relative asset paths (``./x``, ``../x``, and search paths such as
    ``maps/x`` that name a file next to the source: sublayers, references, payloads, asset
    attributes) written for ``source_dir`` so they still name the same files from
    ``target_dir``; return how many changed. For a layer saved elsewhere
    (``apply -o``): without it every relative path would resolve next to the new file."""
    # lexical, as USD anchors them (resolving symlinks would point elsewhere once USD applies
    # the path to the new layer's folder as written)
    source_dir = Path(os.path.abspath(source_dir))
    target_dir = Path(os.path.abspath(target_dir))
    changed = 0

    def move(path: str) -> str:
        nonlocal changed
        anchored = path.startswith(("./", "../"))
        # a search path ("maps/x.png") resolves next to the layer first: one that does so
        # from the source folder is re-anchored too; absolute and resolver paths stay
        nearby = (
            not anchored
            and path
            and not os.path.isabs(path)
            and ":" not in path
            and (source_dir / path).exists()
        )
        if not (anchored or nearby):
            return path
        target = os.path.relpath(os.path.normpath(source_dir / path), target_dir)
        moved = target if target.startswith("../") else "./" + target
        if moved != path:
            changed += 1
        return moved

    if source_dir != target_dir:
        UsdUtils.ModifyAssetPaths(layer, move)
    return changed
