"""Parking-garage stairwell (thesis figure 3.3 and 3.10/3.11): painted cement, four flights.

A switchback stairwell, Y-up, centimetres (metersPerUnit 0.01). Each flight is an Xform
holding its ``Stairs`` (seven treads, eight risers, the landing it arrives at) and the
``Walls`` of its storey; odd flights are the even ones turned half a turn. Geometry of a flight
is built once in its own frame: x across the flight (0 = wall side), y up, z the walking
direction.

Stories: ``busy`` (no elevator, every flight heavily used) and ``elevator`` (traffic falls off
floor by floor through ``wear:story:elevator:usageScale`` on each flight Xform).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import authoring
from .meshbuild import MeshBuilder
from .paint import brush, gauss, paint_mesh_maps

NAME = "stairwell"
#: size of the painted usage maps (resampled to each mesh's resolution, which
#: wear:texelDensity derives: the stage authors no wear:resolution)
MAP_RESOLUTION = 512
SEED = 7
METERS_PER_UNIT = 0.01
FLIGHTS = 4
RISERS = 8
RISE = 17.5  # cm
GOING = 28.0  # cm
FLIGHT_WIDTH = 120.0  # cm
WELL_GAP = 20.0  # cm between the two flights of a storey
LANDING_DEPTH = 130.0  # cm
SLAB = 20.0  # cm landing thickness
STOREY = RISERS * RISE  # cm climbed by one flight
RUN = (RISERS - 1) * GOING  # cm from the first riser to the landing edge
SHAFT_WIDTH = 2 * FLIGHT_WIDTH + WELL_GAP
#: Traffic of each flight, ground floor first, in the ``elevator`` story.
ELEVATOR_USAGE = (1.0, 0.6, 0.35, 0.15)
#: Walking lanes (up and down) as fractions of the flight width, and their spread.
LANES = (0.33, 0.67)
LANE_WIDTH = 0.13
#: The landing's turn: the walking band's centre from the well's edge and its spread, as
#: fractions of the flight width (people cut the inside of the corner).
TURN_INSIDE = 0.38
TURN_WIDTH = 0.3

TREAD, RISER, SOFFIT, SIDE, LANDING_TOP, LANDING_EDGE, LANDING_BOTTOM, WALL, FLOOR = range(9)


def build_stairs():
    """One flight and the landing it arrives at, in the flight's frame."""
    w, top = FLIGHT_WIDTH, STOREY
    builder = MeshBuilder()
    for k in range(RISERS - 1):
        builder.add_rect((0, (k + 1) * RISE, k * GOING), (0, 0, GOING), (w, 0, 0), tag=TREAD)
    for k in range(RISERS):
        origin = (w, k * RISE, k * GOING)
        builder.add_rect(origin, (-w, 0, 0), (0, RISE, 0), tag=RISER)
    builder.add_rect((0, 0, 0), (w, 0, 0), (0, top - SLAB, RUN), tag=SOFFIT)
    profile = [(0.0, 0.0), (RUN, top - SLAB), (RUN, (RISERS - 1) * RISE)]
    for k in range(RISERS - 1, 0, -1):
        profile += [((k - 1) * GOING, k * RISE), ((k - 1) * GOING, (k - 1) * RISE)]
    profile = np.array(profile[:-1])
    side = np.column_stack([np.full(len(profile), w), profile[:, 1], profile[:, 0]])
    builder.add_planar([side], (1, 0, 0), tag=SIDE, u_axis=(0, 0, 1))
    far = RUN + LANDING_DEPTH
    builder.add_rect((0, top, RUN), (0, 0, LANDING_DEPTH), (SHAFT_WIDTH, 0, 0), tag=LANDING_TOP)
    builder.add_rect(
        (0, top - SLAB, far), (0, 0, -LANDING_DEPTH), (SHAFT_WIDTH, 0, 0), tag=LANDING_BOTTOM
    )
    builder.add_rect(
        (SHAFT_WIDTH, top - SLAB, RUN), (w - SHAFT_WIDTH, 0, 0), (0, SLAB, 0), tag=LANDING_EDGE
    )
    return builder.build()


def build_walls(turned: bool):
    """The two back walls of one storey (inward-facing), in the flight's frame.

    The shaft is a cutaway, open towards +X and +Z of the stage, so a three-quarter view from
    the front right (``usdwear preview``'s automatic camera) looks onto the stairs. Every storey
    keeps the walls at stage x = 0 and stage z = near: a turned flight's frame is mirrored
    in x and z, so it keeps the other two walls of its frame.
    """
    length = RUN + 2 * LANDING_DEPTH
    near, far = -LANDING_DEPTH, RUN + LANDING_DEPTH
    up = (0, STOREY, 0)
    builder = MeshBuilder()
    if not turned:
        builder.add_rect((0, 0, far), (0, 0, -length), up, tag=WALL)  # faces +x
        builder.add_rect((0, 0, near), (SHAFT_WIDTH, 0, 0), up, tag=WALL)  # faces +z
    else:
        builder.add_rect((SHAFT_WIDTH, 0, near), (0, 0, length), up, tag=WALL)  # faces -x
        builder.add_rect((SHAFT_WIDTH, 0, far), (-SHAFT_WIDTH, 0, 0), up, tag=WALL)  # faces -z
    return builder.build()


def build_floor():
    """Ground floor of the shaft (y = 0), in stage space (= the first flight's frame)."""
    builder = MeshBuilder()
    length = RUN + 2 * LANDING_DEPTH
    builder.add_rect((0, 0, -LANDING_DEPTH), (0, 0, length), (SHAFT_WIDTH, 0, 0), tag=FLOOR)
    return builder.build()


def _lanes(x: np.ndarray) -> np.ndarray:
    return np.maximum(*(gauss(x, f * FLIGHT_WIDTH, LANE_WIDTH * FLIGHT_WIDTH) for f in LANES))


def stairs_usage(samples, flight: int) -> np.ndarray:
    """Walking lanes on treads and landing, nosings worn most, toe scuffs on risers."""
    p, tags = samples.points, samples.tags
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    lanes = _lanes(x)
    strength = np.zeros(len(p))
    step = np.floor(z / GOING + 1e-9)
    nosing = gauss(z - step * GOING, 0.0, 7.0)
    tread = tags == TREAD
    strength[tread] = (lanes * (0.6 + 0.4 * nosing))[tread]
    riser = tags == RISER
    riser_base = np.round(z / GOING) * RISE
    strength[riser] = (0.5 * lanes * np.exp(-np.maximum(y - riser_base, 0) / 5.0))[riser]
    # The landing: a U-turn around the well from this flight to the next one. People cut the
    # inside of the turn: one broad walking band hugging the well, soft at both borders (not
    # one ring per lane: two rings read as contour lines), fading where the flights join it.
    centre_x = FLIGHT_WIDTH + 0.5 * WELL_GAP
    radius = np.hypot(x - centre_x, np.maximum(z - RUN, 0.0))
    inside = 0.5 * WELL_GAP + TURN_INSIDE * FLIGHT_WIDTH
    turn = gauss(radius, inside, TURN_WIDTH * FLIGHT_WIDTH)
    nose = np.where(x < FLIGHT_WIDTH, gauss(z, RUN, 7.0), 0.0)
    landing = tags == LANDING_TOP
    strength[landing] = (turn * (0.7 + 0.3 * nose))[landing]
    return brush(
        strength,
        p * METERS_PER_UNIT,
        seed=SEED + 100 * flight,
        stroke_size=0.12,
        breakup=0.4,
        stretch=np.array([1.0, 1.0, 0.5]),
    )


def walls_usage(samples, flight: int) -> np.ndarray:
    """Shoe scuffs along the walking surface and a hand band beside the flight."""
    p, n = samples.points, samples.normals
    y, z = p[:, 1], p[:, 2]
    walking = np.where(z < 0.0, 0.0, np.clip(np.floor(z / GOING + 1e-9) + 1, 0, RISERS) * RISE)
    walking = np.where(z > RUN, STOREY, walking)
    height = y - walking
    beside_flight = (n[:, 0] > 0.5) & (z >= 0.0) & (z <= RUN)
    scuff = 0.5 * np.exp(-np.maximum(height, 0.0) / 8.0) * (height > -1.0)
    hand = 0.35 * gauss(height, 95.0, 10.0)
    landing_floor = 0.3 * np.exp(-y / 8.0) * (z < 0.0)
    strength = np.where(beside_flight, np.maximum(scuff, hand), landing_floor)
    return brush(strength, p * METERS_PER_UNIT, seed=SEED + 100 * flight + 1, stroke_size=0.1)


def floor_usage(samples) -> np.ndarray:
    """A path from the ground-floor door (near wall, far side) to the foot of the stairs."""
    p = samples.points
    door = np.array([SHAFT_WIDTH - 55.0, -LANDING_DEPTH])
    foot = np.array([0.5 * FLIGHT_WIDTH, 0.0])
    flat = p[:, [0, 2]]
    along = np.clip((flat - door) @ (foot - door) / np.sum((foot - door) ** 2), 0.0, 1.0)
    distance = np.linalg.norm(flat - (door + along[:, None] * (foot - door)), axis=1)
    strength = gauss(distance, 0.0, 30.0) * (p[:, 2] < 20.0)
    return brush(strength, p * METERS_PER_UNIT, seed=SEED + 3, stroke_size=0.15, breakup=0.4)


def generate(out_dir: Path) -> None:
    """Write ``out_dir/stairwell/stairwell.usda`` and its usage maps."""
    folder = out_dir / NAME
    maps = folder / "maps"
    maps.mkdir(parents=True, exist_ok=True)
    stairs, floor = build_stairs(), build_floor()
    walls_by_turn = {turned: build_walls(turned) for turned in (False, True)}

    stage = authoring.new_stage("Y", METERS_PER_UNIT, "Stairwell")
    root = stage.GetDefaultPrim()
    paint = authoring.define_artist_material(stage, "/Stairwell/Looks/Paint", (0.45, 0.5, 0.45))
    concrete = authoring.define_artist_material(
        stage, "/Stairwell/Looks/Concrete", (0.5, 0.5, 0.48), roughness=0.85
    )
    authoring.apply_wear_root(
        root,
        {
            "underMaterial": "cement",
            "paintColor": (0.09, 0.16, 0.12),  # dark industrial floor green: bare cement reads
            "minUsage": 0.0,
            "maxUsage": 0.9,
            "stairs": True,
            "patternScale": 0.3,
            "seed": SEED,
            "defaultStory": "busy",
        },
        {"busy": {"usageScale": 1.0}, "elevator": {"usageScale": 1.0}},
    )

    def add_mesh(path: str, mesh, map_name: str, material) -> None:
        prim = authoring.define_mesh(stage, path, mesh, indexed_st=True)
        authoring.bind_material(prim, material)
        prim.ApplyAPI("WearAPI")
        authoring.set_wear(prim, "wear:usageMap", authoring.map_asset(map_name))

    add_mesh("/Stairwell/Floor", floor, "floor", concrete)
    paint_mesh_maps(floor, MAP_RESOLUTION, {maps / "floor.png": (floor_usage, 8)})
    for index in range(FLIGHTS):
        turned = index % 2 == 1
        walls = walls_by_turn[turned]
        flight = authoring.define_xform(
            stage,
            f"/Stairwell/Flight_{index + 1}",
            translate=(SHAFT_WIDTH if turned else 0.0, index * STOREY, RUN if turned else 0.0),
            rotate_y=180.0 if turned else None,
        )
        authoring.apply_stories(flight, {"elevator": {"usageScale": ELEVATOR_USAGE[index]}})
        add_mesh(f"{flight.GetPath()}/Stairs", stairs, f"stairs_{index + 1}", paint)
        add_mesh(f"{flight.GetPath()}/Walls", walls, f"walls_{index + 1}", paint)
        paint_mesh_maps(
            stairs,
            MAP_RESOLUTION,
            {maps / f"stairs_{index + 1}.png": (lambda s, i=index: stairs_usage(s, i), 8)},
        )
        paint_mesh_maps(
            walls,
            MAP_RESOLUTION,
            {maps / f"walls_{index + 1}.png": (lambda s, i=index: walls_usage(s, i), 8)},
        )
    authoring.save(stage, folder / f"{NAME}.usda")
