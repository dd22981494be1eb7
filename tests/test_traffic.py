"""usdwear traffic: footprints in world units, feet on treads, lanes, determinism, bad input."""

from __future__ import annotations

import math

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Sdf, Usd, UsdGeom

import usdwear  # noqa: F401  (registers the wear schemas)
from usdwear.arrays.mesh import MeshGeometry
from usdwear.cli import main
from usdwear.traffic import splat, walkers
from usdwear.traffic.routes import Route
from usdwear.traffic.simulate import TrafficOptions, simulate_traffic
from usdwear.traffic.surfaces import WalkedSurfaces, texel_points

UP = np.array([0.0, 0.0, 1.0])


# -- fixtures ---------------------------------------------------------------------------------
def _quad_mesh(stage, path, corners, uvs):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([tuple(map(float, c)) for c in corners])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    low, high = np.min(corners, 0).astype(float), np.max(corners, 0).astype(float)
    mesh.CreateExtentAttr([tuple(low), tuple(high)])
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    st.Set([tuple(map(float, uv)) for uv in uvs])
    return mesh.GetPrim()


def _curve(stage, path, points, width=0.6, walkers_per_day=None, handrail=False):
    curve = UsdGeom.BasisCurves.Define(stage, path)
    curve.CreateTypeAttr(UsdGeom.Tokens.linear)
    curve.CreateCurveVertexCountsAttr([len(points)])
    curve.CreatePointsAttr([tuple(map(float, p)) for p in points])
    curve.CreateWidthsAttr([width])
    curve.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    curve.CreatePurposeAttr(UsdGeom.Tokens.guide)
    prim = curve.GetPrim()
    prim.ApplyAPI("WearRouteAPI")
    if handrail:
        prim.GetAttribute("wear:handrail").Set(True)
    for story, count in (walkers_per_day or {}).items():
        prim.ApplyAPI("WearStoryAPI", story)
        prim.GetAttribute(f"wear:story:{story}:walkersPerDay").Set(float(count))
    return prim


def floor_stage(path, *, walkers_per_day=None, extra_mesh=False, wall=False):
    """A 6 x 6 m floor (Z up, metres, UVs = the square) with one straight route along x."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Set").GetPrim()
    stage.SetDefaultPrim(root)
    root.ApplyAPI("WearAPI")
    for story in ("busy", "quiet", "packed"):
        root.ApplyAPI("WearStoryAPI", story)
    square = [(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)]
    _quad_mesh(stage, "/Set/Floor", square, [(0, 0), (1, 0), (1, 1), (0, 1)])
    if extra_mesh:  # far from any route
        far = [(10, 10, 0), (11, 10, 0), (11, 11, 0), (10, 11, 0)]
        _quad_mesh(stage, "/Set/Far", far, [(0, 0), (1, 0), (1, 1), (0, 1)])
    if wall:  # the plane y = 1 facing -y, 2 m tall, UVs (x, z)
        corners = [(-3, 1, 0), (-3, 1, 2), (3, 1, 2), (3, 1, 0)]
        _quad_mesh(stage, "/Set/Wall", corners, [(0, 0), (0, 1), (1, 1), (1, 0)])
    UsdGeom.Scope.Define(stage, "/Set/Routes")
    _curve(stage, "/Set/Routes/Walk", [(-2.5, 0, 0.01), (2.5, 0, 0.01)], 0.6, walkers_per_day)
    stage.GetRootLayer().Save()
    return path


def read_png(path) -> np.ndarray:
    image = oiio.ImageInput.open(str(path))
    assert image is not None, oiio.geterror()
    spec = image.spec()
    assert spec.format == oiio.TypeDesc(oiio.UINT16) and spec.nchannels == 1
    pixels = np.asarray(image.read_image(oiio.FLOAT))[..., 0]
    image.close()
    return pixels


def plane_geometry(size=2.0, uvs=None) -> MeshGeometry:
    """A ``size`` m square at z = 0 centred on the origin; UVs default to the square."""
    h = size / 2
    points = np.array([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], dtype=np.float64)
    triangles = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    corner_uvs = (
        np.array([(0, 0), (1, 0), (1, 1), (0, 1)], dtype=np.float32) if uvs is None else uvs
    )
    return MeshGeometry(
        prim_path="/Plane",
        points=points,
        triangles=triangles,
        uvs=corner_uvs[triangles],
        normals=np.tile(UP, (2, 3, 1)).astype(np.float32),
        object_points=points,
        up_axis=UP,
        meters_per_unit=1.0,
        face_indices=np.array([0, 0], dtype=np.int32),
    )


# -- the footprint splat -----------------------------------------------------------------------
def _one_step_map(geometry, resolution, centre, heading):
    field = splat.ContactField([splat.footprint_contacts([centre], [heading], [1.0], UP)], UP)
    texels = texel_points(geometry, resolution)
    density = field.density(texels.position)
    return texels, density


def test_a_single_step_lands_where_it_should_in_world_units():
    geometry = plane_geometry(2.0)
    n = 256  # 2 m over 256 texels: 7.8 mm texels
    centre = np.array([0.3, -0.4, 0.0])
    texels, density = _one_step_map(geometry, n, centre, [1.0, 0.0, 0.0])
    image = texels.expand(density)
    # the hottest texel is the ball's, in the UV layout: u = (x + 1) / 2, t = (y + 1) / 2
    row, col = np.unravel_index(np.argmax(image), image.shape)
    u, t = (col + 0.5) / n, 1.0 - (row + 0.5) / n
    ball = centre[:2] + [walkers.BALL_OFFSET, 0.0]
    assert np.hypot(2 * u - 1 - ball[0], 2 * t - 1 - ball[1]) < 0.02
    # one footstep is one contact: the density integrates to 1 over the floor
    texel_area = (2.0 / n) ** 2
    assert density.sum() * texel_area == pytest.approx(1.0, rel=0.02)
    # a shoe-sized print: about 0.28 m along the foot, 0.1 m across, heel and ball apart
    inside = texels.position[density > 0.05 * density.max()]
    length = np.ptp(inside[:, 0])
    width = np.ptp(inside[:, 1])
    assert 0.22 < length < 0.36 and 0.07 < width < 0.15
    along = texels.position[:, 0] - centre[0]
    on_axis = np.abs(texels.position[:, 1] - centre[1]) < 0.01
    heel = density[on_axis & (np.abs(along - walkers.HEEL_OFFSET) < 0.01)].max()
    arch = density[on_axis & (np.abs(along + 0.015) < 0.01)].max()
    assert heel > 1.2 * arch  # pressure: heel and ball, a lighter arch between


def test_the_footprint_does_not_depend_on_the_uv_layout():
    """The same step on the same plane with the UVs rotated, shrunk and moved: the same
    contacts at the same world positions."""
    step = (np.array([-0.2, 0.25, 0.0]), np.array([0.6, 0.8, 0.0]))
    plain, plain_density = _one_step_map(plane_geometry(2.0), 256, *step)
    squeezed = np.array([(0.7, 0.1), (0.7, 0.5), (0.3, 0.5), (0.3, 0.1)], dtype=np.float32)
    other, other_density = _one_step_map(plane_geometry(2.0, squeezed), 256, *step)
    texel_area_plain = (2.0 / 256) ** 2
    texel_area_other = (2.0 * 2.5 / 256) ** 2  # the UVs cover 0.4 of the square a side
    assert plain_density.sum() * texel_area_plain == pytest.approx(1.0, rel=0.02)
    assert other_density.sum() * texel_area_other == pytest.approx(1.0, rel=0.03)
    peak_plain = plain.position[np.argmax(plain_density)]
    peak_other = other.position[np.argmax(other_density)]
    assert np.linalg.norm(peak_plain - peak_other) < 0.025
    assert other_density.max() == pytest.approx(plain_density.max(), rel=0.08)


def test_the_level_grid_matches_the_gaussian_sum_pair_by_pair():
    rng = np.random.default_rng(3)
    centres = np.column_stack([rng.uniform(-0.5, 0.5, (40, 2)), np.zeros(40)])
    centres[:10, 2] = 0.175  # a tread above: another level
    headings = np.column_stack([np.cos(a := rng.uniform(0, 6.3, 40)), np.sin(a), np.zeros(40)])
    contacts = splat.footprint_contacts(centres, headings, rng.uniform(0.5, 2.0, 40), UP)
    field = splat.ContactField([contacts], UP)
    points = np.column_stack([rng.uniform(-0.6, 0.6, (500, 2)), rng.choice([0, 0.175, 0.01], 500)])
    offset = points[:, None, :] - contacts.centre[None]
    horizontal = np.sum(offset[..., :2] ** 2, axis=2)
    sigma, sigma_up = contacts.sigma, contacts.sigma_up
    exact = np.sum(
        contacts.weight
        / (2 * np.pi * sigma**2)
        * np.exp(-0.5 * horizontal / sigma**2)
        * np.exp(-0.5 * (offset[..., 2] / sigma_up) ** 2),
        axis=1,
    )
    got = field.density(points)
    scale = exact.max()
    assert np.max(np.abs(got - exact)) < 0.03 * scale
    assert np.all(got[exact < 1e-9 * scale] < 1e-3 * scale)


def test_usage_grows_with_contacts_and_saturates():
    contacts = np.array([0.0, 1e3, 1e5, splat.CONTACTS_SCALE, 5e6])
    usage = splat.usage_from_contacts(contacts)
    assert usage[0] == 0.0 and np.all(np.diff(usage) > 0) and usage[-1] < 1.0
    assert usage[3] == pytest.approx(1 - math.exp(-1))


# -- walkers -----------------------------------------------------------------------------------
STAIR_RISE, STAIR_GOING, STAIR_COUNT = 0.175, 0.28, 6


def stair_geometry():
    """Treads and risers of a straight flight climbing +x (Z up, metres), 1.2 m wide."""
    points, triangles = [], []

    def quad(a, b, c, d):
        base = len(points)
        points.extend([a, b, c, d])
        triangles.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]])

    quad((-2, -0.6, 0), (0, -0.6, 0), (0, 0.6, 0), (-2, 0.6, 0))  # floor before the flight
    for k in range(STAIR_COUNT):
        x, z = k * STAIR_GOING, k * STAIR_RISE
        quad((x, -0.6, z), (x, 0.6, z), (x, 0.6, z + STAIR_RISE), (x, -0.6, z + STAIR_RISE))
        far = x + (STAIR_GOING if k < STAIR_COUNT - 1 else 2.0)  # the last tread: a landing
        top = z + STAIR_RISE
        quad((x, -0.6, top), (far, -0.6, top), (far, 0.6, top), (x, 0.6, top))
    points = np.array(points, dtype=np.float64)
    triangles = np.array(triangles, dtype=np.int32)
    uvs = np.zeros((len(triangles), 3, 2), dtype=np.float32)
    return MeshGeometry("/Stairs", points, triangles, uvs, np.zeros((len(triangles), 3, 3)),
                        points, UP, 1.0, np.arange(len(triangles), dtype=np.int32))  # fmt: skip


@pytest.mark.parametrize("climbing", [True, False])
def test_feet_on_stairs_put_the_ball_of_the_foot_near_the_nosing(climbing):
    surfaces = WalkedSurfaces([stair_geometry()], UP, workers=1)
    top = STAIR_COUNT * STAIR_RISE
    line = np.array([[-1.0, 0.0, 0.01], [(STAIR_COUNT - 1) * STAIR_GOING + 1.0, 0.0, top + 0.01]])
    route = Route("/Up" if climbing else "/Down", line if climbing else line[::-1],
                  np.full(2, 0.6), 1.0, False)  # fmt: skip
    n = 200
    steps = walkers.plan_footsteps(
        route, np.ones(n), UP, surfaces.cast_down, np.random.default_rng(5)
    )
    assert steps.missed == 0
    height = steps.ball @ UP
    on_tread = (height > 0.01) & (height < top - 0.01)
    level = np.round(height[on_tread] / STAIR_RISE).astype(int)
    # one foot on every tread per walker
    assert np.bincount(level, minlength=STAIR_COUNT)[1:STAIR_COUNT].tolist() == [n] * (
        STAIR_COUNT - 1
    )
    nosing = (level - 1) * STAIR_GOING  # the front edge of tread `level`
    ball_x = steps.ball[on_tread, 0]
    # the ball lies on the tread, NOSING_INSET inside its nosing, climbing or descending
    inset = ball_x - nosing
    low, high = walkers.NOSING_INSET_RANGE
    assert np.all((inset >= low - 0.01) & (inset <= high + 0.01))
    assert np.mean(inset) == pytest.approx(walkers.NOSING_INSET[0], abs=0.01)
    # and points the way the walker goes
    direction = 1.0 if climbing else -1.0
    assert np.all(steps.forward[on_tread, 0] * direction > 0.9)


def test_walkers_cut_the_inside_of_a_turn():
    # a left turn: along +x, then +y
    points = np.array([[0, 0, 0], [3, 0, 0], [3, 3, 0]], dtype=np.float64)
    track = walkers.resample(Route("/L", points, np.full(3, 0.6), 1.0, False), UP)
    mean, spread = walkers.lane_profile(track, UP)
    corner = np.argmin(np.abs(track.s - 3.0))
    straight = np.argmin(np.abs(track.s - 1.0))
    assert mean[corner] > 0.05  # toward the left, the inside
    assert abs(mean[straight]) < 1e-6
    assert spread[corner] < 0.75 * spread[straight]
    assert spread[straight] == pytest.approx(walkers.LANE_SPREAD * 0.6)


def test_more_people_never_lower_a_walkers_weight_sum():
    assert walkers.walker_weights(0).size == 0
    assert walkers.walker_weights(2.5).tolist() == [1.0, 1.0, 0.5]
    capped = walkers.walker_weights(3 * walkers.MAX_SIMULATED_WALKERS)
    assert capped.size == walkers.MAX_SIMULATED_WALKERS and np.all(capped == 3.0)


# -- the command --------------------------------------------------------------------------------
def _traffic(stage, *extra):
    return main(["traffic", str(stage), "--paths", "/Set/Routes", "--resolution", "128", *extra])


def test_a_lane_is_used_three_times_more_than_a_metre_beside_it(tmp_path):
    stage = floor_stage(tmp_path / "floor.usda", walkers_per_day={"packed": 500})
    assert _traffic(stage, "--story", "busy", "--walkers-per-day", "100", "--days", "10") == 0
    assert _traffic(stage, "--story", "packed", "--days", "10") == 0
    busy = read_png(tmp_path / "maps/traffic/busy/Set__Floor.png")
    packed = read_png(tmp_path / "maps/traffic/packed/Set__Floor.png")
    n = busy.shape[0]
    row_of = {y: int((1 - (y + 3) / 6) * n) for y in (0.0, 1.0)}  # t = (y + 3) / 6
    cols = slice(int(n * 1.5 / 6), int(n * 4.5 / 6))  # x in [-1.5, 1.5], inside the route
    lane, beside = busy[row_of[0.0], cols].mean(), busy[row_of[1.0], cols].mean()
    assert lane > 0.01 and lane >= 3 * beside
    assert packed[row_of[0.0], cols].mean() > busy[row_of[0.0], cols].mean()
    # authored as the story's usage maps, on the root layer
    reopened = Usd.Stage.Open(str(stage))
    floor = reopened.GetPrimAtPath("/Set/Floor")
    assert "WearStoryAPI:busy" in floor.GetAppliedSchemas()
    asset = floor.GetAttribute("wear:story:busy:usageMap").Get()
    assert asset.path == "./maps/traffic/busy/Set__Floor.png"


def test_the_same_seed_gives_the_same_bytes_and_another_seed_others(tmp_path):
    maps = {}
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        folder = tmp_path / name
        folder.mkdir()
        stage = floor_stage(folder / "floor.usda")
        assert _traffic(stage, "--story", "busy", "--days", "2", "--seed", seed) == 0
        maps[name] = (folder / "maps/traffic/busy/Set__Floor.png").read_bytes()
    assert maps["a"] == maps["b"]
    assert maps["a"] != maps["c"]


def test_an_untouched_mesh_gets_no_map_and_o_leaves_the_source_alone(tmp_path, capsys):
    stage = floor_stage(tmp_path / "floor.usda", extra_mesh=True)
    before = stage.read_bytes()
    out = tmp_path / "out" / "traffic.usda"
    out.parent.mkdir()
    assert _traffic(stage, "--story", "busy", "--days", "1", "-o", str(out)) == 0
    assert stage.read_bytes() == before
    printed = capsys.readouterr().out
    assert "no walker touches (no map): /Set/Far" in printed
    assert (tmp_path / "out/maps/traffic/busy/Set__Floor.png").is_file()
    assert not (tmp_path / "out/maps/traffic/busy/Set__Far.png").exists()
    written = Usd.Stage.Open(str(out))
    assert written.GetPrimAtPath("/Set/Floor").GetAttribute("wear:story:busy:usageMap").Get()
    assert not written.GetPrimAtPath("/Set/Far").GetAttribute("wear:story:busy:usageMap")


def test_a_handrail_is_touched_by_hands_along_it(tmp_path):
    path = floor_stage(tmp_path / "hall.usda", wall=True)
    stage = Usd.Stage.Open(str(path))
    _curve(stage, "/Set/Routes/Rail", [(-2.5, 0.99, 0.9), (2.5, 0.99, 0.9)], 0.05, handrail=True)
    stage.GetRootLayer().Save()
    result = simulate_traffic(
        stage, TrafficOptions(story="busy", paths=["/Set/Routes"], days=5, resolution=128)
    )
    assert result.grips > 0
    wall = next(m for m in result.maps if m.mesh_path == "/Set/Wall")
    n = wall.resolution
    column = wall.usage[:, n // 2]  # x = 0; t = z / 2, row 0 at the top (z = 2)
    at_rail = column[int((1 - 0.9 / 2) * n)]
    assert at_rail > 0.0
    assert column[int((1 - 1.5 / 2) * n)] < 0.05 * at_rail  # 0.6 m above the rail
    assert column[int((1 - 0.3 / 2) * n)] < 0.05 * at_rail  # and below


def test_a_route_that_misses_every_mesh_is_named(tmp_path, capsys, caplog):
    path = floor_stage(tmp_path / "floor.usda")
    stage = Usd.Stage.Open(str(path))
    _curve(stage, "/Set/Routes/Ghost", [(20, 20, 0.01), (25, 20, 0.01)])
    stage.GetRootLayer().Save()
    assert _traffic(path, "--story", "busy", "--days", "1") == 0
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("</Set/Routes/Ghost>: route misses every wear mesh" in w for w in warnings)
    assert "miss every wear mesh: /Set/Routes/Ghost" in capsys.readouterr().out


@pytest.mark.parametrize(
    "flags",
    [
        ("--walkers-per-day", "-5"),
        ("--walkers-per-day", "nan"),
        ("--days", "inf"),
        ("--days", "-1"),
    ],
)
def test_negative_or_non_finite_walkers_or_days_are_usage_errors(tmp_path, capsys, flags):
    stage = floor_stage(tmp_path / "floor.usda")
    before = stage.read_bytes()
    assert _traffic(stage, "--story", "busy", *flags) == 2
    assert flags[0] in capsys.readouterr().err
    assert stage.read_bytes() == before
    assert not (tmp_path / "maps").exists()


def test_a_routes_own_negative_walkers_is_a_usage_error_naming_it(tmp_path, capsys):
    stage = floor_stage(tmp_path / "floor.usda", walkers_per_day={"busy": -3})
    assert _traffic(stage, "--story", "busy") == 2
    err = capsys.readouterr().err
    assert "</Set/Routes/Walk> wear:story:busy:walkersPerDay = -3.0" in err


def test_a_prim_without_basis_curves_is_a_named_error(tmp_path, capsys):
    stage = floor_stage(tmp_path / "floor.usda")
    assert main(["traffic", str(stage), "--story", "busy", "--paths", "/Set/Floor"]) == 2
    err = capsys.readouterr().err
    assert "--paths </Set/Floor>: holds no BasisCurves" in err
    assert main(["traffic", str(stage), "--story", "busy", "--paths", "/Set/Nothing"]) == 2
    assert "--paths /Set/Nothing: no such prim" in capsys.readouterr().err


def test_an_unknown_story_is_a_usage_error(tmp_path, capsys):
    stage = floor_stage(tmp_path / "floor.usda")
    assert _traffic(stage, "--story", "crowded") == 2
    assert "--story crowded" in capsys.readouterr().err


def test_a_fine_map_interpolates_contacts_sampled_at_a_third_of_the_footprint_sigma():
    """2 mm texels (1024 over 2 m) are finer than the footprint needs: contacts are sampled
    at 256 (7.8 mm texels) and interpolated; the result matches the direct sum at 1024."""
    from usdwear.traffic.simulate import contact_resolution, usage_map

    geometry = plane_geometry(2.0)
    assert contact_resolution(geometry, 1024) == 256
    assert contact_resolution(geometry, 128) == 128
    rng = np.random.default_rng(11)
    centres = np.column_stack([rng.uniform(-0.6, 0.6, (30, 2)), np.zeros(30)])
    headings = np.column_stack([np.cos(a := rng.uniform(0, 6.3, 30)), np.sin(a), np.zeros(30)])
    weight = np.full(30, 0.5 * splat.CONTACTS_SCALE / 30)
    field = splat.ContactField([splat.footprint_contacts(centres, headings, weight, UP)], UP)
    usage, peak = usage_map(geometry, 1024, field)
    assert usage.shape == (1024, 1024) and usage.dtype == np.float32
    texels = texel_points(geometry, 1024)
    direct = texels.expand(splat.usage_from_contacts(field.density(texels.position)))
    assert peak > 0 and np.max(np.abs(usage - direct)) < 0.03 * direct.max()
