"""Test cube (thesis figure 3.1): a block with four steps and a rim around the top.

Flat faces, steps as a repeating form and a small molding rim whose inner corner is a
crevice where dirt collects. Z-up, metres. Steps climb along +x; the block is 1 m wide in y.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import authoring
from .meshbuild import MeshBuilder
from .paint import brush, paint_mesh_maps

NAME = "test_cube"
#: size of the painted usage maps (resampled to each mesh's resolution, which
#: wear:texelDensity derives: the stage authors no wear:resolution)
MAP_RESOLUTION = 512
SEED = 31
RISERS = 4
RISE = 0.2  # m
GOING = 0.12  # m
WIDTH = 1.0  # m, along y
DEPTH = 1.0  # m, along x
RIM_WIDTH = 0.05  # m
RIM_HEIGHT = 0.05  # m

TREAD, RISER, SIDE, BACK, BOTTOM, TOP, RIM_TOP, RIM_WALL = range(8)


def build_mesh():
    """The stepped block as one welded mesh."""
    top = RISERS * RISE
    rim_top = top + RIM_HEIGHT
    front = (RISERS - 1) * GOING  # x of the last riser, the front of the top platform
    builder = MeshBuilder()
    builder.add_rect((0, 0, 0), (0, WIDTH, 0), (DEPTH, 0, 0), tag=BOTTOM)
    builder.add_rect((DEPTH, 0, 0), (0, WIDTH, 0), (0, 0, rim_top), tag=BACK)
    for k in range(RISERS):
        height = RISE if k < RISERS - 1 else RISE + RIM_HEIGHT
        builder.add_rect((k * GOING, WIDTH, k * RISE), (0, -WIDTH, 0), (0, 0, height), tag=RISER)
        if k < RISERS - 1:
            builder.add_rect(
                (k * GOING, 0, (k + 1) * RISE), (GOING, 0, 0), (0, WIDTH, 0), tag=TREAD
            )
    profile = [(0.0, 0.0), (DEPTH, 0.0), (DEPTH, rim_top), (front, rim_top)]
    for k in range(RISERS - 1, 0, -1):
        profile += [(k * GOING, k * RISE), ((k - 1) * GOING, k * RISE)]
    profile = np.array(profile)
    for y, normal in ((0.0, (0, -1, 0)), (WIDTH, (0, 1, 0))):
        side = np.column_stack([profile[:, 0], np.full(len(profile), y), profile[:, 1]])
        builder.add_planar([side], normal, tag=SIDE, u_axis=(1, 0, 0))
    xs = [front, front + RIM_WIDTH, DEPTH - RIM_WIDTH, DEPTH]
    ys = [0.0, RIM_WIDTH, WIDTH - RIM_WIDTH, WIDTH]
    ring = [
        [(xs[i], ys[j], rim_top), (xs[i + 1], ys[j], rim_top),
         (xs[i + 1], ys[j + 1], rim_top), (xs[i], ys[j + 1], rim_top)]
        for i in range(3) for j in range(3) if (i, j) != (1, 1)
    ]  # fmt: skip
    builder.add_planar(ring, (0, 0, 1), tag=RIM_TOP, u_axis=(1, 0, 0))
    inner_x = xs[2] - xs[1]
    inner_y = ys[2] - ys[1]
    builder.add_rect((xs[1], ys[1], top), (inner_x, 0, 0), (0, inner_y, 0), tag=TOP)
    up = (0, 0, RIM_HEIGHT)
    builder.add_rect((xs[1], ys[1], top), (0, inner_y, 0), up, tag=RIM_WALL)  # faces +x
    builder.add_rect((xs[2], ys[2], top), (0, -inner_y, 0), up, tag=RIM_WALL)  # faces -x
    builder.add_rect((xs[2], ys[1], top), (-inner_x, 0, 0), up, tag=RIM_WALL)  # faces +y
    builder.add_rect((xs[1], ys[2], top), (inner_x, 0, 0), up, tag=RIM_WALL)  # faces -y
    return builder.build()


def typical_usage(samples) -> np.ndarray:
    """Walked steps (thesis fig. 3.5a/b): a lane up the middle, nosings and the rim crossing."""
    p, tags = samples.points, samples.tags
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    lane = np.exp(-(((y - 0.5 * WIDTH) / (0.2 * WIDTH)) ** 2))
    step = np.floor(x / GOING + 1e-9)
    nosing = np.exp(-(((x - step * GOING) / 0.025) ** 2))
    strength = np.zeros(len(p))
    tread = tags == TREAD
    strength[tread] = (lane * (0.6 + 0.4 * nosing))[tread]
    riser = tags == RISER
    riser_base = np.round(x / GOING) * RISE
    strength[riser] = (0.55 * lane * np.exp(-(z - riser_base) / 0.05))[riser]
    front = (RISERS - 1) * GOING
    top = tags == TOP
    strength[top] = (lane * np.clip(1.0 - 0.8 * (x - front) / (DEPTH - front), 0, 1))[top]
    rim = tags == RIM_TOP
    crossing = np.exp(-(((x - front - 0.5 * RIM_WIDTH) / 0.05) ** 2))
    strength[rim] = np.maximum(0.9 * lane * crossing, 0.15)[rim]
    wall = tags == RIM_WALL
    strength[wall] = (0.4 * lane * np.exp(-(((x - front) / 0.1) ** 2)))[wall]
    return brush(strength, p, seed=SEED, stroke_size=0.06, breakup=0.45)


def generate(out_dir: Path) -> None:
    """Write ``out_dir/test_cube/test_cube.usda`` and its usage map."""
    folder = out_dir / NAME
    mesh = build_mesh()
    (folder / "maps").mkdir(parents=True, exist_ok=True)
    paint_mesh_maps(mesh, MAP_RESOLUTION, {folder / "maps/test_cube_used.png": (typical_usage, 8)})

    stage = authoring.new_stage("Z", 1.0, "TestCube")
    root = stage.GetDefaultPrim()
    prim = authoring.define_mesh(stage, "/TestCube/Block", mesh, indexed_st=True)
    material = authoring.define_artist_material(stage, "/TestCube/Looks/GreyPaint", (0.5, 0.5, 0.5))
    authoring.bind_material(prim, material)
    authoring.apply_wear_root(
        root,
        {
            "underMaterial": "cement",
            "paintColor": (0.55, 0.56, 0.52),
            "usageMap": authoring.map_asset("test_cube_used"),
            "minUsage": 0.05,
            "maxUsage": 0.95,
            "stairs": True,
            "patternScale": 0.2,
            "seed": SEED,
            "defaultStory": "used",
        },
        {"used": {"usageScale": 1.0}},
    )
    authoring.save(stage, folder / f"{NAME}.usda")
