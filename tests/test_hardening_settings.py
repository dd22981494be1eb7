"""Bad settings and bad ``apply`` requests: one named line each, no traceback, nothing lost.

Settings authored with another type than the schema's or only as time samples stop
``process`` and are ``validate`` findings, from one check; ``apply`` refuses UV set names
that are no property names, ``-o`` files the stage reads, and writing into a usdz package.
"""

from __future__ import annotations

import os

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdUtils

import usdwear
from usdwear.cli import main
from usdwear.errors import SettingError
from usdwear.schema import settings
from usdwear.schema.settings import TIME_SAMPLES_ONLY, WRONG_TYPE, SettingAuthoringError
from usdwear.validate import validate_file

_QUAD = """
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "vertex"
        )
"""


def _stage_text(root_lines: str = "", mesh_lines: str = "") -> str:
    return f"""#usda 1.0
(
    defaultPrim = "A"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "A" (
    prepend apiSchemas = ["WearAPI", "WearStoryAPI:busy"]
)
{{
    {root_lines}
    def Mesh "Floor"
    {{
        {mesh_lines}
        {_QUAD}
    }}
}}
"""


def _in_memory(root_lines: str = "", mesh_lines: str = "") -> Usd.Stage:
    layer = Sdf.Layer.CreateAnonymous(".usda")
    assert layer.ImportFromString(_stage_text(root_lines, mesh_lines))
    return Usd.Stage.Open(layer)


def _write(path, root_lines: str = "", mesh_lines: str = ""):
    path.write_text(_stage_text(root_lines, mesh_lines))
    return path


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith(f"usdwear {command}: error:")]
    assert len(lines) == 1, err
    return lines[0]


def _read_all(stage: Usd.Stage) -> None:
    """What process reads for every mesh (collect): settings and every story's settings."""
    for root in settings.find_wear_roots(stage):
        for mesh in settings.wear_meshes(root):
            settings.effective_settings(mesh)
            for story in settings.stories(root):
                settings.story_settings(mesh, story)


# --- 1. wrong attribute types --------------------------------------------------------------


@pytest.mark.parametrize(
    ("line", "attribute", "authored", "expected"),
    [
        ('string wear:usageMap = "maps/usage.png"', "wear:usageMap", "string", "asset"),
        ("float wear:paintColor = 0.5", "wear:paintColor", "float", "color3f"),
        ("float3 wear:paintColor = (0.5, 0.5, 0.5)", "wear:paintColor", "float3", "color3f"),
        ('string wear:stairs = "off"', "wear:stairs", "string", "bool"),
        ("float wear:resolution = 32.7", "wear:resolution", "float", "int"),
        ("double wear:minUsage = 0.2", "wear:minUsage", "double", "float"),
        ('string wear:underMaterial = "wood"', "wear:underMaterial", "string", "token"),
        (
            'string wear:story:busy:usageScale = "2"',
            "wear:story:busy:usageScale",
            "string",
            "float",
        ),
        (
            'string wear:story:busy:usageMap = "b.png"',
            "wear:story:busy:usageMap",
            "string",
            "asset",
        ),
    ],
)
def test_a_setting_of_the_wrong_type_is_a_named_setting_error(line, attribute, authored, expected):
    stage = _in_memory(root_lines=line)
    with pytest.raises(SettingError) as caught:
        _read_all(stage)
    error = caught.value
    assert isinstance(error, SettingAuthoringError) and error.code == WRONG_TYPE
    assert (error.prim_path, error.attribute) == ("/A", attribute)
    message = str(error)
    assert message.startswith(f"</A> {attribute}: authored as {authored} ")
    assert f"the schema says {expected}" in message and "re-author" in message
    assert "\n" not in message


def test_the_string_off_is_not_read_as_on():
    stage = _in_memory(root_lines='string wear:stairs = "off"')
    with pytest.raises(SettingError, match='"off"'):
        settings.effective_settings(stage.GetPrimAtPath("/A/Floor"))
    fine = _in_memory(root_lines="bool wear:stairs = 0")
    assert settings.effective_settings(fine.GetPrimAtPath("/A/Floor")).stairs is False


def test_the_error_names_the_prim_that_authors_the_value():
    stage = _in_memory(mesh_lines="float wear:resolution = 32.7")
    with pytest.raises(SettingError) as caught:
        settings.effective_settings(stage.GetPrimAtPath("/A/Floor"))
    assert caught.value.prim_path == "/A/Floor" and "32.7" in str(caught.value)
    settings.effective_settings(stage.GetPrimAtPath("/A"))  # the root itself is fine


def test_a_wrong_type_in_a_weaker_layer_that_a_stronger_opinion_overrides_is_fine():
    weak = Sdf.Layer.CreateAnonymous(".usda")
    weak.ImportFromString(_stage_text(root_lines='string wear:stairs = "on"'))
    strong = Sdf.Layer.CreateAnonymous(".usda")
    strong.ImportFromString('#usda 1.0\nover "A"\n{\n    bool wear:stairs = 1\n}\n')
    strong.subLayerPaths.append(weak.identifier)
    stage = Usd.Stage.Open(strong)
    assert settings.effective_settings(stage.GetPrimAtPath("/A/Floor")).stairs is True


def test_validate_reports_what_process_stops_on(tmp_path, capsys):
    path = _write(tmp_path / "shot.usda", root_lines='string wear:stairs = "off"')
    report = validate_file(path, builtins=False)
    wrong = [f for f in report.findings if f.code == WRONG_TYPE]
    assert [(f.prim_path, f.severity) for f in wrong] == [("/A", "error")]
    # no other rule trips over the value (nor raises on it)
    assert {f.code for f in report.findings} == {WRONG_TYPE}
    stage = Usd.Stage.Open(str(path))
    with pytest.raises(SettingAuthoringError) as caught:
        _read_all(stage)
    assert wrong[0].message == caught.value.detail  # the same check
    del stage

    assert main(["process", str(path)]) == 1
    line = _one_line_error(capsys, "process")
    assert "</A> wear:stairs" in line and "string" in line and "bool" in line
    assert not (tmp_path / "shot.wear.usda").exists()


def test_validate_reports_a_wrong_type_below_the_wear_root(tmp_path):
    path = _write(tmp_path / "shot.usda", mesh_lines='string wear:story:busy:usageScale = "2"')
    report = validate_file(path, builtins=False, codes=[WRONG_TYPE, "WearParameterOutOfRange"])
    assert [(f.prim_path, f.code) for f in report.findings] == [("/A/Floor", WRONG_TYPE)]
    assert "wear:story:busy:usageScale" in report.findings[0].message


# --- 2. settings with only time samples ----------------------------------------------------


# wear:story:<story>:usageScale may have only time samples: the story ages (test_aging.py)
@pytest.mark.parametrize("attribute", ["wear:minUsage", "wear:paintColor"])
def test_a_setting_with_only_time_samples_is_a_named_setting_error(attribute):
    kind = {"wear:paintColor": "color3f"}.get(attribute, "float")
    value = "(0.5, 0.5, 0.5)" if kind == "color3f" else "0.2"
    line = f"{kind} {attribute}.timeSamples = {{ 1: {value}, 24: {value} }}"
    stage = _in_memory(mesh_lines=line)
    with pytest.raises(SettingError) as caught:
        _read_all(stage)
    error = caught.value
    assert isinstance(error, SettingAuthoringError) and error.code == TIME_SAMPLES_ONLY
    assert (error.prim_path, error.attribute) == ("/A/Floor", attribute)
    assert "only time samples (2)" in str(error) and "default" in str(error)


def test_time_samples_beside_a_default_are_fine_and_the_check_can_be_relaxed(monkeypatch):
    both = _in_memory(
        root_lines="float wear:minUsage = 0.1\nfloat wear:minUsage.timeSamples = {1: 0.2}"
    )
    assert settings.effective_settings(both.GetPrimAtPath("/A/Floor")).min_usage == 0.1
    line = "float wear:story:busy:usageScale.timeSamples = {1: 2}"
    monkeypatch.setattr(settings, "TIME_SAMPLED_SETTINGS", frozenset({"usageScale"}))
    settings.story_settings(_in_memory(root_lines=line).GetPrimAtPath("/A/Floor"), "busy")


def test_validate_and_process_agree_on_time_samples(tmp_path, capsys):
    path = _write(tmp_path / "shot.usda", root_lines="float wear:maxUsage.timeSamples = {1: 0.8}")
    report = validate_file(path, builtins=False)
    assert [(f.prim_path, f.code) for f in report.findings] == [("/A", TIME_SAMPLES_ONLY)]
    assert main(["process", str(path)]) == 1
    line = _one_line_error(capsys, "process")
    assert "wear:maxUsage has only time samples (1)" in line


# --- apply re-authors such values with the schema's type ----------------------------------


def test_apply_re_authors_a_wrong_type_and_a_time_sampled_value(tmp_path, capsys):
    lines = 'string wear:stairs = "off" (doc = "kept")\nfloat wear:minUsage.timeSamples = {1: 0.2}'
    path = _write(tmp_path / "shot.usda", root_lines=lines)
    before = path.read_bytes()
    # another flag: refused, naming the value already in the stage and the flag that fixes it
    assert main(["apply", "/A", str(path), "--seed", "3"]) == 2
    line = _one_line_error(capsys, "apply")
    assert "wear:minUsage" in line and "--min-usage" in line
    assert path.read_bytes() == before
    assert main(["apply", "/A", str(path), "--stairs", "off", "--min-usage", "0.2"]) == 0
    layer = Sdf.Layer.OpenAsAnonymous(str(path))  # parses back
    stairs = layer.GetAttributeAtPath("/A.wear:stairs")
    assert str(stairs.typeName) == "bool" and stairs.default is False
    assert stairs.documentation == "kept"
    assert layer.GetAttributeAtPath("/A.wear:minUsage").default == pytest.approx(0.2)
    assert validate_file(path, builtins=False).passed


def test_apply_re_authors_a_story_setting_of_the_wrong_type(tmp_path):
    path = _write(tmp_path / "shot.usda", root_lines='string wear:story:busy:usageScale = "2"')
    assert main(["apply", "/A", str(path), "--story", "busy", "--usage-scale", "2"]) == 0
    layer = Sdf.Layer.OpenAsAnonymous(str(path))
    scale = layer.GetAttributeAtPath("/A.wear:story:busy:usageScale")
    assert str(scale.typeName) == "float" and scale.default == 2.0


# --- the Python twin refuses values a coercion would change -------------------------------


@pytest.mark.parametrize(
    ("values", "attribute"),
    [
        ({"stairs": "off"}, "wear:stairs"),
        ({"resolution": 32.7}, "wear:resolution"),
        ({"paint_color": 0.5}, "wear:paintColor"),
        ({"min_usage": "0.2"}, "wear:minUsage"),
        ({"uv_set": "st\nfoo"}, "wear:uvSet"),
        ({"uv_set": "1st"}, "wear:uvSet"),
        ({"story": "busy", "story_usage_scale": "2"}, "wear:story:busy:usageScale"),
    ],
)
def test_apply_wear_refuses_a_value_of_the_wrong_kind_and_authors_nothing(values, attribute):
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/A")
    before = stage.GetRootLayer().ExportToString()
    with pytest.raises(SettingError) as caught:
        usdwear.apply_wear(stage, "/A", **values)
    assert caught.value.attribute == attribute and caught.value.prim_path == "/A"
    assert "\n" not in str(caught.value)
    assert stage.GetRootLayer().ExportToString() == before


# --- 3. UV set names -----------------------------------------------------------------------


def test_apply_refuses_a_uv_set_that_is_no_property_name(tmp_path, capsys):
    path = _write(tmp_path / "shot.usda")
    before = path.read_bytes()
    for bad in ("st\nfoo", "st foo", "primvars:st", ""):
        assert main(["apply", "/A", str(path), "--uv-set", bad]) == 2
        line = _one_line_error(capsys, "apply")
        assert "--uv-set" in line and "wear:uvSet" in line
    assert path.read_bytes() == before
    assert main(["apply", "/A", str(path), "--uv-set", "map1"]) == 0


def test_an_authored_uv_set_that_is_no_property_name_stops_process_and_validate(tmp_path):
    path = _write(tmp_path / "shot.usda", root_lines='uniform token wear:uvSet = "st foo"')
    stage = Usd.Stage.Open(str(path))
    with pytest.raises(SettingError, match="wear:uvSet"):
        settings.effective_settings(stage.GetPrimAtPath("/A/Floor"))
    del stage
    report = validate_file(path, builtins=False, codes=["WearParameterOutOfRange"])
    assert [f.code for f in report.findings] == ["WearParameterOutOfRange"]


# --- 4. apply -o never overwrites what the stage reads -------------------------------------


@pytest.fixture
def shot_with_inputs(tmp_path):
    """shot.usda sublayering sub.usda (and a sublayer not written yet), referencing
    parts/ref.usda and reading maps/usage.png."""
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "usage.png").write_bytes(b"\x89PNG painted")
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "ref.usda").write_text(
        '#usda 1.0\n(defaultPrim = "R")\ndef Xform "R" {}\n'
    )
    (tmp_path / "sub.usda").write_text("#usda 1.0\n")
    path = tmp_path / "shot.usda"
    path.write_text(
        "#usda 1.0\n"
        '(\n    defaultPrim = "A"\n    metersPerUnit = 0.01\n'
        "    subLayers = [@./sub.usda@, @./later.usda@]\n)\n"
        'def Xform "A" (prepend apiSchemas = ["WearAPI"])\n{\n'
        "    asset wear:usageMap = @./maps/usage.png@\n"
        '    def Xform "Part" (prepend references = @./parts/ref.usda@) {}\n}\n'
    )
    return path


@pytest.mark.parametrize(
    ("output", "words"),
    [
        ("maps/usage.png", "not a USD layer file name"),
        ("notes.txt", "not a USD layer file name"),
        ("shot.usdz", "not a USD layer file name"),
        ("sub.usda", "a layer it composes"),
        ("parts/ref.usda", "a layer it composes"),
        ("later.usda", "does not exist yet"),
    ],
)
def test_apply_refuses_an_output_the_stage_reads(shot_with_inputs, capsys, output, words):
    folder = shot_with_inputs.parent
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert (
        main(["apply", "/A", str(shot_with_inputs), "--seed", "3", "-o", str(folder / output)]) == 2
    )
    line = _one_line_error(capsys, "apply")
    assert f"-o {folder / output}" in line and words in line
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


def test_apply_refuses_an_output_that_reaches_an_input_through_a_symlink(shot_with_inputs, capsys):
    folder = shot_with_inputs.parent
    (folder / "alias.usda").symlink_to(folder / "sub.usda")
    assert main(["apply", "/A", str(shot_with_inputs), "-o", str(folder / "alias.usda")]) == 2
    assert "a layer it composes" in _one_line_error(capsys, "apply")
    assert (folder / "sub.usda").read_text() == "#usda 1.0\n"


def test_apply_writes_a_new_layer_or_the_stage_itself(shot_with_inputs):
    folder = shot_with_inputs.parent
    out = folder / "publish" / "shot.usda"
    assert main(["apply", "/A", str(shot_with_inputs), "--seed", "3", "-o", str(out)]) == 0
    assert Usd.Stage.Open(str(out)).GetAttributeAtPath("/A.wear:seed").Get() == 3
    same = str(shot_with_inputs)
    assert main(["apply", "/A", same, "--seed", "4", "-o", same]) == 0  # = in place
    assert Usd.Stage.Open(same).GetAttributeAtPath("/A.wear:seed").Get() == 4


# --- 4b. usdz packages are read-only -------------------------------------------------------


def test_apply_on_a_usdz_package_is_refused_in_place_and_writes_a_layer_over_it(
    shot_with_inputs, capsys
):
    folder = shot_with_inputs.parent
    package = folder / "shot.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(shot_with_inputs), str(package))
    before = package.read_bytes()
    assert main(["apply", "/A", str(package), "--seed", "3"]) == 2
    line = _one_line_error(capsys, "apply")
    assert "usdz" in line and "read-only" in line and "-o" in line
    assert package.read_bytes() == before

    out = folder / "publish" / "over.usda"
    assert (
        main(["apply", "/A", str(package), "--seed", "3", "--story", "busy", "-o", str(out)]) == 0
    )
    assert package.read_bytes() == before
    stage = Usd.Stage.Open(str(out))
    root = stage.GetPrimAtPath("/A")
    assert settings.effective_settings(root).seed == 3
    assert settings.stories(root) == ["busy"]
    assert stage.GetPrimAtPath("/A/Part").IsValid()  # the package's reference still composes
    assert UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/A")
    assert not os.path.isabs(stage.GetRootLayer().subLayerPaths[0])  # the folder may move
