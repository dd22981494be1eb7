"""validate on a USD build without a file-format plugin (usd-core: no usdMtlx, no usdAbc).

A reference to a file that is there but that this USD cannot read is one environment finding
naming the plugin and the files, not the asset's error; a reference that is really broken
(a file that is not there) stays an error. The stages are built here: a ``.usda`` that
references a tiny ``.mtlx`` the way the public chess set does (``</MaterialX/Materials>``).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade
from stages import RED_MTLX

from usdwear.validate import formats, mtlx_rules, validate_file

COMPOSITION_ERROR = formats.COMPOSITION_ERROR
INVALID_BINDING = formats.INVALID_BINDING

no_mtlx = pytest.mark.skipif(mtlx_rules.usd_reads_mtlx(), reason="this USD reads .mtlx")
no_abc = pytest.mark.skipif(formats.readable_extension("abc"), reason="this USD reads .abc")


def _quad(stage: Usd.Stage, path: str, material: str) -> None:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    binding = UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim())
    binding.GetDirectBindingRel().SetTargets([Sdf.Path(material)])


def _stage(folder: Path, *, target: str = "/MaterialX/Materials") -> Path:
    """/Asset/Materials references look.mtlx's ``target``; /Asset/Quad binds M_red in it."""
    (folder / "look.mtlx").write_text(RED_MTLX)
    path = folder / "asset.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    asset = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    stage.SetDefaultPrim(asset)
    scope = stage.DefinePrim("/Asset/Materials", "Scope")
    scope.GetReferences().AddReference("./look.mtlx", Sdf.Path(target))
    materials = "/Asset/Materials" if target.endswith("Materials") else "/Asset/Materials/Materials"
    _quad(stage, "/Asset/Quad", f"{materials}/M_red")
    stage.GetRootLayer().Save()
    return path


def _codes(path: Path) -> dict:
    found = {}
    for finding in validate_file(path).findings:
        found.setdefault(finding.code, []).append(finding)
    return found


@no_mtlx
@pytest.mark.parametrize("target", ["/MaterialX/Materials", "/MaterialX"])
def test_a_mtlx_reference_is_one_environment_note_not_errors(tmp_path, target):
    path = _stage(tmp_path, target=target)
    codes = _codes(path)
    assert COMPOSITION_ERROR not in codes and INVALID_BINDING not in codes, codes
    (note,) = codes["WearMtlxReadDirectly"]
    assert note.severity == "info" and note.prim_path == "/"
    assert "usdMtlx" in note.message and str(tmp_path / "look.mtlx") in note.message
    assert validate_file(path, strict=True).passed


@no_mtlx
def test_a_binding_to_a_material_the_document_lacks_stays_an_error(tmp_path):
    path = _stage(tmp_path)
    stage = Usd.Stage.Open(str(path))
    _quad(stage, "/Asset/Typo", "/Asset/Materials/M_rde")
    stage.GetRootLayer().Save()
    codes = _codes(path)
    (typo,) = codes[INVALID_BINDING]
    assert typo.prim_path == "/Asset/Typo.material:binding" and typo.severity == "error"
    assert not validate_file(path).passed


@no_mtlx
def test_a_missing_mtlx_and_a_broken_reference_stay_errors(tmp_path):
    path = _stage(tmp_path)
    stage = Usd.Stage.Open(str(path))
    stage.DefinePrim("/Asset/Broken").GetReferences().AddReference("./missing.usda")
    stage.GetRootLayer().Save()
    (tmp_path / "look.mtlx").unlink()
    codes = _codes(path)
    broken = {f.prim_path for f in codes[COMPOSITION_ERROR]}
    assert broken == {"/Asset/Broken", "/Asset/Materials"}
    assert all(f.severity == "error" for f in codes[COMPOSITION_ERROR])
    assert [f.prim_path for f in codes["WearMtlxUnresolved"]] == ["/Asset/Materials"]
    assert "WearMtlxReadDirectly" not in codes
    assert not validate_file(path).passed


@no_abc
def test_an_alembic_without_usdabc_is_a_warning_naming_plugin_and_file(tmp_path):
    path = _stage(tmp_path)
    (tmp_path / "rock.abc").write_bytes(b"an alembic archive")
    stage = Usd.Stage.Open(str(path))
    rock = stage.DefinePrim("/Asset/Rock", "Xform")
    rock.GetReferences().AddReference("./rock.abc")
    _quad(stage, "/Asset/OnRock", "/Asset/Rock/Looks/M_stone")  # a material the .abc brings
    stage.DefinePrim("/Asset/Gone").GetReferences().AddReference("./gone.abc")
    stage.GetRootLayer().Save()
    codes = _codes(path)
    (warning,) = codes["WearFileFormatUnavailable"]
    assert warning.severity == "warning" and warning.prim_path == "/"
    assert "usdAbc" in warning.message and str(tmp_path / "rock.abc") in warning.message
    assert "gone.abc" not in warning.message
    # the .abc that is there is the environment's; the one that is not stays an error
    assert [f.prim_path for f in codes[COMPOSITION_ERROR]] == ["/Asset/Gone"]
    assert INVALID_BINDING not in codes
    report = validate_file(path)
    assert not report.passed
    (tmp_path / "gone.abc").write_bytes(b"another")
    assert validate_file(path).passed and not validate_file(path, strict=True).passed
