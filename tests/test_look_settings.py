"""wear:texelDensity, wear:grainAxis, wear:lookPreset and wear:look on real stages."""

from __future__ import annotations

import json
import math
from pathlib import Path

import meshes
import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdUtils
from stages import define_box, write_usage_map

from usdwear.cli import main
from usdwear.errors import SettingError
from usdwear.files.textures import read_image
from usdwear.look import DEFAULT_LOOK
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.tasks import effective_summary
from usdwear.schema import settings
from usdwear.schema.look_files import mesh_look
from usdwear.validate import validate_file
from usdwear.wear.mesh_measures import (
    density_resolution,
    principal_axis,
    surface_area_m2,
    uv_area_in_tile,
)

FAST = dict(ao_rays=4)


# --- the density formula on arrays ----------------------------------------------------------


def test_a_unit_square_on_the_whole_tile_gets_density_texels():
    plane = meshes.plane(1.0)  # 1 m², UVs cover the tile
    assert surface_area_m2(plane) == pytest.approx(1.0)
    assert uv_area_in_tile(plane.uvs) == pytest.approx(1.0)
    assert density_resolution(plane, 512) == 512  # exactly a power of two: kept
    assert density_resolution(plane, 513) == 1024  # the next power of two at or above
    assert density_resolution(plane, 300) == 512


def test_density_resolution_is_clamped_to_256_and_8192():
    assert density_resolution(meshes.plane(0.1), 512) == 256  # 51.2 texels wanted
    assert density_resolution(meshes.plane(100.0), 512) == 8192  # 51200 wanted


def test_density_counts_metres_and_the_uv_area_used():
    # 2 m a side in centimetres: 4 m², so twice the texels a side of a 1 m² square
    assert density_resolution(meshes.plane(200.0, meters_per_unit=0.01), 256) == 512
    # UVs inset to half the tile's width: a quarter of the UV area, twice the texels a side
    inset = meshes.plane(1.0, uv_inset=0.25)
    assert uv_area_in_tile(inset.uvs) == pytest.approx(0.25)
    assert density_resolution(inset, 256) == 512
    # a rigid motion changes nothing
    c, s = np.cos(0.6), np.sin(0.6)
    about_y = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    turn = about_y @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    turned = meshes.translated(meshes.transformed(meshes.plane(1.0), turn), (5.0, -2.0, 1.0))
    assert density_resolution(turned, 700) == density_resolution(meshes.plane(1.0), 700)


def test_uv_area_is_clipped_to_the_tile():
    inside = np.array([[[0, 0], [1, 0], [0, 1]]], float)
    # the hypotenuse x + y = 2 passes the tile's corner: the square [0.5, 1]² is inside
    overhang = np.array([[[0.5, 0.5], [1.5, 0.5], [0.5, 1.5]]], float)
    around = np.array([[[-0.5, -0.5], [1.5, -0.5], [-0.5, 1.5]]], float)  # covers half
    assert uv_area_in_tile(inside) == pytest.approx(0.5)
    assert uv_area_in_tile(overhang) == pytest.approx(0.25)
    corner = np.array([[[0.5, 0.5], [1.5, 0.5], [1.5, 1.5]]], float)  # a triangle of 0.125
    assert uv_area_in_tile(corner) == pytest.approx(0.125)
    assert uv_area_in_tile(around) == pytest.approx(0.5)


# --- the grain axis on arrays ---------------------------------------------------------------


@pytest.mark.parametrize("size, axis", [((0.1, 2.0, 0.05), 1), ((0.05, 0.1, 1.5), 2),
                                        ((3.0, 0.2, 0.2), 0), ((1, 1, 1), 0),
                                        ((0.1, 1, 1), 1)])  # fmt: skip
def test_grain_follows_the_long_axis_ties_pick_the_first(size, axis):
    box = meshes.box(size, subdivisions=3)
    assert principal_axis(box.object_points, box.triangles) == axis


def test_grain_axis_does_not_change_when_faces_are_split():
    coarse, fine = meshes.box((0.3, 0.2, 1.0)), meshes.box((0.3, 0.2, 1.0), subdivisions=7)
    assert principal_axis(coarse.object_points, coarse.triangles) == 2
    assert principal_axis(fine.object_points, fine.triangles) == 2


# --- stages ---------------------------------------------------------------------------------


def _box_stage(folder: Path, size=(2.0, 2.0, 2.0), *, scale=None, **wear) -> Path:
    """``box.usda``: one box mesh under wear root /Asset (an optional scale on /Asset/Xf),
    Z-up metres, a usage map, the given WearAPI values on the root."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "box.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    xform = UsdGeom.Xform.Define(stage, "/Asset/Xf")
    if scale:
        xform.AddScaleOp().Set(Gf.Vec3f(scale, scale, scale))
    define_box(stage, "/Asset/Xf/Box", size, (0, 0, size[2] / 2))
    write_usage_map(folder / "usage.png")
    settings.apply_wear(root, usage_map="./usage.png", bake_alone=True, **wear)
    stage.Save()
    return path


_OPEN_STAGES: list[Usd.Stage] = []  # a prim expires with its stage


def _mesh(path: Path, mesh="/Asset/Xf/Box") -> Usd.Prim:
    """The mesh prim of a freshly opened stage (reloaded: the files may have changed)."""
    stage = Usd.Stage.Open(str(path))
    stage.Reload()
    _OPEN_STAGES.append(stage)
    return stage.GetPrimAtPath(mesh)


def _expected(size, density, uv_area) -> int:
    area = 2 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2])
    wanted = density * math.sqrt(area / uv_area)
    return min(max(2 ** math.ceil(math.log2(wanted)), 256), 8192)


def test_texel_density_sizes_an_unauthored_resolution(tmp_path):
    path = _box_stage(tmp_path, texel_density=100.0)
    summary = effective_summary(_mesh(path))
    geometry_uv = 6 * (1 / 3 - 0.06) * (1 / 2 - 0.06)  # stages.define_box's charts
    # 24 m² on 0.72 of the tile: 577 texels a side wanted
    assert summary["resolution"] == _expected((2, 2, 2), 100.0, geometry_uv) == 1024
    assert summary["resolution_from"] == "wear:texelDensity = 100 on </Asset>"


def test_world_scale_counts_in_the_density(tmp_path):
    plain = effective_summary(_mesh(_box_stage(tmp_path / "a", texel_density=100.0)))
    scaled = effective_summary(_mesh(_box_stage(tmp_path / "b", texel_density=100.0, scale=2)))
    assert scaled["resolution"] == 2 * plain["resolution"]


def test_authored_resolution_wins_over_density_and_the_option_over_both(tmp_path):
    path = _box_stage(tmp_path, texel_density=100.0)
    stage = Usd.Stage.Open(str(path))
    settings.apply_wear(stage.GetPrimAtPath("/Asset/Xf"), resolution=64)  # an ancestor
    stage.Save()
    mesh = _mesh(path)
    summary = effective_summary(mesh)
    assert (summary["resolution"], summary["resolution_from"]) == (
        64,
        "wear:resolution on </Asset/Xf>",
    )
    forced = effective_summary(mesh, ProcessOptions(resolution=32))
    assert (forced["resolution"], forced["resolution_from"]) == (32, "--resolution")


def test_process_uses_and_records_the_density_resolution(tmp_path):
    path = _box_stage(tmp_path, size=(0.4, 0.4, 0.4), texel_density=10.0)  # clamps to 256
    result = process(path, ProcessOptions(**FAST))
    assert not result.errors
    (story,) = result.results
    assert read_image(path.parent / story.textures["baseColor"]).shape[:2] == (256, 256)
    # another density that still asks for 256: nothing to re-derive (the record holds the
    # resolution a mesh gets, not the density)
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:texelDensity").Set(20.0)
    stage.Save()
    again = process(path, ProcessOptions(**FAST))
    assert again.textures_written == 0 and again.textures_skipped > 0


@pytest.mark.parametrize("value", [0.0, -5.0, float("nan"), float("inf"), 1e6])
def test_texel_density_out_of_range_is_a_named_error(tmp_path, value):
    path = _box_stage(tmp_path)
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:texelDensity").Set(value)
    stage.Save()
    with pytest.raises(SettingError, match=r"wear:texelDensity .*must be in \[1, 100000\]"):
        settings.effective_settings(_mesh(path))
    findings = validate_file(path, builtins=False).findings
    assert ("/Asset", "WearParameterOutOfRange") in {(f.prim_path, f.code) for f in findings}


def test_grain_auto_on_long_boxes_and_explicit_axis(tmp_path):
    along_y = _box_stage(tmp_path / "y", size=(0.1, 2.0, 0.1), under_material="wood")
    along_z = _box_stage(tmp_path / "z", size=(0.1, 0.2, 1.5), under_material="wood")
    assert effective_summary(_mesh(along_y))["grain_axis"] == "y"
    assert effective_summary(_mesh(along_z))["grain_axis"] == "z"
    explicit = _box_stage(tmp_path / "x", size=(0.1, 0.2, 1.5), grain_axis="x")
    assert effective_summary(_mesh(explicit))["grain_axis"] == "x"
    with pytest.raises(SettingError, match="must be one of"):
        settings.apply_wear(_mesh(explicit), grain_axis="w")


def test_the_grain_axis_turns_the_wood_and_enters_the_record(tmp_path):
    path = _box_stage(tmp_path, size=(0.1, 0.2, 1.5), under_material="wood", resolution=32)
    first = process(path, ProcessOptions(**FAST))
    (before,) = first.results
    colour = read_image(path.parent / before.textures["baseColor"])
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:grainAxis").Set("x")
    stage.Save()
    codes = {f.code for f in validate_file(path, builtins=False).findings}
    assert "WearOutputStale" in codes
    second = process(path, ProcessOptions(**FAST))
    assert second.textures_written > 0
    (after,) = second.results
    turned = read_image(path.parent / after.textures["baseColor"])
    assert np.abs(colour - turned).mean() > 0.005


# --- look presets and look files ------------------------------------------------------------


def _base_colour(path: Path, usage: float) -> np.ndarray:
    """The base colour ``process`` makes of ``path`` with the same usage on every texel."""
    image = np.full((8, 8, 1), usage, np.float32)
    assert oiio.ImageBuf(image).write(str(path.parent / "usage.png"), oiio.UINT8)
    result = process(path, ProcessOptions(**FAST))
    assert not result.errors
    (story,) = result.results
    return read_image(path.parent / story.textures["baseColor"])[..., :3]


def _imperfect_fraction(path: Path, usage: float) -> float:
    """Share of texels whose base colour at ``usage`` differs from the unused surface's (usage
    0, same look) by more than 0.06 in some channel: wear, dirt and dust show."""
    clean = _base_colour(path, 0.0)
    used = _base_colour(path, usage)
    return float(np.mean(np.abs(used - clean).max(axis=-1) > 0.06))


def test_the_new_preset_wears_measurably_less_than_cement(tmp_path):
    fractions = {}
    for preset in ("cement", "new"):
        path = _box_stage(tmp_path / preset, resolution=64, look_preset=preset, stairs=True)
        fractions[preset] = _imperfect_fraction(path, 0.8)
    # measured 0.46 (cement) and 0.035 (new) of the texels at usage 0.8
    assert fractions["new"] < 0.25 * fractions["cement"], fractions


def test_preset_parameters_apply_only_where_the_attribute_is_not_authored(tmp_path):
    path = _box_stage(tmp_path, look_preset="wood")
    own = mesh_look(_mesh(path))
    assert own.settings.under_material == "wood"  # from [parameters] of wood.toml
    assert own.look.materials.paint.roughness == 0.4 and own.look != DEFAULT_LOOK
    stage = Usd.Stage.Open(str(path))
    settings.apply_wear(stage.GetPrimAtPath("/Asset/Xf/Box"), under_material="cement")
    stage.Save()
    assert mesh_look(_mesh(path)).settings.under_material == "cement"  # the attribute wins


def _asset_with_look_file(folder: Path, text: str, *, authored="./looks/worn.toml") -> Path:
    """``shot/shot.usda`` sublayering ``assets/box.usda``, whose root authors
    ``wear:look = @./looks/worn.toml@`` (beside the asset, not the shot)."""
    asset = _box_stage(folder / "assets", resolution=32)
    (asset.parent / "looks").mkdir(exist_ok=True)
    (asset.parent / "looks" / "worn.toml").write_text(text)
    stage = Usd.Stage.Open(str(asset))
    settings.apply_wear(stage.GetPrimAtPath("/Asset"), look=authored)
    stage.Save()
    shot = folder / "shot" / "shot.usda"
    shot.parent.mkdir(parents=True)
    layer = Sdf.Layer.CreateNew(str(shot))
    layer.subLayerPaths.append("../assets/box.usda")
    layer.Save()
    return shot


def test_a_look_file_anchors_to_the_layer_that_authors_it(tmp_path, monkeypatch):
    shot = _asset_with_look_file(
        tmp_path, "[dirt.stain]\namount = 0.6\n\n[parameters]\npaint_color = [0.2, 0.3, 0.4]\n"
    )
    monkeypatch.chdir(tmp_path)  # neither the shot's nor the asset's folder
    own = mesh_look(_mesh(shot))
    assert own.look.dirt.stain.amount == 0.6
    assert own.look == DEFAULT_LOOK.replace(dirt={"stain": {"amount": 0.6}})
    assert own.settings.paint_color == (0.2, 0.3, 0.4)
    assert own.file == (str(tmp_path / "assets" / "looks" / "worn.toml"), "/Asset")


def test_a_look_file_overrides_the_preset_and_an_attribute_overrides_both(tmp_path):
    shot = _asset_with_look_file(
        tmp_path, "[dust]\namount = 0.9\n\n[parameters]\nunder_material = 'cement'\n"
    )
    stage = Usd.Stage.Open(str(shot))
    root = stage.GetPrimAtPath("/Asset")
    stage.SetEditTarget(stage.GetRootLayer())
    settings.apply_wear(root, look_preset="new")
    stage.Save()
    own = mesh_look(_mesh(shot))
    assert own.look.dust.amount == 0.9  # the file's, over new.toml's 0.2
    assert own.look.dirt.stain.amount == 0.2  # new.toml's, the file does not name it
    settings.apply_wear(root, paint_color=(0.5, 0.5, 0.5))
    assert mesh_look(stage.GetPrimAtPath("/Asset/Xf/Box")).settings.paint_color == (0.5,) * 3


def test_a_look_file_inside_a_usdz_is_read_through_ar(tmp_path):
    folder = tmp_path / "pkg"
    folder.mkdir()
    (folder / "worn.toml").write_text("[dirt.film]\namount = 0.3\n")
    layer = Sdf.Layer.CreateNew(str(folder / "asset.usda"))
    layer.Save()
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, "Z")
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    define_box(stage, "/Asset/Box", (1, 1, 1), (0, 0, 0.5))
    settings.apply_wear(root, look="./worn.toml", resolution=32)
    stage.Save()
    package = tmp_path / "asset.usdz"
    # packaging finds the look file as a dependency of the layer
    assert UsdUtils.CreateNewUsdzPackage(str(folder / "asset.usda"), str(package))
    (folder / "worn.toml").unlink()  # only the packaged copy is left
    own = mesh_look(_mesh(package, "/Asset/Box"))
    assert own.look.dirt.film.amount == 0.3
    assert own.file[0] == f"{package}[worn.toml]"


@pytest.mark.parametrize(
    "text, key, value, requirement",
    [
        ("[dirt.stainn]\namount = 0.5\n", "dirt.stainn", "{'amount': 0.5}", "not a field"),
        ("[dirt.stain]\namount = 1.4\n", "dirt.stain.amount", "1.4", "must be a number in [0, 1]"),
        (
            "[dust]\nnoise_size = -1\n",
            "dust.noise_size",
            "-1",
            "must be a number in [1e-06, 10000]",
        ),
        ("[parameters]\npaint_color = [1.0, 0.5, 0.5]\n", "parameters.paint_color",
         "[1.0, 0.5, 0.5]", "in [0.02, 0.9]"),
        ("[parameters]\nwear = 1\n", "parameters.wear", "1", "not a parameter"),
        # the asset's own material is the stage's choice (wear:underMaterial), not a look's
        ("[parameters]\nunder_material = 'bound'\n", "parameters.under_material", "'bound'",
         "must be one of ['cement', 'wood']"),
    ],
)  # fmt: skip
def test_a_bad_look_file_names_file_key_value_and_range(tmp_path, text, key, value, requirement):
    shot = _asset_with_look_file(tmp_path, text)
    with pytest.raises(SettingError) as caught:
        mesh_look(_mesh(shot))
    message = str(caught.value)
    file = str(tmp_path / "assets" / "looks" / "worn.toml")
    assert message.startswith("</Asset> wear:look = './looks/worn.toml': ")
    assert f"{file}: {key} = {value}: " in message and requirement in message
    findings = validate_file(shot, builtins=False).findings
    assert [(f.prim_path, f.code) for f in findings if f.code == "WearLookFileInvalid"] == [
        ("/Asset", "WearLookFileInvalid")
    ]


def test_a_look_file_that_does_not_resolve_is_named(tmp_path):
    shot = _asset_with_look_file(tmp_path, "", authored="./looks/missing.toml")
    with pytest.raises(SettingError, match=r"wear:look .*does not resolve \(looked for .*"
                       r"assets/looks/missing.toml\)"):  # fmt: skip
        mesh_look(_mesh(shot))


def test_editing_the_look_file_makes_the_output_stale_and_re_derives(tmp_path):
    shot = _asset_with_look_file(tmp_path, "[dirt.stain]\namount = 0.6\n")
    first = process(shot, ProcessOptions(**FAST))
    assert not first.errors and first.textures_written > 0
    stale = {f.code for f in validate_file(shot, builtins=False).findings}
    assert "WearOutputStale" not in stale
    # a comment changes no look: still up to date
    look_file = tmp_path / "assets" / "looks" / "worn.toml"
    look_file.write_text("# tuned for the garage\n[dirt.stain]\namount = 0.6\n")
    assert process(shot, ProcessOptions(**FAST)).textures_written == 0
    look_file.write_text("[dirt.stain]\namount = 0.1\n")
    findings = validate_file(shot, builtins=False).findings
    stale = [f for f in findings if f.code == "WearOutputStale"]
    assert stale and "look" in stale[0].message
    again = process(shot, ProcessOptions(**FAST))
    assert again.textures_written > 0
    assert "WearOutputStale" not in {f.code for f in validate_file(shot, builtins=False).findings}


# --- command line ---------------------------------------------------------------------------


def test_apply_flags_author_the_new_settings_and_info_shows_the_effect(
    tmp_path, capsys, monkeypatch
):
    path = _box_stage(tmp_path)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "worn.toml").write_text("[dust]\namount = 0.1\n")
    code = main(
        ["apply", "/Asset", str(path), "--texel-density", "64", "--grain-axis", "z",
         "--look-preset", "new", "--look", "./worn.toml"]
    )  # fmt: skip
    assert code == 0
    root = _mesh(path, "/Asset")
    authored = {n: root.GetAttribute(n).Get() for n in ("wear:texelDensity", "wear:grainAxis",
                                                        "wear:lookPreset")}  # fmt: skip
    assert authored == {"wear:texelDensity": 64.0, "wear:grainAxis": "z", "wear:lookPreset": "new"}
    assert root.GetAttribute("wear:look").Get().path == "./worn.toml"
    capsys.readouterr()
    assert main(["info", str(path), "--json"]) == 0
    (mesh,) = json.loads(capsys.readouterr().out)["wear_roots"][0]["meshes"]
    effective = mesh["effective"]
    assert effective["resolution"] == 512  # 64 texels/m on 24 m² and 0.72 of the tile: 369
    assert effective["resolution_from"] == "wear:texelDensity = 64 on </Asset>"
    assert (effective["grain_axis"], effective["look_preset"]) == ("z", "new")
    assert effective["look_file"] == str(tmp_path / "worn.toml")
    assert main(["info", str(path)]) == 0
    assert "resolution 512 (from wear:texelDensity = 64 on </Asset>)" in capsys.readouterr().out


def test_apply_refuses_an_unknown_preset_listing_the_shipped_ones(tmp_path, capsys):
    path = _box_stage(tmp_path)
    assert main(["apply", "/Asset", str(path), "--look-preset", "rusty"]) == 2
    assert "['', 'cement', 'new', 'wood']" in capsys.readouterr().err
