"""``simulate_traffic``: routes -> walkers -> contacts -> one usage map per touched wear mesh.

The wear meshes, their geometry and their resolutions are the ones ``process`` uses
(:mod:`usdwear.pipeline.tasks`: the same wear roots, helper-mesh skips, ``wear:resolution``
/ ``wear:texelDensity``, or ``resolution`` for every mesh). Nothing here writes a file.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom
from scipy import ndimage

from usdwear.errors import UsdwearError
from usdwear.output.contract import path_id
from usdwear.pipeline.tasks import ProcessOptions, collect, extract_geometry, resolution_of
from usdwear.progress import Progress
from usdwear.traffic import routes as route_io
from usdwear.traffic.defaults import DEFAULT_DAYS, DEFAULT_WALKERS_PER_DAY
from usdwear.traffic.splat import (
    FOOT_SIGMA,
    GRID_CELL,
    ContactField,
    footprint_contacts,
    grip_contacts,
    usage_from_contacts,
)
from usdwear.traffic.surfaces import CAST_LIFT, WalkedSurfaces, texel_points
from usdwear.traffic.walkers import plan_footsteps, plan_grips, route_rng, walker_weights
from usdwear.wear.mesh_measures import surface_area_m2, uv_area_in_tile

log = logging.getLogger(__name__)

#: contacts are sampled on texels no finer than this, metres (a third of a footprint
#: Gaussian's sigma, the level grid's own cell): a finer map (the default 512 texels per
#: metre gives 2 mm) is interpolated bilinearly from them, in UV space
CONTACT_TEXEL = FOOT_SIGMA * GRID_CELL


class TrafficError(UsdwearError):
    """A wear mesh cannot be mapped (its geometry cannot be read): exit 1."""


@dataclass
class TrafficOptions:
    """Options of :func:`simulate_traffic` (the flags of ``usdwear traffic``).

    Attributes
    ----------
    story : the story whose usage maps are made (declared on the wear root).
    paths : prims holding the routes (every BasisCurves at or under each).
    walkers_per_day : walkers of a route that authors no ``wear:story:<story>:walkersPerDay``.
    days : days simulated; a route is walked by ``walkers_per_day x days`` people.
    seed : the same seed gives the same maps, byte for byte.
    resolution : every map's size in texels; None: each mesh's wear resolution
        (``wear:resolution``, else what ``wear:texelDensity`` asks for).
    only : map only the wear meshes at or under these prims (``--only``); the others are
        neither walked on nor mapped (a painted map of theirs stays as it is).
    output : the layer to write (``-o``); None: the stage's root layer.
    ray_threads : threads of the ray batches (None: every core); never changes the maps.
    """

    story: str
    paths: list[str]
    walkers_per_day: float = DEFAULT_WALKERS_PER_DAY
    days: float = DEFAULT_DAYS
    seed: int = 0
    resolution: int | None = None
    only: list[str] | None = None
    output: Path | None = None
    ray_threads: int | None = None


@dataclass(frozen=True, eq=False)
class MeshUsage:
    """The usage map of one touched mesh: ``usage`` (N, N) float32 in [0, 1), row 0 = top."""

    mesh_path: str
    name: str
    resolution: int
    usage: np.ndarray
    peak_contacts: float


@dataclass
class TrafficResult:
    """What a run simulated and made."""

    story: str
    routes: list[str] = field(default_factory=list)
    people: float = 0.0
    simulated_walkers: int = 0
    footsteps: int = 0
    grips: int = 0
    maps: list[MeshUsage] = field(default_factory=list)
    #: wear meshes no contact reached: no map
    untouched: list[str] = field(default_factory=list)
    #: routes whose walkers found no wear mesh (warned)
    missed_routes: list[str] = field(default_factory=list)


def _wear_tasks(stage: Usd.Stage, options: TrafficOptions):
    process_options = ProcessOptions(
        stories=[options.story], only=options.only, resolution=options.resolution
    )
    roots = collect(stage, process_options)
    _, errors = extract_geometry(stage, roots, options.only)
    if errors:
        raise TrafficError(
            f"{len(errors)} wear mesh(es) cannot be mapped: {errors[0]}"
            + (f" (and {len(errors) - 1} more)" if len(errors) > 1 else "")
        )
    tasks = [task for root in roots for task in root.meshes]
    return tasks, process_options


def check_options(options: TrafficOptions) -> None:
    """UsageError for walker counts or days that are negative or not finite."""
    options.walkers_per_day = route_io.check_count(
        "--walkers-per-day", options.walkers_per_day, "traffic"
    )
    options.days = route_io.check_count("--days", options.days, "traffic")


def simulate_traffic(
    stage: Usd.Stage, options: TrafficOptions, progress: Progress | None = None
) -> TrafficResult:
    """Walk every route of ``options.paths`` and map the contacts onto the wear meshes.

    Raises
    ------
    UsageError
        Negative or non-finite walkers or days (also a route's walkersPerDay); a story no
        wear root declares.
    RouteError
        A ``paths`` prim is missing or holds no BasisCurves.
    TrafficError
        A wear mesh's geometry cannot be read.
    """
    progress = progress or Progress()
    check_options(options)
    tasks, process_options = _wear_tasks(stage, options)
    result = TrafficResult(story=options.story)
    if not tasks:
        return result
    up = np.asarray(tasks[0].geometry.up_axis, dtype=np.float64)
    routes = route_io.read_routes(
        stage, options.paths, options.story, options.walkers_per_day,
        xform_cache=UsdGeom.XformCache(),
    )  # fmt: skip
    surfaces = WalkedSurfaces([t.geometry for t in tasks], up, workers=options.ray_threads)
    contacts = _walk(routes, surfaces, up, options, result, progress)
    field_ = ContactField(contacts, up)
    progress.start("splat", len(tasks))
    names = _unique_names([t.mesh_path for t in tasks])
    for task in tasks:
        resolution = resolution_of(task, process_options)[0]
        usage, peak = usage_map(task.geometry, resolution, field_, options.ray_threads)
        if peak > 0.0:
            result.maps.append(MeshUsage(task.mesh_path, names[task.mesh_path], resolution,
                                         usage, peak))  # fmt: skip
        else:
            result.untouched.append(task.mesh_path)
        progress.advance()
    progress.finish()
    return result


def contact_resolution(geometry, resolution: int) -> int:
    """The resolution contacts are sampled at for a ``resolution`` map: halved while its
    texels stay no larger than :data:`CONTACT_TEXEL` (never below 16)."""
    uv_area = uv_area_in_tile(geometry.uvs)
    area = surface_area_m2(geometry)
    if not (uv_area > 0 and area > 0):
        return resolution
    texel = np.sqrt(area / uv_area) / resolution
    sampled = resolution
    while (
        sampled % 2 == 0 and sampled > 16 and texel * resolution / (sampled // 2) <= CONTACT_TEXEL
    ):
        sampled //= 2
    return sampled


def usage_map(geometry, resolution: int, field_: ContactField, workers=None):
    """(N, N) float32 usage of one mesh's map (row 0 = top), and the peak contacts per
    square metre over its sampled texels. Contacts are sampled at :func:`contact_resolution`
    and, when that is coarser, interpolated bilinearly (texel centres aligned) up to
    ``resolution`` before they become usage."""
    sampled = contact_resolution(geometry, resolution)
    texels = texel_points(geometry, sampled, workers=workers)
    contacts = field_.density(texels.position)
    peak = float(contacts.max(initial=0.0))
    if sampled == resolution:
        return texels.expand(usage_from_contacts(contacts)), peak
    image = texels.lookup.expand(contacts, 0.0)
    image = ndimage.zoom(image, resolution / sampled, order=1, mode="nearest", grid_mode=True)
    return usage_from_contacts(image).astype(np.float32), peak


def _walk(routes, surfaces, up, options, result, progress) -> list:
    progress.start("walk", len(routes))
    foot, grips = [], []
    for route in routes:
        result.routes.append(route.path)
        people = route.walkers_per_day * options.days
        result.people += people
        weights = walker_weights(people)
        result.simulated_walkers += len(weights)
        rng = route_rng(options.seed, route.path)
        if route.handrail:
            planned = plan_grips(route, weights, up, rng)
            touched = surfaces.touched(planned.position)
            grips.append(grip_contacts(planned.position[touched], planned.weight[touched]))
            result.grips += int(touched.sum())
            missed = len(weights) > 0 and not touched.any()
        else:
            steps = plan_footsteps(route, weights, up, surfaces.cast_down, rng)
            foot.append((steps.centre, steps.forward, steps.weight))
            result.footsteps += len(steps.weight)
            missed = len(weights) > 0 and len(steps.weight) == 0
        if missed:
            result.missed_routes.append(route.path)
            log.warning(
                "<%s>: route misses every wear mesh (%s): check that its points run on or "
                "just above the walked surfaces (footsteps are cast down from %.1f m above "
                "it), or that the meshes carry WearAPI",
                route.path,
                "no surface within reach of the rail" if route.handrail else "nothing below it",
                CAST_LIFT,
            )
        progress.advance()
    progress.finish()
    contacts = list(grips)
    if foot:
        centre = np.concatenate([f[0] for f in foot])
        forward = np.concatenate([f[1] for f in foot])
        weight = np.concatenate([f[2] for f in foot])
        contacts.append(footprint_contacts(centre, forward, weight, up))
    return contacts


def _unique_names(mesh_paths: list[str]) -> dict[str, str]:
    """mesh path -> file stem of its map (the path as an id, made unique)."""
    names, taken = {}, set()
    for path in mesh_paths:
        name = path_id(path)
        while name in taken:
            name += "_"
        taken.add(name)
        names[path] = name
    return names
