"""Render the fixed documentation set of Cycles pictures, and before|after comparisons.

One command renders every sample (stairwell, kitchen, test cube, test sphere, step stool) of a given
checkout, whole and close up, under fixed cameras and lights, so that a set rendered before a
look change and one rendered after it line up picture for picture::

    # the set of the checkout this script lives in
    python benchmarks/render_docs.py --out /tmp/renders_after \\
        --bpy-python /tmp/bpyenv/bin/python
    # the set of another checkout (e.g. a worktree of an older commit)
    git worktree add --detach /tmp/usdwear_before <commit>
    python benchmarks/render_docs.py --checkout /tmp/usdwear_before --out /tmp/renders_before \\
        --bpy-python /tmp/bpyenv/bin/python
    # labelled before|after side-by-side PNGs of every picture the two sets share
    python benchmarks/render_docs.py --compare /tmp/renders_before /tmp/renders_after \\
        --out /tmp/renders_compare
    # only some samples or views (names as in VIEWS: "<sample>-<view>")
    python benchmarks/render_docs.py --out DIR --only kitchen-handle kitchen-whole ...

Run it with the project's Python (the one ``usdwear`` runs with). For each sample it copies
``<checkout>/sample_stages/<name>`` into a temporary folder and processes it there with that
checkout's own code (``PYTHONPATH=<checkout> python -m usdwear process``, run from the
checkout, the bake cache inside the copy), then renders every view of :data:`VIEWS` with the
``render_cycles.py`` beside this script — always this one, whatever the checkout, so the
cameras, lights and renderer settings are those of the script, not of the code under test.
``--bpy-python`` (or ``$USDWEAR_BPY_PYTHON``) is a Python with ``bpy`` (Blender as a module,
the ``[render]`` extra) and ``usd-core``. Nothing else in the project needs it.

Pictures are ``<out>/<sample>-<view>-<story>.png``; ``<out>/manifest.json`` records the
checkout's commit, the views, the render settings and the seconds of every picture. The
compare mode needs only OpenImageIO (a project dependency): each side-by-side is
``<out>/<sample>-<view>-<story>.png`` with "before" / "after" and the picture's name written
on it.

The set (17 pictures at 640x480, 24 samples per pixel, denoised): every sample whole in
``none`` (the artist's own material) and every story, and close-ups of about 20 cm of the
details that show use — a stair tread's nosing in a walking lane and the landing's turn, a
kitchen door's opening edge below its handle, the handle, the counter's front edge in front of
the most used doors, a nosing of the test cube's steps, the used lower part of the test
sphere with its grooves — in the story that uses them most.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
RENDER_SCRIPT = HERE / "render_cycles.py"
SAMPLES = ("stairwell", "kitchen", "test_cube", "test_sphere", "step_stool")
SIZE = (640, 480)
SPP = 24


@dataclass(frozen=True)
class View:
    """One fixed camera: ``look_at`` is in stage coordinates and units (None: the whole stage)."""

    sample: str
    name: str
    stories: tuple[str, ...] = ()  # empty: none + every story of the stage
    look_at: tuple[float, float, float] | None = None
    crop: float | None = None  # view width, metres
    azimuth: float = -55.0
    elevation: float = 28.0
    light_azimuth: float | None = None  # None: render_cycles' default
    light_elevation: float | None = None
    note: str = field(default="", compare=False)


#: The documentation set. Points are read off the sample generators (sample_stages/scenegen).
VIEWS = (
    View("stairwell", "whole"),
    View(
        "stairwell", "nosing", ("busy",), (39.6, 52.5, 56.0), 0.2, 62.0, 32.0, -60.0, 45.0,
        note="Flight_1 tread 3's nosing in the up lane (x = 0.33 of the width), from below "
        "the flight, key light from the open side (not behind the side wall)",
    ),
    View(
        "stairwell", "landing", ("busy",), (130.0, 140.0, 246.0), 0.3, -40.0, 50.0,
        note="Flight_1's landing on the walking band round the well (the inside of the turn)",
    ),
    View("kitchen", "whole"),
    View(
        "kitchen", "door_edge", ("dailyUse",), (0.606, -0.022, 0.54), 0.2, -62.0, 12.0,
        note="Cabinet_2/Door (the most used door): its opening edge below the handle, the "
        "gap to door 1",
    ),
    View(
        "kitchen", "handle", ("dailyUse",), (0.647, -0.045, 0.698), 0.2, -58.0, 18.0,
        note="Cabinet_2/Handle: the bar, its posts and the door front round it",
    ),
    View(
        "kitchen", "counter", ("dailyUse",), (0.95, 0.07, 0.86), 0.4, -75.0, 38.0,
        note="Counter: the front edge and the working zone in front of doors 2 and 3",
    ),
    View("test_cube", "whole", azimuth=-140.0, elevation=30.0),
    View(
        "test_cube", "nosing", ("used",), (0.24, 0.45, 0.6), 0.2, -150.0, 40.0,
        note="Block: the nosing of the third step in the walking lane",
    ),
    View("test_sphere", "whole"),
    View(
        "test_sphere", "lower", ("random",), (-0.26, -0.42, -0.03), 0.3, 172.0, -25.0,
        40.0, 10.0,
        note="Sphere: the used spots low on -x, the crevice and groove near the south pole",
    ),
    View("step_stool", "whole", (), (0.0, 0.0, 0.25), 1.3, -150.0, 25.0,
         note="Both stools: the red one's own look is a UsdPreviewSurface, the teal one's a "
         ".mtlx document (Blender's importer does not read it: white in none)"),
    View(
        "step_stool", "nosing", ("tenYears",), (-0.331, -0.004, 0.244), 0.25, -160.0, 35.0,
        note="StoolRed: the lower tread's nosing and hazard stripe, where feet land",
    ),
    View(
        "step_stool", "top", ("tenYears",), (0.497, -0.082, 0.474), 0.3, 150.0, 40.0,
        note="StoolTeal (MaterialX look): the top tread, its edges where hands grab",
    ),
)  # fmt: skip


def view_key(view: View) -> str:
    return f"{view.sample}-{view.name}"


def git_head(checkout: Path) -> str:
    result = subprocess.run(
        ["git", "-C", str(checkout), "rev-parse", "HEAD"], capture_output=True, text=True
    )
    return result.stdout.strip() or "unknown"


def bpy_python(given: str | None) -> str:
    """The Python with bpy: --bpy-python, $USDWEAR_BPY_PYTHON, or this one if it has bpy."""
    candidate = given or os.environ.get("USDWEAR_BPY_PYTHON")
    if candidate:
        return candidate
    probe = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True)
    if probe.returncode == 0:
        return sys.executable
    sys.exit(
        "render_docs.py: no Python with bpy; pass --bpy-python PATH or set USDWEAR_BPY_PYTHON "
        "(pip install -e '.[render]' in a CPython 3.11 environment)"
    )


def process_sample(checkout: Path, name: str, work: Path) -> tuple[Path, float]:
    """Copy a checkout's sample into ``work`` and process it with that checkout's code."""
    source = checkout / "sample_stages" / name
    if not source.is_dir():
        sys.exit(f"render_docs.py: {source}: no such sample in the checkout")
    copy = work / name
    shutil.copytree(source, copy, ignore=shutil.ignore_patterns(f"{name}.wear.usda", "*_wear"))
    env = dict(os.environ, PYTHONPATH=str(checkout))
    env.pop("USDWEAR_CACHE", None)  # the bake cache stays inside the copy
    # Which usdwear runs is the checkout's: -m puts the cwd first on sys.path, so run there.
    where = subprocess.run(
        [sys.executable, "-c", "import usdwear; print(usdwear.__file__)"],
        cwd=checkout, env=env, capture_output=True, text=True,
    )  # fmt: skip
    found = Path(where.stdout.strip() or "?").resolve()
    if checkout.resolve() not in found.parents:
        sys.exit(f"render_docs.py: usdwear resolves to {found}, not to {checkout}: {where.stderr}")
    stage = copy / f"{name}.usda"
    started = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "usdwear", "process", str(stage)],
        cwd=checkout, env=env, capture_output=True, text=True,
    )  # fmt: skip
    if result.returncode != 0:
        sys.exit(f"render_docs.py: processing {stage} failed:\n{result.stdout}{result.stderr}")
    return copy / f"{name}.wear.usda", time.monotonic() - started


_TIMING = re.compile(r"^(\S+): ([0-9.]+) s -> ", re.M)


def render_view(python: str, stage: Path, view: View, out: Path, size, spp) -> dict[str, float]:
    """Render one view's stories to ``out/<sample>-<view>-<story>.png``; seconds per story."""
    with tempfile.TemporaryDirectory(prefix="render_docs_") as tmp:
        command = [
            python, str(RENDER_SCRIPT), str(stage), "--out", tmp,
            "--size", str(size[0]), str(size[1]), "--samples", str(spp),
            "--azimuth", str(view.azimuth), "--elevation", str(view.elevation),
        ]  # fmt: skip
        if view.stories:
            command += ["--stories", *view.stories]
        if view.look_at:
            command += ["--look-at", *map(str, view.look_at), "--crop", str(view.crop)]
        if view.light_azimuth is not None:
            command += ["--light-azimuth", str(view.light_azimuth)]
        if view.light_elevation is not None:
            command += ["--light-elevation", str(view.light_elevation)]
        result = subprocess.run(command, capture_output=True, text=True)
        timings = {story: float(s) for story, s in _TIMING.findall(result.stdout)}
        if result.returncode != 0 or not timings:
            tail = "\n".join((result.stdout + result.stderr).splitlines()[-20:])
            sys.exit(f"render_docs.py: rendering {view_key(view)} failed:\n{tail}")
        for story in timings:
            shutil.move(Path(tmp) / f"{story}.png", out / f"{view_key(view)}-{story}.png")
    return timings


def render_set(args) -> int:
    checkout = (args.checkout or HERE.parent).resolve()
    python = bpy_python(args.bpy_python)
    views = [v for v in VIEWS if not args.only or view_key(v) in args.only or v.sample in args.only]
    if not views:
        sys.exit(f"render_docs.py: --only {args.only} matches no view")
    args.out.mkdir(parents=True, exist_ok=True)
    manifest = {
        "checkout": str(checkout),
        "commit": git_head(checkout),
        "size": list(args.size),
        "samples_per_pixel": args.samples,
        "render_script": str(RENDER_SCRIPT),
        "views": [],
    }
    total_render = total_process = 0.0
    count = 0
    with tempfile.TemporaryDirectory(prefix="render_docs_stages_") as work:
        for sample in SAMPLES:
            sample_views = [v for v in views if v.sample == sample]
            if not sample_views:
                continue
            stage, seconds = process_sample(checkout, sample, Path(work))
            total_process += seconds
            print(f"{sample}: processed in {seconds:.1f} s", flush=True)
            for view in sample_views:
                timings = render_view(python, stage, view, args.out, args.size, args.samples)
                for story, seconds in timings.items():
                    print(f"  {view_key(view)}-{story}.png  {seconds:5.1f} s", flush=True)
                total_render += sum(timings.values())
                count += len(timings)
                manifest["views"].append({**asdict(view), "seconds": timings})
    manifest.update(pictures=count, render_seconds=round(total_render, 1),
                    process_seconds=round(total_process, 1))  # fmt: skip
    path = args.out / "manifest.json"
    if args.only and path.exists():  # a partial run updates the views of a set it adds to
        earlier = json.loads(path.read_text())
        if earlier.get("commit") == manifest["commit"]:
            done = {f"{e['sample']}-{e['name']}": e for e in earlier["views"]}
            done.update({f"{e['sample']}-{e['name']}": e for e in manifest["views"]})
            manifest["views"] = [done[view_key(v)] for v in VIEWS if view_key(v) in done]
            seconds = [t for e in manifest["views"] for t in e["seconds"].values()]
            manifest.update(pictures=len(seconds), render_seconds=round(sum(seconds), 1))
    path.write_text(json.dumps(manifest, indent=1) + "\n")
    print(
        f"{count} pictures in {total_render:.0f} s of rendering ({total_render / count:.1f} s "
        f"per picture, import included) + {total_process:.0f} s of processing -> {args.out}"
    )
    return 0


def compare(before: Path, after: Path, out: Path) -> int:
    """Labelled before|after side-by-side PNGs of every picture both folders hold."""
    import OpenImageIO as oiio

    names = sorted({p.name for p in before.glob("*.png")} & {p.name for p in after.glob("*.png")})
    if not names:
        sys.exit(f"render_docs.py: {before} and {after} share no picture")
    out.mkdir(parents=True, exist_ok=True)
    gap, band = 8, 30
    for name in names:
        left, right = oiio.ImageBuf(str(before / name)), oiio.ImageBuf(str(after / name))
        w, h = left.spec().width, left.spec().height
        if (right.spec().width, right.spec().height) != (w, h):
            right = oiio.ImageBufAlgo.resize(right, roi=oiio.ROI(0, w, 0, h, 0, 1, 0, 3))
        sheet = oiio.ImageBuf(oiio.ImageSpec(2 * w + gap, h + band, 3, oiio.UINT8))
        oiio.ImageBufAlgo.fill(sheet, (0.12, 0.12, 0.12))
        for index, image in enumerate((left, right)):
            rgb = oiio.ImageBufAlgo.channels(image, (0, 1, 2))
            oiio.ImageBufAlgo.paste(sheet, index * (w + gap), band, 0, 0, rgb)
        for index, label in enumerate(("before", "after")):
            x = index * (w + gap) + 8
            oiio.ImageBufAlgo.render_text(sheet, x, band - 8, label, 20, "", (1, 1, 1))
        stem = name.removesuffix(".png")
        width = oiio.ImageBufAlgo.text_size(stem, 16).width  # right-aligned, clear of "after"
        x = max(2 * w + gap - 8 - width, w + gap + 100)
        oiio.ImageBufAlgo.render_text(sheet, x, band - 9, stem, 16, "", (0.75, 0.75, 0.75))
        if not sheet.write(str(out / name)):
            sys.exit(f"render_docs.py: cannot write {out / name}: {sheet.geterror()}")
        print(f"{out / name}")
    print(f"{len(names)} comparisons -> {out}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, help="folder for the pictures (required)")
    parser.add_argument("--checkout", type=Path, help="checkout to render (default: this one)")
    parser.add_argument("--bpy-python", help="a Python with bpy (default $USDWEAR_BPY_PYTHON)")
    parser.add_argument("--only", nargs="*", help="samples or <sample>-<view> keys to render")
    parser.add_argument("--size", type=int, nargs=2, default=SIZE, metavar=("W", "H"))
    parser.add_argument("--samples", type=int, default=SPP, help="Cycles samples per pixel")
    parser.add_argument(
        "--compare",
        type=Path,
        nargs=2,
        metavar=("BEFORE_DIR", "AFTER_DIR"),
        help="write before|after side-by-sides of two rendered sets to --out",
    )
    parser.add_argument("--list", action="store_true", help="list the views and exit")
    args = parser.parse_args(argv)  # fmt: skip
    if not args.list and not args.out:
        parser.error("--out is required")
    if args.list:
        for view in VIEWS:
            stories = ", ".join(view.stories) or "none + every story"
            where = f"at {view.look_at}, {view.crop} m" if view.look_at else "whole"
            print(f"{view_key(view):24} {where:40} {stories:20} {view.note}")
        return 0
    if args.compare:
        return compare(*args.compare, args.out)
    return render_set(args)


if __name__ == "__main__":
    sys.exit(main())
