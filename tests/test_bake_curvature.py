"""Curvature: analytic values on spheres, sign on edges, independence of the triangulation."""

from __future__ import annotations

import meshes
import numpy as np

from usdwear.bake import BakeSettings, bake_mesh


def _bake(geometry, radius, resolution=48):
    return bake_mesh(
        geometry,
        settings=BakeSettings(resolution=resolution, ao_rays=1, curvature_radius=radius),
    )


def test_sphere_is_uniformly_convex_with_the_documented_scale():
    # mean curvature of a sphere is 1/R; the map stores tanh(radius * H)
    for sphere_radius, rings in ((1.0, 24), (2.5, 12)):
        sphere = meshes.uv_sphere(sphere_radius, rings=rings, segments=2 * rings)
        radius = 0.3
        maps = _bake(sphere, radius)
        values = maps.curvature[maps.coverage]
        np.testing.assert_allclose(values, np.tanh(radius / sphere_radius), atol=0.02)


def test_sphere_curvature_does_not_depend_on_mesh_resolution():
    coarse = _bake(meshes.uv_sphere(1.0, rings=10, segments=20), 0.4)
    fine = _bake(meshes.uv_sphere(1.0, rings=40, segments=80), 0.4)
    assert (
        abs(coarse.curvature[coarse.coverage].mean() - fine.curvature[fine.coverage].mean()) < 0.02
    )


def test_bowl_is_concave():
    radius, bowl_radius = 0.25, 1.0
    maps = _bake(meshes.bowl(bowl_radius), radius)
    values = maps.curvature[maps.coverage]
    np.testing.assert_allclose(values, -np.tanh(radius / bowl_radius), atol=0.03)


def test_retriangulated_flat_quad_has_zero_curvature():
    for seed in range(3):
        quad = meshes.retriangulated_quad(interior_points=150, seed=seed)
        maps = _bake(quad, 0.1, resolution=32)
        assert np.abs(maps.curvature).max() < 1e-6
    assert np.abs(_bake(meshes.plane(), 0.1, resolution=32).curvature).max() < 1e-6


def _edge_distance(position):
    """Distance (k,) of points on the unit cube's surface to its nearest edge."""
    distance_to_faces = np.minimum(position, 1.0 - position)  # (k, 3), one is ~0
    return np.sort(distance_to_faces, axis=1)[:, 1]


def test_box_edges_are_convex_and_inner_corners_concave():
    radius = 0.1
    for inside_out, sign in ((False, 1.0), (True, -1.0)):
        box = meshes.box(subdivisions=3, inside_out=inside_out)
        maps = _bake(box, radius, resolution=64)
        position = maps.position[maps.coverage]
        values = maps.curvature[maps.coverage]
        edge = _edge_distance(position)
        assert (sign * values[edge < 0.25 * radius] > 0.3).all()
        # well beyond the radius (plus the blending of nearby cloud points) faces are flat
        assert np.abs(values[edge > 1.5 * radius]).max() < 1e-6


def test_subdividing_the_box_does_not_change_its_curvature():
    radius = 0.1
    coarse = _bake(meshes.box(subdivisions=1), radius, resolution=64)
    fine = _bake(meshes.box(subdivisions=6), radius, resolution=64)
    np.testing.assert_array_equal(coarse.coverage, fine.coverage)
    difference = np.abs(coarse.curvature - fine.curvature)[coarse.coverage]
    assert difference.mean() < 0.03


def test_collapsed_surface_has_zero_curvature():
    from usdwear.bake import surface_curvature

    corners = np.zeros((4, 3, 3))
    normals = np.tile([0.0, 0.0, 1.0], (4, 3, 1))
    points = np.zeros((5, 3))
    values = surface_curvature(corners, normals, points, np.tile([0.0, 0, 1], (5, 1)), radius=1.0)
    np.testing.assert_array_equal(values, 0.0)
