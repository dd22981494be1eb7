"""A set-dressing layout of many wear meshes, for the layout benchmarks (issue 14, part 5).

    python benchmarks/layout_scene.py OUT_FOLDER [--meshes 500] [--resolution 64]

Writes ``OUT_FOLDER/layout.usda`` and its assets; importable (``write_layout``) so tests
build a small one. What a set dresser's layout holds:

- a few **asset files** (``assets/crate.usda``, ``table.usda``, ``stool.usda``,
  ``pebble.usda``), each a component whose root carries WearAPI (a usage map, a resolution,
  stories ``busy`` / ``quiet`` with a ``usageScale``) over box meshes with a UV atlas, and a
  ``shading`` variant set choosing the paint colour;
- **placements**: references to those assets on a jittered grid with transforms; every third
  one is a native instance (``instanceable = true``), so its meshes are instance proxies;
- a **PointInstancer** (``/Layout/Scatter``) whose one prototype references ``pebble.usda``:
  the prototype's meshes get one wear material each, shared by every instance.

Every mesh is a box whose faces are split into ``cells`` x ``cells`` quads, so a layout's
triangle count grows with its meshes like a real one's. Deterministic: the same arguments
write the same bytes.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear.schema import settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
# the box atlas of the tests' stages: the same faces and charts, subdivided here
from stages import BOX_FACES, box_chart  # noqa: E402


@dataclass(frozen=True)
class Asset:
    """One asset file: its name and its boxes ``(mesh name, size xyz, centre xyz)``."""

    name: str
    boxes: tuple


#: the placed assets (metres, Z up); a placement's footprint is about 1 m
ASSETS = (
    Asset("crate", (("Body", (0.8, 0.8, 0.7), (0, 0, 0.35)),
                    ("Lid", (0.84, 0.84, 0.06), (0, 0, 0.73)))),
    Asset("table", (("Top", (1.2, 0.8, 0.05), (0, 0, 0.75)),
                    ("LegA", (0.08, 0.7, 0.72), (-0.5, 0, 0.36)),
                    ("LegB", (0.08, 0.7, 0.72), (0.5, 0, 0.36)))),
    Asset("stool", (("Seat", (0.4, 0.4, 0.05), (0, 0, 0.45)),
                    ("Post", (0.08, 0.08, 0.42), (0, 0, 0.21)))),
)  # fmt: skip
#: the PointInstancer's prototype asset
PEBBLE = Asset("pebble", (("Stone", (0.12, 0.1, 0.06), (0, 0, 0.03)),))


def box_arrays(size, centre, cells: int):
    """Points, face-vertex counts and indices and face-varying UVs of a box whose faces are
    ``cells`` x ``cells`` quads, UVs in a non-overlapping 3 x 2 atlas."""
    half = np.asarray(size, float) / 2
    ticks = np.linspace(-1.0, 1.0, cells + 1)
    grid_u, grid_v = np.meshgrid(ticks, ticks, indexing="xy")
    quad = np.array([0, 1, cells + 2, cells + 1])
    starts = (np.arange(cells)[None, :] + np.arange(cells)[:, None] * (cells + 1)).ravel()
    points, indices, uvs = [], [], []
    for face, (n, u, v) in enumerate(BOX_FACES):
        n, u, v = (np.asarray(a, float) for a in (n, u, v))
        eu, ev = np.abs(u) @ half, np.abs(v) @ half
        corner = np.asarray(centre, float) + n * half
        grid = corner + grid_u.reshape(-1, 1) * u * eu + grid_v.reshape(-1, 1) * v * ev
        local = starts[:, None] + quad[None, :]
        u0, u1, v0, v1 = box_chart(face)
        chart = np.column_stack(
            [u0 + (grid_u.ravel() + 1) / 2 * (u1 - u0), v0 + (grid_v.ravel() + 1) / 2 * (v1 - v0)]
        )
        points.append(grid)
        indices.append(local + face * (cells + 1) ** 2)
        uvs.append(chart[local.ravel()])
    points = np.concatenate(points).astype(np.float32)
    indices = np.concatenate(indices).ravel().astype(np.int32)
    counts = np.full(len(indices) // 4, 4, dtype=np.int32)
    return points, counts, indices, np.concatenate(uvs).astype(np.float32)


def define_box_mesh(stage, path: str, size, centre, cells: int) -> UsdGeom.Mesh:
    points, counts, indices, uvs = box_arrays(size, centre, cells)
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    st.Set(Vt.Vec2fArray.FromNumpy(uvs))
    lo, hi = points.min(axis=0), points.max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([lo, hi])))
    return mesh


def write_usage_map(path: Path, seed: int, size: int = 64) -> Path:
    """A soft blob of usage (8-bit grey PNG) whose centre depends on ``seed``."""
    rng = np.random.default_rng(seed)
    cx, cy = rng.uniform(0.3, 0.7, size=2)
    rows, cols = np.mgrid[0:size, 0:size] / size
    image = np.clip(1 - ((cols - cx) ** 2 + (rows - cy) ** 2) * 4, 0, 1).astype(np.float32)
    buf = oiio.ImageBuf(image[..., None])
    if not buf.write(str(path), oiio.UINT8):
        raise OSError(f"{path}: {oiio.geterror()}")
    return path


def write_asset(folder: Path, asset: Asset, *, seed: int, resolution: int, cells: int) -> Path:
    """``folder/<name>.usda``: the asset's root carries WearAPI, stories busy and quiet and a
    ``shading`` variant set (paint colour); usage map ``maps/<name>.png``."""
    path = folder / f"{asset.name}.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, f"/{asset.name.title()}").GetPrim()
    Usd.ModelAPI(root).SetKind("component")
    stage.SetDefaultPrim(root)
    for name, size, centre in asset.boxes:
        define_box_mesh(stage, f"{root.GetPath()}/{name}", size, centre, cells)
    (folder / "maps").mkdir(exist_ok=True)
    write_usage_map(folder / "maps" / f"{asset.name}.png", seed)
    settings.apply_wear(
        root, usage_map=f"./maps/{asset.name}.png", resolution=resolution, seed=seed
    )
    settings.apply_story(root, "busy", usage_scale=1.0)
    settings.apply_story(root, "quiet", usage_scale=0.3)
    shading = root.GetVariantSets().AddVariantSet("shading")
    for variant, colour in (("red", (0.55, 0.12, 0.1)), ("green", (0.15, 0.4, 0.2))):
        shading.AddVariant(variant)
        shading.SetVariantSelection(variant)
        with shading.GetVariantEditContext():
            settings.apply_wear(root, paint_color=Gf.Vec3f(*colour))
    shading.SetVariantSelection("red")
    stage.GetRootLayer().Save()
    return path


def _placement_count(meshes: int) -> int:
    """Placements whose meshes (cycling through ASSETS) and the scatter's sum to ``meshes``."""
    total, count = len(PEBBLE.boxes), 0
    while total < meshes:
        total += len(ASSETS[count % len(ASSETS)].boxes)
        count += 1
    return count


def write_layout(
    folder: Path,
    meshes: int = 500,
    *,
    resolution: int = 64,
    cells: int = 4,
    scatter: int = 64,
    spacing: float = 1.6,
    seed: int = 7,
) -> Path:
    """Write ``folder/layout.usda`` with at least ``meshes`` wear meshes; returns its path.

    ``cells``: quads per box face side (a box has ``12 cells²`` triangles); ``scatter``:
    instances of the PointInstancer; ``spacing``: grid pitch of the placements in metres
    (neighbours within AO reach of each other at 1.6).
    """
    folder = Path(folder)
    (folder / "assets").mkdir(parents=True, exist_ok=True)
    for k, asset in enumerate((*ASSETS, PEBBLE)):
        write_asset(folder / "assets", asset, seed=seed + k, resolution=resolution, cells=cells)
    path = folder / "layout.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    layout = UsdGeom.Xform.Define(stage, "/Layout").GetPrim()
    stage.SetDefaultPrim(layout)
    UsdGeom.Xform.Define(stage, "/Layout/Props")
    rng = np.random.default_rng(seed)
    count = _placement_count(meshes)
    side = int(np.ceil(np.sqrt(count)))
    for k in range(count):
        asset = ASSETS[k % len(ASSETS)]
        prim = UsdGeom.Xform.Define(stage, f"/Layout/Props/{asset.name.title()}_{k:04d}").GetPrim()
        prim.GetReferences().AddReference(f"./assets/{asset.name}.usda")
        if k % 3 == 2:
            prim.SetInstanceable(True)
        else:
            prim.GetVariantSets().GetVariantSet("shading").SetVariantSelection(
                "green" if k % 2 else "red"
            )
        jitter = rng.uniform(-0.15, 0.15, size=2)
        api = UsdGeom.XformCommonAPI(prim)
        api.SetTranslate(
            Gf.Vec3d((k % side) * spacing + jitter[0], (k // side) * spacing + jitter[1], 0)
        )
        api.SetRotate(Gf.Vec3f(0, 0, float(rng.uniform(0, 360))))
    # the floor everything stands on is no wear mesh (no WearAPI), but it occludes
    extent = side * spacing
    define_box_mesh(
        stage, "/Layout/Floor", (extent + 2, extent + 2, 0.1), (extent / 2, extent / 2, -0.05), 1
    )
    instancer = UsdGeom.PointInstancer.Define(stage, "/Layout/Scatter")
    UsdGeom.Xform.Define(stage, "/Layout/Scatter/Prototypes")
    prototype = UsdGeom.Xform.Define(stage, "/Layout/Scatter/Prototypes/Pebble").GetPrim()
    prototype.GetReferences().AddReference(f"./assets/{PEBBLE.name}.usda")
    instancer.CreatePrototypesRel().SetTargets([prototype.GetPath()])
    positions = np.column_stack(
        [rng.uniform(-1.0, 0.0, scatter) - 0.5, rng.uniform(0, extent, scatter), np.zeros(scatter)]
    ).astype(np.float32)
    instancer.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(positions))
    instancer.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(np.zeros(scatter, dtype=np.int32)))
    stage.GetRootLayer().Save()
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--meshes", type=int, default=500)
    parser.add_argument("--resolution", type=int, default=64)
    parser.add_argument("--cells", type=int, default=4)
    args = parser.parse_args(argv)
    path = write_layout(args.folder, args.meshes, resolution=args.resolution, cells=args.cells)
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
