"""Phase 1, collect: options, what there is to do (roots, meshes, stories) and the geometry.

``collect`` reads the stage's wear roots, meshes and settings into plain task values;
``extract_geometry`` turns each mesh into a ``MeshGeometry`` (pure arrays) and gathers the
stage's occluders once for every stage-aware bake. Nothing here bakes or writes.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

from pxr import Usd, UsdGeom

from usdwear.arrays.mesh import MeshGeometry
from usdwear.arrays.udim import layout_tiles
from usdwear.bake import BakeSettings
from usdwear.bake.occluder_index import OccluderIndex, OccludersOf
from usdwear.cache.unwrap import UnwrapCache
from usdwear.errors import GeometryError, UsageError
from usdwear.look import DEFAULT_LOOK, Look
from usdwear.output import contract
from usdwear.pipeline import auto_uv
from usdwear.pipeline.bound import artist_density_of, source_digests
from usdwear.schema import settings as wear_settings
from usdwear.schema import targets, time_samples
from usdwear.schema.applied import settings_chain
from usdwear.schema.finish import BoundMaterials, bound_materials
from usdwear.schema.look_files import mesh_look
from usdwear.source.density import ArtistDensity
from usdwear.usd.geometry import extract_mesh, instancer_above, scene_meshes
from usdwear.wear.mesh_measures import density_resolution, density_texels, grain_axis_index

log = logging.getLogger(__name__)

#: texture formats ``process`` writes (``--format``)
TEXTURE_FORMATS = ("png", "exr", "tx")


@dataclass
class ProcessOptions:
    """Options of :func:`usdwear.process` (the CLI flags of ``usdwear process``).

    Attributes
    ----------
    output : path of the overlay; default ``shot.wear.usda`` beside ``shot.usda`` (required
        for a live stage whose root layer is anonymous).
    stories, only : process only these stories / the wear meshes at or under these prims.
    resolution : override every mesh's resolution (texels per side): wins over an authored
        ``wear:resolution`` and over the one ``wear:texelDensity`` derives.
    jobs : meshes processed at once (threads; output is byte-identical for any value).
    force : re-derive every texture even where the inputs hash matches.
    cache_dir : bake and pattern caches; default ``$USDWEAR_CACHE``, else ``shot_wear/.cache``.
    texture_format : one of :data:`TEXTURE_FORMATS`: ``png`` (8-bit sRGB colour, 8/16-bit
        data), ``exr`` (half, linear) or ``tx`` (PNG's values as tiled, mipmapped TIFF
        ``.tx`` files made by OpenImageIO's ``make_texture``, for render farm folders).
    ao_rays : AO rays per texel.
    keep_instances : leave instanceable prims at or below wear roots instanced (Hydra then
        shows each prototype's own materials on them: only for renderers that resolve bindings
        per instance proxy); None: as the existing overlay records it (default False).
        Instances *above* a wear root are de-instanced regardless.
    look : the run's look (``usdwear.look.Look``); None: ``DEFAULT_LOOK``. It is the base a
        mesh's ``wear:lookPreset`` and ``wear:look`` override (:mod:`usdwear.schema.look_files`).
        Every field enters the pattern and inputs hashes, so a changed number re-derives what
        it changes.
    keep_going : author every mesh that succeeded even when others failed (``--keep-going``;
        the run still reports each failure and exits 1). A failed mesh keeps the material the
        overlay on disk gave it, if any, else it shows the asset as authored. Default: all or
        nothing, the overlay stays as it was when any mesh fails.
    ray_threads, noise_threads : threads of the ray batches and of the noise evaluation;
        None: ``$USDWEAR_RAY_THREADS`` / ``$USDWEAR_NOISE_THREADS`` (``usdwear.threads``).
        They never change a byte of the output.
    dask : the address of a Dask distributed scheduler (``tcp://HOST:8786``, ``--dask``): the
        meshes are baked, derived and written by its workers, which open the stage from its
        path (shared storage: the stage, its maps, the cache and the texture folder at the
        same paths on every machine); this process authors the overlay, so the bytes are a
        local run's. ``jobs`` is ignored then. Needs ``pip install "usdwear[dask]"``; a live
        stage must be saved (:mod:`usdwear.pipeline.scaleout`). None: this machine.
    """

    output: Path | None = None
    stories: list[str] | None = None
    only: list[str] | None = None
    resolution: int | None = None
    jobs: int = 1
    force: bool = False
    cache_dir: Path | None = None
    texture_format: str = "png"
    ao_rays: int = 64
    keep_instances: bool | None = None
    look: Look | None = None
    keep_going: bool = False
    ray_threads: int | None = None
    noise_threads: int | None = None
    dask: str | None = None


@dataclass
class MeshTask:
    """One wear mesh to process: where it is, its settings and its geometry.

    ``settings`` include the ``[parameters]`` of its look preset / file; ``look`` is its own
    look (the run's, overridden by them); ``look_file`` the look file read, if any.
    """

    root_path: str
    mesh_path: str
    mesh_id: str
    settings: wear_settings.WearSettings
    stories: dict[str, wear_settings.StorySettings]
    geometry: MeshGeometry | None = None
    look: Look = DEFAULT_LOOK
    look_file: str | None = None
    #: the roles the asset's own material takes (wear:finish / wear:underMaterial = bound)
    bound: BoundMaterials | None = None
    #: what those materials read (pipeline/bound.py), for the inputs record; None: no role
    source_digest: dict | None = None
    #: values derived from the geometry once for every story (:func:`grain_axis_of`)
    derived: dict = field(default_factory=dict, repr=False)
    #: story -> ((time, usage scale), ...) where its usageScale is time-sampled (the story
    #: ages: pipeline/aging.py); ``stories[story].usage_scale`` is then the last sample's
    usage_scale_samples: dict[str, tuple] = field(default_factory=dict)
    #: texels a metre the bound material's textures carry (:func:`wear_geometry`); None: no
    #: bound role, or no texture it reads could be measured
    artist: ArtistDensity | None = None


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
    #: mesh path -> why it is not processed: helper meshes (:mod:`usdwear.schema.targets`),
    #: set by :func:`extract_geometry`
    skipped: dict[str, str] = field(default_factory=dict)
    #: ``<mesh> WearAutoUV: why`` of every mesh given automatic UVs (set by extract_geometry)
    warnings: list[str] = field(default_factory=list)


def _under(path: str, prefixes) -> bool:
    return any(path == p or path.startswith(p.rstrip("/") + "/") for p in prefixes)


def _instances_above(mesh: Usd.Prim, root: Usd.Prim, keep_instances: bool) -> set[str]:
    """Every instance above an instance-proxy mesh, also above the wear root (a set
    referenced as an instance): its prototype would keep the source's materials."""
    found = set()
    above = mesh.GetParent()
    while above and not above.IsPseudoRoot():
        kept = keep_instances and above.GetPath().HasPrefix(root.GetPath())
        if above.IsInstance() and not kept:
            found.add(str(above.GetPath()))
        above = above.GetParent()
    return found


def stories_of(mesh: Usd.Prim, stories, plain=None) -> tuple[dict, dict]:
    """``(story -> StorySettings, story -> usage scale samples)`` of ``mesh`` for ``stories``
    (``plain``: its effective settings, if read already), as :class:`MeshTask` holds them: a
    story that ages reads its last sample's usage scale at the default time."""
    chain = settings_chain(mesh)  # once for every story (see story_settings)
    story_values = {s: wear_settings.story_settings(mesh, s, plain, chain=chain) for s in stories}
    aging = {s: time_samples.usage_scale_samples(mesh, s, chain) for s in stories}
    aging = {s: samples for s, samples in aging.items() if samples}
    for story, samples in aging.items():  # a reader of the default time gets the last one
        story_values[story] = dataclasses.replace(
            story_values[story], usage_scale=time_samples.default_time_scale(samples)
        )
    return story_values, aging


def mesh_task(
    mesh: Usd.Prim, root: Usd.Prim, mesh_id: str, stories, look: Look | None = None
) -> MeshTask:
    """The task of one wear mesh with its effective settings for ``stories``; ``look`` is
    the run's, which the mesh's look preset and file override."""
    plain = wear_settings.effective_settings(mesh)  # read once for the look and the stories
    own = mesh_look(mesh, plain, base=look)
    bound = bound_materials(mesh, own.settings)
    mesh_settings = own.settings
    if not mesh_settings.bake_alone and instancer_above(mesh) is not None:
        # a PointInstancer's prototype: one wear for every instance, so no neighbour at the
        # place it is authored (where it is not drawn) may shade it
        mesh_settings = dataclasses.replace(mesh_settings, bake_alone=True)
    time_samples.check_constant_settings(mesh)
    story_values, aging = stories_of(mesh, stories, plain)
    return MeshTask(
        root_path=str(root.GetPath()),
        mesh_path=str(mesh.GetPath()),
        mesh_id=mesh_id,
        settings=mesh_settings,
        stories=story_values,
        look=own.look,
        look_file=own.file[0] if own.file else None,
        bound=bound if bound.any else None,
        source_digest=source_digests(mesh, bound, str(root.GetPath())),
        usage_scale_samples=aging,
    )


def collect(stage: Usd.Stage, options: ProcessOptions, *, outline: bool = False) -> list[RootTask]:
    """Find wear roots, their meshes and stories, with settings validated.

    ``outline``: only what authoring an overlay reads (roots, stories, instances, each mesh's
    path and id); the mesh tasks carry no settings (``settings`` None, no stories), and no
    look file, bound material or source is read: what ``merged_records`` needs of the meshes
    a partial run does not process.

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
            root_id=contract.path_id(root.GetPath()),
            stories=selected,
            default_story=wear_settings.default_story(root),
        )
        meshes = list(wear_settings.wear_meshes(root))
        # ids over every mesh of the root, so --only cannot change them
        ids = contract.mesh_ids(root.GetPath(), [m.GetPath() for m in meshes])
        instances: set[str] = set()
        for mesh in meshes:
            if mesh.IsInstanceProxy():
                instances |= _instances_above(mesh, root, bool(options.keep_instances))
            if options.only and not _under(str(mesh.GetPath()), options.only):
                continue
            mesh_id = ids[str(mesh.GetPath())]
            if outline:
                task.meshes.append(MeshTask(task.path, str(mesh.GetPath()), mesh_id, None, {}))
                continue
            task.meshes.append(mesh_task(mesh, root, mesh_id, selected, options.look))
        task.instances = sorted(instances)
        roots.append(task)
    _check_selection(stage, roots, options)
    return roots


def _check_selection(stage: Usd.Stage, roots: list[RootTask], options: ProcessOptions) -> None:
    """UsageError for an ``--only`` prim or ``--story`` that selects nothing."""
    if options.only:
        found = [t.mesh_path for r in roots for t in r.meshes]
        for wanted in options.only:
            if not any(_under(m, [wanted]) for m in found):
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


def extract_geometry(
    stage: Usd.Stage, roots: list[RootTask], only=None, unwrap_cache: UnwrapCache | None = None
) -> tuple[OccluderIndex, list[str]]:
    """Extract every task's MeshGeometry and the stage's occluders (for stage-aware AO), the
    latter as an :class:`~usdwear.bake.occluder_index.OccluderIndex` built once.

    A mesh that cannot be baked is dropped from its root with its error returned, so one bad
    mesh does not stop the others; a helper mesh (:mod:`usdwear.schema.targets`; ``only``:
    ``--only``, which targets the meshes it names) is dropped with a warning instead, into
    ``root.skipped``. A mesh with unusable or overlapping UVs gets automatic UVs while
    ``wear:autoUV`` is on (:mod:`usdwear.pipeline.auto_uv`; ``unwrap_cache``: where they are
    cached). Returns ``(occluders, errors)``.
    """
    cache = UsdGeom.XformCache()
    unwrap_cache = unwrap_cache or UnwrapCache(None)
    errors = []
    for root in roots:
        failures = {}
        for task in root.meshes:
            try:
                task.geometry = extract_mesh(
                    stage.GetPrimAtPath(task.mesh_path),
                    uv_set=task.settings.uv_set,
                    xform_cache=cache,
                )
            except GeometryError as error:
                failures[task.mesh_path] = error
        helpers = targets.helper_meshes(
            stage.GetPrimAtPath(root.path), [t.mesh_path for t in root.meshes], failures, only
        )
        for task in root.meshes:
            if task.mesh_path in helpers:
                continue
            try:
                geometry = wear_geometry(
                    stage.GetPrimAtPath(task.mesh_path),
                    task,
                    failures.get(task.mesh_path),
                    unwrap_cache,
                    xform_cache=cache,
                )
            except GeometryError as error:
                failures[task.mesh_path] = error
                continue
            failures.pop(task.mesh_path, None)
            task.geometry = geometry
            if geometry.auto_uv is not None:
                warning = f"<{task.mesh_path}> {auto_uv.AUTO_UV_CODE}: " + auto_uv.message(
                    geometry.auto_uv.reason
                )
                log.warning("%s", warning)
                root.warnings.append(warning)
        for path, error in failures.items():
            if path in helpers:
                root.skipped[path] = helpers[path]
                log.warning("%s", targets.skipped_message(path, helpers[path]))
            else:
                errors.append(str(error))
        root.meshes = [t for t in root.meshes if t.mesh_path not in failures]
    # a wear mesh's extraction stands in for its occluder read; not one given automatic UVs
    # (read from its bare points, its own UVs unusable): its occluder is read as on any stage
    extracted = {
        t.mesh_path: t.geometry for r in roots for t in r.meshes if t.geometry.auto_uv is None
    }
    return OccluderIndex(scene_meshes(stage, xform_cache=cache, known=extracted)), errors


def wear_geometry(
    prim: Usd.Prim,
    task: MeshTask,
    error: GeometryError | None,
    unwrap_cache: UnwrapCache,
    *,
    xform_cache: UsdGeom.XformCache | None = None,
) -> MeshGeometry:
    """The geometry a (non-helper) wear mesh is baked with: ``task.geometry`` as extracted, or
    with automatic UVs (:mod:`usdwear.pipeline.auto_uv`) where its UVs are overlapping or
    unusable (``error``, the extraction's) and ``wear:autoUV`` is on. Raises ``error`` (or
    the unwrap's) otherwise. Where the mesh wears its own material, also measures the texels
    a metre its textures carry into ``task.artist`` (:func:`resolution_of` keeps them)."""
    geometry = _with_wear_uvs(prim, task, error, unwrap_cache, xform_cache)
    task.artist = artist_density_of(prim, geometry, task.bound, task.root_path)
    return geometry


def _with_wear_uvs(prim, task, error, unwrap_cache, xform_cache) -> MeshGeometry:
    enabled = auto_uv.auto_uv_enabled(prim)
    if error is not None:
        if not (error.unusable_uvs and enabled):
            raise error
        bare = extract_mesh(
            prim, uv_set=task.settings.uv_set, xform_cache=xform_cache, unusable_uvs_ok=True
        )
        return auto_uv.with_auto_uvs(bare, unwrap_cache, bare.uv_problem)
    reason = auto_uv.overlap_reason(task.geometry, unwrap_cache) if enabled else None
    if reason is None:
        return task.geometry
    return auto_uv.with_auto_uvs(task.geometry, unwrap_cache, reason)


#: where a mesh's resolution comes from (:func:`resolution_of`)
FROM_OPTION, FROM_ATTRIBUTE, FROM_DENSITY = "--resolution", "wear:resolution", "wear:texelDensity"
FROM_ARTIST = "bound textures"


def resolution_of(task: MeshTask, options: ProcessOptions) -> tuple[int, str]:
    """``(texels a side, where from)`` of one mesh: ``process --resolution``, else an authored
    ``wear:resolution`` (nearest ancestor-or-self), else what ``wear:texelDensity`` asks for on
    its world-space surface (:func:`~usdwear.wear.mesh_measures.density_resolution`), or what
    its bound textures carry there if that is more (``task.artist``: a story is never
    blurrier than the asset's own look), up to the largest resolution (then
    :func:`detail_capped` says so)."""
    if options.resolution:
        return int(options.resolution), FROM_OPTION
    if task.settings.resolution is not None:
        return task.settings.resolution, FROM_ATTRIBUTE
    if task.geometry is None:
        raise GeometryError(task.mesh_path, "WearNotAMesh", "no geometry to size the maps by")
    density, source = task.settings.texel_density, FROM_DENSITY
    if task.artist is not None and task.artist.texels_per_metre > density:
        density, source = task.artist.texels_per_metre, FROM_ARTIST
    return density_resolution(task.geometry, density), source


def detail_capped(task: MeshTask, options: ProcessOptions) -> str | None:
    """The ``WearDetailCapped`` warning of a mesh whose bound textures carry more texels a
    metre than the largest resolution keeps on its wear UVs, else None."""
    resolution, source = resolution_of(task, options)
    if source != FROM_ARTIST:
        return None
    wanted = density_texels(task.geometry, task.artist.texels_per_metre)
    if wanted <= resolution:
        return None
    kept = task.artist.texels_per_metre * resolution / wanted
    width, height = task.artist.size
    return (
        f"<{task.mesh_path}> WearDetailCapped: its bound texture {task.artist.texture} "
        f"({width} x {height}) carries {task.artist.texels_per_metre:.0f} texels a metre, "
        f"which would need {wanted:.0f}^2 wear texels; {resolution}^2 keeps {kept:.0f} a metre "
        f"({100 * resolution / wanted:.0f} %). Lay the wear UVs out in UDIM tiles "
        "(wear:uvSet) or pack them tighter to keep more"
    )


def grain_axis_of(task: MeshTask) -> int:
    """The wood grain's object axis of one mesh (0 x, 1 y, 2 z): ``wear:grainAxis``, its
    long principal axis for ``auto`` (found once per task: every story's record holds it)."""
    known = task.derived.get("grain_axis")
    if known is None or known[0] != task.settings.grain_axis or known[1] is not task.geometry:
        axis = grain_axis_index(task.settings.grain_axis, task.geometry)
        known = task.derived["grain_axis"] = (task.settings.grain_axis, task.geometry, axis)
    return known[2]


def tiles_of(task: MeshTask) -> tuple[int, ...] | None:
    """:func:`usdwear.arrays.udim.layout_tiles` of the task's UVs (None: one 0-1 tile), found
    once per geometry (the record, the plans and the bake all ask)."""
    known = task.derived.get("tiles")
    if known is None or known[0] is not task.geometry:
        known = task.derived["tiles"] = (task.geometry, layout_tiles(task.geometry.uvs))
    return known[1]


def bake_settings_for(
    task: MeshTask, options: ProcessOptions, tile: int | None = None
) -> BakeSettings:
    """The BakeSettings of one mesh, in its stage's units (``tile``: one UDIM tile's)."""
    mpu = task.geometry.meters_per_unit
    return BakeSettings(
        resolution=resolution_of(task, options)[0],
        ao_rays=options.ao_rays,
        ao_distance=(task.settings.ao_distance / mpu) if task.settings.ao_distance else None,
        seed=task.settings.seed,
        bake_alone=task.settings.bake_alone,
        tile=tile,
    )


def occluders_for(task: MeshTask, scene) -> OccludersOf | list:
    """Other meshes of the stage that may occlude ``task`` (none when it bakes alone).

    ``scene``: the stage's :class:`~usdwear.bake.occluder_index.OccluderIndex` (what
    :func:`extract_geometry` returns; a list of MeshGeometry is indexed here), seen without
    ``task``'s own mesh."""
    if task.settings.bake_alone:
        return []
    index = scene if isinstance(scene, OccluderIndex) else OccluderIndex(scene)
    return index.excluding(task.mesh_path)


def cache_directory(options: ProcessOptions, overlay: Path) -> Path:
    """Where the bake and pattern caches live (``--cache-dir``, ``$USDWEAR_CACHE``, else
    ``shot_wear/.cache``)."""
    if options.cache_dir:
        return Path(options.cache_dir)
    if os.environ.get("USDWEAR_CACHE"):
        return Path(os.environ["USDWEAR_CACHE"])
    return contract.texture_folder(overlay) / contract.CACHE_FOLDER


def material_uv_set(task: MeshTask) -> str:
    """The UV primvar a mesh's wear material reads: the set extraction used (a fallback may
    have applied), else the mesh's ``wear:uvSet``."""
    return (task.geometry.uv_set if task.geometry else None) or task.settings.uv_set


def _owner(prim: Usd.Prim, attribute: str) -> str:
    """`` on </Prim>`` for the prim authoring ``attribute`` (nearest ancestor-or-self), else
    `` (schema default)``."""
    attr = wear_settings.nearest_authored(prim, attribute)
    return f" on <{attr.GetPrim().GetPath()}>" if attr else " (schema default)"


def effective_resolution(
    mesh: Usd.Prim,
    options: ProcessOptions | None = None,
    *,
    xform_cache: UsdGeom.XformCache | None = None,
    targeted: bool = False,
    unwrap_cache: UnwrapCache | None = None,
) -> tuple[MeshTask, int, str]:
    """``(task, resolution, where from)`` of one wear mesh as :func:`effective_summary` shows
    them (the task with its geometry: automatic UVs from ``unwrap_cache`` where process keeps
    them, else unwrapped again). Raises as :func:`effective_summary`."""
    options = options or ProcessOptions()
    root = wear_settings.wear_root_of(mesh)
    task = mesh_task(mesh, root, "", [], options.look)
    try:
        task.geometry = extract_mesh(mesh, uv_set=task.settings.uv_set, xform_cache=xform_cache)
        error = None
    except GeometryError as failed:
        if not targeted:
            raise
        error = failed
    # as process bakes it: with automatic UVs where its own are unusable or overlap
    unwrap = unwrap_cache if unwrap_cache is not None else UnwrapCache(None)
    task.geometry = wear_geometry(mesh, task, error, unwrap, xform_cache=xform_cache)
    resolution, source = resolution_with_source(task, mesh, options)
    return task, resolution, source


def resolution_with_source(task: MeshTask, mesh: Usd.Prim, options: ProcessOptions):
    """``(resolution, where from)`` of a task with its geometry (:func:`resolution_of`), the
    source spelled as ``usdwear info`` shows it (the prim authoring the setting, the
    texture that sets the density)."""
    resolution, source = resolution_of(task, options)
    if source == FROM_ATTRIBUTE:
        source += _owner(mesh, "wear:resolution")
    elif source == FROM_DENSITY:
        source += f" = {task.settings.texel_density:g}" + _owner(mesh, "wear:texelDensity")
    elif source == FROM_ARTIST:
        width, height = task.artist.size
        source += (
            f": {task.artist.texels_per_metre:.0f} texels a metre ({task.artist.texture}, "
            f"{width} x {height}), more than wear:texelDensity = {task.settings.texel_density:g}"
        )
    return resolution, source


def effective_summary(
    mesh: Usd.Prim,
    options: ProcessOptions | None = None,
    *,
    xform_cache: UsdGeom.XformCache | None = None,
    targeted: bool = False,
) -> dict:
    """What ``usdwear info`` shows of one wear mesh beyond its settings: the resolution it
    gets and where from, the grain axis ``auto`` resolves to, its look's digest and sources,
    and the settings its look preset / file give. Extracts the geometry (no bake). Raises
    UsdwearError (a setting, a look file, the geometry). Unusable UVs raise their error
    unless ``targeted`` (the caller knows it is no helper mesh): then, as in process, the mesh
    gets automatic UVs while ``wear:autoUV`` is on (overlapping UVs get them either way)."""
    options = options or ProcessOptions()
    task, resolution, source = effective_resolution(
        mesh, options, xform_cache=xform_cache, targeted=targeted
    )
    own = mesh_look(mesh, base=options.look)
    return {
        "resolution": resolution,
        "resolution_from": source,
        "grain_axis": "xyz"[grain_axis_of(task)],
        "look_digest": task.look.digest(),
        "look_preset": own.preset or None,
        "look_file": own.file[0] if own.file else None,
        "parameters_from_look": dict(own.parameters_from),
        "auto_uv": task.geometry.auto_uv.reason if task.geometry.auto_uv else None,
    }
