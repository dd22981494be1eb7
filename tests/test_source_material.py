"""Reading the artist's own material into the wear UV space (issue 13, part 2).

Every fixture texture is an analytic function of its own ``st`` (tests/fixtures/
make_source_looks.py), so each network kind is checked against the exact texture value at
the wear texel's point, resampled analytically: mean absolute difference (in sRGB for colour)
and correlation.
"""

from __future__ import annotations

import numpy as np
import pytest
from fixtures import make_source_looks as fx
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from usdwear.arrays.baked import BakedMaps
from usdwear.bake.lookup import lookup_only_maps
from usdwear.files.textures import decode_srgb, encode_srgb, write_texture
from usdwear.source import face_materials, read_source_look, source_inputs_digest
from usdwear.source.filtering import build_mip_texture, sample
from usdwear.usd.geometry import extract_mesh

RESOLUTION = 96


def bake_lookup(geometry, n: int = RESOLUTION) -> BakedMaps:
    """A BakedMaps whose texel lookup is the real one (the other maps are not read here)."""
    return lookup_only_maps(geometry, n)


#: stages opened by read(), kept alive while the test holds their prims
_OPEN_STAGES: list = []


def read(path, prim_path="/Asset/Grid", n: int = RESOLUTION, **kwargs):
    stage = Usd.Stage.Open(str(path))
    _OPEN_STAGES[:] = [stage]
    prim = stage.GetPrimAtPath(prim_path)
    geometry = extract_mesh(prim)
    return read_source_look(prim, geometry, bake_lookup(geometry, n), **kwargs), prim


def wear_st(n: int = RESOLUTION):
    """(N, N) s and t of each wear texel centre (the grid's st is the wear UV set)."""
    s = (np.arange(n) + 0.5) / n
    t = 1.0 - (np.arange(n) + 0.5) / n
    return np.meshgrid(s, t)


def transformed(s, t, transform=fx.TRANSFORM):
    """UsdTransform2d: scale, then rotate counter-clockwise, then translate."""
    angle = np.radians(transform["rotation"])
    x, y = s * transform["scale"][0], t * transform["scale"][1]
    return (
        np.cos(angle) * x - np.sin(angle) * y + transform["translation"][0],
        np.sin(angle) * x + np.cos(angle) * y + transform["translation"][1],
    )


def mean_abs(a, b) -> float:
    return float(np.mean(np.abs(np.asarray(a) - np.asarray(b))))


def min_correlation(a, b) -> float:
    a = np.asarray(a).reshape(-1, np.asarray(a).shape[-1] if np.ndim(a) == 3 else 1)
    b = np.asarray(b).reshape(a.shape)
    return min(float(np.corrcoef(a[:, c], b[:, c])[0, 1]) for c in range(a.shape[1]))


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    return fx.build_all(tmp_path_factory.mktemp("source_looks"))


# ------------------------------------------------------------------ UsdPreviewSurface
def test_textured_preview_surface_reproduces_its_textures(assets):
    look, _ = read(assets["textured"])
    s, t = wear_st()
    assert look.warnings == []
    # diffuse: sRGB texture through UsdTransform2d (repeat)
    expected = fx.diffuse_stored(*transformed(s, t))
    got = encode_srgb(look.base_color)
    assert mean_abs(got, expected) < 0.02
    assert min_correlation(got, expected) >= 0.95
    # without the transform it would not match: the transform was applied
    assert min_correlation(got, fx.diffuse_stored(s, t)) < 0.5
    # packed occlusion / roughness / metallic, read through st1 = (t, 1 - s)
    packed = fx.packed_stored(t, 1.0 - s)
    for channel, values in enumerate([look.occlusion, look.roughness, look.metallic]):
        assert mean_abs(values, packed[..., channel]) < 0.02
        assert min_correlation(values, packed[..., channel]) >= 0.95
    # normals: unit tangent-space vectors that follow the map
    normal = fx.tangent_normal(s, t)
    assert np.allclose(np.linalg.norm(look.normal, axis=2), 1.0, atol=1e-5)
    assert min_correlation(look.normal[..., 0], normal[..., 0]) >= 0.9
    assert mean_abs(look.normal, normal) < 0.02
    assert np.allclose(look.opacity, 1.0)


def test_second_uv_set_is_sampled_at_its_own_uvs(assets):
    look, _ = read(assets["textured"])
    s, t = wear_st()
    # roughness = 0.15 + 0.7 * st1.s and st1.s = t: it runs along t, not along s
    assert min_correlation(look.roughness, t) > 0.99
    assert abs(min_correlation(look.roughness, s)) < 0.05


@pytest.mark.parametrize("space", ["sRGB", "raw", "auto"])
def test_source_colour_space_is_honoured(tmp_path, space):
    path = fx.make_textured(
        tmp_path, name=f"cs_{space}", diffuse_colour_space=space, transform=None
    )
    look, _ = read(path)
    stored = fx.diffuse_stored(*wear_st())
    expected = stored if space == "raw" else decode_srgb(stored)
    assert mean_abs(look.base_color, expected) < 0.01
    other = decode_srgb(stored) if space == "raw" else stored
    assert mean_abs(look.base_color, other) > 0.1


#: value of the ramp r = s at texture coordinate x for each wrap mode
WRAPPED = {
    "repeat": lambda x: np.mod(x, 1.0),
    "clamp": lambda x: np.clip(x, 0.0, 1.0),
    "mirror": lambda x: 1.0 - np.abs(np.mod(x, 2.0) - 1.0),
    "black": lambda x: np.where((x >= 0.0) & (x <= 1.0), x, 0.0),
}


@pytest.mark.parametrize("mode", sorted(WRAPPED))
def test_wrap_modes(tmp_path, mode):
    transform = {"scale": (2.0, 2.0), "rotation": 0.0, "translation": (-0.5, -0.5)}
    path = fx.make_textured(
        tmp_path,
        name=f"wrap_{mode}",
        diffuse_colour_space="raw",
        diffuse_wrap=(mode, mode),
        transform=transform,
        diffuse_function=fx.gradient_stored,
    )
    look, _ = read(path)
    s, t = wear_st()
    x, y = 2.0 * s - 0.5, 2.0 * t - 0.5
    # away from the jumps at the texture's borders (a filter footprint wide)
    calm = (np.abs(x - np.round(x)) > 0.04) & (np.abs(y - np.round(y)) > 0.04)
    expected_r, expected_g = WRAPPED[mode](x), WRAPPED[mode](y)
    if mode == "black":  # black is black in every channel
        outside = (x < 0) | (x > 1) | (y < 0) | (y > 1)
        expected_r, expected_g = np.where(outside, 0.0, x), np.where(outside, 0.0, y)
    assert mean_abs(look.base_color[..., 0][calm], expected_r[calm]) < 0.01
    assert mean_abs(look.base_color[..., 1][calm], expected_g[calm]) < 0.01


def test_geom_subsets_each_keep_their_own_material(assets):
    look, prim = read(assets["subsets"])
    s, t = wear_st()
    quads = fx.GRID_QUADS
    face = np.floor(t * quads).astype(int) * quads + np.floor(s * quads).astype(int)
    inside = (np.abs(s * quads - np.round(s * quads)) > 0.05) & (
        np.abs(t * quads - np.round(t * quads)) > 0.05
    )
    names = fx.subset_of_face(face)
    expected = fx.display_colour(face)
    for name, colour in fx.SUBSET_COLOURS.items():
        if colour is not None:
            expected[names == name] = colour
    assert np.abs(look.base_color[inside] - expected[inside]).max() < 1e-4
    assert "/Asset/Looks/Grey" not in look.materials  # every face is in a subset
    assert sorted(look.materials) == [
        "/Asset/Looks/BottomLeft",
        "/Asset/Looks/DisplayColor",
        "/Asset/Looks/TopRight",
    ]
    face_material, paths = face_materials(prim)
    assert len(face_material) == quads * quads and (face_material >= 0).all()


@pytest.mark.parametrize("interpolation", ["vertex", "faceVarying", "constant"])
def test_display_color_reader_of_any_interpolation(tmp_path, interpolation):
    stage = Usd.Stage.CreateNew(str(tmp_path / "dc.usda"))
    mesh = fx.define_grid(stage, "/Asset/Grid")
    steps = np.linspace(0.0, 1.0, fx.GRID_QUADS + 1)
    vs, vt = np.meshgrid(steps, steps)
    colour = np.stack([vs, vt, np.full_like(vs, 0.5)], -1).reshape(-1, 3)  # linear in st
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "displayColor", Sdf.ValueTypeNames.Color3fArray, interpolation
    )
    if interpolation == "constant":
        primvar.Set([Gf.Vec3f(0.3, 0.6, 0.1)])
    else:
        primvar.Set([Gf.Vec3f(*c) for c in colour])
        if interpolation == "faceVarying":
            primvar.SetIndices(mesh.GetFaceVertexIndicesAttr().Get())
    _bind_display_color_material(stage, mesh)
    stage.Save()
    look, _ = read(tmp_path / "dc.usda")
    s, t = wear_st()
    expected = (
        np.broadcast_to([0.3, 0.6, 0.1], s.shape + (3,))
        if interpolation == "constant"
        else np.stack([s, t, np.full_like(s, 0.5)], -1)
    )
    assert np.abs(look.base_color - expected).max() < 1e-4


# ------------------------------------------------------------------ MaterialX
def test_inline_materialx_network(assets):
    look, _ = read(assets["inline_mtlx"])
    s, t = wear_st()
    assert look.warnings == []
    # the mtlx context wins over the grey universal surface of the same material
    expected = fx.diffuse_stored(s, t)
    got = encode_srgb(look.base_color / fx.INLINE_FACTOR)
    assert mean_abs(got, expected) < 0.02
    assert min_correlation(got, expected) >= 0.95
    assert mean_abs(look.roughness, fx.packed_stored(s, t)[..., 1]) < 0.02
    assert np.allclose(look.metallic, 0.25)
    assert min_correlation(look.normal[..., 0], fx.tangent_normal(s, t)[..., 0]) >= 0.9
    assert np.allclose(np.linalg.norm(look.normal, axis=2), 1.0, atol=1e-5)


def test_universal_context_when_asked(assets):
    look, _ = read(assets["inline_mtlx"], contexts=("",))
    assert np.allclose(look.base_color, 0.5)


@pytest.mark.parametrize("source_asset", [False, True], ids=["reference", "sourceAsset"])
def test_mtlx_document(tmp_path, source_asset):
    path = fx.make_knight(tmp_path, source_asset=source_asset)
    look, _ = read(path, "/Asset/Knight")
    s, t = wear_st()
    assert look.warnings == []
    expected = fx.diffuse_stored(s, t)
    got = encode_srgb(look.base_color)
    assert mean_abs(got, expected) < 0.02
    assert min_correlation(got, expected) >= 0.95
    assert mean_abs(look.roughness, fx.packed_stored(s, t)[..., 1]) < 0.02
    assert np.allclose(look.metallic, 0.1)
    assert min_correlation(look.normal[..., 0], fx.tangent_normal(s, t)[..., 0]) >= 0.9
    assert str(tmp_path / "knight.mtlx") in look.files


def test_mtlx_colour_space_goes_through_opencolorio(tmp_path):
    import PyOpenColorIO as OCIO

    s, t = wear_st(64)
    size = 64
    texture = np.stack([0.2 + 0.6 * s, 0.7 - 0.5 * t, np.full_like(s, 0.3)], -1)
    write_texture(
        tmp_path / "acescg.exr", texture.astype(np.float32), kind="data", bit_depth="float"
    )
    stage = Usd.Stage.CreateNew(str(tmp_path / "aces.usda"))
    mesh = fx.define_grid(stage, "/Asset/Grid")
    material = UsdShade.Material.Define(stage, "/Asset/Looks/Aces")
    surface = fx._shader(stage, "/Asset/Looks/Aces/Surface", "ND_open_pbr_surface_surfaceshader")
    material.CreateSurfaceOutput("mtlx").ConnectToSource(
        surface.CreateOutput("out", Sdf.ValueTypeNames.Token)
    )
    image = fx._shader(stage, "/Asset/Looks/Aces/Image", "ND_image_color3")
    file_input = image.CreateInput("file", Sdf.ValueTypeNames.Asset)
    file_input.Set("./acescg.exr")
    file_input.GetAttr().SetColorSpace("acescg")
    surface.CreateInput("base_color", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        image.CreateOutput("out", Sdf.ValueTypeNames.Color3f)
    )
    fx._bind(mesh.GetPrim(), material)
    stage.Save()
    look, _ = read(tmp_path / "aces.usda", n=size)
    config = OCIO.Config.CreateFromFile("ocio://default")
    processor = config.getProcessor("ACEScg", "lin_rec709_scene").getDefaultCPUProcessor()
    expected = np.ascontiguousarray(texture, dtype=np.float32).reshape(-1)
    processor.applyRGB(expected)
    expected = expected.reshape(texture.shape)
    assert mean_abs(look.base_color, expected) < 0.005
    assert mean_abs(look.base_color, texture) > 0.02  # it was converted


# ------------------------------------------------------------------ warnings and fallbacks
def test_unsupported_node_warns_with_prim_and_node(tmp_path):
    path = fx.make_textured(tmp_path, transform=None)
    stage = Usd.Stage.Open(str(path))
    noise = fx._shader(stage, "/Asset/Looks/Painted/Noise", "ND_noise2d_color3")
    surface = UsdShade.Shader.Get(stage, "/Asset/Looks/Painted/Surface")
    surface.GetInput("diffuseColor").ConnectToSource(
        noise.CreateOutput("out", Sdf.ValueTypeNames.Color3f)
    )
    stage.Save()
    look, _ = read(path)
    assert np.allclose(look.base_color, (0.25, 0.5, 0.75))  # the constant authored on the input
    [warning] = [w for w in look.warnings if "Noise" in w]
    assert "</Asset/Looks/Painted/Noise>" in warning and "ND_noise2d_color3" in warning
    assert "</Asset/Looks/Painted/Surface>" in warning and "diffuseColor" in warning


def test_missing_file_warns_and_uses_the_constant(tmp_path):
    path = fx.make_textured(tmp_path, transform=None)
    (tmp_path / "textured_diffuse.png").unlink()
    look, _ = read(path)
    assert np.allclose(look.base_color, (0.25, 0.5, 0.75))
    [warning] = [w for w in look.warnings if "diffuseColor" in w]
    assert "</Asset/Looks/Painted/Diffuse>" in warning and "textured_diffuse.png" in warning
    assert "missing" in warning
    # the other textures are still read
    assert look.roughness.std() > 0.1


def test_missing_file_uses_the_texture_fallback_when_authored(tmp_path):
    path = fx.make_textured(tmp_path, transform=None)
    (tmp_path / "textured_diffuse.png").unlink()
    stage = Usd.Stage.Open(str(path))
    texture = UsdShade.Shader.Get(stage, "/Asset/Looks/Painted/Diffuse")
    texture.CreateInput("fallback", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(0.1, 0.2, 0.3, 1))
    stage.Save()
    look, _ = read(path)
    assert np.allclose(look.base_color, (0.1, 0.2, 0.3))
    assert any("Diffuse" in w and "fallback" in w for w in look.warnings)


def test_unresolved_mtlx_document_and_unknown_surface_warn(tmp_path):
    path = fx.make_knight(tmp_path)
    (tmp_path / "knight.mtlx").unlink()
    look, _ = read(path, "/Asset/Knight")
    assert np.allclose(look.base_color, 0.18) and look.normal is None
    assert any("/MaterialX/Materials/M_knight" in w and ".mtlx" in w for w in look.warnings)

    stage = Usd.Stage.CreateNew(str(tmp_path / "gltf.usda"))
    mesh = fx.define_grid(stage, "/Asset/Grid")
    material = UsdShade.Material.Define(stage, "/Asset/Looks/Gltf")
    surface = fx._shader(stage, "/Asset/Looks/Gltf/Surface", "ND_gltf_pbr_surfaceshader")
    material.CreateSurfaceOutput("mtlx").ConnectToSource(
        surface.CreateOutput("out", Sdf.ValueTypeNames.Token)
    )
    fx._bind(mesh.GetPrim(), material)
    stage.Save()
    look, _ = read(tmp_path / "gltf.usda")
    assert np.allclose(look.roughness, 0.5)
    assert any("</Asset/Looks/Gltf/Surface>" in w and "ND_gltf_pbr" in w for w in look.warnings)


# ------------------------------------------------------------------ filtering, digest
def test_a_fine_checker_is_filtered_not_point_sampled(tmp_path):
    size = 256
    rows, columns = np.indices((size, size))
    checker = ((rows + columns) % 2).astype(np.float32)
    mip = build_mip_texture(np.repeat(checker[..., None], 3, axis=2))
    st = np.random.default_rng(7).random((4096, 2))
    step = np.zeros_like(st)
    point = sample(mip, st, step, step)
    footprint = sample(mip, st, step + [1 / 64, 0], step + [0, -1 / 64])
    assert point.std() > 0.15  # a point sample sees single checker squares
    assert abs(footprint.mean() - 0.5) < 0.01 and footprint.std() < 0.02
    # a long thin footprint along s is averaged along its length (anisotropic taps)
    ramp = build_mip_texture(np.tile(np.linspace(0, 1, size, dtype=np.float32), (size, 1)))
    thin = sample(ramp, np.array([[0.5, 0.5]]), np.array([[0.5, 0.0]]), np.array([[0.0, 1e-3]]))
    assert abs(float(thin[0, 0]) - 0.5) < 0.01


def test_inputs_digest_follows_what_the_look_reads(tmp_path):
    path = fx.make_textured(tmp_path, transform=None)
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath("/Asset/Grid")
    first = source_inputs_digest(prim)
    assert source_inputs_digest(prim) == first
    # texture bytes
    fx.write_image(tmp_path / "packed_orm.png", lambda s, t: fx.packed_stored(t, s))
    changed_file = source_inputs_digest(prim)
    assert changed_file != first
    # an authored value
    UsdShade.Shader.Get(stage, "/Asset/Looks/Painted/Surface").GetInput("diffuseColor").Set(
        Gf.Vec3f(0.1, 0.1, 0.1)
    )
    changed_value = source_inputs_digest(prim)
    assert changed_value not in (first, changed_file)
    # a primvar a reader names
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st1")
    primvar.Set([Gf.Vec2f(0.5, 0.5)] * len(primvar.Get()))
    assert source_inputs_digest(prim) != changed_value


def test_face_varying_primvar_on_a_left_handed_mesh_with_a_dropped_face(tmp_path):
    """The triangles' face-vertex corners are rebuilt as extraction made them: winding flipped
    for leftHanded, a zero-area face (first, so every later corner would shift) dropped."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "lh.usda"))
    mesh = fx.define_grid(stage, "/Asset/Grid")
    mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    counts = list(mesh.GetFaceVertexCountsAttr().Get())
    indices = list(mesh.GetFaceVertexIndicesAttr().Get())
    mesh.GetFaceVertexCountsAttr().Set([3, *counts])  # points 0, 1, 2 lie on one line
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, *indices])
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    st.SetIndices([0, 1, 2, *st.GetIndices()])
    points = np.asarray(mesh.GetPointsAttr().Get())
    corner_points = points[[0, 1, 2, *indices]]
    colour = np.column_stack(
        [corner_points[:, 0] / 100, -corner_points[:, 2] / 100, np.full(len(corner_points), 0.5)]
    )
    colour[:3] = (1.0, 0.0, 1.0)  # the dropped face's corners must never show
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "displayColor", Sdf.ValueTypeNames.Color3fArray, "faceVarying"
    )
    primvar.Set([Gf.Vec3f(*c) for c in colour])
    _bind_display_color_material(stage, mesh)
    stage.Save()
    look, prim = read(tmp_path / "lh.usda")
    s, t = wear_st()
    assert np.abs(look.base_color - np.stack([s, t, np.full_like(s, 0.5)], -1)).max() < 1e-4


def test_normal_map_without_scale_and_bias_is_decoded_with_a_warning(tmp_path):
    path = fx.make_textured(tmp_path, transform=None)
    stage = Usd.Stage.Open(str(path))
    normal = UsdShade.Shader.Get(stage, "/Asset/Looks/Painted/Normal")
    for name in ("scale", "bias"):
        normal.GetPrim().RemoveProperty(f"inputs:{name}")
    stage.Save()
    look, _ = read(path)
    s, t = wear_st()
    assert mean_abs(look.normal, fx.tangent_normal(s, t)) < 0.02
    assert any("</Asset/Looks/Painted/Normal>" in w and "bias" in w for w in look.warnings)


def test_a_document_with_one_material_of_another_name_is_read_with_a_warning(tmp_path):
    path = fx.make_knight(tmp_path)
    document = tmp_path / "knight.mtlx"
    document.write_text(document.read_text().replace("M_knight", "M_horse"))
    look, _ = read(path, "/Asset/Knight")
    [warning] = look.warnings
    assert "M_knight" in warning and "M_horse" in warning and "defaults" not in warning
    assert min_correlation(encode_srgb(look.base_color), fx.diffuse_stored(*wear_st())) > 0.95


def _bind_display_color_material(stage, mesh) -> None:
    """Bind ``mesh`` a UsdPreviewSurface whose diffuseColor reads ``displayColor``."""
    material = UsdShade.Material.Define(stage, "/Asset/Looks/DC")
    surface = fx._preview_constant(stage, material, None)
    reader = fx._shader(stage, "/Asset/Looks/DC/Read", "UsdPrimvarReader_float3")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        reader.CreateOutput("result", Sdf.ValueTypeNames.Float3)
    )
    fx._bind(mesh.GetPrim(), material)
