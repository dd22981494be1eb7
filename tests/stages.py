"""Small wear-ready stages written to disk for end-to-end tests of ``usdwear process``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from usdwear.schema import settings

# Six faces of a box: (outward normal, u axis, v axis); each face gets its own UV chart in a
# 3 x 2 atlas, so the layout never overlaps.
BOX_FACES = (
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (1, 0, 0), (0, -1, 0)),
)
_CHART_PADDING = 0.03

#: a one-material MaterialX document (M_red, a red standard_surface) for stages that
#: reference a ``.mtlx`` look
RED_MTLX = """<?xml version="1.0"?>
<materialx version="1.38">
  <standard_surface name="SR_red" type="surfaceshader">
    <input name="base_color" type="color3" value="0.8, 0.1, 0.1" />
  </standard_surface>
  <surfacematerial name="M_red" type="material">
    <input name="surfaceshader" type="surfaceshader" nodename="SR_red" />
  </surfacematerial>
</materialx>
"""


#: names of define_box's faces, in atlas order (face k's outward normal is BOX_FACES[k][0])
BOX_FACE_NAMES = ("+X", "-X", "+Y", "-Y", "top", "bottom")


def box_chart(face: int) -> tuple[float, float, float, float]:
    """``(u0, u1, v0, v1)``: the UV rectangle of face ``face`` of :func:`define_box`'s atlas;
    the face's own u axis (``BOX_FACES[face][1]``) runs from u0 to u1."""
    col, row = face % 3, face // 3
    return (
        col / 3 + _CHART_PADDING,
        (col + 1) / 3 - _CHART_PADDING,
        row / 2 + _CHART_PADDING,
        (row + 1) / 2 - _CHART_PADDING,
    )


def define_box(stage, path, size, center) -> UsdGeom.Mesh:
    """A box mesh of ``size`` (x, y, z) at ``center`` with a non-overlapping UV atlas."""
    half = np.asarray(size, float) / 2
    points, counts, indices, uvs = [], [], [], []
    for face, (n, u, v) in enumerate(BOX_FACES):
        n, u, v = (np.asarray(a, float) for a in (n, u, v))
        c = np.asarray(center, float) + n * half
        eu, ev = np.abs(u) @ half, np.abs(v) @ half
        base = len(points)
        points += [
            c - u * eu - v * ev,
            c + u * eu - v * ev,
            c + u * eu + v * ev,
            c - u * eu + v * ev,
        ]
        counts.append(4)
        indices += [base, base + 1, base + 2, base + 3]
        col, row = face % 3, face // 3
        u0, v0 = col / 3 + _CHART_PADDING, row / 2 + _CHART_PADDING
        u1, v1 = (col + 1) / 3 - _CHART_PADDING, (row + 1) / 2 - _CHART_PADDING
        uvs += [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    primvar.Set([Gf.Vec2f(*t) for t in uvs])
    mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
    return mesh


def define_geometry(stage, path, geometry) -> UsdGeom.Mesh:
    """A triangle mesh holding ``geometry`` (a ``MeshGeometry`` from ``tests/meshes.py``):
    its world-space points as the mesh's points and its face-varying UVs as ``st``, so the
    procedural builders (stairs, spheres, ...) become USD probes. No transform is authored."""
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in geometry.points])
    mesh.CreateFaceVertexCountsAttr([3] * len(geometry.triangles))
    mesh.CreateFaceVertexIndicesAttr([int(i) for i in geometry.triangles.ravel()])
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    primvar.Set([Gf.Vec2f(*map(float, t)) for t in geometry.uvs.reshape(-1, 2)])
    mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
    return mesh


def bind_artist_material(stage, path: str, meshes) -> UsdShade.Material:
    """A plain UsdPreviewSurface bound directly on ``meshes``: what story variants must beat."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    for mesh in meshes:
        UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath(mesh)).Bind(material)
    return material


def write_usage_map(path: Path, centre=(0.5, 0.5), size: int = 32) -> Path:
    """A soft radial usage blob, 8-bit grey PNG."""
    rows, cols = np.mgrid[0:size, 0:size] / size
    image = np.clip(1 - ((cols - centre[0]) ** 2 + (rows - centre[1]) ** 2) * 4, 0, 1)
    buf = oiio.ImageBuf(image.astype(np.float32)[..., None])
    assert buf.write(str(path), oiio.UINT8), oiio.geterror()
    return path


def write_floor_and_block(folder: Path, *, up_axis="Z", meters_per_unit=1.0) -> Path:
    """``shot.usda``: a floor slab and a block on it under wear root /Asset, stories busy
    (own map) and quiet (default map, usage scale 0.3); the artist binds a material directly
    on each mesh, which the story variants must override."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "shot.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    stage.SetDefaultPrim(root)
    k = 1.0 / meters_per_unit
    if up_axis == "Z":
        define_box(stage, "/Asset/Floor", (4 * k, 4 * k, 0.2 * k), (0, 0, -0.1 * k))
        define_box(stage, "/Asset/Block", (k, k, k), (0, 0, 0.5 * k))
    else:
        define_box(stage, "/Asset/Floor", (4 * k, 0.2 * k, 4 * k), (0, -0.1 * k, 0))
        define_box(stage, "/Asset/Block", (k, k, k), (0, 0.5 * k, 0))
    bind_artist_material(stage, "/Asset/Looks/Artist", ("/Asset/Floor", "/Asset/Block"))
    (folder / "maps").mkdir(exist_ok=True)
    write_usage_map(folder / "maps" / "default.png")
    write_usage_map(folder / "maps" / "busy.png", centre=(0.45, 0.7))
    settings.apply_wear(root, usage_map="./maps/default.png", resolution=32, stairs=True)
    settings.apply_story(root, "busy", usage_map="./maps/busy.png")
    settings.apply_story(root, "quiet", usage_scale=0.3)
    stage.GetRootLayer().Save()
    return path


def write_instanced_set(folder: Path) -> Path:
    """``set.usda``: two instanceable references and one payload of ``chair.usda``, whose root
    carries WearAPI and a story, and whose meshes bind an artist material directly."""
    folder.mkdir(parents=True, exist_ok=True)
    asset = Usd.Stage.CreateNew(str(folder / "chair.usda"))
    UsdGeom.SetStageUpAxis(asset, "Z")
    root = UsdGeom.Xform.Define(asset, "/Chair").GetPrim()
    asset.SetDefaultPrim(root)
    define_box(asset, "/Chair/Seat", (1, 1, 0.2), (0, 0, 0.5))
    define_box(asset, "/Chair/Leg", (0.1, 0.1, 0.4), (0, 0, 0.2))
    bind_artist_material(asset, "/Chair/Looks/Artist", ("/Chair/Seat", "/Chair/Leg"))
    (folder / "maps").mkdir(exist_ok=True)
    write_usage_map(folder / "maps" / "chair.png")
    settings.apply_wear(root, usage_map="./maps/chair.png", resolution=16)
    settings.apply_story(root, "busy")
    asset.GetRootLayer().Save()

    path = folder / "set.usda"
    shot = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(shot, "Z")
    shot.SetDefaultPrim(UsdGeom.Xform.Define(shot, "/Set").GetPrim())
    for i in range(2):
        chair = UsdGeom.Xform.Define(shot, f"/Set/Chair_{i}").GetPrim()
        chair.GetReferences().AddReference("./chair.usda")
        chair.SetInstanceable(True)
        UsdGeom.XformCommonAPI(chair).SetTranslate((2.0 * i, 0, 0))
    loaded = UsdGeom.Xform.Define(shot, "/Set/Payloaded").GetPrim()
    loaded.GetPayloads().AddPayload("./chair.usda")
    UsdGeom.XformCommonAPI(loaded).SetTranslate((0, 3, 0))
    shot.GetRootLayer().Save()
    return path


def _define_grid(stage, path, half: float, cells: int, uv_span: float | None) -> UsdGeom.Mesh:
    """A flat ``cells`` x ``cells`` grid on z = 0 over [-half, half]²; UVs (``st``, per
    vertex) = position / half * uv_span, so they tile over [-uv_span, uv_span]; None: no UVs."""
    ticks = np.linspace(-half, half, cells + 1)
    points = [(x, y, 0.0) for y in ticks for x in ticks]
    counts, indices = [], []
    for row in range(cells):
        for col in range(cells):
            a = row * (cells + 1) + col
            counts.append(4)
            indices += [a, a + 1, a + cells + 2, a + cells + 1]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if uv_span is not None:
        primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
        )
        primvar.Set([Gf.Vec2f(x / half * uv_span, y / half * uv_span) for x, y, _ in points])
    mesh.CreateExtentAttr(UsdGeom.Boundable.ComputeExtentFromPlugins(mesh, Usd.TimeCode.Default()))
    return mesh


def write_shader_ball_scene(folder: Path) -> Path:
    """``scene.usda``: a shader-ball scene whose top prim /Scene is the wear root. /Scene/Ball
    (good 0-1 UVs) is the one wear target; /Scene/Ground is a tiling ground grid (UVs in
    [-1, 1]), /Scene/Lights/Backplane a light backplane without UVs, /Scene/Guide a guide
    mesh and /Scene/Hidden/Box an invisible one (visibility authored on its parent)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "scene.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Scene").GetPrim()
    stage.SetDefaultPrim(root)
    define_box(stage, "/Scene/Ball", (1, 1, 1), (0, 0, 0.5))
    _define_grid(stage, "/Scene/Ground", 5.0, 4, 1.0)
    UsdGeom.Xform.Define(stage, "/Scene/Lights")
    backplane = _define_grid(stage, "/Scene/Lights/Backplane", 2.0, 1, None)
    backplane.AddTranslateOp().Set(Gf.Vec3d(0, 4, 2))
    backplane.AddRotateXOp().Set(90.0)
    guide = define_box(stage, "/Scene/Guide", (0.2, 0.2, 0.2), (2, 0, 0.1))
    guide.CreatePurposeAttr(UsdGeom.Tokens.guide)
    hidden = UsdGeom.Xform.Define(stage, "/Scene/Hidden")
    hidden.CreateVisibilityAttr(UsdGeom.Tokens.invisible)
    define_box(stage, "/Scene/Hidden/Box", (0.3, 0.3, 0.3), (-2, 0, 0.15))
    (folder / "maps").mkdir(exist_ok=True)
    write_usage_map(folder / "maps" / "default.png")
    settings.apply_wear(root, usage_map="./maps/default.png", resolution=16)
    stage.GetRootLayer().Save()
    return path


#: the faces of define_box that write_udim_block moves into UDIM tile 1002 (-Y, top, bottom)
UDIM_1002_FACES = (3, 4, 5)


def write_udim_block(folder: Path) -> Path:
    """``shot.usda``: a box under wear root /Asset whose UVs are a two-tile UDIM layout: faces
    +X, -X, +Y in tile 1001 (the 0-1 square), -Y, top and bottom moved by u + 1 into tile
    1002. Stories busy (``./maps/busy.<UDIM>.png``: one painted map per tile) and quiet
    (usage scale 0.3, no map)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "shot.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    stage.SetDefaultPrim(root)
    mesh = define_box(stage, "/Asset/Block", (1, 1, 1), (0, 0, 0.5))
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    uvs = np.array(primvar.Get(), dtype=np.float64)
    for face in UDIM_1002_FACES:
        uvs[4 * face : 4 * face + 4, 0] += 1.0
    primvar.Set([Gf.Vec2f(*map(float, t)) for t in uvs])
    (folder / "maps").mkdir(exist_ok=True)
    write_usage_map(folder / "maps" / "busy.1001.png", centre=(0.3, 0.3))
    write_usage_map(folder / "maps" / "busy.1002.png", centre=(0.7, 0.6))
    settings.apply_wear(root, resolution=64)
    settings.apply_story(root, "busy", usage_map="./maps/busy.<UDIM>.png")
    settings.apply_story(root, "quiet", usage_scale=0.3)
    stage.GetRootLayer().Save()
    return path
