"""How a look field is checked: ranges, windows, colours, nested parts; the base of every part
(:class:`_LookPart`: validation, ``replace``, ``as_dict``, ``from_dict``, ``digest``)."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field

from usdwear.errors import UsageInputError

#: dirt levels from heavy use to low use (the per-level fields of DirtLook and GrimeLook)
DIRT_LEVELS = ("stain", "film", "deposit")
#: the grime layer that is not a dirt level
DUST = "dust"


# --- field rules ------------------------------------------------------------------------------


class _Real:
    """A finite float in ``[low, high]`` (ends excluded where ``open_low``/``open_high``)."""

    def __init__(self, low=-math.inf, high=math.inf, *, open_low=False, open_high=False):
        self.low, self.high = low, high
        self.open_low, self.open_high = open_low, open_high
        left = "(" if open_low else "["
        right = ")" if open_high else "]"
        if math.isinf(high):
            self.requirement = f"must be a number {'>' if open_low else '>='} {low:g}"
        else:
            self.requirement = f"must be a number in {left}{low:g}, {high:g}{right}"

    def accepts(self, value) -> bool:
        if self.open_low and value <= self.low or value < self.low:
            return False
        return not (self.open_high and value >= self.high or value > self.high)

    def normalise(self, name: str, value) -> float:
        if isinstance(value, (bool, str, bytes)):  # "0.3" is text, not a number
            raise UsageInputError(name, value, self.requirement)
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise UsageInputError(name, value, self.requirement) from None
        if not math.isfinite(number) or not self.accepts(number):
            raise UsageInputError(name, value, self.requirement)
        return number


class _Count:
    """A whole number in ``[low, high]``."""

    def __init__(self, low: int = 1, high: int = 64):
        self.low, self.high = low, high
        self.requirement = f"must be an integer in [{low}, {high}]"

    def normalise(self, name: str, value) -> int:
        if isinstance(value, bool):
            raise UsageInputError(name, value, self.requirement)
        try:
            whole = int(value)
        except (TypeError, ValueError, OverflowError):
            raise UsageInputError(name, value, self.requirement) from None
        if whole != value or not self.low <= whole <= self.high:
            raise UsageInputError(name, value, self.requirement)
        return whole


class _Numbers:
    """A tuple of ``length`` floats each within ``item``; ``ordered``: strictly increasing."""

    def __init__(self, length: int, item: _Real, *, ordered: bool = False):
        self.length, self.item, self.ordered = length, item, ordered
        bounded = math.isfinite(item.low) or math.isfinite(item.high)
        each = f", each {item.requirement.replace('must be a number ', '')}" if bounded else ""
        shape = "(low, high) with low < high" if ordered else f"{length} numbers"
        self.requirement = f"must be {shape}{each}"

    def normalise(self, name: str, value) -> tuple[float, ...]:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise UsageInputError(name, value, self.requirement)
        if len(value) != self.length:
            raise UsageInputError(name, value, self.requirement)
        try:
            numbers = tuple(self.item.normalise(name, v) for v in value)
        except UsageInputError:
            raise UsageInputError(name, value, self.requirement) from None
        if self.ordered and not all(a < b for a, b in zip(numbers, numbers[1:], strict=False)):
            raise UsageInputError(name, value, self.requirement)
        return numbers


class _Nested:
    """A part of the look: an instance of ``cls``, or a mapping merged into ``default()``."""

    def __init__(self, cls: type, default):
        self.cls, self.default = cls, default
        self.requirement = f"must be a {cls.__name__} or a mapping of its fields"

    def normalise(self, name: str, value):
        if isinstance(value, self.cls):
            return value
        if isinstance(value, Mapping):
            return _prefixed(name, lambda: self.default().replace(**value))
        raise UsageInputError(name, value, self.requirement)


def _prefixed(name: str, make):
    """``make()``, an error of the part it builds renamed from ``Part.field`` to
    ``name.field`` (so a nested replace names the whole path)."""
    try:
        return make()
    except UsageInputError as error:
        inner = error.argument.split(".", 1)[-1]
        raise UsageInputError(f"{name}.{inner}", error.value, error.requirement) from None


_ANY = _Real()
_AMOUNT = _Real(0.0, 1.0)
_UP = _Real(-1.0, 1.0)


def _field(default, rule):
    """A checked field; ``default`` MISSING makes it required."""
    return field(default=default, metadata={"rule": rule})


def _amount(default: float = MISSING):
    """A float in [0, 1]."""
    return _field(default, _AMOUNT)


#: the largest size, depth or gain a look may give, and the smallest size (metres: a micron):
#: beyond them the maths overflows float32 (1e308, 1e-300 end in NaN texels), and no wear is
#: that large or that fine
LOOK_MAX = 1e4
LOOK_MIN_SIZE = 1e-6


def _positive(default: float = MISSING):
    """A float in [1e-6, 1e4] (a size)."""
    return _field(default, _Real(LOOK_MIN_SIZE, LOOK_MAX))


def _non_negative(default: float = MISSING):
    """A float in [0, 1e4] (a depth, a gain)."""
    return _field(default, _Real(0.0, LOOK_MAX))


def _window(low: float, high: float, within: _Real = _ANY):
    """``(low, high)`` with ``low < high``, both within ``within``."""
    return _field((low, high), _Numbers(2, within, ordered=True))


def _weights(*weights: float):
    """A mix: one amount per input."""
    return _field(tuple(weights), _Numbers(len(weights), _AMOUNT))


def _color(*rgb: float):
    """Linear Rec.709 albedo, 3 floats in [0, 1] (no default: required)."""
    return _field(tuple(rgb) if rgb else MISSING, _Numbers(3, _AMOUNT))


def _count(default: int):
    return _field(default, _Count(1))


def _part(cls: type, **defaults):
    """A nested part; ``defaults`` are this field's own defaults of ``cls``."""
    make = functools.partial(cls, **defaults) if defaults else cls
    return field(default_factory=make, metadata={"rule": _Nested(cls, make)})


@dataclass(frozen=True)
class _LookPart:
    """Shared behaviour of every part: checked fields, replace, as_dict, digest."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            name = f"{type(self).__name__}.{f.name}"
            object.__setattr__(
                self, f.name, f.metadata["rule"].normalise(name, getattr(self, f.name))
            )
        self._check_together()

    def _check_together(self) -> None:
        """Checks that need several fields (none by default)."""

    def replace(self, **changes):
        """A copy with ``changes``; a mapping for a nested part merges into that part."""
        rules = {f.name: f.metadata["rule"] for f in dataclasses.fields(self)}
        resolved = {}
        for name, value in changes.items():
            path = f"{type(self).__name__}.{name}"
            if name not in rules:
                raise UsageInputError(path, value, f"not a field; valid: {sorted(rules)}")
            rule = rules[name]
            if isinstance(rule, _Nested) and isinstance(value, Mapping):
                current = getattr(self, name)
                value = _prefixed(path, functools.partial(current.replace, **value))
            resolved[name] = value
        return dataclasses.replace(self, **resolved)

    def as_dict(self) -> dict:
        """Nested ``{field: value}`` of plain floats, ints and tuples (JSON-able)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping):
        """The part from :meth:`as_dict` output (or its JSON): missing fields keep their
        defaults, lists become tuples."""
        names = [f.name for f in dataclasses.fields(cls)]
        for name in values:
            if name not in names:
                raise UsageInputError(
                    f"{cls.__name__}.{name}", values[name], f"not a field; valid: {names}"
                )
        for f in dataclasses.fields(cls):
            if f.default is MISSING and f.default_factory is MISSING and f.name not in values:
                raise UsageInputError(f"{cls.__name__}.{f.name}", None, "is required")
        return cls(**values)

    def digest(self) -> str:
        """sha256 hex of the canonical JSON of :meth:`as_dict` (keys sorted); computed once per
        distinct look (every (mesh, story) record asks for it)."""
        return _digest(self)


@functools.lru_cache(maxsize=64)
def _digest(part: _LookPart) -> str:
    """sha256 hex of a frozen, hashable look part's canonical JSON."""
    text = json.dumps(part.as_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
