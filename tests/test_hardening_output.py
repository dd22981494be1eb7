"""The output folder under attack or misuse: usdwear deletes only regular files it can prove
it wrote, never through a link, never outside its texture folder, and never leaves partial or
stale output. One test per finding of the hardening issue (output side)."""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom
from stages import define_box, write_floor_and_block, write_usage_map

from usdwear import pipeline
from usdwear.cli import main
from usdwear.errors import OutputError
from usdwear.files.atomic import STALE_TEMP_SECONDS
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline import run as pipeline_run
from usdwear.schema import settings

FAST = dict(ao_rays=4)


@pytest.fixture
def shot(tmp_path):
    return write_floor_and_block(tmp_path / "shot")


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


def _textures_on_disk(shot: Path) -> set[str]:
    folder = shot.parent / "shot_wear"
    return {
        p.relative_to(shot.parent).as_posix()
        for p in folder.rglob("*.png")
        if ".cache" not in p.parts and not p.name.startswith(".")
    }


def _referenced(overlay: Path) -> set[str]:
    layer = Sdf.Layer.OpenAsAnonymous(str(overlay))
    from usdwear.output.author import previous_records

    return {p for r in previous_records(layer).values() for p in r.textures.values()}


# --- writes and deletes outside what usdwear owns --------------------------------------------


def test_a_linked_folder_inside_the_texture_folder_is_not_written_through(shot, tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "keep.png").write_bytes(b"someone else's")
    (shot.parent / "shot_wear").mkdir()
    (shot.parent / "shot_wear" / "Asset").symlink_to(outside, target_is_directory=True)
    code = main(["process", str(shot), "--rays", "4"])
    assert code == 2
    assert _snapshot(outside) == {"keep.png": hashlib.sha256(b"someone else's").hexdigest()}
    assert not shot.with_name("shot.wear.usda").exists()


def test_a_crafted_overlay_cannot_delete_files_outside_the_texture_folder(shot, tmp_path):
    assert not process(shot, ProcessOptions(**FAST)).errors
    overlay = shot.with_name("shot.wear.usda")
    outside = tmp_path / "shared_target"
    outside.mkdir()
    victim = outside / "X.0123456789ab.baseColor.png"
    victim.write_bytes(b"shared")
    (shot.parent / "shared").symlink_to(outside, target_is_directory=True)
    notes = shot.parent / "maps" / "Notes.0123456789ab.todo.png"
    notes.write_bytes(b"artist notes")
    text = overlay.read_text()
    first = next(iter(_referenced(overlay)))
    text = text.replace(f'"{first}"', '"shared/X.0123456789ab.baseColor.png"', 1)
    other = sorted(_referenced(overlay))[-1]
    text = text.replace(f'"{other}"', '"maps/Notes.0123456789ab.todo.png"', 1)
    overlay.write_text(text)
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.1, 0.9))
    assert not process(shot, ProcessOptions(force=True, **FAST)).errors
    assert victim.read_bytes() == b"shared"
    assert notes.read_bytes() == b"artist notes"


def test_a_texture_folder_linked_to_another_shows_folder_is_written_not_swept(shot, tmp_path):
    farm = tmp_path / "farm_storage"
    farm.mkdir()
    theirs = farm / "Asset" / "busy" / "Floor.0123456789ab.baseColor.png"
    theirs.parent.mkdir(parents=True)
    theirs.write_bytes(b"another show's")
    (shot.parent / "shot_wear").symlink_to(farm, target_is_directory=True)
    result = process(shot, ProcessOptions(**FAST))
    assert result.overlay_written and result.files_removed == 0
    assert theirs.read_bytes() == b"another show's"
    assert (farm / "Asset" / "busy").is_dir() and len(list(farm.rglob("*.png"))) == 17
    again = process(shot, ProcessOptions(force=True, **FAST))
    assert again.overlay_written and theirs.read_bytes() == b"another show's"


def test_a_planted_lock_link_creates_no_file(shot, tmp_path):
    target = tmp_path / "created_by_usdwear"
    folder = shot.parent / "shot_wear"
    folder.mkdir()
    (folder / ".active.lock").symlink_to(target)
    with pytest.raises(OutputError, match="symbolic link"):
        process(shot, ProcessOptions(**FAST))
    assert not target.exists()
    (folder / ".active.lock").unlink()
    (folder / ".shot.wear.usda.lock").symlink_to(target)
    assert main(["process", str(shot), "--rays", "4"]) == 2
    assert not target.exists()


def test_the_cache_clean_up_leaves_a_users_hidden_temp_files(shot, tmp_path):
    user = tmp_path / "my_folder"
    user.mkdir()
    old = time.time() - STALE_TEMP_SECONDS - 60
    for name in (".draft.tmp", ".report.a1b2c3d4.tmp", ".x.npz.a1b2c3d4.tmp"):
        (user / name).write_bytes(b"mine")
        os.utime(user / name, (old, old))
    assert not process(shot, ProcessOptions(cache_dir=user, **FAST)).errors
    assert {p.name for p in user.iterdir() if p.name.endswith(".tmp")} == {
        ".draft.tmp",
        ".report.a1b2c3d4.tmp",
        ".x.npz.a1b2c3d4.tmp",
    }


# --- behaviour that loses work -------------------------------------------------------------


def test_two_overlays_sharing_a_folder_keep_each_others_textures(shot):
    usda = shot.with_name("shot.wear.usda")
    usdc = shot.with_name("shot.wear.usdc")
    assert not process(shot, ProcessOptions(**FAST)).errors
    assert not process(shot, ProcessOptions(output=usdc, resolution=16, **FAST)).errors
    theirs = _referenced(usdc)
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.9, 0.9))
    assert not process(shot, ProcessOptions(**FAST)).errors  # usda replaces its busy set
    on_disk = _textures_on_disk(shot)
    assert theirs <= on_disk  # nothing the .usdc still uses was deleted
    assert _referenced(usda) <= on_disk


def test_a_failed_run_leaves_no_new_textures_behind(shot):
    assert not process(shot, ProcessOptions(**FAST)).errors
    before = _textures_on_disk(shot)
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.3, 0.3))
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/Asset/Block").CreateAttribute(
        "wear:story:quiet:usageMap", Sdf.ValueTypeNames.Asset
    ).Set(Sdf.AssetPath("./maps/missing.png"))
    stage.GetPrimAtPath("/Asset/Block").ApplyAPI("WearStoryAPI", "quiet")
    stage.Save()
    result = process(shot, ProcessOptions(**FAST))
    assert result.errors and not result.overlay_written
    assert _textures_on_disk(shot) == before  # the other meshes' new textures went again
    assert not list((shot.parent / "shot_wear").glob(".run-*.journal"))


def test_a_run_whose_inputs_moved_authors_nothing(shot, monkeypatch):
    assert not process(shot, ProcessOptions(**FAST)).errors
    overlay = shot.with_name("shot.wear.usda")
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.6, 0.6))
    real = pipeline_run.write_story
    edited = []

    def write_then_someone_edits(run, plan, channels, *tile, **how):
        real(run, plan, channels, *tile, **how)
        if not edited:  # the artist repaints while the slow run is still going
            edited.append(True)
            time.sleep(0.01)
            write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.1, 0.1))

    monkeypatch.setattr(pipeline_run, "write_story", write_then_someone_edits)
    slow = process(shot, ProcessOptions(**FAST))
    monkeypatch.setattr(pipeline_run, "write_story", real)
    assert not slow.overlay_written
    (error,) = slow.errors
    assert "busy.png changed on disk while this run was processing" in error
    assert "run usdwear process again" in error
    fresh = process(shot, ProcessOptions(**FAST))
    assert fresh.overlay_written and not fresh.errors
    assert _textures_on_disk(shot) == _referenced(overlay)  # the slow run's files are gone


# --- raw errors that become named ones -------------------------------------------------------


def test_a_folder_where_the_overlay_goes(shot, capsys):
    shot.with_name("shot.wear.usda").mkdir()
    assert main(["process", str(shot), "--rays", "4"]) == 2
    err = capsys.readouterr().err
    assert "is a folder" in err and "Traceback" not in err and len(err.splitlines()) == 1


def test_a_corrupt_overlay_is_regenerated_and_kept_aside(shot, caplog):
    overlay = shot.with_name("shot.wear.usda")
    overlay.write_bytes(b"#usda 1.0\n(\n  this is { not usd\n")
    result = process(shot, ProcessOptions(**FAST))
    assert result.overlay_written and not result.errors
    assert overlay.with_name("shot.wear.usda.corrupt").read_bytes().startswith(b"#usda 1.0\n(")
    assert Sdf.Layer.OpenAsAnonymous(str(overlay)) is not None
    assert any("shot.wear.usda.corrupt" in r.getMessage() for r in caplog.records)


def test_a_long_story_and_mesh_name_make_short_file_names(tmp_path):
    path = tmp_path / "long.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    deep = "/Asset/" + "/".join([f"Very_long_group_name_number_{i:02d}" for i in range(8)])
    define_box(stage, deep + "/Mesh_with_a_long_name_as_exported_by_a_dcc", (1, 1, 1), (0, 0, 0))
    write_usage_map(tmp_path / "u.png")
    settings.apply_wear(root, usage_map="./u.png", resolution=16)
    story = "s" * 64
    settings.apply_story(root, story)
    stage.Save()
    result = process(path, ProcessOptions(**FAST))
    assert result.overlay_written and not result.errors
    names = [p.name for p in (tmp_path / "long_wear").rglob("*.png")]
    assert len(names) == 4 and max(len(n) for n in names) < 200


def test_a_cache_dir_that_is_a_file(shot, tmp_path, capsys):
    cache = tmp_path / "cache_file"
    cache.write_bytes(b"x")
    assert main(["process", str(shot), "--rays", "4", "--cache-dir", str(cache)]) == 2
    err = capsys.readouterr().err
    assert "is a file" in err and "Traceback" not in err
    assert cache.read_bytes() == b"x"


def test_a_wear_root_with_no_meshes_is_a_named_error(tmp_path, capsys):
    path = tmp_path / "empty.usda"
    stage = Usd.Stage.CreateNew(str(path))
    root = UsdGeom.Xform.Define(stage, "/Empty").GetPrim()
    guide = define_box(stage, "/Empty/Guide", (1, 1, 1), (0, 0, 0))
    UsdGeom.Imageable(guide).CreatePurposeAttr(UsdGeom.Tokens.guide)
    settings.apply_wear(root)
    stage.Save()
    assert main(["process", str(path), "--rays", "4"]) == 1
    err = capsys.readouterr().err
    assert "</Empty> carries WearAPI but has no wear mesh" in err
    assert not (tmp_path / "empty.wear.usda").exists()


def test_pipeline_names_are_where_the_docs_say():
    assert pipeline.sweep_folder is pipeline_run.sweep_folder
