"""The layout-scale paths (occluder index, overlay memo, outline re-collect) with main's aging
stories, UDIM tiles and automatic UVs: warm runs skip authoring only when nothing authoring
reads changed, and the occluders are those of a plain read."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd
from stages import write_udim_block
from test_aging import _write_stage as write_aging_stage
from test_uv_layouts import _auto_uvs_of, _without_uvs_and_overlapping

from usdwear.cache.bake import bake_key
from usdwear.output import author
from usdwear.output.overlay_memo import OverlayMemo, authoring_digest
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.run import collect_meshes, open_run
from usdwear.pipeline.tasks import bake_settings_for, occluders_for
from usdwear.usd.geometry import scene_meshes

FAST = ProcessOptions(ao_rays=2)
SHOTS = {
    "aging": lambda folder: write_aging_stage(folder),
    "udim": lambda folder: write_udim_block(folder),
    "auto_uv": lambda folder: _without_uvs_and_overlapping(folder),
}


def _overlay_of(shot):
    return shot.with_name(shot.stem + ".wear.usda")


@pytest.mark.parametrize("kind", sorted(SHOTS))
def test_the_memo_holds_tiles_samples_and_a_warm_run_authors_nothing(kind, tmp_path, monkeypatch):
    shot = SHOTS[kind](tmp_path / kind)
    first = process(shot, FAST)
    assert not first.errors and first.overlay_written
    overlay = _overlay_of(shot)
    parsed = author.previous_records(author.overlay_on_disk(overlay)[0])
    memo = OverlayMemo(shot.parent / "shot_wear" / ".cache")
    assert memo.records(overlay) == (parsed, False) and parsed
    if kind == "aging":
        assert any(r.samples for r in parsed.values())
    if kind == "udim":
        assert any(r.tiles for r in parsed.values())
    before = overlay.read_bytes()

    def refuse(*args, **kwargs):
        raise AssertionError("a warm run authored the overlay")

    monkeypatch.setattr(author, "author_overlay", refuse)
    monkeypatch.setattr(author, "overlay_on_disk", refuse)  # nor parsed it
    again = process(shot, FAST)
    assert not again.errors and again.textures_written == 0
    assert overlay.read_bytes() == before


def test_the_digest_covers_tiles_samples_and_automatic_uvs(tmp_path):
    shot = _without_uvs_and_overlapping(tmp_path)
    assert not process(shot, FAST).errors
    overlay = _overlay_of(shot)
    records = author.previous_records(author.overlay_on_disk(overlay)[0])
    stage = Usd.Stage.Open(str(shot))  # kept open: the layer lives while it does
    layer = stage.GetRootLayer()

    def digest(records=records, **extra):
        return authoring_digest(layer, shot, overlay, [], records, keep_instances=False, **extra)

    key = next(iter(records))
    plain = digest()
    assert digest(records={**records, key: records[key]._replace(tiles=(1001, 1002))}) != plain
    sampled = {1.0: author.PriorSample("h", {"baseColor": "x.png"}, "")}
    assert digest(records={**records, key: records[key]._replace(samples=sampled)}) != plain
    uvs = np.zeros((6, 2), dtype=np.float32)
    assert digest(auto_uvs={"/Asset/Block": uvs}) != plain
    assert digest(auto_uvs={"/Asset/Block": uvs + 0.5}) != digest(auto_uvs={"/Asset/Block": uvs})
    assert digest(kept_auto_uvs=["/Asset/Block"]) != plain


def test_a_partial_run_after_a_warm_one_keeps_the_automatic_uvs(tmp_path):
    shot = _without_uvs_and_overlapping(tmp_path)
    first = process(shot, FAST)
    assert not process(shot, FAST).errors  # warm: the memo stands in
    stage = Usd.Stage.Open(str(first.overlay))
    before = _auto_uvs_of(stage, "/Asset/Block")
    partial = process(shot, ProcessOptions(ao_rays=2, only=["/Asset/Floor"], force=True))
    assert not partial.errors
    stage = Usd.Stage.Open(str(first.overlay))
    np.testing.assert_array_equal(_auto_uvs_of(stage, "/Asset/Block"), before)


@pytest.mark.parametrize("kind", ["udim", "auto_uv"])
def test_the_index_gives_the_occluders_and_keys_of_a_plain_read(kind, tmp_path):
    shot = SHOTS[kind](tmp_path / kind)
    run = open_run(shot, FAST)
    roots, errors = collect_meshes(run)
    assert not errors
    fresh = scene_meshes(Usd.Stage.Open(str(shot)))
    assert [g.prim_path for g in run.scene] == [g.prim_path for g in fresh]
    for used, read in zip(run.scene, fresh, strict=True):
        assert used.corner_positions().tobytes() == read.corner_positions().tobytes()
    for task in (t for r in roots for t in r.meshes):
        settings = bake_settings_for(task, FAST)
        assert bake_key(task.geometry, occluders_for(task, run.scene), settings) == bake_key(
            task.geometry, occluders_for(task, fresh), settings
        )
