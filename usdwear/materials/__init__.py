"""Procedural, seam-free materials evaluated on object-space position: under-materials (cement,
wood), paint, three dirt levels and dust. Each returns a :class:`MaterialSample`."""

from __future__ import annotations

from usdwear.materials.cement import cement
from usdwear.materials.dirt import DIRT_LEVELS, dirt, dust
from usdwear.materials.paint import paint
from usdwear.materials.sample import ALBEDO_RANGE, MaterialSample
from usdwear.materials.wood import wood

#: under-material token (``wear:underMaterial``) -> function(position, *, pattern_scale, seed,
#: texel_size, look, workers); its look is ``Look.materials.under(token)`` (wood also takes
#: ``grain_axis``)
UNDER_MATERIALS = {"cement": cement, "wood": wood}

__all__ = [
    "ALBEDO_RANGE",
    "DIRT_LEVELS",
    "UNDER_MATERIALS",
    "MaterialSample",
    "cement",
    "dirt",
    "dust",
    "paint",
    "wood",
]
