"""usdwear.source.memo: what a run reads many times (a .mtlx, a texture) is read once in it,
and never kept past the run nor past an edit of the file."""

from __future__ import annotations

import os

import numpy as np
import pytest

from usdwear.files.textures import write_texture
from usdwear.source import memo, mtlx_document
from usdwear.source.images import TextureCache

MTLX = """<?xml version="1.0"?>
<materialx version="1.38">
  <standard_surface name="SR_red" type="surfaceshader">
    <input name="base_color" type="color3" value="0.8, 0.1, 0.1" />
  </standard_surface>
  <surfacematerial name="M_red" type="material">
    <input name="surfaceshader" type="surfaceshader" nodename="SR_red" />
  </surfacematerial>
</materialx>
"""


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
    (tmp_path / "look.mtlx").write_text(MTLX)
    outside = [mtlx_document.read_document(path, "M_red", "/M") for _ in range(2)]
    assert len(parses) == 2  # no run: every read parses
    with memo.reading_once():
        inside = [mtlx_document.read_document(path, "M_red", f"/M{i}") for i in range(3)]
        assert len(parses) == 3
        (tmp_path / "look.mtlx").write_text(MTLX.replace("SR_red", "SR_blue"))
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
