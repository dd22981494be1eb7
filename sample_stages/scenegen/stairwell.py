"""Parking-garage stairwell (thesis figure 3.3 and 3.10/3.11): painted cement, four flights.

A switchback stairwell, Y-up, centimetres (metersPerUnit 0.01). Each flight is an Xform
holding its ``Stairs`` (seven treads, eight risers, the landing it arrives at) and the
``Walls`` of its storey; odd flights are the even ones turned half a turn. Geometry of a flight
is built once in its own frame: x across the flight (0 = wall side), y up, z the walking
direction.

Stories: ``busy`` (no elevator, every flight heavily used) and ``elevator`` (traffic falls off
floor by floor). The walked surfaces (floor, treads, landings) get their usage from foot
traffic: walking routes under ``/Stairwell/Routes`` (BasisCurves, purpose guide) up and down
every flight, round each landing's turn and to the door of each floor, with walkers per day
per story; :func:`generate` runs ``usdwear traffic`` for each story, which writes the maps
under ``maps/traffic/<story>/`` and authors them. The walls keep painted maps (shoe scuffs
and a hand band beside the flight), scaled per story by ``usageScale``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import UsdGeom, Vt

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
#: Usage scale of each storey's painted walls, ground floor first, in the ``elevator`` story.
ELEVATOR_USAGE = (1.0, 0.6, 0.35, 0.15)
#: People climbing (and descending) each flight per day, ground floor first: with no
#: elevator every floor is used; with one, traffic falls off floor by floor (thesis 3.2.4:
#: the first two or three flights still look used). The difference between two flights
#: leaves or enters through the door of the floor between them.
WALKERS_PER_DAY = {"busy": (400, 360, 320, 280), "elevator": (300, 150, 70, 25)}
#: Days of traffic the maps show, and the seed of the walkers.
TRAFFIC_DAYS = 365
TRAFFIC_SEED = SEED
#: Walking lanes (up and down, keeping right) as fractions of the flight width, lane width.
LANES = (0.33, 0.67)
LANE = 60.0  # cm
#: Routes run this far above the walked surfaces, cm.
ROUTE_LIFT = 1.0
#: Routes start and end this far before the first riser and past the landing edge, cm.
APPROACH = 20.0
#: Round a landing's turn both lanes hug the well (one broad band, not two rings): radii
#: of the up and down lanes about the well's centre, and how far into the landing, cm.
TURN_RADII = (72.0, 52.0)
TURN_CENTRE = 35.0
#: The ground floor's door (stage x, z; in the near wall), cm.
GROUND_DOOR = (SHAFT_WIDTH - 55.0, -LANDING_DEPTH + 25.0)
#: The door of the landing a flight arrives at, in the flight's frame (x, z), cm: in the
#: side wall for straight flights, in the end wall for turned ones.
LANDING_DOOR = {False: (25.0, RUN + LANDING_DEPTH - 55.0), True: (55.0, RUN + LANDING_DEPTH - 25.0)}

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


def to_stage(index: int, points) -> np.ndarray:
    """Points (k, 3) in flight ``index``'s frame -> stage space (odd flights are turned)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    x, z = (SHAFT_WIDTH - p[:, 0], RUN - p[:, 2]) if index % 2 else (p[:, 0], p[:, 2])
    return np.column_stack([x, p[:, 1] + index * STOREY, z])


def _arc(centre_x: float, centre_z: float, radius: float, start: float, stop: float, y: float):
    angles = np.linspace(start, stop, 25)
    return np.column_stack(
        [centre_x + radius * np.cos(angles), np.full(25, y), centre_z + radius * np.sin(angles)]
    )


def _flight_line(x: float, climbing: bool) -> np.ndarray:
    """Along a flight from just before its first riser to just past its top edge (frame)."""
    line = np.array([[x, ROUTE_LIFT, -APPROACH], [x, STOREY + ROUTE_LIFT, RUN + APPROACH]])
    return line if climbing else line[::-1]


def routes() -> dict[str, tuple[np.ndarray, dict]]:
    """Walking routes (stage-space points, cm) and their walkers per day per story."""
    up_x, down_x = (f * FLIGHT_WIDTH for f in LANES)
    well_x = FLIGHT_WIDTH + 0.5 * WELL_GAP
    turn_z = RUN + APPROACH
    centre_z = RUN + TURN_CENTRE
    ground = np.array([[GROUND_DOOR[0], ROUTE_LIFT, GROUND_DOOR[1]], [150.0, ROUTE_LIFT, -75.0]])
    found = {}
    for index in range(FLIGHTS):
        counts = {story: per_floor[index] for story, per_floor in WALKERS_PER_DAY.items()}
        leaving = {
            story: per_floor[index] - (per_floor[index + 1] if index + 1 < FLIGHTS else 0)
            for story, per_floor in WALKERS_PER_DAY.items()
        }
        climb = to_stage(index, _flight_line(up_x, True))
        descend = to_stage(index, _flight_line(down_x, False))
        if index == 0:
            up = np.concatenate([ground, climb])
            down = np.concatenate([descend, ground[::-1]])
        else:
            # round the turn of the landing below (the previous flight's frame): the up lane
            # outside, the down lane inside, both hugging the well
            below = STOREY + ROUTE_LIFT
            up_turn = _arc(well_x, centre_z, TURN_RADII[0], np.pi, 0.0, below)
            down_turn = _arc(well_x, centre_z, TURN_RADII[1], 0.0, np.pi, below)
            up = np.concatenate([to_stage(index - 1, up_turn), climb])
            down = np.concatenate([descend, to_stage(index - 1, down_turn)])
        door_x, door_z = LANDING_DOOR[index % 2 == 1]
        top = STOREY + ROUTE_LIFT
        door = [door_x, top, door_z]
        found[f"Flight_{index + 1}_Up"] = (up, counts)
        found[f"Flight_{index + 1}_Down"] = (down, counts)
        found[f"Door_{index + 1}_In"] = (to_stage(index, [[up_x, top, turn_z], door]), leaving)
        found[f"Door_{index + 1}_Out"] = (to_stage(index, [door, [down_x, top, turn_z]]), leaving)
    return found


def define_routes(stage) -> None:
    """Author the walking routes under ``/Stairwell/Routes`` (guides: never rendered)."""
    UsdGeom.Scope.Define(stage, "/Stairwell/Routes")
    for name, (points, walkers) in routes().items():
        curve = UsdGeom.BasisCurves.Define(stage, f"/Stairwell/Routes/{name}")
        curve.CreateTypeAttr(UsdGeom.Tokens.linear)
        curve.CreateCurveVertexCountsAttr([len(points)])
        curve.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
        curve.CreateWidthsAttr(Vt.FloatArray([LANE]))
        curve.SetWidthsInterpolation(UsdGeom.Tokens.constant)
        extent = UsdGeom.BasisCurves.ComputeExtent(points.astype(np.float32), [LANE])
        curve.CreateExtentAttr(extent)
        curve.CreatePurposeAttr(UsdGeom.Tokens.guide)
        prim = curve.GetPrim()
        prim.ApplyAPI("WearRouteAPI")
        for story, count in walkers.items():
            prim.ApplyAPI("WearStoryAPI", story)
            authoring.set_wear(prim, f"wear:story:{story}:walkersPerDay", float(count))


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

    def add_mesh(path: str, mesh, material, map_name: str | None = None):
        prim = authoring.define_mesh(stage, path, mesh, indexed_st=True)
        authoring.bind_material(prim, material)
        if map_name:
            prim.ApplyAPI("WearAPI")
            authoring.set_wear(prim, "wear:usageMap", authoring.map_asset(map_name))
        return prim

    walked = ["/Stairwell/Floor"]
    add_mesh("/Stairwell/Floor", floor, concrete)
    for index in range(FLIGHTS):
        turned = index % 2 == 1
        walls = walls_by_turn[turned]
        flight = authoring.define_xform(
            stage,
            f"/Stairwell/Flight_{index + 1}",
            translate=(SHAFT_WIDTH if turned else 0.0, index * STOREY, RUN if turned else 0.0),
            rotate_y=180.0 if turned else None,
        )
        add_mesh(f"{flight.GetPath()}/Stairs", stairs, paint)
        walked.append(f"{flight.GetPath()}/Stairs")
        wall = add_mesh(f"{flight.GetPath()}/Walls", walls, paint, f"walls_{index + 1}")
        authoring.apply_stories(wall, {"elevator": {"usageScale": ELEVATOR_USAGE[index]}})
        paint_mesh_maps(
            walls,
            MAP_RESOLUTION,
            {maps / f"walls_{index + 1}.png": (lambda s, i=index: walls_usage(s, i), 8)},
        )
    define_routes(stage)
    path = folder / f"{NAME}.usda"
    authoring.save(stage, path)
    walk(path, walked)


def walk(path: Path, walked: list[str]) -> None:
    """Make the walked surfaces' usage maps of every story with ``usdwear traffic`` (the
    command the README shows; maps at the painted maps' size)."""
    from usdwear.cli import main

    for story in WALKERS_PER_DAY:
        only = [flag for mesh in walked for flag in ("--only", mesh)]
        arguments = [
            "traffic", str(path), "--story", story, "--paths", "/Stairwell/Routes",
            "--days", str(TRAFFIC_DAYS), "--seed", str(TRAFFIC_SEED),
            "--resolution", str(MAP_RESOLUTION), *only,
        ]  # fmt: skip
        if main(arguments) != 0:
            raise RuntimeError(f"usdwear {' '.join(arguments)} failed")
