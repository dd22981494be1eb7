"""Progress within a mesh, farm-log lines, --quiet, and a host's cancel (issue 25)."""

from __future__ import annotations

import io
import threading

import pytest
from stages import write_floor_and_block

import usdwear.progress as progress_module
from usdwear.cli import main
from usdwear.errors import RunCancelled
from usdwear.pipeline import ProcessOptions, process
from usdwear.progress import Progress, TerminalProgress

FAST = dict(resolution=64, ao_rays=4)


class Recording(Progress):
    def __init__(self, cancel_on: str | None = None):
        self.calls, self.details, self.cancel_on = [], [], cancel_on
        self.lock = threading.Lock()

    def start(self, phase, total):
        super().start(phase, total)
        self.calls.append(("start", phase, total))

    def advance(self, steps=1):
        super().advance(steps)
        self.calls.append(("advance", steps))

    def detail(self, subject, what, done, total):
        with self.lock:
            self.details.append((subject, what, done, total))
        if what == self.cancel_on:
            self.cancel()

    def finish(self):
        self.calls.append(("finish",))


def test_the_work_inside_each_mesh_is_reported(tmp_path):
    shot = write_floor_and_block(tmp_path)
    recording = Recording()
    result = process(shot, ProcessOptions(**FAST), progress=recording)
    assert not result.errors
    assert recording.calls[0] == ("start", "process", 2) and recording.calls[-1] == ("finish",)
    assert recording.calls.count(("advance", 1)) == 2
    seen = {(subject, what) for subject, what, _, _ in recording.details}
    for mesh in ("/Asset/Floor", "/Asset/Block"):
        for what in ("bake rays", "patterns rows", "derive rows", "encode"):
            assert (mesh, what) in seen, (mesh, what)
    for subject, what, done, total in recording.details:
        assert 0 < done <= total, (subject, what, done, total)
    rows = [d for s, w, d, t in recording.details if (s, w) == ("/Asset/Floor", "derive rows")]
    assert rows == sorted(rows) and rows[-1] == 64  # rising, to the last row of 64


def test_a_host_cancel_stops_the_run_and_leaves_nothing_written(tmp_path):
    shot = write_floor_and_block(tmp_path)
    overlay = shot.with_name("shot.wear.usda")
    with pytest.raises(RunCancelled):
        process(shot, ProcessOptions(**FAST), progress=Recording(cancel_on="derive rows"))
    assert not overlay.exists()
    assert not list(tmp_path.glob("shot_wear/**/*.png"))  # no texture left behind
    assert not list(tmp_path.glob("shot_wear/*.journal"))
    # a later run is not hindered
    assert not process(shot, ProcessOptions(**FAST)).errors and overlay.is_file()
    before = overlay.read_bytes()
    with pytest.raises(RunCancelled):
        options = ProcessOptions(**FAST, force=True)
        process(shot, options, progress=Recording(cancel_on="encode"))
    assert overlay.read_bytes() == before  # the previous overlay stays as it was
    assert RunCancelled.exit_code == 130


def test_off_a_terminal_one_line_per_finished_piece_of_work(tmp_path, monkeypatch):
    monkeypatch.setattr(progress_module, "SHOW_AFTER_SECONDS", 0.0)
    shot = write_floor_and_block(tmp_path)
    log = io.StringIO()
    process(shot, ProcessOptions(**FAST), progress=TerminalProgress(log, terminal=False))
    lines = log.getvalue().splitlines()
    assert "usdwear: process: </Asset/Floor>" not in log.getvalue()  # paths as given
    assert any(line.startswith("usdwear: process: /Asset/Floor bake rays ") for line in lines)
    assert any(line.startswith("usdwear: process: 2/2 done, ") for line in lines)
    assert all(line.startswith("usdwear: ") and line.endswith(" s") for line in lines)
    quiet = io.StringIO()
    options = ProcessOptions(**FAST, force=True)
    process(shot, options, progress=TerminalProgress(quiet, terminal=False, quiet=True))
    assert quiet.getvalue() == ""


def test_on_a_terminal_bars_with_a_rate(tmp_path, monkeypatch):
    monkeypatch.setattr(progress_module, "SHOW_AFTER_SECONDS", 0.0)
    shot = write_floor_and_block(tmp_path)
    screen = io.StringIO()
    process(shot, ProcessOptions(**FAST), progress=TerminalProgress(screen, terminal=True))
    drawn = screen.getvalue()
    assert "process" in drawn and "2/2" in drawn and "/s" in drawn  # tqdm: count and rate


def test_quiet_on_the_command_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(progress_module, "SHOW_AFTER_SECONDS", 0.0)
    shot = write_floor_and_block(tmp_path)
    assert main(["process", str(shot), "--resolution", "32", "--rays", "2"]) == 0
    assert "usdwear: process: 2/2 done" in capsys.readouterr().err
    assert main(["process", str(shot), "--resolution", "32", "--rays", "2", "--force", "-q"]) == 0
    assert "usdwear: process" not in capsys.readouterr().err
