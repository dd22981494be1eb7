"""How a wear setting's value is shown and checked against its schema type before it is
authored (:mod:`usdwear.schema.settings` raises and reports with these)."""

from __future__ import annotations

import json
import numbers
import os

from pxr import Sdf


def show_authored(value) -> str:
    """An authored value on one line, as a .usda file spells it (long arrays cut)."""
    if isinstance(value, str):
        shown = json.dumps(value)  # quotes, and escapes a newline
    elif isinstance(value, Sdf.AssetPath):
        shown = f"@{value.path}@"
    elif isinstance(value, bool):
        shown = "true" if value else "false"
    elif isinstance(value, float):
        shown = f"{value:g}"
    elif hasattr(value, "__len__"):
        # Vt arrays print as [..], Gf vectors as (..)
        opening, closing = "[]" if type(value).__name__.endswith("Array") else "()"
        shown = opening + ", ".join(show_authored(v) for v in list(value)[:4])
        shown += (", ..." if len(value) > 4 else "") + closing
    else:
        shown = str(value)
    return shown if len(shown) <= 60 else shown[:57] + "..."


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def kind_problem(value, expected: Sdf.ValueTypeName | None) -> str | None:
    """Why a Python ``value`` cannot be authored as ``expected`` without a silent coercion
    (``bool("off")`` is True, ``int(32.7)`` is 32), or None."""
    kind = str(expected) if expected is not None else None
    if kind == "bool":
        ok, what = isinstance(value, bool), "True or False"
    elif kind == "int":
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
        what = "a whole number"
    elif kind == "float":
        ok, what = _is_number(value), "a number"
    elif kind == "color3f":
        ok = (
            not isinstance(value, str)
            and hasattr(value, "__len__")
            and len(value) == 3
            and all(_is_number(c) for c in value)
        )
        what = "three numbers (linear R, G, B)"
    elif kind == "token":
        ok, what = isinstance(value, str), "a string"
    elif kind == "asset":
        ok, what = isinstance(value, (str, os.PathLike, Sdf.AssetPath)), "a path"
    else:
        return None
    return None if ok else f"must be {what} ({kind} in the schema), not {type(value).__name__}"
