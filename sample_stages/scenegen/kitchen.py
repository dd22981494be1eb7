"""Kitchen cabinets (thesis figure 3.4): a row of four base cabinets, painted wood.

Z-up, metres. x runs along the row, the fronts face -y, z is up. Each ``Cabinet_<i>`` Xform
holds its shaker ``Door`` (frame, recessed panel) and bar ``Handle``; the ``Carcass`` (box and
recessed plinth) and the ``Counter`` span the row. The doors that get used most "say a lot
about what is inside" (thesis 3.1.1): stories ``dailyUse`` (two doors and their handles used
a lot) and ``rarelyUsed``, each with its own painted map per mesh. The maps are hand and hip
zones: where hands, knees, hips and toes meet the row.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import authoring
from .meshbuild import MeshBuilder
from .paint import brush, gauss, paint_mesh_maps

NAME = "kitchen"
#: size of the painted usage maps (resampled to each mesh's resolution, which
#: wear:texelDensity derives: the stage authors no wear:resolution)
MAP_RESOLUTION = 512
SEED = 11
CABINETS = 4
CABINET_WIDTH = 0.6  # m
DEPTH = 0.56  # m, carcass depth
PLINTH_HEIGHT = 0.1  # m
PLINTH_SETBACK = 0.05  # m
CARCASS_TOP = 0.82  # m
DOOR_GAP = 0.002  # m, between a door and its neighbours / the carcass
DOOR_THICKNESS = 0.02  # m
FRAME = 0.07  # m, shaker frame width
PANEL_RECESS = 0.008  # m
COUNTER = ((-0.02, -0.05, CARCASS_TOP), (CABINETS * CABINET_WIDTH + 0.02, 0.6, 0.86))
HANDLE_INSET = 0.045  # m from the opening edge
HANDLE_LENGTH = 0.16  # m
HANDLE_RADIUS = 0.007  # m
HANDLE_STANDOFF = 0.035  # m from the door front to the bar axis
HANDLE_SIDES = 8
POST = 0.01  # m, square posts
#: Use of each door (and its handle) per story.
DOOR_USE = {"dailyUse": (0.2, 1.0, 0.85, 0.15), "rarelyUsed": (0.05, 0.05, 0.1, 0.35)}

DOOR_FRONT, DOOR_PANEL, DOOR_RECESS, DOOR_EDGE, DOOR_BACK = range(5)
BAR, CAP, POST_SIDE = range(5, 8)
COUNTER_SURFACE, CARCASS, PLINTH = range(8, 11)

DOOR_X = (DOOR_GAP, CABINET_WIDTH - DOOR_GAP)
DOOR_Z = (PLINTH_HEIGHT + DOOR_GAP, CARCASS_TOP - DOOR_GAP)
FRONT_Y = -DOOR_GAP - DOOR_THICKNESS
HANDLE_Z = (DOOR_Z[1] - 0.04 - HANDLE_LENGTH, DOOR_Z[1] - 0.04)


def opening_x(index: int) -> float:
    """x of the opening (handle) edge of door ``index``: hinges alternate left/right."""
    return DOOR_X[1] if index % 2 == 0 else DOOR_X[0]


def handle_x(index: int) -> float:
    return opening_x(index) + (-HANDLE_INSET if index % 2 == 0 else HANDLE_INSET)


def _quad(corners) -> np.ndarray:
    return np.asarray(corners, dtype=np.float64)


def build_door():
    """Shaker door in its cabinet's frame: frame ring, recess walls, panel, edges, back."""
    (x0, x1), (z0, z1) = DOOR_X, DOOR_Z
    yf, yb, yp = FRONT_Y, -DOOR_GAP, FRONT_Y + PANEL_RECESS
    xs, zs = [x0, x0 + FRAME, x1 - FRAME, x1], [z0, z0 + FRAME, z1 - FRAME, z1]
    builder = MeshBuilder()
    ring = [
        _quad([(xs[i], yf, zs[j]), (xs[i + 1], yf, zs[j]), (xs[i + 1], yf, zs[j + 1]),
               (xs[i], yf, zs[j + 1])])
        for i in range(3) for j in range(3) if (i, j) != (1, 1)
    ]  # fmt: skip
    builder.add_planar(ring, (0, -1, 0), tag=DOOR_FRONT, u_axis=(1, 0, 0))
    ix0, ix1, iz0, iz1 = xs[1], xs[2], zs[1], zs[2]
    panel = _quad([(ix0, yp, iz0), (ix1, yp, iz0), (ix1, yp, iz1), (ix0, yp, iz1)])
    builder.add_planar([panel], (0, -1, 0), tag=DOOR_PANEL, u_axis=(1, 0, 0))
    recesses = [
        ([(ix0, yf, iz0), (ix0, yp, iz0), (ix0, yp, iz1), (ix0, yf, iz1)], (1, 0, 0)),
        ([(ix1, yf, iz0), (ix1, yp, iz0), (ix1, yp, iz1), (ix1, yf, iz1)], (-1, 0, 0)),
        ([(ix0, yf, iz0), (ix1, yf, iz0), (ix1, yp, iz0), (ix0, yp, iz0)], (0, 0, 1)),
        ([(ix0, yf, iz1), (ix1, yf, iz1), (ix1, yp, iz1), (ix0, yp, iz1)], (0, 0, -1)),
    ]
    for corners, normal in recesses:
        builder.add_planar([_quad(corners)], normal, tag=DOOR_RECESS)
    builder.add_box((x0, yf, z0), (x1, yb, z1), tag=DOOR_EDGE, skip=("-y", "+y"))
    back = _quad([(x0, yb, z0), (x1, yb, z0), (x1, yb, z1), (x0, yb, z1)])
    builder.add_planar([back], (0, 1, 0), tag=DOOR_BACK, u_axis=(1, 0, 0))
    return builder.build()


def build_handle(index: int):
    """Bar handle of door ``index``: an octagonal bar on two square posts."""
    x = handle_x(index)
    axis_y = FRONT_Y - HANDLE_STANDOFF
    angles = np.linspace(0.0, 2.0 * np.pi, HANDLE_SIDES + 1) + np.pi / HANDLE_SIDES
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    side = 2.0 * HANDLE_RADIUS * np.sin(np.pi / HANDLE_SIDES)
    positions = np.zeros((HANDLE_SIDES + 1, 2, 3))
    normals = np.zeros_like(positions)
    uvs = np.zeros((HANDLE_SIDES + 1, 2, 2))
    for end, z in enumerate(HANDLE_Z):
        positions[:, end, 0] = x + HANDLE_RADIUS * ring[:, 0]
        positions[:, end, 1] = axis_y + HANDLE_RADIUS * ring[:, 1]
        positions[:, end, 2] = z
        normals[:, end] = np.column_stack([ring, np.zeros(len(ring))])
        uvs[:, end] = np.column_stack([np.arange(len(ring)) * side, np.full(len(ring), z)])
    builder = MeshBuilder()
    builder.add_grid(positions, uvs, normals, tag=BAR)
    for end, normal in ((0, (0, 0, -1)), (1, (0, 0, 1))):
        builder.add_planar([positions[:-1, end]], normal, tag=CAP, u_axis=(1, 0, 0))
    for z in (HANDLE_Z[0] + 0.02, HANDLE_Z[1] - 0.02):
        lo = (x - POST / 2, axis_y, z - POST / 2)
        hi = (x + POST / 2, FRONT_Y, z + POST / 2)
        builder.add_box(lo, hi, tag=POST_SIDE, skip=("-y", "+y"))
    return builder.build()


def build_counter():
    builder = MeshBuilder()
    builder.add_box(*COUNTER, tag=COUNTER_SURFACE, skip=("+y",))
    return builder.build()


def build_carcass():
    """Cabinet box (front seen through the door gaps, ends, underside) and recessed plinth."""
    width = CABINETS * CABINET_WIDTH
    builder = MeshBuilder()
    builder.add_box((0, 0, PLINTH_HEIGHT), (width, DEPTH, CARCASS_TOP), tag=CARCASS,
                    skip=("+y", "+z", "-z"))  # fmt: skip
    # Only the strip of the underside above the recessed plinth is visible.
    builder.add_rect((0, 0, PLINTH_HEIGHT), (0, PLINTH_SETBACK, 0), (width, 0, 0), tag=CARCASS)
    builder.add_box((0, PLINTH_SETBACK, 0), (width, DEPTH, PLINTH_HEIGHT), tag=PLINTH,
                    skip=("+y", "+z", "-z"))  # fmt: skip
    return builder.build()


def _cabinet_centres() -> np.ndarray:
    return (np.arange(CABINETS) + 0.5) * CABINET_WIDTH


#: Heights above the floor where a body meets the row (m): knee and thigh on the door fronts,
#: the hips lean on the counter's front lip; toes reach the bottom rail and the plinth.
KNEE_Z = 0.48
KNEE_SPREAD = 0.13
TOE_SPREAD = 0.06
#: The working zone on the counter top: its centre from the front edge and its spread (m).
WORK_DEPTH = 0.17
WORK_SPREAD = 0.13


def _standing_x(story: str) -> float:
    """Where someone stands along the row: in front of the doors they use, by use."""
    uses = np.array(DOOR_USE[story])
    return float(np.sum(uses * _cabinet_centres()) / np.sum(uses))


def _row_zone(x: np.ndarray, story: str, spread: float) -> np.ndarray:
    """How much of the row's use reaches x: the doors' uses, softly spread along the row."""
    uses = np.array(DOOR_USE[story])
    return np.max(uses[None, :] * gauss(x[:, None], _cabinet_centres()[None, :], spread), axis=1)


def door_usage(samples, index: int, story: str) -> np.ndarray:
    """Hand and hip zones: hands round the handle and on the opening edge beside it, knees and
    thighs nudging the door shut near the opening side, toes on the bottom rail. All soft
    falloffs in 3D (no cut at a height, so no contour where a term ends)."""
    use = DOOR_USE[story][index]
    p, tags = samples.points, samples.tags
    x, z = p[:, 0], p[:, 2]
    opening, handle = opening_x(index), handle_x(index)
    inward = 1.0 if index % 2 else -1.0  # from the opening edge towards the hinge
    along = np.clip(z, *HANDLE_Z)
    handle_mid = 0.5 * (HANDLE_Z[0] + HANDLE_Z[1])
    # Fingers reach round the bar onto the door, most on the side towards the opening edge.
    to_handle = np.hypot((x - handle) * np.where((x - handle) * inward < 0, 0.8, 1.3), z - along)
    grip = gauss(to_handle, 0.0, 0.075)
    # The opening edge is pulled and pushed beside the handle, fading above and below it.
    edge = 0.8 * gauss(x, opening, 0.04) * gauss(z, handle_mid, 0.2)
    # Knee / thigh: a broad soft zone low on the front, towards the opening side.
    knee = 0.45 * gauss(z, KNEE_Z, KNEE_SPREAD) * gauss(x, opening + inward * 0.17, 0.2)
    # Toes: scuffs on the bottom rail, centred where someone stands in front of the door.
    toe = 0.5 * np.exp(-np.maximum(z - DOOR_Z[0], 0.0) / TOE_SPREAD)
    toe = toe * gauss(x, 0.5 * CABINET_WIDTH, 0.2)
    front = np.isin(tags, (DOOR_FRONT, DOOR_PANEL, DOOR_RECESS))
    strength = np.where(front, use * np.maximum.reduce([grip, edge, knee, toe]), 0.0)
    edges = tags == DOOR_EDGE
    opening_side = edges & (np.abs(x - opening) < 1e-6)
    strength[opening_side] = (0.9 * use * gauss(z, handle_mid, 0.18))[opening_side]
    bottom_side = edges & (np.abs(z - DOOR_Z[0]) < 1e-6)
    strength[bottom_side] = (use * toe)[bottom_side]
    back = tags == DOOR_BACK  # fingertips curl round the opening edge
    strength[back] = (0.3 * use * gauss(x, opening, 0.05) * gauss(z, handle_mid, 0.2))[back]
    breakup = 0.5 if story == "dailyUse" else 0.3
    seed = SEED + 10 * index + (0 if story == "dailyUse" else 5)
    return brush(strength, p, seed=seed, stroke_size=0.05, breakup=breakup,
                 stretch=np.array([1.0, 1.0, 0.6]))  # fmt: skip


def handle_usage(samples, index: int, story: str) -> np.ndarray:
    """The bar is gripped round its middle: palm on the outer side, fingers on the door side,
    its flanks less; the posts and caps are brushed by the hand's edge."""
    use = DOOR_USE[story][index]
    p, n, tags = samples.points, samples.normals, samples.tags
    middle = 0.5 * (HANDLE_Z[0] + HANDLE_Z[1])
    wrap = 0.7 + 0.3 * np.abs(n[:, 1])
    strength = np.where(tags == BAR, use * wrap * (0.45 + 0.55 * gauss(p[:, 2], middle, 0.06)), 0.0)
    ends = gauss(p[:, 2], middle, 0.09)
    strength = np.where(tags == CAP, 0.35 * use, strength)
    strength = np.where(tags == POST_SIDE, use * (0.2 + 0.2 * ends), strength)
    seed = SEED + 50 + 10 * index + (0 if story == "dailyUse" else 5)
    return brush(strength, p, seed=seed, stroke_size=0.02, breakup=0.3)


def counter_usage(samples, story: str) -> np.ndarray:
    """Hands and hips on the counter: the front lip and edge where one leans and grabs, and
    the working zone a hand's reach in front of where one stands; the back, by the wall,
    is barely touched. The lip underside where fingers reach under it."""
    p = samples.points
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    zone = _row_zone(x, story, 0.4)
    stand = np.max(DOOR_USE[story]) * gauss(x, _standing_x(story), 0.45)
    from_front = np.maximum(y - COUNTER[0][1], 0.0)
    on_top = z > COUNTER[1][2] - 1e-6
    underside = z < COUNTER[0][2] + 1e-6
    lip = np.abs(y - COUNTER[0][1]) < 1e-6
    edge_band = 0.85 * zone * gauss(from_front, 0.0, 0.05)
    work = 0.65 * np.maximum(zone, stand) * gauss(from_front, WORK_DEPTH, WORK_SPREAD)
    reach = 0.15 * stand * np.exp(-from_front / 0.3)  # the odd reach further back
    top = np.maximum.reduce([edge_band, work, reach])
    strength = np.where(on_top, top, 0.0)
    strength = np.where(lip, 0.9 * zone, strength)
    strength = np.where(underside, 0.35 * zone * np.exp(-from_front / 0.03), strength)
    return brush(strength, p, seed=SEED + 90 + (0 if story == "dailyUse" else 5),
                 stroke_size=0.07, breakup=0.45)  # fmt: skip


def carcass_usage(samples, story: str) -> np.ndarray:
    """Toe kicks on the plinth in front of the used doors, strongest at toe height; the box
    itself barely touched."""
    p, tags = samples.points, samples.tags
    zone = _row_zone(p[:, 0], story, 0.22)
    toe_height = gauss(p[:, 2], 0.04, 0.05)
    kick = np.where(tags == PLINTH, 0.8 * zone * (0.35 + 0.65 * toe_height), 0.0)
    visible_front = (tags == CARCASS) & (p[:, 1] < 1e-6)
    strength = np.where(visible_front, 0.15 * zone, kick)
    return brush(strength, p, seed=SEED + 95 + (0 if story == "dailyUse" else 5),
                 stroke_size=0.05, breakup=0.4)  # fmt: skip


def generate(out_dir: Path) -> None:
    """Write ``out_dir/kitchen/kitchen.usda`` and its usage maps (one per mesh per story)."""
    folder = out_dir / NAME
    maps = folder / "maps"
    maps.mkdir(parents=True, exist_ok=True)
    stories = tuple(DOOR_USE)
    stage = authoring.new_stage("Z", 1.0, "Kitchen")
    root = stage.GetDefaultPrim()
    paint = authoring.define_artist_material(stage, "/Kitchen/Looks/Paint", (0.78, 0.8, 0.76))
    metal = authoring.define_artist_material(
        stage, "/Kitchen/Looks/BrushedMetal", (0.6, 0.6, 0.62), roughness=0.35
    )
    authoring.apply_wear_root(
        root,
        {
            "underMaterial": "wood",
            "paintColor": (0.62, 0.66, 0.6),
            "minUsage": 0.0,
            "maxUsage": 1.0,
            "stairs": False,
            "patternScale": 0.15,
            "seed": SEED,
            "defaultStory": "dailyUse",
        },
        {story: {} for story in stories},
    )

    def add_mesh(path: str, mesh, base: str, usage, material) -> None:
        # Story maps only, no wear:usageMap: exercises the per-story override path, and the
        # flattened (non-indexed) st layout.
        prim = authoring.define_mesh(stage, path, mesh, indexed_st=False)
        authoring.bind_material(prim, material)
        authoring.apply_stories(
            prim, {s: {"usageMap": authoring.map_asset(f"{base}_{s}")} for s in stories}
        )
        paint_mesh_maps(
            mesh,
            MAP_RESOLUTION,
            {maps / f"{base}_{s}.png": (lambda smp, s=s: usage(smp, s), 8) for s in stories},
        )

    add_mesh("/Kitchen/Carcass", build_carcass(), "carcass", carcass_usage, paint)
    add_mesh("/Kitchen/Counter", build_counter(), "counter", counter_usage, paint)
    door = build_door()
    for index in range(CABINETS):
        cabinet = authoring.define_xform(
            stage, f"/Kitchen/Cabinet_{index + 1}", translate=(index * CABINET_WIDTH, 0.0, 0.0)
        )
        path = cabinet.GetPath()

        def door_map(smp, story, i=index):
            return door_usage(smp, i, story)

        def handle_map(smp, story, i=index):
            return handle_usage(smp, i, story)

        add_mesh(f"{path}/Door", door, f"door_{index + 1}", door_map, paint)
        add_mesh(f"{path}/Handle", build_handle(index), f"handle_{index + 1}", handle_map, metal)
    authoring.save(stage, folder / f"{NAME}.usda")
