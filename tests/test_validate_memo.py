"""validate reads each mesh once per run however many passes and stages compose it alike,
and again where a pass changes what extraction reads."""

from __future__ import annotations

from pxr import Sdf, Usd, UsdGeom, UsdShade
from stages import write_floor_and_block

from usdwear.validate import facts as facts_module
from usdwear.validate import validate_stage


def _with_variants(path, moved_points: bool) -> Usd.Stage:
    """/Asset referencing the floor and block of ``path``, with a wearStory variant set (a
    variant's opinions beat the reference's, not local ones): 'busy' binds the block another
    material; 'quiet' (when asked) also moves two of the block's points onto a third."""
    stage = Usd.Stage.CreateNew(str(path.parent / "with_variants.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    asset = stage.DefinePrim("/Asset")
    asset.GetReferences().AddReference(path.name, Sdf.Path("/Asset"))
    stage.SetDefaultPrim(asset)
    material = UsdShade.Material.Define(stage, "/Asset/Looks/Other")
    variants = stage.GetPrimAtPath("/Asset").GetVariantSets().AddVariantSet("wearStory")
    for name in ("busy", "quiet") if moved_points else ("busy",):
        variants.AddVariant(name)
        variants.SetVariantSelection(name)
        with variants.GetVariantEditContext():
            block = stage.GetPrimAtPath("/Asset/Block")
            UsdShade.MaterialBindingAPI.Apply(block).Bind(material)
            if name == "quiet":
                mesh = UsdGeom.Mesh(block)
                points = list(mesh.GetPointsAttr().Get())
                points[1] = points[2] = points[0]  # the faces on them lose their area
                mesh.GetPointsAttr().Set(points)
    variants.ClearVariantSelection()
    return stage


def test_a_pass_that_binds_another_material_reuses_the_extraction(tmp_path, monkeypatch):
    stage = _with_variants(write_floor_and_block(tmp_path), moved_points=False)
    extracted = []
    extract = facts_module.extract_mesh

    def counting(prim, **kwargs):
        extracted.append(str(prim.GetPath()))
        return extract(prim, **kwargs)

    monkeypatch.setattr(facts_module, "extract_mesh", counting)
    validate_stage(stage, builtins=False, codes=["WearDegenerateTriangles"])
    assert sorted(extracted) == ["/Asset/Block", "/Asset/Floor"]  # as opened and with busy selected


def test_a_pass_that_moves_the_points_is_read_again(tmp_path):
    stage = _with_variants(write_floor_and_block(tmp_path), moved_points=True)
    found = validate_stage(stage, builtins=False)
    block = [f for f in found if f.prim_path == "/Asset/Block"]
    # only the variant that collapsed the points has the geometry finding
    degenerate = [f for f in block if f.code == "WearDegenerateTriangles"]
    assert [f.contexts for f in degenerate] == [("</Asset>{wearStory=quiet}",)], block
