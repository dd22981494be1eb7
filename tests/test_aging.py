"""Aging over a shot: a time-sampled ``wear:story:<s>:usageScale`` (docs/output_contract.md,
"Aging over a shot").

One box under a wear root with a painted usage blob; story ``aging`` samples its usage scale
0.2, 0.6, 1.0 at frames 1, 50, 100, story ``untouched`` is the same asset at usage scale 0
(what "worn" is measured against) and story ``steady`` a plain 0.6.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade
from stages import define_box, write_udim_block, write_usage_map

import usdwear
from usdwear.cli import main
from usdwear.errors import SettingError
from usdwear.output import contract
from usdwear.pipeline import ProcessOptions, provenance
from usdwear.schema import settings, time_samples
from usdwear.validate import validate_file

AGING = {1.0: 0.2, 50.0: 0.6, 100.0: 1.0}
ROOT = "/Asset"
MESH = "/Asset/Block"
MATERIAL = "/Asset/WearMaterials/aging/Block"
TIME_METADATA = {
    "timeCodesPerSecond": 30.0,
    "framesPerSecond": 30.0,
    "startTimeCode": 1.0,
    "endTimeCode": 100.0,
}


def _write_stage(folder, samples=AGING):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "shot.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    layer = stage.GetRootLayer()
    for key, value in TIME_METADATA.items():
        layer.pseudoRoot.SetInfo(key, value)
    root = UsdGeom.Xform.Define(stage, ROOT).GetPrim()
    stage.SetDefaultPrim(root)
    define_box(stage, MESH, (1, 1, 1), (0, 0, 0.5))
    (folder / "maps").mkdir(exist_ok=True)
    write_usage_map(folder / "maps" / "usage.png", size=64)
    settings.apply_wear(root, usage_map="./maps/usage.png", resolution=64)
    settings.apply_story(root, "aging")
    settings.apply_story(root, "untouched", usage_scale=0.0)
    settings.apply_story(root, "steady", usage_scale=0.6)
    _set_samples(root, samples)
    layer.Save()
    return path


def _set_samples(root, samples):
    attr = root.GetAttribute(settings.story_attribute("aging", "usageScale"))
    attr.Clear()
    for time, value in samples.items():
        attr.Set(value, Usd.TimeCode(time))


def _edit_samples(path, samples):
    stage = Usd.Stage.Open(str(path))
    _set_samples(stage.GetPrimAtPath(ROOT), samples)
    stage.GetRootLayer().Save()


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    """A processed copy (tests that edit it make their own)."""
    path = _write_stage(tmp_path_factory.mktemp("aging"))
    result = usdwear.process(path)
    assert not result.errors and result.overlay_written
    return path, result


def _overlay(path, story: str = "aging") -> Usd.Stage:
    """The overlay with ``story`` selected (in its session layer)."""
    stage = Usd.Stage.Open(str(path.with_name("shot.wear.usda")))
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        root = stage.GetPrimAtPath(ROOT)
        root.GetVariantSets().GetVariantSet(settings.VARIANT_SET).SetVariantSelection(story)
    return stage


def _data(stage: Usd.Stage) -> dict:
    return stage.GetPrimAtPath(MATERIAL).GetCustomDataByKey(contract.PROVENANCE_KEY)


def _pixels(resolved: str) -> np.ndarray:
    return oiio.ImageBuf(resolved).get_pixels(oiio.FLOAT)


def _worn_share(base_color: np.ndarray, untouched: np.ndarray) -> float:
    """Share of texels whose base colour moved away from the untouched asset's."""
    return float((np.abs(base_color - untouched).max(axis=-1) > 0.05).mean())


# --- the wear grows with time ---------------------------------------------------------------


def test_the_worn_share_of_texels_grows_with_each_time_sample(processed):
    path, _ = processed
    stage = _overlay(path)
    base_color = stage.GetPrimAtPath(f"{MATERIAL}/BaseColor").GetAttribute("inputs:file")
    other = _overlay(path, "untouched")
    untouched = other.GetPrimAtPath("/Asset/WearMaterials/untouched/Block/BaseColor")
    reference = _pixels(untouched.GetAttribute("inputs:file").Get().resolvedPath)
    shares = [_worn_share(_pixels(base_color.Get(t).resolvedPath), reference) for t in AGING]
    print("worn share at 1, 50, 100:", shares)
    assert shares[0] < shares[1] < shares[2]
    assert shares[2] > 0.1  # usage scale 1 wears a visible part of the blob


def test_a_sample_is_the_plain_story_of_its_value(processed):
    """Frame 50 (0.6) is derived exactly as the plain story steady (0.6): same hash, same
    pixels; only the folder (the story's) differs."""
    path, _ = processed
    stage = _overlay(path)
    other = _overlay(path, "steady")
    steady = other.GetPrimAtPath("/Asset/WearMaterials/steady/Block")
    steady_data = steady.GetCustomDataByKey(contract.PROVENANCE_KEY)
    sample = _data(stage)[contract.TIME_SAMPLES_KEY][contract.time_code_key(50)]
    assert sample["inputsHash"] == steady_data["inputsHash"]
    for channel, relative in sample["textures"].items():
        ours = (path.parent / relative).read_bytes()
        assert ours == (path.parent / steady_data["textures"][channel]).read_bytes()


# --- what the overlay authors ---------------------------------------------------------------


def test_each_time_code_has_its_own_record_hash_and_textures(processed):
    path, _ = processed
    data = _data(_overlay(path))
    recorded = data[contract.TIME_SAMPLES_KEY]
    assert sorted(map(contract.time_code_of, recorded)) == sorted(AGING)
    hashes = set()
    for time, scale in AGING.items():
        sample = recorded[contract.time_code_key(time)]
        record = json.loads(sample[contract.INPUTS_RECORD_KEY])
        assert record["usage_scale"] == pytest.approx(scale)
        record.pop("mesh_bake")
        assert provenance.record_digest(record) == sample["inputsHash"]
        short = sample["inputsHash"][: contract.HASH_CHARS]
        assert all(f".{short}." in p for p in sample["textures"].values())
        hashes.add(sample["inputsHash"])
    assert len(hashes) == 3
    # the default is the last sample: what a reader of the default time gets
    last = recorded[contract.time_code_key(100)]
    assert (data["inputsHash"], dict(data["textures"])) == (
        last["inputsHash"],
        dict(last["textures"]),
    )


def test_every_texture_shader_of_both_contexts_has_file_samples_and_a_default(processed):
    path, _ = processed
    stage = _overlay(path)
    recorded = _data(stage)[contract.TIME_SAMPLES_KEY]
    shaders = [w.shader for w in contract.WIRING.values()]
    shaders += [w.shader for w in contract.MTLX_WIRING.values()]
    channel_of = {w.shader: c for table in (contract.WIRING, contract.MTLX_WIRING)
                  for c, w in table.items()}  # fmt: skip
    for name in shaders:
        attr = UsdShade.Shader(stage.GetPrimAtPath(f"{MATERIAL}/{name}")).GetInput("file").GetAttr()
        assert attr.GetTimeSamples() == sorted(AGING)
        for time in AGING:
            wanted = recorded[contract.time_code_key(time)]["textures"][channel_of[name]]
            assert attr.Get(time).path == "./" + wanted
        # held, never interpolated: frame 75 still shows frame 50's textures
        assert attr.Get(75).path == attr.Get(50).path
        # a reader of the default time (Blender's importer asks for no time) gets the last
        assert attr.Get().path == attr.Get(100).path
        assert attr.Get(Usd.TimeCode.Default()).resolvedPath


def test_the_overlay_copies_the_source_time_metadata(processed):
    path, _ = processed
    layer = Sdf.Layer.FindOrOpen(str(path.with_name("shot.wear.usda")))
    for key in contract.TIME_METADATA:
        assert layer.pseudoRoot.GetInfo(key) == TIME_METADATA[key]
    stage = _overlay(path)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1.0, 100.0)


def test_equal_samples_share_one_texture_set(tmp_path):
    samples = {1.0: 0.2, 50.0: 0.6, 75.0: 0.2, 100.0: 0.6}
    path = _write_stage(tmp_path, samples)
    result = usdwear.process(path, usdwear.ProcessOptions(stories=["aging"]))
    (aging,) = result.results
    assert aging.samples[1.0].textures == aging.samples[75.0].textures
    assert aging.samples[50.0].textures == aging.samples[100.0].textures
    # two distinct values: two texture sets on disk, counted once each
    assert len(list((tmp_path / "shot_wear" / "Asset" / "aging").iterdir())) == 8
    assert (result.textures_written, result.textures_skipped) == (8, 0)


# --- a story change -------------------------------------------------------------------------


def test_a_story_change_re_derives_only_the_samples_whose_inputs_moved(tmp_path):
    path = _write_stage(tmp_path)
    first = usdwear.process(path).results
    before = {r.story: r for r in first}["aging"]
    folder = tmp_path / "shot_wear" / "Asset" / "aging"
    kept_files = {folder.parent.parent.parent / p for t in (1.0, 100.0)
                  for p in before.samples[t].textures.values()}  # fmt: skip
    stamps = {f: f.stat().st_mtime_ns for f in kept_files}

    _edit_samples(path, {1.0: 0.2, 50.0: 0.7, 100.0: 1.0})
    again = usdwear.process(path)
    aging = {r.story: r for r in again.results}["aging"]
    assert [t for t, s in sorted(aging.samples.items()) if s.written] == [50.0]
    assert aging.samples[1.0].inputs_hash == before.samples[1.0].inputs_hash
    assert aging.samples[50.0].inputs_hash != before.samples[50.0].inputs_hash
    assert again.textures_written == 4  # one texture set; the other stories skipped
    assert {f: f.stat().st_mtime_ns for f in kept_files} == stamps
    # the moved sample's old files are gone once the new overlay is in place
    assert not any((tmp_path / p).exists() for p in before.samples[50.0].textures.values())
    assert validate_file(path, builtins=False).passed


# --- validate -------------------------------------------------------------------------------


def test_validate_passes_fresh_output_and_names_a_missing_sample_file(tmp_path):
    path = _write_stage(tmp_path)
    usdwear.process(path)
    assert validate_file(path, builtins=False).passed
    sample = _data(_overlay(path))[contract.TIME_SAMPLES_KEY][contract.time_code_key(50)]
    (tmp_path / sample["textures"]["roughness"]).unlink()
    report = validate_file(path, builtins=False, codes=["WearOutputMissing"])
    sites = {(f.prim_path, f.code) for f in report.findings}
    assert sites == {
        (f"{MATERIAL}/Roughness", "WearOutputMissing"),
        (f"{MATERIAL}/MtlxRoughness", "WearOutputMissing"),
    }
    assert all("time sample at 50" in f.message for f in report.findings)


def test_validate_names_the_stale_sample_and_samples_that_moved(tmp_path):
    path = _write_stage(tmp_path)
    usdwear.process(path)
    _edit_samples(path, {1.0: 0.2, 50.0: 0.7, 100.0: 1.0})
    report = validate_file(path, builtins=False, codes=["WearOutputStale"])
    (finding,) = report.findings
    assert finding.prim_path == MATERIAL and "at time 50" in finding.message
    assert "wear:story:aging:usageScale 0.6 -> 0.7" in finding.message

    _edit_samples(path, {1.0: 0.2, 60.0: 0.6, 100.0: 1.0})
    (finding,) = validate_file(path, builtins=False, codes=["WearOutputStale"]).findings
    assert "time samples moved" in finding.message and "1, 60, 100" in finding.message


def test_validate_reports_file_samples_the_record_does_not_hold(processed, tmp_path):
    path, _ = processed
    overlay = Sdf.Layer.OpenAsAnonymous(str(path.with_name("shot.wear.usda")))
    copy = path.parent / "hand_edited.usda"
    text = overlay.ExportToString().replace("50: @./shot_wear", "60: @./shot_wear", 1)
    copy.write_text(text)
    report = validate_file(copy, builtins=False, codes=["WearOutputIncomplete"])
    assert (f"{MATERIAL}/BaseColor", "WearOutputIncomplete") in {
        (f.prim_path, f.code) for f in report.findings
    }
    copy.unlink()


# --- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("attribute", "kind", "value"),
    [
        ("wear:resolution", "int", "32"),
        ("wear:seed", "int", "3"),
        ("wear:minUsage", "float", "0.1"),
        ("wear:story:aging:usageMap", "asset", "@./maps/usage.png@"),
    ],
)
def test_time_samples_on_a_setting_that_cannot_vary_are_a_named_error(
    tmp_path, capsys, attribute, kind, value
):
    path = _write_stage(tmp_path)
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(ROOT)
    name = Sdf.ValueTypeNames.Find(kind)
    attr = prim.GetAttribute(attribute) or prim.CreateAttribute(attribute, name)
    parsed = Sdf.AssetPath(value.strip("@")) if kind == "asset" else json.loads(value)
    attr.Set(parsed)
    attr.Set(parsed, Usd.TimeCode(10))
    stage.GetRootLayer().Save()
    before = path.read_bytes()

    assert main(["process", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"<{ROOT}> {attribute} has 1 time sample(s)" in err
    assert "only wear:story:<story>:usageScale may vary in time" in err
    assert "remove the time samples" in err
    assert path.read_bytes() == before and not path.with_name("shot.wear.usda").exists()

    report = validate_file(path, builtins=False, codes=[time_samples.TIME_SAMPLED])
    assert [(f.prim_path, f.code) for f in report.findings] == [(ROOT, time_samples.TIME_SAMPLED)]


def test_a_usage_scale_sample_out_of_range_names_its_time(tmp_path):
    path = _write_stage(tmp_path, {1.0: 0.2, 50.0: 5.0})
    with pytest.raises(SettingError) as caught:
        usdwear.process(path)
    assert "time sample at 50" in str(caught.value) and "[0, 4]" in str(caught.value)
    report = validate_file(path, builtins=False, codes=["WearParameterOutOfRange"])
    assert [f.prim_path for f in report.findings] == [ROOT]
    assert "time sample at 50" in report.findings[0].message


def test_apply_with_a_plain_usage_scale_replaces_the_samples(tmp_path):
    path = _write_stage(tmp_path)
    assert main(["apply", ROOT, str(path), "--story", "aging", "--usage-scale", "0.5"]) == 0
    layer = Sdf.Layer.OpenAsAnonymous(str(path))
    attr = layer.GetAttributeAtPath(f"{ROOT}.wear:story:aging:usageScale")
    assert attr.default == 0.5 and not attr.HasInfo("timeSamples")


# --- preview --------------------------------------------------------------------------------


def test_preview_times_renders_a_strip_in_time(processed, tmp_path):
    path, _ = processed
    out = tmp_path / "strip.png"
    overlay = str(path.with_name("shot.wear.usda"))
    args = ["preview", overlay, "--story", "aging,untouched", "--times", "1", "50", "100"]
    assert main([*args, "--size", "48", "48", "--samples", "1", "-o", str(out)]) == 0
    from usdwear.preview.sheet import tile_boxes

    picture = _pixels(str(out))
    boxes = tile_boxes(6, (48, 48), columns=3)
    tiles = [picture[rows, cols] for rows, cols, _label in boxes]
    # the aging row changes from frame to frame, the untouched row does not
    assert not np.array_equal(tiles[0], tiles[1]) and not np.array_equal(tiles[1], tiles[2])
    assert np.array_equal(tiles[3], tiles[4]) and np.array_equal(tiles[4], tiles[5])


def test_a_run_of_another_story_keeps_the_aging_material_and_its_files(tmp_path):
    path = _write_stage(tmp_path)
    usdwear.process(path)
    before = _data(_overlay(path))
    files = [tmp_path / p for s in before[contract.TIME_SAMPLES_KEY].values()
             for p in s["textures"].values()]  # fmt: skip
    _edit_samples(path, AGING)  # unchanged values: nothing to re-derive
    result = usdwear.process(path, usdwear.ProcessOptions(stories=["steady"], force=True))
    assert [r.story for r in result.results] == ["steady"]
    after = _overlay(path)
    assert _data(after) == before  # carried over from the overlay on disk, samples and all
    attr = after.GetPrimAtPath(f"{MATERIAL}/BaseColor").GetAttribute("inputs:file")
    assert attr.GetTimeSamples() == sorted(AGING)
    assert all(f.is_file() for f in files)


def test_the_package_holds_every_sample_file(processed, tmp_path):
    path, _ = processed
    out = tmp_path / "delivery.usdz"
    assert main(["package", str(path.with_name("shot.wear.usda")), "-o", str(out)]) == 0
    packaged = set(zipfile.ZipFile(out).namelist())
    recorded = _data(_overlay(path))[contract.TIME_SAMPLES_KEY]
    wanted = {p for sample in recorded.values() for p in sample["textures"].values()}
    assert len(wanted) == 12 and wanted <= packaged


def test_samples_in_a_sublayer_of_another_rate_are_read_in_stage_time(tmp_path):
    path = _write_stage(tmp_path, {})
    shot = Sdf.Layer.FindOrOpen(str(path))
    aging = Sdf.Layer.CreateNew(str(tmp_path / "aging.usda"))
    aging.timeCodesPerSecond = 60.0  # twice the shot's 30: frame 100 of the shot is 200 here
    spec = Sdf.CreatePrimInLayer(aging, ROOT)
    name = settings.story_attribute("aging", "usageScale")
    attribute = Sdf.AttributeSpec(spec, name, Sdf.ValueTypeNames.Float)
    for time, value in ((2.0, 0.2), (100.0, 0.6), (200.0, 1.0)):
        aging.SetTimeSample(attribute.path, time, value)
    aging.Save()
    shot.subLayerPaths.append("./aging.usda")
    shot.Save()
    result = usdwear.process(path, usdwear.ProcessOptions(stories=["aging"]))
    (story,) = result.results
    assert sorted(story.samples) == sorted(AGING)
    stage = _overlay(path)
    attr = stage.GetPrimAtPath(f"{MATERIAL}/BaseColor").GetAttribute("inputs:file")
    assert attr.GetTimeSamples() == sorted(AGING)


# --- UDIM tiles x time samples --------------------------------------------------------------


def test_a_udim_mesh_ages_with_every_tile_in_every_sample(tmp_path):
    # the two-tile block (tests/stages.write_udim_block) with a story whose usage scale ages
    path = write_udim_block(tmp_path)
    stage = Usd.Stage.Open(str(path))
    settings.apply_story(stage.GetPrimAtPath(ROOT), "aging", usage_map="./maps/busy.<UDIM>.png")
    _set_samples(stage.GetPrimAtPath(ROOT), {1.0: 0.2, 50.0: 1.0})
    stage.GetRootLayer().Save()
    options = ProcessOptions(ao_rays=4, resolution=32)
    result = usdwear.process(path, options)
    assert not result.errors and result.overlay_written
    # busy and quiet: one set each, aging: one per sample; 2 tiles x 4 channels per set
    assert result.textures_written == 4 * 2 * 4
    overlay = _overlay(path)
    data = _data(overlay)
    assert list(data[contract.TILES_KEY]) == [1001, 1002]
    recorded = data[contract.TIME_SAMPLES_KEY]
    assert sorted(map(contract.time_code_of, recorded)) == [1.0, 50.0]
    assert recorded["1.0"]["inputsHash"] != recorded["50.0"]["inputsHash"]
    for sample in recorded.values():
        for texture in sample["textures"].values():
            assert texture.endswith(".<UDIM>.png")
            for tile in (1001, 1002):
                assert (tmp_path / texture.replace("<UDIM>", str(tile))).is_file()
    # both contexts: <UDIM> file samples at the recorded times, the last one as default
    for name in ("BaseColor", "Normal", "MtlxBaseColor", "MtlxRoughness"):
        attr = UsdShade.Shader(overlay.GetPrimAtPath(f"{MATERIAL}/{name}")).GetInput("file")
        attr = attr.GetAttr()
        assert attr.GetTimeSamples() == [1.0, 50.0]
        assert all("<UDIM>" in attr.Get(t).path for t in (1.0, 50.0))
        assert attr.Get().path == attr.Get(50.0).path != attr.Get(1.0).path
    for tile in ("1001", "1002"):  # each tile wears more at frame 50 than at frame 1
        early, late = (
            _pixels(str(tmp_path / recorded[t]["textures"]["baseColor"].replace("<UDIM>", tile)))
            for t in ("1.0", "50.0")
        )
        assert not np.array_equal(early, late)
    assert validate_file(path, builtins=True).passed
    # a warm run writes nothing
    again = usdwear.process(path, options)
    assert again.textures_written == 0 and again.textures_skipped == 32
    # validate checks every tile of every sample: a tile of the first sample goes missing
    first = recorded["1.0"]["textures"]["roughness"]
    (tmp_path / first.replace("<UDIM>", "1002")).unlink()
    report = validate_file(path, builtins=False, codes=["WearOutputMissing"])
    assert {(f.prim_path, f.code) for f in report.findings} == {
        (f"{MATERIAL}/Roughness", "WearOutputMissing"),
        (f"{MATERIAL}/MtlxRoughness", "WearOutputMissing"),
    }
    assert all("time sample at 1" in f.message and "1002" in f.message for f in report.findings)


def test_validate_warns_when_the_source_was_re_timed_after_process(tmp_path):
    path = _write_stage(tmp_path)
    usdwear.process(path)
    report = validate_file(path, builtins=False, codes=["WearOutputTimeMetadata"])
    assert not report.findings
    layer = Sdf.Layer.FindOrOpen(str(path))
    layer.timeCodesPerSecond = 24.0  # the shot re-timed: the overlay's 30 would mask it
    layer.Save()
    report = validate_file(path, builtins=False, codes=["WearOutputTimeMetadata"])
    (finding,) = report.findings
    assert finding.severity == "warning" and "timeCodesPerSecond" in finding.message
    usdwear.process(path)  # copies the source's time metadata again
    assert not validate_file(path, builtins=False, codes=["WearOutputTimeMetadata"]).findings
