"""Surface shaders to the channels of a :class:`~usdwear.source.look.SourceLook`.

Channels read from each surface (base colour, roughness, metallic, normal, opacity):

* ``UsdPreviewSurface``: diffuseColor, roughness, metallic, normal, opacity.
* ``ND_standard_surface_surfaceshader``: base_color × base, specular_roughness, metalness,
  normal, opacity (mean of its three channels).
* ``ND_open_pbr_surface_surfaceshader``: base_color × base_weight, specular_roughness,
  base_metalness, geometry_normal, geometry_opacity.

Occlusion comes only from UsdPreviewSurface's ``occlusion`` (when connected or authored).
A normal is read only when its input is connected; UsdPreviewSurface's is taken as given (a
tangent-space vector in [-1, 1] after the texture's scale/bias; a texture with neither scale
nor bias whose values all lie in [0, 1] is decoded as ``2·v − 1`` with a warning), a
MaterialX normal through
``ND_normalmap`` (anything else connected there is decoded as ``2·v − 1`` with a warning).
``useSpecularWorkflow = 1`` has no metallic: metallic is 0 and a warning says so. Any other
surface shader gives a warning and UsdPreviewSurface's documented defaults.
"""

from __future__ import annotations

import numpy as np

from usdwear.source.evaluate import Evaluator, fit, normalise
from usdwear.source.graph import Link, Node, default_value

PREVIEW_SURFACE = "UsdPreviewSurface"
STANDARD_SURFACE = "ND_standard_surface_surfaceshader"
OPEN_PBR_SURFACE = "ND_open_pbr_surface_surfaceshader"
#: (base colour, its weight, roughness, metallic, normal, opacity) inputs of each surface
SURFACE_INPUTS = {
    PREVIEW_SURFACE: ("diffuseColor", None, "roughness", "metallic", "normal", "opacity"),
    STANDARD_SURFACE: (
        "base_color",
        "base",
        "specular_roughness",
        "metalness",
        "normal",
        "opacity",
    ),
    OPEN_PBR_SURFACE: (
        "base_color",
        "base_weight",
        "specular_roughness",
        "base_metalness",
        "geometry_normal",
        "geometry_opacity",
    ),
}


def preview_defaults() -> dict:
    """UsdPreviewSurface's documented defaults (from Sdr) as (1, C) arrays."""
    return {
        "base_color": fit(default_value(PREVIEW_SURFACE, "diffuseColor"), 3),
        "roughness": fit(default_value(PREVIEW_SURFACE, "roughness"), 1),
        "metallic": fit(default_value(PREVIEW_SURFACE, "metallic"), 1),
        "opacity": fit(default_value(PREVIEW_SURFACE, "opacity"), 1),
        "normal": None,
        "occlusion": None,
    }


def surface_channels(evaluator: Evaluator, surface: Node | None) -> dict:
    """(k or 1, C) arrays ``base_color`` (3), ``roughness``, ``metallic``, ``opacity`` (1),
    and ``normal`` (k, 3) / ``occlusion`` (k, 1) or None."""
    channels = preview_defaults()
    if surface is None:
        return channels
    names = SURFACE_INPUTS.get(surface.node_id)
    if names is None:
        evaluator.warn(
            f"{surface.label} surface {surface.node_id!r} is not supported; using "
            "UsdPreviewSurface defaults"
        )
        return channels
    colour, weight, roughness, metallic, normal, opacity = names
    channels["base_color"] = evaluator.value(surface, colour, 3)
    if weight is not None:
        channels["base_color"] = channels["base_color"] * evaluator.value(surface, weight, 1)
    channels["roughness"] = evaluator.value(surface, roughness, 1)
    channels["metallic"] = evaluator.value(surface, metallic, 1)
    if surface.node_id == STANDARD_SURFACE:  # opacity is a colour there
        channels["opacity"] = evaluator.value(surface, opacity, 3).mean(axis=1, keepdims=True)
    else:
        channels["opacity"] = evaluator.value(surface, opacity, 1)
    if surface.node_id == PREVIEW_SURFACE:
        if float(evaluator.constant(surface, "useSpecularWorkflow", 1)[0, 0]) >= 0.5:
            evaluator.warn(
                f"{surface.label} useSpecularWorkflow = 1: specularColor is not read; "
                "metallic taken as 0"
            )
            channels["metallic"] = np.zeros((1, 1))
        occlusion = surface.inputs.get("occlusion")
        if occlusion is not None:
            channels["occlusion"] = evaluator.value(surface, "occlusion", 1)
    channels["normal"] = _normal(evaluator, surface, normal)
    return channels


def _normal(evaluator: Evaluator, surface: Node, name: str):
    entry = surface.inputs.get(name)
    if not isinstance(entry, Link):
        return None
    value = evaluator.value(surface, name, 3)
    source = entry.node
    encoded = (
        source.node_id == "UsdUVTexture"
        and source.authored("scale") is None
        and source.authored("bias") is None
        and value.shape[0] > 1
        and float(value.min()) >= 0.0
    )
    if encoded:
        # stored 0.5·n + 0.5 read without scale 2 / bias -1 (NormalMapTextureValidator's
        # complaint): taken as given, every normal would lean to +x +y; decode it instead
        evaluator.warn(
            f"{surface.label} input {name!r}: {source.label} has no scale (2, 2, 2, 1) / bias "
            "(-1, -1, -1, 0) and reads in [0, 1]; decoded as 2·v − 1"
        )
        value = 2.0 * value - 1.0
    mtlx = surface.node_id != PREVIEW_SURFACE
    if mtlx and not entry.node.node_id.startswith("ND_normalmap"):
        evaluator.warn(
            f"{surface.label} input {name!r} is not read through a normalmap node "
            f"({entry.node.label} {entry.node.node_id}); decoded as tangent space 2·v − 1"
        )
        value = 2.0 * value - 1.0
    return normalise(np.broadcast_to(value, (len(evaluator.rows), 3)).copy())


def not_opaque(surface: Node | None) -> bool:
    """Whether ``surface``'s opacity input is connected (a texture, a node) or a constant
    below 1 (a supported surface only; the others read as UsdPreviewSurface's opaque default)."""
    names = SURFACE_INPUTS.get(surface.node_id) if surface is not None else None
    if names is None:
        return False
    value = surface.inputs.get(names[5])
    if isinstance(value, Link):
        return True
    if value is None:
        return False
    return bool(np.any(np.asarray(value, dtype=np.float64) < 1.0))
