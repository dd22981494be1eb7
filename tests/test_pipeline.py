"""End to end: ``usdwear process`` on small stages written to disk."""

from __future__ import annotations

import hashlib
import shutil

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdValidation
from stages import write_floor_and_block, write_usage_map

from usdwear import pipeline
from usdwear.cli import main
from usdwear.errors import UsageError, UsdwearError
from usdwear.output import folder as output_folder
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline import run as pipeline_run
from usdwear.validate.registry import unknowable_mtlx_error

FAST = dict(ao_rays=4)


def _digest_tree(folder):
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and ".cache" not in p.parts
    }


def _bound(stage, mesh):
    material, _ = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(mesh)).ComputeBoundMaterial()
    return material


def _builtin_validators():
    registry = UsdValidation.ValidationRegistry()
    return [
        v
        for v in registry.GetOrLoadAllValidators()
        if not v.GetMetadata().name.startswith("usdwear")
    ]


def _builtin_errors(context, stage) -> list:
    """Errors of the built-in validators, but for the MaterialX node ids of the output that a
    USD without UsdMtlx (usd-core) cannot know (docs/output_contract.md)."""
    return [e for e in context.Validate(stage) if not unknowable_mtlx_error(stage, e)]


@pytest.fixture
def shot(tmp_path):
    return write_floor_and_block(tmp_path / "shot")


@pytest.mark.parametrize("purpose", ["preview", "full"])
def test_wear_beats_a_direct_binding_of_any_material_purpose(shot, purpose):
    stage = Usd.Stage.Open(str(shot))
    look = UsdShade.Material.Define(stage, f"/Asset/Looks/{purpose.title()}Look")
    UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath("/Asset/Block")).Bind(
        look, materialPurpose=purpose
    )
    stage.Save()
    assert not process(shot, ProcessOptions(**FAST)).errors
    overlay = Usd.Stage.Open(str(shot.with_name("shot.wear.usda")))
    block = UsdShade.MaterialBindingAPI(overlay.GetPrimAtPath("/Asset/Block"))
    variants = overlay.GetPrimAtPath("/Asset").GetVariantSet("wearStory")
    for story in ("busy", "quiet"):
        variants.SetVariantSelection(story)
        for asked in (UsdShade.Tokens.allPurpose, UsdShade.Tokens.preview, UsdShade.Tokens.full):
            bound = block.ComputeBoundMaterial(materialPurpose=asked)[0].GetPath()
            assert bound == f"/Asset/WearMaterials/{story}/Block", (story, asked)
    variants.SetVariantSelection("none")  # the asset as authored, purposes and all
    assert block.ComputeBoundMaterial(materialPurpose=purpose)[0].GetPath() == look.GetPath()
    assert block.ComputeBoundMaterial()[0].GetPath() == "/Asset/Looks/Artist"


def test_the_sweep_checks_for_sibling_overlays_only_once_it_is_alone(shot, monkeypatch):
    process(shot, ProcessOptions(**FAST))
    orphan = shot.parent / "shot_wear" / "Asset" / "busy" / "Floor.0123456789ab.baseColor.png"
    orphan.write_bytes(b"a sibling overlay's texture")
    real_alone = output_folder.ActiveRun.alone

    def sibling_lands_meanwhile(self):
        # the sibling run (shot.wear.usdc, same folder) authors and ends while we wait
        shot.with_name("shot.wear.usdc").write_bytes(b"")
        return real_alone(self)

    monkeypatch.setattr(output_folder.ActiveRun, "alone", sibling_lands_meanwhile)
    assert process(shot, ProcessOptions(force=True, **FAST)).files_removed == 0
    assert orphan.is_file()


def test_process_adds_only_the_overlay_and_its_folder_beside_the_stage(shot):
    before = {p.name for p in shot.parent.iterdir()}
    assert not process(shot, ProcessOptions(**FAST)).errors
    added = {p.name for p in shot.parent.iterdir()} - before
    assert added == {"shot.wear.usda", "shot_wear"}  # no lock or temp file beside the stage


def test_every_variant_binds_its_story_materials(shot):
    result = process(shot, ProcessOptions(**FAST))
    assert not result.errors
    overlay = shot.with_name("shot.wear.usda")
    stage = Usd.Stage.Open(str(overlay))
    variants = stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory")
    assert variants.GetVariantNames() == ["busy", "none", "quiet"]
    assert variants.GetVariantSelection() == "busy"  # no wear:defaultStory: first story
    for story in ("busy", "quiet"):
        variants.SetVariantSelection(story)
        for mesh in ("/Asset/Floor", "/Asset/Block"):
            material = _bound(stage, mesh)
            assert material.GetPath() == f"/Asset/WearMaterials/{story}/{mesh.split('/')[-1]}"
            for shader in ("BaseColor", "Roughness", "Normal", "Occlusion"):
                file_input = UsdShade.Shader(material.GetPrim().GetChild(shader)).GetInput("file")
                resolved = file_input.Get().resolvedPath
                assert resolved and resolved.endswith(".png"), (story, mesh, shader)
    variants.SetVariantSelection("none")
    for mesh in ("/Asset/Floor", "/Asset/Block"):
        assert _bound(stage, mesh).GetPath() == "/Asset/Looks/Artist"


def test_overlay_copies_metadata_and_passes_builtin_validators(tmp_path):
    shot = write_floor_and_block(tmp_path / "yup", up_axis="Y", meters_per_unit=0.01)
    process(shot, ProcessOptions(**FAST))
    stage = Usd.Stage.Open(str(shot.with_name("shot.wear.usda")))
    layer = stage.GetRootLayer()
    assert layer.pseudoRoot.GetInfo("upAxis") == "Y"
    assert layer.pseudoRoot.GetInfo("metersPerUnit") == 0.01
    assert layer.defaultPrim == "Asset"
    context = UsdValidation.ValidationContext(_builtin_validators())
    variants = stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory")
    for story in variants.GetVariantNames():
        variants.SetVariantSelection(story)
        errors = _builtin_errors(context, stage)
        assert not errors, (story, [e.GetMessage() for e in errors])


def test_source_is_byte_identical_and_rerun_writes_nothing(shot):
    before = _digest_tree(shot.parent / "maps") | {
        "shot.usda": hashlib.sha256(shot.read_bytes()).hexdigest()
    }
    first = process(shot, ProcessOptions(**FAST))
    assert first.textures_written == 2 * 2 * 4 and first.textures_skipped == 0
    overlay_bytes = shot.with_name("shot.wear.usda").read_bytes()
    second = process(shot, ProcessOptions(**FAST))
    assert second.textures_written == 0 and second.textures_skipped == 16
    assert second.bakes_computed == 0 and second.bakes_cached == 0  # no bake even loaded
    assert shot.with_name("shot.wear.usda").read_bytes() == overlay_bytes
    after = _digest_tree(shot.parent / "maps") | {
        "shot.usda": hashlib.sha256(shot.read_bytes()).hexdigest()
    }
    assert after == before


def test_cached_bakes_and_patterns_give_the_same_bytes(shot):
    process(shot, ProcessOptions(**FAST))
    cold = _digest_tree(shot.parent / "shot_wear")
    forced = process(shot, ProcessOptions(force=True, **FAST))
    assert forced.bakes_cached == 2 and forced.textures_written == 16
    assert _digest_tree(shot.parent / "shot_wear") == cold


def test_edited_usage_map_rederives_only_that_story(shot):
    process(shot, ProcessOptions(**FAST))
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.2, 0.2))
    result = process(shot, ProcessOptions(**FAST))
    written = {(r.mesh_path, r.story) for r in result.results if r.written}
    assert written == {("/Asset/Floor", "busy"), ("/Asset/Block", "busy")}
    assert result.textures_written == 8 and result.textures_skipped == 8
    assert result.bakes_cached == 2 and result.bakes_computed == 0  # bakes from the cache
    # the old busy textures are gone, every referenced one exists
    folder = shot.parent / "shot_wear"
    referenced = {p for r in result.results for p in r.textures.values()}
    on_disk = {f"shot_wear/{k}" for k in _digest_tree(folder) if k.endswith(".png")}
    assert on_disk == referenced


def test_same_bytes_whatever_the_number_of_jobs(tmp_path):
    one = write_floor_and_block(tmp_path / "one")
    two = write_floor_and_block(tmp_path / "two")
    process(one, ProcessOptions(jobs=1, **FAST))
    process(two, ProcessOptions(jobs=2, **FAST))
    assert _digest_tree(one.parent / "shot_wear") == _digest_tree(two.parent / "shot_wear")
    assert (
        one.with_name("shot.wear.usda").read_bytes() == two.with_name("shot.wear.usda").read_bytes()
    )


def test_moved_output_still_resolves(shot, tmp_path):
    process(shot, ProcessOptions(**FAST))
    moved = tmp_path / "moved"
    shutil.copytree(shot.parent, moved)
    shutil.rmtree(shot.parent)
    stage = Usd.Stage.Open(str(moved / "shot.wear.usda"))
    material = _bound(stage, "/Asset/Block")
    file_value = UsdShade.Shader(material.GetPrim().GetChild("BaseColor")).GetInput("file").Get()
    assert file_value.resolvedPath.startswith(str(moved))


def _wait_for_writers(folder, seconds: float = 20.0) -> None:
    """Until no aborted run still holds the folder's activity lock (its threads ended)."""
    import time

    probe = output_folder.ActiveRun(folder)
    try:
        deadline = time.monotonic() + seconds
        while not probe.alone() and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        probe.close()


def test_interrupted_run_keeps_previous_output(shot, monkeypatch):
    process(shot, ProcessOptions(**FAST))
    overlay = shot.with_name("shot.wear.usda")
    previous_overlay = overlay.read_bytes()
    previous_files = _digest_tree(shot.parent / "shot_wear")
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.8, 0.3))

    import usdwear.pipeline.write as textures  # the write phase's own name for it

    real_write = textures.write_texture
    calls = []

    def dying_write(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == 3:
            raise KeyboardInterrupt  # the farm kills the job mid-way
        return real_write(*args, **kwargs)

    monkeypatch.setattr(textures, "write_texture", dying_write)
    with pytest.raises(KeyboardInterrupt):
        process(shot, ProcessOptions(**FAST))
    _wait_for_writers(shot.parent / "shot_wear")  # a worker may still be finishing a file
    monkeypatch.setattr(textures, "write_texture", real_write)
    assert overlay.read_bytes() == previous_overlay
    now = _digest_tree(shot.parent / "shot_wear")
    for name, digest in previous_files.items():
        assert now[name] == digest  # every file the previous overlay uses is intact
    assert not [n for n in now if ".tmp" in n]
    result = process(shot, ProcessOptions(**FAST))  # the next run completes
    assert not result.errors and result.textures_written == 8


def _kill_after_writes(monkeypatch, count: int) -> None:
    import usdwear.pipeline.write as textures  # the write phase's own name for it

    real_write = textures.write_texture
    calls = []

    def dying_write(*args, **kwargs):
        calls.append(args[0])
        if len(calls) > count:
            raise KeyboardInterrupt  # the farm kills the job mid-way
        return real_write(*args, **kwargs)

    monkeypatch.setattr(textures, "write_texture", dying_write)


def test_next_complete_run_sweeps_what_killed_runs_left(shot, monkeypatch):
    process(shot, ProcessOptions(**FAST))
    folder = shot.parent / "shot_wear"
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.8, 0.3))
    with monkeypatch.context() as patch:
        _kill_after_writes(patch, 4)  # one whole texture set of the new busy map lands
        with pytest.raises(KeyboardInterrupt):
            process(shot, ProcessOptions(**FAST))
    story = folder / "Asset" / "busy"
    (journal,) = folder.glob(".run-*.journal")  # the killed run's list of what it wrote
    written = [w for w in journal.read_text().split() if (folder / w).is_file()]
    assert len(written) == 4  # it named the next set too before it was killed writing it
    stem, _, ext = written[-1].rpartition("/")[2].rpartition(".")
    temp = story / f".{stem}.tmp-4242-17.{ext}"  # a SIGKILL'ed write of a journaled file
    temp.write_bytes(b"half a png")
    unproven = story / "Floor.0123456789ab.baseColor.png"  # usdwear's name, in no journal
    unproven.write_bytes(b"not proven ours")
    artist = [story / "reference.png", story / "notes.txt", folder / "Asset" / "mine" / "a.png"]
    artist.append(unproven)
    for path in artist:
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(b"the artist's")
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.2, 0.6))  # story changes again

    result = process(shot, ProcessOptions(**FAST))
    assert not result.errors and result.textures_written == 8
    # the killed run's four journaled textures (no overlay took them) and the temp file of one
    assert result.files_removed == 5
    assert not temp.exists() and not list(folder.glob(".run-*.journal"))
    referenced = {p for r in result.results for p in r.textures.values()}
    on_disk = {
        str(p.relative_to(shot.parent))
        for p in folder.rglob("*")
        if p.is_file() and ".cache" not in p.parts and not p.name.startswith(".")
    }
    assert on_disk == referenced | {str(p.relative_to(shot.parent)) for p in artist}


def test_no_sweep_while_another_run_is_active_or_overlays_share_the_folder(shot, monkeypatch):
    process(shot, ProcessOptions(**FAST))
    folder = shot.parent / "shot_wear"
    orphan = folder / "Asset" / "busy" / "Floor.0123456789ab.baseColor.png"
    orphan.write_bytes(b"from a killed run")
    # the killed run's journal names it: the proof that usdwear wrote it
    (folder / ".run-farm-4242-1.journal").write_text(
        "Asset/busy/Floor.0123456789ab.baseColor.png\n"
    )
    other = output_folder.ActiveRun(folder)  # a concurrent run (of any overlay), still writing
    assert process(shot, ProcessOptions(force=True, **FAST)).files_removed == 0
    assert orphan.is_file()
    other.close()
    # a second overlay writing into the same folder (shot.wear.usdc -> shot_wear as well)
    # that cannot be read: what it references is unknown, so nothing is deleted
    sibling = shot.with_name("shot.wear.usdc")
    sibling.write_bytes(b"not a layer")
    assert process(shot, ProcessOptions(force=True, **FAST)).files_removed == 0
    assert orphan.is_file()
    sibling.unlink()
    assert process(shot, ProcessOptions(force=True, **FAST)).files_removed == 1
    assert not orphan.exists()


def test_sweep_never_follows_a_linked_folder(shot, tmp_path):
    process(shot, ProcessOptions(**FAST))
    elsewhere = tmp_path / "other_show" / "Asset"
    elsewhere.mkdir(parents=True)
    theirs = elsewhere / "Floor.0123456789ab.baseColor.png"
    theirs.write_bytes(b"another show's texture")
    (shot.parent / "shot_wear" / "library").symlink_to(elsewhere, target_is_directory=True)
    (shot.parent / "shot_wear" / "Asset" / "linked").symlink_to(elsewhere)
    process(shot, ProcessOptions(force=True, **FAST))
    assert theirs.read_bytes() == b"another show's texture"


def test_an_aborted_run_keeps_its_activity_lock_until_its_threads_end(shot, monkeypatch):
    import threading

    release = threading.Event()
    real = pipeline_run.write_channels

    def write(channels, folder, relative, options, **how):
        if "Floor" in next(iter(relative.values())):
            raise KeyboardInterrupt  # Ctrl-C reaches the main thread through the first mesh
        release.wait(20)  # ... while the second mesh is still writing
        return real(channels, folder, relative, options, **how)

    monkeypatch.setattr(pipeline_run, "write_channels", write)
    with pytest.raises(KeyboardInterrupt):
        process(shot, ProcessOptions(jobs=2, **FAST))
    probe = output_folder.ActiveRun(shot.parent / "shot_wear")
    assert not probe.alone()  # the aborted run's writer still holds it: no sweep now
    release.set()
    for _ in range(200):
        if probe.alone():
            break
        threading.Event().wait(0.05)
    assert probe.alone()
    probe.close()


def test_missing_usage_map_is_a_named_error(shot, capsys):
    (shot.parent / "maps" / "busy.png").unlink()
    code = main(["process", str(shot), "--rays", "4"])
    err = capsys.readouterr().err
    assert code == 1
    assert "wear:story:busy:usageMap" in err and "busy.png" in err
    assert "Traceback" not in err


def test_story_filter_and_json_summary(shot, capsys):
    import json

    assert main(["process", str(shot), "--rays", "4", "--story", "quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["textures_written"] == 8
    assert {m["story"] for m in summary["materials"]} == {"quiet"}
    assert main(["process", str(shot), "--story", "nosuch"]) == 2


def test_output_never_overwrites_the_source(shot):
    with pytest.raises(UsdwearError):
        process(shot, ProcessOptions(output=shot, **FAST))


def test_instanced_referenced_and_payloaded_assets(tmp_path):
    from stages import write_instanced_set

    shot = write_instanced_set(tmp_path / "set")
    result = process(shot, ProcessOptions(**FAST))
    assert not result.errors and result.roots == 3 and result.meshes == 6
    stage = Usd.Stage.Open(str(shot.with_name("set.wear.usda")))
    for root in ("/Set/Chair_0", "/Set/Chair_1", "/Set/Payloaded"):
        variants = stage.GetPrimAtPath(root).GetVariantSet("wearStory")
        for story, expected in (
            ("busy", f"{root}/WearMaterials/busy/Seat"),
            ("none", "/Set/Chair_0/Looks/Artist"),
        ):
            variants.SetVariantSelection(story)
            seat = stage.GetPrimAtPath(f"{root}/Seat")
            # de-instanced by the overlay (in every variant): Hydra ignores bindings from
            # outside a prototype, and each instance has textures of its own
            assert not seat.IsInstanceProxy() and not stage.GetPrimAtPath(root).IsInstance()
            material = _bound(stage, f"{root}/Seat")
            if story == "none":
                assert material.GetPath().name == "Artist"
            else:
                assert material.GetPath() == expected
                assert material.GetPrim().IsValid()
                texture = material.GetPrim().GetChild("BaseColor").GetAttribute("inputs:file").Get()
                assert texture.resolvedPath
    # world-space AO differs per instance: each instance gets its own textures
    busy = {r.mesh_path: r.textures["occlusion"] for r in result.results}
    assert busy["/Set/Chair_0/Seat"] != busy["/Set/Chair_1/Seat"]
    source = Usd.Stage.Open(str(shot))
    assert source.GetPrimAtPath("/Set/Chair_0/Seat").IsInstanceProxy()  # the source keeps it
    # --keep-instances: instancing stays (for renderers that resolve bindings per proxy)
    assert main(["process", str(shot), "--rays", "2", "--keep-instances"]) == 0
    Sdf.Layer.FindOrOpen(str(shot.with_name("set.wear.usda"))).Reload()  # the test holds it
    kept = Usd.Stage.Open(str(shot.with_name("set.wear.usda")))
    assert kept.GetPrimAtPath("/Set/Chair_0").IsInstance()
    assert _bound(kept, "/Set/Chair_0/Seat").GetPath() == "/Set/Chair_0/WearMaterials/busy/Seat"
    # a later partial run keeps that choice (it is recorded in the overlay) ...
    assert main(["process", str(shot), "--rays", "2", "--only", "/Set/Chair_0", "--force"]) == 0
    Sdf.Layer.FindOrOpen(str(shot.with_name("set.wear.usda"))).Reload()
    again = Usd.Stage.Open(str(shot.with_name("set.wear.usda")))
    assert again.GetPrimAtPath("/Set/Chair_1").IsInstance()
    # ... until a run says otherwise
    assert main(["process", str(shot), "--rays", "2", "--no-keep-instances"]) == 0
    Sdf.Layer.FindOrOpen(str(shot.with_name("set.wear.usda"))).Reload()
    undone = Usd.Stage.Open(str(shot.with_name("set.wear.usda")))
    assert not undone.GetPrimAtPath("/Set/Chair_1").IsInstance()


def test_a_wear_root_inside_an_instance_takes_its_wear_materials(tmp_path):
    from stages import write_instanced_set

    from usdwear.validate import validate_file

    folder = tmp_path / "nest"
    write_instanced_set(folder)  # chair.usda (the wear root) and set.usda
    shot = Usd.Stage.CreateNew(str(folder / "shot.usda"))
    UsdGeom.SetStageUpAxis(shot, "Z")
    shot.SetDefaultPrim(UsdGeom.Xform.Define(shot, "/World").GetPrim())
    room = UsdGeom.Xform.Define(shot, "/World/Room").GetPrim()
    room.GetReferences().AddReference("./set.usda")
    room.SetInstanceable(True)  # the whole set, wear roots and all, inside an instance
    shot.GetRootLayer().Save()
    assert not process(folder / "shot.usda", ProcessOptions(**FAST)).errors
    overlay = Usd.Stage.Open(str(folder / "shot.wear.usda"))
    assert not overlay.GetPrimAtPath("/World/Room").IsInstance()
    material = _bound(overlay, "/World/Room/Chair_0/Seat").GetPath()
    assert material == "/World/Room/Chair_0/WearMaterials/busy/Seat"
    report = validate_file(folder / "shot.usda")  # every variant pass runs, none crashes
    assert "WearOutputStale" not in {f.code for f in report.findings}
    # --keep-instances keeps the chairs instanced, but not the room above their wear roots:
    # inside it the overlay's opinions would be ignored
    options = ProcessOptions(keep_instances=True, force=True, **FAST)
    assert not process(folder / "shot.usda", options).errors
    Sdf.Layer.FindOrOpen(str(folder / "shot.wear.usda")).Reload()
    kept = Usd.Stage.Open(str(folder / "shot.wear.usda"))
    assert not kept.GetPrimAtPath("/World/Room").IsInstance()
    assert kept.GetPrimAtPath("/World/Room/Chair_0").IsInstance()
    material = _bound(kept, "/World/Room/Chair_0/Seat").GetPath()
    assert material == "/World/Room/Chair_0/WearMaterials/busy/Seat"


def test_instances_below_a_wear_root_take_their_wear_materials(tmp_path):
    from stages import write_instanced_set

    from usdwear.schema import settings

    shot = write_instanced_set(tmp_path / "set")
    stage = Usd.Stage.Open(str(shot))
    chair = Sdf.Layer.FindOrOpen(str(shot.with_name("chair.usda")))
    chair.GetPrimAtPath("/Chair").SetInfo("apiSchemas", Sdf.TokenListOp())  # no wear inside
    chair.Save()
    stage = Usd.Stage.Open(str(shot))
    root = stage.GetPrimAtPath("/Set")
    settings.apply_wear(root, usage_map="./maps/chair.png", resolution=16)
    settings.apply_story(root, "busy")
    stage.GetRootLayer().Save()
    assert not process(shot, ProcessOptions(**FAST)).errors
    overlay = Usd.Stage.Open(str(shot.with_name("set.wear.usda")))
    for chair_path in ("/Set/Chair_0", "/Set/Chair_1"):
        assert not overlay.GetPrimAtPath(chair_path).IsInstance()
        material = _bound(overlay, f"{chair_path}/Seat").GetPath()
        assert material == f"/Set/WearMaterials/busy/{chair_path.split('/')[-1]}__Seat"


SAMPLE_NAMES = ("stairwell", "kitchen", "test_cube", "test_sphere")


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_sample_stage_end_to_end(name, tmp_path):
    from conftest import SAMPLE_STAGES

    from usdwear.schema import settings
    from usdwear.validate import validate_file

    folder = tmp_path / name
    shutil.copytree(
        SAMPLE_STAGES / name, folder, ignore=shutil.ignore_patterns("*_wear", "*.wear.usda")
    )
    source = folder / f"{name}.usda"
    before = _digest_tree(folder)
    result = process(source, ProcessOptions(resolution=32, ao_rays=2))
    assert not result.errors
    after = _digest_tree(folder)
    assert {k: after[k] for k in before} == before  # the source stage and maps are untouched

    stage = Usd.Stage.Open(str(folder / f"{name}.wear.usda"))
    context = UsdValidation.ValidationContext(_builtin_validators())
    for root in settings.find_wear_roots(stage):
        variants = root.GetVariantSet("wearStory")
        stories = settings.stories(root)
        assert variants.GetVariantNames() == sorted(["none", *stories])
        for story in stories:
            variants.SetVariantSelection(story)
            for mesh in settings.wear_meshes(root):
                material = _bound(stage, str(mesh.GetPath()))
                assert material.GetPath().GetParentPath().name == story
                custom = material.GetPrim().GetCustomDataByKey("usdwear")
                assert custom["mesh"] == str(mesh.GetPath())
                for shader in ("BaseColor", "Roughness", "Normal", "Occlusion"):
                    file_value = material.GetPrim().GetChild(shader).GetAttribute("inputs:file")
                    assert file_value.Get().resolvedPath
            errors = _builtin_errors(context, stage)
            assert not errors, (story, [e.GetMessage() for e in errors])
    report = validate_file(source, strict=True)
    # the one thing to report: this quick test run overrode the stage's resolution and rays
    assert {f.code for f in report.findings} == {"WearOutputOverridden"}, report.findings


def test_a_broken_mesh_keeps_the_previous_overlay(shot, capsys):
    from pxr import Gf, Vt

    process(shot, ProcessOptions(**FAST))
    overlay = shot.with_name("shot.wear.usda")
    previous = overlay.read_bytes()
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/Asset/Block").GetAttribute("primvars:st").Set(
        Vt.Vec2fArray([Gf.Vec2f(float("nan"), 0.5)] * 24)  # broken data: no automatic UVs
    )
    stage.GetRootLayer().Save()
    code = main(["process", str(shot), "--rays", "4"])
    captured = capsys.readouterr()
    assert code == 1
    assert "</Asset/Block> WearUVOutOfRange" in captured.err
    assert "NOT updated" in captured.out
    assert overlay.read_bytes() == previous  # the floor's and block's materials are all kept


def test_partial_runs_keep_every_other_material(shot):
    process(shot, ProcessOptions(**FAST))
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.3, 0.6))
    partial = process(shot, ProcessOptions(only=["/Asset/Block"], stories=["busy"], **FAST))
    assert {(r.mesh_path, r.story) for r in partial.results} == {("/Asset/Block", "busy")}
    stage = Usd.Stage.Open(str(shot.with_name("shot.wear.usda")))
    variants = stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory")
    for story in ("busy", "quiet"):
        variants.SetVariantSelection(story)
        for mesh in ("/Asset/Floor", "/Asset/Block"):
            material = _bound(stage, mesh)
            assert material.GetPath().GetParentPath().name == story
            texture = material.GetPrim().GetChild("BaseColor").GetAttribute("inputs:file").Get()
            assert texture.resolvedPath, (story, mesh)


# --- review findings: partial, concurrent and unusual runs ----------------------------------


def _busy_files(stage_path, mesh):
    stage = Usd.Stage.Open(str(stage_path))
    stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory").SetVariantSelection("busy")
    material = _bound(stage, mesh)
    return material.GetPrim().GetCustomDataByKey("usdwear")


def test_output_may_not_overwrite_a_sublayer(tmp_path, shot):
    wrapper = tmp_path / "wrapper.usda"
    layer = Sdf.Layer.CreateNew(str(wrapper))
    layer.subLayerPaths.append(str(shot))
    layer.Save()
    before = shot.read_bytes()
    with pytest.raises(UsageError):
        process(wrapper, ProcessOptions(output=shot, **FAST))
    assert shot.read_bytes() == before


def test_concurrent_partial_runs_merge_under_the_lock(shot, monkeypatch):
    process(shot, ProcessOptions(**FAST))
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.7, 0.2))
    overlay = shot.with_name("shot.wear.usda")
    captured = {}
    real_write = pipeline_run.author_output

    def pause(*args):
        captured["a"] = args
        return set()

    # run A is still running (holds its activity lock) while B starts and finishes
    run_a = output_folder.ActiveRun(shot.parent / "shot_wear")
    monkeypatch.setattr(pipeline_run, "author_output", pause)
    process(shot, ProcessOptions(only=["/Asset/Floor"], **FAST))  # run A, paused before writing
    monkeypatch.setattr(pipeline_run, "author_output", real_write)
    b = process(shot, ProcessOptions(only=["/Asset/Block"], **FAST))  # run B finishes first
    assert b.files_removed == 0  # A's new textures are not B's to sweep while A runs
    with output_folder.overlay_lock(overlay):
        real_write(*captured["a"])  # then A writes
    run_a.close()
    fresh = process(shot, ProcessOptions(**FAST))  # nothing left to do: both runs landed
    assert fresh.textures_written == 0
    for mesh in ("/Asset/Floor", "/Asset/Block"):
        record = _busy_files(overlay, mesh)
        assert all((shot.parent / p).is_file() for p in record["textures"].values())


def test_force_with_only_keeps_the_other_meshes(shot):
    process(shot, ProcessOptions(**FAST))
    result = process(shot, ProcessOptions(force=True, only=["/Asset/Block"], **FAST))
    assert result.textures_written == 8
    overlay = shot.with_name("shot.wear.usda")
    record = _busy_files(overlay, "/Asset/Floor")
    assert all((shot.parent / p).is_file() for p in record["textures"].values())


def test_unknown_only_prim_is_a_usage_error(shot):
    assert main(["process", str(shot), "--only", "/Asset/Blok"]) == 2


def test_primvar_usage_edit_is_detected(tmp_path):
    from pxr import Vt

    shot = write_floor_and_block(tmp_path / "primvar")
    stage = Usd.Stage.Open(str(shot))
    root = stage.GetPrimAtPath("/Asset")
    root.GetAttribute("wear:usageMap").Clear()
    root.GetAttribute("wear:story:busy:usageMap").Clear()
    for mesh in ("/Asset/Floor", "/Asset/Block"):
        primvar = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(mesh)).CreatePrimvar(
            "wear:usage", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex
        )
        primvar.Set(Vt.FloatArray([0.2] * 24))
    stage.GetRootLayer().Save()
    process(shot, ProcessOptions(**FAST))
    UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Asset/Block")).GetPrimvar("wear:usage").Set(
        Vt.FloatArray([0.9] * 24)
    )
    stage.GetRootLayer().Save()
    again = process(shot, ProcessOptions(**FAST))
    assert {r.mesh_path for r in again.results if r.written} == {"/Asset/Block"}


def test_files_usdwear_did_not_write_survive(shot):
    process(shot, ProcessOptions(**FAST))
    artist = shot.parent / "shot_wear" / "notes" / "reference.png"
    artist.parent.mkdir(parents=True)
    write_usage_map(artist)
    write_usage_map(shot.parent / "maps" / "busy.png", centre=(0.1, 0.9))
    process(shot, ProcessOptions(**FAST))
    assert artist.is_file()


def test_symlinked_output_folder_keeps_the_sublayer_resolvable(shot, tmp_path):
    real = tmp_path / "real" / "deep"
    real.mkdir(parents=True)
    link = tmp_path / "link"
    link.symlink_to(real)
    process(shot, ProcessOptions(output=link / "out.usda", **FAST))
    stage = Usd.Stage.Open(str(link / "out.usda"))
    assert stage.GetPrimAtPath("/Asset/Block").IsA(UsdGeom.Mesh)


def test_binary_overlay_reruns(shot, tmp_path):
    out = tmp_path / "out.usdc"
    process(shot, ProcessOptions(output=out, **FAST))
    again = process(shot, ProcessOptions(output=out, **FAST))
    assert again.textures_written == 0 and not again.errors


def test_bake_images_of_a_processed_stage_come_from_its_cache(shot, tmp_path, monkeypatch):
    import usdwear.bake as bake

    process(shot, ProcessOptions(**FAST))

    def no_rays(*args, **kwargs):
        raise AssertionError("baked again although process cached this mesh")

    import usdwear.cache.bake as bake_cache

    monkeypatch.setattr(bake, "bake_mesh", no_rays)
    monkeypatch.setattr(bake_cache, "bake_resolved", no_rays)
    written, errors = pipeline.bake_to_images(shot, tmp_path / "maps", ProcessOptions(**FAST))
    assert not errors and written


def test_bake_images_do_not_fail_when_the_cache_cannot_be_written(shot, tmp_path, monkeypatch):
    import usdwear.cache.bake as bake_cache

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    (shot.parent / "shot_wear" / ".cache").mkdir(parents=True)  # a cache that exists ...
    monkeypatch.setattr(bake_cache.BakeCache, "store", full_disk)  # ... but cannot take more
    written, errors = pipeline.bake_to_images(shot, tmp_path / "maps", ProcessOptions(**FAST))
    assert not errors and written


def test_a_damaged_pattern_entry_is_recomputed_during_a_story_change(shot, tmp_path, caplog):
    process(shot, ProcessOptions(**FAST))
    clean = tmp_path / "clean"
    shutil.copytree(shot.parent, clean)
    entries = sorted((shot.parent / "shot_wear" / ".cache").glob("*.patterns.bin"))
    assert entries
    for entry in entries:  # bit rot in every mesh's patterns
        raw = bytearray(entry.read_bytes())
        for i in range(0, len(raw) // 2, 997):
            raw[i] ^= 0xFF
        entry.write_bytes(bytes(raw))
    for folder in (shot.parent, clean):  # the same story change on both copies
        write_usage_map(folder / "maps" / "busy.png", centre=(0.7, 0.2))
        result = process(folder / "shot.usda", ProcessOptions(**FAST))
        assert not result.errors and result.textures_written == 8
    assert "damaged" in caplog.text  # noticed (and told) on the first copy only
    assert _digest_tree(shot.parent / "shot_wear") == _digest_tree(clean / "shot_wear")
