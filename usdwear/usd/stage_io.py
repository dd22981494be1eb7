"""Opening stages and saving layers safely."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from pxr import Sdf, Tf, Usd

from usdwear.atomic import replacing
from usdwear.errors import StageError

log = logging.getLogger(__name__)


def open_stage(path: str | os.PathLike, *, load_payloads: bool = True) -> Usd.Stage:
    """Open a stage from a file, or raise StageError naming the file and the reason."""
    path = Path(path)
    if not path.is_file():
        raise StageError(f"{path}: no such stage file; check the path")
    try:
        load = Usd.Stage.LoadAll if load_payloads else Usd.Stage.LoadNone
        stage = Usd.Stage.Open(str(path), load)
    except Tf.ErrorException as error:
        text = str(error).strip()
        reason = text.splitlines()[-1] if text else "unknown error"
        # drop USD's "Error in '<function>' at line N in file <cpp> : " prefix
        reason = reason.rsplit(" : ", 1)[-1].strip().strip("'")
        raise StageError(f"{path}: USD cannot open this stage: {reason}") from error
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
