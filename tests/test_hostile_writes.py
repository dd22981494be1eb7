"""Issue 21, part 2: writes under hostile conditions. A full disk (a 3 MB tmpfs), an immutable
folder or layer, a signal: every file usdwear writes is complete before it replaces anything,
a failed run changes nothing the stage references, and the error is one named line.

The full-disk tests mount a tmpfs (root only) and skip where mounting is not permitted; the
immutable ones use ``chattr +i`` and skip where it is not supported."""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pxr import Sdf, Usd
from stages import write_floor_and_block
from test_traffic import floor_stage

from usdwear.cli import main
from usdwear.files.textures import read_image

REPO = Path(__file__).resolve().parents[1]
RAW = ("Errno", "ErrorException", "Traceback", "Could not close")


# --- helpers ---------------------------------------------------------------------------------


@pytest.fixture
def disk(tmp_path):
    """A 3 MB tmpfs at ``tmp_path/disk``: skip where mounting is not permitted."""
    where = tmp_path / "disk"
    where.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(where)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.decode().strip()})")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def fill(disk: Path, leave: int) -> None:
    """Leave about ``leave`` bytes free on ``disk`` (one filler file)."""
    filler = disk / "filler"
    filler.unlink(missing_ok=True)
    info = os.statvfs(disk)
    free = info.f_bavail * info.f_frsize
    with open(filler, "wb") as stream:
        stream.write(b"\0" * max(0, free - leave))


def free_disk(disk: Path) -> None:
    (disk / "filler").unlink(missing_ok=True)


@contextlib.contextmanager
def immutable(path: Path):
    """``chattr +i path`` for the block, always undone; skip where it is not supported."""
    done = subprocess.run(["chattr", "+i", str(path)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"chattr +i not supported here ({done.stderr.decode().strip()})")
    try:
        yield path
    finally:
        subprocess.run(["chattr", "-i", str(path)], capture_output=True)


def files(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink() and p.name != "filler"
    }


def error_line(capsys) -> str:
    """The error lines (one per failed mesh at most), none raw; the first returned."""
    lines = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert lines and all(line.startswith("usdwear ") for line in lines), lines
    assert not any(word in line for line in lines for word in RAW), lines
    return lines[0]


def referenced_textures(overlay: Path) -> list[Path]:
    from usdwear.output.author import previous_records

    layer = Sdf.Layer.OpenAsAnonymous(str(overlay))
    records = previous_records(layer).values()
    return sorted({overlay.parent / p for r in records for p in r.texture_files()})


def leftovers(shot: Path) -> list[str]:
    """Textures, temp files and journals in the texture folder (the two lock files are
    bookkeeping that stays by design)."""
    folder = shot.parent / "shot_wear"
    if not folder.exists():
        return []
    return sorted(
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if p.is_file() and p.name not in (".active.lock", ".shot.wear.usda.lock")
    )


def process(shot: Path, cache: Path, *flags: str) -> int:
    return main(["process", str(shot), "--rays", "4", "--cache-dir", str(cache), *flags])


# --- a full disk -----------------------------------------------------------------------------


def test_process_on_a_full_disk_fails_by_name_and_leaves_nothing_broken(disk, tmp_path, capsys):
    """Whatever room is left, process either writes an overlay whose every texture decodes
    or fails with one named line, no overlay, and no texture or journal left behind."""
    shot = write_floor_and_block(disk / "shot")
    cache = tmp_path / "cache"
    failures = set()
    for leave in range(0, 180_000, 12_000):
        shutil.rmtree(shot.parent / "shot_wear", ignore_errors=True)
        shot.with_name("shot.wear.usda").unlink(missing_ok=True)
        fill(disk, leave)
        code = process(shot, cache)
        if code == 0:
            capsys.readouterr()
            overlay = shot.with_name("shot.wear.usda")
            assert Usd.Stage.Open(str(overlay))
            for texture in referenced_textures(overlay):
                read_image(texture)  # decodes, or raises
            continue
        line = error_line(capsys)
        kinds = {"does not read back whole": "texture", "layer could not be written": "layer"}
        failures |= {kind for words, kind in kinds.items() if words in line}
        assert code == 3, line  # the storage failed: an environment failure
        assert not shot.with_name("shot.wear.usda").exists(), leave
        assert leftovers(shot) == [], (leave, line)
    # both a texture and the overlay itself met the full disk along the way
    assert failures == {"texture", "layer"}


def test_a_rerun_on_a_full_disk_keeps_the_previous_overlay_whole(disk, tmp_path, capsys):
    shot = write_floor_and_block(disk / "shot")
    cache = tmp_path / "cache"
    assert process(shot, cache) == 0
    overlay = shot.with_name("shot.wear.usda")
    before = files(shot.parent)
    fill(disk, 0)
    assert process(shot, cache, "--resolution", "64") != 0
    error_line(capsys)
    assert files(shot.parent) == before
    for texture in referenced_textures(overlay):
        read_image(texture)


def test_traffic_on_a_full_disk_keeps_the_map_the_stage_references(disk, tmp_path, capsys):
    stage = floor_stage(disk / "set.usda")
    flags = ["traffic", str(stage), "--story", "busy", "--paths", "/Set/Routes"]
    assert main([*flags, "--resolution", "64"]) == 0
    before = files(disk)
    fill(disk, 0)
    assert main([*flags, "--resolution", "64", "--seed", "3"]) != 0
    assert "does not read back whole" in error_line(capsys)
    assert files(disk) == before
    free_disk(disk)
    maps = sorted((disk / "maps" / "traffic" / "busy").glob("*.png"))
    assert maps and all(read_image(m) is not None for m in maps)


def test_package_on_a_full_disk_fails_by_name_and_leaves_no_package(disk, tmp_path, capsys):
    shot = write_floor_and_block(disk / "shot")
    assert process(shot, tmp_path / "cache") == 0
    capsys.readouterr()
    before = files(disk)
    fill(disk, 16_000)
    package = disk / "delivery.usdz"
    assert main(["package", str(shot.with_name("shot.wear.usda")), "-o", str(package)]) == 3
    line = error_line(capsys)
    assert "delivery.usdz" in line and ("read back whole" in line or "no space left" in line)
    assert files(disk) == before  # no package, no temp file


# --- immutable layers and folders --------------------------------------------------------------


def test_traffic_against_an_immutable_stage_changes_no_map(tmp_path, capsys):
    stage = floor_stage(tmp_path / "set.usda")
    flags = ["traffic", str(stage), "--story", "busy", "--paths", "/Set/Routes"]
    assert main([*flags, "--resolution", "32"]) == 0
    before = files(tmp_path)
    with immutable(stage):
        assert main([*flags, "--resolution", "32", "--seed", "3"]) == 3
    assert "not allowed to write" in error_line(capsys)
    assert files(tmp_path) == before


def test_traffic_in_an_immutable_stage_folder_leaves_no_new_maps(tmp_path, capsys):
    folder = tmp_path / "set"
    folder.mkdir()
    stage = floor_stage(folder / "set.usda")
    before = files(folder)
    with immutable(folder):
        code = main(["traffic", str(stage), "--story", "busy", "--paths", "/Set/Routes"])
        assert code == 3
        assert "not allowed to write" in error_line(capsys)
        assert files(folder) == before and not (folder / "maps").exists()


def test_an_immutable_overlay_folder_is_a_named_line_and_leaves_no_journal(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path / "shot")
    cache = tmp_path / "cache"
    with immutable(shot.parent):
        assert process(shot, cache) == 3
        assert "not allowed to write" in error_line(capsys)
    (shot.parent / "shot_wear").mkdir()
    with immutable(shot.parent):
        assert process(shot, cache) == 3
        assert "not allowed to write" in error_line(capsys)
        assert leftovers(shot) == []
    with immutable(shot.parent / "shot_wear"):
        assert process(shot, cache) == 3
        assert "not allowed to write" in error_line(capsys)
    assert leftovers(shot) == []


def test_a_250_character_stage_name_is_a_named_line(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path / "shot")
    long = shot.with_name("s" * 245 + ".usda")
    shot.rename(long)
    code = process(long, tmp_path / "cache")
    assert code == 3
    assert "too long" in error_line(capsys)
    assert not any(p.name.endswith(".journal") for p in tmp_path.rglob("*"))


# --- signals ---------------------------------------------------------------------------------


@pytest.mark.parametrize("number", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_end_a_run_like_ctrl_c(tmp_path, number):
    shot = write_floor_and_block(tmp_path / "shot")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    command = [sys.executable, "-m", "usdwear", "process", str(shot), "--rays", "64"]
    command += ["--resolution", "512", "--cache-dir", str(tmp_path / "cache")]
    child = subprocess.Popen(command, env=env, stderr=subprocess.PIPE, text=True)
    journal = None
    while journal is None and child.poll() is None:  # until it writes: mid-run
        journal = next((shot.parent / "shot_wear").glob(".run-*.journal"), None)
        time.sleep(0.05)
    child.send_signal(number)
    _, err = child.communicate()
    assert child.returncode == 128 + number, err
    assert f"usdwear process: interrupted ({signal.Signals(number).name})" in err
    assert not shot.with_name("shot.wear.usda").exists()
