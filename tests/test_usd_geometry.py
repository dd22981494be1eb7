"""usdwear.usd.geometry: USD meshes to world-space triangle arrays, and its geometry codes."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from conftest import TEST_DATA
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt

from usdwear.errors import GeometryError
from usdwear.usd.geometry import (
    GEOMETRY_CODES,
    extract_mesh,
    fan_triangulate,
    scene_meshes,
    smooth_corner_normals,
    stage_meters_per_unit,
    stage_up_axis,
)

BAD = TEST_DATA / "bad"
CLEAN = TEST_DATA / "clean"

#: bad fixture -> code extract_mesh raises (warnings raise only with strict=True)
BAD_FIXTURE_CODES = {
    "no_uvs.usda": ("WearMissingUVs", False),
    "uvs_out_of_range.usda": ("WearUVOutOfRange", False),
    "zero_uv_area.usda": ("WearZeroUVArea", False),
    "nan_points.usda": ("WearNonFinitePoints", False),
    "degenerate_mesh.usda": ("WearDegenerateMesh", False),
    "all_holes.usda": ("WearDegenerateMesh", False),
    "bad_topology.usda": ("WearBadTopology", False),
    "index_out_of_range.usda": ("WearBadTopology", False),
    "bad_uv_primvar.usda": ("WearBadPrimvar", False),
    "degenerate_triangles.usda": ("WearDegenerateTriangles", True),
    "time_sampled_points.usda": ("WearTimeSampledPoints", True),
}

UNIT_QUAD = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
QUAD_ST = [(0, 0), (1, 0), (1, 1), (0, 1)]


# ------------------------------------------------------------------ helpers


def new_stage(up_axis: str = "Z", meters_per_unit: float = 1.0) -> Usd.Stage:
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    return stage


def define_mesh(
    stage,
    path,
    points,
    counts,
    indices,
    *,
    st=None,
    st_interpolation=UsdGeom.Tokens.faceVarying,
    st_indices=None,
    orientation=None,
    holes=None,
) -> UsdGeom.Mesh:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    mesh.CreateFaceVertexCountsAttr(list(counts))
    mesh.CreateFaceVertexIndicesAttr(list(indices))
    if orientation is not None:
        mesh.CreateOrientationAttr(orientation)
    if holes is not None:
        mesh.CreateHoleIndicesAttr(list(holes))
    if st is not None:
        primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, st_interpolation
        )
        primvar.Set([Gf.Vec2f(*uv) for uv in st])
        if st_indices is not None:
            primvar.SetIndices(Vt.IntArray(list(st_indices)))
    return mesh


def fixture_mesh(path, load=Usd.Stage.LoadAll) -> tuple[Usd.Stage, Usd.Prim]:
    """Open a fixture; the stage is returned too, a prim dies with its stage."""
    stage = Usd.Stage.Open(str(path), load)
    return stage, stage.GetPrimAtPath("/Asset/Mesh")


def quad_stage(**kwargs) -> tuple[Usd.Stage, Usd.Prim]:
    stage = new_stage()
    mesh = define_mesh(stage, "/Quad", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST, **kwargs)
    return stage, mesh.GetPrim()


def areas(geometry) -> np.ndarray:
    corners = geometry.corner_positions()
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return 0.5 * np.linalg.norm(cross, axis=1)


def world_face_normals(geometry) -> np.ndarray:
    corners = geometry.corner_positions()
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return cross / np.linalg.norm(cross, axis=1, keepdims=True)


def rotation_about_z(degrees: float) -> np.ndarray:
    """(3, 3) rotation for row vectors (p @ R), as USD composes matrices."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


# ------------------------------------------------------------------ triangulation


def test_quad_gives_two_counter_clockwise_triangles_of_total_area_one():
    _, prim = quad_stage()
    geometry = extract_mesh(prim)
    assert geometry.triangles.shape == (2, 3) and geometry.triangles.dtype == np.int32
    assert areas(geometry).sum() == pytest.approx(1.0)
    np.testing.assert_allclose(world_face_normals(geometry), [[0, 0, 1]] * 2, atol=1e-12)
    np.testing.assert_array_equal(geometry.face_indices, [0, 0])
    assert geometry.uvs.shape == (2, 3, 2) and geometry.uvs.dtype == np.float32
    assert geometry.normals.shape == (2, 3, 3) and geometry.normals.dtype == np.float32


def test_pentagon_is_fanned_from_its_first_corner_and_keeps_its_area():
    radius = 2.0
    angles = np.radians(90 + 72 * np.arange(5))
    points = [(radius * math.cos(a), radius * math.sin(a), 0.0) for a in angles]
    stage = new_stage()
    st = [((x / radius + 1) / 2, (y / radius + 1) / 2) for x, y, _ in points]
    mesh = define_mesh(stage, "/Pentagon", points, [5], range(5), st=st)
    geometry = extract_mesh(mesh.GetPrim())
    assert geometry.triangle_count == 3
    assert np.all(geometry.triangles[:, 0] == 0)  # the fan apex
    regular_pentagon_area = 2.5 * radius**2 * math.sin(math.radians(72))
    assert areas(geometry).sum() == pytest.approx(regular_pentagon_area)
    assert np.all(world_face_normals(geometry)[:, 2] > 0.999)


def test_fan_triangulate_counts_and_face_indices():
    corner_ids, faces = fan_triangulate(np.array([3, 4, 5, 2]))
    assert corner_ids.shape == (1 + 2 + 3, 3)
    np.testing.assert_array_equal(faces, [0, 1, 1, 2, 2, 2])
    np.testing.assert_array_equal(corner_ids[1:3], [[3, 4, 5], [3, 5, 6]])  # face 1 starts at 3


def test_hole_faces_are_dropped():
    _, prim = fixture_mesh(BAD / "ngon_holes.usda")
    geometry = extract_mesh(prim)
    np.testing.assert_array_equal(geometry.face_indices, [0, 0, 0])  # the pentagon only
    assert areas(geometry).sum() == pytest.approx(1.25)  # unit square plus its 0.25 roof


def test_left_handed_equals_right_handed_with_reversed_faces():
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0.3), (0, 1, 0), (2, 0, 0.5), (2, 1, 0)]
    faces = [[0, 1, 2, 3], [1, 4, 5, 2]]
    stage = new_stage()
    left = define_mesh(
        stage,
        "/Left",
        points,
        [4, 4],
        sum(faces, []),
        orientation=UsdGeom.Tokens.leftHanded,
        st=[(x / 2, y) for x, y, _ in points],
        st_interpolation=UsdGeom.Tokens.vertex,
    )
    right = define_mesh(
        stage,
        "/Right",
        points,
        [4, 4],
        sum([face[:1] + face[:0:-1] for face in faces], []),
        st=[(x / 2, y) for x, y, _ in points],
        st_interpolation=UsdGeom.Tokens.vertex,
    )
    left_geometry, right_geometry = extract_mesh(left.GetPrim()), extract_mesh(right.GetPrim())
    for face in (0, 1):
        left_normals = world_face_normals(left_geometry)[left_geometry.face_indices == face]
        right_normals = world_face_normals(right_geometry)[right_geometry.face_indices == face]
        np.testing.assert_allclose(left_normals.mean(axis=0), right_normals.mean(axis=0))
    # the left-handed mesh faces -Z: its listed order is counter-clockwise seen from +Z
    assert np.all(world_face_normals(left_geometry)[:, 2] < 0)
    assert areas(left_geometry).sum() == pytest.approx(areas(right_geometry).sum())


def test_left_handed_fixture_faces_plus_z_with_matching_uvs():
    _, prim = fixture_mesh(CLEAN / "left_handed.usda")
    geometry = extract_mesh(prim)
    np.testing.assert_allclose(world_face_normals(geometry), [[0, 0, 1]] * 2, atol=1e-12)
    np.testing.assert_allclose(geometry.normals.reshape(-1, 3), [[0, 0, 1]] * 6, atol=1e-6)
    # the corner reorder carries the face-varying UVs along: here st == (x, y) everywhere
    np.testing.assert_allclose(geometry.uvs, geometry.corner_positions()[..., :2], atol=1e-6)
    assert geometry.orientation == "leftHanded"


def test_degenerate_triangles_are_dropped_with_a_warning(caplog):
    _, prim = fixture_mesh(BAD / "degenerate_triangles.usda")
    with caplog.at_level(logging.WARNING, logger="usdwear.usd.geometry"):
        geometry = extract_mesh(prim)
    np.testing.assert_array_equal(geometry.face_indices, [0, 0])
    assert areas(geometry).sum() == pytest.approx(1.0)
    assert [code for code, _ in geometry.warnings] == ["WearDegenerateTriangles"]
    assert "WearDegenerateTriangles" in caplog.text


# ------------------------------------------------------------------ transforms and stage facts


def test_parent_transform_moves_points_but_not_object_points():
    stage = new_stage()
    parent = UsdGeom.Xform.Define(stage, "/Parent")
    parent.AddTranslateOp().Set(Gf.Vec3d(10, -2, 3))
    parent.AddRotateZOp().Set(90.0)
    mesh = define_mesh(stage, "/Parent/Quad", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST)
    geometry = extract_mesh(mesh.GetPrim())
    local = np.array(UNIT_QUAD, dtype=np.float64)
    np.testing.assert_allclose(geometry.object_points, local)
    np.testing.assert_allclose(
        geometry.points, local @ rotation_about_z(90) + [10, -2, 3], atol=1e-9
    )
    assert areas(geometry).sum() == pytest.approx(1.0)


def test_mirroring_transform_keeps_faces_pointing_outwards():
    stage = new_stage()
    parent = UsdGeom.Xform.Define(stage, "/Mirror")
    parent.AddScaleOp().Set(Gf.Vec3f(-1, 1, 1))
    mesh = define_mesh(stage, "/Mirror/Quad", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST)
    geometry = extract_mesh(mesh.GetPrim())
    # mirroring x leaves a +Z-facing quad facing +Z; without the flip it would face -Z
    np.testing.assert_allclose(world_face_normals(geometry), [[0, 0, 1]] * 2, atol=1e-12)
    assert geometry.mirrored is True


@pytest.mark.parametrize(("axis", "expected"), [("Y", (0, 1, 0)), ("Z", (0, 0, 1))])
def test_up_axis_follows_the_stage(axis, expected):
    stage = new_stage(up_axis=axis)
    mesh = define_mesh(stage, "/Quad", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST)
    np.testing.assert_array_equal(stage_up_axis(stage), expected)
    np.testing.assert_array_equal(extract_mesh(mesh.GetPrim()).up_axis, expected)


def test_meters_per_unit_is_read_from_the_stage():
    stage = new_stage(meters_per_unit=0.01)
    mesh = define_mesh(stage, "/Quad", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST)
    assert stage_meters_per_unit(stage) == pytest.approx(0.01)
    assert extract_mesh(mesh.GetPrim()).meters_per_unit == pytest.approx(0.01)


def test_instance_proxies_extract_with_their_instance_transform():
    stage = new_stage()
    define_mesh(stage, "/Prototype/Quad", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST)
    stage.GetPrimAtPath("/Prototype").SetSpecifier(Sdf.SpecifierClass)
    offsets = {"/A": (5.0, 0.0, 0.0), "/B": (0.0, -7.0, 2.0)}
    for path, offset in offsets.items():
        instance = UsdGeom.Xform.Define(stage, path)
        instance.AddTranslateOp().Set(Gf.Vec3d(*offset))
        instance.GetPrim().GetReferences().AddInternalReference("/Prototype")
        instance.GetPrim().SetInstanceable(True)
    cache = UsdGeom.XformCache()
    found = {}
    for prim in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh):
            assert prim.IsInstanceProxy()
            found[str(prim.GetPath())] = extract_mesh(prim, xform_cache=cache)
    assert set(found) == {"/A/Quad", "/B/Quad"}
    for path, offset in offsets.items():
        geometry = found[path + "/Quad"]
        np.testing.assert_allclose(geometry.points, np.array(UNIT_QUAD) + offset)
        np.testing.assert_allclose(geometry.object_points, UNIT_QUAD)


# ------------------------------------------------------------------ UVs


def test_indexed_face_varying_uvs_equal_the_same_uvs_authored_flat():
    counts, indices = [4, 4], [0, 1, 2, 3, 1, 4, 5, 2]
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
    table = [(0, 0), (0.5, 0), (0.5, 1), (0, 1), (1, 0), (1, 1)]
    st_indices = [0, 1, 2, 3, 1, 4, 5, 2]
    stage = new_stage()
    indexed = define_mesh(
        stage, "/Indexed", points, counts, indices, st=table, st_indices=st_indices
    )
    flat = define_mesh(stage, "/Flat", points, counts, indices, st=[table[i] for i in st_indices])
    np.testing.assert_array_equal(
        extract_mesh(indexed.GetPrim()).uvs, extract_mesh(flat.GetPrim()).uvs
    )


@pytest.mark.parametrize("interpolation", [UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying])
def test_per_point_uvs_equal_the_face_varying_expansion(interpolation):
    stage = new_stage()
    per_point = define_mesh(
        stage, "/PerPoint", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST, st_interpolation=interpolation
    )
    face_varying = define_mesh(stage, "/FaceVarying", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST)
    geometry = extract_mesh(per_point.GetPrim())
    np.testing.assert_array_equal(geometry.uvs, extract_mesh(face_varying.GetPrim()).uvs)
    # for this quad st == (x, y): every corner's UV is its own position
    np.testing.assert_allclose(geometry.uvs, geometry.corner_positions()[..., :2], atol=1e-7)


def test_uniform_usage_primvar_gives_each_triangle_its_face_value():
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
    stage = new_stage()
    mesh = define_mesh(
        stage,
        "/Two",
        points,
        [4, 4],
        [0, 1, 2, 3, 1, 4, 5, 2],
        st=[(x / 2, y) for x, y, _ in points],
        st_interpolation=UsdGeom.Tokens.vertex,
    )
    usage = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "wear:usage", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.uniform
    )
    usage.Set([0.25, 0.75])
    geometry = extract_mesh(mesh.GetPrim())
    expected = np.where(geometry.face_indices == 0, 0.25, 0.75)[:, None].repeat(3, axis=1)
    np.testing.assert_array_equal(geometry.corner_usage, expected.astype(np.float32))


def test_no_usage_primvar_gives_none():
    _, prim = quad_stage()
    assert extract_mesh(prim).corner_usage is None


def test_missing_uv_set_falls_back_to_the_material_reader_varname():
    stage, prim = quad_stage()
    primvars = UsdGeom.PrimvarsAPI(prim)
    primvars.RemovePrimvar("st")
    reader_set = primvars.CreatePrimvar(
        "paintUV", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    reader_set.Set([Gf.Vec2f(*uv) for uv in QUAD_ST])
    decoy = primvars.CreatePrimvar("st0", Sdf.ValueTypeNames.TexCoord2fArray, "constant")
    decoy.Set([Gf.Vec2f(0.5, 0.5)])
    material = UsdShade.Material.Define(stage, "/Looks/Paint")
    reader = UsdShade.Shader.Define(stage, "/Looks/Paint/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    # connected through a material interface input, as DCC exports often do
    interface = material.CreateInput("uvName", Sdf.ValueTypeNames.String)
    interface.Set("paintUV")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).ConnectToSource(interface)
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)
    geometry = extract_mesh(prim)
    assert geometry.uv_set == "paintUV"
    assert geometry.warnings == ()  # the default name was asked for: no warning


def test_fallback_from_an_explicit_uv_set_warns_and_strict_raises():
    stage, prim = quad_stage()
    geometry = extract_mesh(prim, uv_set="bakeUV")
    assert geometry.uv_set == "st"
    assert [code for code, _ in geometry.warnings] == ["WearUVSetFallback"]
    with pytest.raises(GeometryError) as raised:
        extract_mesh(prim, uv_set="bakeUV", strict=True)
    assert raised.value.code == "WearUVSetFallback"


def test_occluders_ignore_uv_problems():
    for name in (
        "no_uvs.usda",
        "uvs_out_of_range.usda",
        "zero_uv_area.usda",
        "bad_uv_primvar.usda",
    ):
        _, prim = fixture_mesh(BAD / name)
        geometry = extract_mesh(prim, require_uvs=False)
        assert geometry.uvs is None and geometry.uv_set is None
        assert areas(geometry).sum() == pytest.approx(1.0)


# ------------------------------------------------------------------ normals


def test_authored_normals_are_used_and_turn_with_the_transform():
    stage = new_stage()
    parent = UsdGeom.Xform.Define(stage, "/Parent")
    parent.AddRotateZOp().Set(90.0)
    mesh = define_mesh(stage, "/Parent/Quad", UNIT_QUAD, [4], [0, 1, 2, 3], st=QUAD_ST)
    tilted = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)  # deliberately not the face normal
    mesh.CreateNormalsAttr([Gf.Vec3f(*tilted)] * 4)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    geometry = extract_mesh(mesh.GetPrim())
    expected = tilted @ rotation_about_z(90)  # (0, 1, 1) / sqrt 2
    np.testing.assert_allclose(geometry.normals.reshape(-1, 3), [expected] * 6, atol=1e-6)
    assert geometry.normals_source == "normals"


def test_normals_primvar_wins_over_the_normals_attribute_and_follows_non_uniform_scale():
    stage = new_stage()
    parent = UsdGeom.Xform.Define(stage, "/Squash")
    parent.AddScaleOp().Set(Gf.Vec3f(1, 1, 4))
    # a 45-degree ramp: its normal must stay perpendicular to the scaled surface
    points = [(0, 0, 0), (1, 0, 1), (1, 1, 1), (0, 1, 0)]
    mesh = define_mesh(stage, "/Squash/Ramp", points, [4], [0, 1, 2, 3], st=QUAD_ST)
    mesh.CreateNormalsAttr([Gf.Vec3f(0, 0, 1)] * 4)  # wrong on purpose: must be ignored
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.uniform
    )
    local_normal = np.array([-1.0, 0.0, 1.0]) / math.sqrt(2.0)
    primvar.Set([Gf.Vec3f(*local_normal)])
    geometry = extract_mesh(mesh.GetPrim())
    assert geometry.normals_source == "primvars:normals"
    np.testing.assert_allclose(
        geometry.normals.reshape(-1, 3), world_face_normals(geometry).repeat(3, axis=0), atol=1e-6
    )


def cube_stage() -> tuple[Usd.Stage, UsdGeom.Mesh]:
    corners = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    st = [
        (0.1 + 0.8 * (i % 4) / 4 + 0.2 * a, 0.1 + 0.2 * (i // 4) + 0.2 * b)
        for i in range(6)
        for a, b in ((0, 0), (1, 0), (1, 1), (0, 1))
    ]
    stage = new_stage()
    mesh = define_mesh(stage, "/Cube", corners, [4] * 6, sum(faces, []), st=st)
    return stage, mesh


def test_computed_normals_of_a_cube_stay_faceted_and_point_outwards():
    _, mesh = cube_stage()
    geometry = extract_mesh(mesh.GetPrim())
    face_normal = world_face_normals(geometry)
    np.testing.assert_allclose(geometry.normals, face_normal[:, None, :].repeat(3, 1), atol=1e-6)
    centre = geometry.corner_positions().mean(axis=1) - 0.5
    assert np.all(np.einsum("ij,ij->i", face_normal, centre) > 0)  # outwards
    assert geometry.normals_source == "computed"


def test_computed_normals_are_smooth_across_a_gentle_uv_seam():
    # two quads folded by 20 degrees, their shared edge split into separate points (a UV seam)
    fold = math.radians(20)
    points = [
        (0, 0, 0),
        (1, 0, 0),
        (1, 1, 0),
        (0, 1, 0),
        (1, 0, 0),
        (1 + math.cos(fold), 0, math.sin(fold)),
        (1 + math.cos(fold), 1, math.sin(fold)),
        (1, 1, 0),
    ]
    normals = smooth_corner_normals(
        np.array(points, dtype=np.float64),
        np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]),
        weld_tolerance=1e-9,
    )
    seam_left = normals[0, 1]  # point 1 of the first quad
    seam_right = normals[2, 0]  # point 4, same position, second quad
    np.testing.assert_allclose(seam_left, seam_right, atol=1e-6)
    # around (1, 0, 0): one flat triangle of area 1/2, two folded ones of area 1/2 each
    folded = np.array([-math.sin(fold), 0, math.cos(fold)])
    expected = 0.5 * np.array([0, 0, 1]) + 1.0 * folded
    np.testing.assert_allclose(seam_left, expected / np.linalg.norm(expected), atol=1e-6)
    np.testing.assert_allclose(normals[1, 2], [0, 0, 1], atol=1e-6)  # far corner stays flat


def test_computed_normals_split_at_a_sharp_edge_but_not_at_a_gentle_one():
    # quad A flat, quad B folded 10 degrees up along x = 1, quad C a wall at y = 0 (90 degrees)
    gentle = math.radians(10)
    far_x = 1 + math.cos(gentle)
    points = np.array(
        [
            (0, 0, 0),
            (1, 0, 0),
            (1, 1, 0),
            (0, 1, 0),  # A
            (far_x, 0, math.sin(gentle)),
            (far_x, 1, math.sin(gentle)),  # B with 1, 2
            (0, 0, -1),
            (1, 0, -1),  # C with 0, 1
        ],
        dtype=np.float64,
    )
    triangles = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2], [0, 7, 1], [0, 6, 7]])
    normals = smooth_corner_normals(points, triangles)
    up, wall = np.array([0, 0, 1.0]), np.array([0, -1.0, 0])
    folded = np.array([-math.sin(gentle), 0, math.cos(gentle)])
    # at point 1: A contributes one triangle (area 1/2), B two (areas 1/2 each), C one (1/2)
    expected = 0.5 * up + 1.0 * folded
    np.testing.assert_allclose(normals[0, 1], expected / np.linalg.norm(expected), atol=1e-6)
    np.testing.assert_allclose(normals[2, 0], normals[0, 1], atol=1e-6)
    np.testing.assert_allclose(normals[4, 2], wall, atol=1e-6)  # the wall keeps its hard edge


def test_uv_indices_out_of_range_raise_bad_primvar():
    _, prim = quad_stage(st_indices=[0, 1, 2, 9])
    with pytest.raises(GeometryError) as raised:
        extract_mesh(prim)
    assert raised.value.code == "WearBadPrimvar"


# ------------------------------------------------------------------ time samples, payloads, codes


def test_time_sampled_points_use_the_earliest_sample_or_the_given_time():
    _, prim = fixture_mesh(BAD / "time_sampled_points.usda")
    earliest = extract_mesh(prim)
    assert earliest.time == 1.0
    np.testing.assert_allclose(earliest.points, UNIT_QUAD)
    assert [code for code, _ in earliest.warnings] == ["WearTimeSampledPoints"]
    late = extract_mesh(prim, time=Usd.TimeCode(10))
    assert areas(late).sum() == pytest.approx(4.0)
    np.testing.assert_allclose(late.points[:, 2], 5.0)


def test_unloaded_payload_raises_until_loaded():
    stage = Usd.Stage.Open(str(BAD / "unloaded_payload.usda"), Usd.Stage.LoadNone)
    with pytest.raises(GeometryError) as raised:
        extract_mesh(stage.GetPrimAtPath("/Asset"))
    assert raised.value.code == "WearUnloadedPayload"
    stage.Load("/Asset")
    assert extract_mesh(stage.GetPrimAtPath("/Asset/Mesh")).triangle_count == 2


@pytest.mark.parametrize("name", sorted(BAD_FIXTURE_CODES))
def test_each_bad_fixture_raises_its_code(name):
    code, only_strict = BAD_FIXTURE_CODES[name]
    _, prim = fixture_mesh(BAD / name)
    if only_strict:
        assert code in [warned for warned, _ in extract_mesh(prim).warnings]
    with pytest.raises(GeometryError) as raised:
        extract_mesh(prim, strict=True)
    assert raised.value.code == code
    assert str(raised.value).startswith("</Asset/Mesh>")
    assert GEOMETRY_CODES[code].fix in str(raised.value)


def test_every_geometry_fixture_is_on_disk():
    # tests/data/bad/ also holds the validate rules' fixtures (tests/test_validate*.py)
    on_disk = {path.name for path in BAD.glob("*.usda")}
    assert set(BAD_FIXTURE_CODES) | {"ngon_holes.usda", "unloaded_payload.usda"} <= on_disk


def test_not_a_mesh_is_refused():
    stage = new_stage()
    xform = UsdGeom.Xform.Define(stage, "/Group")
    with pytest.raises(GeometryError) as raised:
        extract_mesh(xform.GetPrim())
    assert raised.value.code == "WearNotAMesh"


# ------------------------------------------------------------------ the stage as occluders


def test_scene_meshes_reads_visible_render_meshes_and_instance_proxies():
    stage = new_stage()
    quad = {"points": UNIT_QUAD, "counts": [4], "indices": [0, 1, 2, 3]}
    define_mesh(stage, "/World/Floor", **quad)
    UsdGeom.Xform.Define(stage, "/World/Hidden").MakeInvisible()
    hidden = define_mesh(stage, "/World/Hidden/Quad", **quad)
    guide = define_mesh(stage, "/World/Guide", **quad)
    guide.CreatePurposeAttr(UsdGeom.Tokens.guide)
    proxy_group = UsdGeom.Xform.Define(stage, "/World/ProxyGroup")
    proxy_group.CreatePurposeAttr(UsdGeom.Tokens.proxy)
    define_mesh(stage, "/World/ProxyGroup/Quad", **quad)
    define_mesh(stage, "/World/Skipped", **quad)
    define_mesh(stage, "/Prototype/Quad", **quad)
    stage.GetPrimAtPath("/Prototype").SetSpecifier(Sdf.SpecifierClass)
    instance = UsdGeom.Xform.Define(stage, "/World/Instance")
    instance.AddTranslateOp().Set(Gf.Vec3d(0, 0, 3))
    instance.GetPrim().GetReferences().AddInternalReference("/Prototype")
    instance.GetPrim().SetInstanceable(True)
    assert hidden and guide

    meshes = scene_meshes(stage, exclude=["/World/Skipped"])
    by_path = {geometry.prim_path: geometry for geometry in meshes}
    assert list(by_path) == ["/World/Floor", "/World/Instance/Quad"]
    assert all(geometry.uvs is None for geometry in meshes)
    np.testing.assert_allclose(by_path["/World/Instance/Quad"].points[:, 2], 3.0)
    with_proxies = scene_meshes(stage, purposes=("default", "render", "proxy"))
    assert "/World/ProxyGroup/Quad" in {geometry.prim_path for geometry in with_proxies}


def test_scene_meshes_skips_broken_meshes_with_a_warning(caplog):
    stage = Usd.Stage.Open(str(BAD / "nan_points.usda"))
    with caplog.at_level(logging.WARNING, logger="usdwear.usd.geometry"):
        assert scene_meshes(stage) == []
    assert "WearOccluderSkipped" in caplog.text and "WearNonFinitePoints" in caplog.text


def test_scene_meshes_reports_unloaded_payloads(caplog):
    stage = Usd.Stage.Open(str(BAD / "unloaded_payload.usda"), Usd.Stage.LoadNone)
    with caplog.at_level(logging.WARNING, logger="usdwear.usd.geometry"):
        assert scene_meshes(stage) == []
    assert "WearUnloadedPayload" in caplog.text
    stage.Load("/Asset")
    assert [geometry.prim_path for geometry in scene_meshes(stage)] == ["/Asset/Mesh"]
