"""usdwear.files.textures: usage maps read, textures written (colour, data, normals), atomic."""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from usdwear.errors import SettingError, TextureError, UsageMapError
from usdwear.files import textures
from usdwear.files.textures import (
    decode_srgb,
    encode_srgb,
    image_info,
    read_image,
    read_usage_map,
    reader_settings,
    write_texture,
)

U8 = 255
U16 = 65535


def write_fixture(path: Path, stored: np.ndarray, pixel_type: str, channel_names=None) -> Path:
    """Write ``stored`` (H, W, C) with plain OIIO (independent of the code under test)."""
    stored = np.ascontiguousarray(stored)
    height, width, channels = stored.shape
    spec = oiio.ImageSpec(width, height, channels, pixel_type)
    if channel_names:
        spec.channelnames = channel_names
        spec.alpha_channel = channel_names.index("A") if "A" in channel_names else -1
    spec.attribute("oiio:UnassociatedAlpha", 1)
    image_output = oiio.ImageOutput.create(str(path))
    assert image_output.open(str(path), spec), image_output.geterror()
    assert image_output.write_image(stored), image_output.geterror()
    assert image_output.close()
    return path


def png_chunks(path: Path) -> list[str]:
    """Chunk types of a PNG file, in order."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, offset = [], 8
    while offset < len(data):
        (length,) = struct.unpack(">I", data[offset : offset + 4])
        chunks.append(data[offset + 4 : offset + 8].decode("ascii"))
        offset += 12 + length
    return chunks


def srgb_curve(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding, written out."""
    linear = np.asarray(linear, dtype=np.float64)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1 / 2.4) - 0.055)


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if textures.TEMP_MARKER in p.name)


# ------------------------------------------------------------------------------ usage maps


def test_grey_gradient_round_trips_exactly(tmp_path):
    codes = np.arange(256, dtype=np.uint8).reshape(16, 16, 1)
    path = write_fixture(tmp_path / "ramp.png", codes, "uint8")
    usage = read_usage_map(path, resolution=16)
    assert usage.dtype == np.float32 and usage.shape == (16, 16)
    np.testing.assert_allclose(usage, codes[:, :, 0] / U8, rtol=0, atol=1e-7)


def test_usage_is_data_whatever_the_tag(tmp_path):
    # an sRGB-tagged PNG of code 128 is usage 128/255, not its linear decode (~0.216)
    path = write_fixture(tmp_path / "grey.png", np.full((4, 4, 1), 128, np.uint8), "uint8")
    assert image_info(path).color_space == textures.SRGB_REC709
    np.testing.assert_allclose(read_usage_map(path, resolution=4), 128 / U8, atol=1e-7)


def test_rgba_with_zero_alpha_keeps_its_colour(tmp_path):
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[..., :3] = (200, 100, 50)  # alpha 0 everywhere: premultiplying would give black
    path = write_fixture(tmp_path / "rgba.png", rgba, "uint8", ("R", "G", "B", "A"))
    expected = np.dot(np.array([200, 100, 50]) / U8, [0.2126, 0.7152, 0.0722])
    np.testing.assert_allclose(read_usage_map(path, resolution=2), expected, atol=1e-6)
    np.testing.assert_allclose(read_image(path)[..., :3], rgba[..., :3] / U8, atol=1e-7)


def test_grey_alpha_uses_grey_only(tmp_path):
    grey_alpha = np.zeros((2, 2, 2), np.uint16)
    grey_alpha[..., 0] = 30000
    grey_alpha[..., 1] = (0, U16)  # alpha varies, usage must not
    path = write_fixture(tmp_path / "ya.png", grey_alpha, "uint16", ("Y", "A"))
    np.testing.assert_allclose(read_usage_map(path, resolution=2), 30000 / U16, atol=1e-7)


def test_rgb_luminance_weights_each_primary(tmp_path):
    rgb = np.zeros((1, 3, 3), np.float32)
    rgb[0, 0, 0] = rgb[0, 1, 1] = rgb[0, 2, 2] = 1.0
    path = write_fixture(tmp_path / "primaries.exr", rgb, "float")
    usage = read_usage_map(path, resolution=3)  # 3x1 -> 3x3: every row is the same
    np.testing.assert_allclose(usage[1], [0.2126, 0.7152, 0.0722], atol=1e-6)


def test_16_bit_keeps_more_than_256_levels(tmp_path):
    codes = (np.arange(1024, dtype=np.uint32) * 64).astype(np.uint16).reshape(32, 32, 1)
    path = write_fixture(tmp_path / "deep.png", codes, "uint16")
    usage = read_usage_map(path, resolution=32)
    assert np.unique(usage).size == 1024
    np.testing.assert_allclose(usage, codes[:, :, 0] / U16, atol=1e-7)


@pytest.mark.parametrize("shape, resolution", [((97, 61), 32), ((5, 7), 40), ((50, 9), 16)])
def test_resampling_keeps_mean_and_range(tmp_path, shape, resolution):
    values = np.random.default_rng(7).random(shape, dtype=np.float32)
    path = write_fixture(tmp_path / "noise.exr", values[:, :, None], "float")
    usage = read_usage_map(path, resolution=resolution)
    assert usage.shape == (resolution, resolution)
    assert abs(float(usage.mean()) - float(values.mean())) < 0.02
    # a non-negative filter never leaves the input's range
    assert values.min() - 1e-6 <= usage.min() and usage.max() <= values.max() + 1e-6


def test_resampling_a_constant_gives_the_constant(tmp_path):
    path = write_fixture(tmp_path / "flat.png", np.full((33, 21, 1), 77, np.uint8), "uint8")
    for resolution in (8, 64):
        np.testing.assert_allclose(read_usage_map(path, resolution=resolution), 77 / U8, atol=1e-6)


def test_two_pixel_pattern_keeps_its_orientation(tmp_path):
    top_white = np.array([[[1.0]], [[0.0]]], np.float32)  # 1 wide, 2 high: row 0 = top
    usage = read_usage_map(write_fixture(tmp_path / "tb.exr", top_white, "float"), resolution=4)
    # bilinear from 2 rows to 4: texel centres at source rows -0.25, 0.25, 0.75, 1.25 (clamped)
    np.testing.assert_allclose(usage, np.repeat([[1.0], [0.75], [0.25], [0.0]], 4, 1), atol=1e-6)

    top_half = np.zeros((40, 40, 1), np.float32)
    top_half[:20] = 1.0
    usage = read_usage_map(write_fixture(tmp_path / "half.exr", top_half, "float"), resolution=8)
    # shrinking 5x: the tent (2 output texels wide) mixes only the two rows at the border
    np.testing.assert_allclose(usage[:3], 1.0, atol=1e-6)
    np.testing.assert_allclose(usage[5:], 0.0, atol=1e-6)
    assert 1.0 > usage[3, 0] > 0.5 > usage[4, 0] > 0.0

    left_white = np.array([[[1.0], [0.0]]], np.float32)  # 2 wide, 1 high
    usage = read_usage_map(write_fixture(tmp_path / "lr.exr", left_white, "float"), resolution=4)
    np.testing.assert_allclose(usage, np.repeat([[1.0, 0.75, 0.25, 0.0]], 4, 0), atol=1e-6)


def test_float_values_outside_unit_range_are_clamped_with_a_warning(tmp_path, caplog):
    values = np.array([[[-0.5], [0.25], [3.0]]], np.float32)
    path = write_fixture(tmp_path / "hdr.exr", values, "half")
    with caplog.at_level(logging.WARNING, logger="usdwear.files.textures"):
        usage = read_usage_map(path, resolution=3, prim_path="/A", attribute="wear:usageMap")
    np.testing.assert_allclose(usage[0], [0.0, 0.25, 1.0], atol=1e-6)
    assert "clamped" in caplog.text and "/A" in caplog.text


@pytest.mark.parametrize("content", [None, b"", b"not an image at all", "truncated"])
def test_missing_or_broken_file_names_prim_attribute_and_path(tmp_path, content):
    path = tmp_path / "usage.png"
    if content == "truncated":
        write_texture(path, np.random.default_rng(3).random((64, 64)), kind="data")
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(UsageMapError) as raised:
        read_usage_map(path, resolution=8, prim_path="/Garage/Stairs", attribute="wear:usageMap")
    message = str(raised.value)
    assert str(path) in message and "</Garage/Stairs>" in message and "wear:usageMap" in message
    assert "\n" not in message


def test_non_finite_values_are_an_error(tmp_path):
    values = np.array([[[0.5], [np.nan]], [[np.inf], [0.0]]], np.float32)
    path = write_fixture(tmp_path / "nan.exr", values, "float")
    with pytest.raises(UsageMapError, match="2 NaN or infinite"):
        read_usage_map(path, resolution=2)


@pytest.mark.parametrize("resolution", [0, -4, 2.5, True])
def test_resolution_must_be_a_positive_integer(tmp_path, resolution):
    path = write_fixture(tmp_path / "u.png", np.zeros((2, 2, 1), np.uint8), "uint8")
    with pytest.raises(SettingError, match="wear:resolution"):
        read_usage_map(path, resolution=resolution)


# ------------------------------------------------------------------------------ header


@pytest.mark.parametrize(
    "name, pixel_type, channels",
    [("a.png", "uint8", 1), ("b.png", "uint16", 4), ("c.exr", "half", 3), ("d.tif", "float", 2)],
)
def test_image_info_reports_the_header(tmp_path, name, pixel_type, channels):
    names = {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}[channels]
    stored = np.zeros((3, 5, channels), np.float32)
    path = write_fixture(tmp_path / name, stored, pixel_type, names)
    info = image_info(path)
    assert (info.width, info.height, info.channels, info.format) == (5, 3, channels, pixel_type)
    assert info.alpha_channel == (channels - 1 if channels in (2, 4) else -1)


def test_image_info_of_a_missing_file_is_a_texture_error(tmp_path):
    with pytest.raises(TextureError, match="nope.png"):
        image_info(tmp_path / "nope.png")


# ------------------------------------------------------------------------------ colour


def test_srgb_encoding_is_the_standard_curve():
    linear = np.linspace(0.0, 1.0, 1001, dtype=np.float32)
    # OCIO's toe slope is 12.9232 (the two pieces meet exactly) where IEC rounds it to 12.92:
    # below 1e-5 apart in the toe, float precision above it
    toe = linear <= 0.0031308  # the linear segment
    np.testing.assert_allclose(encode_srgb(linear), srgb_curve(linear), atol=1e-5)
    np.testing.assert_allclose(encode_srgb(linear[~toe]), srgb_curve(linear[~toe]), atol=2e-6)
    np.testing.assert_allclose(decode_srgb(encode_srgb(linear)), linear, atol=2e-6)
    rgb = np.random.default_rng(1).random((4, 5, 3), dtype=np.float32)
    assert encode_srgb(rgb).shape == (4, 5, 3)
    # per channel: encoding an RGB array equals encoding each channel alone
    np.testing.assert_allclose(encode_srgb(rgb)[..., 1], encode_srgb(rgb[..., 1]), atol=1e-7)


def test_colour_write_of_linear_half_is_srgb_code_188(tmp_path):
    path = write_texture(tmp_path / "base.png", np.full((4, 4, 3), 0.5, np.float32))
    stored = read_image(path)
    assert np.all(np.rint(stored * U8) == 188)  # 255 * 0.7354 = 187.5 -> 188
    # decoding the stored code gives 0.5 back within half an 8-bit step of the curve
    step = 0.5 / U8 / (float(srgb_curve(0.5 + 1e-4) - srgb_curve(0.5)) / 1e-4)
    np.testing.assert_allclose(decode_srgb(stored), 0.5, atol=step)
    assert image_info(path).color_space == textures.SRGB_REC709
    assert "sRGB" in png_chunks(path)
    assert reader_settings("color", 8).source_color_space == "sRGB"


def test_colour_alpha_is_not_encoded_nor_premultiplied(tmp_path):
    rgba = np.zeros((2, 2, 4), np.float32)
    rgba[..., :3] = 0.5
    rgba[..., 3] = [[0.0, 0.25], [0.5, 1.0]]
    stored = read_image(write_texture(tmp_path / "rgba.png", rgba, bit_depth=16))
    np.testing.assert_allclose(stored[..., :3], srgb_curve(0.5), atol=0.5 / U16 + 2e-6)
    np.testing.assert_allclose(stored[..., 3], rgba[..., 3], atol=0.5 / U16)


def test_colour_exr_stays_linear(tmp_path):
    linear = np.random.default_rng(2).random((3, 4, 3), dtype=np.float32) * 4.0
    path = write_texture(tmp_path / "base.exr", linear, bit_depth="float")
    np.testing.assert_array_equal(read_image(path), linear)
    assert image_info(path).color_space == textures.LINEAR_REC709
    assert reader_settings("color", "float").source_color_space == "raw"


# ------------------------------------------------------------------------------ data, normals


@pytest.mark.parametrize("bit_depth, tolerance", [(8, 0.5 / U8), (16, 0.5 / U16), ("float", 0.0)])
def test_data_is_written_raw(tmp_path, bit_depth, tolerance):
    values = np.random.default_rng(4).random((8, 6), dtype=np.float32)
    suffix = ".exr" if bit_depth == "float" else ".png"
    path = write_texture(tmp_path / f"rough{suffix}", values, kind="data", bit_depth=bit_depth)
    stored = read_image(path)
    assert stored.shape == (8, 6, 1)
    np.testing.assert_allclose(stored[..., 0], values, rtol=0, atol=tolerance + 1e-7)
    if suffix == ".png":
        assert not {"sRGB", "gAMA", "iCCP", "cHRM"} & set(png_chunks(path))
    assert reader_settings("data", bit_depth).source_color_space == "raw"


def test_integer_writes_clamp_and_round_to_nearest_code(tmp_path):
    values = np.array([[-1.0, 0.0, 0.4 / U8, 0.6 / U8, 1.0, 7.0]], np.float32)
    stored = read_image(write_texture(tmp_path / "q.png", values, kind="data"))
    np.testing.assert_array_equal(np.rint(stored[0, :, 0] * U8), [0, 0, 0, 1, 255, 255])


def test_half_exr_data_within_half_precision(tmp_path):
    values = np.random.default_rng(5).random((5, 5), dtype=np.float32)
    stored = read_image(write_texture(tmp_path / "h.exr", values, kind="data", bit_depth="half"))
    np.testing.assert_allclose(stored[..., 0], values, rtol=2**-11, atol=0)
    with pytest.raises(TextureError, match="half"):
        write_texture(tmp_path / "big.exr", np.full((2, 2), 1e6), kind="data", bit_depth="half")


def unit_normals(shape) -> np.ndarray:
    vectors = np.random.default_rng(6).normal(size=(*shape, 3)).astype(np.float32)
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


@pytest.mark.parametrize("bit_depth, tolerance", [(8, 1.0 / U8), (16, 1.0 / U16)])
def test_normal_png_round_trips_through_reader_scale_and_bias(tmp_path, bit_depth, tolerance):
    normals = unit_normals((6, 7))
    path = write_texture(tmp_path / "n.png", normals, kind="normal", bit_depth=bit_depth)
    settings = reader_settings("normal", bit_depth)
    decoded = read_image(path) * settings.scale[0] + settings.bias[0]
    np.testing.assert_allclose(decoded, normals, atol=tolerance + 1e-6)
    assert (settings.scale, settings.bias) == ((2, 2, 2, 1), (-1, -1, -1, 0))


@pytest.mark.parametrize("bit_depth, tolerance", [("float", 1e-7), ("half", 2.0**-11)])
def test_normal_exr_stores_the_same_encoding_as_png(tmp_path, bit_depth, tolerance):
    # Blender 4.5's importer ignores UsdUVTexture scale/bias: EXR normals store n * 0.5 + 0.5
    # like PNG and are decoded by the same scale 2 / bias -1
    normals = unit_normals((4, 4))
    before = normals.copy()
    path = write_texture(tmp_path / "n.exr", normals, kind="normal", bit_depth=bit_depth)
    np.testing.assert_array_equal(normals, before)  # the caller's array is not encoded in place
    stored = read_image(path)
    assert stored.min() >= 0.0 and stored.max() <= 1.0
    np.testing.assert_allclose(stored, normals * 0.5 + 0.5, atol=tolerance / 2)
    settings = reader_settings("normal", bit_depth)
    assert settings == reader_settings("normal", 16)
    assert (settings.scale, settings.bias) == ((2, 2, 2, 1), (-1, -1, -1, 0))
    np.testing.assert_allclose(stored * 2.0 - 1.0, normals, atol=tolerance)


# ------------------------------------------------------------------------------ contract


@pytest.mark.parametrize("bit_depth, suffix", [(8, ".png"), (16, ".png"), ("half", ".exr")])
def test_writes_are_deterministic_and_carry_no_timestamps(tmp_path, bit_depth, suffix):
    pixels = np.random.default_rng(8).random((16, 16, 3), dtype=np.float32)
    first = write_texture(tmp_path / f"a{suffix}", pixels, bit_depth=bit_depth).read_bytes()
    second = write_texture(tmp_path / f"b{suffix}", pixels, bit_depth=bit_depth).read_bytes()
    assert first == second
    if suffix == ".png":
        assert not {"tIME", "tEXt", "zTXt", "iTXt"} & set(png_chunks(tmp_path / "a.png"))
    else:
        assert b"capDate" not in first and b"DateTime" not in first


@pytest.mark.parametrize("kind", ["color", "data", "normal"])
@pytest.mark.parametrize("bit_depth, suffix", [(8, ".png"), (16, ".png"), ("half", ".exr")])
def test_encoding_in_row_blocks_gives_the_same_bytes(
    tmp_path, monkeypatch, kind, bit_depth, suffix
):
    pixels = np.random.default_rng(3).random((37, 16, 3), dtype=np.float32) * 1.2 - 0.1
    if kind == "normal":
        pixels /= np.linalg.norm(pixels, axis=-1, keepdims=True)
    whole = write_texture(tmp_path / f"whole{suffix}", pixels, kind=kind, bit_depth=bit_depth)
    monkeypatch.setattr(textures, "ENCODE_BLOCK_TEXELS", 16 * 5)  # 5 rows, a ragged last block
    blocks = write_texture(tmp_path / f"blocks{suffix}", pixels, kind=kind, bit_depth=bit_depth)
    assert whole.read_bytes() == blocks.read_bytes()


def test_nan_in_a_later_row_block_still_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(textures, "ENCODE_BLOCK_TEXELS", 8)
    pixels = np.full((8, 8, 3), 0.5, np.float32)
    pixels[7, 7] = np.inf
    with pytest.raises(TextureError, match="3 NaN or infinite"):
        write_texture(tmp_path / "a.png", pixels)
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize(
    "name, bit_depth", [("a.exr", 8), ("a.png", "half"), ("a.tif", 16), ("a", "float")]
)
def test_extension_must_match_bit_depth(tmp_path, name, bit_depth):
    with pytest.raises(TextureError, match="rename"):
        write_texture(tmp_path / name, np.zeros((2, 2)), bit_depth=bit_depth)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "options",
    [{"kind": "albedo"}, {"bit_depth": 12}, {"bit_depth": True}],
)
def test_unknown_kind_or_bit_depth_lists_the_choices(tmp_path, options):
    with pytest.raises(TextureError, match="must be one of"):
        write_texture(tmp_path / "a.png", np.zeros((2, 2)), **options)


def test_bad_shapes_are_rejected(tmp_path):
    for pixels in (np.zeros((2, 2, 5)), np.zeros(4), np.zeros((0, 3))):
        with pytest.raises(TextureError, match="shape"):
            write_texture(tmp_path / "a.png", pixels, kind="data")
    with pytest.raises(TextureError, match="normal"):
        write_texture(tmp_path / "n.png", np.zeros((2, 2, 4)), kind="normal")


@pytest.fixture
def older_texture(tmp_path) -> tuple[Path, bytes]:
    path = write_texture(tmp_path / "base.png", np.full((8, 8, 3), 0.25, np.float32))
    return path, path.read_bytes()


def test_nan_pixels_fail_and_leave_the_older_file(tmp_path, older_texture):
    path, before = older_texture
    pixels = np.full((8, 8, 3), 0.75, np.float32)
    pixels[3, 4, 1] = np.nan
    with pytest.raises(TextureError, match="NaN"):
        write_texture(path, pixels)
    assert path.read_bytes() == before and leftovers(tmp_path) == []


def test_failure_mid_write_leaves_no_partial_file(tmp_path, older_texture, monkeypatch):
    path, before = older_texture
    real_write = textures._write_file

    def write_half_then_die(target, stored, spec):
        real_write(target, stored, spec)
        data = target.read_bytes()
        target.write_bytes(data[: len(data) // 2])  # what a killed writer leaves behind
        raise OSError("disk full")

    monkeypatch.setattr(textures, "_write_file", write_half_then_die)
    with pytest.raises(TextureError, match="disk full"):
        write_texture(path, np.full((8, 8, 3), 0.75, np.float32))
    assert path.read_bytes() == before and leftovers(tmp_path) == []

    new = tmp_path / "new.png"
    with pytest.raises(TextureError):
        write_texture(new, np.zeros((8, 8, 3), np.float32))
    assert not new.exists() and leftovers(tmp_path) == []


def test_failed_rename_removes_the_temp_file(tmp_path, older_texture, monkeypatch):
    path, before = older_texture

    def refuse(source, destination):
        raise PermissionError(f"cannot replace {destination}")

    monkeypatch.setattr(textures.os, "replace", refuse)
    with pytest.raises(TextureError, match="cannot replace"):
        write_texture(path, np.full((8, 8, 3), 0.75, np.float32))
    assert path.read_bytes() == before and leftovers(tmp_path) == []


def test_write_replaces_an_older_file_and_returns_its_path(older_texture):
    path, before = older_texture
    assert write_texture(path, np.full((8, 8, 3), 0.75, np.float32)) == path
    assert path.read_bytes() != before
    np.testing.assert_allclose(read_image(path), srgb_curve(0.75), atol=0.5 / U8 + 2e-6)


def test_temp_file_shares_folder_and_extension(tmp_path):
    temp = textures._temp_path(tmp_path / "base.png")
    assert temp.parent == tmp_path and temp.suffix == ".png" and temp.name.startswith(".base")


def test_remove_temp_files_removes_only_what_a_killed_write_left(tmp_path):
    stale = textures._temp_path(tmp_path / "base.exr")
    stale.write_bytes(b"half an exr")
    keep = [tmp_path / "base.png", tmp_path / ".notes.tmp-draft.png", tmp_path / "x.tmp-1-2.png"]
    for path in keep:
        path.write_bytes(b"mine")
    assert textures.remove_temp_files(tmp_path) == [stale]
    assert not stale.exists() and all(path.exists() for path in keep)


@pytest.mark.parametrize("name", ["u.png", "u.tif", "u.jpg", "u.exr"])
def test_usage_map_formats_are_accepted(tmp_path, name):
    pixel_type = "half" if name.endswith(".exr") else "uint8"
    stored = np.full((8, 8, 3), 0.6, np.float32)
    path = write_fixture(tmp_path / name, stored, pixel_type)
    # 0.6 is 8-bit code 153 exactly and within 1e-4 in half; JPEG is lossy, a flat colour nearly
    tolerance = 2 / U8 if name.endswith(".jpg") else 1e-4
    np.testing.assert_allclose(read_usage_map(path, resolution=8), 0.6, atol=tolerance)


def test_a_png_that_is_not_whole_fails_its_chunk_checksums(tmp_path):
    """What check_written asks of a PNG just written (image_check.png_problem): a whole file
    passes; cut short anywhere, zero-filled from anywhere, a flipped byte or bytes after IEND
    fail, as a full decode fails them; a wrong shape is named."""
    from usdwear.files.image_check import decode_problem, png_problem

    rng = np.random.default_rng(5)
    path = write_texture(
        tmp_path / "n.png", rng.random((96, 64, 3), dtype=np.float32), bit_depth=16
    )
    whole = path.read_bytes()
    assert png_problem(path, (96, 64, 3)) is None and decode_problem(path, (96, 64, 3)) is None
    assert "holds 64x96x3, not 96x64x3" == png_problem(path, (64, 96, 3))
    broken = tmp_path / "broken.png"
    for cut in (0, 7, 20, 40, len(whole) // 2, len(whole) - 13, len(whole) - 1):
        for damaged in (whole[:cut], whole[:cut] + bytes(len(whole) - cut)):
            broken.write_bytes(damaged)
            assert png_problem(broken) is not None, cut
    flipped = bytearray(whole)
    flipped[len(whole) // 2] ^= 0x10
    broken.write_bytes(bytes(flipped))
    assert "fails its CRC-32" in png_problem(broken)
    broken.write_bytes(whole + b"\0")
    assert png_problem(broken) == "bytes after its IEND chunk"
