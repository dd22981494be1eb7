"""``usdwear traffic``: a story's usage maps from simulated foot traffic.

Registered by :mod:`usdwear.cli` through :func:`add_parser`; :func:`run` returns the exit
code (0 written) and raises ``UsdwearError`` for the CLI to print as one line: 2 for bad
arguments (negative or non-finite walkers or days, a ``--paths`` prim without BasisCurves,
an unknown story), 1 for content the run cannot map.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

from usdwear.errors import EXIT_OK
from usdwear.json_output import add_json_flag, emit
from usdwear.traffic.defaults import CONTACTS_SCALE, DEFAULT_DAYS, DEFAULT_WALKERS_PER_DAY

log = logging.getLogger(__name__)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _resolution(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 16 <= value <= 8192:
        raise argparse.ArgumentTypeError(f"{value} must be in [16, 8192]")
    return value


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``traffic`` command to ``subparsers`` (from ``add_subparsers``)."""
    parser = subparsers.add_parser(
        "traffic",
        help="make a story's usage maps from simulated foot traffic along walking routes",
        description="Walk simulated people along every BasisCurves under each --paths prim "
        "(points along the walked surfaces in walking order, widths = lane width, default "
        "0.6 m; wear:story:<story>:walkersPerDay overrides --walkers-per-day; wear:handrail "
        "= true: hands touch the surfaces along it). Footsteps are cast down onto the wear "
        "meshes and splatted as shoe-sized footprints in world units; usage = 1 - "
        f"exp(-contacts / {CONTACTS_SCALE:g}) with contacts per square metre. Writes a "
        "16-bit PNG per touched mesh under maps/traffic/<story>/ beside the layer and "
        "authors them as wear:story:<story>:usageMap on the stage's root layer (saved "
        "atomically) or on a copy written to -o.",
    )
    parser.add_argument("stage", metavar="STAGE", help="stage whose wear meshes are walked on")
    parser.add_argument("--story", required=True, help="story the maps are made for")
    parser.add_argument(
        "--paths",
        action="append",
        required=True,
        metavar="PRIM",
        help="prim holding walking routes (BasisCurves); repeat for several",
    )
    parser.add_argument(
        "--walkers-per-day",
        type=_number,
        default=DEFAULT_WALKERS_PER_DAY,
        metavar="N",
        help="walkers of a route without its own walkersPerDay "
        f"(default {DEFAULT_WALKERS_PER_DAY:g})",
    )
    parser.add_argument(
        "--days",
        type=_number,
        default=DEFAULT_DAYS,
        metavar="D",
        help=f"days of traffic (default {DEFAULT_DAYS:g})",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed: same seed, same maps")
    parser.add_argument(
        "--resolution",
        type=_resolution,
        metavar="N",
        help="map size in texels for every mesh (default: each mesh's wear resolution, "
        "wear:resolution or wear:texelDensity, as process decides)",
    )
    parser.add_argument(
        "--only",
        action="append",
        metavar="PRIM",
        help="map only the wear meshes at or under PRIM (repeatable); others keep their maps",
    )
    parser.add_argument("-o", "--output", metavar="OUT.usda", help="write the layer here")
    add_json_flag(parser, "what was simulated and written")
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    # the machinery loads only when the command runs (usdwear --help stays light)
    from usdwear.progress import for_command
    from usdwear.threads import ray_threads_from_environment
    from usdwear.traffic.author import maps_folder, target_layer_path, write_and_author
    from usdwear.traffic.simulate import TrafficOptions, check_options, simulate_traffic
    from usdwear.usd.stage_io import open_stage

    options = TrafficOptions(
        story=args.story,
        paths=list(args.paths),
        walkers_per_day=args.walkers_per_day,
        days=args.days,
        seed=args.seed,
        resolution=args.resolution,
        only=list(args.only) if args.only else None,
        output=Path(args.output) if args.output else None,
        ray_threads=ray_threads_from_environment(),
    )
    check_options(options)  # before the stage is opened: a usage error costs nothing
    stage = open_stage(args.stage)
    target_layer_path(stage, options.output)  # refuse an unwritable target before walking
    result = simulate_traffic(stage, options, for_command(args))
    written = write_and_author(stage, result, options.output)
    folder = maps_folder(written, result.story)
    if args.json:
        payload = {
            "story": result.story,
            "routes": list(result.routes),
            "people": result.people if math.isfinite(result.people) else None,
            "simulated_walkers": result.simulated_walkers,
            "footsteps": result.footsteps,
            "grips": result.grips,
            "maps": [
                {
                    "mesh": m.mesh_path,
                    "name": m.name,
                    "resolution": m.resolution,
                    "peak_contacts": float(m.peak_contacts),
                }
                for m in result.maps
            ],
            "folder": str(folder),
            "layer": str(written),
            "untouched": list(result.untouched),
            "missed_routes": list(result.missed_routes),
        }
        return emit("traffic", payload)
    people = f"{result.people:,.0f}" if math.isfinite(result.people) else "?"
    print(
        f"traffic {result.story}: {len(result.routes)} route(s), {people} walkers "
        f"({result.simulated_walkers:,} simulated), {result.footsteps:,} footsteps, "
        f"{result.grips:,} hand grips; {len(result.maps)} map(s) -> {folder}, "
        f"authored on {written}"
    )
    if result.untouched:
        print(f"  no walker touches (no map): {', '.join(result.untouched)}")
    if result.missed_routes:
        print(f"  routes that miss every wear mesh: {', '.join(result.missed_routes)}")
    return EXIT_OK
