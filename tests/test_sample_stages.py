"""The bundled sample stages are real, clean assets: schema, UVs, usage maps, validation.

Every check reads the committed files through USD and OpenImageIO, the way usdwear will; the
last one regenerates everything and asserts byte-identical output.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdValidation

import usdwear  # noqa: F401  (registers the wear schemas)
from usdwear.validate.mtlx_rules import mtlx_references
from usdwear.validate.registry import unknowable_mtlx_error

SAMPLES = Path(__file__).resolve().parents[1] / "sample_stages"
#: scene -> (upAxis, metersPerUnit, stories)
EXPECTED = {
    "stairwell": ("Y", 0.01, {"busy", "elevator"}),
    "kitchen": ("Z", 1.0, {"dailyUse", "rarelyUsed"}),
    "test_cube": ("Z", 1.0, {"used"}),
    "test_sphere": ("Y", 1.0, {"random"}),
    "step_stool": ("Z", 1.0, {"oneYear", "tenYears"}),
}
OVERLAP_RESOLUTION = 256
#: Strict-inside margin (barycentric) so texel centres on a shared edge belong to nobody.
INSIDE_MARGIN = 1e-7
MAX_TRIANGLES_PER_MESH = 5000


def stage_path(name: str) -> Path:
    return SAMPLES / name / f"{name}.usda"


@pytest.fixture(scope="module", params=sorted(EXPECTED))
def scene(request):
    stage = Usd.Stage.Open(str(stage_path(request.param)))
    assert stage is not None
    return request.param, stage


def wear_roots(stage) -> list[Usd.Prim]:
    roots = []
    for prim in stage.Traverse():
        ancestors = [p for p in _ancestors(prim) if p.HasAPI("WearAPI")]
        if prim.HasAPI("WearAPI") and not ancestors:
            roots.append(prim)
    return roots


def _ancestors(prim):
    parent = prim.GetParent()
    while parent and not parent.IsPseudoRoot():
        yield parent
        parent = parent.GetParent()


def stories_of(prim) -> set[str]:
    prefix = "WearStoryAPI:"
    return {s[len(prefix) :] for s in prim.GetAppliedSchemas() if s.startswith(prefix)}


def wear_meshes(stage):
    return [
        UsdGeom.Mesh(p)
        for root in wear_roots(stage)
        for p in Usd.PrimRange(root)
        if p.IsA(UsdGeom.Mesh)
    ]


def fan_triangles(mesh: UsdGeom.Mesh):
    """Corners (m, 3) into the face-vertex list, and vertex ids (m, 3)."""
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get())
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    corners = [
        (start, start + k, start + k + 1)
        for start, count in zip(starts, counts, strict=True)
        for k in range(1, count - 1)
    ]
    corners = np.array(corners)
    return corners, indices[corners]


def triangle_uvs(mesh: UsdGeom.Mesh) -> np.ndarray:
    """(m, 3, 2) float64 UV of each fan-triangle corner."""
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    corners, _ = fan_triangles(mesh)
    return np.array(st.ComputeFlattened(), dtype=np.float64)[corners]


def claims_per_texel(uvs: np.ndarray, resolution: int) -> np.ndarray:
    """(N, N) int: how many triangles strictly contain each texel centre."""
    claims = np.zeros((resolution, resolution), dtype=np.int64)
    pixels = uvs * resolution
    for a, b, c in pixels:
        lo = np.clip(np.floor(np.min([a, b, c], axis=0)).astype(int), 0, resolution - 1)
        hi = np.clip(np.ceil(np.max([a, b, c], axis=0)).astype(int), 0, resolution - 1)
        xs, ys = np.meshgrid(np.arange(lo[0], hi[0] + 1) + 0.5, np.arange(lo[1], hi[1] + 1) + 0.5)
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        w1 = ((xs - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (ys - a[1])) / det
        w2 = ((b[0] - a[0]) * (ys - a[1]) - (xs - a[0]) * (b[1] - a[1])) / det
        w0 = 1.0 - w1 - w2
        inside = (w0 > INSIDE_MARGIN) & (w1 > INSIDE_MARGIN) & (w2 > INSIDE_MARGIN)
        claims[ys[inside].astype(int), xs[inside].astype(int)] += 1
    return claims


def signed_areas_2d(tri: np.ndarray) -> np.ndarray:
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def read_map(path: str) -> tuple[np.ndarray, oiio.ImageSpec]:
    image = oiio.ImageInput.open(path)
    assert image is not None, oiio.geterror()
    spec = image.spec()
    pixels = image.read_image(oiio.FLOAT)
    image.close()
    return np.asarray(pixels)[..., 0], spec


def usage_map_attributes(stage):
    for prim in stage.Traverse():
        for attribute in prim.GetAttributes():
            name = attribute.GetName()
            is_map = name == "wear:usageMap" or (
                name.startswith("wear:story:") and name.endswith(":usageMap")
            )
            if is_map and attribute.HasAuthoredValue():
                yield attribute


def resolved_map_of(mesh_prim: Usd.Prim, story: str) -> str:
    """The map a mesh uses in a story: nearest ancestor-or-self, story map before default."""
    for name in (f"wear:story:{story}:usageMap", "wear:usageMap"):
        prim = mesh_prim
        while prim and not prim.IsPseudoRoot():
            attribute = prim.GetAttribute(name)
            if attribute and attribute.HasAuthoredValue():
                return attribute.Get().resolvedPath
            prim = prim.GetParent()
    raise AssertionError(f"{mesh_prim.GetPath()} has no usage map in story {story}")


def sampled_usage(mesh: UsdGeom.Mesh, image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Usage at the UV centroid of the masked triangles (nearest texel, row 0 = top)."""
    centroid = triangle_uvs(mesh)[mask].mean(axis=1)
    size = image.shape[0]
    cols = np.clip((centroid[:, 0] * size).astype(int), 0, size - 1)
    rows = np.clip(((1.0 - centroid[:, 1]) * size).astype(int), 0, size - 1)
    return image[rows, cols]


def world_triangle_normals(mesh: UsdGeom.Mesh) -> np.ndarray:
    points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
    matrix = np.array(mesh.ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    world = points @ matrix[:3, :3] + matrix[3, :3]
    _, vids = fan_triangles(mesh)
    corners = world[vids]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return normal / np.linalg.norm(normal, axis=1, keepdims=True)


# -- stage and schema ------------------------------------------------------------------------
def test_every_sample_stage_is_present():
    found = {p.parent.name for p in SAMPLES.glob("*/*.usda") if p.stem == p.parent.name}
    assert found == set(EXPECTED)


def test_stage_metadata(scene):
    name, stage = scene
    up_axis, meters_per_unit, _ = EXPECTED[name]
    layer = stage.GetRootLayer()
    assert layer.pseudoRoot.HasInfo("upAxis") and layer.pseudoRoot.HasInfo("metersPerUnit")
    assert UsdGeom.GetStageUpAxis(stage) == up_axis
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(meters_per_unit)
    assert stage.GetDefaultPrim().IsValid()


#: scenes that place an asset several times: each placement is its own wear root (layout
#: picks each one's story); the others have one wear root, the default prim
PLACED_ROOTS = {"step_stool": ["/Workshop/StoolRed", "/Workshop/StoolTeal"]}


def test_wear_roots_with_the_expected_stories(scene):
    name, stage = scene
    roots = wear_roots(stage)
    expected = PLACED_ROOTS.get(name, [str(stage.GetDefaultPrim().GetPath())])
    assert [str(r.GetPath()) for r in roots] == expected
    for root in roots:
        assert stories_of(root) == EXPECTED[name][2]
        assert root.GetAttribute("wear:defaultStory").Get() in EXPECTED[name][2]


def test_every_wear_attribute_is_defined_by_the_applied_schemas(scene):
    _, stage = scene
    checked = 0
    for prim in stage.Traverse():
        defined = set(prim.GetPrimDefinition().GetPropertyNames())
        for attribute in prim.GetAuthoredAttributes():
            if attribute.GetName().startswith("wear:"):
                assert attribute.GetName() in defined, f"{attribute.GetPath()}"
                checked += 1
    assert checked > 0


def test_stories_on_descendants_are_declared_on_the_root(scene):
    _, stage = scene
    root = wear_roots(stage)[0]
    for prim in Usd.PrimRange(root):
        assert stories_of(prim) <= stories_of(root), prim.GetPath()


def test_elevator_traffic_falls_off_floor_by_floor():
    """Walkers climbing each flight: every floor used without an elevator, fewer and fewer
    higher up with one; the painted walls scale down storey by storey too."""
    stage = Usd.Stage.Open(str(stage_path("stairwell")))
    walkers = {}
    for story in ("busy", "elevator"):
        walkers[story] = [
            stage.GetPrimAtPath(f"/Stairwell/Routes/Flight_{k}_Up")
            .GetAttribute(f"wear:story:{story}:walkersPerDay")
            .Get()
            for k in range(1, 5)
        ]
    assert min(walkers["busy"]) > 0.5 * max(walkers["busy"])
    elevator = walkers["elevator"]
    assert all(
        later < 0.6 * earlier for earlier, later in zip(elevator, elevator[1:], strict=False)
    )
    assert all(e <= b for e, b in zip(elevator, walkers["busy"], strict=True))
    cache = UsdGeom.XformCache()
    walls = []
    for prim in stage.Traverse():
        attribute = prim.GetAttribute("wear:story:elevator:usageScale")
        if prim.GetName() == "Walls" and attribute and attribute.HasAuthoredValue():
            height = cache.GetLocalToWorldTransform(prim).ExtractTranslation()[1]
            walls.append((height, attribute.Get()))
    scales = [scale for _, scale in sorted(walls)]
    assert len(scales) == 4 and scales[0] == pytest.approx(1.0)
    assert all(later < earlier for earlier, later in zip(scales, scales[1:], strict=False))


def test_traffic_maps_make_the_elevator_flights_quieter_higher_up():
    """The stairs' usage comes from usdwear traffic: less on every higher flight with an
    elevator, and no more than without one."""
    stage = Usd.Stage.Open(str(stage_path("stairwell")))
    mean = {}
    for story in ("busy", "elevator"):
        for k in range(1, 5):
            prim = stage.GetPrimAtPath(f"/Stairwell/Flight_{k}/Stairs")
            path = resolved_map_of(prim, story)
            assert "/maps/traffic/" in path.replace("\\", "/")
            mean[story, k] = float(read_map(path)[0].mean())
    elevator = [mean["elevator", k] for k in range(1, 5)]
    assert all(later < earlier for earlier, later in zip(elevator, elevator[1:], strict=False))
    assert all(mean["elevator", k] <= mean["busy", k] for k in range(1, 5))


# -- meshes and UVs --------------------------------------------------------------------------
def test_meshes_are_plain_polygons_with_a_direct_artist_material(scene):
    _, stage = scene
    meshes = wear_meshes(stage)
    assert meshes
    for mesh in meshes:
        assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        assert mesh.ValidateTopology(
            mesh.GetFaceVertexIndicesAttr().Get(),
            mesh.GetFaceVertexCountsAttr().Get(),
            len(mesh.GetPointsAttr().Get()),
        )[0]
        assert mesh.GetExtentAttr().HasAuthoredValue()
        binding = UsdShade.MaterialBindingAPI(mesh.GetPrim())
        (target,) = binding.GetDirectBindingRel().GetTargets()
        readable = [r.prim for r in mtlx_references(stage) if r.resolved]
        if any(target.HasPrefix(prim) for prim in readable):
            continue  # a material of a .mtlx document: usd-core composes nothing there
        material, _ = binding.ComputeBoundMaterial()
        assert material.GetPrim().IsValid()


def test_meshes_are_consistently_oriented_manifolds_without_degenerate_triangles(scene):
    _, stage = scene
    for mesh in wear_meshes(stage):
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
        indices = np.array(mesh.GetFaceVertexIndicesAttr().Get())
        directed = set()
        start = 0
        for count in counts:
            face = indices[start : start + count]
            for a, b in zip(face, np.roll(face, -1), strict=True):
                assert (a, b) not in directed, f"{mesh.GetPath()}: edge {a}-{b} repeated"
                directed.add((int(a), int(b)))
            start += count
        points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
        _, vids = fan_triangles(mesh)
        assert len(vids) <= MAX_TRIANGLES_PER_MESH
        corners = points[vids]
        edges_a, edges_b = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
        areas = np.linalg.norm(np.cross(edges_a, edges_b), axis=1)
        scale = np.ptp(points, axis=0).max()
        assert np.all(areas > 1e-9 * scale**2), mesh.GetPath()


def test_st_is_face_varying_and_inside_the_unit_square(scene):
    _, stage = scene
    for mesh in wear_meshes(stage):
        st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
        assert st.IsDefined(), mesh.GetPath()
        assert st.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray
        assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying
        uvs = np.array(st.ComputeFlattened())
        assert len(uvs) == len(mesh.GetFaceVertexIndicesAttr().Get())
        assert uvs.min() >= 0.0 and uvs.max() <= 1.0


def test_indexed_and_flattened_st_both_occur():
    indexed = set()
    for name in EXPECTED:
        stage = Usd.Stage.Open(str(stage_path(name)))
        for mesh in wear_meshes(stage):
            indexed.add(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").IsIndexed())
    assert indexed == {True, False}


def test_no_two_uv_triangles_overlap(scene):
    _, stage = scene
    for mesh in wear_meshes(stage):
        claims = claims_per_texel(triangle_uvs(mesh), OVERLAP_RESOLUTION)
        assert claims.max() <= 1, f"{mesh.GetPath()}: {int((claims > 1).sum())} texels shared"
        assert (claims > 0).mean() > 0.3  # the charts really cover the square


def test_overlap_check_sees_an_overlap():
    square = np.array([[[0.1, 0.1], [0.6, 0.1], [0.6, 0.6]], [[0.1, 0.1], [0.6, 0.6], [0.1, 0.6]]])
    assert claims_per_texel(square, 64).max() == 1  # shared diagonal is allowed
    shifted = square + np.array([0.2, 0.0])
    assert claims_per_texel(np.concatenate([square, shifted]), 64).max() == 2


def test_uvs_are_not_mirrored(scene):
    """Every triangle winds counter-clockwise in UV as it does in 3D (no flipped charts)."""
    _, stage = scene
    for mesh in wear_meshes(stage):
        assert np.all(signed_areas_2d(triangle_uvs(mesh)) > 0), mesh.GetPath()


def test_texel_density_is_uniform_within_each_mesh(scene):
    _, stage = scene
    for mesh in wear_meshes(stage):
        points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
        _, vids = fan_triangles(mesh)
        corners = points[vids]
        world = 0.5 * np.linalg.norm(
            np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
        )
        density = signed_areas_2d(triangle_uvs(mesh)) / world
        assert density.max() / density.min() < 1.1, mesh.GetPath()


# -- usage maps ------------------------------------------------------------------------------
def test_every_usage_map_exists_and_is_a_grey_map_of_one_size(scene):
    _, stage = scene
    # the samples size their textures by wear:texelDensity; the maps are painted at one size
    # and resampled to each mesh's resolution
    assert not any(p.GetAttribute("wear:resolution").HasAuthoredValue() for p in stage.Traverse())
    resolution = 512
    attributes = list(usage_map_attributes(stage))
    assert attributes
    for attribute in attributes:
        asset = attribute.Get()
        assert asset.path.startswith("./maps/"), attribute.GetPath()
        assert asset.resolvedPath and Path(asset.resolvedPath).is_file(), attribute.GetPath()
        image, spec = read_map(asset.resolvedPath)
        assert spec.nchannels == 1
        assert (spec.width, spec.height) == (resolution, resolution)
        assert spec.format in (oiio.TypeDesc(oiio.UINT8), oiio.TypeDesc(oiio.UINT16))
        assert 0.0 <= image.min() and image.max() <= 1.0
        assert image.max() > 0.0  # somebody uses it


def test_every_wear_mesh_has_a_map_in_every_story(scene):
    _, stage = scene
    root = wear_roots(stage)[0]
    for mesh in wear_meshes(stage):
        for story in stories_of(root):
            assert Path(resolved_map_of(mesh.GetPrim(), story)).is_file()


def test_a_16_bit_usage_map_is_among_the_samples():
    formats = set()
    for name in EXPECTED:
        for attribute in usage_map_attributes(Usd.Stage.Open(str(stage_path(name)))):
            formats.add(str(read_map(attribute.Get().resolvedPath)[1].format))
    assert formats == {"uint8", "uint16"}


def test_stairs_are_used_on_top_not_underneath():
    """Up-facing treads and landings are walked on; the soffit and slab undersides are not."""
    stage = Usd.Stage.Open(str(stage_path("stairwell")))
    up = np.array([0.0, 1.0, 0.0])
    stairs = [m for m in wear_meshes(stage) if m.GetPrim().GetName() == "Stairs"]
    assert len(stairs) == 4
    for mesh in stairs:
        image, _ = read_map(resolved_map_of(mesh.GetPrim(), "busy"))
        facing = world_triangle_normals(mesh) @ up
        walked = sampled_usage(mesh, image, facing > 0.99)
        underneath = sampled_usage(mesh, image, facing < -0.5)
        assert walked.max() > 0.5
        assert walked.mean() > underneath.mean() + 0.1
        assert underneath.max() < 0.05


def test_daily_use_doors_are_used_more_than_the_others():
    stage = Usd.Stage.Open(str(stage_path("kitchen")))
    mean = {}
    for story in ("dailyUse", "rarelyUsed"):
        for mesh in wear_meshes(stage):
            image, _ = read_map(resolved_map_of(mesh.GetPrim(), story))
            mean[story, str(mesh.GetPath())] = float(image.mean())
    doors = [f"/Kitchen/Cabinet_{i}/Door" for i in range(1, 5)]
    daily = [mean["dailyUse", d] for d in doors]
    rarely = [mean["rarelyUsed", d] for d in doors]
    assert min(daily[1], daily[2]) > max(daily[0], daily[3])
    assert sum(rarely) < sum(daily)


# -- validation and determinism ----------------------------------------------------------------
@pytest.fixture(scope="module")
def validation_context():
    # USD's own validators (usdwear's, registered once another test ran validate, have their
    # own tests: validate_file below and tests/test_validate*.py)
    validators = [
        v
        for v in UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
        if not str(v.GetMetadata().name).startswith("usdwear:")
    ]
    assert len(validators) > 0
    return UsdValidation.ValidationContext(validators=validators)


def test_builtin_validators_find_nothing(scene, validation_context):
    _, stage = scene
    issues = validation_context.Validate(stage)
    # but for the output's MaterialX node ids, which usd-core (no UsdMtlx) cannot know
    issues = [e for e in issues if not unknowable_mtlx_error(stage, e)]
    assert [(e.GetName(), e.GetMessage()) for e in issues] == []


def test_builtin_validators_do_run(validation_context):
    stage = Usd.Stage.CreateInMemory()  # no upAxis, metersPerUnit or defaultPrim
    UsdGeom.Mesh.Define(stage, "/Loose")
    assert len(validation_context.Validate(stage)) > 0


def _is_process_output(relative: Path) -> bool:
    # `usdwear process` writes <stage>.wear.usda and <stage>_wear/ beside a sample (the
    # README's first command does): they are not generated by generate.py
    return relative.name.endswith(".wear.usda") or any(
        part.endswith("_wear") for part in relative.parts
    )


def _generated_files(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.suffix in (".usda", ".png") and not _is_process_output(p.relative_to(folder))
    }


def test_regenerating_gives_byte_identical_files(tmp_path):
    subprocess.run(
        [sys.executable, str(SAMPLES / "generate.py"), "--output", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    committed, regenerated = _generated_files(SAMPLES), _generated_files(tmp_path)
    assert sorted(regenerated) == sorted(committed)
    changed = [name for name in committed if committed[name] != regenerated[name]]
    assert changed == []
