"""The artist's own material, read into a mesh's wear UV space (issue 13, part 2).

Entry points
------------
:func:`read_source_look` ``(mesh_prim, geometry, maps, *, purpose="full") -> SourceLook``
    The bound material(s) of a mesh (per GeomSubset of family ``materialBind`` too) at every
    wear texel: base colour (scene-linear Rec.709), roughness, metallic, tangent-space normal,
    occlusion, opacity, and named warnings for everything that could not be read.
:func:`source_inputs_digest` ``(mesh_prim, *, purpose="full") -> str``
    sha256 of everything that read depends on besides the geometry and the bake (network
    values, texture and ``.mtlx`` file contents, primvars read): for cache keys and inputs
    records. :func:`source_inputs` gives it with whether a material read is not opaque.

What is read
------------
* **UsdPreviewSurface** networks (``outputs:surface``): constants, ``UsdUVTexture``
  (``sourceColorSpace``, wraps, scale/bias, fallback, channels), ``UsdTransform2d``,
  ``UsdPrimvarReader_float2`` naming the texture's own UV set (sampled at that set's UVs of
  each wear texel), ``UsdPrimvarReader_*`` of ``displayColor`` or any primvar, any
  interpolation (:mod:`usdwear.source.evaluate`).
* **MaterialX** inline as USD shaders (``outputs:mtlx:surface``, ``ND_standard_surface``,
  ``ND_open_pbr_surface``, images, ``ND_normalmap``, arithmetic, constants), and ``.mtlx``
  documents a stage references (read with the ``materialx`` package:
  :mod:`usdwear.source.mtlx_document`; usd-core has no usdMtlx plugin). MaterialX colour
  spaces are converted through OpenColorIO (:mod:`usdwear.source.images`).
* Which surface is taken for each material: :mod:`usdwear.source.usd_network`; how each
  surface maps to the channels: :mod:`usdwear.source.surfaces`.

Sampling
--------
Texture lookups are filtered over the footprint of each wear texel (mip pyramid of linear
values, anisotropic trilinear taps: :mod:`usdwear.source.filtering`); footprints come from
the per-triangle Jacobian between the texture's UV set and the wear UV set
(:mod:`usdwear.source.texels`).

Anything unsupported (a node, a surface, a missing or unreadable file, a missing primvar)
gives a warning naming the shader prim path (or the ``.mtlx`` file and node) and the input,
and uses the material's constant value for that input, else the shader's documented default.

This package is pure of the pipeline: it takes a prim, its extracted geometry and its bake,
writes nothing and keeps no state between calls.
"""

from usdwear.source.look import SourceLook
from usdwear.source.read import (
    face_materials,
    read_source_look,
    source_inputs,
    source_inputs_digest,
    texture_uv_sets,
)

__all__ = [
    "SourceLook",
    "face_materials",
    "read_source_look",
    "source_inputs",
    "source_inputs_digest",
    "texture_uv_sets",
]
