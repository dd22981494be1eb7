"""Issue 25: ``import usdwear`` and a whole job on a platform without the POSIX-only names.

There is no Windows machine here, so a child ``python`` takes away, before it imports usdwear,
what Windows lacks and usdwear used (``os.pread``/``preadv``/``pwrite``, ``O_NOFOLLOW``,
``O_CLOEXEC``, ``statvfs``, ``sched_getaffinity``, ``memfd_create``, ``signal.SIGHUP``,
``fcntl``), says ``sys.platform == "win32"``, and behaves as Windows does where usdwear must
care: ``os.fsync`` refuses a read-only descriptor, a file open through ``os.open`` can be
neither renamed nor deleted, and a descriptor opened without ``O_BINARY`` (text mode on
Windows) refuses reads and writes. The job's textures and overlay must be byte for byte the
ones a normal (POSIX) run writes, and a story added later must derive from the pattern entry
the first run stored, read through the seek-and-read fallback.

What this does not prove: Windows' own file system, ``LockFileEx``, OpenImageIO and USD
there, paths with drive letters and backslashes.
"""

from __future__ import annotations

import errno
import io
import json
import os
import shutil
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from usdwear.files import atomic, positional

REPO = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(REPO))

#: what the child runs before ``import usdwear`` to look like Windows (see the module doc)
WINDOWS_LIKE = r"""
import builtins, errno, fcntl, importlib.abc, os, signal, sys

# what usdwear imports (third-party and stdlib modules branch on sys.platform when they load):
# loaded first, as on this machine, so only usdwear's own modules see "win32"
import concurrent.futures, socket, sysconfig, subprocess, tempfile, uuid  # noqa
import numpy, OpenImageIO, portalocker, PyOpenColorIO, scipy.ndimage, tqdm  # noqa
from pxr import Sdf, Usd, UsdGeom, UsdShade  # noqa
sysconfig.get_config_vars()
for name in ("embreex", "MaterialX", "trimesh", "xatlas"):
    try:
        __import__(name)
    except ImportError:
        pass

GONE = ("pread", "preadv", "pwrite", "pwritev", "readv", "writev", "statvfs",
        "sched_getaffinity", "memfd_create", "MFD_CLOEXEC", "O_NOFOLLOW", "O_CLOEXEC",
        "O_DIRECTORY", "getuid", "geteuid", "fchown")
for name in GONE:
    if hasattr(os, name):
        delattr(os, name)
del signal.SIGHUP


class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name in ("fcntl", "termios", "resource", "pwd", "grp"):
            raise ImportError(f"No module named {name!r} (not on Windows)")


sys.modules.pop("fcntl", None)  # portalocker keeps the one it imported
sys.meta_path.insert(0, Blocker())

os.O_BINARY = 0o100000  # O_LARGEFILE: harmless here; a descriptor without it is "text mode"
tempfile._bin_openflags |= os.O_BINARY  # as tempfile sets it on Windows
_open, _close, _fsync = os.open, os.close, os.fsync
_read, _write, _lseek = os.read, os.write, os.lseek
_replace, _rename, _unlink = os.replace, os.rename, os.unlink
OPEN = {}  # descriptor -> real path, of every file open through os.open
TEXT = set()  # descriptors opened without O_BINARY
READS = {}  # file kind ("patterns" of *.patterns.bin) -> seeks of the fallback


def windows_open(path, flags, mode=0o777, *, dir_fd=None):
    fd = _open(path, flags, mode, dir_fd=dir_fd)
    OPEN[fd] = os.path.realpath(path)
    (TEXT.discard if flags & os.O_BINARY else TEXT.add)(fd)
    return fd


def windows_close(fd):
    OPEN.pop(fd, None)
    TEXT.discard(fd)
    _close(fd)


def binary(fd):
    if fd in TEXT:
        raise OSError(errno.EINVAL, f"{OPEN[fd]}: opened in text mode (no O_BINARY)")


def windows_read(fd, n):
    binary(fd)
    return _read(fd, n)


def windows_write(fd, data):
    binary(fd)
    return _write(fd, data)


def windows_lseek(fd, at, how):
    binary(fd)
    if fd in OPEN:  # the positional fallback seeks before each read or write
        suffix = OPEN[fd].rsplit(".", 2)[-2]
        READS[suffix] = READS.get(suffix, 0) + 1
    return _lseek(fd, at, how)


def windows_fsync(fd):
    if hasattr(fd, "fileno"):
        fd = fd.fileno()
    if fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_ACCMODE == os.O_RDONLY:
        raise OSError(errno.EBADF, "Bad file descriptor (FlushFileBuffers needs write access)")
    return _fsync(fd)


def still_open(fd, path):
    # a file object may have closed fd (os.fdopen): then it is no longer open
    try:
        mine, there = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (mine.st_dev, mine.st_ino) == (there.st_dev, there.st_ino)


def not_open(*paths):
    for path in map(os.path.realpath, paths):
        if any(p == path and still_open(fd, p) for fd, p in list(OPEN.items())):
            raise PermissionError(errno.EACCES, "used by another process", path)


def windows_replace(src, dst, **kw):
    not_open(src, dst)
    return _replace(src, dst, **kw)


def windows_rename(src, dst, **kw):
    not_open(src, dst)
    return _rename(src, dst, **kw)


def windows_unlink(path, **kw):
    not_open(path)
    return _unlink(path, **kw)


os.open, os.close, os.fsync = windows_open, windows_close, windows_fsync
os.read, os.write, os.lseek = windows_read, windows_write, windows_lseek
os.replace, os.rename, os.unlink, os.remove = (
    windows_replace, windows_rename, windows_unlink, windows_unlink)
sys.platform = "win32"
"""

#: the job: process the sample cube, add a story, process again (the patterns from the store)
JOB = r"""
import gc, json, os, sys
import usdwear
from usdwear.cli import main

stage = sys.argv[1]
flags = ["--resolution", "64", "--rays", "4", "-q"]
entries = lambda: sorted(  # noqa: E731
    (p, os.stat(p).st_ino, os.stat(p).st_mtime_ns)
    for p in (os.path.join(r, f) for r, _, fs in os.walk(os.path.dirname(stage)) for f in fs)
    if p.endswith(".patterns.bin"))
reads = globals().get("READS", {})
codes = [main(["process", stage, *flags])]
first, reads_first = entries(), dict(reads)
codes.append(main(["apply", "/TestCube", stage, "--story", "worn", "--usage-scale", "0.4",
                   "--usage-map", os.path.join(os.path.dirname(stage), "maps/test_cube_used.png")]))
codes.append(main(["process", stage, *flags]))
gc.collect()  # what the runs left in reference cycles: its descriptors close now
print(json.dumps({
    "codes": codes, "platform": sys.platform, "first": first, "second": entries(),
    "pattern_seeks": [reads_first.get("patterns", 0), reads.get("patterns", 0)],
    "open": sorted(p for fd, p in globals().get("OPEN", {}).items() if still_open(fd, p)),
}))
"""


def _job(folder: Path, preamble: str = "") -> dict:
    shutil.copytree(REPO / "sample_stages" / "test_cube", folder)
    stage = folder / "test_cube.usda"
    done = subprocess.run(
        [sys.executable, "-c", preamble + JOB, str(stage)],
        cwd=folder, env=ENV, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["codes"] == [0, 0, 0], done.stderr
    assert "Traceback" not in done.stderr and "unusable" not in done.stderr, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _outputs(folder: Path) -> dict[str, bytes]:
    """The overlay, every texture and the bake and pattern cache entries, by path below
    ``folder`` (not the locks, nor the overlay record, which is named after the overlay's
    absolute path)."""
    found = {"test_cube.wear.usda": (folder / "test_cube.wear.usda").read_bytes()}
    textures = folder / "test_cube_wear"
    for path in sorted(textures.rglob("*")):
        relative = path.relative_to(folder).as_posix()
        if path.suffix in (".png", ".npz", ".bin", ".overlap"):
            found[relative] = path.read_bytes()
    return found


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("portability")
    return {
        "posix": (_job(base / "posix"), _outputs(base / "posix")),
        "windows": (_job(base / "windows", WINDOWS_LIKE), _outputs(base / "windows")),
    }


def test_a_job_without_the_posix_names_writes_the_same_bytes(runs):
    (posix, posix_files), (windows, windows_files) = runs["posix"], runs["windows"]
    assert posix["codes"] == windows["codes"] == [0, 0, 0]
    assert windows["platform"] == "win32" and posix["platform"] != "win32"
    textures = [name for name in posix_files if name.endswith(".png")]
    assert len(textures) == 8, sorted(posix_files)  # two stories, four channels each
    assert {"/used/", "/worn/"} <= {name[name.index("/TestCube") + 9 :][:6] for name in textures}
    assert sum(name.endswith(".patterns.bin") for name in posix_files) == 1
    assert windows_files.keys() == posix_files.keys()
    different = [name for name in posix_files if windows_files[name] != posix_files[name]]
    # a bake entry (.npz) differs in one byte per member only: zipfile records the system
    # that made it (0, MS-DOS, on Windows; 3, Unix, elsewhere); its arrays are the same
    assert [name for name in different if not name.endswith(".npz")] == []
    for name in different:
        assert _made_on(windows_files[name]) == {0} and _made_on(posix_files[name]) == {3}
        posix_arrays, windows_arrays = _arrays(posix_files[name]), _arrays(windows_files[name])
        assert posix_arrays.keys() == windows_arrays.keys()
        for key, value in posix_arrays.items():
            assert value.dtype == windows_arrays[key].dtype
            assert value.tobytes() == windows_arrays[key].tobytes(), (name, key)


def _made_on(data: bytes) -> set[int]:
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        return {member.create_system for member in archive.infolist()}


def _arrays(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data)) as entry:
        return {key: entry[key] for key in entry.files}


def test_the_added_story_reads_the_stored_patterns_through_the_fallback(runs):
    windows, _ = runs["windows"]
    # one entry, written by the first run and neither rewritten nor replaced by the second
    assert len(windows["first"]) == 1 and windows["second"] == windows["first"]
    before, after = windows["pattern_seeks"]
    assert before > 0 and after > before  # the second run read rows by seek and read
    assert not any(path.endswith(".patterns.bin") for path in windows["open"])


# --- the fallbacks one by one, in this process ---------------------------------------------------


@pytest.fixture
def without_positional_calls(monkeypatch):
    for name in ("_PREAD", "_PREADV", "_PWRITE"):
        monkeypatch.setattr(positional, name, None)


def test_seek_and_read_under_a_lock_returns_each_thread_its_own_bytes(
    tmp_path, without_positional_calls
):
    data = np.random.default_rng(5).integers(0, 256, 1 << 20, dtype=np.uint8).tobytes()
    path = tmp_path / "rows.bin"
    path.write_bytes(b"\0" * len(data))
    fd = os.open(path, os.O_RDWR | positional.BINARY)
    try:
        block = 4096
        offsets = list(range(0, len(data), block))
        with ThreadPoolExecutor(8) as pool:  # writes, then reads, from many threads at once
            list(pool.map(lambda at: positional.pwrite(fd, data[at : at + block], at), offsets))

            def read(at: int) -> bytes:
                buffer = bytearray(block)
                assert positional.pread_into(fd, memoryview(buffer), at) == block
                assert positional.pread(fd, block, at) == bytes(buffer)
                return bytes(buffer)

            for _ in range(5):  # unlocked, seeks and reads of two threads interleave
                assert b"".join(pool.map(read, offsets)) == data
        assert positional.pread(fd, 10, len(data) - 4) == data[-4:]  # short at the end
        assert positional.pread_into(fd, memoryview(bytearray(8)), len(data)) == 0
    finally:
        positional.forget(fd)
        os.close(fd)
    assert path.read_bytes() == data


def test_free_bytes_without_statvfs_asks_shutil(tmp_path, monkeypatch):
    real = shutil.disk_usage(tmp_path)

    def windows_disk_usage(folder):  # shutil's own calls statvfs here: Windows' answers alike
        if not os.path.isdir(folder):
            raise FileNotFoundError(errno.ENOENT, "The system cannot find the path", folder)
        return real

    monkeypatch.delattr(os, "statvfs")
    monkeypatch.setattr(shutil, "disk_usage", windows_disk_usage)
    assert atomic.free_bytes(tmp_path) == real.free
    assert atomic.free_bytes(tmp_path / "nope") is None


def test_a_file_open_elsewhere_on_windows_is_named_as_such():
    error = PermissionError(errno.EACCES, "The process cannot access the file", "x.png")
    assert "permissions" in atomic.os_error_reason(error)
    error.winerror = 32  # ERROR_SHARING_VIOLATION (Python sets it on Windows only)
    reason = atomic.os_error_reason(error, "/shot_wear")
    assert reason.startswith("a file in /shot_wear is open in another program")
