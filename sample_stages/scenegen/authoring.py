"""Author sample stages: Xforms, meshes, an artist material and the wear schema attributes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt

from .meshbuild import BuiltMesh


class SampleAuthoringError(RuntimeError):
    """A sample stage asked for an attribute the wear schema does not define."""


def new_stage(
    up_axis: str, meters_per_unit: float, root_name: str, *, path: Path | None = None
) -> Usd.Stage:
    """In-memory stage with upAxis, metersPerUnit and a defaultPrim Xform ``/root_name``;
    with ``path``, anchored there (relative references then compose while authoring)."""
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        layer = Sdf.Layer.FindOrOpen(str(path)) or Sdf.Layer.CreateNew(str(path))
        layer.Clear()
        stage = Usd.Stage.Open(layer)
    else:
        stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    root = UsdGeom.Xform.Define(stage, f"/{root_name}").GetPrim()
    Usd.ModelAPI(root).SetKind("component")
    stage.SetDefaultPrim(root)
    return stage


def define_xform(stage, path: str, *, translate=None, rotate_y=None, rotate_z=None):
    """Xform at ``path`` with optional translate then rotate ops (degrees)."""
    xform = UsdGeom.Xform.Define(stage, path)
    if translate is not None:
        xform.AddTranslateOp().Set(Gf.Vec3d(*map(float, translate)))
    if rotate_y is not None:
        xform.AddRotateYOp().Set(float(rotate_y))
    if rotate_z is not None:
        xform.AddRotateZOp().Set(float(rotate_z))
    return xform.GetPrim()


def define_mesh(stage, path: str, mesh: BuiltMesh, *, indexed_st: bool = True) -> Usd.Prim:
    """Author a polygonal mesh with faceVarying ``primvars:st`` and normals."""
    usd_mesh = UsdGeom.Mesh.Define(stage, path)
    usd_mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(mesh.points.astype(np.float32)))
    usd_mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(mesh.face_vertex_counts))
    usd_mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.face_vertex_indices))
    usd_mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(mesh.extent().astype(np.float32)))
    usd_mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    usd_mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    usd_mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(mesh.normals))
    usd_mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
    st = UsdGeom.PrimvarsAPI(usd_mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    if indexed_st:
        st.Set(Vt.Vec2fArray.FromNumpy(mesh.st_values))
        st.SetIndices(Vt.IntArray.FromNumpy(mesh.st_indices))
    else:
        st.Set(Vt.Vec2fArray.FromNumpy(mesh.st_values[mesh.st_indices]))
    return usd_mesh.GetPrim()


def define_artist_material(stage, path: str, color, *, roughness: float = 0.6):
    """A plain UsdPreviewSurface material, as the artist authored it before usdwear."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(roughness))
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def bind_material(prim: Usd.Prim, material: UsdShade.Material) -> None:
    """Direct ``material:binding`` on the prim (what usdwear's variants must override)."""
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def set_wear(prim: Usd.Prim, name: str, value) -> None:
    """Set a schema-defined wear attribute, failing loudly if the schema does not define it.

    ``name`` is the full attribute name (``wear:seed``, ``wear:story:busy:usageScale``). The
    prim must already carry the API schema that defines it.
    """
    attribute = prim.GetAttribute(name)
    if not attribute.IsValid():
        raise SampleAuthoringError(
            f"<{prim.GetPath()}> {name}: not defined by the applied wear schemas "
            f"{list(prim.GetAppliedSchemas())}; apply WearAPI / WearStoryAPI:<story> first"
        )
    attribute.Set(value)


def apply_wear_root(prim: Usd.Prim, settings: dict, stories: dict) -> None:
    """Apply WearAPI with ``settings`` (``wear:`` names without prefix) and declare stories.

    ``stories`` maps a story name to its attributes (``usageMap``, ``usageScale``).
    """
    prim.ApplyAPI("WearAPI")
    for name, value in settings.items():
        set_wear(prim, f"wear:{name}", value)
    apply_stories(prim, stories)


def apply_stories(prim: Usd.Prim, stories: dict) -> None:
    """Apply WearStoryAPI:<story> and set its attributes on ``prim``."""
    for story, values in stories.items():
        prim.ApplyAPI("WearStoryAPI", story)
        for name, value in values.items():
            set_wear(prim, f"wear:story:{story}:{name}", value)


def map_asset(name: str) -> Sdf.AssetPath:
    """``./maps/<name>.png`` relative to the stage file."""
    return Sdf.AssetPath(f"./maps/{name}.png")


def save(stage: Usd.Stage, path: Path) -> None:
    """Export the root layer as text (deterministic: no timestamps)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not stage.GetRootLayer().Export(str(path)):
        raise OSError(f"{path}: cannot export stage")
