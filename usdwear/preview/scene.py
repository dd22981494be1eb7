"""The stage side of the preview: stories, story selection, meshes and their materials.

Story selection is authored in the stage's **session layer** only: files are never edited,
and the session layer is discarded with the stage.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from usdwear.errors import GeometryError, UsdwearError
from usdwear.preview.camera import CameraError, ViewCamera, camera_from_prim, frame_bounds
from usdwear.preview.render import Lighting, RenderMesh, render_image
from usdwear.preview.shading import load_images, read_surface_network
from usdwear.schema.settings import NONE_STORY, VARIANT_SET, find_wear_roots
from usdwear.usd.geometry import extract_mesh
from usdwear.usd.stage import stage_meters_per_unit, stage_up_axis

log = logging.getLogger(__name__)

#: the UV set read when a material names none
DEFAULT_UV_SET = "st"


class StoryError(UsdwearError):
    """A story asked for is not a variant of any wear root."""

    exit_code = 2


def story_variants(stage: Usd.Stage) -> list[str]:
    """Every ``wearStory`` variant name on the stage's wear roots except ``none``, sorted."""
    names = set()
    for root in find_wear_roots(stage):
        if root.GetVariantSets().HasVariantSet(VARIANT_SET):
            names.update(root.GetVariantSets().GetVariantSet(VARIANT_SET).GetVariantNames())
    names.discard(NONE_STORY)
    return sorted(names)


def resolve_stories(stage: Usd.Stage, requested: str) -> list[str]:
    """The stories a ``--story`` value names: ``all`` (``none`` then every story), one name or
    a comma-separated list.

    Raises
    ------
    StoryError
        A name is neither ``none`` nor a variant of any wear root (the valid names are listed).
    """
    available = story_variants(stage)
    if requested == "all":
        return [NONE_STORY, *available]
    names = [name.strip() for name in requested.split(",") if name.strip()]
    valid = [NONE_STORY, *available]
    for name in names:
        if name not in valid:
            raise StoryError(
                f"--story {name!r}: no wear root has a {VARIANT_SET} variant of that name; "
                f"choose from {', '.join(valid)} or all (process the stage first for stories)"
            )
    return names


def select_story(stage: Usd.Stage, story: str) -> None:
    """Select ``story`` on every wear root's ``wearStory`` set, in the session layer.

    Roots without that variant show ``none`` (as authored). Roots that are instance proxies
    cannot take a selection and keep their own.
    """
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        for root in find_wear_roots(stage):
            if not root.GetVariantSets().HasVariantSet(VARIANT_SET):
                continue
            if root.IsInstanceProxy():
                log.warning(
                    "<%s> is an instance proxy: its story cannot be switched", root.GetPath()
                )
                continue
            variant_set = root.GetVariantSets().GetVariantSet(VARIANT_SET)
            names = variant_set.GetVariantNames()
            choice = story if story in names else NONE_STORY
            if choice not in names:
                continue
            variant_set.SetVariantSelection(choice)


def renderable_meshes(stage: Usd.Stage, time=Usd.TimeCode.Default()) -> list[Usd.Prim]:  # noqa: B008
    """Visible Mesh prims (instance proxies included) of render or default purpose."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)
    meshes = []
    iterator = iter(Usd.PrimRange.Stage(stage, predicate))
    for prim in iterator:
        imageable = UsdGeom.Imageable(prim)
        if not imageable:
            continue
        if imageable.GetVisibilityAttr().Get(time) == UsdGeom.Tokens.invisible:
            iterator.PruneChildren()
            continue
        if not prim.IsA(UsdGeom.Mesh):
            continue
        if imageable.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        meshes.append(prim)
    return meshes


@dataclass
class PreviewScene:
    """Geometry is cached across stories: ``wearStory`` variants only author materials and
    bindings (docs/output_contract.md), so a mesh's triangles do not change with the story."""

    stage: Usd.Stage

    def __post_init__(self):
        self.up = stage_up_axis(self.stage)
        self.meters_per_unit = stage_meters_per_unit(self.stage)
        self._geometry: dict[tuple[str, str], object] = {}
        self._xform_cache = UsdGeom.XformCache()
        self.images: dict = {}

    def _geometry_of(self, prim: Usd.Prim, uv_set: str):
        key = (str(prim.GetPath()), uv_set)
        if key not in self._geometry:
            try:
                geometry = extract_mesh(prim, uv_set=uv_set, xform_cache=self._xform_cache)
            except GeometryError as error:
                try:
                    geometry = extract_mesh(
                        prim, uv_set=uv_set, xform_cache=self._xform_cache, require_uvs=False
                    )
                except GeometryError as second:
                    log.warning("%s: not rendered", second)
                    geometry = None
                else:
                    log.warning("%s: rendered without UVs (textures read st = (0, 0))", error)
            self._geometry[key] = geometry
        return self._geometry[key]

    def meshes(self, time: float | None = None) -> list[RenderMesh]:
        """Every renderable mesh with the material bound under the current selections, its
        network read at stage time ``time`` (None: the default time)."""
        result = []
        for prim in renderable_meshes(self.stage):
            material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(
                UsdShade.Tokens.preview
            )
            network = read_surface_network(material, time)
            geometry = self._geometry_of(prim, network.uv_set or DEFAULT_UV_SET)
            if geometry is not None:
                result.append(RenderMesh(geometry, network))
        load_images([mesh.network for mesh in result], self.images)
        return result

    def focus_bounds(self, meshes: list[RenderMesh]) -> tuple[np.ndarray, np.ndarray]:
        """World bounds of the meshes under wear roots (all meshes if there is no root)."""
        roots = [str(root.GetPath()) for root in find_wear_roots(self.stage)]
        chosen = [
            m for m in meshes if any(_under(m.geometry.prim_path, root) for root in roots)
        ] or meshes
        if not chosen:
            raise UsdwearError("the stage has no visible mesh to preview; check the stage")
        bounds = [m.geometry.bounds() for m in chosen]
        return np.min([b[0] for b in bounds], axis=0), np.max([b[1] for b in bounds], axis=0)

    def camera(
        self, camera_path: str | None, meshes: list[RenderMesh], aspect: float
    ) -> ViewCamera:
        """The ``--camera`` prim's camera, else automatic three-quarter framing."""
        if camera_path:
            prim = self.stage.GetPrimAtPath(camera_path)
            if not prim:
                raise CameraError(f"<{camera_path}> does not exist; pass a Camera prim path")
            return camera_from_prim(prim, aspect=aspect)
        lower, upper = self.focus_bounds(meshes)
        return frame_bounds(lower, upper, self.up, aspect=aspect)


def _under(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip("/") + "/")


def render_stories(
    stage: Usd.Stage,
    stories: list[str],
    *,
    camera_path: str | None = None,
    width: int = 512,
    height: int = 512,
    samples: int = 4,
    seed: int = 0,
    environment_shadows: bool = False,
    progress=None,
    workers: int | None = None,
    times: list[float] | None = None,
) -> list[tuple[str, np.ndarray]]:
    """Render ``stories`` of ``stage`` from one camera: ``[(story, (height, width, 3) linear)]``.

    Each story is selected in the session layer (:func:`select_story`); the camera is framed
    once (on the first story) so tiles line up. ``progress`` is a
    :class:`usdwear.progress.Progress`; it gets one phase per story, one step per row block.
    ``workers`` are the ray-tracing threads (``None`` = every core this process may run on).
    ``times``: render each story at each of these stage times instead (a strip in time: an
    aging story's textures as a shot shows them then), labelled ``story t=time``.
    """
    scene = PreviewScene(stage)
    results = []
    camera = None
    shots = [(s, t) for s in stories for t in times] if times else [(s, None) for s in stories]
    for story, time in shots:
        label = story if time is None else f"{story} t={time:g}"
        select_story(stage, story)
        meshes = scene.meshes(time)
        if camera is None:
            camera = scene.camera(camera_path, meshes, width / height)
        lighting = Lighting.studio(
            scene.up, camera.fitted(width / height), environment_shadows=environment_shadows
        )
        log.info("preview: rendering %s (%d meshes)", label, len(meshes))
        callback = None
        if progress is not None:
            progress.start(label, height)
            callback = _RowProgress(progress)
        image = render_image(
            meshes, camera, width=width, height=height, samples=samples, seed=seed,
            lighting=lighting, images=scene.images, progress=callback, workers=workers,
        )  # fmt: skip
        if progress is not None:
            progress.finish()
        results.append((label, image))
    return results


class _RowProgress:
    """Turns render_image's ``(done_rows, total_rows)`` calls into Progress steps."""

    def __init__(self, progress):
        self.progress, self.done = progress, 0

    def __call__(self, done: int, total: int) -> None:
        self.progress.advance(done - self.done)
        self.done = done
