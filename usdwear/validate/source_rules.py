"""Rules on the asset's own material where it wears (``wear:finish`` / ``wear:underMaterial =
bound``): the two roles can be told apart, and usdwear can read the material it would use.

The read is ``usdwear.source.read_source_look`` itself, on a texel lookup of the mesh at
:data:`CHECK_RESOLUTION` (no rays are cast: the read needs only which triangle and where each
texel lies), so every warning ``process`` would log is reported here with the same words.
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np

from usdwear.arrays.udim import layout_tiles
from usdwear.bake.lookup import lookup_only_maps
from usdwear.errors import GeometryError, SettingError
from usdwear.output import contract
from usdwear.pipeline.bound import PURPOSE, read_looks
from usdwear.schema.finish import BoundTwiceError, bound_materials
from usdwear.source import texture_uv_sets
from usdwear.source.images import values_unused
from usdwear.usd.geometry import extract_mesh
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import ERROR, INFO, WARNING, Rule

#: texels per side of the lookup the material is read on (what is read does not depend on it)
CHECK_RESOLUTION = 32


def _bound_meshes(facts: StageFacts):
    """``(wear root, mesh prim, BoundMaterials)`` of every wear mesh with a bound role;
    settings that cannot be read are other rules' findings."""
    for root in facts.wear_roots():
        for mesh in facts.meshes(root):
            try:
                bound = bound_materials(mesh, facts.settings(mesh))
            except SettingError:
                continue
            if bound.any:
                yield root, mesh, bound


def _check_bound_twice(facts: StageFacts):
    seen = set()
    for root in facts.wear_roots():
        for prim in [root, *facts.meshes(root)]:
            try:
                bound_materials(prim, facts.settings(prim))
            except BoundTwiceError as error:
                if str(error) not in seen:
                    seen.add(str(error))
                    yield prim.GetPath(), str(error).partition("> ")[2]
            except SettingError:
                continue


def _check_unreadable(facts: StageFacts):
    for root, mesh, bound in _bound_meshes(facts):
        uv_set = facts.settings(mesh).uv_set
        # the read does not depend on the wearStory variant a pass selects, nor on the
        # overlay (usdwear's own materials are passed over): once per run of both stages
        key = ("source read", str(mesh.GetPath()), uv_set, bound, str(root.GetPath()))
        yield from facts.across_stages(
            key, functools.partial(_unreadable_list, facts, root, mesh, bound, uv_set)
        )


def _unreadable_list(facts: StageFacts, root, mesh, bound, uv_set: str) -> list:
    return list(_unreadable(facts, root, mesh, bound, uv_set))


def _lookup(facts: StageFacts, geometry, tile):
    """:func:`lookup_only_maps` at :data:`CHECK_RESOLUTION`, once per UV layout in the run
    (the copies of an asset a layout places share theirs: the lookup reads only the UVs, the
    triangle count and the metres per unit). A layout it refuses raises its GeometryError
    (which names the mesh), never kept."""
    uvs = np.ascontiguousarray(geometry.uvs)
    digest = hashlib.sha256(f"{uvs.dtype.str}{uvs.shape}".encode() + uvs.tobytes()).hexdigest()
    key = ("check lookup", digest, geometry.triangle_count, tile, float(geometry.meters_per_unit))
    if key in facts.across_stages("check lookups", dict):
        return facts.across_stages("check lookups", dict)[key]
    maps = lookup_only_maps(geometry, CHECK_RESOLUTION, tile=tile)
    facts.across_stages("check lookups", dict)[key] = maps
    return maps


def _unreadable(facts: StageFacts, root, mesh, bound, uv_set: str):
    """(mesh path, message) of every warning the read of ``mesh``'s bound roles gives."""
    try:
        geometry = extract_mesh(mesh, uv_set=uv_set, smooth_normals=False)
    except GeometryError:
        return  # the geometry rules report it
    told = set()
    # a UDIM layout is read one tile at a time, as process reads it
    for tile in layout_tiles(geometry.uvs) or (None,):
        try:
            maps = _lookup(facts, geometry, tile)
        except GeometryError:
            break  # a layout process cannot bake: the geometry rules report it
        with values_unused():  # only the read's messages are wanted, never its pixels
            looks = read_looks(mesh, geometry, maps, bound, str(root.GetPath()))
        for role, look in looks.items():
            what = "wear:finish" if role == "finish" else "wear:underMaterial"
            for message in look.warnings:
                if (what, message) not in told:
                    told.add((what, message))
                    yield mesh.GetPath(), f"{what} = bound: {message}"


def _check_other_uv_sets(facts: StageFacts):
    for root, mesh, bound in _bound_meshes(facts):
        uv_set = facts.settings(mesh).uv_set
        roles = [("wear:finish", bound.finish, bound.finish_material)]
        roles.append(("wear:underMaterial", bound.under, bound.under_material))
        for what, used, named in roles:
            if not used:
                continue
            ignore = contract.materials_scope(str(root.GetPath()))
            read = texture_uv_sets(
                mesh, purpose=PURPOSE, material=named, ignore=ignore, wear_uv_set=uv_set
            )
            for material, names in read.items():
                others = [n for n in names if n != uv_set]
                if others:
                    yield (
                        mesh.GetPath(),
                        f"{what} = bound: {material} reads textures through UV set(s) "
                        f"{', '.join(others)}, not wear:uvSet {uv_set!r}: they are resampled "
                        "into the wear UV set (supported; filtered through each texel's "
                        "footprint in that set)",
                    )


def _check_named_material(facts: StageFacts):
    for _root, mesh, bound in _bound_meshes(facts):
        for path in (bound.finish_material, bound.under_material):
            if path is None:
                continue
            prim = mesh.GetStage().GetPrimAtPath(path)
            if not prim or prim.GetTypeName() != "Material":
                yield (
                    mesh.GetPath(),
                    (
                        f"names {path} as its wear material, which is no Material prim on the "
                        "stage; its faces read UsdPreviewSurface defaults. Fix: target a Material"
                    ),
                )


RULES = [
    Rule(
        "WearBoundTwice",
        ERROR,
        "wear:finish = bound and wear:underMaterial = bound read the same material (no "
        "wear:finish:material or wear:underMaterial:material tells them apart): worn finish "
        "would reveal itself. process stops on it. Fix: name one with usdwear apply "
        "--finish-material / --under-material-material, or set one to paint / cement / wood.",
        _check_bound_twice,
    ),
    Rule(
        "WearBoundMaterialUnreadable",
        WARNING,
        "usdwear cannot read part of a material it wears (wear:finish or wear:underMaterial = "
        "bound): an unsupported shader node or surface, a texture or .mtlx file that does "
        "not resolve or decode, a primvar the reader names that the mesh lacks, faces with "
        "no material. process goes ahead with the fallback named in the message (the "
        "material's constant value, else the shader's default), so the wear shows another "
        "look there than the asset. Fix: the file or node named, or bake that input to a "
        "texture usdwear reads.",
        _check_unreadable,
    ),
    Rule(
        "WearBoundTextureUVSet",
        INFO,
        "A material usdwear wears (wear:finish or wear:underMaterial = bound) reads its "
        "textures through another UV set than wear:uvSet (a packed texture on st1, a decal "
        "set): process resamples them into the wear UV set, each wear texel reading its "
        "footprint in that set. A note, not a problem.",
        _check_other_uv_sets,
    ),
    Rule(
        "WearBoundMaterialMissing",
        WARNING,
        "wear:finish:material or wear:underMaterial:material targets a prim that is no "
        "Material on the stage. process goes ahead with UsdPreviewSurface defaults for "
        "every face. Fix: target a Material prim.",
        _check_named_material,
    ),
]
