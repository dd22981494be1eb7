"""usdwear inside a host's Python (Blender, Houdini, Maya, a studio USD build; docs/hosts.md):
locks without fcntl, an install that adds no second pxr, one line when pxr is missing or too
old, and the progress object a host UI passes to process. Offline and a few seconds each."""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

import usdwear
from usdwear.files import file_lock
from usdwear.progress import Progress
from usdwear.schema import usd_build

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "usdwear"
CUBE = REPO / "sample_stages" / "test_cube"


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


# --- installing into a Python that has its own pxr -----------------------------------------


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def _host_requirements() -> list[Requirement]:
    lines = (REPO / "requirements-host.txt").read_text().splitlines()
    return [Requirement(line) for line in lines if line.strip() and not line.startswith("#")]


def test_the_host_requirements_are_the_dependencies_less_usd_core():
    core = [Requirement(r) for r in _pyproject()["project"]["dependencies"]]
    assert any(r.name == "usd-core" for r in core)  # the normal install brings pxr
    assert sorted(map(str, _host_requirements())) == sorted(
        str(r) for r in core if r.name != "usd-core"
    )


def _closure(requirements: list[Requirement]) -> set[str]:
    """Distribution names the requirements pull in, through the installed distributions'
    own Requires-Dist (markers evaluated for this Python, the extras asked for)."""
    seen: set[str] = set()
    todo = [(r, frozenset(r.extras)) for r in requirements]
    while todo:
        requirement, extras = todo.pop()
        name = re.sub(r"[-_.]+", "-", requirement.name).lower()
        if name in seen:
            continue
        seen.add(name)
        for text in importlib.metadata.requires(requirement.name) or []:
            child = Requirement(text)
            if child.marker is None or any(
                child.marker.evaluate({"extra": extra}) for extra in (extras or {""})
            ):
                todo.append((child, frozenset(child.extras)))
    return seen


def test_no_host_requirement_pulls_usd_core_in():
    pulled = _closure(_host_requirements())
    assert "numpy" in pulled and "portalocker" in pulled
    assert "usd-core" not in pulled


def _package_copy(tmp_path: Path) -> Path:
    """pyproject, README and the package in a folder of their own (a build writes egg-info
    into the folder it builds from: not into the checkout)."""
    source = tmp_path / "src"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    shutil.copytree(PACKAGE, source / "usdwear", ignore=shutil.ignore_patterns("__pycache__"))
    return source


def test_the_host_install_adds_usdwear_alone_and_without_pxr_import_says_what_to_install(
    tmp_path,
):
    # the wheel is built here (this Python has setuptools), installed into a bare venv
    wheels = tmp_path / "wheels"
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-index"]
    build += ["--no-build-isolation", "-w", str(wheels), str(_package_copy(tmp_path))]
    built = subprocess.run(build, capture_output=True, text=True, timeout=300)
    assert built.returncode == 0, built.stderr
    venv = tmp_path / "host"
    subprocess.run([sys.executable, "-m", "venv", venv], check=True)  # pip from ensurepip
    python = venv / "bin" / "python"
    bare = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    install = [python, "-m", "pip", "install", "--no-deps", "--no-index"]
    install += ["--report", tmp_path / "r.json", *wheels.glob("usdwear-*.whl")]
    done = subprocess.run(install, env=bare, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert [item["metadata"]["name"] for item in report["install"]] == ["usdwear"]
    requires = report["install"][0]["metadata"]["requires_dist"]
    assert any(Requirement(r).name == "usd-core" for r in requires)  # pip install . has it

    # the venv has no pxr (no usd-core, no host): one line naming the fix, no bare error
    failed = subprocess.run(
        [python, "-c", "import usdwear"], env=bare, cwd=tmp_path, capture_output=True, text=True
    )  # fmt: skip
    assert failed.returncode == 1
    last = failed.stderr.strip().splitlines()[-1]
    assert last.startswith("ModuleNotFoundError: usdwear needs OpenUSD's Python module pxr")
    assert "pip install usd-core" in last


def test_a_host_pxr_older_than_the_minimum_fails_with_its_version_and_place(tmp_path):
    fake = tmp_path / "old" / "pxr"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "Usd.py").write_text("def GetVersion():\n    return (0, 24, 11)\n")
    done = _python("import usdwear", path=f"{tmp_path / 'old'}{os.pathsep}{REPO}")
    assert done.returncode == 1
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: usdwear needs USD 25.05 or later")
    assert "is USD 24.11" in last and str(fake) in last


def test_this_usd_passes_the_check():
    from pxr import Usd

    assert tuple(Usd.GetVersion()) >= usd_build.MINIMUM_USD
    usd_build.require_usd()


# --- the progress object of a host UI ------------------------------------------------------


class RecordingProgress(Progress):
    def __init__(self):
        self.calls: list[tuple] = []

    def start(self, phase, total):
        super().start(phase, total)
        self.calls.append(("start", phase, total))

    def advance(self, steps=1):
        super().advance(steps)
        self.calls.append(("advance", self.done, self.total))

    def finish(self):
        self.calls.append(("finish",))


def _cube(tmp_path: Path) -> Path:
    shutil.copytree(CUBE, tmp_path / "cube")
    return tmp_path / "cube" / "test_cube.usda"


def test_process_reports_each_mesh_to_the_progress_object_a_host_passes(tmp_path):
    progress = RecordingProgress()
    options = usdwear.ProcessOptions(resolution=64, ao_rays=4)
    result = usdwear.process(_cube(tmp_path), options, progress=progress)
    assert result.errors == [] and result.meshes == 1
    assert progress.calls == [("start", "process", 1), ("advance", 1, 1), ("finish",)]


def test_an_exception_raised_from_advance_ends_the_run_with_nothing_written(tmp_path):
    # not a cancel API (there is none): what a host that raises from its progress gets today
    class Stop(Exception):
        pass

    class StoppingProgress(Progress):
        def advance(self, steps=1):
            raise Stop

    shot = _cube(tmp_path)
    before = sorted(p.relative_to(shot.parent) for p in shot.parent.rglob("*"))
    options = usdwear.ProcessOptions(resolution=64, ao_rays=4)
    with pytest.raises(Stop):
        usdwear.process(shot, options, progress=StoppingProgress())
    after = {p.relative_to(shot.parent) for p in shot.parent.rglob("*") if p.is_file()}
    textures = {p for p in after if p.suffix in (".png", ".exr", ".tx")} - set(before)
    assert textures == set()
    assert not (shot.parent / "test_cube.wear.usda").exists()
    assert not [p for p in after if p.name.endswith(".journal")]
