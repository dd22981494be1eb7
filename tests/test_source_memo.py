"""usdwear.source.memo: what a run reads many times (a .mtlx, a texture) is read once in it,
and never kept past the run nor past an edit of the file; images.values_unused: validate's
read of the asset's material says what the full read says without decoding its pixels."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from fixtures import make_source_looks as fx
from pxr import Usd
from stages import RED_MTLX

from usdwear.bake.lookup import lookup_only_maps
from usdwear.files.textures import write_texture
from usdwear.source import images, memo, mtlx_document, read_source_look
from usdwear.source.images import TextureCache
from usdwear.usd.geometry import extract_mesh


@pytest.fixture
def parses(monkeypatch):
    counted = []
    parse = mtlx_document._parsed

    def counting(path):
        counted.append(path)
        return parse(path)

    monkeypatch.setattr(mtlx_document, "_parsed", counting)
    return counted


def _touch_later(path) -> None:
    stat = os.stat(path)
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))


def test_a_document_is_parsed_once_in_a_run_and_again_after_an_edit(tmp_path, parses):
    path = str(tmp_path / "look.mtlx")
    (tmp_path / "look.mtlx").write_text(RED_MTLX)
    outside = [mtlx_document.read_document(path, "M_red", "/M") for _ in range(2)]
    assert len(parses) == 2  # no run: every read parses
    with memo.reading_once():
        inside = [mtlx_document.read_document(path, "M_red", f"/M{i}") for i in range(3)]
        assert len(parses) == 3
        (tmp_path / "look.mtlx").write_text(RED_MTLX.replace("SR_red", "SR_blue"))
        _touch_later(path)
        edited = mtlx_document.read_document(path, "M_red", "/M")
        assert len(parses) == 4
    assert edited.surface.label != inside[0].surface.label
    # the same network and messages as a fresh read
    assert [n.surface.node_id for n in inside] == [outside[0].surface.node_id] * 3
    assert inside[1].material_path == "/M1" and not inside[1].warnings
    assert not memo.active()


def test_a_texture_is_decoded_once_in_a_run_and_each_read_records_its_digest(tmp_path):
    path = str(tmp_path / "colour.png")
    write_texture(path, np.full((8, 8, 3), 0.5, np.float32), kind="color")
    with memo.reading_once():
        first, second = TextureCache(), TextureCache()
        a = first.get(path, "sRGB")
        b = second.get(path, "sRGB")
        assert a is b  # one decode for both reads
        assert first.digests == second.digests and path in second.digests
        raw = second.get(path, "raw")
        assert raw is not a and not np.array_equal(raw.levels[0], a.levels[0])
    fresh = TextureCache().get(path, "sRGB")
    assert fresh is not a and np.array_equal(fresh.levels[0], a.levels[0])


def test_the_budget_drops_the_least_recently_used_large_entry():
    with memo.reading_once(budget=100):
        memo.remember(("a",), lambda: "A", lambda _v: 60)
        memo.remember(("b",), lambda: "B", lambda _v: 60)  # over budget: a goes
        computed = []
        memo.remember(("a",), lambda: computed.append("a") or "A", lambda _v: 60)
        memo.remember(("huge",), lambda: computed.append("huge") or "H", lambda _v: 1000)
        memo.remember(("huge",), lambda: computed.append("huge") or "H", lambda _v: 1000)
    assert computed == ["a", "huge", "huge"]  # one larger than the budget is never kept


# --- validate's read: the messages, never the pixels (images.values_unused) ---------------


def _warnings(path: Path, prim_path: str = "/Asset/Grid") -> list[str]:
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(prim_path)
    geometry = extract_mesh(prim)
    return read_source_look(prim, geometry, lookup_only_maps(geometry, 32)).warnings


def _without_scale_bias(path: Path) -> Path:
    """The textured stage with its normal map read without scale 2 / bias -1."""
    stage = Usd.Stage.Open(str(path))
    normal = stage.GetPrimAtPath("/Asset/Looks/Painted/Normal")
    for name in ("scale", "bias"):
        normal.RemoveProperty(f"inputs:{name}")
    stage.GetRootLayer().Save()
    return path


def _broken_diffuse(path: Path) -> Path:
    """The textured stage with a diffuse PNG cut short (its header reads, its pixels do not)."""
    diffuse = path.parent / "textured_diffuse.png"
    diffuse.write_bytes(diffuse.read_bytes()[:200])
    return path


@pytest.mark.parametrize(
    "case", ["textured", "encoded normal", "broken diffuse", "knight", "subsets"]
)
def test_validates_read_says_what_the_full_read_says(tmp_path, case):
    if case == "knight":
        path = fx.make_knight(tmp_path)
    elif case == "subsets":
        path = fx.make_subsets(tmp_path)
    else:
        path = fx.make_textured(tmp_path)
        if case == "encoded normal":
            _without_scale_bias(path)
        elif case == "broken diffuse":
            _broken_diffuse(path)
    prim_path = "/Asset/Knight" if case == "knight" else "/Asset/Grid"
    full = _warnings(path, prim_path)
    with images.values_unused():
        quick = _warnings(path, prim_path)
    assert quick == full
    if case == "encoded normal":
        assert any("decoded as 2" in w for w in full), full
    if case == "broken diffuse":
        assert any("textured_diffuse.png" in w for w in full), full


def test_values_unused_skips_the_decode_of_unit_textures_only(tmp_path):
    path = str(tmp_path / "colour.png")
    write_texture(path, np.full((8, 8, 3), 0.5, np.float32), kind="color")
    with images.values_unused():
        assert len(TextureCache().get(path, "sRGB").levels) == 1  # one black texel
        converted = TextureCache().get(path, "acescg")  # OCIO primaries: values may go < 0
    assert len(converted.levels) == 4 and float(converted.levels[0].max()) > 0.0
    assert len(TextureCache().get(path, "sRGB").levels) == 4  # outside: the full read
