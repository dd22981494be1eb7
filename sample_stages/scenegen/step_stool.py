"""Step stool: an asset that carries its own textured look (issue 13, thesis chapter 5).

A workshop step stool of painted enamel over wood, Z-up, metres: two stepped side boards with
cut-out feet, two treads and a back rail, one mesh of closed shells. The artist's look is the
asset's own, in a ``shadingVariant``:

* ``enamelRed``: a UsdPreviewSurface reading three textures, as most exported assets are:
  diffuse (sRGB; signal-red enamel with brush streaks and a yellow/black hazard stripe along
  each tread's nosing), roughness and a tangent-space normal map (brush ridges).
* ``enamelTeal``: MaterialX ``standard_surface`` in a ``.mtlx`` document the asset references
  (its own base colour texture, the same roughness and normal maps through ``normalmap``).

The scene (``step_stool.usda``) places the asset twice on a floor, one stool in each shading
variant. Each stool is a wear root with ``wear:finish = bound`` (the artist's enamel is what
wears), ``wear:underMaterial = wood`` (worn enamel shows the wood) and two stories:
``oneYear`` and ``tenYears`` (the same painted usage map, scaled 0.45 and 1.0), at 1024
texels per metre (a small asset seen close up).
Usage: feet on the treads (most at the nosing, in the middle), hands on the top tread's
edges and the side boards' front edges, scuffs at the feet and low on the front of the sides.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade
from scipy import ndimage

from . import authoring
from .meshbuild import BuiltMesh, MeshBuilder
from .paint import brush, fbm, fill_map, gauss, sample_surface, smoothstep, value_noise

NAME = "step_stool"
#: the artist's textures and the painted usage map (each mesh's wear resolution comes from
#: wear:texelDensity; the stage authors no wear:resolution)
TEXTURE_RESOLUTION = 1024
MAP_RESOLUTION = 512
SEED = 7
#: texels per metre of the wear maps: a small asset seen close up (2048^2 for the stool)
TEXEL_DENSITY = 1024.0

# dimensions, metres (x: front to back, y: across, z: up)
BOARD_T = 0.022  # side board thickness
HALF_WIDTH = 0.19  # outer face of a side board
LOW_Z, TOP_Z = 0.22, 0.45  # tops of the side boards under each tread
TREAD_T = 0.024
TREAD_HALF = 0.205  # treads overhang the boards by 1.5 cm
DEPTH = 0.40

TREAD, SIDE_FACE, SIDE_EDGE, RAIL = range(4)

#: enamel colours, sRGB-encoded (what the artist painted)
RED = np.array([0.62, 0.09, 0.06])
TEAL = np.array([0.05, 0.38, 0.40])
STRIPE_YELLOW = np.array([0.93, 0.72, 0.05])
STRIPE_BLACK = np.array([0.05, 0.05, 0.05])
STRIPE_WIDTH = 0.035  # m, from the nosing back
STRIPE_PERIOD = 0.05  # m, along the nosing


def _side_profile() -> np.ndarray:
    """(k, 2) x, z of a side board: stepped top, two feet cut out of the bottom."""
    return np.array(
        [
            (0.02, 0.0), (0.07, 0.0), (0.09, 0.035), (DEPTH - 0.09, 0.035),
            (DEPTH - 0.07, 0.0), (DEPTH - 0.02, 0.0), (DEPTH - 0.02, TOP_Z),
            (0.205, TOP_Z), (0.205, LOW_Z), (0.02, LOW_Z),
        ]
    )  # fmt: skip


def _add_board(builder: MeshBuilder, y0: float, y1: float) -> None:
    """The profile extruded across y0..y1: two faces and a rectangle per profile edge."""
    profile = _side_profile()
    for y, normal in ((y0, (0, -1, 0)), (y1, (0, 1, 0))):
        face = np.column_stack([profile[:, 0], np.full(len(profile), y), profile[:, 1]])
        builder.add_planar([face], normal, tag=SIDE_FACE, u_axis=(0, 0, 1))
    area = 0.0
    for (xa, za), (xb, zb) in zip(profile, np.roll(profile, -1, axis=0), strict=True):
        area += xa * zb - xb * za
    counter_clockwise = area > 0  # seen from -y looking at +y... (x right, z up)
    for (xa, za), (xb, zb) in zip(profile, np.roll(profile, -1, axis=0), strict=True):
        a, b = (xa, za), (xb, zb)
        if not counter_clockwise:
            a, b = b, a
        # outward normal of edge a->b of a counter-clockwise (x, z) polygon: (dz, -dx)
        origin = (a[0], y0, a[1])
        edge = (b[0] - a[0], 0.0, b[1] - a[1])
        builder.add_rect(origin, (0.0, y1 - y0, 0.0), edge, tag=SIDE_EDGE)


def build_mesh():
    """The stool as one mesh of closed shells (boards, treads and rail overlap slightly)."""
    builder = MeshBuilder()
    _add_board(builder, -HALF_WIDTH, -HALF_WIDTH + BOARD_T)
    _add_board(builder, HALF_WIDTH - BOARD_T, HALF_WIDTH)
    sink = 0.001  # treads sit 1 mm into the boards: no coincident faces
    builder.add_box(
        (-0.012, -TREAD_HALF, LOW_Z - sink), (0.215, TREAD_HALF, LOW_Z + TREAD_T), tag=TREAD
    )
    builder.add_box(
        (0.195, -TREAD_HALF, TOP_Z - sink), (DEPTH, TREAD_HALF, TOP_Z + TREAD_T), tag=TREAD
    )
    rail_y = HALF_WIDTH - BOARD_T + 0.004
    builder.add_box((DEPTH - 0.06, -rail_y, 0.09), (DEPTH - 0.038, rail_y, 0.15), tag=RAIL)
    return builder.build()


# ------------------------------------------------------------------------- the artist's look
def _tread_nosing(samples) -> tuple[np.ndarray, np.ndarray]:
    """(distance behind the nosing of the tread under each texel, m; on a tread top?)."""
    p = samples.points
    top = (samples.tags == TREAD) & (samples.normals[:, 2] > 0.9)
    front = np.where(p[:, 2] > (LOW_Z + TOP_Z) / 2, 0.195, -0.012)
    return p[:, 0] - front, top


def _streaks(samples, seed: int) -> np.ndarray:
    """(k,) brush streak field around 0: strokes run along each part's long side."""
    p = samples.points
    along = np.where(samples.tags[:, None] == TREAD, [6.0, 0.4, 6.0], [0.4, 6.0, 0.4])
    along = np.where(samples.tags[:, None] == SIDE_FACE, [1.2, 6.0, 0.25], along)
    coarse = fbm(p / 0.05 * along, seed) - 0.5
    fine = value_noise(p / 0.004 * along, seed + 17) - 0.5
    return coarse + 0.35 * fine


def stripe_mask(samples) -> np.ndarray:
    """(k,) 1 on the yellow bars of the hazard stripe along each tread's nosing (top and
    front edge), 0 on its black bars, NaN off the stripe."""
    behind, top = _tread_nosing(samples)
    p = samples.points
    front_face = (samples.tags == TREAD) & (samples.normals[:, 0] < -0.9)
    on = (top & (behind < STRIPE_WIDTH)) | front_face
    diagonal = (p[:, 1] + np.where(front_face, -p[:, 2], behind)) / STRIPE_PERIOD
    yellow = (np.floor(diagonal * 2.0) % 2 == 0).astype(float)
    return np.where(on, yellow, np.nan)


def base_colour(samples, enamel: np.ndarray) -> np.ndarray:
    """(k, 3) sRGB-encoded diffuse texture: enamel with streaks, the stripe on the nosings."""
    streak = _streaks(samples, SEED)
    colour = enamel[None, :] * (1.0 + 0.10 * streak[:, None])
    stripe = stripe_mask(samples)
    on = ~np.isnan(stripe)
    bars = np.where(stripe[on, None] > 0.5, STRIPE_YELLOW, STRIPE_BLACK)
    colour[on] = bars * (1.0 + 0.05 * streak[on, None])
    return np.clip(colour, 0.0, 1.0)


def roughness(samples) -> np.ndarray:
    """(k,) enamel is glossy, the stripe's paint a little less."""
    streak = _streaks(samples, SEED + 3)
    value = 0.30 + 0.06 * streak
    return np.clip(np.where(np.isnan(stripe_mask(samples)), value, value + 0.12), 0.0, 1.0)


def height(samples) -> np.ndarray:
    """(k,) relief of the enamel, metres (for the normal map): brush ridges a few
    millimetres apart along the strokes, 0.1 mm deep, over a gentle orange peel."""
    p = samples.points
    along = np.where(samples.tags[:, None] == TREAD, [8.0, 0.3, 8.0], [0.3, 8.0, 0.3])
    along = np.where(samples.tags[:, None] == SIDE_FACE, [1.0, 8.0, 0.2], along)
    ridges = value_noise(p / 0.004 * along, SEED + 5) - 0.5
    peel = fbm(p / 0.03, SEED + 6) - 0.5
    return 0.0002 * ridges + 0.0002 * peel


def normal_texture(samples, uv_per_metre: float) -> np.ndarray:
    """(N, N, 3) unit tangent-space normals (+Y = towards increasing t) of :func:`height`, by
    finite differences in the texture (charts are not mirrored)."""
    n = samples.covered.shape[0]
    relief = fill_map(samples, 0.5 + height(samples) / 0.001) * 0.001  # metres, dilated
    texel = 1.0 / (uv_per_metre * n)  # metres per texel
    d_row, d_col = np.gradient(relief, texel)
    normal = np.stack([-d_col, d_row, np.ones_like(relief)], axis=-1)  # rows run down: -t
    # flat where a difference would reach past the dilated charts (no cliffs at their rim)
    inside = ndimage.binary_erosion(fill_map(samples, np.ones(len(samples.points))) > 0.5)
    normal[~inside] = (0.0, 0.0, 1.0)
    return normal / np.linalg.norm(normal, axis=-1, keepdims=True)


def usage(samples) -> np.ndarray:
    """(k,) painted usage: feet on the treads, hands on edges, scuffs low on the sides."""
    p = samples.points
    behind, top = _tread_nosing(samples)
    middle = gauss(p[:, 1], 0.0, 0.11)
    feet = top * middle * (0.55 + 0.45 * gauss(behind, 0.03, 0.06))
    nosing = (samples.tags == TREAD) & (samples.normals[:, 0] < -0.9)
    feet = np.maximum(feet, nosing * 0.8 * gauss(p[:, 1], 0.0, 0.14))
    upper = (samples.tags == TREAD) & (p[:, 2] > TOP_Z)
    edges = np.maximum(gauss(np.abs(p[:, 1]), TREAD_HALF, 0.03), gauss(p[:, 0], DEPTH, 0.03))
    hands = upper * edges
    side = samples.tags != TREAD
    grab = side * gauss(p[:, 0], 0.02, 0.035) * smoothstep(0.05, 0.2, p[:, 2])
    scuff = side * gauss(p[:, 2], 0.0, 0.05) + side * gauss(p[:, 0], 0.02, 0.02) * 0.5
    strength = np.maximum.reduce([feet, 0.8 * hands, 0.7 * grab, 0.6 * scuff])
    return brush(strength, p, seed=SEED, stroke_size=0.05, breakup=0.5)


# -------------------------------------------------------------------------------- authoring
TEAL_MTLX = """<?xml version="1.0"?>
<materialx version="1.39" colorspace="lin_rec709">
  <nodegraph name="NG_enamel_teal" fileprefix="textures/">
    <texcoord name="uv" type="vector2" />
    <image name="base_image" type="color3">
      <input name="file" type="filename" value="stool_teal_base.png" colorspace="srgb_texture" />
      <input name="texcoord" type="vector2" nodename="uv" />
    </image>
    <image name="rough_image" type="float">
      <input name="file" type="filename" value="stool_roughness.png" />
      <input name="texcoord" type="vector2" nodename="uv" />
    </image>
    <image name="normal_image" type="vector3">
      <input name="file" type="filename" value="stool_normal.png" />
      <input name="texcoord" type="vector2" nodename="uv" />
    </image>
    <normalmap name="normal_map" type="vector3">
      <input name="in" type="vector3" nodename="normal_image" />
    </normalmap>
    <output name="base_color_out" type="color3" nodename="base_image" />
    <output name="roughness_out" type="float" nodename="rough_image" />
    <output name="normal_out" type="vector3" nodename="normal_map" />
  </nodegraph>
  <standard_surface name="SR_enamel_teal" type="surfaceshader">
    <input name="base" type="float" value="1.0" />
    <input name="base_color" type="color3" nodegraph="NG_enamel_teal" output="base_color_out" />
    <input name="specular_roughness" type="float" nodegraph="NG_enamel_teal"
           output="roughness_out" />
    <input name="metalness" type="float" value="0.0" />
    <input name="normal" type="vector3" nodegraph="NG_enamel_teal" output="normal_out" />
  </standard_surface>
  <surfacematerial name="M_enamel_teal" type="material">
    <input name="surfaceshader" type="surfaceshader" nodename="SR_enamel_teal" />
  </surfacematerial>
</materialx>
"""


def _texture(stage, path, file, st, colour_space, *, normal=False):
    shader = UsdShade.Shader.Define(stage, path)
    shader.CreateIdAttr("UsdUVTexture")
    shader.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(file))
    shader.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st)
    shader.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(colour_space)
    if normal:
        shader.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2, 2, 2, 1))
        shader.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-1, -1, -1, 0))
    return shader


def _preview_look(stage, path: str) -> UsdShade.Material:
    """The enamelRed material: UsdPreviewSurface over three UsdUVTextures."""
    material = UsdShade.Material.Define(stage, path)
    reader = UsdShade.Shader.Define(stage, f"{path}/uv")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    st = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    surface = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    surface.CreateIdAttr("UsdPreviewSurface")
    base = _texture(stage, f"{path}/Base", "./textures/stool_red_base.png", st, "sRGB")
    rough = _texture(stage, f"{path}/Roughness", "./textures/stool_roughness.png", st, "raw")
    normal_file = "./textures/stool_normal.png"
    normal = _texture(stage, f"{path}/Normal", normal_file, st, "raw", normal=True)
    for name, kind, shader, out in (
        ("diffuseColor", Sdf.ValueTypeNames.Color3f, base, "rgb"),
        ("roughness", Sdf.ValueTypeNames.Float, rough, "r"),
        ("normal", Sdf.ValueTypeNames.Normal3f, normal, "rgb"),
    ):
        output = shader.CreateOutput(out, Sdf.ValueTypeNames.Float3 if out == "rgb" else kind)
        surface.CreateInput(name, kind).ConnectToSource(output)
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    return material


def _write(path: Path, image: np.ndarray, kind: str) -> None:
    """``color``: sRGB-encoded values (what the artist painted), ``data`` and ``normal`` as
    :func:`usdwear.files.textures.write_texture` takes them."""
    from usdwear.files.textures import decode_srgb, write_texture

    pixels = np.asarray(image, dtype=np.float32)
    if kind == "color":
        pixels = decode_srgb(np.clip(pixels, 0.0, 1.0))
    write_texture(path, pixels, kind=kind, bit_depth=8)


def write_asset(folder: Path) -> BuiltMesh:
    """``folder/assets/stool.usda``, its textures and ``stool_teal.mtlx``."""
    mesh = build_mesh()
    assets = folder / "assets"
    (assets / "textures").mkdir(parents=True, exist_ok=True)
    samples = sample_surface(mesh, TEXTURE_RESOLUTION)

    def image(values: np.ndarray) -> np.ndarray:
        channels = values.reshape(len(values), -1)
        return np.stack([fill_map(samples, channels[:, c]) for c in range(channels.shape[1])], -1)

    textures = assets / "textures"
    _write(textures / "stool_red_base.png", image(base_colour(samples, RED)), "color")
    _write(textures / "stool_teal_base.png", image(base_colour(samples, TEAL)), "color")
    _write(textures / "stool_roughness.png", image(roughness(samples))[..., 0], "data")
    _write(textures / "stool_normal.png", normal_texture(samples, mesh.uv_scale), "normal")
    (assets / "stool_teal.mtlx").write_text(TEAL_MTLX)

    stage = authoring.new_stage("Z", 1.0, "Stool", path=assets / "stool.usda")
    root = stage.GetDefaultPrim()
    prim = authoring.define_mesh(stage, "/Stool/Body", mesh, indexed_st=True)
    variants = root.GetVariantSets().AddVariantSet("shadingVariant")
    for name in ("enamelRed", "enamelTeal"):
        variants.AddVariant(name)
        variants.SetVariantSelection(name)
        with variants.GetVariantEditContext():
            if name == "enamelRed":
                material = _preview_look(stage, "/Stool/Looks/EnamelRed")
                authoring.bind_material(prim, material)
            else:
                scope = stage.DefinePrim("/Stool/MaterialX", "Scope")
                scope.GetReferences().AddReference("./stool_teal.mtlx", "/MaterialX")
                binding = UsdShade.MaterialBindingAPI.Apply(prim)
                binding.GetDirectBindingRel().SetTargets(
                    [Sdf.Path("/Stool/MaterialX/Materials/M_enamel_teal")]
                )
    variants.SetVariantSelection("enamelRed")
    authoring.save(stage, assets / "stool.usda")
    return mesh


def generate(out_dir: Path) -> None:
    """Write ``out_dir/step_stool/``: the asset, its look, the usage map and the scene."""
    folder = out_dir / NAME
    mesh = write_asset(folder)
    (folder / "maps").mkdir(parents=True, exist_ok=True)
    from .paint import paint_mesh_maps

    paint_mesh_maps(mesh, MAP_RESOLUTION, {folder / "maps/stool_used.png": (usage, 8)})

    stage = authoring.new_stage("Z", 1.0, "Workshop", path=folder / f"{NAME}.usda")
    Usd.ModelAPI(stage.GetDefaultPrim()).SetKind("assembly")
    floor = UsdGeom.Mesh.Define(stage, "/Workshop/Floor")
    floor.CreatePointsAttr([(-1.5, -1.5, 0), (1.5, -1.5, 0), (1.5, 1.5, 0), (-1.5, 1.5, 0)])
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    floor.CreateExtentAttr([(-1.5, -1.5, 0), (1.5, 1.5, 0)])
    floor.CreateSubdivisionSchemeAttr("none")
    concrete = authoring.define_artist_material(
        stage, "/Workshop/Looks/Concrete", (0.34, 0.33, 0.31), roughness=0.85
    )
    authoring.bind_material(floor.GetPrim(), concrete)
    for name, x, turn, variant, seed in (
        ("StoolRed", -0.32, 20.0, "enamelRed", SEED),
        ("StoolTeal", 0.32, -25.0, "enamelTeal", SEED + 1),
    ):
        prim = authoring.define_xform(stage, f"/Workshop/{name}", translate=(x, 0, 0))
        UsdGeom.Xformable(prim).AddRotateZOp().Set(turn)
        prim.GetReferences().AddReference("./assets/stool.usda")
        prim.GetVariantSet("shadingVariant").SetVariantSelection(variant)
        authoring.apply_wear_root(
            prim,
            {
                "finish": "bound",
                "underMaterial": "wood",
                "usageMap": authoring.map_asset("stool_used"),
                "minUsage": 0.05,
                "maxUsage": 0.95,
                "stairs": True,
                "seed": seed,
                "texelDensity": TEXEL_DENSITY,
                "defaultStory": "tenYears",
            },
            {"oneYear": {"usageScale": 0.45}, "tenYears": {"usageScale": 1.0}},
        )
    authoring.save(stage, folder / f"{NAME}.usda")
