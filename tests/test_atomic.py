"""usdwear.atomic.replacing: a file under its final name is always complete."""

from __future__ import annotations

import pytest

from usdwear.atomic import replacing


def test_success_replaces_and_leaves_no_temp(tmp_path):
    target = tmp_path / "out" / "report.json"
    with replacing(target) as temporary:
        assert temporary.parent == target.parent and temporary != target
        temporary.write_text("new")
    assert target.read_text() == "new"
    assert [p.name for p in target.parent.iterdir()] == ["report.json"]


@pytest.mark.parametrize("failure", [RuntimeError, KeyboardInterrupt])
def test_failure_keeps_the_old_file(tmp_path, failure):
    target = tmp_path / "layer.usda"
    target.write_text("old")
    with pytest.raises(failure), replacing(target, suffix=".usda") as temporary:
        assert temporary.suffix == ".usda"
        temporary.write_text("half")
        raise failure
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["layer.usda"]
