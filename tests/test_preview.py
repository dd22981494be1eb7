"""usdwear preview on small processed-looking stages built here (no pipeline run needed).

Images are checked by properties: coverage of the frame, furnace-test colours, invariances
(same seed, units, up axis), and where two stories may and may not differ.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from usdwear.files.textures import read_image, write_texture
from usdwear.preview import command
from usdwear.preview.camera import ViewCamera, frame_bounds
from usdwear.preview.render import Lighting, coverage_mask, render_image
from usdwear.preview.scene import (
    PreviewScene,
    StoryError,
    render_stories,
    resolve_stories,
    select_story,
    story_variants,
)
from usdwear.preview.shading import NEUTRAL_GREY
from usdwear.preview.sheet import BACKGROUND, TEXT_VALUE, labelled_grid, tile_boxes

WIDTH, HEIGHT = 48, 32
RED, BLUE, GREY = (0.7, 0.05, 0.05), (0.05, 0.1, 0.7), (0.4, 0.4, 0.4)


def _texture(path, left, right, size=16):
    """Linear colour ``left`` on the image's left half (s < 0.5), ``right`` on the right."""
    pixels = np.empty((size, size, 3), np.float32)
    pixels[:, : size // 2] = left
    pixels[:, size // 2 :] = right
    return write_texture(path, pixels, kind="color")


def _plane(stage, path, *, up="Y", scale=1.0):
    """A 2 x 2 square (times ``scale``) in the horizontal plane, facing up, s along +X.

    st (0, 0) is at x = -1 and at the far side of the view from above (t grows away from the
    stage's front axis: -Z for Y-up, +Y for Z-up).
    """
    flat = np.array([(-1, 1), (1, 1), (1, -1), (-1, -1)], float) * scale  # (x, front)
    if up == "Y":
        points = [Gf.Vec3f(x, 0, f) for x, f in flat]
    else:
        points = [Gf.Vec3f(x, -f, 0) for x, f in flat]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    st.Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    return mesh


def _material(stage, path, *, base_file=None, base_constant=None, normal_file=None):
    material = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    reader = UsdShade.Shader.Define(stage, f"{path}/TexCoordReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    if base_constant is not None:
        surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(
            Gf.Vec3f(*base_constant)
        )
    textures = [("BaseColor", "diffuseColor", base_file, "sRGB", Sdf.ValueTypeNames.Color3f)]
    textures.append(("Normal", "normal", normal_file, "raw", Sdf.ValueTypeNames.Normal3f))
    for name, target, file, space, kind in textures:
        if file is None:
            continue
        texture = UsdShade.Shader.Define(stage, f"{path}/{name}")
        texture.CreateIdAttr("UsdUVTexture")
        texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(f"./{file}")
        texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
        texture.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
        texture.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
        if name == "Normal":
            texture.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2, 2, 2, 1))
            texture.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-1, -1, -1, 0))
        texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result"
        )
        texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        surface.CreateInput(target, kind).ConnectToSource(texture.ConnectableAPI(), "rgb")
    return material


def build_stage(folder, *, up="Y", meters_per_unit=1.0, scale=1.0, stories=None, bind_source=True):
    """A source layer (wear root /World with a plane bound to a grey material) and an overlay
    ``shot.wear.usda`` with a ``wearStory`` variant set per docs/output_contract.md.

    ``stories``: {story: (left colour, right colour) | {"normal": file, "base": colour}}.
    Returns the overlay path.
    """
    stories = {"busy": (RED, GREY), "quiet": (BLUE, GREY)} if stories is None else stories
    source = Usd.Stage.CreateNew(str(folder / "shot.usda"))
    UsdGeom.SetStageUpAxis(source, up)
    UsdGeom.SetStageMetersPerUnit(source, meters_per_unit)
    world = UsdGeom.Xform.Define(source, "/World")
    source.SetDefaultPrim(world.GetPrim())
    world.GetPrim().SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["WearAPI"]))
    mesh = _plane(source, "/World/Plane", up=up, scale=scale)
    if bind_source:
        grey = _material(source, "/World/Looks/Grey", base_constant=(0.2, 0.2, 0.2))
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(grey)
    source.Save()

    overlay = Usd.Stage.CreateNew(str(folder / "shot.wear.usda"))
    overlay.GetRootLayer().subLayerPaths.append("./shot.usda")
    UsdGeom.SetStageUpAxis(overlay, up)
    UsdGeom.SetStageMetersPerUnit(overlay, meters_per_unit)
    root = overlay.OverridePrim("/World")
    variant_set = root.GetVariantSets().AddVariantSet("wearStory")
    variant_set.AddVariant("none")
    for story, spec in stories.items():
        variant_set.AddVariant(story)
        variant_set.SetVariantSelection(story)
        with variant_set.GetVariantEditContext():
            if isinstance(spec, dict):
                material = _material(
                    overlay, f"/World/WearMaterials/{story}/Plane",
                    base_constant=spec.get("base"), normal_file=spec.get("normal"),
                )  # fmt: skip
            else:
                file = f"shot_wear/{story}_baseColor.png"
                (folder / "shot_wear").mkdir(exist_ok=True)
                _texture(folder / file, *spec)
                material = _material(overlay, f"/World/WearMaterials/{story}/Plane", base_file=file)
            collection = Usd.CollectionAPI.Apply(root, "wear_Plane")
            collection.CreateIncludesRel().AddTarget("/World/Plane")
            binding = UsdShade.MaterialBindingAPI.Apply(root)
            binding.Bind(
                collection, material, "wear_Plane", UsdShade.Tokens.strongerThanDescendants
            )
    variant_set.SetVariantSelection(sorted(stories)[0] if stories else "none")
    overlay.GetRootLayer().Save()
    return folder / "shot.wear.usda"


def _top_camera(up="Y", half=1.0):
    """Orthographic camera looking straight down at the plane; image x = +X, image up = -front."""
    if up == "Y":
        basis = np.stack([[1, 0, 0], [0, 0, -1], [0, 1, 0]], axis=1).astype(float)
        position = np.array([0, 5.0, 0])
    else:
        basis = np.stack([[1, 0, 0], [0, 1, 0], [0, 0, 1]], axis=1).astype(float)
        position = np.array([0, 0, 5.0])
    window = np.array([-half, half, -half, half]) * 1.5
    return ViewCamera(position, basis, window, orthographic=True)


def _open(path):
    return Usd.Stage.Open(str(path))


# --------------------------------------------------------------------------------------------


def test_stories_are_the_variants_and_selection_stays_in_the_session_layer(tmp_path):
    overlay = build_stage(tmp_path)
    before = overlay.read_bytes(), (tmp_path / "shot.usda").read_bytes()
    stage = _open(overlay)
    assert story_variants(stage) == ["busy", "quiet"]
    assert resolve_stories(stage, "all") == ["none", "busy", "quiet"]
    assert resolve_stories(stage, "quiet,none") == ["quiet", "none"]
    with pytest.raises(StoryError, match="busy, quiet"):
        resolve_stories(stage, "elevator")
    select_story(stage, "quiet")
    material, _ = UsdShade.MaterialBindingAPI(
        stage.GetPrimAtPath("/World/Plane")
    ).ComputeBoundMaterial()
    assert material.GetPath() == "/World/WearMaterials/quiet/Plane"
    select_story(stage, "none")
    material, _ = UsdShade.MaterialBindingAPI(
        stage.GetPrimAtPath("/World/Plane")
    ).ComputeBoundMaterial()
    assert material.GetPath() == "/World/Looks/Grey"
    assert not stage.GetRootLayer().dirty
    stage.Save()  # nothing to save: the selection lives in the session layer
    assert (overlay.read_bytes(), (tmp_path / "shot.usda").read_bytes()) == before


def test_furnace_textured_plane_renders_its_base_colour(tmp_path):
    """Uniform white environment, no key light, Lambert only: radiance = albedo."""
    stage = _open(build_stage(tmp_path))
    select_story(stage, "busy")
    scene = PreviewScene(stage)
    meshes = scene.meshes()
    image = render_image(
        meshes, _top_camera(), width=WIDTH, height=WIDTH, samples=1,
        lighting=Lighting.uniform(1.0, specular=False), images=scene.images,
    )  # fmt: skip
    # the plane spans the middle 2/3 of the frame; s < 0.5 is the image's left half
    left = image[20:28, 12:20].reshape(-1, 3)
    right = image[20:28, 28:36].reshape(-1, 3)
    np.testing.assert_allclose(left, np.broadcast_to(RED, left.shape), atol=0.01)
    np.testing.assert_allclose(right, np.broadcast_to(GREY, right.shape), atol=0.01)
    # outside the plane: the environment itself
    np.testing.assert_allclose(image[1, 1], 1.0, atol=1e-6)


def test_unbound_mesh_renders_neutral_grey(tmp_path):
    stage = _open(build_stage(tmp_path, stories={}, bind_source=False))
    scene = PreviewScene(stage)
    meshes = scene.meshes()
    assert [m.network.material_path for m in meshes] == [""]
    image = render_image(
        meshes, _top_camera(), width=WIDTH, height=WIDTH, samples=1,
        lighting=Lighting.uniform(1.0, specular=False),
    )  # fmt: skip
    np.testing.assert_allclose(image[16:32, 16:32], NEUTRAL_GREY, atol=1e-4)


def test_stories_differ_where_textures_differ_and_match_where_equal(tmp_path):
    stage = _open(build_stage(tmp_path))
    scene = PreviewScene(stage)
    images = {}
    for story in ("busy", "quiet"):
        select_story(stage, story)
        images[story] = render_image(
            scene.meshes(), _top_camera(), width=WIDTH, height=WIDTH, samples=2, seed=3,
            lighting=Lighting.studio((0, 1, 0), _top_camera()), images=scene.images,
        )  # fmt: skip
    busy, quiet = images["busy"], images["quiet"]
    # plane: columns 8..40; texture halves meet at column 24 (bilinear blend within a texel)
    assert np.all(np.abs(busy[10:38, 10:22] - quiet[10:38, 10:22]).max(axis=2) > 0.05)
    np.testing.assert_array_equal(busy[:, 27:], quiet[:, 27:])
    assert busy[20:28, 12:20, 0].mean() > busy[20:28, 12:20, 2].mean()  # red side is red
    assert quiet[20:28, 12:20, 2].mean() > quiet[20:28, 12:20, 0].mean()


def test_normal_map_changes_shading_as_lambert_predicts(tmp_path):
    """A normal map tilting normals towards +s (+X) under a key light from (1, 1, 0)/sqrt 2,
    no environment: brightness goes from cos 45 deg to n.L of the tilted normal."""
    tilted = np.array([0.6, 0.0, 0.8], np.float32)  # tangent space, +Y
    (tmp_path / "maps").mkdir()
    write_texture(tmp_path / "maps/normal.png", np.broadcast_to(tilted, (8, 8, 3)),
                  kind="normal", bit_depth=16)  # fmt: skip
    albedo = (0.5, 0.5, 0.5)
    stories = {"flat": {"base": albedo}, "bumpy": {"base": albedo, "normal": "maps/normal.png"}}
    stage = _open(build_stage(tmp_path, stories=stories))
    scene = PreviewScene(stage)
    light = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    lighting = dataclasses.replace(
        Lighting.uniform(0.0, specular=False), key_direction=light, key_irradiance=(1.0,) * 3
    )
    result = {}
    for story in stories:
        select_story(stage, story)
        result[story] = render_image(
            scene.meshes(), _top_camera(), width=WIDTH, height=WIDTH, samples=1,
            lighting=lighting, images=scene.images,
        )[16:32, 16:32]  # fmt: skip
    tilted_world = np.array([tilted[0], tilted[2], 0.0])  # T = +X, N = +Y
    expected_flat = 0.5 / math.pi * light[1]
    expected_bumpy = 0.5 / math.pi * float(tilted_world @ light)
    np.testing.assert_allclose(result["flat"], expected_flat, rtol=1e-3)
    np.testing.assert_allclose(result["bumpy"], expected_bumpy, rtol=1e-2)
    # in a uniform environment a Lambert surface looks the same whatever its normal
    uniform = Lighting.uniform(1.0, specular=False)
    furnace = []
    for story in stories:
        select_story(stage, story)
        furnace.append(
            render_image(
                scene.meshes(),
                _top_camera(),
                width=16,
                height=16,
                samples=1,
                lighting=uniform,
                images=scene.images,
            )[6:10, 6:10]
        )
    np.testing.assert_allclose(furnace[0], furnace[1], atol=1e-5)


def test_same_seed_same_image_other_seed_other_noise(tmp_path):
    stage = _open(build_stage(tmp_path))

    def render(seed):
        return render_stories(
            stage,
            ["busy"],
            width=WIDTH,
            height=HEIGHT,
            samples=2,
            seed=seed,
            environment_shadows=True,
        )[0][1]

    first = render(7)
    np.testing.assert_array_equal(first, render(7))
    assert not np.array_equal(first, render(8))


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_automatic_camera_frames_the_wear_root(tmp_path, up):
    stage = _open(build_stage(tmp_path, up=up))
    scene = PreviewScene(stage)
    meshes = scene.meshes()
    camera = scene.camera(None, meshes, WIDTH / HEIGHT)
    covered = coverage_mask(meshes, camera, width=WIDTH, height=HEIGHT)
    rows, cols = np.nonzero(covered)
    assert covered[HEIGHT // 2, WIDTH // 2]
    # inside the frame, with a margin, and a sizeable part of it
    assert rows.min() > 0 and cols.min() > 0
    assert rows.max() < HEIGHT - 1 and cols.max() < WIDTH - 1
    assert covered.mean() > 0.15
    # seen from above: the camera is on the up side of the plane
    assert np.dot(camera.position, scene.up) > 0


def test_framing_is_the_same_for_y_up_z_up_and_any_units(tmp_path):
    masks = []
    for index, (up, mpu, scale) in enumerate(
        [("Y", 1.0, 1.0), ("Z", 1.0, 1.0), ("Y", 0.01, 100.0)]
    ):
        folder = tmp_path / str(index)
        folder.mkdir()
        stage = _open(build_stage(folder, up=up, meters_per_unit=mpu, scale=scale))
        scene = PreviewScene(stage)
        meshes = scene.meshes()
        camera = scene.camera(None, meshes, WIDTH / HEIGHT)
        masks.append(coverage_mask(meshes, camera, width=WIDTH, height=HEIGHT))
    for mask in masks[1:]:
        assert np.mean(mask != masks[0]) < 0.01


def test_camera_prim_is_used(tmp_path):
    overlay = build_stage(tmp_path)
    stage = _open(overlay)
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        camera = UsdGeom.Camera.Define(stage, "/Cam")
        camera.AddTranslateOp().Set(Gf.Vec3d(0, 0, 8))  # looks along -Z at the plane's edge
    scene = PreviewScene(stage)
    meshes = scene.meshes()
    view = scene.camera("/Cam", meshes, 1.0)
    np.testing.assert_allclose(view.position, [0, 0, 8])
    np.testing.assert_allclose(view.forward, [0, 0, -1], atol=1e-12)
    # edge-on view of a horizontal plane: it covers (almost) nothing
    assert coverage_mask(meshes, view, width=16, height=16).mean() < 0.1
    with pytest.raises(command.UsdwearError, match="not a Camera"):
        scene.camera("/World", meshes, 1.0)


def test_frame_bounds_holds_the_box_for_any_aspect():
    for aspect in (0.5, 1.0, 2.5):
        camera = frame_bounds([-1, -2, -3], [1, 2, 3], [0, 0, 1], aspect=aspect).fitted(aspect)
        corners = np.array(np.meshgrid([-1, 1], [-2, 2], [-3, 3])).reshape(3, -1).T
        local = (corners - camera.position) @ camera.basis
        x, y = local[:, 0] / -local[:, 2], local[:, 1] / -local[:, 2]
        left, right, bottom, top = camera.window
        assert np.all(-local[:, 2] > 0)
        assert np.all((x > left) & (x < right) & (y > bottom) & (y < top))


def _parse(argv):
    parser = argparse.ArgumentParser()
    command.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(argv)


def test_command_writes_a_labelled_contact_sheet(tmp_path):
    overlay = build_stage(tmp_path)
    out = tmp_path / "sheet.png"
    args = _parse(["preview", str(overlay), "--size", str(WIDTH), str(HEIGHT),
                   "--samples", "1", "-o", str(out)])  # fmt: skip
    assert args.run(args) == 0
    sheet = read_image(out)
    stories = ["none", "busy", "quiet"]
    boxes = tile_boxes(len(stories), (HEIGHT, WIDTH))
    expected = labelled_grid([(s, np.zeros((HEIGHT, WIDTH, 3), np.float32)) for s in stories])
    assert sheet.shape == expected.shape
    labels = []
    for rows, cols, label_rows in boxes:
        tile = sheet[rows, cols]
        assert tile.std() > 0.01  # a picture, not a blank tile
        band = sheet[label_rows, cols]
        text = band.max(axis=2) > 0.5
        assert text.any() and not text.all()
        labels.append(text)
    assert not np.array_equal(labels[1], labels[2])
    # tiles of stories that differ (busy and quiet) differ
    assert not np.array_equal(sheet[boxes[1][0], boxes[1][1]], sheet[boxes[2][0], boxes[2][1]])


def test_command_single_story_and_errors(tmp_path):
    overlay = build_stage(tmp_path)
    out = tmp_path / "busy.png"
    args = _parse(["preview", str(overlay), "--story", "busy", "--size", "24", "16",
                   "--samples", "1", "-o", str(out)])  # fmt: skip
    assert args.run(args) == 0
    assert read_image(out).shape == (16, 24, 3)
    bad = _parse(["preview", str(overlay), "--story", "nope", "-o", str(tmp_path / "x.png")])
    with pytest.raises(StoryError) as error:
        bad.run(bad)
    assert error.value.exit_code == 2
    wrong_suffix = _parse(["preview", str(overlay), "-o", str(tmp_path / "x.jpg")])
    with pytest.raises(command.PreviewUsageError):
        wrong_suffix.run(wrong_suffix)


def test_sheet_background_and_text_levels_are_distinct():
    assert TEXT_VALUE - BACKGROUND > 0.5


def test_surface_network_is_read_as_authored(tmp_path):
    (tmp_path / "maps").mkdir()
    write_texture(tmp_path / "maps/n.png", np.zeros((4, 4, 3)) + [0, 0, 1], kind="normal",
                  bit_depth=16)  # fmt: skip
    stories = {"bumpy": {"base": (0.3, 0.2, 0.1), "normal": "maps/n.png"}}
    stage = _open(build_stage(tmp_path, stories=stories))
    select_story(stage, "bumpy")
    (mesh,) = PreviewScene(stage).meshes()
    network = mesh.network
    assert network.material_path == "/World/WearMaterials/bumpy/Plane"
    np.testing.assert_allclose(network.inputs["diffuseColor"], [0.3, 0.2, 0.1], rtol=1e-6)
    np.testing.assert_allclose(network.inputs["roughness"], [0.6], rtol=1e-6)
    normal = network.inputs["normal"]
    assert normal.path == str(tmp_path / "maps" / "n.png")
    assert (normal.output, normal.source_color_space, normal.varname) == ("rgb", "raw", "st")
    assert (normal.wrap_s, normal.wrap_t) == ("clamp", "clamp")
    np.testing.assert_array_equal(normal.scale, [2, 2, 2, 1])
    np.testing.assert_array_equal(normal.bias, [-1, -1, -1, 0])
    assert network.uv_set == "st"
    assert mesh.geometry.uvs is not None
