"""``usdwear preview``: pictures of every story, ray-traced on the CPU (no Hydra, no GPU).

Registered by :mod:`usdwear.cli` through :func:`add_parser`; :func:`run` returns the exit
code (0 written, 1 content problem, 2 usage error) and raises ``UsdwearError`` for the CLI to
print as one line.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path

import numpy as np

from usdwear.errors import EXIT_OK, UsdwearError
from usdwear.json_output import add_json_flag, emit
from usdwear.threads import ray_threads_from_environment

log = logging.getLogger(__name__)

DEFAULT_SIZE = (512, 512)
DEFAULT_SAMPLES = 4
#: tile size of ``--maps`` grids, pixels
MAPS_TILE = 192
#: largest image side accepted (keeps a typo from allocating gigabytes)
MAX_SIDE = 8192


class PreviewUsageError(UsdwearError):
    """A ``usdwear preview`` argument cannot be used."""

    exit_code = 2


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 1 <= value <= MAX_SIDE:
        raise argparse.ArgumentTypeError(f"{value} must be in [1, {MAX_SIDE}]")
    return value


def _time_code(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time code (a number), got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite time code")
    return value


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``preview`` command to ``subparsers`` (from ``add_subparsers``)."""
    parser = subparsers.add_parser(
        "preview",
        help="render pictures of every story (or a mesh's bake maps) to a PNG",
        description="Render the (processed) stage for each selected story with a small CPU "
        "ray tracer and write an sRGB PNG: one image for one story, a labelled contact sheet "
        "(none plus every story) for several. With --maps MESH, write a labelled grid of that "
        "mesh's bake maps and wear masks for one story instead. Story switches are made in "
        "a session layer: no file is edited.",
    )
    parser.add_argument("stage", metavar="STAGE", help="stage to render (e.g. shot.wear.usda)")
    parser.add_argument(
        "--story",
        default="all",
        help="story to render: a wearStory variant name, none, a comma-separated list, or "
        "all (default: none plus every story, as a contact sheet)",
    )
    parser.add_argument(
        "--camera",
        metavar="PRIM",
        help="UsdGeom.Camera prim to render from "
        "(default: a three-quarter view framed on the wear roots)",
    )
    parser.add_argument(
        "--size",
        nargs=2,
        type=_positive,
        metavar=("W", "H"),
        default=list(DEFAULT_SIZE),
        help=f"image (tile) size in pixels (default {DEFAULT_SIZE[0]} {DEFAULT_SIZE[1]})",
    )
    parser.add_argument(
        "--samples",
        type=_positive,
        default=DEFAULT_SAMPLES,
        help=f"camera rays per pixel, stratified (antialiasing; default {DEFAULT_SAMPLES})",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed: same seed, same image")
    parser.add_argument(
        "--ambient-shadows",
        action="store_true",
        help="also ray-trace environment occlusion (slower)",
    )
    parser.add_argument(
        "--times",
        nargs="+",
        type=_time_code,
        metavar="T",
        help="render each story at these stage times (frames), a strip in time per story: an "
        "aging story (time-sampled wear:story:<s>:usageScale) shows the textures a shot shows "
        "then, e.g. --times 1 50 100 (default: the default time only)",
    )
    parser.add_argument(
        "--maps",
        metavar="MESH",
        help="write the bake maps and wear masks of this mesh prim instead",
    )
    parser.add_argument(
        "--resolution",
        type=_positive,
        help="with --maps: bake resolution (default: the mesh's wear:resolution)",
    )
    parser.add_argument("-o", "--output", required=True, metavar="OUT.png", help="PNG to write")
    add_json_flag(parser, "the picture written")
    parser.set_defaults(run=run)
    return parser


def _check_output(path: Path) -> Path:
    if path.suffix.lower() != ".png":
        raise PreviewUsageError(f"-o {path}: the preview is a PNG; name the file *.png")
    if not path.parent.is_dir():
        raise PreviewUsageError(f"-o {path}: folder {path.parent} does not exist; create it")
    return path


def _terminal_progress(args):
    from usdwear.progress import for_command

    return for_command(args)


def run_maps(args) -> int:
    """``--maps``: the bake maps and masks of one mesh and story, as a labelled grid."""
    from usdwear.files.textures import write_texture
    from usdwear.pipeline import debug_maps
    from usdwear.preview.sheet import maps_grid

    output = _check_output(Path(args.output))
    story = None if args.story == "all" else args.story
    maps = debug_maps(args.stage, args.maps, story, resolution=args.resolution)
    grid = maps_grid(maps, tile=MAPS_TILE)
    write_texture(output, grid, kind="data")
    if args.json:
        payload = {"output": str(output), "mesh": args.maps, "story": args.story,
                   "maps": list(maps)}  # fmt: skip
        return emit("preview", payload)
    print(f"usdwear preview: wrote {output}: {len(maps)} maps of <{args.maps}>")
    return EXIT_OK


def run(args) -> int:
    """Run ``usdwear preview`` for parsed ``args``; returns the exit code."""
    if args.maps:
        if args.times:
            raise PreviewUsageError("--times renders stories in time; --maps shows one story's "
                                    "bake maps and masks: pass one of them")  # fmt: skip
        return run_maps(args)
    from usdwear.files.textures import write_texture
    from usdwear.preview.scene import render_stories, resolve_stories
    from usdwear.preview.sheet import labelled_grid
    from usdwear.usd.stage_io import open_stage

    output = _check_output(Path(args.output))
    workers = ray_threads_from_environment()
    width, height = args.size
    started = time.monotonic()
    stage = open_stage(args.stage)
    stories = resolve_stories(stage, args.story)
    rendered = render_stories(
        stage, stories, camera_path=args.camera, width=width, height=height,
        samples=args.samples, seed=args.seed, environment_shadows=args.ambient_shadows,
        progress=_terminal_progress(args), workers=workers, times=args.times,
    )  # fmt: skip
    tiles = [(label, np.clip(image, 0.0, 1.0)) for label, image in rendered]
    # a strip in time: one row per story, one column per time
    columns = len(args.times) if args.times else None
    picture = tiles[0][1] if len(tiles) == 1 else labelled_grid(tiles, columns=columns)
    write_texture(output, picture, kind="color")
    seconds = time.monotonic() - started
    if args.json:
        payload = {
            "output": str(output),
            "stories": list(stories),
            "times": list(args.times) if args.times else None,
            "size": [width, height],
            "samples": args.samples,
            "seconds": round(seconds, 3),
        }
        return emit("preview", payload)
    at = f" at times {', '.join(f'{t:g}' for t in args.times)}" if args.times else ""
    print(
        f"usdwear preview: wrote {output}: {', '.join(stories)}{at} at {width}x{height}, "
        f"{args.samples} samples/pixel, {seconds:.1f} s"
    )
    return EXIT_OK
