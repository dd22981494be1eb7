"""usdwear.files.atomic.replacing: a file under its final name is always complete."""

from __future__ import annotations

import pytest

from usdwear.files.atomic import replacing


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


def test_only_old_temp_files_of_replacing_are_removed(tmp_path):
    import os
    import time

    from usdwear.files.atomic import STALE_TEMP_SECONDS, remove_stale_temp_files

    old = time.time() - STALE_TEMP_SECONDS - 60
    from usdwear.cache import CACHE_ENTRY_NAME

    key = "ab" * 32
    names = {
        f".{key}.patterns.bin.k3j2h1x9.tmp": old,  # a killed writer's, hours ago: removed
        f".{key}.npz.a8b7c6d5.tmp": time.time(),  # a writer still at work: kept
        f"{key}.patterns.bin": old,  # an entry: kept
        ".notes.txt": old,  # not a temp file: kept
        ".draft.k3j2h1x9.tmp": old,  # a user's own hidden temp file: not ours, kept
        f".{key}.npz.k3j2h1x9.tmp.bak": old,  # not the shape: kept
    }
    for name, mtime in names.items():
        (tmp_path / name).write_bytes(b"x")
        os.utime(tmp_path / name, (mtime, mtime))
    assert remove_stale_temp_files(tmp_path, entries=CACHE_ENTRY_NAME) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        set(names) - {f".{key}.patterns.bin.k3j2h1x9.tmp"}
    )
    assert remove_stale_temp_files(tmp_path / "missing", entries=CACHE_ENTRY_NAME) == 0


def test_new_files_honour_the_umask_and_replaced_files_keep_their_mode(tmp_path):
    import os
    import stat

    from usdwear.files import atomic

    fresh = tmp_path / "fresh.usda"
    with replacing(fresh) as temp:
        temp.write_text("new")
    assert stat.S_IMODE(fresh.stat().st_mode) == 0o666 & ~atomic._UMASK  # not mkstemp's 0600
    shared = tmp_path / "shared.usda"
    shared.write_text("old")
    os.chmod(shared, 0o664)
    with replacing(shared) as temp:
        temp.write_text("new")
    assert stat.S_IMODE(shared.stat().st_mode) == 0o664 and shared.read_text() == "new"
