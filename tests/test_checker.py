"""``usdwear-checker`` (issue 25): usdwear's rules with usdchecker's flags and output shape."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from stages import write_floor_and_block

from usdwear.cli import main as usdwear_main
from usdwear.validate.checker import main

BAD = Path(__file__).parent / "data" / "bad"


def test_a_failed_check_is_a_line_then_failed(capsys):
    assert main([str(BAD / "default_story_unknown.usda")]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "Failed!"
    assert any(line.startswith("Error: </Asset> WearDefaultStoryUnknown: ") for line in out)


def test_strict_warnings_skip_variants_and_a_report_file(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path)
    assert main([str(shot)]) == 0  # a warning: no overlay beside it
    assert capsys.readouterr().out.splitlines()[-1] == "Success!"
    assert main([str(shot), "--strict"]) == 1
    assert usdwear_main(["process", str(shot), "--resolution", "32", "--rays", "64"]) == 0
    capsys.readouterr()
    report = tmp_path / "checks.txt"
    assert main([str(shot), "-t", "-s", "-o", str(report)]) == 0
    assert capsys.readouterr().out.strip() == "Success!" and report.read_text() == ""


def test_usdchecker_flags_that_do_not_apply_are_refused_by_name(capsys):
    assert main(["--arkit", "x.usda"]) == 2
    assert "--arkit" in capsys.readouterr().err
    assert main(["--dumpRules"]) == 0
    assert "WearOutputMissing" in capsys.readouterr().out


def test_the_console_script_is_declared_and_runs():
    import tomllib

    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert project["project"]["scripts"]["usdwear-checker"] == "usdwear.validate.checker:main"
    done = subprocess.run(
        [sys.executable, "-m", "usdwear.validate.checker", str(BAD / "default_story_unknown.usda")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1 and done.stdout.splitlines()[-1] == "Failed!"
