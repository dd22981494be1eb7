"""Exit codes a farm can act on (issue 25): 0 ok, 1 content problems, 2 usage errors, 3
environment and tool failures, 130 interrupted, the same on every command and said in every
command's ``--help``."""

from __future__ import annotations

import errno
import subprocess
import sys

import pytest
from pxr import Tf
from stages import write_floor_and_block

import usdwear.pipeline
from usdwear.cli import (
    EXIT_CONTENT,
    EXIT_ENVIRONMENT,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    build_parser,
    main,
)
from usdwear.errors import (
    BrokenStageError,
    LayerBusyError,
    StageError,
    StorageError,
    UsageError,
    UsdwearError,
)

COMMANDS = ("process", "bake", "validate", "apply", "info", "package", "preview", "traffic")


def test_the_codes_are_the_documented_numbers():
    assert (EXIT_CONTENT, EXIT_USAGE, EXIT_ENVIRONMENT, EXIT_INTERRUPTED) == (1, 2, 3, 130)
    assert UsdwearError.exit_code == 1 and BrokenStageError.exit_code == 1
    assert UsageError.exit_code == StageError.exit_code == 2
    assert StorageError.exit_code == LayerBusyError.exit_code == 3
    assert issubclass(StorageError, StageError)  # callers that catch StageError still do


@pytest.mark.parametrize("command", ("", *COMMANDS))
def test_every_help_states_the_exit_codes(command):
    parser = build_parser()
    if command:
        parser = parser._subparsers._group_actions[0].choices[command]
    text = parser.format_help()
    assert "3 environment and tool failures" in " ".join(text.split()), command
    assert "130 interrupted" in " ".join(text.split()), command


def test_a_bad_flag_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as ended:
        main(["process", "x.usda", "--no-such-flag"])
    assert ended.value.code == EXIT_USAGE


def test_content_usage_and_environment_on_one_stage(tmp_path, capsys, monkeypatch):
    missing = str(tmp_path / "nope.usda")
    broken = tmp_path / "broken.usda"
    broken.write_text('#usda 1.0\ndef Xform "A" {\n  float x = \n')
    for command in ("process", "validate", "info"):
        assert main([command, missing]) == EXIT_USAGE, command
        assert main([command, str(broken)]) == EXIT_CONTENT, command
    shot = write_floor_and_block(tmp_path / "shot")
    assert main(["process", str(shot), "--resolution", "5"]) == EXIT_USAGE

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "x.png"))

    monkeypatch.setattr(usdwear.pipeline, "process", full_disk)
    capsys.readouterr()
    assert main(["process", str(shot)]) == EXIT_ENVIRONMENT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "x.png" in err and "Traceback" not in err

    def usd_failed(*args, **kwargs):
        raise Tf.ErrorException("a USD runtime error")

    monkeypatch.setattr(usdwear.pipeline, "process", usd_failed)
    assert main(["process", str(shot)]) == EXIT_ENVIRONMENT

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(usdwear.pipeline, "process", interrupted)
    assert main(["process", str(shot)]) == EXIT_INTERRUPTED


def test_a_report_that_cannot_be_written_is_an_environment_failure(tmp_path, monkeypatch):
    import usdwear.validate.command as command

    shot = write_floor_and_block(tmp_path)
    monkeypatch.setattr(command, "_write", lambda text, output: f"--output {output}: disk full")
    assert main(["validate", str(shot), "--output", str(tmp_path / "r.txt")]) == EXIT_ENVIRONMENT


def test_the_process_exit_code_reaches_the_shell(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "usdwear", "info", str(tmp_path / "nope.usda")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == EXIT_USAGE and "no such stage file" in done.stderr
