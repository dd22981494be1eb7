"""``usdwear process`` as named phases a Python user can call one by one.

    collect ─▶ bake ─▶ derive (usage, masks, layering) ─▶ write ─▶ author ─▶ report

Incremental by construction: each (mesh, story) gets an *inputs hash* of everything its
textures are derived from (bake key: geometry, occluders in reach and bake settings; the
usage map's bytes; the story and wear settings; the texture options; the code version).
Texture files carry a short form of that hash in their names, so

- a re-run whose hashes match the overlay's recorded ones writes nothing;
- new textures never overwrite the files the previous overlay points at: until the new
  overlay is renamed into place (atomically) the previous output stays complete and usable;
- files no longer referenced are removed only after the new overlay is in place, and what a
  killed run wrote without authoring it is swept once no other run is active.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import re
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdUtils

import usdwear
from usdwear.atomic import remove_stale_temp_files
from usdwear.errors import GeometryError, UsageError, UsageMapError, UsdwearError
from usdwear.progress import Progress
from usdwear.schema import settings as wear_settings
from usdwear.usd.stage_io import open_stage, save_layer_atomically

log = logging.getLogger(__name__)

#: bump when a change to derivation makes old textures wrong (forces re-processing)
PIPELINE_VERSION = "4"
PROVENANCE_KEY = "usdwear"
MATERIALS_SCOPE = "WearMaterials"
COLLECTION_PREFIX = "wear_"
#: channel name -> (texture kind for usdwear.textures, PNG bit depth)
TEXTURE_CHANNELS = {
    "baseColor": ("color", 8),
    "roughness": ("data", 8),
    "normal": ("normal", 16),
    "occlusion": ("data", 8),
}
_HASH_CHARS = 12


@dataclass
class ProcessOptions:
    """Options of :func:`process` (the CLI flags of ``usdwear process``)."""

    output: Path | None = None
    stories: list[str] | None = None
    only: list[str] | None = None
    resolution: int | None = None
    jobs: int = 1
    force: bool = False
    cache_dir: Path | None = None
    texture_format: str = "png"
    ao_rays: int = 64
    #: leave instanceable prims at or below wear roots instanced (Hydra then shows each
    #: prototype's own materials on them: only for renderers that resolve bindings per
    #: instance proxy); None: as the existing overlay records it (default False). Instances
    #: *above* a wear root are de-instanced regardless: the overlay could not reach inside.
    keep_instances: bool | None = None


@dataclass
class MeshTask:
    """One wear mesh to process: where it is, its settings and its geometry."""

    root_path: str
    mesh_path: str
    mesh_id: str
    settings: wear_settings.WearSettings
    stories: dict[str, wear_settings.StorySettings]
    geometry: object = None  # MeshGeometry


@dataclass
class RootTask:
    """One wear root: its meshes, its stories and the default selection."""

    path: str
    root_id: str
    stories: list[str]
    default_story: str
    meshes: list[MeshTask] = field(default_factory=list)
    #: instance prims above its meshes (between, at or above the root) the overlay turns into
    #: ordinary prims: Hydra does not honour a binding from outside an instance's prototype,
    #: and every instance gets wear textures of its own anyway
    instances: list[str] = field(default_factory=list)


@dataclass
class StoryResult:
    """What was produced for one (mesh, story)."""

    mesh_path: str
    story: str
    inputs_hash: str
    textures: dict[str, str]  # channel -> path relative to the overlay's folder ("./...")
    written: bool
    #: UV primvar the material reads and the process options it was made with; set for
    #: records carried over from a previous overlay (a run's own come from its task/options)
    uv_set: str = ""
    options: dict | None = None
    #: the inputs record hashed into inputs_hash, plus ``mesh_bake`` (the bake key of the
    #: mesh alone, to tell its own geometry from its neighbours'), JSON; "" if unknown
    record: str = ""


class PriorRecord(NamedTuple):
    """What an existing overlay's material says about one (mesh, story)."""

    inputs_hash: str
    textures: dict
    uv_set: str
    options: dict
    record: str = ""


def _count(n: int, one: str, many: str | None = None) -> str:
    return f"{n} {one if n == 1 else (many or one + 's')}"


@dataclass
class ProcessResult:
    """Summary of one :func:`process` run (``--json`` prints :meth:`as_dict`)."""

    source: str
    overlay: str
    roots: int = 0
    meshes: int = 0
    stories: int = 0
    textures_written: int = 0
    textures_skipped: int = 0
    bakes_cached: int = 0
    bakes_computed: int = 0
    seconds: float = 0.0
    overlay_written: bool = False
    #: texture / temp files no overlay referenced (left by killed or superseded runs), removed
    files_removed: int = 0
    errors: list[str] = field(default_factory=list)
    results: list[StoryResult] = field(default_factory=list)

    def as_dict(self) -> dict:
        data = {k: v for k, v in self.__dict__.items() if k != "results"}
        data["materials"] = [r.__dict__ for r in self.results]
        return data

    def summary(self) -> str:
        return (
            f"{_count(self.meshes, 'mesh', 'meshes')} x {_count(self.stories, 'story', 'stories')}"
            f" in {_count(self.roots, 'wear root')}: "
            f"{_count(self.textures_written, 'texture')} written, {self.textures_skipped} skipped, "
            f"bakes {self.bakes_computed} computed / {self.bakes_cached} cached, "
            f"{_count(len(self.errors), 'error')}, {self.seconds:.1f} s -> "
            + (self.overlay if self.overlay_written else f"{self.overlay} NOT updated")
            + (f" ({self.files_removed} stale files removed)" if self.files_removed else "")
        )


#: key of the inputs record (JSON) in a material's ``customData.usdwear``
INPUTS_RECORD_KEY = "inputsRecord"

#: material purposes the wear binding is authored for (UsdShade's standard three)
MATERIAL_PURPOSES = (UsdShade.Tokens.allPurpose, UsdShade.Tokens.preview, UsdShade.Tokens.full)


# --- names ---------------------------------------------------------------------------------

_UNSAFE = re.compile(r"[^A-Za-z0-9_]")


def path_id(path: str) -> str:
    """An identifier- and file-name-safe id of a prim path: ``/A/B`` -> ``A__B``."""
    return _UNSAFE.sub("_", str(path).strip("/").replace("/", "__")) or "root"


def default_overlay_path(source: Path) -> Path:
    """``shot.usda`` -> ``shot.wear.usda`` beside it."""
    return source.with_name(source.stem + ".wear" + source.suffix)


def texture_folder_name(overlay: Path) -> str:
    """``shot.wear.usda`` -> ``shot_wear`` (the folder beside the overlay)."""
    stem = overlay.stem
    stem = stem[: -len(".wear")] if stem.endswith(".wear") else stem
    return stem + "_wear"


# --- collect -------------------------------------------------------------------------------


def collect(stage: Usd.Stage, options: ProcessOptions) -> list[RootTask]:
    """Find wear roots, their meshes and stories, with settings validated.

    Raises a UsdwearError naming the prim and attribute for any invalid setting.
    """
    roots = []
    for root in wear_settings.find_wear_roots(stage):
        names = wear_settings.stories(root)
        for name in names:
            if name != wear_settings.IMPLICIT_STORY:
                wear_settings.check_story_name(name)
        selected = [s for s in names if not options.stories or s in options.stories]
        task = RootTask(
            path=str(root.GetPath()),
            root_id=path_id(root.GetPath()),
            stories=selected,
            default_story=wear_settings.default_story(root),
        )
        taken = set()
        instances: set[str] = set()
        for mesh in wear_settings.wear_meshes(root):
            mesh_path = str(mesh.GetPath())
            if mesh.IsInstanceProxy():
                # every instance above the mesh, also above the wear root (a set referenced
                # as an instance): its prototype would keep the source's materials
                above = mesh.GetParent()
                while above and not above.IsPseudoRoot():
                    kept = options.keep_instances and above.GetPath().HasPrefix(root.GetPath())
                    if above.IsInstance() and not kept:
                        instances.add(str(above.GetPath()))
                    above = above.GetParent()
            # ids are given over every mesh of the root, so --only cannot change them
            mesh_id = path_id(mesh.GetPath().MakeRelativePath(root.GetPath()))
            while mesh_id in taken:  # paths that differ only in unsafe characters
                mesh_id += "_"
            taken.add(mesh_id)
            if options.only and not any(
                mesh_path == p or mesh_path.startswith(p.rstrip("/") + "/") for p in options.only
            ):
                continue
            task.meshes.append(
                MeshTask(
                    root_path=task.path,
                    mesh_path=mesh_path,
                    mesh_id=mesh_id,
                    settings=wear_settings.effective_settings(mesh),
                    stories={s: wear_settings.story_settings(mesh, s) for s in selected},
                )
            )
        task.instances = sorted(instances)
        roots.append(task)
    if options.only:
        found = [t.mesh_path for r in roots for t in r.meshes]
        for wanted in options.only:
            if not any(m == wanted or m.startswith(wanted.rstrip("/") + "/") for m in found):
                raise UsageError(
                    f"--only {wanted}: no wear mesh at or under this prim; wear meshes: "
                    + ", ".join(
                        str(m.GetPath())
                        for r in wear_settings.find_wear_roots(stage)
                        for m in wear_settings.wear_meshes(r)
                    )
                )
    if options.stories:
        known = {s for r in roots for s in r.stories}
        missing = sorted(set(options.stories) - known)
        if missing:
            every = {
                s for r in wear_settings.find_wear_roots(stage) for s in wear_settings.stories(r)
            }
            why = (
                "the variant of the asset as authored, nothing to process"
                if missing[0] == wear_settings.NONE_STORY
                else "no wear root has this story"
            )
            raise UsageError(f"--story {missing[0]}: {why}; stories: {sorted(every)}")
    return roots


def extract_geometry(stage: Usd.Stage, roots: list[RootTask]) -> tuple[list, list[str]]:
    """Extract every task's MeshGeometry and the stage's occluders (for stage-aware AO).

    A mesh that cannot be baked is dropped from its root with its error returned, so one bad
    mesh does not stop the others. Returns ``(occluders, errors)``.
    """
    from usdwear.usd.geometry import extract_mesh, scene_meshes

    cache = UsdGeom.XformCache()
    errors = []
    for root in roots:
        kept = []
        for task in root.meshes:
            try:
                task.geometry = extract_mesh(
                    stage.GetPrimAtPath(task.mesh_path),
                    uv_set=task.settings.uv_set,
                    xform_cache=cache,
                )
            except GeometryError as error:
                errors.append(str(error))
                continue
            kept.append(task)
        root.meshes = kept
    return scene_meshes(stage, xform_cache=cache), errors


# --- bake ----------------------------------------------------------------------------------


def bake_settings_for(task: MeshTask, options: ProcessOptions):
    """The BakeSettings of one mesh, in its stage's units."""
    from usdwear.bake import BakeSettings

    mpu = task.geometry.meters_per_unit
    return BakeSettings(
        resolution=options.resolution or task.settings.resolution,
        ao_rays=options.ao_rays,
        ao_distance=(task.settings.ao_distance / mpu) if task.settings.ao_distance else None,
        seed=task.settings.seed,
        bake_alone=task.settings.bake_alone,
    )


def occluders_for(task: MeshTask, scene: list) -> list:
    """Other meshes of the stage that may occlude ``task`` (none when it bakes alone)."""
    if task.settings.bake_alone:
        return []
    return [g for g in scene if g.prim_path != task.mesh_path]


def cache_directory(options: ProcessOptions, overlay: Path) -> Path:
    if options.cache_dir:
        return Path(options.cache_dir)
    if os.environ.get("USDWEAR_CACHE"):
        return Path(os.environ["USDWEAR_CACHE"])
    return overlay.parent / texture_folder_name(overlay) / ".cache"


# --- inputs hash (provenance) --------------------------------------------------------------


def _file_digest(path: str | None) -> str:
    if not path:
        return "none"
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return f"unreadable:{path}"


def _array_digest(values) -> str:
    if values is None:
        return "none"
    values = np.ascontiguousarray(values)
    return hashlib.sha256(values.tobytes() + str(values.shape).encode()).hexdigest()


def inputs_hash(task: MeshTask, story: str, bake_key: str, options: ProcessOptions) -> str:
    """Hash of everything the (mesh, story) textures are derived from (:func:`inputs_record`)."""
    return record_digest(inputs_record(task, story, bake_key, options))


def record_digest(record: dict) -> str:
    """sha256 hex of an :func:`inputs_record` (its canonical JSON)."""
    text = json.dumps(record, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def inputs_record(task: MeshTask, story: str, bake_key: str, options: ProcessOptions) -> dict:
    """Everything the (mesh, story) textures are derived from, as JSON-able values.

    Its digest is the material's ``inputsHash``; the record itself is kept beside it
    (``customData.usdwear.inputsRecord``) so ``validate`` can name what changed.
    """
    story_settings = task.stories[story]
    return {
        "pipeline": PIPELINE_VERSION,
        "bake": bake_key,
        # the usage map enters by content below; the default story changes no texture
        "settings": {
            k: v
            for k, v in task.settings.as_dict().items()
            if "usage_map" not in k and k != "default_story"
        },
        "usage_scale": story_settings.usage_scale,
        "usage_map": _file_digest(story_settings.usage_map),
        # a mesh painted through primvars:wear:usage: its values are an input too
        "corner_usage": _array_digest(task.geometry.corner_usage if task.geometry else None),
        "texture_format": options.texture_format,
        "resolution": options.resolution or task.settings.resolution,
    }


def recorded_options_of(options: ProcessOptions) -> dict:
    """The options a material records (what changes its output besides its inputs)."""
    return {
        "resolution": int(options.resolution or 0),
        "aoRays": int(options.ao_rays),
        "textureFormat": options.texture_format,
    }


def recorded_options(record: dict | None) -> ProcessOptions:
    """The ProcessOptions a material's ``customData.usdwear`` says it was made with.

    ``process`` flags such as ``--resolution`` and ``--rays`` change the output, so staleness
    must be judged against the options actually used, not the defaults.
    """
    used = (record or {}).get("options") or {}
    return ProcessOptions(
        resolution=used.get("resolution") or None,
        ao_rays=int(used.get("aoRays", ProcessOptions.ao_rays)),
        texture_format=str(used.get("textureFormat", ProcessOptions.texture_format)),
    )


def expected_inputs_hash(
    mesh_prim: Usd.Prim,
    story: str,
    *,
    options: ProcessOptions | None = None,
    scene: list | None = None,
) -> str:
    """The inputs hash ``process`` would record now for ``mesh_prim`` in ``story``.

    Used by ``usdwear validate`` to report stale output; pass the options the output was made
    with (:func:`recorded_options` of the material's ``customData.usdwear``). Extracts
    geometry (cheap) but never bakes: the bake key hashes the bake's inputs, not its result.
    ``scene`` is ``usd.geometry.scene_meshes(stage)``: pass it when checking many meshes of
    one stage so the occluders are read once, not once per mesh.
    """
    return record_digest(current_inputs(mesh_prim, story, options=options, scene=scene).record)


class CurrentInputs(NamedTuple):
    """What ``process`` would hash now for one (mesh, story) (:func:`current_inputs`)."""

    task: MeshTask
    bake_key: str
    #: the bake key of the mesh alone (no occluders): tells its own geometry from neighbours'
    mesh_bake_key: str
    record: dict


def current_inputs(
    mesh_prim: Usd.Prim,
    story: str,
    *,
    options: ProcessOptions | None = None,
    scene: list | None = None,
) -> CurrentInputs:
    """The :func:`inputs_record` of ``mesh_prim`` in ``story`` as the stage is now (see
    :func:`expected_inputs_hash` for ``options`` and ``scene``)."""
    from usdwear.cache.bake import bake_key
    from usdwear.usd.geometry import extract_mesh, scene_meshes

    options = options or ProcessOptions()
    stage = mesh_prim.GetStage()
    root = wear_settings.wear_root_of(mesh_prim)
    task = MeshTask(
        root_path=str(root.GetPath()),
        mesh_path=str(mesh_prim.GetPath()),
        mesh_id=path_id(mesh_prim.GetPath().MakeRelativePath(root.GetPath())),
        settings=wear_settings.effective_settings(mesh_prim),
        stories={story: wear_settings.story_settings(mesh_prim, story)},
    )
    cache = UsdGeom.XformCache()
    task.geometry = extract_mesh(mesh_prim, uv_set=task.settings.uv_set, xform_cache=cache)
    if scene is None:
        scene = scene_meshes(stage, xform_cache=cache)
    settings = bake_settings_for(task, options)
    key = bake_key(task.geometry, occluders_for(task, scene), settings)
    return CurrentInputs(
        task, key, bake_key(task.geometry, [], settings), inputs_record(task, story, key, options)
    )


# --- derive --------------------------------------------------------------------------------


def wear_parameters(task: MeshTask):
    from usdwear.wear.masks import WearParameters

    s = task.settings
    return WearParameters(
        under_material=s.under_material,
        paint_color=s.paint_color,
        stairs=s.stairs,
        pattern_scale=s.pattern_scale,
        seed=s.seed,
    )


def story_usage(task: MeshTask, story: str, maps) -> np.ndarray:
    """Usage in [0, 1] per texel for one story: map, else primvar, else untouched (0)."""
    from usdwear.textures import read_usage_map
    from usdwear.wear.usage import remap_usage, usage_from_corners

    s = task.stories[story]
    if s.usage_map:
        attribute = (
            wear_settings.story_attribute(story, "usageMap")
            if s.usage_map_authored != task.settings.usage_map_authored
            else "wear:usageMap"
        )
        if not Path(s.usage_map).is_file():
            raise UsageMapError(
                f"<{task.mesh_path}> {attribute} = @{s.usage_map_authored}@: file not found "
                f"(looked for {s.usage_map}); paint the map or fix the path"
            )
        painted = read_usage_map(
            s.usage_map, resolution=maps.resolution, prim_path=task.mesh_path, attribute=attribute
        )
    elif task.geometry.corner_usage is not None:
        painted = usage_from_corners(task.geometry.corner_usage, maps)
    else:
        log.warning(
            "<%s> has no usage map and no %s primvar in story %s: treated as untouched (usage 0)",
            task.mesh_path,
            wear_settings.USAGE_PRIMVAR,
            story,
        )
        painted = np.zeros((maps.resolution, maps.resolution), np.float32)
    return remap_usage(
        painted,
        min_usage=task.settings.min_usage,
        max_usage=task.settings.max_usage,
        usage_scale=s.usage_scale,
    )


def derive(task: MeshTask, story: str, maps, patterns=None):
    """Masks and PBR channels of one (mesh, story).

    ``patterns`` (``usdwear.wear.masks.precompute_patterns``) are story-independent: pass the
    same ones for every story of a mesh.
    """
    from usdwear.layer import derive as layer_derive

    return layer_derive(
        maps, story_usage(task, story, maps), wear_parameters(task), patterns=patterns
    )


def channel_arrays(task: MeshTask, story: str, maps, patterns):
    """``(channel, array)`` of one (mesh, story) for :func:`write_channels`, one at a time.

    Base colour, roughness and occlusion come from ``usdwear.layer.story_channels`` (masks in
    row blocks); the normal map is derived only after they were handed out, so a caller that
    drops each array after writing it never holds more than the surface maps and one normal.
    """
    from usdwear.layer import normal_from_height, story_channels

    surface = story_channels(
        maps, story_usage(task, story, maps), wear_parameters(task), patterns=patterns
    )
    for channel, name in (
        ("baseColor", "base_color"),
        ("roughness", "roughness"),
        ("occlusion", "occlusion"),
    ):
        yield channel, surface.pop(name)
    height = surface.pop("height")
    normal = normal_from_height(height, maps.texel_size, maps.position)
    del height
    yield "normal", normal


# --- write ---------------------------------------------------------------------------------


def material_uv_set(task: MeshTask) -> str:
    """The UV primvar a mesh's wear material reads: the set extraction used (a fallback may
    have applied), else the mesh's ``wear:uvSet``."""
    return (task.geometry.extras.get("uv_set") if task.geometry else None) or task.settings.uv_set


def texture_paths(root: RootTask, task: MeshTask, story: str, digest: str, options) -> dict:
    """channel -> path relative to the overlay folder, content-addressed by ``digest``."""
    ext = "exr" if options.texture_format == "exr" else "png"
    short = digest[:_HASH_CHARS]
    return {
        channel: f"{root.root_id}/{story}/{task.mesh_id}.{short}.{channel}.{ext}"
        for channel in TEXTURE_CHANNELS
    }


def write_channels(channels, folder: Path, relative: dict, options) -> None:
    """Write the four texture files of one (mesh, story) atomically.

    ``channels``: a ``usdwear.layer.PBRChannels`` or an iterable of ``(channel, array)``
    (:func:`channel_arrays`), each array dropped as soon as its file is written.
    """
    from usdwear.textures import write_texture

    if hasattr(channels, "base_color"):
        channels = [
            ("baseColor", channels.base_color),
            ("roughness", channels.roughness),
            ("normal", channels.normal),
            ("occlusion", channels.occlusion),
        ]
    for channel, array in channels:
        kind, depth = TEXTURE_CHANNELS[channel]
        bit_depth = "half" if options.texture_format == "exr" else depth
        path = folder / relative[channel]
        path.parent.mkdir(parents=True, exist_ok=True)
        write_texture(path, array, kind=kind, bit_depth=bit_depth)
        del array


# --- author --------------------------------------------------------------------------------


def _overlay_on_disk(overlay: Path) -> Sdf.Layer | None:
    """The existing overlay, read afresh (``FindOrOpen`` could return a layer cached by an
    earlier run in this process); None if there is none."""
    return Sdf.Layer.OpenAsAnonymous(str(overlay)) if overlay.is_file() else None


def _recorded_keep_instances(layer: Sdf.Layer | None) -> bool:
    """Whether an existing overlay layer was written with ``keep_instances`` (False if none)."""
    data = dict(layer.customLayerData).get(PROVENANCE_KEY, {}) if layer else {}
    return bool(dict(data).get("keepInstances", False))


def _previous_records(layer: Sdf.Layer | None) -> dict[tuple[str, str], PriorRecord]:
    """(mesh path, story) -> PriorRecord of every material an existing overlay layer holds."""
    if layer is None:
        return {}
    records = {}

    def visit(path):
        spec = layer.GetObjectAtPath(path)
        if isinstance(spec, Sdf.PrimSpec) and spec.typeName == "Material":
            data = dict(spec.customData).get(PROVENANCE_KEY)
            if data and "inputsHash" in data and "textures" in data:
                reader = layer.GetPrimAtPath(path.AppendChild("TexCoordReader"))
                varname = reader.attributes.get("inputs:varname") if reader else None
                records[(data["mesh"], data["story"])] = PriorRecord(
                    data["inputsHash"],
                    dict(data["textures"]),
                    str(varname.default) if varname is not None else "",
                    dict(data.get("options", {})),
                    str(data.get(INPUTS_RECORD_KEY, "")),
                )

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return records


def _author_material(stage, material_path: str, uv_set: str, textures: dict, meta: dict, exr: bool):
    material = UsdShade.Material.Define(stage, material_path)
    material.GetPrim().SetCustomDataByKey(PROVENANCE_KEY, meta)
    surface = UsdShade.Shader.Define(stage, f"{material_path}/PreviewSurface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    surface.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(0)
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    reader = UsdShade.Shader.Define(stage, f"{material_path}/TexCoordReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set(uv_set)
    reader_out = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
    wiring = {
        # channel: (shader name, surface input, input type, output, output type, colour space)
        # EXR keeps colour linear (raw); PNG stores it sRGB-encoded
        "baseColor": (
            "BaseColor",
            "diffuseColor",
            Sdf.ValueTypeNames.Color3f,
            "rgb",
            Sdf.ValueTypeNames.Float3,
            "raw" if exr else "sRGB",
        ),
        "roughness": (
            "Roughness",
            "roughness",
            Sdf.ValueTypeNames.Float,
            "r",
            Sdf.ValueTypeNames.Float,
            "raw",
        ),
        "normal": (
            "Normal",
            "normal",
            Sdf.ValueTypeNames.Normal3f,
            "rgb",
            Sdf.ValueTypeNames.Float3,
            "raw",
        ),
        "occlusion": (
            "Occlusion",
            "occlusion",
            Sdf.ValueTypeNames.Float,
            "r",
            Sdf.ValueTypeNames.Float,
            "raw",
        ),
    }
    for channel, (name, target, target_type, output, output_type, space) in wiring.items():
        tex = UsdShade.Shader.Define(stage, f"{material_path}/{name}")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(textures[channel]))
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
        tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("clamp")
        tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("clamp")
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader_out)
        if channel == "normal" and not exr:
            # 8/16-bit PNG stores n * 0.5 + 0.5: decode back to [-1, 1]
            tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((2.0, 2.0, 2.0, 1.0))
            tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set((-1.0, -1.0, -1.0, 0.0))
        out = tex.CreateOutput(output, output_type)
        surface.CreateInput(target, target_type).ConnectToSource(out)
    return material


def author_overlay(
    source: Path,
    overlay: Path,
    roots: list[RootTask],
    records: dict,
    options: ProcessOptions | None = None,
) -> Sdf.Layer:
    """Build the overlay layer in memory (written by the caller, atomically).

    ``records``: (mesh path, story) -> StoryResult with texture paths relative to the overlay.
    """
    options = options or ProcessOptions()
    source_layer = Sdf.Layer.FindOrOpen(str(source))
    layer = Sdf.Layer.CreateAnonymous(".usda")
    UsdUtils.CopyLayerMetadata(source_layer, layer)
    layer.subLayerPaths.clear()
    # lexical paths, as USD anchors them: resolving symlinks here would point the sublayer
    # somewhere else once USD applies it to the overlay's own (unresolved) folder
    relative = os.path.relpath(os.path.abspath(source), os.path.dirname(os.path.abspath(overlay)))
    relative = Path(relative).as_posix()
    rel_source = relative if relative.startswith("../") else "./" + relative
    provenance = {"version": usdwear.__version__, "source": rel_source}
    if options.keep_instances:
        provenance["keepInstances"] = True  # partial runs later keep what this one chose
    layer.customLayerData = {PROVENANCE_KEY: provenance}
    # authored without the source composed in: only overs are written, and an anonymous layer
    # would resolve the relative sublayer against the working directory
    stage = Usd.Stage.Open(layer)
    for root in roots:
        prim = stage.OverridePrim(root.path)
        for path in root.instances:
            # a local opinion, outside the variant set: a variant is weaker than the source's
            # own instanceable = true on the same prim and could not turn it off
            stage.OverridePrim(path).SetInstanceable(False)
            log.info("<%s>: de-instanced so its meshes can take their wear materials", path)
        vset = prim.GetVariantSets().AddVariantSet(wear_settings.VARIANT_SET)
        for name in [wear_settings.NONE_STORY, *root.stories]:
            vset.AddVariant(name)
        for story in root.stories:
            vset.SetVariantSelection(story)
            with vset.GetVariantEditContext():
                scope = f"{root.path}/{MATERIALS_SCOPE}/{story}"
                UsdGeom.Scope.Define(stage, f"{root.path}/{MATERIALS_SCOPE}")
                UsdGeom.Scope.Define(stage, scope)
                binding_api = UsdShade.MaterialBindingAPI.Apply(prim)
                for task in root.meshes:
                    result = records.get((task.mesh_path, story))
                    if result is None:
                        continue  # failed mesh: keeps its authored look
                    meta = {
                        "inputsHash": result.inputs_hash,
                        **({INPUTS_RECORD_KEY: result.record} if result.record else {}),
                        "story": story,
                        "mesh": task.mesh_path,
                        "version": usdwear.__version__,
                        "textures": result.textures,
                        "options": result.options or recorded_options_of(options),
                    }
                    textures = {c: "./" + p for c, p in result.textures.items()}
                    exr = any(p.endswith(".exr") for p in textures.values())
                    material = _author_material(
                        stage,
                        f"{scope}/{task.mesh_id}",
                        result.uv_set or material_uv_set(task),
                        textures,
                        meta,
                        exr,
                    )
                    collection = Usd.CollectionAPI.Apply(prim, COLLECTION_PREFIX + task.mesh_id)
                    collection.CreateIncludesRel().SetTargets([Sdf.Path(task.mesh_path)])
                    collection.CreateExpansionRuleAttr(Usd.Tokens.expandPrims)
                    # every purpose: a renderer asking for "preview" (Storm) or "full" falls
                    # back to allPurpose only where no binding of its own purpose exists, so
                    # a source's direct preview/full binding would beat an allPurpose one
                    for purpose in MATERIAL_PURPOSES:
                        binding_api.Bind(
                            collection,
                            material,
                            bindingName=COLLECTION_PREFIX + task.mesh_id,
                            bindingStrength=UsdShade.Tokens.strongerThanDescendants,
                            materialPurpose=purpose,
                        )
        vset.SetVariantSelection(
            root.default_story
            if root.default_story in root.stories
            else (root.stories[0] if root.stories else wear_settings.NONE_STORY)
        )
    # close the stage before adding the sublayer: an open stage would recompose and try to
    # resolve the relative path against the anonymous layer
    del stage
    layer.subLayerPaths.append(rel_source)
    return layer


# --- looking at bakes and masks ----------------------------------------------------------


def _map_images(maps) -> dict[str, np.ndarray]:
    """Baked maps as displayable arrays in [0, 1] (signed maps remapped from [-1, 1])."""
    return {
        "ao": maps.ao,
        "curvature": maps.curvature * 0.5 + 0.5,
        "world_normal": maps.world_normal * 0.5 + 0.5,
        "up_facing": maps.up_facing * 0.5 + 0.5,
        "position": _normalise_position(maps.position),
        "coverage": maps.coverage.astype(np.float32),
    }


def _normalise_position(position: np.ndarray) -> np.ndarray:
    lo = position.reshape(-1, 3).min(axis=0)
    hi = position.reshape(-1, 3).max(axis=0)
    return ((position - lo) / np.maximum(hi - lo, 1e-12)).astype(np.float32)


def _prepare(stage_path, options: ProcessOptions):
    stage = open_stage(stage_path)
    roots = collect(stage, options)
    scene, errors = extract_geometry(stage, roots)
    return stage, roots, scene, errors


def _bake_task(task: MeshTask, scene, options: ProcessOptions, stage_path):
    """The mesh's bake maps, from the cache ``process`` uses when there is one (``--cache-dir``,
    ``$USDWEAR_CACHE`` or an existing ``shot_wear/.cache``): looking at maps of a processed
    stage costs no ray work, and a fresh bake is kept for the next ``process``."""
    from usdwear.bake import bake_mesh
    from usdwear.cache.bake import BakeCache, bake_key

    settings = bake_settings_for(task, options)
    occluders = occluders_for(task, scene)
    overlay = Path(options.output) if options.output else default_overlay_path(Path(stage_path))
    folder = cache_directory(options, overlay)
    if not (options.cache_dir or os.environ.get("USDWEAR_CACHE") or folder.is_dir()):
        return bake_mesh(task.geometry, occluders=occluders, settings=settings)
    key = bake_key(task.geometry, occluders, settings)
    maps = BakeCache(folder).load(key) if folder.is_dir() else None
    if maps is None:
        maps = bake_mesh(task.geometry, occluders=occluders, settings=settings)
        try:  # keeping it for the next process is a bonus: looking must not fail on it
            BakeCache(folder).store(key, maps)
        except OSError as error:
            log.warning("%s: bake not cached in %s (%s)", task.mesh_path, folder, error)
    return maps


def bake_to_images(
    stage_path,
    out_dir: Path,
    options: ProcessOptions | None = None,
    progress: Progress | None = None,
) -> tuple[list[Path], list[str]]:
    """``usdwear bake``: bake every wear mesh and write each map as a PNG under ``out_dir``.

    Returns ``(written files, errors)``.
    """
    from usdwear.textures import write_texture

    options = options or ProcessOptions()
    progress = progress or Progress()
    _, roots, scene, errors = _prepare(stage_path, options)
    tasks = [(root, task) for root in roots for task in root.meshes]
    written = []
    progress.start("bake", len(tasks))
    for root, task in tasks:
        maps = _bake_task(task, scene, options, stage_path)
        folder = Path(out_dir) / root.root_id
        folder.mkdir(parents=True, exist_ok=True)
        for name, image in _map_images(maps).items():
            path = folder / f"{task.mesh_id}.{name}.png"
            written.append(write_texture(path, image, kind="data", bit_depth=8))
        progress.advance()
    progress.finish()
    return written, errors


def debug_maps(
    stage_path,
    mesh_path: str,
    story: str | None = None,
    resolution: int | None = None,
    options: ProcessOptions | None = None,
) -> dict:
    """Every bake map, wear mask and PBR channel of one mesh and story, for looking at.

    Returns an ordered ``{name: (N, N) or (N, N, 3) float32 in [0, 1]}``.
    """
    from dataclasses import fields

    from usdwear.wear.masks import debug_layers

    options = options or ProcessOptions()
    options.only = [mesh_path]
    if resolution:
        options.resolution = resolution
    try:
        _, roots, scene, errors = _prepare(stage_path, options)
    except UsageError as error:  # name the option the user gave (preview --maps)
        raise UsageError(
            str(error).replace(f"--only {mesh_path}:", f"--maps {mesh_path}:")
        ) from error
    found = [(r, t) for r in roots for t in r.meshes if t.mesh_path == mesh_path]
    if not found:
        raise UsdwearError(
            errors[0] if errors else f"<{mesh_path}> is not a wear mesh of {stage_path}"
        )
    root, task = found[0]
    story = story or root.default_story
    if story not in task.stories:
        raise UsageError(
            f"--story {story}: <{mesh_path}> has no such story; stories: {root.stories}"
        )
    maps = _bake_task(task, scene, options, stage_path)
    masks, channels = derive(task, story, maps)
    images = _map_images(maps)
    images["usage"] = story_usage(task, story, maps)
    images.update(debug_layers(masks))
    for f in fields(channels):
        value = getattr(channels, f.name)
        if isinstance(value, np.ndarray):
            if f.name == "normal":
                value = value * 0.5 + 0.5
            elif f.name == "height":  # metres: stretch its range to be visible
                value = (value - value.min()) / max(float(np.ptp(value)), 1e-12)
            images[f.name] = value
    return images


# --- process -------------------------------------------------------------------------------


def _refuse_overwriting_inputs(stage: Usd.Stage, overlay: Path) -> None:
    """UsageError if ``overlay`` is any layer the stage is built from (root or sublayer)."""
    target = os.path.realpath(overlay)
    for layer in stage.GetUsedLayers():
        if layer.realPath and os.path.realpath(layer.realPath) == target:
            raise UsageError(
                f"{overlay}: is a layer of the source stage ({layer.identifier}); the output "
                "would overwrite it: pick another -o"
            )


@contextmanager
def _overlay_lock(overlay: Path) -> Iterator[None]:
    """Exclusive lock of one overlay between concurrent ``process`` runs (farm scale-out with
    ``--only``): each re-reads the overlay under the lock and merges into it."""
    import fcntl

    # the lock file lives in the run's own output folder, not beside the artist's stage; it
    # stays (deleting a flock'ed file lets a waiting run lock a different inode)
    folder = overlay.parent / texture_folder_name(overlay)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f".{overlay.name}.lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


#: in a texture folder: the shared ``flock`` of every run writing into it (see _ActiveRun)
ACTIVE_LOCK = ".active.lock"


class _ActiveRun:
    """A shared ``flock`` every ``process`` run writing into a texture folder holds from before
    its first texture write to its end (one file per *folder*: every overlay that writes into
    it takes the same lock). A run that can turn it exclusive knows no other run is writing
    there, so files nobody references can only be left over from killed runs."""

    def __init__(self, folder: Path):
        import fcntl

        self._fcntl = fcntl
        folder.mkdir(parents=True, exist_ok=True)
        self._handle = open(folder / ACTIVE_LOCK, "a")  # "a": a warm run leaves it untouched
        fcntl.flock(self._handle, fcntl.LOCK_SH)

    def alone(self) -> bool:
        """Try (without waiting) to hold the lock exclusively: True if no other run is active.

        Converting may drop the shared lock first; call it only when this run writes no more.
        """
        try:
            self._fcntl.flock(self._handle, self._fcntl.LOCK_EX | self._fcntl.LOCK_NB)
        except OSError:
            return False
        return True

    def close(self) -> None:
        self._handle.close()  # releases the lock

    def close_when_done(self, pool: ThreadPoolExecutor) -> None:
        """Release only after ``pool``'s running meshes stopped writing (an aborted run: Ctrl-C
        returns at once, the lock stays held until the threads end or the process exits)."""

        def wait_then_close():
            pool.shutdown(wait=True)
            self.close()

        threading.Thread(target=wait_then_close, name="usdwear-release", daemon=True).start()


_LAYER_SUFFIXES = (".usda", ".usdc", ".usd")


def _folder_shared(overlay: Path, stage: Usd.Stage) -> bool:
    """True if another overlay may write into this overlay's texture folder.

    ``x.wear.usda``, ``x.wear.usdc``, ``x.usda`` ... beside each other all use ``x_wear``; any
    of them that exists and is not a layer of the source stage (``x.usda`` usually *is* the
    source) is taken for another overlay, whose textures are not this run's to sweep.
    """
    folder_name = texture_folder_name(overlay)
    stem = folder_name[: -len("_wear")]
    source_layers = {
        os.path.realpath(layer.realPath) for layer in stage.GetUsedLayers() if layer.realPath
    }
    for base in (stem, stem + ".wear"):
        for suffix in _LAYER_SUFFIXES:
            sibling = overlay.parent / (base + suffix)
            if sibling.name == overlay.name or not sibling.exists():
                continue
            if os.path.realpath(sibling) not in source_layers:
                return True
    return False


def sweep_orphans(overlay: Path, kept: set[str]) -> list[Path]:
    """Delete what killed or superseded runs left in the overlay's texture folder.

    Only usdwear's own names are touched: textures ``<mesh_id>.<hash12>.<channel>.<ext>`` that
    ``kept`` (paths relative to the overlay's folder, as authored) does not list, and temp files
    of interrupted writes; then story / root folders left empty. The bake cache, the lock files
    and anything an artist put there stay. Call it only while no other run is active.
    """
    from usdwear.textures import remove_temp_files

    folder = overlay.parent / texture_folder_name(overlay)
    if not folder.is_dir():
        return []
    keep = {os.path.normpath(overlay.parent / p) for p in kept}
    removed: list[Path] = []
    top = [p for p in folder.iterdir() if p.name != ".cache" and not p.is_symlink()]
    for root_dir in sorted(p for p in top if p.is_dir()):
        emptied: set[Path] = set()  # folders this sweep took something out of
        # never into a linked folder (another show's output linked in stays untouched)
        for directory, _subdirs, files in os.walk(root_dir, topdown=False, followlinks=False):
            here = Path(directory)
            before = len(removed)
            removed.extend(remove_temp_files(here))
            for name in sorted(files):
                path = here / name
                stray = _TEXTURE_NAME.match(name) and os.path.normpath(path) not in keep
                if stray and not path.is_symlink():
                    path.unlink(missing_ok=True)
                    removed.append(path)
            if len(removed) > before or here in emptied:
                try:
                    here.rmdir()  # only succeeds when empty
                    emptied.add(here.parent)
                except OSError:
                    pass
    if removed:
        log.info("removed %d texture file(s) no overlay references in %s", len(removed), folder)
    return removed


def _write_overlay(stage, source: Path, overlay: Path, roots, records: dict, options) -> set[str]:
    """Merge this run's records with the overlay on disk, author it and clean up (locked).

    Every (mesh, story) this run did not produce (``--only``/``--story``, or another run that
    finished meanwhile) keeps what the overlay on disk records for it. Only texture files
    the overlay on disk referenced and the new one does not are deleted here (files of killed
    runs are :func:`sweep_orphans`' business, under the activity lock).
    """
    current = _previous_records(_overlay_on_disk(overlay))  # again: under the lock now
    merged = dict(records)
    everything = roots
    if options.only or options.stories or current.keys() - records.keys():
        everything = collect(stage, ProcessOptions(keep_instances=options.keep_instances))
    for root in everything:
        for task in root.meshes:
            for story in root.stories:
                prior = current.get((task.mesh_path, story))
                if (task.mesh_path, story) in merged or prior is None:
                    continue
                if all((overlay.parent / p).is_file() for p in prior.textures.values()):
                    merged[(task.mesh_path, story)] = StoryResult(
                        task.mesh_path,
                        story,
                        prior.inputs_hash,
                        prior.textures,
                        False,
                        uv_set=prior.uv_set,
                        options=prior.options,
                        record=prior.record,
                    )
    layer = author_overlay(source, overlay, everything, merged, options)
    if overlay.suffix == ".usda" and overlay.is_file():
        unchanged = overlay.read_bytes() == layer.ExportToString().encode()
    else:
        unchanged = False
    if not unchanged:
        save_layer_atomically(layer, overlay)
    kept = {p for r in merged.values() for p in r.textures.values()}
    for prior in current.values():
        for path in prior.textures.values():
            if path not in kept and _is_texture_path(path):
                (overlay.parent / path).unlink(missing_ok=True)
    return kept


_TEXTURE_NAME = re.compile(r"^[A-Za-z0-9_]+\.[0-9a-f]{12}\.[A-Za-z]+\.(png|exr)$")


def _is_texture_path(path: str) -> bool:
    """True for paths usdwear itself names (``.../<mesh_id>.<hash12>.<channel>.<ext>``) that
    stay inside the overlay's folder."""
    parts = Path(path).parts
    return (
        ".." not in parts
        and not Path(path).is_absolute()
        and bool(_TEXTURE_NAME.match(parts[-1] if parts else ""))
    )


def process(
    stage_path: str | os.PathLike,
    options: ProcessOptions | None = None,
    progress: Progress | None = None,
) -> ProcessResult:
    """Run every phase on one stage; see the module docstring for the guarantees."""
    from usdwear.cache.bake import BakeCache, bake_key
    from usdwear.cache.patterns import PatternEntryError, PatternStore

    options = options or ProcessOptions()
    progress = progress or Progress()
    started = time.monotonic()
    source = Path(stage_path)
    overlay = Path(options.output) if options.output else default_overlay_path(source)
    on_disk = _overlay_on_disk(overlay)
    if options.keep_instances is None:  # as the overlay on disk chose (an --only run, say)
        options = dataclasses.replace(options, keep_instances=_recorded_keep_instances(on_disk))
    stage = open_stage(source)
    _refuse_overwriting_inputs(stage, overlay)
    result = ProcessResult(source=str(source), overlay=str(overlay))

    roots = collect(stage, options)
    if not roots:
        raise UsdwearError(
            f"{source}: no prim carries WearAPI; apply it first: usdwear apply PRIM {source}"
        )
    scene, geometry_errors = extract_geometry(stage, roots)
    previous = _previous_records(on_disk)  # --force re-derives, but keeps what it does not touch
    del on_disk
    folder_name = texture_folder_name(overlay)
    folder = overlay.parent / folder_name
    cache_folder = cache_directory(options, overlay)
    cache = BakeCache(cache_folder)
    pattern_store = PatternStore(cache_folder)
    stale = remove_stale_temp_files(cache_folder)
    if stale:
        log.info("removed %d temp file(s) killed cache writers left", stale)

    tasks = [(root, task) for root in roots for task in root.meshes]
    result.roots = len(roots)
    result.meshes = len(tasks)
    result.stories = len({s for r in roots for s in r.stories})
    records: dict = {}
    result.errors.extend(geometry_errors)

    aborted = threading.Event()

    def prepare(task, occluders, settings, key, fresh=False):
        """``(maps, patterns, bake cache hit)`` of one mesh, from the caches when they hold it
        (``fresh``: patterns computed again whatever the store holds)."""
        maps, cached = cache.get_or_bake(task.geometry, occluders, settings)
        patterns, _ = pattern_store.get_or_compute(maps, wear_parameters(task), key, fresh=fresh)
        # the stories read only usage lookup, AO, texel size and position: drop the rest of
        # the bake (335 MB at 4096^2) while they run
        maps = dataclasses.replace(maps, curvature=None, world_normal=None, up_facing=None)
        return maps, patterns, cached

    def run_mesh(item):
        root, task = item
        settings = bake_settings_for(task, options)
        occluders = occluders_for(task, scene)
        key = bake_key(task.geometry, occluders, settings)
        mesh_key = None  # hashed only for a story whose record is not on disk already
        out = []
        maps = patterns = cached = None
        for story in root.stories:
            if aborted.is_set():  # Ctrl-C or a failure elsewhere: write nothing more
                break
            record = inputs_record(task, story, key, options)
            digest = record_digest(record)
            rel = texture_paths(root, task, story, digest, options)
            textures = {c: f"{folder_name}/{p}" for c, p in rel.items()}
            prior = previous.get((task.mesh_path, story))
            unchanged = prior and prior[0] == digest and not options.force
            if prior and prior.inputs_hash == digest and prior.record:
                record_text = prior.record  # same inputs: the same record (a warm run)
            else:
                mesh_key = mesh_key or bake_key(task.geometry, [], settings)
                record_text = json.dumps(
                    dict(record, mesh_bake=mesh_key), sort_keys=True, default=str
                )
            if not (unchanged and all((folder / p).is_file() for p in rel.values())):
                if maps is None:
                    maps, patterns, cached = prepare(task, occluders, settings, key)
                    if aborted.is_set():  # aborted while this mesh was baked
                        break
                try:
                    write_channels(
                        channel_arrays(task, story, maps, patterns), folder, rel, options
                    )
                except PatternEntryError as error:
                    # a damaged pattern entry (now removed): compute the patterns again and
                    # derive the story once more (its textures are rewritten whole)
                    log.warning("<%s>: %s", task.mesh_path, error)
                    maps, patterns, _ = prepare(task, occluders, settings, key, fresh=True)
                    write_channels(
                        channel_arrays(task, story, maps, patterns), folder, rel, options
                    )
                unchanged = False
            out.append(
                StoryResult(
                    task.mesh_path,
                    story,
                    digest,
                    textures,
                    not unchanged,
                    uv_set=material_uv_set(task),
                    options=recorded_options_of(options),
                    record=record_text,
                )
            )
        return task, out, cached

    progress.start("process", len(tasks))
    jobs = max(1, int(options.jobs))
    active = _ActiveRun(folder)  # before the first texture write, held to the end
    pool = ThreadPoolExecutor(jobs)
    try:
        futures = [pool.submit(run_mesh, item) for item in tasks]
        for future in futures:
            try:
                _, story_results, cached = future.result()
            except (GeometryError, UsageMapError, UsdwearError) as error:
                result.errors.append(str(error))
                # told once, at the end of the run (result.errors); -v shows it as it happens
                log.info("failed: %s", error)
                progress.advance()
                continue
            if cached is True:
                result.bakes_cached += 1
            elif cached is False:
                result.bakes_computed += 1
            for r in story_results:
                records[(r.mesh_path, r.story)] = r
                result.results.append(r)
                n = len(r.textures)
                if r.written:
                    result.textures_written += n
                else:
                    result.textures_skipped += n
            progress.advance()
    except BaseException:
        # Ctrl-C or a failure: meshes not started yet are dropped, running ones stop before
        # their next story (a worker may already have picked up the next mesh)
        aborted.set()
        pool.shutdown(wait=False, cancel_futures=True)
        active.close_when_done(pool)
        raise
    pool.shutdown()
    progress.finish()

    try:
        if not result.errors:
            # with errors the previous overlay stays: writing one without the failed meshes
            # would drop their materials from every shot that uses it (summary: NOT updated)
            with _overlay_lock(overlay):
                kept = _write_overlay(stage, source, overlay, roots, records, options)
                # textures of killed runs: swept only when no other run may be writing some
                # exclusive first: a sibling overlay's run cannot start (or be between writing
                # and authoring) once we hold it, so the sibling check that follows is current
                if active.alone() and not _folder_shared(overlay, stage):
                    result.files_removed = len(sweep_orphans(overlay, kept))
            result.overlay_written = True
    finally:
        active.close()
    result.seconds = time.monotonic() - started
    return result
