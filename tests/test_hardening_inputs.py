"""Hardened inputs: a bad file, path or number in the source is one named error (prim,
attribute, value, what to do), never a traceback, a hang or a silently substituted file; the
source is never modified."""

from __future__ import annotations

import contextlib
import hashlib
import os
import random
import re
import struct
import threading
import zlib
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom
from stages import write_floor_and_block, write_usage_map

from usdwear.cli import main
from usdwear.errors import (
    GeometryError,
    StageError,
    TextureError,
    UnresolvedDependencyError,
    UsageMapError,
)
from usdwear.files import textures
from usdwear.schema import settings
from usdwear.usd.geometry import GEOMETRY_CODES, extract_mesh
from usdwear.usd.geometry_codes import MAX_WORLD_COORDINATE
from usdwear.usd.stage_io import open_stage, require_resolved_dependencies, unresolved_dependencies
from usdwear.validate import RULES, validate_file

QUAD = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]


@contextlib.contextmanager
def fifo_never_opened(path: Path, seconds: float = 5.0):
    """Assert nothing opens the FIFO ``path`` for reading. Such a reader blocks until a writer
    comes: after ``seconds`` one comes (and goes) every 50 ms, so a regression fails instead
    of hanging the tests."""
    done, opened = threading.Event(), threading.Event()

    def writer():
        if done.wait(seconds):
            return
        while not done.is_set():
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))  # ENXIO: no reader
                opened.set()
            except OSError:
                pass
            done.wait(0.05)

    thread = threading.Thread(target=writer, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
    assert not opened.is_set(), f"{path} was opened for reading"


def _special_file(path: Path, kind: str) -> str:
    """Make ``path`` a FIFO, a symlink to /dev/zero or a folder; what file_problem calls it."""
    if kind == "fifo":
        os.mkfifo(path)
        return "a FIFO"
    if kind == "device":
        if not os.path.exists("/dev/zero"):
            pytest.skip("no /dev/zero here")
        path.symlink_to("/dev/zero")
        return "a character device"
    path.mkdir()
    return "a directory"


def _png_header_only(path: Path, width: int, height: int) -> Path:
    """A grey PNG whose header claims ``width`` x ``height`` but holds 64 bytes of pixels:
    decoding it would fail, so an error about its size proves the header was read first."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", idat)
    path.write_bytes(png + chunk(b"IEND", b""))
    return path


def _write(path: Path, pixels: np.ndarray, pixel_type: str, tile: int = 0) -> Path:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], pixel_type)
    spec.tile_width = spec.tile_height = tile
    output = oiio.ImageOutput.create(str(path))
    assert output.open(str(path), spec) and output.write_image(pixels), oiio.geterror()
    output.close()
    return path


def _wear_stage_text(usage_map: str = "", scale: float | None = None) -> str:
    """A wear root with one unit quad: the source of the validate end-to-end checks."""
    map_line = f"asset wear:usageMap = @{usage_map}@" if usage_map else ""
    ops = (
        f"double3 xformOp:scale = ({scale}, {scale}, {scale})\n"
        '        uniform token[] xformOpOrder = ["xformOp:scale"]'
        if scale
        else ""
    )
    return f"""#usda 1.0
(
    defaultPrim = "Asset"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "Asset" (
    prepend apiSchemas = ["WearAPI"]
)
{{
    {map_line}
    def Mesh "Mesh"
    {{
        {ops}
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "faceVarying"
        )
    }}
}}
"""


# --- 1. a usage map that is a FIFO, a device or a folder -------------------------------------


@pytest.mark.parametrize("kind", ["fifo", "device", "directory"])
def test_a_map_that_is_not_a_regular_file_is_named_and_never_opened(tmp_path, kind):
    path = tmp_path / "usage.png"
    what = _special_file(path, kind)
    guard = (lambda: fifo_never_opened(path)) if kind == "fifo" else contextlib.nullcontext
    with guard(), pytest.raises(UsageMapError) as raised:
        textures.read_usage_map(path, resolution=16, prim_path="/Mesh", attribute="wear:usageMap")
    message = str(raised.value)
    assert message.startswith(f"</Mesh> wear:usageMap = @{path}@: not a regular file ({what}); ")
    assert "image file" in message and "\n" not in message
    # every reader of user files in textures checks first, the digest of the inputs record too
    for read in (textures.image_info, textures.read_image, textures.file_digest):
        with guard(), pytest.raises(TextureError) as raised:
            read(path)
        assert f"not a regular file ({what})" in str(raised.value)


def test_a_symlink_to_a_map_is_followed_and_a_dangling_one_is_not_found(tmp_path):
    target = write_usage_map(tmp_path / "real.png")
    link = tmp_path / "link.png"
    link.symlink_to(target)
    np.testing.assert_array_equal(
        textures.read_usage_map(link, resolution=16),
        textures.read_usage_map(target, resolution=16),
    )
    assert textures.file_digest(link) == hashlib.sha256(target.read_bytes()).hexdigest()
    dangling = tmp_path / "dangling.png"
    dangling.symlink_to(tmp_path / "gone.png")
    with pytest.raises(UsageMapError, match="file not found"):
        textures.read_usage_map(dangling, resolution=16)


def test_validate_names_a_fifo_map_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "usage.png")
    shot = tmp_path / "shot.usda"
    shot.write_text(_wear_stage_text("./usage.png"))
    with fifo_never_opened(tmp_path / "usage.png"):
        report = validate_file(shot, builtins=False)
    unreadable = [f for f in report.findings if f.code == "WearUsageMapUnreadable"]
    assert unreadable and "not a regular file (a FIFO)" in unreadable[0].message
    assert not [f for f in report.findings if f.code == "WearUsageMapMissing"]


def test_process_names_a_fifo_map_and_leaves_the_source_alone(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path / "shot")
    busy = shot.parent / "maps" / "busy.png"
    busy.unlink()
    os.mkfifo(busy)
    source = shot.read_bytes()
    with fifo_never_opened(busy):
        code = main(["process", str(shot), "--rays", "4"])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert f"wear:story:busy:usageMap = @{busy}@: not a regular file (a FIFO)" in err
    assert shot.read_bytes() == source


# --- 2. a huge usage map ---------------------------------------------------------------------


def test_a_map_over_the_size_limit_is_refused_from_its_header(tmp_path):
    path = _png_header_only(tmp_path / "huge.png", 20000, 20000)
    with pytest.raises(UsageMapError) as raised:
        textures.read_usage_map(path, resolution=16, prim_path="/Mesh", attribute="wear:usageMap")
    message = str(raised.value)
    assert message.startswith(f"</Mesh> wear:usageMap = @{path}@: 20000x20000 px is larger than")
    assert f"{textures.MAX_USAGE_MAP_SIZE} px a side" in message and "downsize" in message


def test_the_size_limit_is_per_side_and_inclusive(tmp_path):
    limit = textures.MAX_USAGE_MAP_SIZE
    at_limit = _write(tmp_path / "wide.png", np.full((2, limit, 1), 128, np.uint8), "uint8")
    usage = textures.read_usage_map(at_limit, resolution=16)
    np.testing.assert_allclose(usage, 128 / 255, atol=1e-5)  # 1024 float32 taps a texel
    over = _write(tmp_path / "wider.png", np.zeros((2, limit + 1, 1), np.uint8), "uint8")
    with pytest.raises(UsageMapError, match=f"{limit + 1}x2 px is larger"):
        textures.read_usage_map(over, resolution=16)


def test_validate_reports_a_map_over_the_size_limit(tmp_path):
    _png_header_only(tmp_path / "huge.png", 20000, 20000)
    shot = tmp_path / "shot.usda"
    shot.write_text(_wear_stage_text("./huge.png"))
    findings = validate_file(shot, builtins=False).findings
    assert any(f.code == "WearUsageMapType" and "20000x20000" in f.message for f in findings)


@pytest.mark.parametrize("resolution", [40, 16, 64])  # as stored, shrunk, enlarged
@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_reading_in_bands_gives_the_same_usage_whatever_the_band_or_tile(
    tmp_path, monkeypatch, resolution, channels
):
    pixels = np.random.default_rng(channels).random((40, 40, channels), dtype=np.float32)
    scanlines = _write(tmp_path / "scanlines.exr", pixels, "float")
    tiled = _write(tmp_path / "tiled.tif", pixels, "float", tile=16)
    whole = textures.read_usage_map(scanlines, resolution=resolution)
    assert whole.shape == (resolution, resolution) and whole.dtype == np.float32
    np.testing.assert_array_equal(textures.read_usage_map(tiled, resolution=resolution), whole)
    monkeypatch.setattr(textures, "READ_BLOCK_TEXELS", 7)  # one row per band
    np.testing.assert_array_equal(textures.read_usage_map(scanlines, resolution=resolution), whole)
    np.testing.assert_array_equal(textures.read_usage_map(tiled, resolution=resolution), whole)
    np.testing.assert_array_equal(textures.read_image(tiled), pixels)


def test_a_non_finite_value_in_any_band_is_counted(tmp_path, monkeypatch):
    pixels = np.full((30, 20, 1), 0.5, np.float32)
    pixels[3, 4] = pixels[25, 19] = np.nan
    pixels[17, 0] = np.inf
    path = _write(tmp_path / "nan.exr", pixels, "float")
    monkeypatch.setattr(textures, "READ_BLOCK_TEXELS", 100)  # five rows per band
    with pytest.raises(UsageMapError, match="3 NaN or infinite values"):
        textures.read_usage_map(path, resolution=16)


# --- 3. a relative usage map is never looked up in the current folder ------------------------


@pytest.mark.parametrize("authored", ["./maps/busy.png", "maps/busy.png"])
def test_a_map_missing_beside_its_layer_is_not_taken_from_the_current_folder(
    tmp_path, monkeypatch, capsys, authored
):
    shot = write_floor_and_block(tmp_path / "shot")
    stage = Usd.Stage.Open(str(shot))
    attribute = stage.GetPrimAtPath("/Asset").GetAttribute("wear:story:busy:usageMap")
    attribute.Set(Sdf.AssetPath(authored))
    stage.Save()
    (shot.parent / "maps" / "busy.png").unlink()
    # an unrelated map of the same relative name where the command runs
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "maps").mkdir(parents=True)
    write_usage_map(elsewhere / "maps" / "busy.png", centre=(0.9, 0.1))
    monkeypatch.chdir(elsewhere)
    source = shot.read_bytes()
    looked_for = str(shot.parent / "maps" / "busy.png")

    reopened = Usd.Stage.Open(str(shot))
    chosen = settings.story_settings(reopened.GetPrimAtPath("/Asset/Block"), "busy")
    assert (chosen.usage_map, chosen.usage_map_authored) == (looked_for, authored)

    assert main(["process", str(shot), "--rays", "4"]) == 1
    err = capsys.readouterr().err
    assert (
        f"wear:story:busy:usageMap = @{authored}@: file not found (looked for {looked_for})" in err
    )
    assert "Traceback" not in err
    assert shot.read_bytes() == source

    missing = [f for f in validate_file(shot).findings if f.code == "WearUsageMapMissing"]
    assert missing and all(looked_for in f.message for f in missing)


@pytest.mark.parametrize("authored", ["./maps/busy.png", "maps/busy.png"])
def test_a_map_beside_its_layer_is_found_from_any_folder(tmp_path, monkeypatch, authored):
    shot = write_floor_and_block(tmp_path / "shot")
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:story:busy:usageMap").Set(authored)
    stage.Save()
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    reopened = Usd.Stage.Open(str(shot))
    chosen = settings.story_settings(reopened.GetPrimAtPath("/Asset/Block"), "busy")
    assert chosen.usage_map == str(shot.parent / "maps/busy.png")
    assert main(["process", str(shot), "--rays", "4"]) == 0


def test_a_map_authored_in_a_sublayer_anchors_to_that_sublayer(tmp_path, monkeypatch):
    (tmp_path / "asset" / "maps").mkdir(parents=True)
    write_usage_map(tmp_path / "asset" / "maps" / "usage.png")
    asset = tmp_path / "asset" / "asset.usda"
    asset.write_text(_wear_stage_text("./maps/usage.png"))
    shot = tmp_path / "shot" / "shot.usda"
    shot.parent.mkdir()
    shot.write_text("#usda 1.0\n(\n    subLayers = [@../asset/asset.usda@]\n)\n")
    monkeypatch.chdir(tmp_path)
    stage = Usd.Stage.Open(str(shot))
    chosen = settings.effective_settings(stage.GetPrimAtPath("/Asset/Mesh"))
    assert chosen.usage_map == str(asset.parent / "maps/usage.png")


# --- 4. points and transforms out of range ---------------------------------------------------


#: in-memory stages of the meshes below, kept alive while their prims are used
_STAGES: list[Usd.Stage] = []


def _quad(points=QUAD, scale=None, meters_per_unit=1.0) -> Usd.Prim:
    stage = Usd.Stage.CreateInMemory()
    _STAGES.append(stage)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    xform = UsdGeom.Xform.Define(stage, "/Asset")
    if scale is not None:
        xform.AddScaleOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*scale))
    mesh = UsdGeom.Mesh.Define(stage, "/Asset/Mesh")
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    ).Set([Gf.Vec2f(*p[:2]) for p in QUAD])
    return mesh.GetPrim()


def _code_of(prim: Usd.Prim) -> GeometryError:
    with pytest.raises(GeometryError) as raised:
        extract_mesh(prim)
    assert "\n" not in str(raised.value)
    return raised.value


def test_points_near_float32_max_are_out_of_range():
    error = _code_of(_quad([(x * 3e38, y * 3e38, 0.0) for x, y, _ in QUAD]))
    assert error.code == "WearPointsOutOfRange" and error.prim_path == "/Asset/Mesh"
    assert "largest |coordinate| 3e+38" in str(error) and "limit 1e+15" in str(error)


@pytest.mark.parametrize("scale", [1e30, 1e200])  # overflowing points, overflowing determinant
def test_a_huge_transform_scale_is_out_of_range(scale):
    error = _code_of(_quad(scale=(scale, scale, scale)))
    assert error.code == "WearPointsOutOfRange" and error.prim_path == "/Asset/Mesh"
    assert f"{scale:g}" in str(error)


def test_the_limit_is_in_stage_units_and_in_metres():
    within = MAX_WORLD_COORDINATE / 10
    assert extract_mesh(_quad(scale=(within, within, within))).points.max() == pytest.approx(within)
    # a kilometre unit: the same numbers are 1000 times farther in metres
    error = _code_of(_quad(scale=(within, within, within), meters_per_unit=1000.0))
    assert error.code == "WearPointsOutOfRange"
    assert f"limit {MAX_WORLD_COORDINATE / 1000:g} stage units (metersPerUnit 1000)" in str(error)


@pytest.mark.parametrize("scale", [(1.0, 0.0, 1.0), (1.0, 1e-20, 1.0)])
def test_a_flattening_transform_is_degenerate(scale):
    error = _code_of(_quad(scale=scale))
    assert error.code == "WearDegenerateMesh" and "degenerate" in str(error)


def test_a_non_finite_transform_is_named():
    assert _code_of(_quad(scale=(float("inf"), 1.0, 1.0))).code == "WearNonFinitePoints"


def test_validate_has_a_rule_for_the_new_code_and_reports_it(tmp_path):
    entry = GEOMETRY_CODES["WearPointsOutOfRange"]
    assert entry.severity == "error" and RULES["WearPointsOutOfRange"].severity == "error"
    shot = tmp_path / "shot.usda"
    shot.write_text(_wear_stage_text(scale=1e30))
    report = validate_file(shot, builtins=False)
    assert {f.code for f in report.findings} == {"WearPointsOutOfRange"} and not report.passed


def test_process_names_a_huge_scale_instead_of_writing_textures(tmp_path, capsys):
    shot = tmp_path / "shot.usda"
    shot.write_text(_wear_stage_text(scale=1e30))
    source = shot.read_bytes()
    assert main(["process", str(shot), "--rays", "4"]) == 1  # warnings are errors here
    err = capsys.readouterr().err
    assert "</Asset/Mesh> WearPointsOutOfRange" in err and "Traceback" not in err
    assert not list(tmp_path.glob("**/*.png")) and shot.read_bytes() == source


# --- 5. a stage file of binary junk ----------------------------------------------------------


def test_a_usda_header_followed_by_junk_is_a_stage_error(tmp_path, capsys):
    # seed 0 makes USD quote bytes that are not UTF-8: str() of its Tf error then raised
    # UnicodeDecodeError (usd-core 26.11)
    junk = bytes(random.Random(0).randrange(256) for _ in range(500))
    path = tmp_path / "junk.usda"
    path.write_bytes(b"#usda 1.0\n" + junk)
    with pytest.raises(StageError) as raised:
        open_stage(path)
    message = str(raised.value)
    assert message.startswith(f"{path}: USD cannot open this stage: ")
    assert message.isprintable() and raised.value.exit_code == 1  # broken content
    for command in ("process", "validate", "info"):
        assert main([command, str(path)]) == 1
        err = capsys.readouterr().err
        assert "USD cannot open this stage" in err and "Traceback" not in err


# --- 6. a missing sublayer or reference ------------------------------------------------------


def _with_missing_dependencies(folder: Path) -> Path:
    shot = write_floor_and_block(folder)
    layer = Sdf.Layer.FindOrOpen(str(shot))
    layer.subLayerPaths.append("./missing_sub.usda")
    stage = Usd.Stage.Open(layer)
    stage.DefinePrim("/Asset/Prop").GetReferences().AddReference("./missing_ref.usda")
    layer.Save()
    return shot


def test_missing_sublayers_and_references_are_listed_with_the_layer_naming_them(tmp_path):
    shot = _with_missing_dependencies(tmp_path / "shot")
    stage = Usd.Stage.Open(str(shot))
    found = {(d.kind, d.asset, d.layer, d.site) for d in unresolved_dependencies(stage)}
    assert found == {
        ("sublayer", str(shot.parent / "missing_sub.usda"), str(shot), ""),
        ("reference", str(shot.parent / "missing_ref.usda"), str(shot), "</Asset/Prop>"),
    }
    with pytest.raises(UnresolvedDependencyError) as raised:
        require_resolved_dependencies(stage)
    message = str(raised.value)
    assert raised.value.exit_code == 1 and isinstance(raised.value, StageError)
    assert f"sublayer @{shot.parent / 'missing_sub.usda'}@ named by @{shot}@" in message
    assert f"reference @{shot.parent / 'missing_ref.usda'}@ named by @{shot}@</Asset/Prop>" in (
        message
    )
    assert "\n" not in message


def test_process_stops_on_a_missing_dependency_as_validate_fails_on_it(tmp_path, capfd):
    shot = _with_missing_dependencies(tmp_path / "shot")
    source = shot.read_bytes()
    capfd.readouterr()  # USD's own warnings while the fixture was made
    assert main(["process", str(shot), "--rays", "4"]) == 1
    err = capfd.readouterr().err
    assert "missing_sub.usda" in err and "missing_ref.usda" in err
    assert "Traceback" not in err and "_ReportErrors" not in err  # no raw USD warning
    assert shot.read_bytes() == source
    assert not (shot.parent / "shot.wear.usda").exists()
    report = validate_file(shot)
    assert not report.passed
    assert any("missing_sub.usda" in f.message for f in report.findings)


def test_a_reference_to_a_missing_prim_is_unresolved_too(tmp_path):
    (tmp_path / "other.usda").write_text('#usda 1.0\n\ndef "X"\n{\n}\n')  # no defaultPrim
    stage = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    stage.DefinePrim("/Ref").GetReferences().AddReference("./other.usda")
    found = unresolved_dependencies(stage)
    assert [(d.kind, d.target, d.site) for d in found] == [
        ("reference prim", "<defaultPrim>", "</Ref>")
    ]


def test_a_clean_stage_and_a_missing_usage_map_are_not_unresolved_dependencies(tmp_path):
    shot = write_floor_and_block(tmp_path / "shot")
    (shot.parent / "maps" / "busy.png").unlink()  # per-mesh error of process, not composition
    stage = Usd.Stage.Open(str(shot))
    assert unresolved_dependencies(stage) == []
    require_resolved_dependencies(stage)


def test_the_new_error_codes_follow_the_style():
    assert re.fullmatch(r"Wear[A-Z][A-Za-z]+", "WearPointsOutOfRange")
    assert GEOMETRY_CODES["WearPointsOutOfRange"].fix
