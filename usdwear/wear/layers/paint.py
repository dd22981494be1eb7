"""The finish (thesis 3.1): the paint coat usdwear makes (``wear:paintColor``), or the asset's own
material (``wear:finish = bound``, :mod:`.bound`). Look fields: ``look.materials.paint``
(:mod:`usdwear.look.materials`).

- *patterns*: the coat on every texel, over the under-material: its colour variation, orange
  peel and roller marks, a roughness that follows the mean of the under-material's, and a
  height of the under-material's relief (softened through the coat) plus its thickness;
- *masks*: none (the edge wear says where it is gone);
- *layer* (``paint``): the first layer over the under-material: the coat as it is, the asset's
  own normal, metallic and opacity where the finish is bound.
"""

from __future__ import annotations

import numpy as np

from usdwear.materials import MaterialSample, paint
from usdwear.wear.layers.base import FLAT, StoryRows, Surface
from usdwear.wear.parameters import WearParameters


def patterns(
    under: MaterialSample, position: np.ndarray, params: WearParameters, *, mean_under: float
) -> MaterialSample:
    """The coat over rows of the under-material (``under``: their roughness and height;
    ``position``: the same rows' object-space metres; ``mean_under``: the mean roughness of
    the whole under-material map)."""
    return paint(
        under,
        params.paint_color,
        position,
        pattern_scale=float(params.pattern_scale),
        seed=int(params.seed),
        mean_under_roughness=mean_under,
        look=params.look.materials.paint,
    )


def layer(surface: Surface, story: StoryRows) -> None:
    """``paint``: the coat (or the asset's finish) as the surface's first values."""
    bound = story.bound
    finish = bound.finish if bound is not None else None
    if surface.artist_normal is not None:
        top = finish.normal_rows(story.rows) if finish is not None else None
        surface.artist_normal[...] = FLAT if top is None else top
    for name, channel, own in (
        ("metallic", surface.metallic, 0.0),
        ("opacity", surface.opacity, 1.0),
    ):
        if channel is not None:
            channel[...] = finish.channel_rows(name, story.rows, own) if finish is not None else own
    surface.base_color[...] = story.coat.base_color
    surface.roughness[...] = story.coat.roughness
    surface.height[...] = story.coat.height
