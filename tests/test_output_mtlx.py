"""The MaterialX context of real ``process`` output (docs/output_contract.md, issue 13 part 5):
OpenPBR reading exactly the files UsdPreviewSurface reads, EXR normals encoded like PNG,
fallbacks on every UsdUVTexture, and the overlay's bytes still deterministic."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdShade
from test_validate_output import SOURCE

from usdwear.files.textures import read_image, write_texture
from usdwear.output import contract
from usdwear.pipeline import ProcessOptions, process
from usdwear.validate import validate_file

STORIES = ("busy", "quiet")
#: one 16-bit PNG code step, decoded through scale 2
U16_STEP = 2.0 / 65535


def _processed(folder: Path, texture_format: str = "png") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    source = folder / "shot.usda"
    source.write_text(SOURCE)
    write_texture(folder / "usage.png", np.full((16, 16), 0.5, np.float32), kind="data")
    result = process(source, ProcessOptions(texture_format=texture_format))
    assert not result.errors, result.errors
    return folder / "shot.wear.usda"


def _materials(overlay: Path):
    """(story, material) of every wear material, each valid while its story is selected
    (until the next one is yielded)."""
    stage = Usd.Stage.Open(str(overlay))
    variants = stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory")
    for story in STORIES:
        variants.SetVariantSelection(story)
        path = contract.material_path("/Asset", story, "Mesh")
        yield story, UsdShade.Material(stage.GetPrimAtPath(path))


def _upstream_file(shader_input: UsdShade.Input) -> tuple[UsdShade.Shader, Sdf.AssetPath]:
    """The shader with a ``file`` a surface input reads, following connections."""
    current = shader_input
    while True:
        source = current.GetConnectedSources()[0][0].source
        shader = UsdShade.Shader(source.GetPrim())
        if shader.GetInput("file"):
            return shader, shader.GetInput("file").Get()
        (current,) = [i for i in shader.GetInputs() if i.HasConnectedSource()]


def _surface(material: UsdShade.Material, context: str) -> UsdShade.Shader:
    sources, _ = material.GetSurfaceOutput(context).GetConnectedSources()
    return UsdShade.Shader(sources[0].source.GetPrim())


def _decoded_normal(material: UsdShade.Material) -> np.ndarray:
    """The preview context's normal map decoded through its own authored scale/bias."""
    shader, asset = _upstream_file(_surface(material, "").GetInput("normal"))
    scale = np.asarray(shader.GetInput("scale").Get(), np.float32)[:3]
    bias = np.asarray(shader.GetInput("bias").Get(), np.float32)[:3]
    return read_image(asset.resolvedPath) * scale + bias


@pytest.mark.parametrize("texture_format", ["png", "exr"])
def test_both_contexts_read_the_same_files_through_the_same_uv_set(tmp_path, texture_format):
    overlay = _processed(tmp_path, texture_format)
    for _story, material in _materials(overlay):
        preview, mtlx = _surface(material, ""), _surface(material, contract.MTLX_CONTEXT)
        assert preview.GetShaderId() == "UsdPreviewSurface"
        assert mtlx.GetShaderId() == "ND_open_pbr_surface_surfaceshader"
        assert mtlx.GetInput("base_metalness").Get() == 0.0
        varname = None
        for preview_input, mtlx_input, node_id in [
            ("diffuseColor", "base_color", "ND_image_color3"),
            ("roughness", "specular_roughness", "ND_image_float"),
            ("normal", "geometry_normal", "ND_image_vector3"),
        ]:
            texture, preview_file = _upstream_file(preview.GetInput(preview_input))
            image, mtlx_file = _upstream_file(mtlx.GetInput(mtlx_input))
            assert image.GetShaderId() == node_id
            assert mtlx_file.resolvedPath == preview_file.resolvedPath
            assert Path(mtlx_file.resolvedPath).is_file()
            # the same UV set: the preview's primvar reader and the mtlx geomprop reader
            st, _ = texture.GetInput("st").GetConnectedSources()
            texcoord, _ = image.GetInput("texcoord").GetConnectedSources()
            varname = UsdShade.Shader(st[0].source.GetPrim()).GetInput("varname").Get()
            reader = UsdShade.Shader(texcoord[0].source.GetPrim())
            assert reader.GetShaderId() == "ND_geompropvalue_vector2"
            assert reader.GetInput("geomprop").Get() == varname == "st"
            assert image.GetInput("uaddressmode").Get() == "clamp"
        # the normal goes through a tangent-space normal map node taking the stored 0..1 value
        normal_source, _ = mtlx.GetInput("geometry_normal").GetConnectedSources()
        assert UsdShade.Shader(normal_source[0].source.GetPrim()).GetShaderId() == (
            "ND_normalmap_float"
        )
        base_file = _upstream_file(mtlx.GetInput("base_color"))[1]
        space = "srgb_texture" if texture_format == "png" else "lin_rec709"
        image = _upstream_file(mtlx.GetInput("base_color"))[0]
        assert image.GetInput("file").GetAttr().GetColorSpace() == space, base_file
    report = validate_file(tmp_path / "shot.usda", strict=True)
    assert [f"{f.prim_path} {f.code}" for f in report.findings] == []


def _tamper(overlay: Path, edit) -> None:
    layer = Sdf.Layer.FindOrOpen(str(overlay))
    for story in STORIES:
        prefix = f"/Asset{{wearStory={story}}}WearMaterials/{story}/Mesh"
        edit(layer, Sdf.Path(prefix))
    layer.Save()


def _other_file(layer: Sdf.Layer, material: Sdf.Path) -> None:
    occlusion = layer.GetAttributeAtPath(material.AppendPath(Sdf.Path("Occlusion.inputs:file")))
    roughness = layer.GetAttributeAtPath(material.AppendPath(Sdf.Path("MtlxRoughness.inputs:file")))
    roughness.default = occlusion.default


def _no_mtlx_output(layer: Sdf.Layer, material: Sdf.Path) -> None:
    spec = layer.GetPrimAtPath(material)
    spec.RemoveProperty(spec.properties["outputs:mtlx:surface"])


@pytest.mark.parametrize("edit", [_other_file, _no_mtlx_output], ids=["other_file", "no_output"])
def test_a_tampered_mtlx_context_is_a_named_finding(tmp_path, edit):
    overlay = _processed(tmp_path)
    _tamper(overlay, edit)
    findings = validate_file(overlay, builtins=False).findings
    assert {f.code for f in findings} == {"WearOutputContextsDiffer"}
    assert {f.severity for f in findings} == {"error"}
    assert len({f.prim_path for f in findings}) == len(STORIES)


def test_an_exr_normal_decoded_through_its_scale_and_bias_is_the_png_normal(tmp_path):
    png = {s: _decoded_normal(m) for s, m in _materials(_processed(tmp_path / "png", "png"))}
    exr = {s: _decoded_normal(m) for s, m in _materials(_processed(tmp_path / "exr", "exr"))}
    for story in STORIES:
        from_png, from_exr = png[story], exr[story]
        assert from_exr.shape == from_png.shape
        np.testing.assert_allclose(from_exr, from_png, atol=U16_STEP)
        # relief varies (not a flat map, well beyond the tolerance), normals stay unit length
        assert float(np.ptp(from_exr[:, :, 0])) > 4 * U16_STEP
        np.testing.assert_allclose(np.linalg.norm(from_exr, axis=-1), 1.0, atol=1e-5)


def test_every_texture_has_the_fallback_its_channel_means(tmp_path):
    expected = {
        "BaseColor": (0.18, 0.18, 0.18, 1.0),
        "Roughness": (0.5, 0.5, 0.5, 1.0),
        "Normal": (0.5, 0.5, 1.0, 1.0),  # encoded: the flat normal (0, 0, 1) after scale/bias
        "Occlusion": (1.0, 1.0, 1.0, 1.0),
    }
    mtlx_defaults = {
        "MtlxBaseColor": (0.18,) * 3,
        "MtlxRoughness": 0.5,
        "MtlxNormal": (0.5, 0.5, 1),
    }
    for _story, material in _materials(_processed(tmp_path)):
        textures = [
            UsdShade.Shader(child)
            for child in material.GetPrim().GetChildren()
            if UsdShade.Shader(child).GetShaderId() == "UsdUVTexture"
        ]
        assert {t.GetPrim().GetName() for t in textures} == set(expected)
        for texture in textures:
            fallback = tuple(texture.GetInput("fallback").Get())
            assert fallback == pytest.approx(expected[texture.GetPrim().GetName()])
            if texture.GetPrim().GetName() == "Normal":
                decoded = np.asarray(fallback) * texture.GetInput("scale").Get() + (
                    texture.GetInput("bias").Get()
                )
                assert tuple(decoded) == (0.0, 0.0, 1.0, 1.0)
        for name, default in mtlx_defaults.items():
            image = UsdShade.Shader(material.GetPrim().GetChild(name))
            assert np.asarray(image.GetInput("default").Get()) == pytest.approx(default)


def test_processing_twice_writes_the_same_overlay_bytes(tmp_path):
    first = _processed(tmp_path / "a")
    before = first.read_bytes()
    assert b"outputs:mtlx:surface" in before
    process(tmp_path / "a" / "shot.usda")  # again, in place
    assert first.read_bytes() == before
    shutil.rmtree(tmp_path / "a" / "shot_wear")
    first.unlink()
    process(tmp_path / "a" / "shot.usda")  # from scratch
    assert first.read_bytes() == before
    assert _processed(tmp_path / "b").read_bytes() == before  # another folder
