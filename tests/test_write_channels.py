"""Phase 4 (usdwear.pipeline.write): the channels of one (mesh, story) written by writer
threads while the next is derived: the same files as one at a time; a failure stops the derive."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from usdwear.errors import TextureError
from usdwear.files.textures import TEMP_MARKER
from usdwear.output import contract
from usdwear.pipeline.write import Writers, write_channels


def _relative():
    return contract.texture_paths("root", "busy", "mesh", "0" * 64, "png", ())


def _channels(derived: list[str]):
    rng = np.random.default_rng(7)
    normal = rng.normal(size=(64, 64, 3)).astype(np.float32)
    normal[..., 2] = np.abs(normal[..., 2]) + 0.5
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    arrays = {
        "baseColor": rng.random((64, 64, 3), dtype=np.float32),
        "roughness": rng.random((64, 64), dtype=np.float32),
        "occlusion": rng.random((64, 64), dtype=np.float32),
        "normal": normal,
    }
    for channel, array in arrays.items():
        derived.append(channel)
        yield channel, array


def _digests(folder, relative):
    return {c: hashlib.sha256((folder / p).read_bytes()).hexdigest() for c, p in relative.items()}


def test_two_writers_write_the_same_files_as_one(tmp_path):
    relative = _relative()
    one, two = tmp_path / "one", tmp_path / "two"
    one.mkdir()
    two.mkdir()
    write_channels(_channels([]), one, relative, "png", writers=1)
    write_channels(_channels([]), two, relative, "png", writers=2)
    assert _digests(one, relative) == _digests(two, relative)
    assert len(_digests(one, relative)) == 4


def test_a_failed_write_is_raised_and_stops_the_derive(tmp_path):
    relative = _relative()
    # the base colour's path is taken by a folder: its write fails
    blocked = tmp_path / relative["baseColor"]
    blocked.parent.mkdir(parents=True, exist_ok=True)
    blocked.mkdir()
    derived: list[str] = []
    rough = np.full((64, 64), 0.5, dtype=np.float32)

    def channels():
        derived.append("baseColor")
        yield "baseColor", np.full((64, 64, 3), 0.5, dtype=np.float32)
        for _ in range(50):  # a long derive after it: it must stop soon after the failure
            derived.append("roughness")
            yield "roughness", rough

    with pytest.raises(TextureError):
        write_channels(channels(), tmp_path, relative, "png", writers=2)
    # each channel waits for a free writer, so the failure is seen within a few channels
    assert len(derived) <= 6
    assert blocked.is_dir()
    assert not [p for p in tmp_path.rglob("*") if TEMP_MARKER in p.name]


def test_a_meshs_writers_write_its_stories_while_the_next_is_derived(tmp_path):
    relative = _relative()
    story_a, story_b, alone = tmp_path / "a", tmp_path / "b", tmp_path / "alone"
    for folder in (story_a, story_b, alone):
        folder.mkdir()
    with Writers(2) as writers:
        write_channels(_channels([]), story_a, relative, "png", writers=writers)
        write_channels(_channels([]), story_b, relative, "png", writers=writers)
        writers.finish()
    write_channels(_channels([]), alone, relative, "png", writers=1)
    assert _digests(story_a, relative) == _digests(alone, relative) == _digests(story_b, relative)


def test_a_failed_write_of_a_shared_writer_is_raised_by_finish(tmp_path):
    relative = _relative()
    blocked = tmp_path / relative["normal"]
    blocked.parent.mkdir(parents=True, exist_ok=True)
    blocked.mkdir()
    with Writers(2) as writers, pytest.raises(TextureError):
        write_channels(_channels([]), tmp_path, relative, "png", writers=writers)
        writers.finish()
    assert not [p for p in tmp_path.rglob("*") if TEMP_MARKER in p.name]


def test_a_long_write_does_not_hold_back_the_next_file(monkeypatch):
    # a sliding window: with one write still encoding (a 4096^2 normal map), the next file
    # starts as soon as the other writer is free, not once both are done
    import threading

    from usdwear.pipeline import write as write_module

    release = threading.Event()
    started = []

    def fake_write(folder, relative, channel, array, texture_format):
        started.append(relative)
        if relative == "long":
            release.wait(30)

    monkeypatch.setattr(write_module, "_write_one", fake_write)
    with Writers(2) as writers:
        writers.submit(None, "long", "normal", None, "png")
        writers.submit(None, "short", "roughness", None, "png")
        third = threading.Thread(
            target=writers.submit, args=(None, "third", "occlusion", None, "png")
        )
        third.start()
        third.join(20)  # a guard against a hang, not a time limit: it returns at once
        submitted_while_long_runs = not third.is_alive()
        release.set()
        third.join()
        writers.finish()
    assert submitted_while_long_runs
    assert started[:2] == ["long", "short"] and "third" in started
