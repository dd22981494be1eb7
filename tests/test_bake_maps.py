"""Surface maps (normal, up-facing, position, texel size) and invariances of the whole bake."""

from __future__ import annotations

import meshes
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from usdwear.bake import BakedMaps, BakeSettings, bake_mesh
from usdwear.errors import SettingError


def _settings(**kwargs):
    values = dict(resolution=32, ao_rays=64, curvature_radius=0.15, ao_distance=0.5)
    values.update(kwargs)
    return BakeSettings(**values)


def test_every_map_has_the_contract_shape_and_dtype():
    maps = bake_mesh(meshes.box(subdivisions=2), settings=_settings(resolution=16))
    n = 16
    expected = {
        "coverage": ((n, n), np.bool_),
        "triangle": ((n, n), np.int32),
        "barycentric": ((n, n, 2), np.float32),
        "ao": ((n, n), np.float32),
        "curvature": ((n, n), np.float32),
        "world_normal": ((n, n, 3), np.float32),
        "up_facing": ((n, n), np.float32),
        "position": ((n, n, 3), np.float32),
        "texel_size": ((n, n), np.float32),
    }
    assert set(expected) == set(BakedMaps.ARRAY_FIELDS)
    for name, (shape, dtype) in expected.items():
        array = getattr(maps, name)
        assert array.shape == shape and array.dtype == dtype, name
    sampled = maps.triangle >= 0
    np.testing.assert_allclose(np.linalg.norm(maps.world_normal[sampled], axis=1), 1, atol=1e-5)
    assert ((maps.ao >= 0) & (maps.ao <= 1)).all()
    assert ((maps.curvature >= -1) & (maps.curvature <= 1)).all()


def test_up_facing_follows_the_stage_up_axis():
    # a plane facing +Z in a Y-up stage is a wall; one facing +Y is a floor
    wall = bake_mesh(meshes.plane(up_axis=(0, 1, 0)), settings=_settings())
    assert np.abs(wall.up_facing[wall.coverage]).max() < 1e-6
    to_y_up = Rotation.from_euler("x", -90, degrees=True).as_matrix()
    floor_geometry = meshes.transformed(meshes.plane(up_axis=(0, 0, 1)), to_y_up)
    np.testing.assert_allclose(floor_geometry.up_axis, (0, 1, 0), atol=1e-12)
    floor = bake_mesh(floor_geometry, settings=_settings())
    np.testing.assert_allclose(floor.up_facing[floor.coverage], 1.0, atol=1e-6)
    normals = floor.world_normal[floor.coverage]
    np.testing.assert_allclose(normals, np.broadcast_to([0, 1, 0], normals.shape), atol=1e-6)


def test_position_and_texel_size_are_in_metres():
    # a 200 cm plane (metersPerUnit 0.01) mapped onto the full 0-1 tile
    n = 32
    maps = bake_mesh(meshes.plane(200.0, meters_per_unit=0.01), settings=_settings(resolution=n))
    covered = maps.coverage
    np.testing.assert_allclose(maps.texel_size[covered], 2.0 / n, rtol=1e-5)
    position = maps.position[covered]
    assert np.abs(position[:, :2]).max() <= 1.0 and np.abs(position[:, :2]).max() > 0.9
    # texel (r, c) centre u = (c + .5) / N maps to x = (u - .5) * 2 m; row 0 is the top (y max)
    c = np.arange(n)
    np.testing.assert_allclose(maps.position[0, :, 0], ((c + 0.5) / n - 0.5) * 2.0, atol=1e-5)
    np.testing.assert_allclose(maps.position[0, :, 1], (1 - 0.5 / n - 0.5) * 2.0, atol=1e-5)


def test_texel_size_follows_uv_stretch():
    # the same plane with UVs squeezed into a quarter of the tile: texels cover 2x the length
    geometry = meshes.plane(1.0, uv_inset=0.25)
    maps = bake_mesh(geometry, settings=_settings(resolution=32))
    np.testing.assert_allclose(maps.texel_size[maps.coverage], 2.0 / 32, rtol=1e-5)


def _room():
    return meshes.box(
        (1.0, 1.4, 0.8), subdivisions=2, inside_out=True, faces=("bottom", "left", "front", "back")
    )


def _compare_scalar_maps(reference, other):
    np.testing.assert_array_equal(reference.coverage, other.coverage)
    np.testing.assert_array_equal(reference.triangle, other.triangle)
    np.testing.assert_allclose(reference.barycentric, other.barycentric, atol=1e-6)
    np.testing.assert_allclose(reference.position, other.position, atol=1e-5)
    np.testing.assert_allclose(reference.texel_size, other.texel_size, rtol=1e-5)
    np.testing.assert_allclose(reference.up_facing, other.up_facing, atol=1e-5)
    np.testing.assert_allclose(reference.curvature, other.curvature, atol=1e-4)
    # AO is a Monte-Carlo estimate: ray frames turn with the surface, so texels see other
    # noise; the expectation is the same
    sampled = reference.triangle >= 0
    difference = reference.ao[sampled] - other.ao[sampled]
    assert abs(difference.mean()) < 0.01
    assert np.abs(difference).mean() < 0.04


def test_rigid_motion_and_unit_change_do_not_change_the_maps():
    settings = _settings(ao_distance=0.5, curvature_radius=0.15)
    reference = bake_mesh(_room(), settings=settings)
    rotation = Rotation.from_euler("xyz", [30, -50, 110], degrees=True).as_matrix()
    scale = 100.0  # centimetres: same metres, 100x the stage units
    moved = meshes.translated(meshes.transformed(_room(), rotation, scale=scale), (250, -40, 3))
    scaled_settings = _settings(ao_distance=0.5 * scale, curvature_radius=0.15 * scale)
    other = bake_mesh(moved, settings=scaled_settings)
    _compare_scalar_maps(reference, other)
    sampled = reference.triangle >= 0
    np.testing.assert_allclose(
        reference.world_normal[sampled] @ rotation.T, other.world_normal[sampled], atol=1e-5
    )
    assert other.meters_per_unit == pytest.approx(reference.meters_per_unit / scale)


def test_automatic_distances_scale_with_the_units():
    settings = BakeSettings(resolution=24, ao_rays=16)
    reference = bake_mesh(_room(), settings=settings)
    other = bake_mesh(meshes.transformed(_room(), np.eye(3), scale=100.0), settings=settings)
    _compare_scalar_maps(reference, other)


@pytest.mark.parametrize(
    "field, value",
    [
        ("resolution", 0),
        ("ao_rays", 0),
        ("ao_distance", -1.0),
        ("curvature_radius", 0.0),
        ("dilation", -2),
    ],
)
def test_settings_out_of_range_are_named(field, value):
    with pytest.raises(SettingError) as error:
        bake_mesh(meshes.plane(), settings=_settings(**{field: value}))
    assert error.value.value == value


def test_bake_and_key_report_missing_uvs_by_code():
    import dataclasses

    from usdwear.cache import bake_key
    from usdwear.errors import GeometryError

    geometry = dataclasses.replace(meshes.plane(), uvs=None)
    for call in (lambda: bake_mesh(geometry, settings=_settings()), lambda: bake_key(geometry)):
        with pytest.raises(GeometryError) as error:
            call()
        assert error.value.code == "WearMissingUVs"
