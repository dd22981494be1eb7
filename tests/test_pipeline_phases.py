"""The phases of ``process`` called one by one, ``process`` on a live stage, and the look's
numbers in the hashes."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade
from stages import write_floor_and_block, write_usage_map

import usdwear
from usdwear import pipeline
from usdwear.errors import UsageError
from usdwear.look import DEFAULT_LOOK
from usdwear.output import folder as output_folder

FAST = dict(ao_rays=4, resolution=32)


def _tree(folder: Path) -> dict[str, str]:
    """relative path -> sha256 of every file under ``folder`` but the caches and locks."""
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and ".cache" not in p.parts and not p.name.endswith(".lock")
    }


def _output(shot: Path) -> dict[str, str]:
    return _tree(shot.parent)


def test_the_phases_one_by_one_give_the_bytes_of_process(tmp_path):
    whole = write_floor_and_block(tmp_path / "whole")
    phased = write_floor_and_block(tmp_path / "phased")
    assert not usdwear.process(whole, usdwear.ProcessOptions(**FAST)).errors

    run = pipeline.open_run(phased, pipeline.ProcessOptions(**FAST))
    roots, errors = pipeline.collect_meshes(run)
    assert not errors
    records = {}
    active = output_folder.ActiveRun(run.real_folder)
    run.journal = output_folder.Journal(run.real_folder)  # what it writes, before it writes
    for root in roots:
        for task in root.meshes:
            key = pipeline.mesh_bake_key(run, task)
            baked = pipeline.bake_mesh_maps(run, task, key)
            for story in root.stories:
                plan = pipeline.plan_story(run, root, task, story, key)
                assert plan.needs_write
                channels = pipeline.derive_story(run, task, story, baked)
                pipeline.write_story(run, plan, channels)
                records[task.mesh_path, story] = plan.result
    with output_folder.overlay_lock(run.overlay):
        pipeline.author_output(run, roots, records)
    run.journal.close()
    assert pipeline.sweep_folder(run, active) == 0  # removes only the finished journal
    active.close()

    expected = _output(whole)
    textures = [p for p in expected if p.startswith("shot_wear/") and p.endswith(".png")]
    assert len(textures) == 16  # 2 meshes x 2 stories x 4 channels
    assert _output(phased) == expected


def test_process_takes_a_live_stage(tmp_path):
    by_path = write_floor_and_block(tmp_path / "by_path")
    live = write_floor_and_block(tmp_path / "live")
    usdwear.process(by_path, usdwear.ProcessOptions(**FAST))
    stage = Usd.Stage.Open(str(live))
    result = usdwear.process(stage, usdwear.ProcessOptions(**FAST))
    assert result.overlay_written and not result.errors
    assert _output(live) == _output(by_path)
    assert Path(result.overlay) == live.with_name("shot.wear.usda")


def test_a_live_stage_in_memory_needs_an_output_path(tmp_path):
    source = write_floor_and_block(tmp_path / "src")
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().TransferContent(Sdf.Layer.FindOrOpen(str(source)))
    with pytest.raises(UsageError, match="anonymous.*output"):
        usdwear.process(stage, usdwear.ProcessOptions(**FAST))
    # usage maps are relative to the source's folder: give them absolute paths in memory
    for prim in stage.Traverse():
        for attr in prim.GetAttributes():
            value = attr.Get()
            if isinstance(value, Sdf.AssetPath) and value.path.startswith("./"):
                attr.Set(Sdf.AssetPath(str(source.parent / value.path)))
    overlay = tmp_path / "out" / "session.wear.usda"
    result = usdwear.process(stage, usdwear.ProcessOptions(output=overlay, **FAST))
    assert result.overlay_written and not result.errors
    layer = Sdf.Layer.FindOrOpen(str(overlay))
    assert list(layer.subLayerPaths) == []  # nothing on disk to sublayer
    # the DCC puts the overlay over its own layer stack, and the wear materials bind
    stage.GetRootLayer().subLayerPaths.insert(0, str(overlay))
    stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory").SetVariantSelection("busy")
    block = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath("/Asset/Block"))
    assert block.ComputeBoundMaterial()[0].GetPath() == "/Asset/WearMaterials/busy/Block"


def test_a_changed_look_number_changes_the_hash_and_the_textures(tmp_path):
    shot = write_floor_and_block(tmp_path / "shot")
    first = usdwear.process(shot, usdwear.ProcessOptions(**FAST))
    darker = dataclasses.replace(
        DEFAULT_LOOK,
        dust=dataclasses.replace(DEFAULT_LOOK.dust, amount=DEFAULT_LOOK.dust.amount * 0.5),
    )
    second = usdwear.process(shot, usdwear.ProcessOptions(look=darker, **FAST))
    before = {(r.mesh_path, r.story): r for r in first.results}
    after = {(r.mesh_path, r.story): r for r in second.results}
    assert second.textures_written == 16 and second.textures_skipped == 0
    for key, record in after.items():
        assert record.inputs_hash != before[key].inputs_hash
        assert set(record.textures.values()).isdisjoint(before[key].textures.values())
    # no look given: the look the overlay records (as --only runs and validate read it)
    kept = usdwear.process(shot, usdwear.ProcessOptions(**FAST))
    assert kept.textures_written == 0 and kept.textures_skipped == 16
    report = usdwear.validate_file(shot, strict=True)
    assert "WearOutputStale" not in {f.code for f in report.findings}  # the look is recorded
    # and back: the default look's hashes again, every texture re-derived from the caches
    third = usdwear.process(shot, usdwear.ProcessOptions(look=DEFAULT_LOOK, **FAST))
    again = {(r.mesh_path, r.story): r.inputs_hash for r in third.results}
    assert again == {k: r.inputs_hash for k, r in before.items()}
    assert third.bakes_cached == 2


def test_import_after_a_stage_was_opened_warns_and_never_raises():
    code = (
        "from pxr import Usd\n"
        "Usd.Stage.CreateInMemory().DefinePrim('/A', 'Xform')\n"  # initialises the registry
        "import usdwear\n"
        "try:\n"
        "    usdwear.apply_wear(Usd.Stage.CreateInMemory(), '/A')\n"
        "except usdwear.errors.SchemaRegistrationError as error:\n"
        "    print('named:', type(error).__name__)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert "PXR_PLUGINPATH_NAME=" in result.stderr  # what to set, said at import
    assert "named: SchemaRegistrationError" in result.stdout


def test_apply_wear_is_the_python_twin_of_apply():
    stage = Usd.Stage.CreateInMemory()
    stage.DefinePrim("/Asset", "Xform")
    prim = usdwear.apply_wear(
        stage, "/Asset", under_material="wood", stairs=True, story="busy", story_usage_scale=0.5
    )
    assert prim.HasAPI("WearAPI") and prim.HasAPI("WearStoryAPI", "busy")
    assert prim.GetAttribute("wear:underMaterial").Get() == "wood"
    assert prim.GetAttribute("wear:story:busy:usageScale").Get() == 0.5
    with pytest.raises(usdwear.errors.StageError, match="no such prim"):
        usdwear.apply_wear(stage, "/Asest")
    with pytest.raises(usdwear.errors.SettingError, match="wear:minUsage"):
        usdwear.apply_wear(stage, "/Asset", min_usage=1.5)


def test_the_public_names():
    assert {"process", "ProcessOptions", "ProcessResult", "apply_wear"} <= set(dir(usdwear))
    assert {"validate_stage", "validate_file"} <= set(dir(usdwear))
    assert usdwear.ProcessOptions is pipeline.ProcessOptions
    with pytest.raises(AttributeError):
        usdwear.no_such_name  # noqa: B018


def test_a_kernel_error_names_the_prim_and_the_attribute(tmp_path):
    shot = write_floor_and_block(tmp_path / "shot")
    stage = Usd.Stage.Open(str(shot))
    block = stage.GetPrimAtPath("/Asset/Block")
    block.CreateAttribute("wear:usageMap", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(""))
    points = len(block.GetAttribute("points").Get())
    usage = [0.5] * points
    usage[0] = float("nan")
    primvar = UsdGeom.PrimvarsAPI(block).CreatePrimvar(
        "wear:usage", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex
    )
    primvar.Set(usage)
    stage.Save()
    result = usdwear.process(shot, usdwear.ProcessOptions(**FAST))
    assert not result.overlay_written
    (error,) = result.errors
    assert error.startswith("</Asset/Block> primvars:wear:usage = 'non-finite values'")


def test_a_live_stage_that_shows_its_overlay_can_be_processed_again(tmp_path):
    shot = write_floor_and_block(tmp_path / "shot")
    stage = Usd.Stage.Open(str(shot))
    first = usdwear.process(stage, usdwear.ProcessOptions(**FAST))
    overlay = Path(first.overlay)
    # the DCC shows the wear: the overlay goes into the session layer, over the asset
    stage.GetSessionLayer().subLayerPaths.append(str(overlay))
    stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory").SetVariantSelection("busy")
    block = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath("/Asset/Block"))
    assert block.ComputeBoundMaterial()[0].GetPath() == "/Asset/WearMaterials/busy/Block"
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.2, 0.8))
    again = usdwear.process(stage, usdwear.ProcessOptions(**FAST))
    assert again.overlay_written and not again.errors and again.textures_written == 8
    # the stage shows the new output: unmuted, reloaded
    assert not stage.IsLayerMuted(Sdf.Layer.FindOrOpen(str(overlay)).identifier)
    material = block.ComputeBoundMaterial()[0]
    file = material.GetPrim().GetChild("BaseColor").GetAttribute("inputs:file").Get().path
    new = {r.textures["baseColor"] for r in again.results if r.mesh_path == "/Asset/Block"}
    assert any(file.endswith(Path(p).name) for p in new)
