"""Same bytes on every CPU path: the pixel table and the stairwell's traffic maps, each made
in a child process with one library's CPU path forced, compared with this machine's own path.

Forced paths (environment of the child; ``tests/cpu_force/sitecustomize.py`` does embree's):

* numpy's SIMD dispatch: ``NPY_DISABLE_CPU_FEATURES`` (no AVX-512; no AVX2/FMA either);
* OpenBLAS's kernels (numpy's and scipy's copies): ``OPENBLAS_CORETYPE``;
* embree's ISA: ``USDWEAR_FORCE_EMBREE="isa=..."`` (embreex has no device config);
* numba's target of the compiled noise: ``NUMBA_CPU_NAME`` with ``NUMBA_CPU_FEATURES``;
* ``amd-avx2``: all four at the reporter's AVX2-without-AVX-512 level at once.

Each child computes what ``tests/test_pixel_identity.py`` compares (every sample stage
processed at 256², 16 AO rays; pixels decoded) and what ``test_regenerating_gives_byte_identical_
files`` compares for the stairwell (``sample_stages/generate.py stairwell``: the .usda and every
map, traffic maps included). Printed per path: textures whose decoded pixels differ from the
native child's (and their max difference in LSB of the stored bit depth, and share of texels),
textures off the recorded table ``tests/golden/pixels_256.json``, and generated stairwell files
that differ from the committed ones.

``--before REV`` runs every path with that commit's package, tests and samples too (from
``git archive``, in a temp folder), so before and after a fix come from one run on one machine;
``--after REV`` runs a commit instead of the working tree (which may then change meanwhile).

Usage: python benchmarks/cpu_paths.py [--paths native,embree-avx2,...] [--before REV] [--keep DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import describe

REPO = Path(__file__).resolve().parents[1]
FORCE = REPO / "tests" / "cpu_force"
NO_AVX512 = "X86_V4 AVX512_ICL AVX512_SPR"
NO_AVX2 = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"

#: name -> environment overrides (None removes the variable)
PATHS: dict[str, dict[str, str | None]] = {
    "native": {
        "OPENBLAS_CORETYPE": None,
        "NPY_DISABLE_CPU_FEATURES": None,
        "NUMBA_CPU_NAME": None,
        "NUMBA_CPU_FEATURES": None,
    },
    "numpy-no-avx512": {"NPY_DISABLE_CPU_FEATURES": NO_AVX512},
    "numpy-x86-v2": {"NPY_DISABLE_CPU_FEATURES": NO_AVX2},
    "openblas-haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "openblas-sandybridge": {"OPENBLAS_CORETYPE": "SandyBridge"},
    "openblas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "embree-avx2": {"USDWEAR_FORCE_EMBREE": "isa=avx2"},
    "embree-avx": {"USDWEAR_FORCE_EMBREE": "isa=avx"},
    "embree-sse4.2": {"USDWEAR_FORCE_EMBREE": "isa=sse4.2"},
    "numba-haswell": {"NUMBA_CPU_NAME": "haswell", "NUMBA_CPU_FEATURES": "+avx2,+fma"},
    "numba-x86-v2": {"NUMBA_CPU_NAME": "x86-64-v2", "NUMBA_CPU_FEATURES": "+sse4.2"},
    "amd-avx2": {
        "NPY_DISABLE_CPU_FEATURES": NO_AVX512,
        "OPENBLAS_CORETYPE": "Haswell",
        "USDWEAR_FORCE_EMBREE": "isa=avx2",
        "NUMBA_CPU_NAME": "haswell",
        "NUMBA_CPU_FEATURES": "+avx2,+fma",
    },
}

#: what a child runs: decoded pixels of every sample texture, md5 of generated stairwell files
CHILD = r"""
import hashlib, json, shutil, sys, tempfile
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path(sys.argv[1]) / "tests"))
sys.path.insert(0, str(Path(sys.argv[1]) / "sample_stages"))
import usdwear
from golden.record_pixels import AO_RAYS, RESOLUTION, SAMPLES, STAGES, pixel_md5
from usdwear.pipeline import ProcessOptions, process
import OpenImageIO as oiio
import generate

out = Path(sys.argv[2])
pixels, md5 = {}, {}
with tempfile.TemporaryDirectory() as tmp:
    for name in STAGES:
        copy = Path(tmp) / name
        shutil.copytree(SAMPLES / name, copy)
        result = process(copy / f"{name}.usda",
                         ProcessOptions(resolution=RESOLUTION, ao_rays=AO_RAYS))
        assert not result.errors, result.errors
        for record in result.results:
            for channel, relative in record.textures.items():
                key = f"{name}:{record.mesh_path}:{record.story}:{channel}"
                image = oiio.ImageInput.open(str(copy / relative))
                spec = image.spec()
                pixels[key] = np.asarray(image.read_image(0, 0, 0, spec.nchannels, spec.format))
                image.close()
                md5[key] = pixel_md5(copy / relative)
    generated = Path(tmp) / "generated"
    generate.main(["--output", str(generated), "stairwell"])
    files = {str(p.relative_to(generated)): hashlib.md5(p.read_bytes()).hexdigest()
             for p in sorted(generated.rglob("*")) if p.suffix in (".usda", ".png")}
np.savez_compressed(out / "pixels.npz", **{k.replace("/", "|"): v for k, v in pixels.items()})
(out / "hashes.json").write_text(json.dumps({"table": md5, "stairwell": files,
                                             "usdwear": usdwear.__file__}))
"""


def child_env(overrides: dict[str, str | None], repo: Path = REPO) -> dict[str, str]:
    env = dict(os.environ)
    for name in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE", "USDWEAR_FORCE_EMBREE"):
        env.pop(name, None)
    for name, value in overrides.items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = value
    # this checkout's usdwear (not an editable install elsewhere), and the forcing hook
    env["PYTHONPATH"] = os.pathsep.join([str(repo), str(FORCE)])
    return env


def run_path(
    name: str, folder: Path, repo: Path = REPO
) -> tuple[dict, dict[str, np.ndarray], float]:
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(repo), str(folder)],
        env=child_env(PATHS[name], repo),
        capture_output=True,
        text=True,
        cwd=folder,  # not this checkout: ``python -c`` puts the cwd first on sys.path
    )
    if done.returncode:
        raise RuntimeError(f"{name} child failed:\n{done.stderr[-3000:]}")
    seconds = time.perf_counter() - start
    hashes = json.loads((folder / "hashes.json").read_text())
    if not Path(hashes["usdwear"]).resolve().is_relative_to(repo.resolve()):
        raise RuntimeError(f"{name} child imported usdwear from {hashes['usdwear']}, not {repo}")
    with np.load(folder / "pixels.npz") as data:
        pixels = {key.replace("|", "/"): data[key] for key in data.files}
    return hashes, pixels, seconds


def committed_stairwell(repo: Path = REPO) -> dict[str, str]:
    """md5 of the committed stairwell files generate.py writes (not ``usdwear process`` output:
    ``*.wear.usda`` and ``*_wear/``, as the sample-stage test leaves them out)."""
    folder = repo / "sample_stages"
    out = {}
    for path in sorted((folder / "stairwell").rglob("*")):
        relative = path.relative_to(folder)
        process_output = path.name.endswith(".wear.usda") or any(
            part.endswith("_wear") for part in relative.parts
        )
        if path.suffix in (".usda", ".png") and not process_output:
            out[str(relative)] = hashlib.md5(path.read_bytes()).hexdigest()
    return out


def lsb(a: np.ndarray, b: np.ndarray) -> tuple[int, float]:
    """Max |a - b| in stored codes and the share of texels (any channel) that differ."""
    if a.shape != b.shape:
        return -1, 1.0
    diff = np.abs(a.astype(np.int64) - b.astype(np.int64))
    texels = diff.reshape(diff.shape[0], diff.shape[1], -1).max(axis=-1)
    return int(diff.max()), float(np.count_nonzero(texels) / texels.size)


def export(rev: str, folder: Path) -> Path:
    """The package, tests and samples of commit ``rev`` in ``folder`` (``git archive``)."""
    folder.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(
        ["git", "-C", str(REPO), "archive", rev, "usdwear", "tests", "sample_stages"],
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def compare(results: dict, repo: Path) -> dict[str, tuple[str, bool]]:
    """Per path: one printed cell (vs native, vs table, stairwell files) and whether it differs."""
    golden = json.loads((repo / "tests" / "golden" / "pixels_256.json").read_text())
    committed = committed_stairwell(repo)
    native_hashes, native_pixels, _ = results["native"]
    cells = {}
    for name, (hashes, pixels, seconds) in results.items():
        changed = [k for k in native_pixels if hashes["table"][k] != native_hashes["table"][k]]
        worst = max((lsb(native_pixels[k], pixels[k]) for k in changed), default=(0, 0.0))
        share = max((lsb(native_pixels[k], pixels[k])[1] for k in changed), default=0.0)
        off_table = sorted(k for k in golden if golden[k] != hashes["table"].get(k))
        files = hashes["stairwell"]
        off_files = sorted(k for k in committed if files.get(k) != committed[k])
        traffic = [k for k in off_files if "/traffic/" in k]
        cell = (
            f"{seconds:3.0f}s {len(changed):3d} (max {worst[0]} LSB, <= {share:.2%})"
            f" {len(off_table):3d}/{len(golden)} {len(off_files):2d} ({len(traffic)} traffic)"
        )
        cells[name] = (cell, bool(changed or off_table or off_files))
    return cells


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", default=",".join(PATHS), help="comma-separated path names")
    parser.add_argument("--before", help="also run every path with this commit (git rev)")
    parser.add_argument("--after", help="run this commit instead of the working tree (git rev)")
    parser.add_argument("--keep", type=Path, help="keep the children's outputs in this folder")
    args = parser.parse_args(argv)
    names = [n for n in args.paths.split(",") if n]
    unknown = [n for n in names if n not in PATHS]
    if unknown:
        parser.error(f"unknown path {unknown[0]!r}; choose from {', '.join(PATHS)}")
    if "native" not in names:
        names.insert(0, "native")
    print(describe())
    flags = set()
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("flags"):
            flags = set(line.split(":", 1)[1].split())
            break
    shown = [
        f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512vl") if f in flags
    ]
    print(f"CPU flags: {' '.join(shown)}; numpy {np.__version__}")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        after = export(args.after, root / "tree-after") if args.after else REPO
        trees = {"after": after}
        if args.before:
            trees = {"before": export(args.before, root / "tree-before"), "after": after}
        cells = {}
        for label, repo in trees.items():
            results = {name: run_path(name, root / label / name, repo) for name in names}
            print(f"{label}: usdwear imported from {results['native'][0]['usdwear']}")
            cells[label] = compare(results, repo)
        print("per path: seconds, textures differing from native (max LSB, texels),")
        print("textures off the recorded table, stairwell files differing from committed ones")
        print(f"{'path':22s}" + "".join(f"{label:52s}" for label in trees))
        failed = False
        for name in names:
            print(f"{name:22s}" + "".join(f"{cells[label][name][0]:52s}" for label in trees))
        failed = any(cells["after"][name][1] for name in names)
    print("same bytes on every path" if not failed else "SOME PATH DIFFERS")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
