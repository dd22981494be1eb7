"""Test sphere (thesis figure 3.2): a sphere carved with latitude grooves, crevices and ridges.

Y-up, metres. The surface is one of revolution about y: a profile of arcs (constant radius)
and radial walls (the sharp sides of grooves and ridges). Every profile segment is a band of
its own; each band is unrolled with an equal-area map (u = (phi - phi_mid) * rho, v = arc
length) and cut into longitude sectors so it fits; the two polar caps use a Lambert azimuthal
equal-area chart. Texel density is therefore uniform over the whole sphere.

Story ``random`` (thesis figure 3.5c: random usage), painted as a 16-bit map.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import authoring
from .meshbuild import EXPECTED_FILL, MAX_CHART_SIDE, MeshBuilder
from .paint import brush, gauss, paint_mesh_maps

NAME = "test_sphere"
#: size of the painted usage maps (resampled to each mesh's resolution, which
#: wear:texelDensity derives: the stage authors no wear:resolution)
MAP_RESOLUTION = 512
SEED = 23
RADIUS = 0.5  # m
SEGMENTS = 40  # around the axis
ROW_ANGLE = np.radians(6.0)  # profile step on arcs
#: Carved features: (start, end) polar angle from the south pole in degrees, radius change (m).
FEATURES = (
    (24.0, 25.5, -0.015),  # crevice
    (40.0, 44.0, -0.025),  # groove
    (68.0, 72.0, -0.025),
    (86.0, 94.0, 0.02),  # equatorial ridge
    (108.0, 112.0, -0.025),
    (136.0, 140.0, -0.025),
    (154.5, 156.0, -0.015),
)
BLOBS = 14  # random usage spots

ARC, GROOVE_FLOOR, RIDGE_TOP, WALL = range(4)


def _profile():
    """Profile segments ``(kind, theta0, theta1, r0, r1, tag)``, south pole first.

    Arcs keep the radius (r0 == r1), walls keep the polar angle (theta0 == theta1).
    """
    segments, theta, radius = [], 0.0, RADIUS
    for start, end, change in FEATURES:
        a, b = np.radians(start), np.radians(end)
        inner = RADIUS + change
        segments.append(("arc", theta, a, RADIUS, RADIUS, ARC))
        segments.append(("wall", a, a, RADIUS, inner, WALL))
        segments.append(("arc", a, b, inner, inner, GROOVE_FLOOR if change < 0 else RIDGE_TOP))
        segments.append(("wall", b, b, inner, RADIUS, WALL))
        theta, radius = b, RADIUS
    segments.append(("arc", theta, np.pi, radius, radius, ARC))
    return segments


def _point(r, theta, phi):
    """Position on the surface of revolution; theta = 0 is the south pole (y = -r)."""
    s = np.sin(theta)
    return np.stack([r * s * np.cos(phi), -r * np.cos(theta), r * s * np.sin(phi)], axis=-1)


def build_mesh():
    """The carved sphere as one mesh of quads (triangles at the poles)."""
    phis = np.linspace(0.0, 2.0 * np.pi, SEGMENTS + 1)
    segments = _profile()
    expected_scale = np.sqrt(EXPECTED_FILL / (4 * np.pi * RADIUS**2))
    builder = MeshBuilder()
    for index, (kind, t0, t1, r0, r1, tag) in enumerate(segments):
        rows = 1 if kind == "wall" else max(1, int(np.ceil((t1 - t0) / ROW_ANGLE)))
        fraction = np.linspace(0.0, 1.0, rows + 1)
        thetas = t0 + (t1 - t0) * fraction
        radii = r0 + (r1 - r0) * fraction
        grid_theta, grid_phi = np.meshgrid(thetas, phis, indexing="ij")
        grid_r = np.broadcast_to(radii[:, None], grid_theta.shape)
        positions = _point(grid_r, grid_theta, grid_phi)
        if kind == "arc":
            normals = _point(np.ones_like(grid_r), grid_theta, grid_phi)
            arc_length = r0 * (grid_theta - t0)
        else:
            step_in = r1 < r0
            tangent = np.stack(
                [np.cos(grid_theta) * np.cos(grid_phi), np.sin(grid_theta),
                 np.cos(grid_theta) * np.sin(grid_phi)], axis=-1
            )  # fmt: skip
            normals = tangent if step_in else -tangent
            arc_length = np.abs(grid_r - r0)
        rho = grid_r * np.sin(grid_theta)
        polar_cap = index in (0, len(segments) - 1)
        if polar_cap:
            # Lambert azimuthal equal-area about the pole: radius 2 r sin(angle / 2).
            from_pole = grid_theta if index == 0 else np.pi - grid_theta
            chart_radius = 2.0 * r0 * np.sin(from_pole / 2.0)
            uvs = np.stack([chart_radius * np.cos(grid_phi), chart_radius * np.sin(grid_phi)], -1)
            builder.add_grid(positions, uvs, normals, tag=tag)
            continue
        circumference = 2.0 * np.pi * float(rho.max())
        sectors = int(np.ceil(circumference * expected_scale / MAX_CHART_SIDE))
        while SEGMENTS % sectors:
            sectors += 1
        width = SEGMENTS // sectors
        for sector in range(sectors):
            cols = slice(sector * width, (sector + 1) * width + 1)
            phi_mid = 0.5 * (phis[cols][0] + phis[cols][-1])
            uvs = np.stack([(grid_phi[:, cols] - phi_mid) * rho[:, cols], arc_length[:, cols]], -1)
            builder.add_grid(positions[:, cols], uvs, normals[:, cols], tag=tag)
    return builder.build()


def random_usage(samples) -> np.ndarray:
    """Random spots of use (thesis fig. 3.5c); crevice walls and floors are hard to reach."""
    rng = np.random.default_rng(SEED)
    directions = rng.normal(size=(BLOBS, 3))
    centres = RADIUS * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    sizes = rng.uniform(0.06, 0.18, BLOBS)
    weights = rng.uniform(0.5, 1.0, BLOBS)
    p, tags = samples.points, samples.tags
    distance = np.linalg.norm(p[:, None, :] - centres[None, :, :], axis=2)
    strength = np.max(weights * gauss(distance, 0.0, sizes), axis=1)
    reach = np.select([tags == WALL, tags == GROOVE_FLOOR, tags == RIDGE_TOP], [0.4, 0.3, 1.3], 1.0)
    return brush(strength * reach, p, seed=SEED, stroke_size=0.05, breakup=0.5)


def generate(out_dir: Path) -> None:
    """Write ``out_dir/test_sphere/test_sphere.usda`` and its 16-bit usage map."""
    folder = out_dir / NAME
    (folder / "maps").mkdir(parents=True, exist_ok=True)
    mesh = build_mesh()
    maps = {folder / "maps/test_sphere_random.png": (random_usage, 16)}
    paint_mesh_maps(mesh, MAP_RESOLUTION, maps)
    stage = authoring.new_stage("Y", 1.0, "TestSphere")
    root = stage.GetDefaultPrim()
    prim = authoring.define_mesh(stage, "/TestSphere/Sphere", mesh, indexed_st=True)
    material = authoring.define_artist_material(stage, "/TestSphere/Looks/Grey", (0.5, 0.5, 0.5))
    authoring.bind_material(prim, material)
    authoring.apply_wear_root(
        root,
        {
            "underMaterial": "wood",
            "paintColor": (0.55, 0.12, 0.1),
            "minUsage": 0.1,
            "maxUsage": 0.9,
            "stairs": False,
            "patternScale": 0.1,
            "seed": SEED,
            "defaultStory": "random",
        },
        {"random": {"usageMap": authoring.map_asset("test_sphere_random")}},
    )
    authoring.save(stage, folder / f"{NAME}.usda")
