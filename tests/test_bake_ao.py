"""Ambient occlusion: analytic configurations, stage awareness, determinism."""

from __future__ import annotations

import meshes
import numpy as np

from usdwear.bake import BakeSettings, bake_mesh
from usdwear.bake.ao import ambient_occlusion
from usdwear.raytrace import RayScene

UP = np.array([0.0, 0.0, 1.0])


def _settings(**kwargs):
    # a curvature radius large against these small meshes keeps the curvature cloud small
    return BakeSettings(curvature_radius=0.25, **kwargs)


def _wall_scene(half_size: float = 100.0):
    """A huge wall in the plane x = 0 (both sides occlude), from z = 0 upward."""
    points = np.array(
        [
            [0, -half_size, 0],
            [0, half_size, 0],
            [0, half_size, half_size],
            [0, -half_size, half_size],
        ],
        dtype=np.float64,
    )
    return RayScene([(points, np.array([[0, 1, 2], [0, 2, 3]]))])


def test_open_plane_is_fully_open():
    maps = bake_mesh(meshes.plane(subdivisions=3), settings=_settings(resolution=32, ao_rays=16))
    assert (maps.ao == 1.0).all()


def test_floor_point_near_an_infinite_wall_matches_the_projected_disc_area():
    # Cosine-weighted directions are uniform on the unit disc under projection (Malley).
    # A floor point at distance d from a wall, with rays of length D, is blocked exactly when
    # the horizontal component toward the wall exceeds a = d / D: a disc segment of area
    # acos(a) - a sqrt(1 - a^2). AO = 1 - segment / pi.
    reach = 1.0
    distances = np.array([0.001, 0.1, 0.3, 0.5, 0.8, 1.2])
    origins = np.column_stack([distances, np.zeros_like(distances), np.zeros_like(distances)])
    normals = np.tile(UP, (len(distances), 1))
    ao = ambient_occlusion(
        origins, normals, _wall_scene(), rays=4096, max_distance=reach, offset=1e-6, rng=3
    )
    a = np.minimum(distances / reach, 1.0)
    expected = 1.0 - (np.arccos(a) - a * np.sqrt(1.0 - a * a)) / np.pi
    np.testing.assert_allclose(ao, expected, atol=0.01)


def test_inside_a_closed_box_nothing_is_open():
    room = meshes.box((2.0, 3.0, 1.5), subdivisions=2, inside_out=True)
    maps = bake_mesh(room, settings=_settings(resolution=32, ao_rays=16, ao_distance=100.0))
    assert (maps.ao[maps.triangle >= 0] == 0.0).all()


def test_box_corner_is_darker_than_the_open_face():
    # a room without ceiling: the floor centre sees the open sky through the top; corners don't
    room = meshes.box(
        subdivisions=4, inside_out=True, faces=("bottom", "front", "back", "left", "right")
    )
    maps = bake_mesh(room, settings=_settings(resolution=64, ao_rays=64, ao_distance=0.35))
    floor = maps.coverage & (maps.world_normal[..., 2] > 0.99)
    position = maps.position[floor]
    ao = maps.ao[floor]
    corner = (np.minimum(position[:, 0], 1 - position[:, 0]) < 0.08) & (
        np.minimum(position[:, 1], 1 - position[:, 1]) < 0.08
    )
    centre = np.linalg.norm(position[:, :2] - 0.5, axis=1) < 0.1
    # the floor centre is farther than ao_distance from every wall: fully open
    assert (ao[centre] == 1.0).all()
    assert ao[corner].max() < 0.75


def test_a_close_neighbour_darkens_only_where_it_is_close():
    floor = meshes.plane(2.0, subdivisions=4, prim_path="/Floor")
    settings = _settings(resolution=32, ao_rays=32, ao_distance=0.4)
    alone = bake_mesh(floor, settings=settings)
    # a 0.4-wide cube standing on the floor near the +x edge
    crate = meshes.translated(meshes.box((0.4, 0.4, 0.4), prim_path="/Crate"), (0.5, -0.2, 0.0))
    shared = bake_mesh(floor, occluders=[crate], settings=settings)
    assert (alone.ao == 1.0).all()
    x = shared.position[..., 0]
    y = shared.position[..., 1]
    gap = np.hypot(
        np.maximum.reduce([0.5 - x, x - 0.9, np.zeros_like(x)]),
        np.maximum.reduce([-0.2 - y, y - 0.2, np.zeros_like(y)]),
    )
    near = shared.coverage & (gap > 0) & (gap < 0.1)
    far = shared.coverage & (gap > 0.4 + 0.05)
    assert near.any() and far.any()
    assert (shared.ao[near] < 0.95).all()
    assert (shared.ao[far] == 1.0).all()
    # bake_alone ignores the neighbour
    lonely = bake_mesh(
        floor,
        occluders=[crate],
        settings=_settings(resolution=32, ao_rays=32, ao_distance=0.4, bake_alone=True),
    )
    assert (lonely.ao == 1.0).all()


def test_same_seed_same_maps_other_seed_other_noise():
    room = meshes.box(inside_out=True, faces=("bottom", "left", "front"))
    settings = _settings(resolution=32, ao_rays=16, ao_distance=0.5)
    first = bake_mesh(room, settings=settings)
    again = bake_mesh(room, settings=settings)
    other = bake_mesh(room, settings=_settings(resolution=32, ao_rays=16, ao_distance=0.5, seed=7))
    for name in first.ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    assert (first.ao != other.ao).any()
    np.testing.assert_allclose(first.ao.mean(), other.ao.mean(), atol=0.02)


def test_a_smooth_shaded_convex_mesh_does_not_occlude_itself():
    # coarse facets with smooth normals: rays around the shading normal would dip under the
    # facet; mirrored above it, a convex mesh alone stays fully open
    sphere = meshes.uv_sphere(1.0, rings=6, segments=12)
    maps = bake_mesh(sphere, settings=_settings(resolution=32, ao_rays=64, ao_distance=5.0))
    assert (maps.ao == 1.0).all()


def test_shared_normal_shortcut_gives_the_same_rays(monkeypatch):
    from usdwear.bake import ao as ao_module

    rng = np.random.default_rng(5)
    count = 2000
    origins = np.column_stack(
        [rng.uniform(0.01, 1.5, count), rng.uniform(-1, 1, count), np.zeros(count)]
    )
    normals = np.tile(UP, (count, 1))
    kwargs = dict(rays=16, max_distance=1.0, offset=1e-6, rng=11)
    shared = ambient_occlusion(origins, normals, _wall_scene(), **kwargs)
    monkeypatch.setattr(ao_module, "MIN_SHARED_POINTS", count + 1)
    per_point = ambient_occlusion(origins, normals, _wall_scene(), **kwargs)
    np.testing.assert_array_equal(shared, per_point)
    assert 0 < shared.mean() < 1
