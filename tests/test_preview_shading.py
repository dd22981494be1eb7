"""Pure kernels of the preview: texture sampling, network evaluation, rays, tangents."""

from __future__ import annotations

import math

import numpy as np
import pytest

from usdwear.files.textures import encode_srgb
from usdwear.preview.camera import look_at, pixel_offsets, primary_rays, stage_axes
from usdwear.preview.render import (
    Lighting,
    cosine_directions,
    environment_radiance,
    irradiance_table,
    triangle_tangents,
)
from usdwear.preview.shading import (
    SurfaceNetwork,
    TextureInput,
    decoded_image,
    evaluate_surface,
    sample_bilinear,
)


def _image():
    """4 x 4 image whose value is 10 * row + column (row 0 = top)."""
    rows, cols = np.mgrid[0:4, 0:4]
    return (10 * rows + cols).astype(np.float32)[..., None]


def test_bilinear_st_origin_is_the_lower_left_texel():
    image = _image()
    centres = np.array([[0.125, 0.125], [0.875, 0.875], [0.125, 0.875], [0.875, 0.125]])
    values = sample_bilinear(image, centres, wrap_s="clamp", wrap_t="clamp")[:, 0]
    # (s, t) = lower-left -> row 3, col 0; upper-right -> row 0, col 3
    np.testing.assert_array_equal(values, [30, 3, 0, 33])


def test_bilinear_is_linear_between_texel_centres():
    image = _image()
    s = np.linspace(0.125, 0.875, 13)
    st = np.stack([s, np.full_like(s, 0.875)], axis=1)
    values = sample_bilinear(image, st, wrap_s="clamp", wrap_t="clamp")[:, 0]
    np.testing.assert_allclose(values, (s - 0.125) * 4, atol=1e-5)


def test_wrap_modes():
    image = _image()
    outside = np.array([[1.125, 0.875], [-0.125, 0.875]])
    repeat = sample_bilinear(image, outside, wrap_s="repeat", wrap_t="clamp")[:, 0]
    np.testing.assert_allclose(repeat, [0, 3])
    clamp = sample_bilinear(image, outside, wrap_s="clamp", wrap_t="clamp")[:, 0]
    np.testing.assert_allclose(clamp, [3, 0])
    mirror = sample_bilinear(image, outside, wrap_s="mirror", wrap_t="clamp")[:, 0]
    np.testing.assert_allclose(mirror, [3, 0])
    black = sample_bilinear(image + 1, np.array([[1.5, 0.5], [0.5, -0.5]]), wrap_s="black",
                            wrap_t="black")[:, 0]  # fmt: skip
    np.testing.assert_array_equal(black, [0, 0])


def test_srgb_textures_decode_to_linear_and_grey_broadcasts():
    linear = np.array([0.0, 0.2, 0.5, 1.0], np.float32)
    stored = encode_srgb(linear)
    pixels = np.stack([stored, stored, stored, np.full(4, 0.5, np.float32)], axis=1)[None]
    decoded = decoded_image(pixels, "sRGB", True)
    np.testing.assert_allclose(decoded[0, :, :3], np.repeat(linear[:, None], 3, 1), atol=1e-5)
    np.testing.assert_array_equal(decoded[0, :, 3], 0.5)  # alpha is never decoded
    raw = decoded_image(stored[None, :, None], "raw", True)
    np.testing.assert_array_equal(raw[0, :, 0], stored)
    np.testing.assert_array_equal(raw[0, :, 1], stored)
    np.testing.assert_array_equal(raw[0, :, 3], 1.0)
    auto_float = decoded_image(stored[None, :, None], "auto", False)
    np.testing.assert_array_equal(auto_float[0, :, 0], stored)


def _texture(output="rgb", **overrides):
    values = dict(
        shader_path="/M/T", path="tex", output=output, source_color_space="raw",
        scale=np.ones(4, np.float32), bias=np.zeros(4, np.float32),
        fallback=np.array([0.1, 0.2, 0.3, 1.0], np.float32), wrap_s="clamp", wrap_t="clamp",
        varname="st", st_constant=np.zeros(2, np.float32),
    )  # fmt: skip
    values.update(overrides)
    return TextureInput(**values)


def test_evaluate_surface_constants_textures_scale_bias_and_fallback():
    image = np.zeros((2, 2, 4), np.float32)
    image[..., 0] = 0.25
    image[..., 1] = 0.75
    image[..., 3] = 1.0
    normal = _texture(scale=np.array([2, 2, 2, 1], np.float32),
                      bias=np.array([-1, -1, -1, 0], np.float32))  # fmt: skip
    network = SurfaceNetwork("/M", {
        "diffuseColor": _texture(),
        "roughness": _texture("g"),
        "metallic": np.array([0.3], np.float32),
        "normal": normal,
        "occlusion": _texture("r", path=""),  # unresolved: its fallback
    })  # fmt: skip
    st = np.full((5, 2), 0.5)
    sample = evaluate_surface(network, st, 5, {("tex", "raw"): image})
    np.testing.assert_allclose(sample.diffuse_color, [[0.25, 0.75, 0.0]] * 5)
    np.testing.assert_allclose(sample.roughness, 0.75)
    np.testing.assert_allclose(sample.metallic, 0.3)
    np.testing.assert_allclose(sample.normal, [[-0.5, 0.5, -1.0]] * 5)
    np.testing.assert_allclose(sample.occlusion, 0.1)
    defaults = evaluate_surface(SurfaceNetwork("/M", {}), None, 2, {})
    np.testing.assert_allclose(defaults.diffuse_color, 0.18)
    np.testing.assert_allclose(defaults.roughness, 0.5)
    np.testing.assert_allclose(defaults.occlusion, 1.0)
    assert defaults.normal is None


def test_triangle_tangents_follow_s_and_flip_for_mirrored_uvs():
    corners = np.array([[[0, 0, 0], [2, 0, 0], [0, 0, -3]]], float)  # normal +Y
    uvs = np.array([[[0, 0], [1, 0], [0, 1]]], float)
    tangent, handedness = triangle_tangents(corners, uvs)
    np.testing.assert_allclose(tangent, [[1, 0, 0]], atol=1e-12)
    assert handedness[0] == 1.0
    mirrored = uvs.copy()
    mirrored[..., 0] = 1 - mirrored[..., 0]
    tangent, handedness = triangle_tangents(corners, mirrored)
    np.testing.assert_allclose(tangent, [[-1, 0, 0]], atol=1e-12)
    assert handedness[0] == -1.0
    degenerate = np.zeros((1, 3, 2))
    tangent, _ = triangle_tangents(corners, degenerate)
    np.testing.assert_array_equal(tangent, 0.0)


@pytest.mark.parametrize("samples", [1, 4, 9, 16])
def test_cosine_directions_are_unit_in_the_hemisphere_with_cosine_mean(samples):
    rng = np.random.default_rng(0)
    normal = rng.normal(size=(4000, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    directions = cosine_directions(normal, samples, rng)
    assert directions.shape == (4000, samples, 3)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=2), 1.0, atol=1e-5)
    cosine = np.einsum("ksc,kc->ks", directions, normal)
    assert cosine.min() >= -1e-6
    # E[cos] under a cosine-weighted density is 2/3
    assert abs(cosine.mean() - 2 / 3) < 0.01


def test_environment_is_a_gradient_around_up():
    lighting = Lighting(up=np.array([0.0, 0.0, 1.0]))
    up, down = environment_radiance(np.array([[0, 0, 1.0], [0, 0, -1.0]], np.float32), lighting)
    np.testing.assert_allclose(up, lighting.sky_zenith, atol=1e-6)
    np.testing.assert_allclose(down, lighting.ground, atol=1e-6)
    horizon = environment_radiance(np.array([[1.0, 0, 0]], np.float32), lighting)[0]
    np.testing.assert_allclose(horizon, lighting.sky_horizon, atol=1e-6)


def test_pixel_offsets_are_stratified_on_both_axes():
    offsets = pixel_offsets(8, 50, np.random.default_rng(1))
    assert offsets.shape == (50, 8, 2)
    for axis in (0, 1):
        strata = np.sort(np.floor(offsets[:, :, axis] * 8), axis=1)
        np.testing.assert_array_equal(strata, np.tile(np.arange(8), (50, 1)))
    np.testing.assert_array_equal(pixel_offsets(1, 3, np.random.default_rng(1)), 0.5)


def test_primary_rays_pass_through_the_window():
    camera = look_at([0, 0, 5], [0, 0, 0], [0, 1, 0], vertical_fov_degrees=90, aspect=2.0)
    offsets = np.full((4 * 2, 1, 2), 0.5)
    origins, directions = primary_rays(camera, 4, 2, range(0, 2), offsets)
    np.testing.assert_allclose(origins, np.broadcast_to([0, 0, 5], (8, 3)))
    # top-left pixel centre: x = -2 + 0.5 * 4/4... on the plane at distance 1
    hits = directions / -directions[:, 2:3]
    np.testing.assert_allclose(hits[0, :2], [-1.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(hits[-1, :2], [1.5, -0.5], atol=1e-6)
    assert np.all(directions[:, 2] < 0)


def test_stage_axes_are_right_handed_for_y_and_z_up():
    for up, front in (((0, 1, 0), (0, 0, 1)), ((0, 0, 1), (0, -1, 0))):
        found_front, right = stage_axes(np.array(up, float))
        np.testing.assert_allclose(found_front, front, atol=1e-12)
        np.testing.assert_allclose(np.cross(right, up), front, atol=1e-12)
    assert math.isclose(np.linalg.norm(stage_axes(np.array([1.0, 0, 0]))[1]), 1.0)


def test_irradiance_table_matches_per_point_sampling_and_the_furnace():
    lighting = Lighting(up=np.array([0.0, 1.0, 0.0]))
    table = irradiance_table(lighting)
    rng = np.random.default_rng(5)
    for height in (-1.0, -0.3, 0.0, 0.5, 1.0):
        normal = np.array([[math.sqrt(1 - height**2), height, 0.0]])
        sampled = environment_radiance(cosine_directions(normal, 4096, rng), lighting).mean(1)
        index = (height + 1) / 2 * (len(table) - 1)
        np.testing.assert_allclose(table[int(round(index))], sampled[0], atol=0.01)
    # straight up sees only sky, straight down only ground
    assert np.all(table[-1] > table[0])
    np.testing.assert_allclose(irradiance_table(Lighting.uniform(0.7)), 0.7, atol=1e-6)
