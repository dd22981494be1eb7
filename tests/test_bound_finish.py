"""Wear on the artist's own material (issue 13, parts 1, 3, 4 and the validate rule of 6).

Real stages from tests/fixtures/make_source_looks.py, stood up as a wall (nothing faces up, so
no dust settles), with a usage map that leaves the left of the grid untouched (usage 0) and
wears the right (usage 1). The wear textures ``process`` writes are compared with the artist's
material as ``usdwear.source`` reads it at the same texels (its own tests check that read
against the analytic textures).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fixtures import make_source_looks as fx
from pxr import Sdf, Usd, UsdGeom, UsdShade
from test_source_material import bake_lookup

from usdwear.errors import SettingError
from usdwear.files.textures import encode_srgb, read_image, write_texture
from usdwear.output import contract
from usdwear.pipeline import ProcessOptions, process
from usdwear.schema.apply import apply_wear
from usdwear.schema.finish import BoundTwiceError
from usdwear.source import read_source_look
from usdwear.usd.geometry import extract_mesh
from usdwear.validate import validate_file

N = 64
#: wear s below which usage is 0, above which it is 1 (the usage map's step is at 0.5)
CALM_S, WORN_S = 0.42, 0.58


def _wall(path: Path, *, floor: bool = False, **settings) -> Path:
    """The fixture at ``path`` turned into a wall (``floor``: left facing up, where walking
    wears through) under WearAPI with a half-used usage map."""
    stage = Usd.Stage.Open(str(path))
    if not floor:
        UsdGeom.Xformable(stage.GetPrimAtPath("/Asset")).AddRotateXOp().Set(90.0)
    usage = np.zeros((N, N), np.float32)
    usage[:, N // 2 :] = 1.0
    write_texture(path.parent / "usage.png", usage, kind="data")
    apply_wear(stage, "/Asset", resolution=N, usage_map="./usage.png", **settings)
    stage.GetRootLayer().Save()
    return path


def _processed(path: Path) -> Path:
    result = process(path, ProcessOptions())
    assert not result.errors, result.errors
    return path.with_name(path.stem + ".wear.usda")


def _texture(overlay: Path, mesh: str, channel: str) -> np.ndarray:
    stage = Usd.Stage.Open(str(overlay))
    scope = contract.materials_scope("/Asset")
    (material,) = [
        p
        for p in stage.Traverse()
        if p.GetTypeName() == "Material" and p.GetPath().HasPrefix(scope)
    ]
    relative = material.GetCustomDataByKey(contract.PROVENANCE_KEY)["textures"][channel]
    return read_image(overlay.parent / relative)


def _artist(path: Path, mesh: str = "/Asset/Grid"):
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(mesh)
    geometry = extract_mesh(prim)
    look = read_source_look(prim, geometry, bake_lookup(geometry, N))
    return look, stage


def _regions():
    s = np.broadcast_to((np.arange(N) + 0.5) / N, (N, N))
    return s < CALM_S, s > WORN_S


def _figures(path: Path) -> dict:
    overlay = _processed(path)
    look, _ = _artist(path, _mesh_of(path))
    artist = encode_srgb(np.clip(look.base_color, 0, 1))
    wear = _texture(overlay, _mesh_of(path), "baseColor")[..., :3]
    calm, worn = _regions()
    diff = np.abs(wear - artist)
    figures = {
        "mean_abs": float(diff[calm].mean()),
        "corr": min(
            float(np.corrcoef(wear[calm][:, c], artist[calm][:, c])[0, 1]) for c in range(3)
        ),
        "worn_changed": float((diff[worn].max(axis=-1) > 0.08).mean()),
    }
    if look.normal is not None:
        normal = _texture(overlay, _mesh_of(path), "normal")[..., :3] * 2.0 - 1.0
        figures["normal_r"] = float(np.corrcoef(normal[calm][:, 0], look.normal[calm][:, 0])[0, 1])
    return figures


def _mesh_of(path: Path) -> str:
    return "/Asset/Knight" if "knight" in path.name else "/Asset/Grid"


@pytest.mark.parametrize("asset", ["textured", "knight"])
def test_a_bound_finish_keeps_the_artists_look_where_nothing_happened(tmp_path, asset):
    if asset == "textured":
        path = fx.make_textured(tmp_path)
    else:
        path = fx.make_knight(tmp_path)
    figures = _figures(_wall(path, finish="bound"))
    print(asset, figures)
    assert figures["mean_abs"] <= 0.04
    assert figures["corr"] >= 0.9
    assert figures["worn_changed"] >= 0.3
    assert figures["normal_r"] >= 0.7


def test_each_geom_subset_keeps_its_colour_and_binds_the_wear_material(tmp_path):
    path = _wall(fx.make_subsets(tmp_path), finish="bound")
    figures = _figures(path)
    assert figures["mean_abs"] <= 0.04, figures
    overlay = path.with_name(path.stem + ".wear.usda")
    stage = Usd.Stage.Open(str(overlay))
    mesh = stage.GetPrimAtPath("/Asset/Grid")
    wear, _ = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial("full")
    assert wear.GetPath().HasPrefix(contract.materials_scope("/Asset"))
    for subset in UsdShade.MaterialBindingAPI(mesh).GetMaterialBindSubsets():
        for purpose in ("full", "preview", ""):
            bound, _ = UsdShade.MaterialBindingAPI(subset.GetPrim()).ComputeBoundMaterial(purpose)
            assert bound.GetPath() == wear.GetPath(), (subset.GetPath(), purpose)


def test_paint_over_the_artists_material_reveals_it_where_worn(tmp_path):
    path = _wall(fx.make_textured(tmp_path), floor=True, under_material="bound")
    overlay = _processed(path)
    look, _ = _artist(path)
    artist = encode_srgb(np.clip(look.base_color, 0, 1))
    wear = _texture(overlay, "/Asset/Grid", "baseColor")[..., :3]
    calm, worn = _regions()
    # the paint covers the artist's look where nothing happened and reveals it where worn
    calm_corr = np.corrcoef(wear[calm][:, 0], artist[calm][:, 0])[0, 1]
    worn_corr = np.corrcoef(wear[worn][:, 0], artist[worn][:, 0])[0, 1]
    print("revealed", calm_corr, worn_corr)
    assert calm_corr < 0.3
    assert worn_corr > 0.5


def test_editing_the_artists_texture_re_derives_and_validate_reports_stale(tmp_path):
    path = _wall(fx.make_textured(tmp_path, transform=None), finish="bound")
    overlay = _processed(path)
    first = _texture(overlay, "/Asset/Grid", "baseColor")
    fx.write_image(tmp_path / "textured_diffuse.png", fx.gradient_stored)
    codes = [f.code for f in validate_file(path).findings]
    assert any("Stale" in c for c in codes), codes
    overlay = _processed(path)
    assert not np.array_equal(first, _texture(overlay, "/Asset/Grid", "baseColor"))


def test_bound_finish_and_bound_under_material_without_a_relationship_is_named(tmp_path):
    path = fx.make_textured(tmp_path)
    stage = Usd.Stage.Open(str(path))
    with pytest.raises(BoundTwiceError, match="BoundTwice"):
        apply_wear(stage, "/Asset", finish="bound", under_material="bound")
    # a relationship telling them apart makes it valid
    UsdShade.Material.Define(stage, "/Library/Wood")
    prim = apply_wear(
        stage,
        "/Asset",
        finish="bound",
        under_material="bound",
        under_material_material="/Library/Wood",
    )
    assert [str(t) for t in prim.GetRelationship("wear:underMaterial:material").GetTargets()] == [
        "/Library/Wood"
    ]
    with pytest.raises(SettingError, match="Material"):
        apply_wear(stage, "/Asset", finish="bound", finish_material="/Asset/Grid")


def test_apply_flags(tmp_path):
    from usdwear.cli import main

    path = fx.make_textured(tmp_path)
    stage = Usd.Stage.Open(str(path))
    library = UsdShade.Material.Define(stage, "/Library/Wood")
    assert library
    stage.GetRootLayer().Save()
    code = main(
        [
            "apply",
            "/Asset",
            str(path),
            "--finish",
            "bound",
            "--under-material",
            "bound",
            "--under-material-material",
            "/Library/Wood",
        ]
    )
    assert code == 0
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath("/Asset")
    assert prim.GetAttribute("wear:finish").Get() == "bound"
    assert prim.GetAttribute("wear:underMaterial").Get() == "bound"
    targets = prim.GetRelationship("wear:underMaterial:material").GetTargets()
    assert [str(t) for t in targets] == ["/Library/Wood"]
    assert main(["apply", "/Asset", str(path), "--finish", "gold"]) != 0


def _codes(path: Path) -> dict:
    found = {}
    for finding in validate_file(path).findings:
        found.setdefault(finding.code, []).append(finding)
    return found


def test_validate_names_an_unreadable_bound_material_and_its_fallback(tmp_path):
    path = _wall(fx.make_textured(tmp_path, transform=None), finish="bound")
    assert "WearBoundMaterialUnreadable" not in _codes(path)
    (tmp_path / "textured_diffuse.png").unlink()
    (finding,) = _codes(path)["WearBoundMaterialUnreadable"]
    assert finding.severity == "warning"
    assert finding.prim_path == "/Asset/Grid"
    assert "textured_diffuse.png" in finding.message and "wear:finish = bound" in finding.message
    # process goes ahead on the constant diffuse the message names
    _processed(path)


def test_validate_reports_bound_twice_and_process_refuses_it(tmp_path):
    path = _wall(fx.make_textured(tmp_path), finish="bound")
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:underMaterial").Set("bound")
    stage.GetRootLayer().Save()
    assert "WearBoundTwice" in _codes(path)
    with pytest.raises(BoundTwiceError):
        process(path, ProcessOptions())


def test_reoriented_normal_keeps_both_slopes():
    from usdwear.wear.relief import reoriented_normal

    flat = np.float32([[0.0, 0.0, 1.0]])
    tilted = np.float32([[0.6, 0.0, 0.8]])
    detail = np.float32([[0.0, 0.6, 0.8]])
    np.testing.assert_allclose(reoriented_normal(flat, detail), detail, atol=1e-6)
    np.testing.assert_allclose(reoriented_normal(tilted, flat), tilted, atol=1e-6)
    both = reoriented_normal(tilted, detail)[0]
    assert both[0] > 0.4 and both[1] > 0.4 and abs(np.linalg.norm(both) - 1) < 1e-5
    # an artist normal turned below the surface (a broken texel) still gives a unit normal
    for base in ([0.0, 0.0, -1.0], [0.6, 0.0, -0.8], [1.0, 0.0, 0.0]):
        out = reoriented_normal(np.float32([base]), detail)[0]
        assert np.all(np.isfinite(out)) and abs(np.linalg.norm(out) - 1) < 1e-5, base
    steep = reoriented_normal(np.float32([[0.9987, 0.0, 0.05]]), np.float32([[-0.6, 0.0, 0.8]]))
    assert steep[0, 2] > 0


def test_a_bound_finish_has_a_pattern_key_of_its_own():
    from usdwear.cache.patterns import pattern_key
    from usdwear.wear.parameters import WearParameters

    paint = pattern_key("bake", WearParameters())
    assert pattern_key("bake", WearParameters(bound=("finish",))) != paint
    assert pattern_key("bake", WearParameters(bound=("under",))) != paint


def test_the_artists_metallic_is_a_texture_both_contexts_read(tmp_path):
    path = _wall(fx.make_textured(tmp_path), finish="bound")
    overlay = _processed(path)
    look, _ = _artist(path)
    metallic = _texture(overlay, "/Asset/Grid", "metallic")
    metallic = metallic[..., 0] if metallic.ndim == 3 else metallic
    calm, _ = _regions()
    assert np.corrcoef(metallic[calm], look.metallic[calm])[0, 1] >= 0.9
    assert float(np.abs(metallic[calm] - look.metallic[calm]).mean()) <= 0.02
    stage = Usd.Stage.Open(str(overlay))
    material = UsdShade.Material(
        stage.GetPrimAtPath(contract.material_path("/Asset", "default", "Grid"))
    )
    files = []
    for context, name in (("", "metallic"), ("mtlx", "base_metalness")):
        surface = material.ComputeSurfaceSource(context)[0]
        (source,) = surface.GetInput(name).GetConnectedSources()[0]
        files.append(UsdShade.Shader(source.source.GetPrim()).GetInput("file").Get().resolvedPath)
    assert files[0] == files[1] and files[0].endswith(".metallic.png")
    found = _codes(overlay)
    errors = [f for fs in found.values() for f in fs if f.severity == "error"]
    assert not errors, errors
    assert "WearOutputContextsDiffer" not in found


def test_a_paint_finish_has_no_metallic_texture(tmp_path):
    overlay = _processed(_wall(fx.make_textured(tmp_path)))
    stage = Usd.Stage.Open(str(overlay))
    material = stage.GetPrimAtPath(contract.material_path("/Asset", "default", "Grid"))
    assert "metallic" not in material.GetCustomDataByKey(contract.PROVENANCE_KEY)["textures"]
    surface = UsdShade.Material(material).ComputeSurfaceSource("")[0]
    assert surface.GetInput("metallic").Get() == 0.0


def test_a_story_change_reads_the_artists_material_from_the_cache(tmp_path, monkeypatch):
    from usdwear.pipeline import bound

    path = _wall(fx.make_textured(tmp_path), finish="bound")
    first = _texture_names(_processed(path))
    stage = Usd.Stage.Open(str(path))
    apply_wear(stage, "/Asset", min_usage=0.1)  # every story re-derives; the bake stands
    stage.GetRootLayer().Save()

    def unexpected(*args, **kwargs):
        raise AssertionError("the material was read again")

    monkeypatch.setattr(bound, "read_source_look", unexpected)
    second = _texture_names(_processed(path))
    assert set(first) == set(second) and first != second  # re-derived under a new hash


def _texture_names(overlay: Path) -> dict:
    stage = Usd.Stage.Open(str(overlay))
    material = stage.GetPrimAtPath(contract.material_path("/Asset", "default", "Grid"))
    return dict(material.GetCustomDataByKey(contract.PROVENANCE_KEY)["textures"])


def test_a_resolving_mtlx_reference_is_a_note_and_a_missing_one_an_error(tmp_path):
    path = _wall(fx.make_knight(tmp_path), finish="bound")
    codes = _codes(path)
    # usd-core cannot compose the reference: USD's own validators would call the asset broken
    assert "usdValidation:CompositionErrorTest.CompositionError" not in codes
    assert not [c for c in codes if "InvalidResourcePath" in c]
    (note,) = codes["WearMtlxReadDirectly"]
    assert note.severity == "info" and note.prim_path == "/"
    assert "usdMtlx" in note.message and "knight.mtlx" in note.message
    assert "WearMtlxUnresolved" not in codes
    assert validate_file(path).passed

    # a binding to a material the document does not have is still USD's finding
    stage = Usd.Stage.Open(str(path))
    typo = UsdGeom.Mesh.Define(stage, "/Asset/Typo").GetPrim()
    UsdShade.MaterialBindingAPI.Apply(typo).GetDirectBindingRel().SetTargets(
        [Sdf.Path("/MaterialX/Materials/M_typo")]
    )
    stage.GetRootLayer().Save()
    assert [c for c in _codes(path) if "InvalidResourcePath" in c]
    stage.RemovePrim("/Asset/Typo")
    stage.GetRootLayer().Save()

    (tmp_path / "knight.mtlx").unlink()
    codes = _codes(path)
    (error,) = codes["WearMtlxUnresolved"]
    assert error.severity == "error" and error.prim_path == "/MaterialX"
    assert "knight.mtlx" in error.message
    assert "WearMtlxReadDirectly" not in codes
    assert not validate_file(path).passed


def test_a_glass_subset_keeps_its_opacity_in_both_contexts(tmp_path):
    path = fx.make_subsets(tmp_path)
    opaque = _processed(_wall(path, finish="bound"))
    with pytest.raises(KeyError):  # every material opaque: no opacity texture
        _texture(opaque, "/Asset/Grid", "opacity")

    stage = Usd.Stage.Open(str(path))
    glass = UsdShade.Shader(stage.GetPrimAtPath("/Asset/Looks/BottomLeft/Surface"))
    glass.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(0.3)
    stage.GetRootLayer().Save()
    overlay = _processed(path)
    opacity = _texture(overlay, "/Asset/Grid", "opacity")[..., 0]
    rows, cols = slice(int(N * 0.6), int(N * 0.9)), slice(int(N * 0.1), int(N * 0.35))
    # calm glass (usage 0, a wall: no dust settles) keeps its opacity; the opaque subsets stay 1
    assert np.abs(opacity[rows, cols] - 0.3).max() <= 1.5 / 255
    assert opacity[int(N * 0.1) : int(N * 0.4), cols].min() >= 254 / 255
    # both render contexts read the one opacity file
    wear_stage = Usd.Stage.Open(str(overlay))
    mesh = wear_stage.GetPrimAtPath("/Asset/Grid")
    material, _ = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial("full")
    files = {
        str(prim.GetAttribute("inputs:file").Get().path)
        for name in ("Opacity", "MtlxOpacity")
        for prim in [material.GetPrim().GetChild(name)]
    }
    assert len(files) == 1 and files.pop().endswith(".opacity.png")
    assert validate_file(overlay).passed


@pytest.mark.parametrize("asset", ["textured", "knight"])
def test_the_artists_look_inside_a_usdz_reads_as_beside_it(tmp_path, asset):
    """Textures and .mtlx documents are read through Ar: inside a package as on disk."""
    folder = tmp_path / "loose"
    made = fx.make_textured(folder) if asset == "textured" else fx.make_knight(folder)
    path = _wall(made, finish="bound")
    loose = _texture(_processed(path), _mesh_of(path), "baseColor")
    package = tmp_path / "packed" / f"{asset}.usdz"
    package.parent.mkdir()
    # the whole folder, stage first (UsdUtils' packager cannot see the files a .mtlx names)
    writer = Sdf.ZipFileWriter.CreateNew(str(package))
    for file in [path, *sorted(f for f in folder.rglob("*") if f.is_file() and f != path)]:
        if ".wear" not in file.name and "_wear" not in str(file.relative_to(folder)):
            writer.AddFile(str(file), file.relative_to(folder).as_posix())
    writer.Save()
    result = process(package, ProcessOptions())
    assert not result.errors, result.errors
    packed = _texture(package.with_name(f"{asset}.wear.usda"), _mesh_of(path), "baseColor")
    assert np.array_equal(packed, loose)
    # no composition error on the packaged .mtlx; the usdz spec itself has no .mtlx among the
    # file types a package may hold, which USD's own validator says (rightly)
    allowed = {"usdUtilsValidators:FileExtensionValidator.UnsupportedFileExtensionInPackage"}
    errors = {f.code for f in validate_file(package).findings if f.severity == "error"}
    assert errors <= (allowed if asset == "knight" else set()), errors


def test_validate_notes_a_texture_read_through_another_uv_set(tmp_path):
    path = _wall(fx.make_textured(tmp_path), finish="bound")  # its packed texture reads st1
    (note,) = _codes(path)["WearBoundTextureUVSet"]
    assert note.severity == "info" and note.prim_path == "/Asset/Grid"
    assert "st1" in note.message and "'st'" in note.message
    path = _wall(fx.make_knight(tmp_path / "knight"), finish="bound")  # texcoord index 0: st
    assert "WearBoundTextureUVSet" not in _codes(path)


def test_the_artists_occlusion_darkens_the_wear_occlusion_never_twice(tmp_path):
    path = _wall(fx.make_textured(tmp_path, transform=None), finish="bound")
    overlay = _processed(path)
    look, _ = _artist(path)
    assert look.occlusion is not None  # the packed texture's r: 0.6 + 0.4 t
    wear = _texture(overlay, "/Asset/Grid", "occlusion")[..., 0]
    calm, _ = _regions()
    # an open wall bakes AO near 1: the artist's darker occlusion is what shows, not a product
    np.testing.assert_allclose(wear[calm], np.clip(look.occlusion[calm], 0, 1), atol=2.5 / 255)
    assert (wear <= look.occlusion + 1.5 / 255).all()


def test_a_texcoord_of_index_0_reads_the_default_set_and_is_no_other_set(tmp_path):
    path = fx.make_knight(tmp_path)  # its image nodes read texcoord index 0
    stage = Usd.Stage.Open(str(path))
    mesh = stage.GetPrimAtPath("/Asset/Knight")
    primvars = UsdGeom.PrimvarsAPI(mesh)
    st = primvars.GetPrimvar("st")
    uv_map = primvars.CreatePrimvar("UVMap", st.GetTypeName(), st.GetInterpolation())
    uv_map.Set(st.Get())
    uv_map.SetIndices(st.GetIndices())
    primvars.RemovePrimvar("st")
    stage.GetRootLayer().Save()
    path = _wall(path, finish="bound", uv_set="UVMap")
    assert "WearBoundTextureUVSet" not in _codes(path)
