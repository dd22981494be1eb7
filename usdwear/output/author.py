"""Authoring the overlay layer, and reading back what an overlay on disk recorded.

The overlay sublayers the source and holds only usdwear's opinions: on every wear root a
``wearStory`` variant set, inside each story variant the materials and the collection bindings
that make them win over the source's own bindings (see USD_NOTES: local opinions beat variant
opinions, a ``strongerThanDescendants`` collection binding inside the variant does not lose).
Authored through a stage on the bare layer (no source composed in): only overs are written.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import NamedTuple

from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdShade, UsdUtils, Vt

from usdwear.output import contract
from usdwear.schema import settings as wear_settings
from usdwear.usd.stage_io import tf_error_reason
from usdwear.version import __version__

log = logging.getLogger(__name__)


class PriorSample(NamedTuple):
    """What an existing overlay's material says about one time sample of an aging story."""

    inputs_hash: str
    textures: dict
    record: str = ""


class PriorRecord(NamedTuple):
    """What an existing overlay's material says about one (mesh, story)."""

    inputs_hash: str
    textures: dict
    uv_set: str
    options: dict
    record: str = ""
    #: UDIM tiles of a tiled material (its textures, every time sample's too, hold <UDIM>),
    #: else ()
    tiles: tuple = ()
    #: time code -> PriorSample where the story ages (None: it does not)
    samples: dict | None = None

    def texture_files(self) -> set[str]:
        """Every texture file the material references, each time sample's included, one per
        tile for a tiled one."""
        files = set(contract.texture_files(self.textures, self.tiles))
        for sample in (self.samples or {}).values():
            files.update(contract.texture_files(sample.textures, self.tiles))
        return files

    def record_for(self, digest: str) -> str | None:
        """The recorded inputs record of the texture set hashed ``digest`` (the default
        time's or a time sample's; ``""`` if not recorded), None if the material has none."""
        for inputs_hash, record in (
            (self.inputs_hash, self.record),
            *((s.inputs_hash, s.record) for s in (self.samples or {}).values()),
        ):
            if inputs_hash == digest:
                return record
        return None


def _prior_samples(data: dict) -> dict | None:
    """time code -> PriorSample of a material's ``customData.usdwear.timeSamples``."""
    recorded = data.get(contract.TIME_SAMPLES_KEY)
    if not recorded:
        return None
    return {
        contract.time_code_of(key): PriorSample(
            str(sample.get("inputsHash", "")),
            dict(sample.get("textures", {})),
            str(sample.get(contract.INPUTS_RECORD_KEY, "")),
        )
        for key, sample in dict(recorded).items()
    }


def overlay_on_disk(overlay: Path) -> tuple[Sdf.Layer | None, str | None]:
    """``(layer, problem)``: the existing overlay read afresh (``FindOrOpen`` could return a
    layer cached by an earlier run in this process), or None and why it cannot be read
    (``problem`` None when there is simply no overlay)."""
    if not Path(overlay).is_file():
        return None, None
    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(overlay))
    except Tf.ErrorException as error:
        return None, tf_error_reason(error)
    except UnicodeDecodeError:
        return None, "bytes USD cannot parse as a layer"
    return (layer, None) if layer is not None else (None, "USD cannot read it")


def recorded_keep_instances(layer: Sdf.Layer | None) -> bool:
    """Whether an existing overlay layer was written with ``keep_instances`` (False if none)."""
    data = dict(layer.customLayerData).get(contract.PROVENANCE_KEY, {}) if layer else {}
    return bool(dict(data).get("keepInstances", False))


def previous_records(layer: Sdf.Layer | None) -> dict[tuple[str, str], PriorRecord]:
    """(mesh path, story) -> PriorRecord of every material an existing overlay layer holds."""
    if layer is None:
        return {}
    records = {}
    pending = list(layer.rootPrims)
    # prim specs only (variants included), in place of Sdf.Layer.Traverse: that also visits
    # every property, connection and field spec, ten times as many on a layout's overlay
    while pending:
        spec = pending.pop()
        if spec.typeName == "Material":
            data = dict(spec.customData).get(contract.PROVENANCE_KEY)
            if data and "inputsHash" in data and "textures" in data:
                reader = spec.nameChildren.get(contract.TEXCOORD_READER)
                varname = reader.attributes.get("inputs:varname") if reader else None
                records[(data["mesh"], data["story"])] = PriorRecord(
                    data["inputsHash"],
                    dict(data["textures"]),
                    str(varname.default) if varname is not None else "",
                    dict(data.get("options", {})),
                    str(data.get(contract.INPUTS_RECORD_KEY, "")),
                    tuple(int(t) for t in data.get(contract.TILES_KEY, ())),
                    _prior_samples(data),
                )
            continue  # a material's children are its shaders
        pending.extend(spec.nameChildren)
        for variant_set in spec.variantSets:
            pending.extend(variant.primSpec for variant in variant_set.variants.values())
    return records


def author_material(
    stage: Usd.Stage,
    material_path: str,
    uv_set: str,
    textures: dict,
    meta: dict,
    exr: bool,
    samples: dict | None = None,
) -> UsdShade.Material:
    """One wear material with two contexts reading the same four (three) texture files
    (``./`` paths) through ``uv_set``: a UsdPreviewSurface (``outputs:surface``, wired by
    :data:`contract.WIRING`) and a MaterialX OpenPBR network (``outputs:mtlx:surface``, wired
    by :data:`contract.MTLX_WIRING`). ``samples`` (time code -> channel -> ``./`` path, for
    an aging story): every ``inputs:file`` also gets those time samples, beside its default
    ``textures``."""
    material = UsdShade.Material.Define(stage, material_path)
    material.GetPrim().SetCustomDataByKey(contract.PROVENANCE_KEY, meta)
    _author_preview_network(stage, material, uv_set, textures, exr)
    _author_mtlx_network(stage, material, uv_set, textures, exr)
    if samples:
        _author_file_samples(stage, material, samples)
    return material


def _author_file_samples(stage: Usd.Stage, material: UsdShade.Material, samples: dict) -> None:
    """``inputs:file`` time samples on every texture shader of both contexts (the same file
    per time code in each, as their defaults are)."""
    wirings = contract.ALL_WIRING
    mtlx = contract.ALL_MTLX_WIRING
    for channel in next(iter(samples.values())):
        for table in (wirings, mtlx):
            if channel not in table:
                continue  # occlusion: the preview context only
            shader = UsdShade.Shader.Get(
                stage, material.GetPath().AppendChild(table[channel].shader)
            )
            file_attr = shader.GetInput("file").GetAttr()
            for time, textures in sorted(samples.items()):
                file_attr.Set(Sdf.AssetPath(textures[channel]), Usd.TimeCode(time))


def _author_preview_network(
    stage: Usd.Stage, material: UsdShade.Material, uv_set: str, textures: dict, exr: bool
) -> None:
    material_path = material.GetPath()
    surface = UsdShade.Shader.Define(stage, material_path.AppendChild(contract.SURFACE_SHADER))
    surface.CreateIdAttr("UsdPreviewSurface")
    if "metallic" not in textures:  # no metallic texture (the asset's material does not wear)
        surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    surface.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(0)
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    reader = UsdShade.Shader.Define(stage, material_path.AppendChild(contract.TEXCOORD_READER))
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set(uv_set)
    reader_out = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    for channel, wiring in _present(contract.WIRING, contract.OPTIONAL_WIRING, textures):
        tex = UsdShade.Shader.Define(stage, material_path.AppendChild(wiring.shader))
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(textures[channel]))
        space = wiring.color_space_exr if exr else wiring.color_space_png
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
        tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set(contract.WRAP)
        tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set(contract.WRAP)
        tex.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*wiring.fallback))
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader_out)
        if channel == "normal":  # PNG and EXR alike store n * 0.5 + 0.5
            tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(contract.NORMAL_SCALE)
            tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(contract.NORMAL_BIAS)
        out = tex.CreateOutput(wiring.output, wiring.output_type)
        surface.CreateInput(wiring.surface_input, wiring.input_type).ConnectToSource(out)


def _author_mtlx_network(
    stage: Usd.Stage, material: UsdShade.Material, uv_set: str, textures: dict, exr: bool
) -> None:
    """The MaterialX context as UsdMtlx would read it from a document: one USD shader per
    node, ``info:id`` = its nodedef, inputs named and typed as the nodedef declares them."""
    material_path = material.GetPath()
    output = contract.MTLX_OUTPUT
    surface = _mtlx_shader(stage, material_path, contract.MTLX_SURFACE)
    wired = _present(contract.MTLX_WIRING, contract.OPTIONAL_MTLX_WIRING, textures)
    for name, (value_type, value) in contract.MTLX_SURFACE_CONSTANTS.items():
        if not any(w.surface_input == name for _, w in wired):
            surface.CreateInput(name, value_type).Set(value)
    surface_out = surface.CreateOutput(output, Sdf.ValueTypeNames.Token)
    material.CreateSurfaceOutput(contract.MTLX_CONTEXT).ConnectToSource(surface_out)
    reader = _mtlx_shader(stage, material_path, contract.MTLX_TEXCOORD_READER)
    reader.CreateInput(contract.MTLX_TEXCOORD_INPUT, Sdf.ValueTypeNames.String).Set(uv_set)
    reader_out = reader.CreateOutput(output, Sdf.ValueTypeNames.Float2)
    for channel, wiring in wired:
        image = UsdShade.Shader.Define(stage, material_path.AppendChild(wiring.shader))
        image.CreateIdAttr(wiring.node_id)
        file_input = image.CreateInput("file", Sdf.ValueTypeNames.Asset)
        file_input.Set(Sdf.AssetPath(textures[channel]))
        space = wiring.color_space_exr if exr else wiring.color_space_png
        if space:
            file_input.GetAttr().SetColorSpace(space)
        default = contract.mtlx_default(channel)
        image.CreateInput(contract.MTLX_IMAGE_DEFAULT, wiring.value_type).Set(
            default if isinstance(default, float) else Gf.Vec3f(*default)
        )
        for address in contract.MTLX_ADDRESS_INPUTS:
            image.CreateInput(address, Sdf.ValueTypeNames.String).Set(contract.MTLX_ADDRESS_MODE)
        image.CreateInput(contract.MTLX_IMAGE_TEXCOORD, Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader_out
        )
        image_out = image.CreateOutput(output, wiring.value_type)
        if channel == "normal":
            normal_map = _mtlx_shader(stage, material_path, contract.MTLX_NORMAL_MAP)
            normal_map.CreateInput(
                contract.MTLX_NORMAL_MAP_INPUT, wiring.value_type
            ).ConnectToSource(image_out)
            image_out = normal_map.CreateOutput(output, wiring.value_type)
        surface.CreateInput(wiring.surface_input, wiring.value_type).ConnectToSource(image_out)


def _present(required: dict, optional: dict, textures: dict) -> list:
    """``(channel, wiring)`` of every required channel and of the optional ones written."""
    return [*required.items(), *((c, w) for c, w in optional.items() if c in textures)]


def _mtlx_shader(stage: Usd.Stage, material_path: Sdf.Path, node: contract.MtlxNode):
    shader = UsdShade.Shader.Define(stage, material_path.AppendChild(node.shader))
    shader.CreateIdAttr(node.node_id)
    return shader


def source_sublayer_path(source: Path, overlay: Path) -> str:
    """The overlay's sublayer path to ``source``: relative, lexical (as USD anchors it:
    resolving symlinks would point it elsewhere once applied to the overlay's own folder)."""
    relative = os.path.relpath(os.path.abspath(source), os.path.dirname(os.path.abspath(overlay)))
    relative = Path(relative).as_posix()
    return relative if relative.startswith("../") else "./" + relative


def author_overlay(
    source_layer: Sdf.Layer,
    source: Path | None,
    overlay: Path,
    roots: list,
    records: dict,
    *,
    keep_instances: bool = False,
    auto_uvs: dict | None = None,
) -> Sdf.Layer:
    """Build the overlay layer in memory (the caller writes it, atomically).

    ``source_layer``: the source stage's root layer (its metadata is copied); ``source``: its
    file, sublayered by a relative path (None for an anonymous root layer: the overlay then
    sublayers nothing and the caller inserts it into its own layer stack).
    ``roots``: ``usdwear.pipeline.RootTask`` values. ``records``: (mesh path, story) ->
    ``usdwear.pipeline.StoryResult`` with texture paths relative to the overlay and the
    process options it was made with; a (mesh, story) without one keeps its authored look.
    ``auto_uvs``: mesh path -> the automatic UVs (face-varying values) its wear materials
    read, authored on the mesh as ``primvars:wear:st`` outside the variant set (a primvar
    nothing else reads: the ``none`` variant looks as authored).
    """
    layer = Sdf.Layer.CreateAnonymous(".usda")
    UsdUtils.CopyLayerMetadata(source_layer, layer)
    layer.subLayerPaths.clear()
    rel_source = source_sublayer_path(source, overlay) if source is not None else None
    provenance = {"version": __version__, "source": rel_source or ""}
    if keep_instances:
        provenance["keepInstances"] = True  # partial runs later keep what this one chose
    layer.customLayerData = {contract.PROVENANCE_KEY: provenance}
    # authored without the source composed in: only overs are written, and an anonymous layer
    # would resolve the relative sublayer against the working directory
    stage = Usd.Stage.Open(layer)
    for root in roots:
        _author_root(stage, root, records)
    for path, values in sorted((auto_uvs or {}).items()):
        _author_auto_uvs(stage, path, values)
    # close the stage before adding the sublayer: an open stage would recompose and try to
    # resolve the relative path against the anonymous layer
    del stage
    if rel_source is not None:
        layer.subLayerPaths.append(rel_source)
    return layer


def _author_auto_uvs(stage: Usd.Stage, mesh_path: str, values) -> None:
    """``primvars:wear:st`` (texCoord2f[], faceVarying) on the mesh: its automatic UVs."""
    primvar = UsdGeom.PrimvarsAPI(stage.OverridePrim(mesh_path)).CreatePrimvar(
        contract.AUTO_UV_SET, Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    primvar.Set(values if isinstance(values, Vt.Vec2fArray) else Vt.Vec2fArray.FromNumpy(values))


def _author_root(stage: Usd.Stage, root, records: dict) -> None:
    prim = stage.OverridePrim(root.path)
    for path in root.instances:
        # a local opinion, outside the variant set: a variant is weaker than the source's
        # own instanceable = true on the same prim and could not turn it off
        stage.OverridePrim(path).SetInstanceable(False)
        log.info("<%s>: de-instanced so its meshes can take their wear materials", path)
    vset = prim.GetVariantSets().AddVariantSet(wear_settings.VARIANT_SET)
    for name in [wear_settings.NONE_STORY, *root.stories]:
        vset.AddVariant(name)
    for story in root.stories:
        vset.SetVariantSelection(story)
        with vset.GetVariantEditContext():
            UsdGeom.Scope.Define(stage, contract.materials_scope(root.path))
            UsdGeom.Scope.Define(stage, f"{contract.materials_scope(root.path)}/{story}")
            UsdShade.MaterialBindingAPI.Apply(prim)
            bindings = [
                _author_mesh_material(stage, root, task, story, result)
                for task in root.meshes
                if (result := records.get((task.mesh_path, story))) is not None
            ]
            _author_collections(stage, prim, bindings)
    vset.SetVariantSelection(
        root.default_story
        if root.default_story in root.stories
        else (root.stories[0] if root.stories else wear_settings.NONE_STORY)
    )


class _Binding(NamedTuple):
    """One mesh's collection on the wear root and the material it binds."""

    name: str
    mesh_path: str
    material_path: Sdf.Path


def _author_mesh_material(stage, root, task, story: str, result) -> _Binding:
    meta = {
        "inputsHash": result.inputs_hash,
        **({contract.INPUTS_RECORD_KEY: result.record} if result.record else {}),
        "story": story,
        "mesh": task.mesh_path,
        "version": __version__,
        "textures": result.textures,
        "options": result.options,
        **({contract.TILES_KEY: Vt.IntArray(list(result.tiles))} if result.tiles else {}),
    }
    if result.samples:  # an aging story: each time code's record, hash and textures
        meta[contract.TIME_SAMPLES_KEY] = {
            contract.time_code_key(time): {
                "inputsHash": sample.inputs_hash,
                **({contract.INPUTS_RECORD_KEY: sample.record} if sample.record else {}),
                "textures": sample.textures,
            }
            for time, sample in sorted(result.samples.items())
        }
    textures = {c: "./" + p for c, p in result.textures.items()}
    exr = any(p.endswith(".exr") for p in textures.values())
    material = author_material(
        stage,
        contract.material_path(root.path, story, task.mesh_id),
        result.uv_set,
        textures,
        meta,
        exr,
        {
            time: {c: "./" + p for c, p in sample.textures.items()}
            for time, sample in result.samples.items()
        },
    )
    return _Binding(contract.collection_name(task.mesh_id), task.mesh_path, material.GetPath())


def _author_collections(stage: Usd.Stage, prim: Usd.Prim, bindings: list[_Binding]) -> None:
    """On the wear root, in the current (variant) edit target: one ``CollectionAPI:<name>``
    per mesh (``includes`` the mesh, ``expandPrims``) and its collection binding to the mesh's
    material for every purpose, ``strongerThanDescendants``: a renderer asking for "preview"
    (Storm) or "full" falls back to allPurpose only where no binding of its own purpose
    exists, so a source's direct preview/full binding would beat an allPurpose one.

    The specs Usd.CollectionAPI and UsdShade.MaterialBindingAPI.Bind author, written with the
    Sdf API in one change block: through Usd each new collection property re-reads the prim's
    definition, which holds every collection applied before it (1,000 meshes under one root
    took 772 s); here the ``apiSchemas`` list op is set once and the stage recomposes once.
    """
    if not bindings:
        return
    spec_path = stage.GetEditTarget().MapToSpecPath(prim.GetPath())
    layer = stage.GetEditTarget().GetLayer()
    with Sdf.ChangeBlock():
        spec = layer.GetPrimAtPath(spec_path) or Sdf.CreatePrimInLayer(layer, spec_path)
        schemas = spec.GetInfo("apiSchemas") if spec.HasInfo("apiSchemas") else Sdf.TokenListOp()
        listed = set(schemas.GetAddedOrExplicitItems())
        added = [f"CollectionAPI:{b.name}" for b in bindings]
        added = [name for name in dict.fromkeys(added) if name not in listed]
        if schemas.isExplicit:
            schemas.explicitItems = [*schemas.explicitItems, *added]
        else:
            schemas.prependedItems = [*schemas.prependedItems, *added]
        spec.SetInfo("apiSchemas", schemas)
        for binding in bindings:
            _collection_specs(spec, prim.GetPath(), binding)


def _collection_specs(spec: Sdf.PrimSpec, root_path: Sdf.Path, binding: _Binding) -> None:
    prefix = f"collection:{binding.name}"
    includes = _relationship_spec(spec, f"{prefix}:includes")
    includes.targetPathList.explicitItems = [Sdf.Path(binding.mesh_path)]
    rule = spec.layer.GetAttributeAtPath(
        spec.path.AppendProperty(f"{prefix}:expansionRule")
    ) or Sdf.AttributeSpec(
        spec, f"{prefix}:expansionRule", Sdf.ValueTypeNames.Token, Sdf.VariabilityUniform
    )
    rule.custom = False
    rule.default = Usd.Tokens.expandPrims
    targets = [root_path.AppendProperty(prefix), binding.material_path]
    for purpose in contract.MATERIAL_PURPOSES:
        rel = _relationship_spec(spec, _binding_rel_name(binding.name, purpose))
        rel.targetPathList.explicitItems = targets
        rel.SetInfo("bindMaterialAs", UsdShade.Tokens.strongerThanDescendants)


def _binding_rel_name(name: str, purpose: str) -> str:
    """``material:binding:collection[:<purpose>]:<name>``, as MaterialBindingAPI names it."""
    base = "material:binding:collection"
    return f"{base}:{purpose}:{name}" if purpose else f"{base}:{name}"


def _relationship_spec(spec: Sdf.PrimSpec, name: str) -> Sdf.RelationshipSpec:
    # looked up by path: spec.relationships.get lists every property of the prim first
    found = spec.layer.GetRelationshipAtPath(spec.path.AppendProperty(name))
    rel = found or Sdf.RelationshipSpec(spec, name, custom=False)
    rel.custom = False
    return rel
