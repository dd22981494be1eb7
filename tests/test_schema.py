"""The WearAPI schemas: registration, generated files, settings resolution and ranges."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from pxr import Sdf, Usd, UsdGeom

import usdwear
from usdwear.errors import SettingError, StoryNameError
from usdwear.schema import PLUGIN_DIR, settings
from usdwear.schema.generate import SCHEMA_SOURCE, generate


def _stage_with_root():
    stage = Usd.Stage.CreateInMemory()
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    UsdGeom.Xform.Define(stage, "/Asset/Group")
    mesh = UsdGeom.Mesh.Define(stage, "/Asset/Group/Mesh").GetPrim()
    return stage, root, mesh


def test_schema_registered_on_import():
    assert usdwear.schema.schema_is_registered()
    stage, root, _ = _stage_with_root()
    assert root.ApplyAPI("WearAPI")
    assert root.HasAPI("WearAPI")
    assert root.ApplyAPI("WearStoryAPI", "busy")
    assert root.GetAttribute("wear:story:busy:usageScale").IsValid()
    assert root.GetAttribute("wear:minUsage").IsValid()


def test_generated_files_match_source(tmp_path):
    generate(SCHEMA_SOURCE, tmp_path)
    for name in ("generatedSchema.usda", "plugInfo.json"):
        assert (tmp_path / name).read_text() == (PLUGIN_DIR / name).read_text(), (
            f"{name} is stale: run python -m usdwear.schema.generate"
        )
    info = json.loads((PLUGIN_DIR / "plugInfo.json").read_text())
    kinds = {
        t["schemaIdentifier"]: t["schemaKind"] for t in info["Plugins"][0]["Info"]["Types"].values()
    }
    assert kinds == {
        "WearAPI": "singleApplyAPI",
        "WearStoryAPI": "multipleApplyAPI",
        "WearRouteAPI": "singleApplyAPI",
    }


def test_every_attribute_doc_states_unit_or_range():
    layer = Sdf.Layer.FindOrOpen(str(SCHEMA_SOURCE))
    for cls in ("WearAPI", "WearStoryAPI", "WearRouteAPI"):
        for prop in layer.GetPrimAtPath(f"/{cls}").properties:
            doc = prop.documentation
            assert doc, f"{cls}.{prop.name} has no doc"
            if isinstance(prop, Sdf.RelationshipSpec):  # no unit: how many targets, of what
                assert "One target" in doc and "Material" in doc, f"{cls}.{prop.name}"
                continue
            assert any(
                w in doc for w in ("in [", "metres", "Boolean", "token", "One of", "Integer")
            ), f"{cls}.{prop.name}: doc must state unit and range"


def test_plugin_path_env_var_registers_before_import():
    code = (
        "from pxr import Usd\n"
        "s = Usd.Stage.CreateInMemory(); p = s.DefinePrim('/A')\n"
        "assert p.ApplyAPI('WearAPI')\n"
        "import usdwear\n"
        "print('ok')\n"
    )
    env = dict(os.environ, PXR_PLUGINPATH_NAME=str(PLUGIN_DIR))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


def test_nearest_ancestor_or_self_wins():
    stage, root, mesh = _stage_with_root()
    settings.apply_wear(root, min_usage=0.1, max_usage=0.9, stairs=True, seed=7)
    settings.apply_wear(stage.GetPrimAtPath("/Asset/Group"), min_usage=0.2)
    settings.apply_wear(mesh, seed=3)
    effective = settings.effective_settings(mesh)
    assert effective.min_usage == pytest.approx(0.2)  # from the group
    assert effective.max_usage == pytest.approx(0.9)  # from the root
    assert effective.stairs is True
    assert effective.seed == 3  # the mesh's own
    assert effective.under_material == "cement"  # schema fallback
    assert settings.effective_settings(root).min_usage == pytest.approx(0.1)


def test_story_settings_inherit_and_fall_back():
    stage, root, mesh = _stage_with_root()
    settings.apply_wear(root, usage_map="maps/default.png")
    settings.apply_story(root, "busy", usage_map="maps/busy.png")
    settings.apply_story(root, "quiet")
    settings.apply_story(stage.GetPrimAtPath("/Asset/Group"), "quiet", usage_scale=0.3)
    assert settings.stories(root) == ["busy", "quiet"]
    busy = settings.story_settings(mesh, "busy")
    quiet = settings.story_settings(mesh, "quiet")
    assert busy.usage_map_authored == "maps/busy.png" and busy.usage_scale == 1.0
    assert quiet.usage_map_authored == "maps/default.png"
    assert quiet.usage_scale == pytest.approx(0.3)


def test_wear_roots_are_the_highest_prims():
    stage, root, mesh = _stage_with_root()
    settings.apply_wear(root)
    settings.apply_wear(mesh, seed=1)
    other = stage.DefinePrim("/Other")
    settings.apply_wear(other)
    assert [p.GetPath() for p in settings.find_wear_roots(stage)] == ["/Asset", "/Other"]
    assert settings.wear_root_of(mesh).GetPath() == "/Asset"
    assert [p.GetPath() for p in settings.wear_meshes(root)] == ["/Asset/Group/Mesh"]
    assert settings.stories(other) == [settings.IMPLICIT_STORY]


@pytest.mark.parametrize(
    ("field", "value", "attribute"),
    [
        ("min_usage", 1.4, "wear:minUsage"),
        ("max_usage", -0.1, "wear:maxUsage"),
        ("pattern_scale", 0.0, "wear:patternScale"),
        ("resolution", 8, "wear:resolution"),
        ("under_material", "marble", "wear:underMaterial"),
        ("paint_color", (1.0, 0.5, 0.5), "wear:paintColor"),
        ("min_usage", float("nan"), "wear:minUsage"),
    ],
)
def test_out_of_range_values_are_refused(field, value, attribute):
    stage, root, _ = _stage_with_root()
    with pytest.raises(SettingError) as info:
        settings.apply_wear(root, **{field: value})
    assert info.value.attribute == attribute
    assert info.value.prim_path == "/Asset"
    assert not root.GetAttribute(attribute).HasAuthoredValue()  # nothing authored


def test_authored_out_of_range_value_is_reported_with_its_prim():
    stage, root, mesh = _stage_with_root()
    settings.apply_wear(root)
    root.GetAttribute("wear:minUsage").Set(2.0)
    with pytest.raises(SettingError) as info:
        settings.effective_settings(mesh)
    assert info.value.prim_path == "/Asset"
    assert "[0, 1]" in str(info.value) and "wear:minUsage" in str(info.value)


def test_min_must_be_below_max():
    stage, root, _ = _stage_with_root()
    settings.apply_wear(root, min_usage=0.6, max_usage=0.4)
    with pytest.raises(SettingError):
        settings.effective_settings(root)


def test_default_story_must_exist():
    stage, root, _ = _stage_with_root()
    settings.apply_wear(root, default_story="quiet")
    settings.apply_story(root, "busy")
    with pytest.raises(SettingError):
        settings.default_story(root)
    settings.apply_story(root, "quiet")
    assert settings.default_story(root) == "quiet"


@pytest.mark.parametrize(
    "name",
    [
        "none",
        "usageMap",
        "usageScale",
        "a/b",
        "..",
        "../escape",
        "9lives",
        "",
        "with space",
        "class",
        "x" * 65,
    ],
)
def test_invalid_story_names_are_refused(name):
    stage, root, _ = _stage_with_root()
    with pytest.raises(StoryNameError):
        settings.apply_story(root, name)
    assert settings.story_instances(root) == []


def test_raw_api_schema_metadata_is_read_without_has_api():
    stage, root, _ = _stage_with_root()
    listop = Sdf.TokenListOp()
    listop.prependedItems = ["WearAPI", "WearStoryAPI:busy"]
    root.SetMetadata("apiSchemas", listop)
    assert settings.has_wear_api(root)
    assert settings.story_instances(root) == ["busy"]


def test_story_name_with_trailing_newline_is_refused():
    with pytest.raises(StoryNameError):
        settings.check_story_name("quiet\n")


def test_class_prims_are_not_wear_roots_and_settings_stop_at_the_root():
    stage = Usd.Stage.CreateInMemory()
    template = stage.CreateClassPrim("/_WearDefaults")
    settings.apply_wear(template, seed=5)
    parent = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    parent.CreateAttribute("wear:seed", Sdf.ValueTypeNames.Int).Set(99)  # above any root
    root = UsdGeom.Xform.Define(stage, "/World/Asset").GetPrim()
    settings.apply_wear(root)
    mesh = UsdGeom.Mesh.Define(stage, "/World/Asset/Mesh").GetPrim()
    assert [p.GetPath() for p in settings.find_wear_roots(stage)] == ["/World/Asset"]
    assert settings.effective_settings(mesh).seed == 0  # the fallback, not /World's 99


def test_every_schema_doc_brief_is_a_whole_sentence():
    # usdGenSchema cuts userDocBrief at the first ". ": an "e.g. " in a doc string left stock
    # USD tools (usdview, the schema registry) showing "... (e.g." (issue 25)
    import re

    text = (PLUGIN_DIR / "generatedSchema.usda").read_text()
    briefs = re.findall(r'userDocBrief = "(.*?)"\n', text)
    assert len(briefs) > 20
    cut = [b for b in briefs if not b.endswith(".") or re.search(r"\b(e\.g|i\.e|etc)\.$", b)]
    assert not cut, cut
    assert "e.g." not in SCHEMA_SOURCE.read_text()
