"""Automatic UVs never split a polygon (issue 24, part 1): every face's corners land in one
chart, so the unwrap is authored faceVarying on the mesh's own polygons. Checked on meshes
built to break xatlas's triangle charts: folded quads of a sculpt, long thin quads round a
cylinder with n-gon caps, a concave star-shaped cap."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from usdwear.bake import unwrap_polygons
from usdwear.bake.unwrap import automatic_uvs
from usdwear.bake.uv_raster import check_resolution, overlap_fraction
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.auto_uv import AUTO_UV_PRIMVAR, OVERLAP_TOLERANCE
from usdwear.schema import settings


def _sculpt(columns=64, rows=32, bumps=0.1, seed=0):
    """A lumpy quad sphere: its quads fold along a diagonal, where xatlas cuts charts."""
    rng = np.random.default_rng(seed)
    theta = np.linspace(0, np.pi, rows + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, columns, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    ring *= 1 + bumps * rng.standard_normal((len(ring), 1))
    points = np.concatenate([ring, [[0, 0, 1], [0, 0, -1]]])
    top, bottom = len(points) - 2, len(points) - 1
    faces = []
    for i in range(rows - 2):
        for j in range(columns):
            a, b = i * columns + j, i * columns + (j + 1) % columns
            faces.append([a, a + columns, b + columns, b])
    last = (rows - 2) * columns
    faces += [[top, j, (j + 1) % columns] for j in range(columns)]
    faces += [[bottom, last + (j + 1) % columns, last + j] for j in range(columns)]
    return points, faces


def _capped_cylinder(segments=256, height=3.0, radius=0.02, star=False):
    """Long thin quads round a cylinder, closed by two n-gon caps (star: a concave cap)."""
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    reach = np.where(np.arange(segments) % 2, 0.5, 1.0) if star else np.ones(segments)
    ring = np.stack([radius * reach * np.cos(angle), radius * reach * np.sin(angle)], -1)
    points = np.concatenate(
        [np.c_[ring, np.zeros(segments)], np.c_[ring, np.full(segments, height)]]
    )
    faces = [[i, (i + 1) % segments, segments + (i + 1) % segments, segments + i]
             for i in range(segments)]  # fmt: skip
    faces += [list(range(segments))[::-1], list(range(segments, 2 * segments))]
    return points, faces


def _fan(faces):
    """(triangles, face-vertex ids of their corners) of a fan triangulation."""
    triangles, corners, first = [], [], 0
    for face in faces:
        for j in range(1, len(face) - 1):
            triangles.append([face[0], face[j], face[j + 1]])
            corners.append([first, first + j, first + j + 1])
        first += len(face)
    return np.array(triangles), np.array(corners)


def _split(corners, uvs) -> int:
    return len(
        unwrap_polygons.split_polygons(corners, uvs, unwrap_polygons.polygon_groups(corners))
    )


MESHES = {
    "folded quads": lambda: _sculpt(),
    "thin quads, n-gon caps": lambda: _capped_cylinder(),
    "concave star cap": lambda: _capped_cylinder(segments=40, radius=0.3, star=True),
}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_every_polygon_lies_whole_in_one_chart(name):
    points, faces = MESHES[name]()
    triangles, corners = _fan(faces)
    uvs = automatic_uvs(points, triangles, corners=corners)
    assert _split(corners, uvs) == 0
    assert uvs.dtype == np.float32 and uvs.min() >= 0.0 and uvs.max() <= 1.0
    checked = uvs
    if name == "concave star cap":
        # a fan of a concave polygon overlaps itself on the surface (USD triangulates by fans
        # too): laid flat whole, it overlaps in UV just as much; the rest must not
        checked = uvs[: -2 * (len(faces[-1]) - 2)]
    resolution = check_resolution(len(triangles))
    assert overlap_fraction(checked, resolution=resolution) <= OVERLAP_TOLERANCE
    # the same bytes again (the unwrap is cached by content)
    assert automatic_uvs(points, triangles, corners=corners).tobytes() == uvs.tobytes()


def test_the_folded_sculpt_breaks_triangle_charts():
    # the test above means something: xatlas alone cuts hundreds of these quads
    points, faces = _sculpt()
    triangles, corners = _fan(faces)
    assert _split(corners, automatic_uvs(points, triangles)) > 100


def test_an_unsplit_layout_is_xatlass_own():
    # polygons xatlas keeps whole: the layout is not touched (the same bytes as before)
    points, faces = _sculpt(bumps=0.0)
    triangles, corners = _fan(faces)
    alone = automatic_uvs(points, triangles)
    assert _split(corners, alone) == 0
    assert automatic_uvs(points, triangles, corners=corners).tobytes() == alone.tobytes()


def test_a_folded_polygon_detached_keeps_its_shape():
    # one quad folded 90 degrees along its diagonal: laid flat, both triangles keep their
    # true edge lengths and neither is turned over
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1]], float)
    triangles, corners = np.array([[0, 1, 2], [0, 2, 3]]), np.array([[0, 1, 2], [0, 2, 3]])
    before = 0.1 * points[triangles][..., :2] + 0.3  # some layout: its scale is kept
    uvs = unwrap_polygons.detach(points, triangles, corners, before, [np.arange(2)])
    scale = np.linalg.norm(uvs[0, 0] - uvs[0, 1])  # the first edge is 1 m long
    assert scale > 0
    for t in range(2):
        p, uv = points[triangles[t]], uvs[t]
        for a, b in ((0, 1), (1, 2), (2, 0)):
            ratio = np.linalg.norm(uv[a] - uv[b]) / np.linalg.norm(p[a] - p[b])
            assert ratio == pytest.approx(scale, rel=1e-9)
        (ax, ay), (bx, by), (cx, cy) = uv
        assert (bx - ax) * (cy - ay) - (by - ay) * (cx - ax) > 0
    assert np.allclose(uvs[0, 0], uvs[1, 0]) and np.allclose(uvs[0, 2], uvs[1, 1])


def test_a_folded_quad_mesh_without_uvs_processes_and_authors_one_uv_per_face_vertex(tmp_path):
    points, faces = _sculpt(columns=24, rows=12, bumps=0.12)
    shot = tmp_path / "shot.usda"
    stage = Usd.Stage.CreateNew(str(shot))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    mesh = UsdGeom.Mesh.Define(stage, "/Asset/Rock")
    mesh.CreatePointsAttr([tuple(map(float, p)) for p in points])
    mesh.CreateFaceVertexCountsAttr([len(f) for f in faces])
    mesh.CreateFaceVertexIndicesAttr([int(i) for f in faces for i in f])
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Asset"))
    settings.apply_wear(stage.GetPrimAtPath("/Asset"), resolution=64)
    settings.apply_story(stage.GetPrimAtPath("/Asset"), "busy", usage_scale=1.0)
    stage.Save()
    result = process(shot, ProcessOptions(ao_rays=2))
    assert not result.errors, result.errors
    overlay = Usd.Stage.Open(str(result.overlay))
    primvar = UsdGeom.PrimvarsAPI(overlay.GetPrimAtPath("/Asset/Rock")).GetPrimvar(
        AUTO_UV_PRIMVAR.removeprefix("primvars:")
    )
    assert primvar.GetInterpolation() == UsdGeom.Tokens.faceVarying
    assert len(primvar.Get()) == sum(len(f) for f in faces)


def test_a_mesh_xatlas_stops_on_is_unwrapped_in_parts():
    # xatlas 0.0.11 ends in a segmentation fault on this 81,920-triangle icosphere; its halves
    # it takes: charted part by part, packed together
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=6)
    uvs = automatic_uvs(sphere.vertices, sphere.faces, prim_path="/Ico")
    assert uvs.shape == (81920, 3, 2) and uvs.min() >= 0.0 and uvs.max() <= 1.0
    assert overlap_fraction(uvs, resolution=check_resolution(len(uvs))) <= OVERLAP_TOLERANCE
    # every triangle has an area of its own: nothing collapsed
    e1, e2 = uvs[:, 1] - uvs[:, 0], uvs[:, 2] - uvs[:, 0]
    area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert (area > 0).mean() > 0.999


def test_halves_keep_polygons_whole():
    points, faces = _sculpt(columns=16, rows=8)
    triangles, corners = _fan(faces)
    lower, upper = unwrap_polygons.bisected(points, triangles, corners, np.arange(len(triangles)))
    assert len(lower) + len(upper) == len(triangles) and abs(len(lower) - len(upper)) < 40
    groups = unwrap_polygons.polygon_groups(corners)
    assert not set(groups[lower]) & set(groups[upper])
