"""Whole scenes as wear roots (issue 14, part 2): meshes that are not rendered or cannot carry
a wear texture are skipped and listed, helper meshes do not block the scene, and
``process --keep-going`` authors what succeeded."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade
from stages import write_floor_and_block, write_shader_ball_scene

from usdwear.cli import main
from usdwear.output import author
from usdwear.pipeline import ProcessOptions, process
from usdwear.schema import settings
from usdwear.usd.uv_sets import _tiling
from usdwear.validate import validate_file

FAST = ["--rays", "4"]


def _errors(report) -> set[tuple[str, str]]:
    return {(f.prim_path, f.code) for f in report.findings if f.severity == "error"}


def _materials(overlay) -> dict:
    """(mesh, story) -> inputs hash of every material the overlay on disk holds."""
    layer, problem = author.overlay_on_disk(overlay)
    assert problem is None
    return {k: r.inputs_hash for k, r in author.previous_records(layer).items()}


def test_invisible_and_helper_meshes_are_skipped_and_listed_by_info(tmp_path, capsys):
    scene = write_shader_ball_scene(tmp_path)
    stage = Usd.Stage.Open(str(scene))
    skipped = []
    meshes = settings.wear_meshes(stage.GetPrimAtPath("/Scene"), skipped=skipped)
    assert [str(m.GetPath()) for m in meshes] == [
        "/Scene/Ball",
        "/Scene/Ground",
        "/Scene/Lights/Backplane",
    ]
    assert {str(m.GetPath()): why for m, why in skipped} == {
        "/Scene/Guide": "guide",
        "/Scene/Hidden/Box": "invisible",
    }

    assert main(["info", str(scene), "--json"]) == 0
    (root,) = json.loads(capsys.readouterr().out)["wear_roots"]
    assert [m["path"] for m in root["meshes"]] == ["/Scene/Ball"]
    reasons = {m["path"]: m["reason"] for m in root["skipped"]}
    assert reasons == {
        "/Scene/Guide": "guide",
        "/Scene/Hidden/Box": "invisible",
        "/Scene/Ground": "helper",
        "/Scene/Lights/Backplane": "helper",
    }
    assert main(["info", str(scene)]) == 0
    text = capsys.readouterr().out
    assert "skipped </Scene/Hidden/Box>: invisible" in text
    assert "skipped </Scene/Lights/Backplane>: it has no UV set" in text
    assert "skipped </Scene/Ground>: its UVs tile outside the 0-1 square" in text


def test_shader_ball_scene_processes_with_exit_0_and_adds_no_validation_errors(
    tmp_path, capsys, caplog
):
    scene = write_shader_ball_scene(tmp_path)
    before = _errors(validate_file(scene, builtins=False))
    assert main(["process", str(scene), *FAST]) == 0
    captured = capsys.readouterr()
    assert "2 helper meshes skipped" in captured.out
    assert "</Scene/Ground> WearMeshSkipped" in caplog.text
    assert "</Scene/Lights/Backplane> WearMeshSkipped" in caplog.text
    overlay = tmp_path / "scene.wear.usda"
    assert set(_materials(overlay)) == {("/Scene/Ball", "default")}
    composed = Usd.Stage.Open(str(overlay))
    bound = UsdShade.MaterialBindingAPI(composed.GetPrimAtPath("/Scene/Ball"))
    assert str(bound.ComputeBoundMaterial()[0].GetPath()).startswith("/Scene/WearMaterials/")
    after = validate_file(scene, builtins=False)
    assert _errors(after) <= before
    assert {f.prim_path for f in after.findings if f.code == "WearMeshSkipped"} == {
        "/Scene/Ground",
        "/Scene/Lights/Backplane",
    }
    assert _errors(validate_file(overlay, builtins=False)) <= before
    # a warm run: nothing written, still exit 0
    assert main(["process", str(scene), *FAST, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["textures_written"] == 0 and summary["errors"] == []
    assert len(summary["warnings"]) == 2


def _auto_uv_meshes(overlay) -> set[str]:
    """Meshes the overlay authors primvars:wear:st (automatic UVs) on."""
    stage = Usd.Stage.Open(str(overlay))
    return {
        str(p.GetPath())
        for p in stage.Traverse()
        if p.IsA(UsdGeom.Mesh) and UsdGeom.PrimvarsAPI(p).HasPrimvar("wear:st")
    }


def test_a_targeted_helper_mesh_gets_automatic_uvs(tmp_path, capsys, caplog):
    scene = write_shader_ball_scene(tmp_path)
    overlay = tmp_path / "scene.wear.usda"
    # --only naming the mesh itself
    assert main(["process", str(scene), *FAST, "--only", "/Scene/Ground"]) == 0
    assert "</Scene/Ground> WearAutoUV" in caplog.text
    assert _auto_uv_meshes(overlay) == {"/Scene/Ground"}
    # WearAPI on the mesh itself; the ground, not targeted now, is skipped again
    caplog.clear()
    stage = Usd.Stage.Open(str(scene))
    settings.apply_wear(stage.GetPrimAtPath("/Scene/Lights/Backplane"))
    stage.Save()
    assert main(["process", str(scene), *FAST]) == 0
    assert "</Scene/Lights/Backplane> WearAutoUV" in caplog.text
    assert "</Scene/Ground> WearMeshSkipped" in caplog.text
    assert _auto_uv_meshes(overlay) == {"/Scene/Lights/Backplane"}
    assert ("/Scene/Ground", "default") not in _materials(overlay)


def test_auto_uv_off_keeps_unusable_uvs_errors(tmp_path, capsys):
    scene = write_shader_ball_scene(tmp_path)
    stage = Usd.Stage.Open(str(scene))
    root = stage.GetPrimAtPath("/Scene")
    root.CreateAttribute("wear:autoUV", Sdf.ValueTypeNames.Bool).Set(False)
    stage.Save()
    assert main(["process", str(scene), *FAST]) == 1
    err = capsys.readouterr().err
    assert "</Scene/Ground> WearUVOutOfRange" in err
    assert "</Scene/Lights/Backplane> WearMissingUVs" in err


def test_a_root_of_helper_meshes_only_gets_automatic_uvs(tmp_path, capsys):
    scene = write_shader_ball_scene(tmp_path)
    stage = Usd.Stage.Open(str(scene))
    stage.RemovePrim("/Scene/Ball")
    stage.Save()
    report = validate_file(scene, builtins=False)
    assert not _errors(report)
    warned = {(f.prim_path, f.code) for f in report.findings}
    assert {("/Scene/Ground", "WearAutoUV"), ("/Scene/Lights/Backplane", "WearAutoUV")} <= warned
    assert main(["process", str(scene), *FAST]) == 0
    assert "2 meshes with automatic UVs" in capsys.readouterr().out
    overlay = tmp_path / "scene.wear.usda"
    assert _auto_uv_meshes(overlay) == {"/Scene/Ground", "/Scene/Lights/Backplane"}
    assert not _errors(validate_file(overlay, builtins=False))


def test_udim_and_non_finite_uvs_are_not_helper_layouts():
    def tri(*uv):
        return np.asarray([uv], np.float32)

    assert _tiling(tri((-1, -1), (1, -1), (1, 1)))  # a ground grid
    assert _tiling(tri((0.5, 0.5), (1.5, 0.5), (1.5, 1.5)))  # across a tile border
    assert not _tiling(tri((1.1, 0.1), (1.9, 0.1), (1.9, 0.9)))  # inside UDIM tile 1002
    assert not _tiling(tri((np.nan, 0), (1, 0), (1, 1)))


def _break_block(shot) -> None:
    """The block's own usage map names a file that does not exist: it cannot be processed."""
    stage = Usd.Stage.Open(str(shot))
    block = stage.GetPrimAtPath("/Asset/Block")
    block.CreateAttribute("wear:usageMap", Sdf.ValueTypeNames.Asset).Set("./maps/missing.png")
    stage.Save()


def _files(folder) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*.png")}


def test_keep_going_authors_the_others_and_keeps_the_failed_meshs_material(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path)
    overlay, textures = tmp_path / "shot.wear.usda", tmp_path / "shot_wear"
    assert main(["process", str(shot), *FAST]) == 0
    first = _materials(overlay)
    first_layer, _ = author.overlay_on_disk(overlay)
    block_files = {
        p for (mesh, _), r in author.previous_records(first_layer).items()
        if mesh == "/Asset/Block" for p in r.textures.values()
    }  # fmt: skip
    assert len(block_files) == 8
    _break_block(shot)
    first_bytes = overlay.read_bytes()
    files_before = _files(textures)

    # the default stays all or nothing: nothing authored, this run's textures swept
    assert main(["process", str(shot), *FAST, "--resolution", "16"]) == 1
    captured = capsys.readouterr()
    assert "</Asset/Block> wear:usageMap" in captured.err and "NOT updated" in captured.out
    assert overlay.read_bytes() == first_bytes
    assert _files(textures) == files_before

    # --keep-going: the floor at its new resolution, the block keeps its previous material
    assert main(["process", str(shot), *FAST, "--resolution", "16", "--keep-going"]) == 1
    captured = capsys.readouterr()
    assert "</Asset/Block> wear:usageMap" in captured.err
    assert "--keep-going" in captured.out and "NOT updated" not in captured.out
    second = _materials(overlay)
    assert set(second) == set(first)
    for story in ("busy", "quiet"):
        assert second["/Asset/Floor", story] != first["/Asset/Floor", story]
        assert second["/Asset/Block", story] == first["/Asset/Block", story]
    assert all((tmp_path / p).is_file() for p in block_files)
    assert not any("Floor." + first["/Asset/Floor", "busy"][:12] in p for p in _files(textures))
    # the kept textures survive a later run's sweep too
    assert main(["process", str(shot), *FAST, "--resolution", "16", "--keep-going"]) == 1
    assert all((tmp_path / p).is_file() for p in block_files)
    capsys.readouterr()


def test_keep_going_without_a_previous_material_shows_the_asset_as_authored(tmp_path):
    shot = write_floor_and_block(tmp_path)
    _break_block(shot)
    result = process(shot, ProcessOptions(ao_rays=4, keep_going=True))
    assert result.overlay_written
    assert len(result.errors) == 1 and result.errors[0].startswith("</Asset/Block>")
    overlay = tmp_path / "shot.wear.usda"
    assert {mesh for mesh, _ in _materials(overlay)} == {"/Asset/Floor"}
    composed = Usd.Stage.Open(str(overlay))
    for story in ("busy", "quiet"):
        composed.GetPrimAtPath("/Asset").GetVariantSet("wearStory").SetVariantSelection(story)
        block = UsdShade.MaterialBindingAPI(composed.GetPrimAtPath("/Asset/Block"))
        assert str(block.ComputeBoundMaterial()[0].GetPath()) == "/Asset/Looks/Artist"
        floor = UsdShade.MaterialBindingAPI(composed.GetPrimAtPath("/Asset/Floor"))
        assert "/WearMaterials/" in str(floor.ComputeBoundMaterial()[0].GetPath())
    report = validate_file(shot, builtins=False)
    assert ("/Asset/Block", "WearOutputMissing") in _errors(report)


def test_keep_going_with_a_non_finite_usage_primvar(tmp_path):
    shot = write_floor_and_block(tmp_path)
    stage = Usd.Stage.Open(str(shot))
    block = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Asset/Block"))
    primvar = block.CreatePrimvar("wear:usage", Sdf.ValueTypeNames.FloatArray)
    primvar.SetInterpolation(UsdGeom.Tokens.constant)
    primvar.Set([float("nan")])
    for story in ("busy", "quiet"):  # no usage map: the primvar is what the stories read
        stage.GetPrimAtPath("/Asset").GetAttribute(
            settings.story_attribute(story, "usageMap")
        ).Clear()
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:usageMap").Clear()
    stage.Save()
    result = process(shot, ProcessOptions(ao_rays=4, keep_going=True))
    assert any("/Asset/Block" in e for e in result.errors), result.errors
    assert result.overlay_written
    assert {m for m, _ in _materials(tmp_path / "shot.wear.usda")} == {"/Asset/Floor"}


def test_keep_going_is_in_process_help(capsys):
    with pytest.raises(SystemExit):
        main(["process", "--help"])
    out = capsys.readouterr().out
    assert "--keep-going" in out and "WearMeshSkipped" in out
