"""usdwear inside a host's Python: locks without fcntl."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from usdwear.files import file_lock

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "usdwear"


def _python(code: str, *, python: str = sys.executable, path: str | Path = REPO):
    env = dict(os.environ, PYTHONPATH=str(path))
    return subprocess.run(
        [python, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )  # fmt: skip


# --- locks ---------------------------------------------------------------------------------


def test_no_module_of_the_package_imports_fcntl():
    imports = re.compile(r"^\s*(import\s+fcntl\b|from\s+fcntl\s+import)", re.MULTILINE)
    offenders = [
        str(p.relative_to(REPO)) for p in PACKAGE.rglob("*.py") if imports.search(p.read_text())
    ]
    assert offenders == []


def test_import_usdwear_needs_no_fcntl():
    done = _python(
        "import sys; sys.modules['fcntl'] = None\n"
        "import usdwear\n"
        "from usdwear.schema import schema_is_registered\n"
        "assert schema_is_registered()\n"
        "print(usdwear.__file__)"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(PACKAGE / "__init__.py")


def _open(path: Path) -> int:
    return os.open(path, file_lock.OPEN_FLAGS, 0o666)


def test_two_opens_of_one_lock_file_exclude_each_other_even_in_one_process(tmp_path):
    # flock semantics (one lock per open, not per process): the activity lock's tests and a
    # --jobs run rely on it; fcntl.lockf would let a process re-lock its own file
    first, second = _open(tmp_path / "x.lock"), _open(tmp_path / "x.lock")
    try:
        file_lock.lock_exclusive(first)
        assert not file_lock.try_lock_exclusive(second)
        file_lock.release(first)
        first = -1
        assert file_lock.try_lock_exclusive(second)
    finally:
        for fd in (first, second):
            if fd >= 0:
                file_lock.release(fd)


def test_shared_locks_coexist_and_an_upgrade_waits_for_the_last_other_holder(tmp_path):
    ours, theirs = _open(tmp_path / "a.lock"), _open(tmp_path / "a.lock")
    try:
        file_lock.lock_shared(ours)
        file_lock.lock_shared(theirs)  # does not wait
        assert not file_lock.try_upgrade(ours)
        file_lock.release(theirs)
        theirs = -1
        assert file_lock.try_upgrade(ours)
        late = _open(tmp_path / "a.lock")
        try:
            assert not file_lock.try_lock_exclusive(late)
        finally:
            file_lock.release(late)
    finally:
        for fd in (ours, theirs):
            if fd >= 0:
                file_lock.release(fd)


def test_a_lock_file_planted_as_a_link_is_refused(tmp_path):
    (tmp_path / "target").write_text("")
    (tmp_path / "x.lock").symlink_to(tmp_path / "target")
    with pytest.raises(OSError):
        _open(tmp_path / "x.lock")
