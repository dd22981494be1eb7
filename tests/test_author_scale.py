"""Authoring the overlay of many meshes under one wear root is linear in their count (issue 21,
B): the root's collections and collection bindings are written as specs in one change block,
so the stage recomposes the root once per story, not once per collection property (through
``Usd.CollectionAPI`` each new property re-read a prim definition holding every collection
before it: 1,000 meshes took 772 s). Asserted structurally (the change notices about the wear
root), never by wall-clock time; stock USD must still read every collection and binding.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from pxr import Sdf, Tf, Usd, UsdShade

from usdwear.output import author, contract
from usdwear.pipeline.results import StoryResult
from usdwear.pipeline.tasks import MeshTask, RootTask
from usdwear.schema import settings

ROOT = "/Set"
STORIES = ["busy", "quiet"]


def _run(count: int) -> tuple[list, dict]:
    """A wear root of ``count`` meshes in two stories, every (mesh, story) with a record."""
    # authoring reads a mesh task's path and id only
    meshes = [MeshTask(ROOT, f"{ROOT}/M{k}", f"M{k}", None, {}) for k in range(count)]
    root = RootTask(ROOT, "Set", STORIES, STORIES[0], meshes)
    records = {}
    for task in meshes:
        for story in STORIES:
            stem = f"set_wear/Set/{story}/{task.mesh_id}.0123456789ab"
            textures = {c: f"{stem}.{c}.png" for c in contract.WIRING}
            records[(task.mesh_path, story)] = StoryResult(
                task.mesh_path, story, "0123456789ab" * 4, textures, True, "st", {"r": 16}
            )
    return [root], records


def _author(count: int, tmp_path: Path) -> tuple[Sdf.Layer, int]:
    """The overlay layer of ``count`` meshes and how many change notices touched the wear root
    prim itself (its metadata or properties) while it was authored."""
    roots, records = _run(count)
    touched = []

    def changed(notice, _sender) -> None:
        paths = [*notice.GetResyncedPaths(), *notice.GetChangedInfoOnlyPaths()]
        if any(p.GetPrimPath() == Sdf.Path(ROOT) for p in paths):
            touched.append(1)

    listener = Tf.Notice.RegisterGlobally(Usd.Notice.ObjectsChanged, changed)
    try:
        source = Sdf.Layer.CreateAnonymous(".usda")
        layer = author.author_overlay(source, None, tmp_path / "set.wear.usda", roots, records)
    finally:
        listener.Revoke()
    return layer, len(touched)


def test_the_wear_root_is_recomposed_a_fixed_number_of_times_whatever_the_mesh_count(tmp_path):
    _, few = _author(10, tmp_path)
    _, many = _author(80, tmp_path)
    # per story: the variant, MaterialBindingAPI and one change block of every collection;
    # with one Usd.CollectionAPI call per mesh it was ~6 per mesh and story
    assert few == many
    assert many <= 8 * len(STORIES)


@pytest.mark.parametrize("count", [1, 25])
def test_stock_usd_reads_every_collection_and_binding(tmp_path, count):
    layer, _ = _author(count, tmp_path)
    stage = Usd.Stage.Open(layer)
    prim = stage.GetPrimAtPath(ROOT)
    for story in STORIES:
        prim.GetVariantSets().GetVariantSet(settings.VARIANT_SET).SetVariantSelection(story)
        applied = prim.GetAppliedSchemas()
        assert applied[0] == "MaterialBindingAPI"
        assert applied[1:] == [
            f"CollectionAPI:{contract.collection_name(f'M{k}')}" for k in range(count)
        ]
        collections = Usd.CollectionAPI.GetAllCollections(prim)
        assert len(collections) == count
        for k in range(count):
            collection = Usd.CollectionAPI(prim, contract.collection_name(f"M{k}"))
            query = collection.ComputeMembershipQuery()
            assert query.IsPathIncluded(Sdf.Path(f"{ROOT}/M{k}"))
            assert not query.IsPathIncluded(Sdf.Path(f"{ROOT}/M{k + 1}"))
            assert collection.GetExpansionRuleAttr().Get() == Usd.Tokens.expandPrims
        binding_api = UsdShade.MaterialBindingAPI(prim)
        for purpose in contract.MATERIAL_PURPOSES:
            bindings = binding_api.GetCollectionBindings(purpose)
            assert [b.GetMaterialPath() for b in bindings] == [
                Sdf.Path(contract.material_path(ROOT, story, f"M{k}")) for k in range(count)
            ]
            assert all(
                UsdShade.MaterialBindingAPI.GetMaterialBindingStrength(b.GetBindingRel())
                == UsdShade.Tokens.strongerThanDescendants
                for b in bindings
            )
