"""usdwear validate on process output: hand-authored overlays (docs/output_contract.md), one
defect each, and an end-to-end run on real ``process`` output when the pipeline is there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade

from usdwear.files.textures import write_texture
from usdwear.validate import validate_file, validate_stage

SOURCE = """#usda 1.0
(
    defaultPrim = "Asset"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "Asset" (
    prepend apiSchemas = ["WearAPI", "WearStoryAPI:busy", "WearStoryAPI:quiet"]
)
{
    asset wear:usageMap = @./usage.png@
    int wear:resolution = 16
    float wear:story:quiet:usageScale = 0.3

    def Mesh "Mesh" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        rel material:binding = </Looks/Artist>
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "faceVarying"
        )
    }
}

def Scope "Looks"
{
    def Material "Artist"
    {
    }
}
"""

#: the source with direct preview- and full-purpose bindings on the mesh too (an asset made
#: for Storm and a final renderer)
PREVIEW_BOUND_SOURCE = SOURCE.replace(
    "        rel material:binding = </Looks/Artist>\n",
    "        rel material:binding = </Looks/Artist>\n"
    "        rel material:binding:full = </Looks/Artist>\n"
    "        rel material:binding:preview = </Looks/Artist>\n",
)
assert PREVIEW_BOUND_SOURCE != SOURCE

STORIES = ("busy", "quiet")
CHANNELS = {
    # shader: (file suffix, texture kind, PreviewSurface input, output, colour space, fallback)
    "BaseColor": ("baseColor", "color", "diffuseColor", "rgb", "sRGB", (0.18, 0.18, 0.18, 1)),
    "Roughness": ("roughness", "data", "roughness", "r", "raw", (0.5, 0.5, 0.5, 1)),
    "Normal": ("normal", "normal", "normal", "rgb", "raw", (0.5, 0.5, 1, 1)),
    "Occlusion": ("occlusion", "data", "occlusion", "r", "raw", (1, 1, 1, 1)),
}
_TYPES = {"rgb": Sdf.ValueTypeNames.Float3, "r": Sdf.ValueTypeNames.Float}
MTLX_IMAGES = {
    # image node: (preview shader whose file it reads, nodedef, type, OpenPBR input, colorSpace)
    "MtlxBaseColor": ("BaseColor", "ND_image_color3", "color3f", "base_color", "srgb_texture"),
    "MtlxRoughness": ("Roughness", "ND_image_float", "float", "specular_roughness", ""),
    "MtlxNormal": ("Normal", "ND_image_vector3", "float3", "geometry_normal", ""),
}


def _write_textures(folder: Path, story: str) -> dict[str, str]:
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    flat = np.zeros((4, 4, 3), dtype=np.float32)
    for shader, (suffix, kind, *_rest) in CHANNELS.items():
        path = folder / f"Mesh_{suffix}.png"
        if kind == "color":
            write_texture(path, flat + 0.4, kind="color", bit_depth=8)
        elif kind == "normal":
            write_texture(path, flat + np.array([0, 0, 1], np.float32), kind="normal", bit_depth=16)
        else:
            write_texture(path, flat[:, :, 0] + 0.5, kind="data", bit_depth=8)
        files[shader] = f"./shot_wear/Asset/{story}/{path.name}"
    return files


def _author_material(stage, path: str, files: dict[str, str], defect: str, story: str):
    material = UsdShade.Material.Define(stage, path)
    if defect != "no_provenance":
        material.GetPrim().SetCustomDataByKey(
            "usdwear", {"inputsHash": "0" * 64, "story": story, "mesh": "/Asset/Mesh"}
        )
    surface = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    surface.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    reader = UsdShade.Shader.Define(stage, f"{path}/TexCoordReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    varname_type = (
        Sdf.ValueTypeNames.Token if defect == "token_varname" else Sdf.ValueTypeNames.String
    )
    reader.CreateInput("varname", varname_type).Set("st")
    result = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    for name, (_suffix, kind, target, output, space, fallback) in CHANNELS.items():
        texture = UsdShade.Shader.Define(stage, f"{path}/{name}")
        texture.CreateIdAttr("UsdUVTexture")
        texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(files[name]))
        if defect == "base_color_raw" and name == "BaseColor":
            space = "raw"
        if defect == "normal_srgb" and name == "Normal":
            space = "sRGB"
        texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
        wrap = "repeat" if defect == "wrap_repeat" and name == "Roughness" else "clamp"
        texture.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set(wrap)
        texture.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
        texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(result)
        if not (defect == "no_fallback" and name == "Occlusion"):
            texture.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(fallback)
        if kind == "normal" and defect != "normal_no_scale_bias":
            texture.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((2.0, 2.0, 2.0, 1.0))
            texture.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set((-1.0, -1.0, -1.0, 0.0))
        out = texture.CreateOutput(output, _TYPES[output])
        input_type = Sdf.ValueTypeNames.Normal3f if target == "normal" else _TYPES[output]
        if target == "diffuseColor":
            input_type = Sdf.ValueTypeNames.Color3f
        surface.CreateInput(target, input_type).ConnectToSource(out)
    if defect != "no_mtlx":
        _author_mtlx(stage, material, files, defect)
    return material


def _author_mtlx(stage, material, files: dict[str, str], defect: str) -> None:
    """The MaterialX context as docs/output_contract.md spells it, by hand."""
    path = material.GetPath()
    types = Sdf.ValueTypeNames
    surface = UsdShade.Shader.Define(stage, path.AppendChild("OpenPbrSurface"))
    surface_id = "ND_standard_surface_surfaceshader" if defect == "mtlx_wrong_id" else None
    surface.CreateIdAttr(surface_id or "ND_open_pbr_surface_surfaceshader")
    surface.CreateInput("base_metalness", types.Float).Set(0.0)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(surface.CreateOutput("out", types.Token))
    reader = UsdShade.Shader.Define(stage, path.AppendChild("MtlxTexCoord"))
    reader.CreateIdAttr("ND_geompropvalue_vector2")
    reader.CreateInput("geomprop", types.String).Set("uv" if defect == "mtlx_other_uv" else "st")
    reader_out = reader.CreateOutput("out", types.Float2)
    for name, (preview, node_id, type_name, target, space) in MTLX_IMAGES.items():
        value_type = Sdf.ValueTypeNames.Find(type_name)
        image = UsdShade.Shader.Define(stage, path.AppendChild(name))
        image.CreateIdAttr(node_id)
        read = "Occlusion" if defect == "mtlx_other_file" and preview == "Roughness" else preview
        file_input = image.CreateInput("file", types.Asset)
        file_input.Set(Sdf.AssetPath(files[read]))
        if space:
            file_input.GetAttr().SetColorSpace(space)
        image.CreateInput("uaddressmode", types.String).Set("clamp")
        image.CreateInput("vaddressmode", types.String).Set("clamp")
        image.CreateInput("texcoord", types.Float2).ConnectToSource(reader_out)
        out = image.CreateOutput("out", value_type)
        if name == "MtlxNormal":
            normal_map = UsdShade.Shader.Define(stage, path.AppendChild("MtlxNormalMap"))
            normal_map.CreateIdAttr("ND_normalmap_float")
            normal_map.CreateInput("in", value_type).ConnectToSource(out)
            out = normal_map.CreateOutput("out", value_type)
        surface.CreateInput(target, value_type).ConnectToSource(out)


def write_overlay(folder: Path, *, defect: str = "") -> Path:
    """Write ``shot.usda`` (+ usage map) and a contract-conforming ``shot.wear.usda`` into
    ``folder``, with one ``defect`` when asked; the overlay's path."""
    source = folder / "shot.usda"
    source.write_text(SOURCE if defect != "preview_binding" else PREVIEW_BOUND_SOURCE)
    write_texture(folder / "usage.png", np.full((16, 16), 0.5, np.float32), kind="data")
    overlay = folder / "shot.wear.usda"
    layer = Sdf.Layer.CreateNew(str(overlay))
    layer.customLayerData = {"usdwear": {"version": "test", "source": "./shot.usda"}}
    layer.defaultPrim = "Asset"
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = stage.OverridePrim("/Asset")
    if defect != "no_variant_set":
        variant_set = root.GetVariantSets().AddVariantSet("wearStory")
        names = [] if defect == "no_none_variant" else ["none"]
        stories = STORIES[:1] if defect == "missing_story_variant" else STORIES
        extra = ["attic"] if defect == "removed_story_variant" else []
        for name in [*names, *stories, *extra]:
            variant_set.AddVariant(name)
        for story in stories:
            files = _write_textures(folder / "shot_wear" / "Asset" / story, story)
            variant_set.SetVariantSelection(story)
            with variant_set.GetVariantEditContext():
                UsdGeom.Scope.Define(stage, "/Asset/WearMaterials")
                UsdGeom.Scope.Define(stage, f"/Asset/WearMaterials/{story}")
                if defect == "missing_material" and story == "quiet":
                    continue
                material = _author_material(
                    stage, f"/Asset/WearMaterials/{story}/Mesh", files, defect, story
                )
                binding = UsdShade.MaterialBindingAPI.Apply(root)
                collection = Usd.CollectionAPI.Apply(root, "wear_Mesh")
                collection.CreateIncludesRel().SetTargets([Sdf.Path("/Asset/Mesh")])
                strength = (
                    UsdShade.Tokens.weakerThanDescendants
                    if defect == "weak_binding"
                    else UsdShade.Tokens.strongerThanDescendants
                )
                binding.Bind(
                    collection, material, bindingName="wear_Mesh", bindingStrength=strength
                )
        variant_set.SetVariantSelection("busy")
    if defect == "missing_texture":
        (folder / "shot_wear" / "Asset" / "busy" / "Mesh_roughness.png").unlink()
    layer.subLayerPaths.append("./shot.usda")
    layer.Save()
    _record_inputs_hashes(overlay, tampered=defect == "tampered_hash")
    return overlay


def _record_inputs_hashes(overlay: Path, *, tampered: bool) -> None:
    """Record what ``process`` would record as inputsHash (needs the pipeline's function)."""
    try:
        from usdwear.pipeline import expected_inputs_hash
    except ImportError:
        return
    stage = Usd.Stage.Open(str(overlay))
    mesh = stage.GetPrimAtPath("/Asset/Mesh")
    layer = stage.GetRootLayer()
    for story in STORIES:
        spec = layer.GetPrimAtPath(f"/Asset{{wearStory={story}}}WearMaterials/{story}/Mesh")
        if spec is None or "usdwear" not in spec.customData:
            continue
        data = dict(spec.customData["usdwear"])
        data["inputsHash"] = "f" * 64 if tampered else expected_inputs_hash(mesh, story)
        spec.SetInfo("customData", {"usdwear": data})
    layer.Save()


def _wear_codes(path: Path) -> set[str]:
    return {
        f.code for f in validate_file(path, builtins=False).findings if f.code.startswith("Wear")
    }


def test_hand_authored_overlay_passes_every_validator(tmp_path):
    report = validate_file(write_overlay(tmp_path))
    assert [f"{f.prim_path} {f.code}" for f in report.findings] == []


@pytest.mark.parametrize(
    ("defect", "code"),
    [
        ("no_variant_set", "WearOutputMissing"),
        ("missing_story_variant", "WearOutputMissing"),
        ("missing_material", "WearOutputMissing"),
        ("missing_texture", "WearOutputMissing"),
        ("no_none_variant", "WearOutputIncomplete"),
        ("wrap_repeat", "WearOutputIncomplete"),
        ("token_varname", "WearOutputIncomplete"),
        ("no_provenance", "WearOutputIncomplete"),
        ("weak_binding", "WearOutputIncomplete"),
        ("preview_binding", "WearOutputIncomplete"),
        ("removed_story_variant", "WearOutputStale"),
        ("base_color_raw", "WearMaterialColorSpace"),
        ("normal_srgb", "WearMaterialColorSpace"),
        ("normal_no_scale_bias", "WearNormalMapEncoding"),
        ("no_fallback", "WearOutputIncomplete"),
        ("mtlx_wrong_id", "WearOutputIncomplete"),
        ("mtlx_other_uv", "WearOutputIncomplete"),
        ("no_mtlx", "WearOutputContextsDiffer"),
        ("mtlx_other_file", "WearOutputContextsDiffer"),
    ],
)
def test_each_output_defect_reports_its_code(tmp_path, defect, code):
    assert _wear_codes(write_overlay(tmp_path, defect=defect)) == {code}


def test_a_recorded_hash_that_differs_from_the_inputs_is_stale(tmp_path):
    assert _wear_codes(write_overlay(tmp_path, defect="tampered_hash")) == {"WearOutputStale"}


def test_a_defect_inside_one_variant_names_that_variant(tmp_path):
    report = validate_file(write_overlay(tmp_path, defect="missing_material"), builtins=False)
    missing = [f for f in report.findings if f.code == "WearOutputMissing"]
    assert len(missing) == 1
    assert missing[0].contexts == ("</Asset>{wearStory=quiet}",)


def test_source_stage_also_checks_the_overlay_beside_it(tmp_path):
    overlay = write_overlay(tmp_path, defect="missing_texture")
    source = tmp_path / "shot.usda"
    report = validate_file(source, builtins=False)
    assert report.stages == (str(source), str(overlay))
    assert "WearOutputMissing" in {f.code for f in report.findings}
    assert validate_file(source, builtins=False, codes=["WearParameterOutOfRange"]).passed


def test_validation_restores_the_session_layer_and_selection(tmp_path):
    stage = Usd.Stage.Open(str(write_overlay(tmp_path)))
    variant_set = stage.GetPrimAtPath("/Asset").GetVariantSets().GetVariantSet("wearStory")
    session_before = stage.GetSessionLayer().ExportToString()
    validate_stage(stage, builtins=False)
    assert variant_set.GetVariantSelection() == "busy"
    assert stage.GetSessionLayer().ExportToString() == session_before


# --- end to end on real process output ---------------------------------------------------


def test_real_process_output_is_clean_then_stale_after_an_input_change(tmp_path):
    overlay = _processed(tmp_path)
    source = tmp_path / "shot.usda"
    report = validate_file(source)
    assert report.stages == (str(source), str(overlay))
    assert [f"{f.prim_path} {f.code}" for f in report.findings] == []
    # a new usage scale for one story: only that story's material is stale
    source.write_text(SOURCE.replace("usageScale = 0.3", "usageScale = 0.6"))
    stale = [f for f in validate_file(overlay, builtins=False).findings]
    assert [(f.code, f.prim_path) for f in stale] == [
        ("WearOutputStale", "/Asset/WearMaterials/quiet/Mesh")
    ]


@pytest.mark.parametrize("suffix", [".usd", ".usdc"])
def test_a_usd_or_usdc_source_finds_the_overlay_process_wrote(tmp_path, suffix):
    from usdwear.output.contract import default_overlay_path
    from usdwear.pipeline import process

    source = tmp_path / f"cube{suffix}"
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.ImportFromString(SOURCE)
    layer.Export(str(source))
    write_texture(tmp_path / "usage.png", np.full((16, 16), 0.5, np.float32), kind="data")
    process(source)
    overlay = default_overlay_path(source)
    assert overlay.name == f"cube.wear{suffix}"
    report = validate_file(source, builtins=False)
    assert report.stages == (str(source), str(overlay))
    assert report.findings == ()
    # a repainted usage map makes the output stale, reported from the source stage too
    write_texture(tmp_path / "usage.png", np.full((16, 16), 0.9, np.float32), kind="data")
    assert "WearOutputStale" in {f.code for f in validate_file(source, builtins=False).findings}


def test_a_direct_preview_binding_that_wins_names_the_mesh_and_purpose(tmp_path):
    # the hand-authored overlay binds allPurpose only; the source binds preview and full too
    report = validate_file(write_overlay(tmp_path, defect="preview_binding"), builtins=False)
    incomplete = [f for f in report.findings if f.code == "WearOutputIncomplete"]
    assert {f.prim_path for f in incomplete} == {"/Asset/Mesh"}
    # one per story variant and purpose that resolves elsewhere (preview, full)
    assert len(incomplete) == 2 * len(STORIES)
    assert {c for f in incomplete for c in f.contexts} - {""} == {
        f"</Asset>{{wearStory={story}}}" for story in STORIES
    }


def test_process_output_wins_over_direct_preview_and_full_bindings(tmp_path):
    _processed(tmp_path, PREVIEW_BOUND_SOURCE)
    report = validate_file(tmp_path / "shot.usda", strict=True)
    assert [f"{f.prim_path} {f.code}" for f in report.findings] == []


def test_output_made_with_overriding_options_is_a_warning(tmp_path):
    from usdwear.pipeline import ProcessOptions, process

    source = tmp_path / "shot.usda"
    source.write_text(SOURCE)  # wear:resolution = 16
    write_texture(tmp_path / "usage.png", np.full((16, 16), 0.5, np.float32), kind="data")
    process(source, ProcessOptions(resolution=16))  # the same as the stage: no override
    assert validate_file(source, strict=True).findings == ()
    process(source, ProcessOptions(resolution=32))
    report = validate_file(source, builtins=False)
    assert {(f.code, f.severity) for f in report.findings} == {("WearOutputOverridden", "warning")}
    assert {f.prim_path for f in report.findings} == {
        f"/Asset/WearMaterials/{story}/Mesh" for story in STORIES
    }
    assert report.passed and not validate_file(source, strict=True).passed
    process(source, ProcessOptions(ao_rays=8))
    assert _wear_codes(source) == {"WearOutputOverridden"}
    process(source)
    assert _wear_codes(source) == set()


def _stale_causes(overlay: Path) -> dict[str, str]:
    """story -> the cause code validate names for /Asset/Mesh's stale material in that story."""
    from usdwear.pipeline.provenance import recorded_options
    from usdwear.usd.geometry import scene_meshes
    from usdwear.validate.staleness import stale_cause

    stage = Usd.Stage.Open(str(overlay))
    variants = stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory")
    causes = {}
    for story in STORIES:
        variants.SetVariantSelection(story)
        material = UsdShade.Material(stage.GetPrimAtPath(f"/Asset/WearMaterials/{story}/Mesh"))
        data = material.GetPrim().GetCustomDataByKey("usdwear")
        mesh = stage.GetPrimAtPath("/Asset/Mesh")
        cause = stale_cause(
            mesh, story, material, data, recorded_options(data), scene_meshes(stage)
        )
        causes[story] = cause.code
    return causes


def _processed(tmp_path: Path, source_text: str = SOURCE) -> Path:
    from usdwear.pipeline import process

    source = tmp_path / "shot.usda"
    source.write_text(source_text)
    write_texture(tmp_path / "usage.png", np.full((16, 16), 0.5, np.float32), kind="data")
    process(source)
    return tmp_path / "shot.wear.usda"


def _stale_sites(overlay: Path) -> set[str]:
    findings = validate_file(overlay, builtins=False).findings
    return {f.prim_path for f in findings if f.code == "WearOutputStale"}


def test_stale_output_names_a_repainted_usage_map(tmp_path):
    overlay = _processed(tmp_path)
    write_texture(tmp_path / "usage.png", np.full((16, 16), 0.8, np.float32), kind="data")
    assert _stale_sites(overlay) == {f"/Asset/WearMaterials/{s}/Mesh" for s in STORIES}
    assert _stale_causes(overlay) == {story: "usage_map" for story in STORIES}


def test_stale_output_names_a_setting_when_the_bake_is_unchanged(tmp_path):
    overlay = _processed(tmp_path)
    (tmp_path / "shot.usda").write_text(SOURCE.replace("usageScale = 0.3", "usageScale = 0.6"))
    assert _stale_sites(overlay) == {"/Asset/WearMaterials/quiet/Mesh"}
    assert _stale_causes(overlay)["quiet"] == "settings"


def test_stale_output_names_the_geometry_when_no_cached_bake_matches(tmp_path):
    overlay = _processed(tmp_path)
    (tmp_path / "shot.usda").write_text(SOURCE.replace("(1, 1, 0)", "(1, 1, 0.25)"))
    assert _stale_sites(overlay) == {f"/Asset/WearMaterials/{s}/Mesh" for s in STORIES}
    assert _stale_causes(overlay) == {story: "geometry" for story in STORIES}


def test_the_recorded_inputs_record_names_the_exact_change(tmp_path):
    import json

    from usdwear.pipeline.provenance import record_digest

    overlay = _processed(tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(overlay))
    for story in STORIES:  # process records what it hashed, beside the hash
        spec = layer.GetPrimAtPath(f"/Asset{{wearStory={story}}}WearMaterials/{story}/Mesh")
        data = dict(spec.customData["usdwear"])
        record = json.loads(data["inputsRecord"])
        assert "mesh_bake" in record
        record.pop("mesh_bake")
        assert record_digest(record) == data["inputsHash"]
    (tmp_path / "shot.usda").write_text(SOURCE.replace("resolution = 16", "resolution = 32"))
    assert _stale_causes(overlay) == {story: "settings" for story in STORIES}
    messages = {
        f.message
        for f in validate_file(overlay, builtins=False).findings
        if f.code == "WearOutputStale"
    }
    assert messages and all("wear:resolution 16 -> 32" in m for m in messages)


def _tamper_records(overlay: Path, change) -> None:
    """Rewrite each material's recorded inputs record with ``change(record)`` and make its
    hash differ from the current inputs (as if an earlier usdwear had made it)."""
    import json

    layer = Sdf.Layer.FindOrOpen(str(overlay))
    for story in STORIES:
        spec = layer.GetPrimAtPath(f"/Asset{{wearStory={story}}}WearMaterials/{story}/Mesh")
        data = dict(spec.customData["usdwear"])
        record = json.loads(data["inputsRecord"])
        change(record)
        data["inputsRecord"] = json.dumps(record)
        data["inputsHash"] = "f" * 64
        spec.SetInfo("customData", {"usdwear": data})
    layer.Save()


def test_a_changed_look_digest_names_the_look(tmp_path):
    overlay = _processed(tmp_path)
    _tamper_records(overlay, lambda record: record.update(look="0" * 64))
    assert _stale_causes(overlay) == {story: "look" for story in STORIES}
    messages = {f.message for f in validate_file(overlay, builtins=False).findings}
    assert messages and all("the look's numbers changed" in m for m in messages)


def test_a_changed_code_digest_names_usdwears_derivation(tmp_path):
    overlay = _processed(tmp_path)
    _tamper_records(overlay, lambda record: record.update(code="0" * 64))
    assert _stale_causes(overlay) == {story: "pipeline" for story in STORIES}
    messages = {f.message for f in validate_file(overlay, builtins=False).findings}
    assert messages and all("derivation code changed" in m for m in messages)


def test_a_record_with_a_hand_bumped_pipeline_version_names_the_derivation(tmp_path):
    def older(record):
        record.pop("code")
        record.pop("look")
        record["pipeline"] = 7

    overlay = _processed(tmp_path)
    _tamper_records(overlay, older)
    assert _stale_causes(overlay) == {story: "pipeline" for story in STORIES}
    messages = {f.message for f in validate_file(overlay, builtins=False).findings}
    assert messages and all("pipeline version 7 -> code digest" in m for m in messages)


#: two wear meshes whose paths give the same id (``A/B`` and ``A__B``): the contract tells
#: them apart with a suffix, so validate must take ids from it, not re-derive them per mesh
COLLIDING_SOURCE = SOURCE.replace(
    """    def Mesh "Mesh" (""",
    """    def Xform "A"
    {
        def Mesh "B"
        {
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2, 3]
            point3f[] points = [(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
            texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
                interpolation = "faceVarying"
            )
        }
    }

    def Mesh "A__B"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 2), (1, 0, 2), (1, 1, 2), (0, 1, 2)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "faceVarying"
        )
    }

    def Mesh "Mesh" (""",
)
assert COLLIDING_SOURCE != SOURCE


def test_validate_finds_process_output_where_the_contract_names_it(tmp_path):
    from usdwear.output import contract
    from usdwear.schema import settings as wear_settings
    from usdwear.validate.facts import StageFacts
    from usdwear.validate.output_rules import generated_materials

    overlay = _processed(tmp_path, COLLIDING_SOURCE)
    assert overlay == contract.default_overlay_path(tmp_path / "shot.usda")
    stage = Usd.Stage.Open(str(overlay))
    root = stage.GetPrimAtPath("/Asset")
    meshes = wear_settings.wear_meshes(root)
    ids = contract.mesh_ids(root.GetPath(), [m.GetPath() for m in meshes])
    assert sorted(ids.values()) == ["A__B", "A__B_", "Mesh"]
    facts = StageFacts(stage)
    variants = root.GetVariantSet(wear_settings.VARIANT_SET)
    for story in STORIES:
        variants.SetVariantSelection(story)
        facts.recompose()
        found = {
            str(mesh.GetPath()): str(material.GetPath())
            for _root, _story, mesh, material in generated_materials(facts)
        }
        assert found == {
            mesh: contract.material_path("/Asset", story, mesh_id) for mesh, mesh_id in ids.items()
        }
    assert validate_file(tmp_path / "shot.usda", strict=True).findings == ()
