"""Which meshes of a wear root are wear targets: the rule ``process``, ``validate`` and
``info`` share for whole scenes as wear roots.

A wear root at the top of a scene holds meshes that are not meant to carry wear: a ground
grid whose UVs tile a texture over [-1, 1], light backplanes with no UVs at all. It is a
*helper mesh*, skipped with a named warning (``WearMeshSkipped``) instead of getting wear,
when all of these hold:

- extraction refused it for its UVs alone (``GeometryError.unusable_uvs``): no UV set
  (``WearMissingUVs``), UVs that cover no area (``WearZeroUVArea``), or finite UVs that tile
  (``WearUVOutOfRange`` with negative values or triangles across tile borders; a UDIM layout
  is read tile by tile, and non-finite UVs stay errors: broken data);
- nobody targeted it: it is not the wear root itself, carries no WearAPI of its own, is not
  named by ``process --only``, and no ``wear:autoUV = false`` is authored on it or an ancestor;
- the root keeps some other mesh: when every mesh of a root would be skipped, they are the
  target after all.

A targeted mesh with unusable UVs gets automatic UVs while ``wear:autoUV`` is on (the
default: :mod:`usdwear.pipeline.auto_uv`); with ``wear:autoUV = false`` its error stands. So
a whole scene as a wear root still skips its ground grid and backplanes, while a mesh the
artist pointed wear at is unwrapped.

Guide, proxy and invisible meshes are never wear meshes at all
(:func:`usdwear.schema.settings.wear_meshes`).
"""

from __future__ import annotations

from pxr import Usd

from usdwear.schema import settings

#: the code of the warning a skipped helper mesh gets (validate reports it by this name)
SKIPPED_CODE = "WearMeshSkipped"

_REASONS = {
    "WearMissingUVs": "it has no UV set, so it cannot carry a wear texture",
    "WearZeroUVArea": "its UVs cover no area, so no texel maps onto it",
    "WearUVOutOfRange": "its UVs tile outside the 0-1 square (a repeating texture's layout, "
    "not a texture atlas)",
}


#: authored false on a mesh or above it: its unusable UVs stay errors (see the module doc)
AUTO_UV_ATTRIBUTE = "wear:autoUV"


def auto_uv_setting(prim: Usd.Prim) -> bool:
    """``wear:autoUV`` of a mesh: its own or its nearest ancestor's authored value, else the
    schema's default (True)."""
    auto_uv = settings.nearest_authored(prim, AUTO_UV_ATTRIBUTE)
    return True if auto_uv is None else bool(auto_uv.Get())


def targeted(prim: Usd.Prim, root: Usd.Prim, only=None) -> bool:
    """True when the user pointed wear at this very mesh: it is the wear root, carries
    WearAPI itself, or ``only`` (``process --only``) names it; or asked for UV errors with
    ``wear:autoUV = false``."""
    path = str(prim.GetPath())
    named = {str(p).rstrip("/") for p in only or ()}
    if prim.GetPath() == root.GetPath() or settings.has_wear_api(prim) or path in named:
        return True
    return not auto_uv_setting(prim)


def helper_meshes(root: Usd.Prim, mesh_paths, failures: dict, only=None) -> dict[str, str]:
    """mesh path -> why it is skipped, for the helper meshes among ``mesh_paths`` (a root's
    selected wear meshes); ``failures``: mesh path -> the error extracting it raised."""
    stage = root.GetStage()
    mesh_paths = list(mesh_paths)
    helpers = {}
    for path in mesh_paths:
        error = failures.get(path)
        if error is None or not getattr(error, "unusable_uvs", False):
            continue
        if targeted(stage.GetPrimAtPath(path), root, only):
            continue
        helpers[path] = _REASONS.get(error.code, "its UVs cannot address a wear texture")
    if len(helpers) == len(mesh_paths):
        return {}  # nothing would be left: these meshes are what wear was applied to
    return helpers


def skipped_message(path: str, reason: str) -> str:
    """The one-line warning of a skipped helper mesh."""
    return (
        f"<{path}> {SKIPPED_CODE}: {reason}: skipped as a helper mesh of the scene (to wear "
        "it, lay its UVs out in the 0-1 square or in UDIM tiles, or target it: WearAPI on the "
        "mesh or --only naming it gives it automatic UVs; wear:autoUV = false on it makes "
        "this an error)"
    )
