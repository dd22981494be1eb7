"""``process --look FILE`` and ``--set PART.FIELD=VALUE`` (issue 25): the run's look from the
command line, recorded in the materials so staleness still works."""

from __future__ import annotations

import contextlib
import io
import json

import pytest
from stages import write_floor_and_block

from usdwear.cli import main
from usdwear.look import DEFAULT_LOOK
from usdwear.schema.run_look import command_line_look

FAST = ["--resolution", "32", "--rays", "2"]


def _process(shot, *flags) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["process", str(shot), *FAST, *flags, "--json"])
    doc = json.loads(out.getvalue())
    assert code == 0, doc
    return doc


def _validate(shot) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(["validate", str(shot), "--json"])
    return json.loads(out.getvalue())


def test_set_changes_one_field_over_the_file_or_the_default(tmp_path):
    assert command_line_look(None) is None  # the run keeps the look its overlay recorded
    assert command_line_look("default") == DEFAULT_LOOK
    look = command_line_look(None, ["dirt.stain.amount=0.6", "materials.paint.roughness=0.5"])
    assert look.dirt.stain.amount == 0.6 and look.materials.paint.roughness == 0.5
    assert look.dirt.stain.cover == DEFAULT_LOOK.dirt.stain.cover
    file = tmp_path / "look.toml"
    file.write_text("[dirt.stain]\namount = 0.2\ncover = 0.3\n")
    over = command_line_look(str(file), ["dirt.stain.amount=0.7"])
    assert (over.dirt.stain.amount, over.dirt.stain.cover) == (0.7, 0.3)


@pytest.mark.parametrize(
    "flags, named",
    [
        (["--set", "dirt.stain.amont=0.6"], "dirt.stain.amont = 0.6: not a field"),
        (["--set", "dirt.stain.amount=7"], "dirt.stain.amount = 7: must be a number in [0, 1]"),
        (["--set", "dirt.stain.amount"], "must be PART.FIELD=VALUE"),
        (["--set", "dirt.stain.amount=abc"], "is not a value"),
        (["--look", "nope.toml"], "--look nope.toml: no such file"),
    ],
)
def test_a_bad_look_flag_is_a_usage_error_naming_it(tmp_path, capsys, flags, named):
    shot = write_floor_and_block(tmp_path)
    assert main(["process", str(shot), *FAST, *flags]) == 2
    err = capsys.readouterr().err
    assert named in err and err.count("\n") == 1
    assert not shot.with_name("shot.wear.usda").exists()


def test_a_look_file_with_parameters_is_refused(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path)
    file = tmp_path / "look.toml"
    file.write_text("[parameters]\npattern_scale = 0.5\n")
    assert main(["process", str(shot), *FAST, "--look", str(file)]) == 2
    assert "are wear settings of a mesh" in capsys.readouterr().err


def test_the_look_is_recorded_kept_and_judged_fresh(tmp_path):
    shot = write_floor_and_block(tmp_path)
    plain = _process(shot)
    changed = _process(shot, "--set", "materials.paint.roughness=0.3")
    assert changed["textures_written"] == plain["textures_written"] > 0
    (material, *_) = changed["materials"]
    assert material["options"]["look"]["materials"]["paint"]["roughness"] == 0.3
    assert material["inputs_hash"] != plain["materials"][0]["inputs_hash"]
    assert _validate(shot)["counts"]["error"] == 0  # fresh against the recorded look
    kept = _process(shot)  # no --look: the recorded look stays, nothing to re-derive
    assert kept["textures_written"] == 0
    assert kept["materials"][0]["inputs_hash"] == material["inputs_hash"]
    back = _process(shot, "--look", "default")
    assert back["textures_written"] > 0 and "look" not in back["materials"][0]["options"]
    assert back["materials"][0]["inputs_hash"] == plain["materials"][0]["inputs_hash"]
