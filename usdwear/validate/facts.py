"""Facts about one stage that several rules need, computed on first use.

Rules share one :class:`StageFacts` per stage (wear roots, their meshes and mesh ids,
settings, extracted geometry, image headers), so a stage is walked once, not once per rule.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

# usdwear.files.textures as a module, not its names: the validators USD's registry keeps until exit
# reach this module's globals, and a function or class of textures held there keeps
# OpenImageIO's objects alive past shutdown (nanobind then prints "leaked instances")
from usdwear.arrays import udim
from usdwear.bake import uv_raster
from usdwear.errors import AssetError, GeometryError, SettingError, TextureError
from usdwear.files import assets, textures
from usdwear.output import contract
from usdwear.pipeline import auto_uv
from usdwear.schema import settings as wear_settings
from usdwear.schema import targets
from usdwear.usd.geometry import extract_mesh
from usdwear.validate.topology import Topology, mesh_topology

#: how many threads are inside _quiet_geometry_logs, and the level to restore after the last
_QUIET = {"depth": 0, "previous": logging.NOTSET}
_QUIET_LOCK = threading.Lock()


@contextlib.contextmanager
def _quiet_geometry_logs() -> Iterator[None]:
    """Geometry warnings become findings; do not also log them while validating. Rules run on
    several threads at once: the first to enter saves the level, the last to leave restores
    it (a save and restore per thread would leave it raised)."""
    geometry_log = logging.getLogger("usdwear.usd.geometry")
    with _QUIET_LOCK:
        if _QUIET["depth"] == 0:
            _QUIET["previous"] = geometry_log.level
            geometry_log.setLevel(logging.ERROR)
        _QUIET["depth"] += 1
    try:
        yield
    finally:
        with _QUIET_LOCK:
            _QUIET["depth"] -= 1
            if _QUIET["depth"] == 0:
                geometry_log.setLevel(_QUIET["previous"])


def file_values(file_input: UsdShade.Input) -> list[tuple[float | None, Sdf.AssetPath]]:
    """``(time, value)`` of a texture shader's ``inputs:file``: its default (time None), then
    each time sample (an aging story's, docs/output_contract.md), in time order."""
    attr = file_input.GetAttr()
    values = [] if attr.Get() is None else [(None, attr.Get())]
    for time in attr.GetTimeSamples():
        value = attr.Get(time)
        if value is not None:
            values.append((time, value))
    return values


def file_input_files(
    shader: UsdShade.Shader, time: float | None = None
) -> tuple[Sdf.AssetPath | None, list[str]]:
    """``(inputs:file value, the files it names that exist)`` of a texture shader (at stage
    time ``time``; None: the default): its resolved file, or for a ``<UDIM>`` path every tile
    file that resolves (``UsdShade.UdimUtils``, anchored to the layer authoring the value), in
    tile order. ``(None, [])`` without a file input."""
    file_input = shader.GetInput("file") if shader else None
    value = (file_input.Get() if time is None else file_input.Get(time)) if file_input else None
    if value is None:
        return None, []
    return value, asset_files(file_input.GetAttr(), value)


def file_samples(shader: UsdShade.Shader) -> list[tuple[float | None, Sdf.AssetPath, list[str]]]:
    """``(time, value, files that exist)`` of each :func:`file_values` of ``shader``'s
    ``inputs:file`` (every tile's file of a ``<UDIM>`` path); [] without a file input."""
    file_input = shader.GetInput("file") if shader else None
    if not file_input:
        return []
    attr = file_input.GetAttr()
    return [(time, value, asset_files(attr, value)) for time, value in file_values(file_input)]


def asset_files(attr: Usd.Attribute, value: Sdf.AssetPath) -> list[str]:
    """The files ``value`` (of ``attr``) names that exist: its resolved file, or every tile's
    of a ``<UDIM>`` path, in tile order."""
    if UsdShade.UdimUtils.IsUdimIdentifier(value.path):
        layer = _authoring_layer(attr)
        tiles = UsdShade.UdimUtils.ResolveUdimTilePaths(value.path, layer) if layer else []
        return [path for path, _tile in tiles if os.path.isfile(path)]
    found = value.resolvedPath
    return [found] if found and os.path.isfile(found) else []


def _authoring_layer(attr: Usd.Attribute) -> Sdf.Layer | None:
    """The layer of the strongest opinion with a value: a default or time samples."""
    for spec in attr.GetPropertyStack(Usd.TimeCode.Default()):
        if spec.HasDefaultValue() or spec.layer.GetNumTimeSamplesForPath(spec.path):
            return spec.layer
    return None


def material_tiles(material_prim: Usd.Prim) -> tuple[int, ...]:
    """The UDIM tiles a generated material records (``customData.usdwear.tiles``), ()."""
    data = material_prim.GetCustomDataByKey(contract.PROVENANCE_KEY) or {}
    return tuple(int(t) for t in dict(data).get(contract.TILES_KEY, ()))


@dataclass
class MeshFacts:
    """What extraction said about one wear mesh (cached across variant passes)."""

    error: GeometryError | None
    warnings: list[tuple[str, str]]
    overlap: float | None
    topology: Topology | None = None
    #: the UDIM tiles of a mesh laid out in tiles (usdwear.arrays.udim.layout_tiles), else ()
    tiles: tuple = ()


class StageFacts:
    """Facts about one stage that several rules need, computed on first use.

    Composition-dependent facts (wear roots, their meshes and ids, settings, variant
    selections) are dropped by :meth:`recompose` after the command switches a variant; mesh
    extraction and image headers are kept, keyed by what they depend on (the mesh's attribute
    values, UV set, stage metrics and world transform; the file's size and modification time),
    and shared with the other stage of a ``validate_file`` run (:meth:`across_stages`).
    """

    def __init__(self, stage: Usd.Stage, shared: dict | None = None):
        self.stage = stage
        self._per_run: dict = {}
        # what the stages of one validate_file run share (the source and its overlay)
        self._shared: dict = {} if shared is None else shared
        # keyed by what they read (the mesh's values, a file's size and mtime): shared too
        self._mesh_cache: dict[tuple, MeshFacts] = self._shared.setdefault(("facts", "mesh"), {})
        self._image_cache: dict[tuple, object] = self._shared.setdefault(("facts", "image"), {})
        # USD runs the validators of a pass on several threads: the first to ask reads the
        # meshes, the others wait for its facts instead of extracting every mesh again
        self._mesh_lock = self._shared.setdefault(("facts", "mesh lock"), threading.RLock())
        #: held by rules computing a per-run fact others ask for at the same time (a mesh's
        #: current inputs): the second waits and finds it in the memo
        self.run_lock = threading.RLock()
        self.recompose()

    def recompose(self) -> None:
        self._roots: list[Usd.Prim] | None = None
        self._meshes: dict[Sdf.Path, list[Usd.Prim]] = {}
        self._mesh_ids: dict[Sdf.Path, dict[str, str]] = {}
        self._stories: dict[Sdf.Path, list[str]] = {}
        self._xform_cache = UsdGeom.XformCache()
        self._mesh_by_path: dict[Sdf.Path, MeshFacts] = {}
        self._per_pass: dict = {}

    def settings(self, prim: Usd.Prim) -> wear_settings.WearSettings:
        """``wear_settings.effective_settings(prim)``, read once per pass for every rule that
        asks (its SettingError is raised again to each of them)."""

        def read():
            try:
                return wear_settings.effective_settings(prim)
            except SettingError as error:
                return error

        found = self.per_pass(("settings", prim.GetPath()), read)
        if isinstance(found, SettingError):
            raise found
        return found

    def per_pass(self, key, compute):
        """``compute()``, once per pass (the stage's composition) for ``key``: what several
        rules read alike (the usage maps a bake would read, whether an asset is there)."""
        if key not in self._per_pass:
            self._per_pass[key] = compute()
        return self._per_pass[key]

    def per_run(self, key, compute):
        """``compute()``, once per run for ``key`` (kept across variant passes): for what a
        wearStory variant cannot change, because the variants bind usdwear's own materials,
        which these never read: the asset's own material as a mesh reads it, a mesh's current
        inputs, the stage's occluders, a texture file's decode check (keyed by real path, size
        and mtime)."""
        if key not in self._per_run:
            self._per_run[key] = compute()
        return self._per_run[key]

    def across_stages(self, key, compute):
        """``compute()``, once for ``key`` in every stage that shares this run's memo (the
        source and its overlay in one ``validate_file``), for what reads only the source's
        own opinions: the overlay composes the current source file and adds usdwear's own
        materials, bindings and variants, which these never read (the asset's own material
        as a mesh reads it: see :meth:`per_run`). Without a shared memo, :meth:`per_run`."""
        if key not in self._shared:
            self._shared[key] = compute()
        return self._shared[key]

    # -- wear roots -----------------------------------------------------------------------

    def wear_roots(self) -> list[Usd.Prim]:
        if self._roots is None:
            self._roots = wear_settings.find_wear_roots(self.stage)
        return self._roots

    def meshes(self, root: Usd.Prim) -> list[Usd.Prim]:
        """The wear meshes of ``root`` process makes materials for: rendered meshes but
        the helper meshes it skips (:mod:`usdwear.schema.targets`, see :meth:`skipped`)."""
        path = root.GetPath()
        if path not in self._meshes:
            rendered = self._rendered(root)
            skipped = self.skipped(root)
            self._meshes[path] = [m for m in rendered if str(m.GetPath()) not in skipped]
        return self._meshes[path]

    def _rendered(self, root: Usd.Prim) -> list[Usd.Prim]:
        key = ("rendered", root.GetPath())
        if key not in self._meshes:
            self._meshes[key] = wear_settings.wear_meshes(root)
        return self._meshes[key]

    def skipped(self, root: Usd.Prim) -> dict[str, str]:
        """mesh path -> why process skips it as a helper mesh of ``root``."""
        rendered = self._rendered(root)
        self.prepare(rendered)
        failures = {str(m.GetPath()): self.mesh(m).error for m in rendered}
        failures = {p: e for p, e in failures.items() if e is not None}
        return targets.helper_meshes(root, [str(m.GetPath()) for m in rendered], failures)

    def auto_uv(self, root: Usd.Prim, mesh: Usd.Prim) -> str | None:
        """Why ``process`` gives ``mesh`` automatic UVs (:mod:`usdwear.pipeline.auto_uv`: its
        UVs are unusable and it is no helper mesh, or they overlap, with ``wear:autoUV`` on),
        else None."""
        result = self.mesh(mesh)
        if not auto_uv.auto_uv_enabled(mesh):
            return None
        if result.error is not None:
            usable = not result.error.unusable_uvs
            if usable or str(mesh.GetPath()) in self.skipped(root):
                return None
            return str(result.error).split(": ", 1)[-1]
        if result.overlap is not None and result.overlap > auto_uv.OVERLAP_TOLERANCE:
            if not result.tiles:  # an overlapping UDIM layout keeps its UVs
                shared = f"{result.overlap:.1%}"
                return f"{shared} of the UV-covered texels are shared by two or more triangles"
        return None

    def mesh_id(self, root: Usd.Prim, mesh: Usd.Prim) -> str:
        """The id ``process`` names ``mesh``'s material and textures by
        (:func:`usdwear.output.contract.mesh_ids` over every wear mesh of ``root``)."""
        path = root.GetPath()
        ids = self._mesh_ids.get(path)
        if ids is None:
            ids = contract.mesh_ids(path, [m.GetPath() for m in self._rendered(root)])
            self._mesh_ids[path] = ids
        return ids[str(mesh.GetPath())]

    def stories(self, root: Usd.Prim) -> list[str]:
        path = root.GetPath()
        if path not in self._stories:
            self._stories[path] = wear_settings.stories(root)
        return self._stories[path]

    def wear_prims(self) -> Iterator[Usd.Prim]:
        """Every prim at or under a wear root (instance proxies included)."""
        for root in self.wear_roots():
            yield from Usd.PrimRange(root, Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate))

    # -- overlay --------------------------------------------------------------------------

    def is_overlay(self) -> bool:
        """True when the root layer was written by ``usdwear process``."""
        return contract.PROVENANCE_KEY in self.stage.GetRootLayer().customLayerData

    # -- meshes ---------------------------------------------------------------------------

    def mesh(self, prim: Usd.Prim) -> MeshFacts:
        # the geometry rules ask for every mesh in turn: one lookup per mesh and pass
        known = self._mesh_by_path.get(prim.GetPath())
        if known is not None:
            return known
        self.prepare([prim])
        return self._mesh_by_path[prim.GetPath()]

    def prepare(self, prims) -> None:
        """Read the MeshFacts of many meshes at once: the UV overlaps of the layouts not yet
        known are rasterised in batches (:func:`uv_raster.overlap_fractions`), each distinct
        layout once (a layout's copies of one asset share theirs; the fraction reads nothing
        else). One thread at a time: a rule asking while another reads waits for its facts."""
        with self._mesh_lock:
            self._prepare(prims)

    def _prepare(self, prims) -> None:
        pending = []
        for prim in prims:
            if prim.GetPath() in self._mesh_by_path:
                continue
            uv_set = self._uv_set(prim)
            key = self._mesh_key(prim, uv_set)
            cached = self._mesh_cache.get(key)
            if cached is not None:
                self._mesh_by_path[prim.GetPath()] = cached
                continue
            pending.append((prim, key, self._extract(prim, uv_set)))
        layouts = {}
        for _prim, _key, got in pending:
            if not isinstance(got, GeometryError):
                layout = _layout_key(got.uvs)
                if layout not in self._image_cache:
                    layouts[layout] = got.uvs
        overlaps = uv_raster.overlap_fractions(list(layouts.values()))
        self._image_cache.update(zip(layouts, overlaps, strict=True))
        for prim, key, got in pending:
            if isinstance(got, GeometryError):
                facts = MeshFacts(got, [], None)
            else:
                facts = MeshFacts(
                    None,
                    list(got.warnings),
                    self._image_cache[_layout_key(got.uvs)],
                    mesh_topology(got.points, got.triangles),
                    udim.layout_tiles(got.uvs) or (),
                )
            self._mesh_cache[key] = facts
            self._mesh_by_path[prim.GetPath()] = facts

    def _uv_set(self, prim: Usd.Prim) -> str:
        try:
            return self.settings(prim).uv_set
        except SettingError:
            return "st"  # the setting itself is reported by WearParameterOutOfRange

    def _mesh_key(self, prim: Usd.Prim, uv_set: str) -> tuple:
        """What extraction reads of ``prim``: its path, the UV set, the stage's up axis and
        metres per unit, its world transform and the value of every attribute it has
        (default and earliest sample), so a pass or a stage that composes the same mesh
        (another wearStory variant, which binds another material; the overlay, over the
        same source) reuses its facts, and one that changes any of it does not."""
        matrix = self._xform_cache.GetLocalToWorldTransform(prim)
        digest = hashlib.sha256()
        for attr in prim.GetAttributes():
            digest.update(f"{attr.GetName()}:{attr.GetTypeName()};".encode())
            times = attr.GetTimeSamples()
            for time in (Usd.TimeCode.Default(), *(times[:1])):
                digest.update(_value_bytes(attr.Get(time)))
            digest.update(f"{len(times)};".encode())
        metrics = (UsdGeom.GetStageUpAxis(self.stage), UsdGeom.GetStageMetersPerUnit(self.stage))
        rows = tuple(tuple(row) for row in matrix)
        return (str(prim.GetPath()), uv_set, metrics, rows, digest.hexdigest())

    def _extract(self, prim: Usd.Prim, uv_set: str):
        """The mesh's geometry as validate reads it, or the GeometryError extraction gave."""
        try:
            with _quiet_geometry_logs():
                return extract_mesh(
                    prim, uv_set=uv_set, xform_cache=self._xform_cache, smooth_normals=False
                )
        except GeometryError as error:
            return error

    # -- images ---------------------------------------------------------------------------

    def image(self, path: str) -> textures.ImageInfo | TextureError:
        """``textures.ImageInfo`` of a file, or the TextureError reading its header gave
        (stat'ed once per pass: several rules ask for each texture)."""
        return self.per_pass(("image", path), lambda: self._image(path))

    def _image(self, path: str) -> textures.ImageInfo | TextureError:
        try:
            stat = os.stat(path)
        except OSError as error:
            return TextureError(f"{path}: {error.strerror}")
        key = (path, stat.st_size, stat.st_mtime_ns)
        if key not in self._image_cache:
            try:
                self._image_cache[key] = textures.image_info(path)
            except TextureError as error:
                self._image_cache[key] = error
        return self._image_cache[key]

    def asset_image(self, resolved: str) -> textures.ImageInfo | TextureError:
        """The header of an image asset read through Ar as ``process`` reads it (a file, a
        file inside a usdz, a resolver's asset), or the TextureError it gave."""
        key = ("asset", resolved, assets.fingerprint(resolved))
        if key not in self._image_cache:
            try:
                asset = assets.read_asset(resolved, max_bytes=textures.MAX_IMAGE_FILE_BYTES)
                suffix = os.path.splitext(resolved.rstrip("]"))[1]
                with assets.local_file(asset.data, suffix) as path:
                    del asset
                    self._image_cache[key] = textures.image_info(path, shown=resolved)
            except AssetError as error:
                self._image_cache[key] = TextureError(f"{resolved}: {error}")
            except TextureError as error:
                self._image_cache[key] = error
        return self._image_cache[key]


def _value_bytes(value) -> bytes:
    """An attribute value as bytes: numeric arrays by their data, anything else by repr."""
    if value is None:
        return b"<none>;"
    array = np.asarray(value) if not isinstance(value, str) else None
    if array is not None and array.dtype.kind in "biuf":
        return f"{array.dtype.str}{array.shape}".encode() + array.tobytes() + b";"
    return repr(value).encode() + b";"


def _layout_key(uvs: np.ndarray) -> tuple[str, str]:
    """The key of a UV layout in the facts' cache (its bytes and shape)."""
    digest = hashlib.sha256(np.ascontiguousarray(uvs).tobytes() + str(uvs.shape).encode())
    return ("overlap", digest.hexdigest())
