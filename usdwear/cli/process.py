"""``usdwear process``, ``bake`` and ``package``: the pipeline's commands (loaded lazily)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from usdwear.cli.codes import EXIT_CONTENT, EXIT_OK
from usdwear.errors import UsageError as _UsageError
from usdwear.json_output import add_json_flag, emit

# --- process -------------------------------------------------------------------------------


def add_process(sub):
    p = sub.add_parser(
        "process",
        help="bake, derive wear and write the wearStory variants (the main job)",
        description="For every wear root, mesh and story of STAGE: bake the geometry maps "
        "(from the cache when unchanged), derive the wear masks, layer the materials, write "
        "textures and author the overlay STAGE.wear.usda with one wearStory variant per story "
        "plus 'none'. The source layers are never modified; re-runs skip what is unchanged. "
        "Usage maps and look files are resolved and read through USD's asset resolver: "
        "relative to the layer that authors them (inside a usdz too) or on the stage's search "
        "paths, never in the current folder. A whole scene may be a wear root: guide, proxy "
        "and invisible meshes are skipped, and so are helper meshes whose UVs cannot carry "
        "a wear texture (none, tiling: ground grids, backplanes) unless targeted (the wear "
        "root itself, WearAPI of its own, --only naming it), each with a WearMeshSkipped "
        "warning; usdwear info lists them. A targeted mesh with such UVs, or with "
        "overlapping ones, gets automatic UVs (xatlas, authored as primvars:wear:st; "
        "WearAutoUV) unless wear:autoUV = false. UVs laid out in UDIM tiles give one "
        "texture per tile, authored as <name>.<UDIM>.png. A story whose "
        "wear:story:<story>:usageScale is time-sampled ages over the shot: one texture set per "
        "distinct sample (each with its tiles), authored as inputs:file time samples (the last "
        "one as default).",
    )
    p.add_argument("stage", metavar="STAGE")
    p.add_argument(
        "-o",
        "--output",
        help="overlay layer path (default: STAGE.wear.usda beside STAGE, also for a STAGE.usdz "
        "package, which it sublayers; usdwear package makes a usdz for delivery)",
    )
    p.add_argument(
        "--story",
        action="append",
        dest="stories",
        metavar="NAME",
        help="process only this story (repeatable)",
    )
    p.add_argument(
        "--only",
        action="append",
        metavar="PRIM",
        help="process only meshes at or under PRIM (repeatable)",
    )
    p.add_argument(
        "--resolution",
        type=int,
        help="override every mesh's resolution (authored or from wear:texelDensity)",
    )
    p.add_argument("--rays", type=int, default=64, help="AO rays per texel (default 64)")
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="meshes processed in parallel (default 1; one 4096^2 mesh keeps ~1.4 cores "
        "busy, so on a layout --jobs 2 fills two cores: the stairwell sample at its default "
        "density took 233 s at --jobs 2 on two cores; each job holds one mesh: up to ~1.9 GB "
        "at 4096^2); ignored with --dask",
    )
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="bake, derive and write the meshes on the Dask distributed cluster whose scheduler "
        'is at ADDRESS (tcp://HOST:8786; pip install "usdwear[dask]"); this process still '
        "authors the overlay, so the bytes are a local run's. Workers open STAGE from its "
        "path: STAGE, its maps, the cache and the texture folder must be on storage every "
        "worker sees at the same paths. --jobs is ignored (the workers' threads decide). "
        "An address where no scheduler answers is a usage error (exit 2) naming what is "
        "there, within about 20 s",
    )
    p.add_argument(
        "--format",
        choices=("png", "exr", "tx"),
        default="png",
        dest="texture_format",
        help="texture format: png (8-bit sRGB colour, raw data), exr (half, linear) or tx "
        "(png's values as tiled, mipmapped .tx files for render farms; Storm needs a plugin "
        "to read them)",
    )
    p.add_argument(
        "--cache-dir", help="bake cache folder (default $USDWEAR_CACHE or STAGE_wear/.cache)"
    )
    p.add_argument("--force", action="store_true", help="re-derive every texture")
    p.add_argument(
        "--keep-instances",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="keep instanceable prims at or below wear roots instanced (default: de-instance "
        "them, since Hydra shows a prototype's own materials on its instances; instances "
        "above a wear root are always de-instanced). Unset: as the existing overlay chose",
    )
    p.add_argument(
        "--keep-going",
        action="store_true",
        help="author every mesh that succeeded even when some fail (exit 1, each failed mesh "
        "named); a failed mesh keeps the material the previous overlay gave it, else shows "
        "the asset as authored. Default: all or nothing, the overlay is NOT updated",
    )
    _add_look_flags(p)
    add_json_flag(p, "the summary")
    p.set_defaults(run=_run_process)


def _add_look_flags(p) -> None:
    p.add_argument(
        "--look",
        metavar="FILE",
        help="the run's look: a TOML look file (as wear:look, without [parameters]; "
        "usdwear/presets/*.toml are examples) that every mesh's wear:lookPreset and wear:look "
        "override; recorded in the materials, so validate judges staleness against it and a "
        "later run without --look keeps it; 'default' goes back to the default look",
    )
    p.add_argument(
        "--set",
        action="append",
        dest="look_set",
        default=[],
        metavar="PART.FIELD=VALUE",
        help="change one field of the run's look, over --look or else over the default look "
        "(recorded like --look), e.g. --set dirt.stain.amount=0.6 or --set "
        "materials.paint.roughness=0.6 (repeatable)",
    )


def _run_process(args) -> int:

    from usdwear.pipeline import ProcessOptions, process
    from usdwear.progress import for_command as progress_for
    from usdwear.schema.run_look import command_line_look

    if args.resolution is not None and not 16 <= args.resolution <= 8192:
        raise _UsageError(f"--resolution {args.resolution}: must be in [16, 8192]")
    for flag, value in (("--rays", args.rays), ("--jobs", args.jobs)):
        if value < 1:
            raise _UsageError(f"{flag} {value}: must be at least 1")
    look = command_line_look(args.look, args.look_set)
    options = ProcessOptions(
        look=look,
        output=Path(args.output) if args.output else None,
        stories=args.stories,
        only=args.only,
        resolution=args.resolution,
        jobs=args.jobs,
        force=args.force,
        cache_dir=Path(args.cache_dir) if args.cache_dir else None,
        texture_format=args.texture_format,
        ao_rays=args.rays,
        keep_instances=args.keep_instances,
        keep_going=args.keep_going,
        dask=args.dask,
    )
    result = process(args.stage, options, progress=progress_for(args))
    code = EXIT_CONTENT if result.errors else EXIT_OK
    for error in result.errors:
        print(f"usdwear process: error: {error}", file=sys.stderr)
    if args.json:
        return emit("process", result.as_dict(), code)
    print(result.summary())
    return code


# --- bake ----------------------------------------------------------------------------------


def add_bake(sub):
    p = sub.add_parser(
        "bake",
        help="bake the geometry maps of every wear mesh and write them as images",
        description="Bake AO, curvature, world normal, up-facing, position and coverage of "
        "every wear mesh of STAGE and write each map as a PNG under --out, to look at them.",
    )
    p.add_argument("stage", metavar="STAGE")
    p.add_argument("--out", required=True, help="folder for the map images")
    p.add_argument("--only", action="append", metavar="PRIM", help="meshes at or under PRIM")
    p.add_argument("--resolution", type=int, help="override wear:resolution")
    p.add_argument("--rays", type=int, default=64, help="AO rays per texel (default 64)")
    p.add_argument(
        "--cache-dir",
        help="bake cache folder (default: the one process uses, when it exists: "
        "$USDWEAR_CACHE or STAGE_wear/.cache; else always bake)",
    )
    add_json_flag(p, "the images written and the errors")
    p.set_defaults(run=_run_bake)


def _run_bake(args) -> int:

    from usdwear.pipeline import ProcessOptions, bake_to_images
    from usdwear.progress import for_command as progress_for

    options = ProcessOptions(
        only=args.only,
        resolution=args.resolution,
        ao_rays=args.rays,
        cache_dir=Path(args.cache_dir) if args.cache_dir else None,
    )
    written, errors = bake_to_images(
        args.stage, Path(args.out), options, progress=progress_for(args)
    )
    code = EXIT_CONTENT if errors else EXIT_OK
    for error in errors:
        print(f"usdwear bake: error: {error}", file=sys.stderr)
    if args.json:
        payload = {"folder": str(args.out), "images": [str(p) for p in written], "errors": errors}
        return emit("bake", payload, code)
    print(f"{len(written)} map images written to {args.out}")
    return code


# --- package ---------------------------------------------------------------------------------


def add_package(sub):
    p = sub.add_parser(
        "package",
        help="pack an overlay, its textures and its source into one .usdz for delivery",
        description="Write OUTPUT.usdz holding OVERLAY (a STAGE.wear.usda process wrote), its "
        "PNG textures and every layer and asset it composes (the source and what the source "
        "references), with paths re-written to point inside the package (UsdUtils). The "
        "package is written under a temporary name and renamed when complete. Refuses an -o "
        "that is any of its inputs; exit 1 if something the overlay names does not resolve.",
    )
    p.add_argument("overlay", metavar="OVERLAY")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT.usdz", help="package to write")
    add_json_flag(p, "the package written")
    p.set_defaults(run=_run_package)


def _run_package(args) -> int:
    from usdwear.output.delivery import package_overlay

    delivery = package_overlay(args.overlay, args.output)
    if args.json:
        payload = {
            "overlay": str(args.overlay),
            "package": str(delivery.path),
            "layers": delivery.layers,
            "assets": delivery.assets,
        }
        return emit("package", payload)
    print(
        f"packaged {args.overlay} -> {delivery.path} ({delivery.layers} layer(s), "
        f"{delivery.assets} asset(s))"
    )
    return EXIT_OK
