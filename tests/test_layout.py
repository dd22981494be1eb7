"""Layouts: referenced, instanced and point-instanced assets (benchmarks/layout_scene.py, small),
neighbours that invalidate a bake only from within AO reach, one wear per prototype."""

from __future__ import annotations

import sys

import numpy as np
from conftest import REPO_ROOT
from pxr import Gf, Usd, UsdGeom, UsdShade, Vt
from stages import define_box, write_usage_map

from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.run import collect_meshes, open_run
from usdwear.schema import settings
from usdwear.validate import validate_file

sys.path.insert(0, str(REPO_ROOT / "benchmarks"))
import layout_scene  # noqa: E402  (benchmarks/ is no package)

FAST = dict(ao_rays=2)
PROTOTYPE_MESH = "/Layout/Scatter/Prototypes/Pebble/Stone"


def _bound(stage, path):
    material, _ = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(path)).ComputeBoundMaterial()
    return material.GetPath()


def _small_layout(folder):
    return layout_scene.write_layout(folder, 12, resolution=16, cells=1, scatter=5)


def test_the_generated_layout_holds_references_instances_and_a_point_instancer(tmp_path):
    stage = Usd.Stage.Open(str(_small_layout(tmp_path)))
    meshes = [m for r in settings.find_wear_roots(stage) for m in settings.wear_meshes(r)]
    assert len(meshes) >= 12
    assert any(m.IsInstanceProxy() for m in meshes)
    assert any(not m.IsInstanceProxy() for m in meshes)
    assert PROTOTYPE_MESH in {str(m.GetPath()) for m in meshes}
    instancer = UsdGeom.PointInstancer(stage.GetPrimAtPath("/Layout/Scatter"))
    assert len(instancer.GetPositionsAttr().Get()) == 5


def test_a_point_instancer_prototype_gets_one_wear_shared_by_every_instance(tmp_path):
    shot = _small_layout(tmp_path)
    first = process(shot, ProcessOptions(**FAST))
    assert not first.errors
    # one material per (prototype mesh, story), bound to the prototype the instances draw
    pebble = [r for r in first.results if r.mesh_path == PROTOTYPE_MESH]
    assert sorted(r.story for r in pebble) == ["busy", "quiet"]
    overlay = Usd.Stage.Open(str(shot.with_name("layout.wear.usda")))
    root = overlay.GetPrimAtPath("/Layout/Scatter/Prototypes/Pebble")
    for story in ("busy", "quiet"):
        root.GetVariantSet("wearStory").SetVariantSelection(story)
        assert _bound(overlay, PROTOTYPE_MESH) == (
            f"/Layout/Scatter/Prototypes/Pebble/WearMaterials/{story}/Stone"
        )
    # the prototype bakes alone: no prop near where it is authored shades it, and it shades
    # no prop from there (it is not drawn there)
    run = open_run(shot, ProcessOptions(**FAST))
    roots, _ = collect_meshes(run)
    task = next(t for r in roots for t in r.meshes if t.mesh_path == PROTOTYPE_MESH)
    assert task.settings.bake_alone
    assert run.scene.index_of(PROTOTYPE_MESH) is None
    # scattering the instances elsewhere re-derives nothing
    layer = Usd.Stage.Open(str(shot))
    positions = UsdGeom.PointInstancer(layer.GetPrimAtPath("/Layout/Scatter")).GetPositionsAttr()
    moved = np.asarray(positions.Get(), dtype=np.float32) + np.float32(3.0)
    positions.Set(Vt.Vec3fArray.FromNumpy(moved))
    layer.GetRootLayer().Save()
    again = process(shot, ProcessOptions(**FAST))
    assert not again.errors and again.textures_written == 0
    report = validate_file(shot)
    assert not [f for f in report.findings if f.severity == "error"], report.findings


def _shot_with_neighbours(folder):
    """``shot.usda``: a wear block at the origin (AO reach 0.1 of its 1.73 diagonal) beside two
    plain boxes, /Near 0.05 away and /Far 5 away."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "shot.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    stage.SetDefaultPrim(root)
    define_box(stage, "/Asset/Block", (1, 1, 1), (0, 0, 0.5))
    for name, x in (("Near", 1.05), ("Far", 6.0)):
        box = define_box(stage, f"/{name}", (1, 1, 1), (0, 0, 0.5))
        box.AddTranslateOp().Set(Gf.Vec3d(x, 0, 0))
    (folder / "maps").mkdir(exist_ok=True)
    write_usage_map(folder / "maps" / "default.png")
    settings.apply_wear(root, usage_map="./maps/default.png", resolution=16)
    stage.GetRootLayer().Save()
    return path


def _move(shot, prim, x):
    stage = Usd.Stage.Open(str(shot))
    UsdGeom.Xformable(stage.GetPrimAtPath(prim)).GetOrderedXformOps()[0].Set(Gf.Vec3d(x, 0, 0))
    stage.GetRootLayer().Save()


def test_an_occluder_moved_within_reach_rebakes_one_moved_far_away_does_not(tmp_path):
    shot = _shot_with_neighbours(tmp_path / "shot")
    first = process(shot, ProcessOptions(**FAST))
    assert not first.errors and first.bakes_computed == 1
    _move(shot, "/Far", 9.0)  # still far beyond the block's reach
    far = process(shot, ProcessOptions(**FAST))
    assert far.textures_written == 0 and far.bakes_computed == 0
    _move(shot, "/Near", 1.1)  # still within reach: it shades the block differently
    near = process(shot, ProcessOptions(**FAST))
    assert near.bakes_computed == 1 and near.textures_written > 0
    _move(shot, "/Near", 7.0)  # out of reach now: the block's AO is its own
    gone = process(shot, ProcessOptions(**FAST))
    assert gone.bakes_computed == 1 and gone.textures_written > 0


def test_the_overlay_memo_holds_the_records_the_overlay_does_and_a_warm_run_uses_them(tmp_path):
    from usdwear.output import author
    from usdwear.output.overlay_memo import OverlayMemo

    shot = _shot_with_neighbours(tmp_path / "shot")
    assert not process(shot, ProcessOptions(**FAST)).errors
    overlay = shot.with_name("shot.wear.usda")
    memo = OverlayMemo(shot.parent / "shot_wear" / ".cache")
    parsed = author.previous_records(author.overlay_on_disk(overlay)[0])
    assert memo.records(overlay) == (parsed, False) and parsed
    before = overlay.read_bytes()
    again = process(shot, ProcessOptions(**FAST))
    assert not again.errors and again.overlay_written and overlay.read_bytes() == before
    # an overlay changed by anything else is read and authored anew, never trusted
    overlay.write_bytes(before.replace(b"wearStory", b"wearStory", 1) + b"\n")
    assert memo.records(overlay) is None
    third = process(shot, ProcessOptions(**FAST))
    assert not third.errors and overlay.read_bytes() == before


def test_wear_meshes_stand_in_for_their_occluder_reads_with_the_same_triangles(tmp_path):
    from usdwear.usd.geometry import scene_meshes

    shot = _small_layout(tmp_path)
    run = open_run(shot, ProcessOptions(**FAST))
    collect_meshes(run)
    fresh = scene_meshes(Usd.Stage.Open(str(shot)))
    assert [g.prim_path for g in run.scene] == [g.prim_path for g in fresh]
    assert len(fresh) > 12  # the wear meshes and the floor, no prototype
    for used, read in zip(run.scene, fresh, strict=True):
        assert used.corner_positions().tobytes() == read.corner_positions().tobytes()
