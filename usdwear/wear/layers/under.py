"""The under-material (thesis 3.1): what the paint covers and worn paint reveals — cement or
wood (``wear:underMaterial``), or the asset's own material (``bound``, :mod:`.bound`). Look
fields: ``look.materials.cement`` / ``look.materials.wood`` (:mod:`usdwear.look.materials`),
the lip in ``look.layer.chip_rim``.

- *patterns*: the material on every texel (colour, roughness, height in metres,
  :mod:`usdwear.materials`); its relief shapes the edge wear (box C) and the coat's height.
- *masks*: none of its own: it shows where the edge wear (:mod:`.edge`) wears the coat through.
- *layer* (``exposed``): the exposed under-surface where the coat is worn through — colour,
  roughness and height blended in by the edge wear; the chipped coat lifts into a lip along
  the edge of the worn patch; the asset's own normal, metallic and opacity likewise.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import ops
from usdwear.materials import UNDER_MATERIALS, MaterialSample
from usdwear.materials.wood import grain_stretch
from usdwear.wear.layers.base import FLAT, StoryRows, Surface, blend
from usdwear.wear.parameters import WearParameters
from usdwear.wear.texels import NoiseTexels


def material_options(params: WearParameters, texel_size: float) -> dict:
    """Keyword options of the under-material's function (:data:`UNDER_MATERIALS`)."""
    options = {
        "pattern_scale": float(params.pattern_scale),
        "seed": int(params.seed),
        "texel_size": texel_size,
        "look": params.look.materials.under(params.under_material),
    }
    if params.under_material == "wood":
        options["grain_axis"] = params.grain_axis
    return options


def low_wear_stretch(params: WearParameters) -> tuple[float, float, float]:
    """How the low-use edge-wear grunge is stretched: along the grain on wood (4.1 box D)."""
    if params.under_material == "wood":
        return grain_stretch(params.grain_axis, params.look.edge_wear.low.grain_stretch)
    return (1.0, 1.0, 1.0)


def patterns(texels: NoiseTexels, params: WearParameters, options: dict) -> MaterialSample:
    """The under-material on one row block's texels (``options``: :func:`material_options`)."""
    return texels.material(UNDER_MATERIALS[params.under_material], **options)


def layer(surface: Surface, story: StoryRows) -> None:
    """``exposed``: the under-surface where the coat is worn through, and the coat's lip."""
    wear = story.masks.edge_wear
    under = story.under
    bound = story.bound
    if surface.artist_normal is not None:
        below = bound.under.normal_rows(story.rows) if bound.under is not None else None
        blend(surface.artist_normal, FLAT if below is None else below, wear)
    for name, channel, own in (
        ("metallic", surface.metallic, 0.0),
        ("opacity", surface.opacity, 1.0),
    ):
        if channel is not None:
            if bound.under is not None:
                below = bound.under.channel_rows(name, story.rows, own)
            else:
                below = np.float32(own)
            blend(channel, np.broadcast_to(below, channel.shape), wear)
    paint = story.look.materials.paint
    if bound is None or bound.finish is None:
        # the procedural coat wears through its primer first: a pale ring round the patch
        primer = ops.smoothstep(wear, *paint.primer_edge)
        blend(surface.base_color, np.asarray(paint.primer_color, np.float32), primer)
        blend(surface.roughness, np.float32(paint.primer_roughness), primer)
        del primer
        exposed = ops.smoothstep(wear, *paint.exposed_edge)
    else:
        exposed = wear  # the asset's own finish: what lies under it is not known
    blend(surface.base_color, under.base_color, exposed)
    blend(surface.roughness, under.roughness, exposed)
    del exposed
    blend(surface.height, under.height, wear)
    # a chipped coat lifts into a lip along the edge of the worn patch (a rim in close-up)
    rim = wear * (np.float32(1.0) - wear)
    rim *= np.float32(4.0 * story.look.layer.chip_rim)
    surface.height[...] += rim
