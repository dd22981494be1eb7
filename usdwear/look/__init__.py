"""The look as data: every tunable of the wear filters and the procedural materials.

One frozen :class:`Look` gathers the parts below; each part is a frozen dataclass whose fields
say unit and meaning (thesis sections as in the filters that read them). The defaults are the
look of the thesis reproduction (:data:`DEFAULT_LOOK`). A look is hashable, compares by value,
and is JSON-able: :meth:`Look.as_dict` gives nested plain values, :meth:`Look.from_dict` reads
them back (missing fields keep their defaults), and :meth:`Look.digest` is the sha256 of its
canonical JSON, which is what enters the pattern cache keys (so patterns made with another look
are never reused, without version numbers bumped by hand).

``look.replace(dirt={"stain": {"amount": 0.6}})`` changes nested fields (a mapping merges into
the part it names; a part object replaces it). Invalid values raise
:class:`usdwear.errors.UsageInputError` naming the field (``DirtLevelLook.amount``, or the path
from the part ``replace`` was called on: ``Look.dirt.stain.amount``).

Parts: :class:`SurfaceLook` (how the baked maps read), :class:`UsageLook` (slope blur of the
usage map), :class:`EdgeWearLook` (with :class:`HighWearLook`, :class:`LowWearLook`),
:class:`WalkLook`, :class:`StairsLook`, :class:`DirtLook` (with one :class:`DirtLevelLook` per
level), :class:`DustLook`, :class:`ScratchLook`, :class:`LayerLook` and :class:`MaterialsLook`
(:class:`CementLook`, :class:`WoodLook`, :class:`PaintLook`, :class:`GrimeLook` with
:class:`GrimeLayerLook`).

Fractions "of pattern_scale" are multiplied by ``wear:patternScale`` (metres); "amounts" and
histogram-scan settings are in [0, 1]; windows are ``(low, high)`` with ``low < high``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from usdwear.look.dirt import DirtLevelLook, DirtLook
from usdwear.look.dust import DustLook
from usdwear.look.edge import EdgeWearLook, HighWearLook, LowWearLook
from usdwear.look.layering import LayerLook
from usdwear.look.materials import (
    CementLook,
    GrimeLayerLook,
    GrimeLook,
    MaterialsLook,
    PaintLook,
    WoodLook,
)
from usdwear.look.rules import DIRT_LEVELS, DUST, _LookPart, _Nested, _part
from usdwear.look.scratches import ScratchLook
from usdwear.look.surface import SurfaceLook, UsageLook
from usdwear.look.walk import StairsLook, WalkLook


@dataclass(frozen=True)
class Look(_LookPart):
    """Every tunable of the wear filters and the materials (see the module doc)."""

    surface: SurfaceLook = _part(SurfaceLook)
    usage: UsageLook = _part(UsageLook)
    edge_wear: EdgeWearLook = _part(EdgeWearLook)
    walk: WalkLook = _part(WalkLook)
    stairs: StairsLook = _part(StairsLook)
    dirt: DirtLook = _part(DirtLook)
    dust: DustLook = _part(DustLook)
    scratches: ScratchLook = _part(ScratchLook)
    layer: LayerLook = _part(LayerLook)
    materials: MaterialsLook = _part(MaterialsLook)


def part_types(root: type = Look) -> tuple[type, ...]:
    """Every part class in the tree of ``root`` (``root`` first), each once."""
    found = [root]
    for f in dataclasses.fields(root):
        rule = f.metadata["rule"]
        if isinstance(rule, _Nested):
            found += [cls for cls in part_types(rule.cls) if cls not in found]
    return tuple(found)


#: the thesis reproduction's look
DEFAULT_LOOK = Look()

__all__ = [
    "CementLook",
    "DEFAULT_LOOK",
    "DIRT_LEVELS",
    "DUST",
    "DirtLevelLook",
    "DirtLook",
    "DustLook",
    "EdgeWearLook",
    "GrimeLayerLook",
    "GrimeLook",
    "HighWearLook",
    "LayerLook",
    "Look",
    "LowWearLook",
    "MaterialsLook",
    "PaintLook",
    "ScratchLook",
    "StairsLook",
    "SurfaceLook",
    "UsageLook",
    "WalkLook",
    "WoodLook",
    "part_types",
]
