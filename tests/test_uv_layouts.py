"""Any UV layout (issue 14, part 1): UDIM tiles become one texture per tile authored with
``<UDIM>``, and meshes without usable UVs get a deterministic xatlas unwrap authored as
``primvars:wear:st``."""

from __future__ import annotations

import dataclasses
import json

import meshes
import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade
from stages import write_floor_and_block, write_udim_block, write_usage_map

from usdwear.arrays.udim import layout_tiles, triangle_tiles
from usdwear.bake import BakeSettings, bake_mesh
from usdwear.bake.lookup import texel_lookup
from usdwear.bake.unwrap import automatic_uvs
from usdwear.bake.uv_raster import overlap_fraction
from usdwear.cli import main
from usdwear.errors import GeometryError
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.inspect import bake_to_images
from usdwear.schema import settings
from usdwear.validate import validate_file
from usdwear.wear.usage import usage_through_uvs

FAST = ProcessOptions(ao_rays=4)
CHANNELS = ("baseColor", "roughness", "normal", "occlusion")


def _errors(report) -> set[tuple[str, str]]:
    return {(f.prim_path, f.code) for f in report.findings if f.severity == "error"}


def _codes(report) -> set[tuple[str, str]]:
    return {(f.prim_path, f.code) for f in report.findings}


#: stages opened by _material, kept open while the test reads their prims
_OPEN: list = []


def _material(overlay, story: str, mesh: str = "Block") -> Usd.Prim:
    stage = Usd.Stage.Open(str(overlay))
    stage.GetPrimAtPath("/Asset").GetVariantSet("wearStory").SetVariantSelection(story)
    _OPEN[:] = [stage]
    return stage.GetPrimAtPath(f"/Asset/WearMaterials/{story}/{mesh}")


# --- UDIM tiles ----------------------------------------------------------------------------------


def test_a_two_tile_mesh_gets_udim_textures_for_both_tiles(tmp_path):
    shot = write_udim_block(tmp_path)
    result = process(shot, FAST)
    assert not result.errors
    assert result.textures_written == 2 * 2 * len(CHANNELS)  # two stories, two tiles
    for story in ("busy", "quiet"):
        material = _material(result.overlay, story)
        assert list(material.GetCustomDataByKey("usdwear")["tiles"]) == [1001, 1002]
        for shader in ("BaseColor", "Roughness", "Normal", "Occlusion", "MtlxBaseColor"):
            value = material.GetChild(shader).GetAttribute("inputs:file").Get()
            assert value.path.endswith(".<UDIM>.png")
            for tile in (1001, 1002):
                tile_file = tmp_path / value.path.replace("<UDIM>", str(tile))
                assert tile_file.is_file()
                assert oiio.ImageInput.open(str(tile_file)).spec().width == 64
    # a second run finds every tile's file and writes nothing
    again = process(shot, FAST)
    assert again.textures_written == 0 and again.textures_skipped == 16
    report = validate_file(result.overlay, builtins=True)
    assert not _errors(report)


def test_a_missing_tile_file_is_named_by_validate(tmp_path):
    shot = write_udim_block(tmp_path)
    result = process(shot, FAST)
    value = _material(result.overlay, "busy").GetChild("Normal").GetAttribute("inputs:file").Get()
    (tmp_path / value.path.replace("<UDIM>", "1002")).unlink()
    report = validate_file(result.overlay, builtins=True)
    missing = [f for f in report.findings if f.code == "WearOutputMissing"]
    assert missing and all("tile 1002" in f.message for f in missing)
    assert {f.prim_path for f in missing} == {
        "/Asset/WearMaterials/busy/Block/Normal",
        "/Asset/WearMaterials/busy/Block/MtlxNormal",
    }


def test_each_tile_reads_its_own_usage_map(tmp_path):
    """Tile 1002 painted fully used, tile 1001 untouched: only 1002's textures show wear."""
    shot = write_udim_block(tmp_path)
    maps = tmp_path / "maps"
    for tile, value in ((1001, 0.0), (1002, 1.0)):
        buf = oiio.ImageBuf(np.full((16, 16, 1), value, np.float32))
        assert buf.write(str(maps / f"busy.{tile}.png"), oiio.UINT8)
    result = process(shot, FAST)
    value = _material(result.overlay, "busy").GetChild("BaseColor").GetAttribute("inputs:file")
    path = value.Get().path
    colour = {
        t: oiio.ImageBuf(str(tmp_path / path.replace("<UDIM>", str(t)))).get_pixels(oiio.FLOAT)
        for t in (1001, 1002)
    }
    # worn-through paint reveals the grey cement under it; untouched paint keeps its colour
    assert not np.allclose(colour[1001], colour[1002], atol=0.02)


def test_udim_usage_maps_are_checked_per_tile(tmp_path, caplog):
    shot = write_udim_block(tmp_path)
    (tmp_path / "maps" / "busy.1002.png").unlink()
    result = process(shot, FAST)
    assert any("busy.1002.png" in e and "wear:story:busy:usageMap" in e for e in result.errors)
    report = validate_file(shot, builtins=False)
    assert ("/Asset/Block", "WearUsageMapMissing") in _errors(report)
    # a map without <UDIM> cannot cover two tiles
    write_usage_map(tmp_path / "maps" / "one.png")
    stage = Usd.Stage.Open(str(shot))
    settings.apply_story(stage.GetPrimAtPath("/Asset"), "busy", usage_map="./maps/one.png")
    stage.Save()
    result = process(shot, FAST)
    assert any("UDIM tiles (1001, 1002)" in e for e in result.errors)
    assert ("/Asset/Block", "WearUsageMapMissing") in _errors(validate_file(shot, builtins=False))


def test_a_tile_is_looked_up_like_the_same_layout_in_the_first_tile():
    """Moving every UV by a whole tile and looking that tile up changes nothing."""
    plane = meshes.plane(1.0, subdivisions=3, uv_inset=0.1)
    moved = dataclasses.replace(plane, uvs=plane.uvs + np.float32([3.0, 1.0]))  # tile 1014
    assert layout_tiles(moved.uvs) == (1014,)
    first = texel_lookup(plane, 32)
    tiled = texel_lookup(moved, 32, tile=1014)
    np.testing.assert_array_equal(first.coverage, tiled.coverage)
    np.testing.assert_array_equal(first.source, tiled.source)

    def points(lookup):  # the surface point of every sample (a centre on a shared edge may
        # pick either triangle: float32 UVs near 3 round differently)
        corners = plane.corner_positions()[lookup.sample_triangle]
        b1, b2 = lookup.sample_barycentric[:, :1], lookup.sample_barycentric[:, 1:]
        return corners[:, 0] * (1 - b1 - b2) + corners[:, 1] * b1 + corners[:, 2] * b2

    np.testing.assert_allclose(points(first), points(tiled), atol=1e-5)
    with pytest.raises(GeometryError, match="UDIM layout"):
        texel_lookup(moved, 32)


def test_a_tile_samples_only_its_own_triangles_and_dilates_to_its_own_border():
    """Two islands touching across the 1001/1002 border: each tile's texels, dilated ones
    too, sample only triangles of that tile."""
    left = meshes.plane(1.0, subdivisions=2)
    right = meshes.translated(left, (1.0, 0.0, 0.0))
    uvs = np.concatenate([left.uvs, right.uvs + np.float32([1.0, 0.0])])
    points = np.concatenate([left.points, right.points])
    triangles = np.concatenate([left.triangles, right.triangles + len(left.points)])
    both = meshes.make_geometry(points, triangles, uvs)
    tiles, fits = triangle_tiles(both.uvs)
    assert fits.all() and layout_tiles(both.uvs) == (1001, 1002)
    for tile in (1001, 1002):
        maps = bake_mesh(both, settings=BakeSettings(resolution=32, ao_rays=4, tile=tile))
        sampled = maps.triangle[maps.triangle >= 0]
        assert sampled.size == 32 * 32  # the island fills its tile
        assert set(tiles[sampled].tolist()) == {tile}


def test_triangles_across_tile_borders_are_named_with_their_tiles(tmp_path):
    shot = write_udim_block(tmp_path)
    stage = Usd.Stage.Open(str(shot))
    block = stage.GetPrimAtPath("/Asset/Block")
    block.CreateAttribute("wear:autoUV", Sdf.ValueTypeNames.Bool).Set(False)
    primvar = UsdGeom.PrimvarsAPI(block).GetPrimvar("st")
    uvs = np.array(primvar.Get())
    uvs[1] = (1.5, uvs[1][1])  # face 0 now spans tiles 1001 and 1002
    primvar.Set([Gf.Vec2f(*map(float, t)) for t in uvs])
    stage.Save()
    result = process(shot, FAST)
    assert len(result.errors) == 1
    assert "</Asset/Block> WearUVOutOfRange" in result.errors[0]
    assert "face 0, corners in tiles 1001, 1002" in result.errors[0]


# --- automatic UVs -------------------------------------------------------------------------------


def _without_uvs_and_overlapping(folder):
    """The floor-and-block shot with the block's UVs removed (WearAPI on the block: it is
    targeted) and every face of the floor stacked on one UV square."""
    shot = write_floor_and_block(folder)
    stage = Usd.Stage.Open(str(shot))
    block = stage.GetPrimAtPath("/Asset/Block")
    UsdGeom.PrimvarsAPI(block).RemovePrimvar("st")
    settings.apply_wear(block)
    floor = stage.GetPrimAtPath("/Asset/Floor")
    square = [Gf.Vec2f(0.1, 0.1), Gf.Vec2f(0.9, 0.1), Gf.Vec2f(0.9, 0.9), Gf.Vec2f(0.1, 0.9)]
    UsdGeom.PrimvarsAPI(floor).GetPrimvar("st").Set(square * 6)
    stage.Save()
    return shot


def _auto_uvs_of(stage: Usd.Stage, path: str) -> np.ndarray:
    """(m, 3, 2) automatic UVs per triangle, from the authored primvars:wear:st."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("wear:st")
    assert primvar.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray
    assert primvar.GetInterpolation() == UsdGeom.Tokens.faceVarying
    values = np.array(primvar.Get(), dtype=np.float64)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
    starts = np.cumsum(counts) - counts
    corners = [
        (s, s + k, s + k + 1) for s, c in zip(starts, counts, strict=True) for k in range(1, c - 1)
    ]
    return values[np.array(corners)]


def test_meshes_without_usable_uvs_get_automatic_uvs(tmp_path):
    shot = _without_uvs_and_overlapping(tmp_path)
    source_before = shot.read_bytes()
    result = process(shot, FAST)
    assert not result.errors
    warned = {w.split(">")[0].lstrip("<") for w in result.warnings if "WearAutoUV" in w}
    assert warned == {"/Asset/Block", "/Asset/Floor"}
    assert shot.read_bytes() == source_before  # the source UVs are untouched
    stage = Usd.Stage.Open(str(result.overlay))
    assert not UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Asset/Block")).HasPrimvar("st")
    for mesh in ("Block", "Floor"):
        uvs = _auto_uvs_of(stage, f"/Asset/{mesh}")
        assert uvs.min() >= 0.0 and uvs.max() <= 1.0
        assert overlap_fraction(uvs, resolution=512) == 0.0  # rasterised: no texel shared
        for story in ("busy", "quiet"):
            material = _material(result.overlay, story, mesh)
            reader = material.GetChild("TexCoordReader").GetAttribute("inputs:varname")
            assert reader.Get() == "wear:st"
            assert material.GetChild("MtlxTexCoord").GetAttribute("inputs:geomprop").Get() == (
                "wear:st"
            )
    report = validate_file(result.overlay, builtins=True)
    assert not _errors(report)
    assert {("/Asset/Block", "WearAutoUV"), ("/Asset/Floor", "WearAutoUV")} <= _codes(report)
    assert ("/Asset/Floor", "WearUVOverlap") not in _codes(report)


def test_automatic_uvs_are_the_same_bytes_in_two_runs(tmp_path):
    outputs = []
    for run in ("one", "two"):
        shot = _without_uvs_and_overlapping(tmp_path / run)
        result = process(shot, FAST)
        assert not result.errors
        folder = tmp_path / run / "shot_wear"
        files = {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*.png"))}
        overlay = (tmp_path / run / "shot.wear.usda").read_text()
        outputs.append((files, overlay))
    assert outputs[0][0] and outputs[0][0] == outputs[1][0]
    assert outputs[0][1] == outputs[1][1]


def test_the_unwrap_is_deterministic_and_cached(tmp_path):
    sphere = meshes.uv_sphere()
    first = automatic_uvs(sphere.object_points, sphere.triangles)
    assert first.shape == (sphere.triangle_count, 3, 2) and first.dtype == np.float32
    assert automatic_uvs(sphere.object_points, sphere.triangles).tobytes() == first.tobytes()
    shot = _without_uvs_and_overlapping(tmp_path)
    process(shot, FAST)
    entries = sorted((tmp_path / "shot_wear" / ".cache").glob("*.uv.npz"))
    assert len(entries) == 2  # one per unwrapped mesh
    before = [p.stat().st_mtime_ns for p in entries]
    process(shot, ProcessOptions(ao_rays=4, force=True))
    assert [p.stat().st_mtime_ns for p in entries] == before  # read, not unwrapped again


def test_usage_maps_are_read_through_the_meshs_own_uvs():
    """A texel of another layout reads the paint at its surface point's own UV: a plane whose
    own UVs fill the square, baked in a layout mirrored and shrunk into a corner."""
    plane = meshes.plane(1.0, subdivisions=2)
    own = plane.uvs
    other = dataclasses.replace(plane, uvs=(1.0 - own) * np.float32(0.5))
    maps = bake_mesh(other, settings=BakeSettings(resolution=64, ao_rays=1))
    painted = np.zeros((32, 32), np.float32)
    painted[:, 16:] = 1.0  # the right half of the plane's own square is used
    moved = usage_through_uvs(painted, own, maps)
    x = maps.position[..., 0]  # object x in metres = own u - 0.5 on this unit plane
    covered = maps.coverage
    assert np.all(moved[covered & (x > 0.1)] > 0.99)
    assert np.all(moved[covered & (x < -0.1)] < 0.01)
    assert np.all(moved[maps.triangle < 0] == 0.0)


def test_an_overlapping_mesh_with_a_usage_map_processes(tmp_path):
    shot = _without_uvs_and_overlapping(tmp_path)  # the floor has maps/default.png
    result = process(shot, FAST)
    assert not result.errors
    assert any(w.startswith("</Asset/Floor> WearAutoUV") for w in result.warnings)


def test_auto_uv_off_keeps_unusable_uvs_errors_and_overlapping_uvs(tmp_path):
    shot = _without_uvs_and_overlapping(tmp_path)
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/Asset").CreateAttribute("wear:autoUV", Sdf.ValueTypeNames.Bool).Set(False)
    stage.Save()
    result = process(shot, FAST)
    assert len(result.errors) == 1 and "</Asset/Block> WearMissingUVs" in result.errors[0]
    report = validate_file(shot, builtins=False)
    assert ("/Asset/Block", "WearMissingUVs") in _errors(report)
    assert ("/Asset/Floor", "WearUVOverlap") in _codes(report)
    # without the block, the floor is processed with its own overlapping UVs
    stage = Usd.Stage.Open(str(shot))
    stage.RemovePrim("/Asset/Block")
    stage.Save()
    result = process(shot, FAST)
    assert not result.errors and not any("WearAutoUV" in w for w in result.warnings)
    material = _material(result.overlay, "busy", "Floor")
    assert material.GetChild("TexCoordReader").GetAttribute("inputs:varname").Get() == "st"
    overlay = Usd.Stage.Open(str(result.overlay))
    assert not UsdGeom.PrimvarsAPI(overlay.GetPrimAtPath("/Asset/Floor")).HasPrimvar("wear:st")


def test_a_partial_run_keeps_the_automatic_uvs_of_meshes_it_does_not_process(tmp_path):
    shot = _without_uvs_and_overlapping(tmp_path)
    first = process(shot, FAST)
    stage = Usd.Stage.Open(str(first.overlay))
    before = _auto_uvs_of(stage, "/Asset/Block")
    process(shot, ProcessOptions(ao_rays=4, only=["/Asset/Floor"], force=True))
    stage = Usd.Stage.Open(str(first.overlay))
    np.testing.assert_array_equal(_auto_uvs_of(stage, "/Asset/Block"), before)
    bound = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath("/Asset/Block")).ComputeBoundMaterial()
    assert str(bound[0].GetPath()) == "/Asset/WearMaterials/busy/Block"


def test_bake_writes_one_image_per_tile_and_info_names_automatic_uvs(tmp_path, capsys):
    shot = write_udim_block(tmp_path / "udim")
    written, errors = bake_to_images(shot, tmp_path / "maps", ProcessOptions(ao_rays=4))
    assert not errors
    names = {p.name for p in written}
    assert {"Block.ao.1001.png", "Block.ao.1002.png"} <= names
    assert not any(name == "Block.ao.png" for name in names)
    shot = _without_uvs_and_overlapping(tmp_path / "auto")
    assert main(["info", str(shot), "--json"]) == 0
    (root,) = json.loads(capsys.readouterr().out)["wear_roots"]
    automatic = {m["path"]: m["effective"].get("auto_uv") for m in root["meshes"]}
    assert "no UV set found" in automatic["/Asset/Block"]
    assert "shared by two or more triangles" in automatic["/Asset/Floor"]


def test_a_translucent_bound_material_gives_metallic_and_opacity_per_tile(tmp_path):
    # the asset's own material (wear:finish = bound) is glass: the optional channels, one file
    # per tile like the others; validate reads the material one tile at a time
    shot = write_udim_block(tmp_path)
    stage = Usd.Stage.Open(str(shot))
    glass = UsdShade.Material.Define(stage, "/Asset/Looks/Glass")
    surface = UsdShade.Shader.Define(stage, "/Asset/Looks/Glass/Surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(0.4)
    glass.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath("/Asset/Block")).Bind(glass)
    settings.apply_wear(stage.GetPrimAtPath("/Asset"), finish="bound")
    stage.Save()
    result = process(shot, dataclasses.replace(FAST, resolution=32))
    assert not result.errors
    assert result.textures_written == 2 * 2 * (len(CHANNELS) + 2)  # + metallic, opacity
    material = _material(result.overlay, "quiet")
    for shader in ("Metallic", "Opacity", "MtlxOpacity"):
        value = material.GetChild(shader).GetAttribute("inputs:file").Get()
        assert value.path.endswith(".<UDIM>.png")
        for tile in (1001, 1002):
            tile_file = tmp_path / value.path.replace("<UDIM>", str(tile))
            opacity = oiio.ImageBuf(str(tile_file)).get_pixels(oiio.FLOAT)
            if shader == "Opacity":  # calm glass keeps its opacity on every tile
                assert np.median(opacity[..., 0]) == pytest.approx(0.4, abs=2 / 255)
    report = validate_file(result.overlay, builtins=True)
    assert not _errors(report)
