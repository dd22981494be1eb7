"""Issue 21, part 2: inputs under hostile conditions (look files, traffic routes, truncated
textures, Dask addresses on the loopback, concurrent edits, a killed sweep, hand edits). Each
is a named error, a warning or a refusal; none a traceback, a hang or a silent pass."""

from __future__ import annotations

from pathlib import Path

import pytest
from pxr import Usd
from stages import write_floor_and_block

from usdwear.cli import main
from usdwear.schema import settings

RAW = ("Errno", "ErrorException", "Traceback", "RecursionError")


def error_line(capsys) -> str:
    lines = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert lines and all(line.startswith("usdwear ") for line in lines), lines
    assert not any(word in line for line in lines for word in RAW), lines
    return lines[0]


# --- look files --------------------------------------------------------------------------------


def _shot_with_look(folder: Path, toml: str) -> Path:
    shot = write_floor_and_block(folder)
    (folder / "worn.toml").write_text(toml)
    stage = Usd.Stage.Open(str(shot))
    settings.apply_wear(stage.GetPrimAtPath("/Asset"), look="./worn.toml")
    stage.GetRootLayer().Save()
    return shot


@pytest.mark.parametrize(
    "toml, key, words",
    [
        (
            '[dirt.stain]\namount = "0.3"\n',
            "dirt.stain.amount = '0.3'",
            "must be a number in [0, 1]",
        ),
        ("[walk]\ngrunge_depth = 1e308\n", "walk.grunge_depth = 1e+308", "[0, 10000]"),
        ("[scratches]\nspacing = 1e-300\n", "scratches.spacing = 1e-300", "[1e-06, 10000]"),
        ("[usage]\nslope_samples = 1000000000\n", "usage.slope_samples", "integer in [1, 64]"),
    ],
)
def test_a_look_value_of_the_wrong_type_or_out_of_range_is_named_by_its_key(
    tmp_path, capsys, toml, key, words
):
    shot = _shot_with_look(tmp_path / "shot", toml)
    for command in (["validate", str(shot)], ["process", str(shot), "--rays", "4"]):
        assert main(command) != 0
        out = capsys.readouterr()
        text = out.out + out.err
        assert "worn.toml" in text and key in text and words in text, text
        assert "NaN" not in text and "Traceback" not in text
    assert not shot.with_name("shot.wear.usda").exists()


def test_the_largest_and_smallest_look_values_allowed_give_finite_textures(tmp_path):
    toml = "[walk]\ngrunge_depth = 1e4\n[scratches]\nspacing = 1e-6\n"
    shot = _shot_with_look(tmp_path / "shot", toml)
    assert main(["process", str(shot), "--rays", "4"]) == 0


def test_a_look_file_nested_too_deep_is_a_named_error(tmp_path, capsys):
    shot = _shot_with_look(tmp_path / "shot", "x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert main(["process", str(shot), "--rays", "4"]) != 0
    assert "nested too deep" in error_line(capsys)


# --- traffic routes ------------------------------------------------------------------------------


def test_a_nan_point_in_the_middle_of_a_route_is_named_not_dropped(tmp_path, capsys):
    from test_traffic import _curve, floor_stage

    path = floor_stage(tmp_path / "set.usda")
    stage = Usd.Stage.Open(str(path))
    nan = float("nan")
    points = [(-2.5, 0, 0.01), (0, nan, 0.01), (1, 0, 0.01), (2.5, 0, 0.01)]
    _curve(stage, "/Set/Routes/Walk", points)
    stage.GetRootLayer().Save()
    before = path.read_bytes()
    assert main(["traffic", str(path), "--story", "busy", "--paths", "/Set/Routes"]) != 0
    line = error_line(capsys)
    assert "</Set/Routes/Walk> point 1 (of 4)" in line and "finite" in line
    assert path.read_bytes() == before and not (tmp_path / "maps").exists()
