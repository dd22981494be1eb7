"""Issue 21, the next round: races and bad timing. Two edits of one layer at once, a signal
between the overlay's rename and the sweep, hand edits of the overlay, a texture truncated
after a run. Each ends in every edit kept, every orphan swept, a warning naming what is lost,
or a named validate rule; none in a silent loss or a pass."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Sdf, Usd
from stages import write_floor_and_block
from test_traffic import floor_stage

from usdwear.schema import settings

REPO = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(REPO))
TRIES = 6


def _together(*commands: list[str]) -> list[subprocess.CompletedProcess]:
    """Start every command at once (real processes), wait for all."""
    children = [
        subprocess.Popen(
            [sys.executable, "-m", "usdwear", *c],
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for c in commands
    ]
    return [subprocess.CompletedProcess(c.args, c.wait(), *c.communicate()) for c in children]


# --- concurrent edits of one layer ---------------------------------------------------------------


def _bulk_up(layer_path: Path, prims: int = 20000) -> None:
    """Many plain prims in the layer: reading and saving it take long enough (a real set's
    size) for two runs started together to overlap between their read and their save."""
    layer = Sdf.Layer.FindOrOpen(str(layer_path))
    with Sdf.ChangeBlock():
        Sdf.CreatePrimInLayer(layer, "/Bulk")
        for i in range(prims):
            spec = Sdf.CreatePrimInLayer(layer, f"/Bulk/P{i}")
            spec.specifier = Sdf.SpecifierDef
            Sdf.AttributeSpec(spec, "note", Sdf.ValueTypeNames.Float).default = float(i)
    layer.Save()


def test_two_applies_on_one_stage_at_once_keep_both_edits(tmp_path):
    pristine = write_floor_and_block(tmp_path / "pristine")
    _bulk_up(pristine)
    for attempt in range(TRIES):
        folder = tmp_path / f"try{attempt}"
        shutil.copytree(pristine.parent, folder)
        shot = str(folder / "shot.usda")
        done = _together(
            ["apply", "/Asset", shot, "--story", "first", "--usage-scale", "0.5"],
            ["apply", "/Asset", shot, "--story", "second", "--usage-scale", "0.7"],
        )
        assert [d.returncode for d in done] == [0, 0], [d.stderr for d in done]
        stage = Usd.Stage.Open(shot)
        stories = set(settings.stories(stage.GetPrimAtPath("/Asset")))
        assert {"first", "second"} <= stories, (attempt, stories)


def test_two_traffic_runs_for_two_stories_at_once_keep_both_maps(tmp_path):
    for attempt in range(TRIES):
        folder = tmp_path / f"try{attempt}"
        folder.mkdir()
        stage = str(floor_stage(folder / "set.usda"))
        flags = ["--paths", "/Set/Routes", "--resolution", "32", "--walkers-per-day", "50"]
        done = _together(
            ["traffic", stage, "--story", "busy", *flags],
            ["traffic", stage, "--story", "quiet", *flags],
        )
        assert [d.returncode for d in done] == [0, 0], [d.stderr for d in done]
        opened = Usd.Stage.Open(stage)
        floor = opened.GetPrimAtPath("/Set/Floor")
        for story in ("busy", "quiet"):
            value = floor.GetAttribute(settings.story_attribute(story, "usageMap")).Get()
            assert value is not None and f"traffic/{story}/" in value.path, (attempt, story)


def test_an_apply_that_cannot_get_the_layer_lock_waits_then_fails_by_name(tmp_path):
    from usdwear.files.layer_lock import layer_lock

    shot = write_floor_and_block(tmp_path / "shot")
    before = shot.read_bytes()
    env = dict(ENV, USDWEAR_LOCK_WAIT="0.5")
    with layer_lock(shot, "test"):  # another run holds it
        done = subprocess.run(
            [sys.executable, "-m", "usdwear", "apply", "/Asset", str(shot), "--seed", "9"],
            env=env, capture_output=True, text=True,
        )  # fmt: skip
    assert done.returncode == 3, done.stderr  # another run holds it: retry later
    assert "another usdwear run has been editing it" in done.stderr, done.stderr
    assert ".shot.usda.lock" in done.stderr and "Traceback" not in done.stderr
    assert shot.read_bytes() == before


# --- a signal between the overlay's rename and the sweep ------------------------------------------


def _process(shot: Path, *flags: str) -> int:
    from usdwear.cli import main

    cache = shot.parent / "cache"
    return main(["process", str(shot), "--rays", "4", "--cache-dir", str(cache), *flags])


def _unreferenced(shot: Path) -> list[str]:
    """Files in the texture folder that the overlay does not reference (bookkeeping aside)."""
    from usdwear.output.author import previous_records

    overlay = shot.with_name("shot.wear.usda")
    layer = Sdf.Layer.OpenAsAnonymous(str(overlay))
    referenced = {p for r in previous_records(layer).values() for p in r.texture_files()}
    folder = shot.parent / "shot_wear"
    return sorted(
        p.relative_to(shot.parent).as_posix()
        for p in folder.rglob("*")
        if p.is_file()
        and p.name not in (".active.lock", ".shot.wear.usda.lock")
        and p.relative_to(shot.parent).as_posix() not in referenced
    )


def _set_quiet_scale(shot: Path, value: float) -> None:
    stage = Usd.Stage.Open(str(shot))
    settings.apply_story(stage.GetPrimAtPath("/Asset"), "quiet", usage_scale=value)
    stage.GetRootLayer().Save()


def test_a_kill_between_the_overlay_rename_and_the_sweep_leaves_no_orphan(tmp_path, monkeypatch):
    from usdwear.output import folder

    shot = write_floor_and_block(tmp_path / "shot")
    assert _process(shot) == 0
    _set_quiet_scale(shot, 0.8)  # the quiet story's textures get new names

    def killed(*args, **kwargs):  # SIGTERM right after the rename, before the sweep
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(folder, "remove_replaced", killed)
        assert _process(shot) == 130
    orphans = _unreferenced(shot)
    assert any(o.endswith(".png") for o in orphans)  # the previous quiet textures
    assert _process(shot) == 0  # a normal run (nothing to re-make)
    assert _unreferenced(shot) == []
    assert _process(shot, "--force") == 0
    assert _unreferenced(shot) == []


# --- validate decodes what it checks -------------------------------------------------------------


def test_validate_fails_on_a_truncated_texture_naming_the_shader_and_file(tmp_path, capsys):
    from usdwear.cli import main

    shot = write_floor_and_block(tmp_path / "shot")
    assert _process(shot) == 0
    overlay = shot.with_name("shot.wear.usda")
    assert main(["validate", str(overlay)]) == 0
    capsys.readouterr()
    texture = next((shot.parent / "shot_wear").rglob("*.roughness.png"))
    data = texture.read_bytes()
    texture.write_bytes(data[: len(data) // 2])  # the header is there, the rows are not
    assert main(["validate", str(overlay)]) == 1
    out = capsys.readouterr()
    text = out.out + out.err
    lines = [line for line in text.splitlines() if "WearOutputUnreadable" in line]
    assert lines and all(texture.name in line for line in lines), text
    assert any("Roughness" in line or "roughness" in line for line in lines), lines


# --- hand edits of the overlay --------------------------------------------------------------------


def _edit_by_hand(overlay: Path) -> None:
    """An artist's opinions in the overlay: a new attribute on the root, a changed shader input."""
    layer = Sdf.Layer.FindOrOpen(str(overlay))
    layer.Reload(force=True)
    root = layer.GetPrimAtPath("/Asset")
    Sdf.AttributeSpec(root, "artistNote", Sdf.ValueTypeNames.String).default = "keep me"
    layer.Save()


@pytest.mark.parametrize("run", ["warm", "cold"])
def test_a_hand_edit_of_the_overlay_is_named_when_the_next_run_drops_it(tmp_path, caplog, run):
    shot = write_floor_and_block(tmp_path / "shot")
    assert _process(shot) == 0
    overlay = shot.with_name("shot.wear.usda")
    _edit_by_hand(overlay)
    edited = overlay.read_bytes()
    if run == "cold":  # the inputs changed and the caches are gone: everything authored anew
        _set_quiet_scale(shot, 0.8)
        shutil.rmtree(shot.parent / "cache")
    caplog.clear()
    assert _process(shot) == 0
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    named = [w for w in warnings if "edited by hand" in w]
    assert named and "</Asset.artistNote> (added)" in named[0], warnings
    assert "source layer" in named[0] and "shot.wear.usda.edited" in named[0]
    assert shot.with_name("shot.wear.usda.edited").read_bytes() == edited
    caplog.clear()
    assert _process(shot) == 0  # what usdwear wrote itself is no hand edit
    assert not [r for r in caplog.records if "edited by hand" in r.getMessage()]


def test_a_save_of_the_overlay_killed_before_its_rename_leaves_no_temp_file(tmp_path):
    shot = write_floor_and_block(tmp_path / "shot")
    overlay = shot.with_name("shot.wear.usda")
    child = subprocess.Popen(  # a save that SIGKILL stops between the temp file and the rename
        [sys.executable, "-c", "import sys, time\nfrom usdwear.files.atomic import replacing\n"
         f"with replacing({str(overlay)!r}, suffix='.usda') as t:\n"
         "    t.write_text('#usda 1.0\\n'); print(t, flush=True); time.sleep(600)"],
        env=ENV, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    temporary = Path(child.stdout.readline().strip())
    child.kill()
    child.communicate()
    assert temporary.is_file() and temporary.name.startswith(".shot.wear.usda.")
    notes = shot.with_name(".shot.wear.usda.notes.txt")  # not of that shape: stays
    notes.write_text("mine")
    assert _process(shot) == 0
    assert not temporary.exists() and notes.exists()


# --- a signal while usdwear starts ----------------------------------------------------------------


def test_a_signal_while_usdwear_loads_its_libraries_ends_the_run_by_name(tmp_path):
    """SIGINT/SIGTERM arriving inside the import of pxr (here sent by the import itself) is
    noted, not raised there (a KeyboardInterrupt inside an extension's set-up left pxr half
    made and the run went on, exit 0): the command ends at once, 128 + N, with one line."""
    shot = write_floor_and_block(tmp_path / "shot")
    script = (
        "import builtins, os, signal, sys\n"
        "real = builtins.__import__\n"
        "def send_once(name, *args, **kwargs):\n"
        "    if name.startswith('pxr') and not getattr(send_once, 'sent', False):\n"
        "        send_once.sent = True\n"
        f"        os.kill(os.getpid(), signal.{{}})\n"
        "    return real(name, *args, **kwargs)\n"
        "builtins.__import__ = send_once\n"
        "sys.argv = ['usdwear']\n"
        "from usdwear.cli import main\n"
        f"sys.exit(main(['process', {str(shot)!r}, '--rays', '2']))\n"
    )
    for name in ("SIGINT", "SIGTERM"):
        done = subprocess.run(
            [sys.executable, "-c", script.format(name)], env=ENV, capture_output=True, text=True
        )
        number = getattr(signal, name)
        assert done.returncode == 128 + number, (name, done.returncode, done.stderr[-600:])
        assert f"usdwear: interrupted ({name}) while starting" in done.stderr
        assert "Traceback" not in done.stderr and "already registered" not in done.stderr
        assert not shot.with_name("shot.wear.usda").exists()
