"""Kitchen cabinets (thesis figure 3.4): a row of four base cabinets, painted wood.

Z-up, metres. x runs along the row, the fronts face -y, z is up. Each ``Cabinet_<i>`` Xform
holds its shaker ``Door`` (frame, recessed panel) and bar ``Handle``; the ``Carcass`` (box and
recessed plinth) and the ``Counter`` span the row. The doors that get used most "say a lot
about what is inside" (thesis 3.1.1): stories ``dailyUse`` (two doors and their handles used
a lot) and ``rarelyUsed``, each with its own painted map per mesh.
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


def door_usage(samples, index: int, story: str) -> np.ndarray:
    """Hands around the handle and along the opening edge, knees and feet low down."""
    use = DOOR_USE[story][index]
    p, tags = samples.points, samples.tags
    x, z = p[:, 0], p[:, 2]
    along = np.clip(z, *HANDLE_Z)
    to_handle = np.hypot(x - handle_x(index), z - along)
    grip = gauss(to_handle, 0.0, 0.09)
    edge = gauss(x, opening_x(index), 0.035) * (z > 0.5 * (DOOR_Z[0] + DOOR_Z[1]))
    kick = 0.35 * np.exp(-(z - DOOR_Z[0]) / 0.08) * gauss(x, 0.5 * CABINET_WIDTH, 0.2)
    front = np.isin(tags, (DOOR_FRONT, DOOR_PANEL, DOOR_RECESS))
    strength = np.where(front, use * np.maximum(np.maximum(grip, 0.7 * edge), kick), 0.0)
    opening_side = (tags == DOOR_EDGE) & (np.abs(x - opening_x(index)) < 1e-6)
    strength[opening_side] = (0.9 * use * gauss(z, along, 0.15))[opening_side]
    back = tags == DOOR_BACK
    strength[back] = (0.2 * use * gauss(x, opening_x(index), 0.08))[back]
    breakup = 0.55 if story == "dailyUse" else 0.3
    seed = SEED + 10 * index + (0 if story == "dailyUse" else 5)
    return brush(strength, p, seed=seed, stroke_size=0.05, breakup=breakup,
                 stretch=np.array([1.0, 1.0, 0.4]))  # fmt: skip


def handle_usage(samples, index: int, story: str) -> np.ndarray:
    """The bar is gripped in the middle and on its outer side; posts and caps less."""
    use = DOOR_USE[story][index]
    p, n, tags = samples.points, samples.normals, samples.tags
    middle = 0.5 * (HANDLE_Z[0] + HANDLE_Z[1])
    outer = 0.65 + 0.35 * np.clip(-n[:, 1], 0.0, 1.0)
    strength = np.where(tags == BAR, use * outer * (0.5 + 0.5 * gauss(p[:, 2], middle, 0.05)), 0.0)
    strength = np.where(tags == CAP, 0.5 * use, strength)
    strength = np.where(tags == POST_SIDE, 0.3 * use, strength)
    seed = SEED + 50 + 10 * index + (0 if story == "dailyUse" else 5)
    return brush(strength, p, seed=seed, stroke_size=0.02, breakup=0.3)


def counter_usage(samples, story: str) -> np.ndarray:
    """Work zone at the front of the top in front of the used doors; the front lip worn most."""
    uses = np.array(DOOR_USE[story])
    p = samples.points
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    zone = np.max(uses[None, :] * gauss(x[:, None], _cabinet_centres()[None, :], 0.35), axis=1)
    from_front = np.maximum(y - COUNTER[0][1], 0.0)
    on_top = z > COUNTER[1][2] - 1e-6
    underside = z < COUNTER[0][2] + 1e-6
    depth_falloff = np.where(on_top, np.exp(-from_front / 0.22), np.exp(-from_front / 0.02))
    strength = zone * depth_falloff * np.where(underside, 0.3, 1.0)
    return brush(strength, p, seed=SEED + 90 + (0 if story == "dailyUse" else 5),
                 stroke_size=0.07, breakup=0.5)  # fmt: skip


def carcass_usage(samples, story: str) -> np.ndarray:
    """Toe kicks on the plinth in front of the used doors; the box itself barely touched."""
    uses = np.array(DOOR_USE[story])
    p, tags = samples.points, samples.tags
    zone = np.max(uses[None, :] * gauss(p[:, 0:1], _cabinet_centres()[None, :], 0.22), axis=1)
    kick = np.where(tags == PLINTH, 0.8 * zone * (1.0 - 0.5 * p[:, 2] / PLINTH_HEIGHT), 0.0)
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
