"""The run's look from the command line: ``process --look FILE`` and ``--set PART.FIELD=VALUE``.

A look file here is the same TOML as a ``wear:look`` file (``usdwear/presets/*.toml`` are
examples) without ``[parameters]``: those are wear settings of a mesh, authored on the stage.
``--set`` changes one field over the file (or over the default look): ``--set
dirt.stain.amount=0.6``, ``--set materials.paint.roughness=0.6``; the value is a TOML
value (a number, ``true``/``false``, an array). The result becomes ``ProcessOptions.look``: the
base every mesh's ``wear:lookPreset`` and ``wear:look`` override. It is recorded whole in each
material's ``customData.usdwear.options.look``, so ``validate`` judges staleness against it and a
later run without ``--look`` keeps it; ``--look default`` goes back to the default look.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Sequence
from pathlib import Path

from usdwear.errors import UsageError
from usdwear.look import DEFAULT_LOOK, Look
from usdwear.schema.look_files import (
    MAX_LOOK_FILE_BYTES,
    PARAMETERS,
    _checked_look,
    _TableProblem,
    parse_table,
)

#: ``--look default``: the default look, dropping the one an overlay recorded
DEFAULT_NAME = "default"


def _read_file(path: str) -> dict:
    file = Path(path)
    if not file.is_file():
        what = "is a folder" if file.is_dir() else "no such file"
        raise UsageError(f"--look {path}: {what}; name a TOML look file (or 'default')")
    if file.stat().st_size > MAX_LOOK_FILE_BYTES:
        raise UsageError(f"--look {path}: larger than {MAX_LOOK_FILE_BYTES} bytes: not a look")
    try:
        table = parse_table(file.read_bytes(), str(file.resolve()))
    except _TableProblem as problem:
        raise UsageError(f"--look {path}: {problem.describe()}") from None
    if table.parameters:
        raise UsageError(
            f"--look {path}: [{PARAMETERS}] ({', '.join(sorted(table.parameters))}) are wear "
            "settings of a mesh, not of a run: author the file as wear:look on the prim "
            "(usdwear apply PRIM STAGE --look FILE) or drop the table"
        )
    return copy.deepcopy(dict(table.look))


def _assign(changes: dict, text: str) -> None:
    key, sep, value = text.partition("=")
    key = key.strip()
    parts = key.split(".")
    if not sep or not key or any(not p for p in parts):
        raise UsageError(
            f"--set {text!r}: must be PART.FIELD=VALUE, e.g. --set dirt.stain.amount=0.6"
        )
    try:
        parsed = tomllib.loads(f"value = {value.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        raise UsageError(
            f"--set {text!r}: {value.strip()!r} is not a value; give a number, true/false or "
            "an array such as [0.4, 0.45, 0.4]"
        ) from None
    table = changes
    for part in parts[:-1]:
        inner = table.setdefault(part, {})
        if not isinstance(inner, dict):
            raise UsageError(f"--set {text!r}: {part} is a field, not a part of the look")
        table = inner
    table[parts[-1]] = parsed


def command_line_look(path: str | None, assignments: Sequence[str] = ()) -> Look | None:
    """The look of ``--look path`` with every ``--set`` over it; None when neither is given
    (the run keeps the look its overlay recorded). Raises UsageError naming the flag, the
    field and what it must be."""
    if path is None and not assignments:
        return None
    changes = {} if path in (None, DEFAULT_NAME) else _read_file(path)
    for text in assignments:
        _assign(changes, text)
    try:
        _checked_look(changes)
    except _TableProblem as problem:
        flags = " / ".join(
            flag for flag, given in (("--look", path), ("--set", assignments)) if given
        )
        raise UsageError(f"{flags}: {problem.describe()}") from None
    return DEFAULT_LOOK.replace(**changes)
