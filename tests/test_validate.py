"""usdwear validate: one fixture per defect gives its code; clean stages give nothing."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd
from stages import write_floor_and_block

from usdwear.bake.uv_raster import overlap_fraction, uv_coverage
from usdwear.cli import main
from usdwear.validate import RULES, mtlx_rules, validate_file, validate_stage
from usdwear.validate import command as validate_command
from usdwear.validate.registry import register_rule
from usdwear.validate.report import format_json, format_junit, parse_json, parse_junit
from usdwear.validate.rules import ERROR, RULE_FAILED, Rule

DATA = Path(__file__).resolve().parent / "data"
BAD = DATA / "bad"
SAMPLES = Path(__file__).resolve().parents[1] / "sample_stages"
_DOC_CODE = re.compile(r'^\s*doc = "(Wear[A-Za-z]+)[ :(]', re.MULTILINE)
#: fixtures whose defect needs options validate does not use (payloads are loaded; holes fine)
_NOT_VALIDATION_DEFECTS = {"unloaded_payload.usda", "ngon_holes.usda"}


def _fixture_code(path: Path) -> str | None:
    match = _DOC_CODE.search(path.read_text())
    return match.group(1) if match else None


def _bad_fixtures() -> list[Path]:
    return sorted(
        p for p in BAD.glob("*.usda") if p.name not in _NOT_VALIDATION_DEFECTS and _fixture_code(p)
    )


def _as_wear_root(fixture: Path, tmp_path: Path) -> Path:
    """A stage sublayering ``fixture`` with WearAPI applied on its default prim."""
    source = Sdf.Layer.FindOrOpen(str(fixture))
    if "WearAPI" in source.ExportToString():
        return fixture
    layer = Sdf.Layer.CreateNew(str(tmp_path / f"wear_{fixture.name}"))
    from pxr import UsdUtils

    UsdUtils.CopyLayerMetadata(source, layer)
    layer.subLayerPaths.clear()
    layer.subLayerPaths.append(str(fixture))
    over = Sdf.CreatePrimInLayer(layer, "/" + source.defaultPrim)
    over.specifier = Sdf.SpecifierOver
    over.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["WearAPI"]))
    layer.Save()
    return Path(layer.identifier)


def _no_overlay(finding) -> bool:
    """The warning every source with WearAPI and no overlay beside it gets (the fixtures are
    inputs, never processed)."""
    return finding.code == "WearOutputMissing" and "no overlay beside the stage" in finding.message


def _inputs(findings) -> tuple:
    return tuple(f for f in findings if not _no_overlay(f))


def _source_report(path, **kwargs):
    report = validate_file(path, **kwargs)
    return dataclasses.replace(report, findings=_inputs(report.findings))


def _wear_codes(findings) -> set[str]:
    return {f.code for f in _inputs(findings) if f.code.startswith("Wear")}


@pytest.mark.parametrize("fixture", _bad_fixtures(), ids=lambda p: p.stem)
def test_each_defect_fixture_reports_its_code(fixture, tmp_path):
    expected = _fixture_code(fixture)
    report = validate_file(_as_wear_root(fixture, tmp_path))
    codes = _wear_codes(report.findings)
    assert expected in codes
    finding = next(f for f in report.findings if f.code == expected)
    assert finding.severity == RULES[expected].severity
    if expected in {"WearUVOverlap", "WearUsageMapNotSquare", "WearBadEdgeTopology"}:
        assert report.passed  # warnings only
    if RULES[expected].severity == ERROR:
        assert not report.passed


_INPUT_FIXTURES = [
    "param_out_of_range", "min_not_below_max", "usage_scale_out_of_range", "story_name_invalid",
    "default_story_unknown", "unknown_api_schema", "usage_map_missing", "usage_map_unreadable",
    "usage_map_type", "usage_map_not_square", "uv_overlap", "non_manifold", "flipped_winding",
]  # fmt: skip


@pytest.mark.parametrize("name", _INPUT_FIXTURES)
def test_input_defects_report_only_their_code(name):
    # one defect does not cascade into other usdwear codes
    fixture = BAD / f"{name}.usda"
    findings = validate_file(fixture, builtins=False).findings
    assert _wear_codes(findings) == {_fixture_code(fixture)}


def test_clean_wear_stage_has_no_findings():
    report = validate_file(DATA / "clean" / "wear_quad.usda")
    assert _inputs(report.findings) == ()
    assert report.passed


def _sample_stages() -> list[Path]:
    return sorted(p for p in SAMPLES.glob("*/*.usda") if not p.name.endswith(".wear.usda"))


@pytest.mark.parametrize("stage", _sample_stages(), ids=lambda p: p.stem)
def test_sample_stages_have_no_findings(stage, tmp_path):
    # a copy without any process output a developer left beside the sample (the README's
    # first command writes one; after a code change it is rightly reported stale)
    folder = tmp_path / stage.parent.name
    shutil.copytree(stage.parent, folder, ignore=shutil.ignore_patterns("*_wear", "*.wear.usda"))
    report = validate_file(folder / stage.name, strict=True)
    # the step stool's MaterialX document is a note where USD has no usdMtlx (usd-core)
    noted = "WearMtlxReadDirectly" if not mtlx_rules.usd_reads_mtlx() else None
    assert [f"{f.prim_path} {f.code}" for f in _inputs(report.findings) if f.code != noted] == []


# --- reports ------------------------------------------------------------------------------


def test_json_and_junit_carry_the_same_findings():
    report = _source_report(BAD / "usage_map_missing.usda")
    assert report.findings
    from_json = parse_json(format_json(report))
    assert from_json == list(report.findings)
    assert json.loads(format_json(report))["passed"] is False
    junit = format_junit(report)
    ET.fromstring(junit)  # well-formed
    assert sorted(parse_junit(junit)) == sorted(
        (f.prim_path, f.code, f.severity) for f in report.findings
    )
    root = ET.fromstring(junit)
    cases = list(root.iter("testcase"))
    failed = [c for c in cases if c.find("failure") is not None]
    assert len(failed) == int(root.get("failures")) == len(report.findings)
    # a testcase per rule that ran: rules with findings plus one passing case per clean rule
    assert {c.get("classname").rsplit(".", 1)[-1] for c in cases} >= set(RULES)


def test_junit_testcases_are_named_by_rule_and_site(tmp_path):
    bad = _source_report(BAD / "usage_map_missing.usda")
    clean = _source_report(DATA / "clean" / "wear_quad.usda")
    for report in (bad, clean):
        cases = list(ET.fromstring(format_junit(report)).iter("testcase"))
        names = [c.get("name") for c in cases]
        assert len(set(names)) == len(names)  # one testcase per (rule, site)
        assert {c.get("classname") for c in cases} == set(report.rules)
        for case in cases:
            assert case.get("name").startswith(case.get("classname") + " ")
    cases = ET.fromstring(format_junit(bad)).iter("testcase")
    failed = {(c.get("classname"), c.get("name")) for c in cases if c.find("failure") is not None}
    assert len(failed) == len(bad.findings)
    for finding in bad.findings:
        site = finding.prim_path
        shown = site if Path(site).is_file() else f"<{site}>"  # a layer, or a prim path
        assert (finding.rule, f"{finding.rule} {shown}") in failed


def test_a_raising_python_validator_becomes_a_finding():
    def broken(_facts):
        raise ZeroDivisionError("rule bug")
        yield  # pragma: no cover

    rule = Rule("WearTestRaises", ERROR, "A rule that raises, for the test.", broken)
    register_rule(rule)
    stage = Usd.Stage.Open(str(DATA / "clean" / "wear_quad.usda"))
    findings = validate_stage(stage, codes=["WearTestRaises"])
    assert [f.code for f in findings] == [RULE_FAILED]
    assert findings[0].rule == "WearTestRaises"


# --- command ------------------------------------------------------------------------------


def _run(argv) -> int:
    return validate_command.main(argv)


def test_exit_codes(tmp_path, capsys):
    assert _run([str(DATA / "clean" / "wear_quad.usda")]) == 0
    assert _run([str(BAD / "param_out_of_range.usda")]) == 1
    not_square = str(BAD / "usage_map_not_square.usda")
    assert _run([not_square]) == 0
    assert _run([not_square, "--strict"]) == 1
    garbage = tmp_path / "garbage.usda"
    garbage.write_text("this is not usd\n")
    assert _run([str(garbage)]) == 1  # there, but not USD: content
    assert _run([str(tmp_path / "missing.usda")]) == 2
    assert _run([str(BAD / "param_out_of_range.usda"), "--rule", "NoSuchRule"]) == 2
    assert _run([]) == 2
    capsys.readouterr()


def test_rule_subset_and_list(capsys):
    bad = str(BAD / "param_out_of_range.usda")
    assert _run([bad, "--rule", "WearUVOverlap", "--rule", "WearMissingUVs"]) == 0
    assert _run([bad, "--rule", "WearParameterOutOfRange"]) == 1
    capsys.readouterr()
    assert _run(["--list-rules"]) == 0
    listed = capsys.readouterr().out
    for code in RULES:
        assert code in listed
    assert "usdShadeValidators:NormalMapTextureValidator" in listed


def test_warning_rules_do_not_say_the_mesh_cannot_be_baked():
    # a warning lets process go ahead: its description says what process does instead
    for rule in RULES.values():
        if rule.severity != ERROR:
            assert "cannot be baked" not in rule.description, rule.code
    for code in ("WearTimeSampledPoints", "WearDegenerateTriangles", "WearUVSetFallback",
                 "WearBadNormals"):  # fmt: skip
        assert RULES[code].severity == "warning"
        assert "process" in RULES[code].description and "Fix: " in RULES[code].description


def test_output_file_formats(tmp_path, capsys):
    bad = str(BAD / "default_story_unknown.usda")
    out = tmp_path / "report" / "junit.xml"
    out.parent.mkdir()  # --output never creates folders (a typo would pass silently)
    assert _run([bad, "--format", "junit", "--output", str(out)]) == 1
    assert ("/Asset", "WearDefaultStoryUnknown", ERROR) in parse_junit(out.read_text())
    text = tmp_path / "report.txt"
    assert _run([bad, "--output", str(text)]) == 1
    assert "\n</Asset> WearDefaultStoryUnknown: " in "\n" + text.read_text()
    capsys.readouterr()


def test_output_into_a_missing_folder_is_a_usage_error(tmp_path, capsys):
    clean = str(DATA / "clean" / "wear_quad.usda")
    missing = tmp_path / "nonexistent" / "v.xml"
    assert _run([clean, "--format", "junit", "--output", str(missing)]) == 2
    assert _run(["--list-rules", "--output", str(missing)]) == 2
    assert not missing.parent.exists()  # nothing created
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(str(missing) in line for line in err)


def test_text_output_to_a_file_still_prints_the_summary(tmp_path, capsys):
    bad = str(BAD / "default_story_unknown.usda")
    text = tmp_path / "report.txt"
    assert _run([bad, "--output", str(text)]) == 1
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and str(text) in out[0]
    assert "WearDefaultStoryUnknown" in text.read_text()


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc")
def test_a_report_that_cannot_be_written_is_one_line_naming_the_file(capsys):
    clean = str(DATA / "clean" / "wear_quad.usda")
    assert _run([clean, "--format", "junit", "--output", "/proc/v.xml"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/proc/v.xml" in err[0] and ".v.xml." not in err[0]


# --- UV raster kernel ----------------------------------------------------------------------


def _rect(u0, u1, v0, v1) -> np.ndarray:
    return np.array(
        [[[u0, v0], [u1, v0], [u1, v1]], [[u0, v0], [u1, v1], [u0, v1]]], dtype=np.float64
    )


def test_two_triangles_of_a_square_do_not_overlap():
    coverage = uv_coverage(_rect(0, 1, 0, 1), resolution=32)
    assert coverage.max() == 1
    assert overlap_fraction(_rect(0, 1, 0, 1)) == 0.0


def test_stacked_islands_overlap_fully_and_offsets_overlap_analytically():
    square = _rect(0, 1, 0, 1)
    assert overlap_fraction(np.concatenate([square, square])) == 1.0
    # [0, .5] and [.25, .75] in u: shared .25 of a covered .75
    halves = np.concatenate([_rect(0, 0.5, 0, 1), _rect(0.25, 0.75, 0, 1)])
    assert overlap_fraction(halves, resolution=256) == pytest.approx(1 / 3)


def test_coverage_rows_run_top_down():
    top_left = _rect(0, 0.5, 0.5, 1)  # t near 1 is row 0
    coverage = uv_coverage(top_left, resolution=4)
    # 4 texel centres in the quadrant; the 2 on its diagonal belong to neither triangle
    assert coverage[:2, :2].sum() == 2
    assert coverage[2:, :].sum() == 0 and coverage[:, 2:].sum() == 0


def test_subdivided_triangles_do_not_overlap():
    rng = np.random.default_rng(0)
    corners = np.array([[0.1, 0.1], [0.9, 0.2], [0.4, 0.8]])
    centre = corners.mean(axis=0)
    fan = np.array([[corners[i], corners[(i + 1) % 3], centre] for i in range(3)])
    assert overlap_fraction(fan) == 0.0
    assert uv_coverage(fan).sum() == uv_coverage(corners[None]).sum()
    shuffled = fan[rng.permutation(3)][:, ::-1]  # order and winding do not matter
    assert np.array_equal(uv_coverage(shuffled), uv_coverage(fan))


def test_validators_print_no_raw_usd_warnings_beside_the_report(capfd):
    from usdwear.cli import main

    assert main(["validate", str(BAD / "usage_map_missing.usda")]) == 1
    out, err = capfd.readouterr()
    assert "WearUsageMapMissing" in out
    assert "Warning: in" not in out + err  # the finding says it once; no TF_WARNING echo


def test_a_source_with_wear_api_and_no_overlay_warns_that_the_output_is_missing(tmp_path, capsys):
    # issue 25: validate passed such a source silently, as if its output had been checked
    shot = write_floor_and_block(tmp_path)
    report = validate_file(shot)
    (missing,) = [f for f in report.findings if f.code == "WearOutputMissing"]
    assert missing.severity == "warning" and missing.prim_path == "/Asset"
    assert "shot.wear.usda" in missing.message and report.passed
    assert _run([str(shot), "--strict"]) == 1
    assert main(["process", str(shot), "--resolution", "32", "--rays", "2"]) == 0
    again = validate_file(shot)  # the overlay beside it is validated instead
    assert not [f for f in again.findings if "no overlay beside" in f.message]
    capsys.readouterr()
