"""The usdwear validation rules: small objects with a stable code that collect findings.

A rule reads the stage *as currently composed* (the command switches ``wearStory`` variants
between passes, see :mod:`usdwear.validate.registry`) and yields :class:`Finding` objects. It
never raises for content problems: a setting out of range, a missing file or a broken mesh is
a finding. Rules share one :class:`StageFacts` per stage (wear roots, settings, extracted
geometry, image headers) so a stage is walked once, not once per rule.

Codes are stable identifiers (tests and CI filters match them, never the wording). The
geometry codes are those of :data:`usdwear.usd.geometry.GEOMETRY_CODES`, shared with
``usdwear process``.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

from pxr import Sdf, Usd, UsdGeom, UsdShade

from usdwear.errors import GeometryError, SettingError, StoryNameError, TextureError
from usdwear.schema import WEAR_API, WEAR_STORY_API, schema_is_registered
from usdwear.schema import settings as wear_settings
from usdwear.validate import uv_raster
from usdwear.validate.topology import Topology, mesh_topology

log = logging.getLogger(__name__)

ERROR = "error"
WARNING = "warning"
INFO = "info"
SEVERITIES = (ERROR, WARNING, INFO)

#: stage-level findings use the pseudo-root path
STAGE_SITE = "/"
#: key of usdwear's dictionary in layer and material customData (docs/output_contract.md)
USDWEAR_KEY = "usdwear"
#: scope under each wear root holding one scope of materials per story
MATERIALS_SCOPE = "WearMaterials"
#: fraction of covered UV texels shared by two triangles above which UVs overlap; a few
#: texels along island borders come from rasterising at DEFAULT_RESOLUTION only
UV_OVERLAP_TOLERANCE = 0.002

#: texture shaders of a generated material: name -> (kind for textures.reader_settings,
#: channel the PreviewSurface input reads)
TEXTURE_SHADERS = {
    "BaseColor": "color",
    "Roughness": "data",
    "Normal": "normal",
    "Occlusion": "data",
}
#: PreviewSurface input -> (texture shader, its output)
SURFACE_CONNECTIONS = {
    "diffuseColor": ("BaseColor", "rgb"),
    "roughness": ("Roughness", "r"),
    "normal": ("Normal", "rgb"),
    "occlusion": ("Occlusion", "r"),
}
#: OIIO pixel type -> bit depth accepted by textures.reader_settings
_BIT_DEPTHS = {"uint8": 8, "uint16": 16, "half": "half", "float": "float"}


@dataclass(frozen=True)
class Finding:
    """One problem found by a rule (or a built-in USD validator).

    Attributes
    ----------
    prim_path : str
        Prim or property path the problem is at (``/`` for the stage, a layer identifier for
        layer-level findings of built-in validators).
    code : str
        Stable code (``WearMissingUVs``; for built-in validators the USD error identifier,
        e.g. ``usdShadeValidators:NormalMapTextureValidator.NonCompliantBiasAndScale``).
    message : str
        One line naming the attribute, the value and the fix.
    severity : str
        ``error``, ``warning`` or ``info``.
    rule : str
        The rule or validator that reported it (``WearMissingUVs``,
        ``usdShadeValidators:NormalMapTextureValidator``).
    contexts : tuple of str
        Where it was seen: ``""`` = the stage as opened, ``</Root>{wearStory=busy}`` = with
        that variant selected, prefixed by the stage file when several stages were validated.
    """

    prim_path: str
    code: str
    message: str
    severity: str = ERROR
    rule: str = ""
    contexts: tuple[str, ...] = ()

    def key(self) -> tuple[str, str, str, str]:
        return (self.prim_path, self.code, self.message, self.severity)

    def as_dict(self) -> dict:
        return {
            "prim_path": self.prim_path,
            "code": self.code,
            "message": self.message,
            "severity": self.severity,
            "rule": self.rule,
            "contexts": list(self.contexts),
        }


@dataclass(frozen=True)
class Rule:
    """A validation rule: a stable code, a severity, a description and a check.

    ``check(facts)`` yields ``(prim_path, message)`` pairs, or full :class:`Finding` objects
    when a finding needs another code or severity (the geometry rules).
    """

    code: str
    severity: str
    description: str
    check: Callable[[StageFacts], Iterable[tuple[str, str] | Finding]] = field(repr=False)

    def run(self, facts: StageFacts) -> list[Finding]:
        """Every finding of this rule on the stage of ``facts``; never raises."""
        found = []
        try:
            for item in self.check(facts):
                if isinstance(item, Finding):
                    found.append(item)
                else:
                    path, message = item
                    found.append(Finding(str(path), self.code, message, self.severity, self.code))
        except Exception as error:  # a bug in a rule is a finding, not a crash of CI
            log.debug("rule %s raised", self.code, exc_info=True)
            found.append(rule_failure(self.code, error))
        return found


#: code of the finding a rule that raised internally is reported as
RULE_FAILED = "WearValidatorFailed"


def rule_failure(rule: str, error: BaseException) -> Finding:
    """The finding that stands for a rule or validator that raised instead of reporting."""
    return Finding(
        STAGE_SITE,
        RULE_FAILED,
        f"validator {rule} raised {type(error).__name__}: {error}; its checks did not run "
        "(please report this with the stage)",
        ERROR,
        rule,
    )


# --------------------------------------------------------------------------------------------
# facts shared by the rules of one stage


@contextlib.contextmanager
def _quiet_geometry_logs() -> Iterator[None]:
    """Geometry warnings become findings; do not also log them while validating."""
    geometry_log = logging.getLogger("usdwear.usd.geometry")
    previous = geometry_log.level
    geometry_log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        geometry_log.setLevel(previous)


@dataclass
class MeshFacts:
    """What extraction said about one wear mesh (cached across variant passes)."""

    error: GeometryError | None
    warnings: list[tuple[str, str]]
    overlap: float | None
    topology: Topology | None = None


class StageFacts:
    """Facts about one stage that several rules need, computed on first use.

    Composition-dependent facts (wear roots, settings, variant selections) are dropped by
    :meth:`recompose` after the command switches a variant; mesh extraction and image headers
    are kept, keyed by what they depend on (the mesh's prim stack and world transform; the
    file's size and modification time).
    """

    def __init__(self, stage: Usd.Stage):
        self.stage = stage
        self._mesh_cache: dict[tuple, MeshFacts] = {}
        self._image_cache: dict[tuple, object] = {}
        self.recompose()

    def recompose(self) -> None:
        self._roots: list[Usd.Prim] | None = None
        self._meshes: dict[Sdf.Path, list[Usd.Prim]] = {}
        self._stories: dict[Sdf.Path, list[str]] = {}
        self._xform_cache = UsdGeom.XformCache()
        self._mesh_by_path: dict[Sdf.Path, MeshFacts] = {}

    # -- wear roots -----------------------------------------------------------------------

    def wear_roots(self) -> list[Usd.Prim]:
        if self._roots is None:
            self._roots = wear_settings.find_wear_roots(self.stage)
        return self._roots

    def meshes(self, root: Usd.Prim) -> list[Usd.Prim]:
        path = root.GetPath()
        if path not in self._meshes:
            self._meshes[path] = wear_settings.wear_meshes(root)
        return self._meshes[path]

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
        return USDWEAR_KEY in self.stage.GetRootLayer().customLayerData

    # -- meshes ---------------------------------------------------------------------------

    def mesh(self, prim: Usd.Prim) -> MeshFacts:
        from usdwear.usd.geometry import extract_mesh

        # the geometry rules ask for every mesh in turn: one lookup per mesh and pass
        known = self._mesh_by_path.get(prim.GetPath())
        if known is not None:
            return known
        matrix = self._xform_cache.GetLocalToWorldTransform(prim)
        stack = tuple((spec.layer.identifier, str(spec.path)) for spec in prim.GetPrimStack())
        key = (str(prim.GetPath()), stack, tuple(tuple(row) for row in matrix))
        cached = self._mesh_cache.get(key)
        if cached is not None:
            self._mesh_by_path[prim.GetPath()] = cached
            return cached
        try:
            uv_set = wear_settings.effective_settings(prim).uv_set
        except SettingError:
            uv_set = "st"  # the setting itself is reported by WearParameterOutOfRange
        try:
            with _quiet_geometry_logs():
                geometry = extract_mesh(
                    prim, uv_set=uv_set, xform_cache=self._xform_cache, smooth_normals=False
                )
        except GeometryError as error:
            facts = MeshFacts(error, [], None)
        else:
            overlap = uv_raster.overlap_fraction(geometry.uvs)
            facts = MeshFacts(
                None,
                list(geometry.extras.get("warnings", [])),
                overlap,
                mesh_topology(geometry.points, geometry.triangles),
            )
        self._mesh_cache[key] = facts
        self._mesh_by_path[prim.GetPath()] = facts
        return facts

    # -- images ---------------------------------------------------------------------------

    def image(self, path: str):
        """``textures.ImageInfo`` of a file, or the TextureError reading its header gave."""
        from usdwear.textures import image_info

        try:
            stat = os.stat(path)
        except OSError as error:
            return TextureError(f"{path}: {error.strerror}")
        key = (path, stat.st_size, stat.st_mtime_ns)
        if key not in self._image_cache:
            try:
                self._image_cache[key] = image_info(path)
            except TextureError as error:
                self._image_cache[key] = error
        return self._image_cache[key]


# --------------------------------------------------------------------------------------------
# input rules


def _check_schema_registered(facts: StageFacts):
    if schema_is_registered():
        return
    for root in facts.wear_roots():
        yield (
            root.GetPath(),
            f"{WEAR_API} is applied but USD does not know the schema: import usdwear before "
            "opening stages, or set PXR_PLUGINPATH_NAME to the folder 'usdwear plugin-path' "
            "prints",
        )


def _known_wear_schema(name: str) -> bool:
    if name == WEAR_API:
        return True
    head, _, instance = name.partition(":")
    return head == WEAR_STORY_API and bool(instance)


def _check_unknown_api(facts: StageFacts):
    registry = Usd.SchemaRegistry()
    it = iter(Usd.PrimRange.Stage(facts.stage, Usd.TraverseInstanceProxies()))
    for prim in it:
        for name in wear_settings.applied_schemas(prim):
            if not name.startswith("Wear") or _known_wear_schema(name):
                continue
            base = name.partition(":")[0]
            if registry.FindAppliedAPIPrimDefinition(base) is not None:
                continue
            yield (
                prim.GetPath(),
                f"apiSchemas holds {name!r}, which is no usdwear schema; use {WEAR_API} or "
                f"{WEAR_STORY_API}:<story> (e.g. {WEAR_STORY_API}:busy)",
            )


def _authored(prim: Usd.Prim, name: str):
    attr = prim.GetAttribute(name)
    if attr and attr.HasAuthoredValue():
        return attr.Get()
    return None


def _out_of_range(spec, value) -> str | None:
    """Why ``value`` does not fit ``spec`` (a settings._Spec), or None."""
    if spec.choices is not None:
        return None if str(value) in spec.choices else f"must be one of {list(spec.choices)}"
    if spec.low is None:
        return None
    values = tuple(value) if hasattr(value, "__len__") else (value,)
    for component in values:
        if not (spec.low <= float(component) <= spec.high):  # also rejects NaN
            return f"must be in [{spec.low:g}, {spec.high:g}]"
    return None


def _check_parameters(facts: StageFacts):
    low, high = wear_settings.USAGE_SCALE_RANGE
    for prim in facts.wear_prims():
        for attribute, spec in wear_settings.SPECS_BY_ATTRIBUTE.items():
            value = _authored(prim, attribute)
            if value is None:
                continue
            problem = _out_of_range(spec, value)
            if problem:
                yield prim.GetPath(), f"{attribute} = {_show(value)}: {problem}"
        for story in wear_settings.story_instances(prim):
            attribute = wear_settings.story_attribute(story, "usageScale")
            value = _authored(prim, attribute)
            if value is not None and not (low <= float(value) <= high):
                yield (
                    prim.GetPath(),
                    f"{attribute} = {_show(value)}: must be in [{low:g}, {high:g}]",
                )
    # combinations (min below max, uv set name) resolve per mesh
    seen = set()
    for root in facts.wear_roots():
        for prim in [root, *facts.meshes(root)]:
            try:
                wear_settings.effective_settings(prim)
            except SettingError as error:
                if error.requirement.startswith("must be in") or "one of" in error.requirement:
                    continue  # already reported where it is authored
                # a mesh inheriting the root's contradiction is not a second problem
                if (error.attribute, error.requirement) not in seen:
                    seen.add((error.attribute, error.requirement))
                    yield (
                        error.prim_path,
                        f"{error.attribute} = {_show(error.value)}: " + (error.requirement),
                    )


def _show(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if hasattr(value, "__len__") and not isinstance(value, str):
        return "(" + ", ".join(f"{float(v):g}" for v in value) + ")"
    return repr(value)


def _check_default_story(facts: StageFacts):
    for root in facts.wear_roots():
        chosen = _authored(root, "wear:defaultStory")
        names = facts.stories(root)
        if chosen and str(chosen) not in names:
            yield (
                root.GetPath(),
                f"wear:defaultStory = {str(chosen)!r}: no such story on this wear root; "
                f"use one of {names} or leave it empty",
            )


def _check_story_names(facts: StageFacts):
    for prim in facts.wear_prims():
        for story in wear_settings.story_instances(prim):
            try:
                wear_settings.check_story_name(story)
            except StoryNameError as error:
                yield prim.GetPath(), f"{WEAR_STORY_API}:{story}: {error}"


def _usage_sites(facts: StageFacts) -> Iterator[tuple[Usd.Prim, str, str, str]]:
    """(mesh, attribute, authored path, resolved path) of every usage map a bake would read."""
    seen = set()
    for root in facts.wear_roots():
        for story in facts.stories(root):
            for mesh in facts.meshes(root):
                try:
                    chosen = wear_settings.story_settings(mesh, story)
                except SettingError:
                    continue  # reported by WearParameterOutOfRange
                if chosen.usage_map_authored is None:
                    continue
                attribute = _usage_attribute(mesh, story)
                key = (str(mesh.GetPath()), attribute, chosen.usage_map)
                if key in seen:
                    continue
                seen.add(key)
                yield mesh, attribute, chosen.usage_map_authored, chosen.usage_map


def _usage_attribute(prim: Usd.Prim, story: str) -> str:
    name = wear_settings.story_attribute(story, "usageMap")
    while prim and not prim.IsPseudoRoot():
        attr = prim.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            return f"<{prim.GetPath()}>.{name}"
        prim = prim.GetParent()
    return "wear:usageMap"


def _check_usage_missing(facts: StageFacts):
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        if not os.path.isfile(resolved):
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@ does not resolve to a file; paint the map there "
                "or fix the asset path (relative paths resolve against the authoring layer)",
            )


def _check_usage_unreadable(facts: StageFacts):
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        if not os.path.isfile(resolved):
            continue
        info = facts.image(resolved)
        if isinstance(info, TextureError):
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@ is not a readable image ({info}); re-export it "
                "as an 8/16-bit PNG or an EXR",
            )


def _usage_channels_supported(info) -> bool:
    """The channel layouts textures.read_usage_map reads: grey, grey+alpha, RGB(A)."""
    colour = info.channels - (1 if info.alpha_channel >= 0 else 0)
    if info.channels == 2 and info.alpha_channel < 0:
        colour = 1
    return colour == 1 or colour >= 3


def _check_usage_type(facts: StageFacts):
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        if not os.path.isfile(resolved):
            continue
        info = facts.image(resolved)
        if isinstance(info, TextureError):
            continue
        if info.width < 1 or info.height < 1:
            yield mesh.GetPath(), f"{attribute} = @{authored}@ is an empty image; repaint it"
        elif not _usage_channels_supported(info):
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@ has {info.channels} channels (alpha channel "
                f"{info.alpha_channel}): not grey, grey+alpha, RGB or RGBA; re-export it",
            )


def _check_usage_aspect(facts: StageFacts):
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        if not os.path.isfile(resolved):
            continue
        info = facts.image(resolved)
        if isinstance(info, TextureError) or info.width == info.height:
            continue
        yield (
            mesh.GetPath(),
            f"{attribute} = @{authored}@ is {info.width}x{info.height}: not square, so it is "
            "stretched to the square UV space; paint it square",
        )


# --------------------------------------------------------------------------------------------
# geometry rules (codes of usdwear.usd.geometry)


def _geometry_check(code: str, severity: str):
    def check(facts: StageFacts):
        for root in facts.wear_roots():
            for mesh in facts.meshes(root):
                result = facts.mesh(mesh)
                if result.error is not None and result.error.code == code:
                    message = str(result.error).split(f"{code}: ", 1)[-1]
                    yield Finding(str(mesh.GetPath()), code, message, severity, code)
                for warned, message in result.warnings:
                    if warned == code:
                        yield Finding(str(mesh.GetPath()), code, message, severity, code)

    return check


def _check_uv_overlap(facts: StageFacts):
    for root in facts.wear_roots():
        for mesh in facts.meshes(root):
            result = facts.mesh(mesh)
            if result.overlap is not None and result.overlap > UV_OVERLAP_TOLERANCE:
                yield (
                    mesh.GetPath(),
                    f"{result.overlap:.1%} of the UV-covered texels are shared by two or more "
                    "triangles: those surfaces get the same wear; lay the islands out without "
                    "overlap (no stacked or mirrored islands)",
                )


def _check_topology(facts: StageFacts):
    for root in facts.wear_roots():
        for mesh in facts.meshes(root):
            topology = facts.mesh(mesh).topology
            if topology is None:
                continue
            if topology.non_manifold_edges:
                yield (
                    mesh.GetPath(),
                    f"{topology.non_manifold_edges} edges are shared by three or more triangles "
                    "(non-manifold): curvature there is unreliable, so edge wear may land on the "
                    "wrong side; split the mesh or remove the extra faces",
                )
            elif not topology.winding_consistent:
                yield (
                    mesh.GetPath(),
                    "neighbouring triangles disagree on their winding (some faces are flipped): "
                    "normals and curvature flip with them; make the face orientation consistent",
                )


# --------------------------------------------------------------------------------------------
# output rules (docs/output_contract.md)


def mesh_id(root: Usd.Prim, mesh: Usd.Prim) -> str:
    """The mesh's path relative to its wear root with ``/`` -> ``__`` (output contract)."""
    relative = str(mesh.GetPath().MakeRelativePath(root.GetPath()))
    try:
        from usdwear.pipeline import path_id
    except ImportError:
        return relative.replace("/", "__")
    return path_id(relative)


def material_path(root: Usd.Prim, story: str, mesh: Usd.Prim) -> Sdf.Path:
    return (
        root.GetPath()
        .AppendChild(MATERIALS_SCOPE)
        .AppendChild(story)
        .AppendChild(mesh_id(root, mesh))
    )


def _selection(root: Usd.Prim) -> tuple[list[str], str] | None:
    """(variant names, current selection) of the wearStory set, or None without one."""
    sets = root.GetVariantSets()
    if not sets.HasVariantSet(wear_settings.VARIANT_SET):
        return None
    variant_set = sets.GetVariantSet(wear_settings.VARIANT_SET)
    return list(variant_set.GetVariantNames()), variant_set.GetVariantSelection()


def _output_roots(facts: StageFacts) -> Iterator[tuple[Usd.Prim, list[str], str]]:
    """Wear roots that carry output (a wearStory set), with variant names and selection."""
    for root in facts.wear_roots():
        found = _selection(root)
        if found is not None:
            yield root, *found


def _check_output_missing(facts: StageFacts):
    overlay = facts.is_overlay()
    for root in facts.wear_roots():
        found = _selection(root)
        if found is None:
            if overlay:
                yield (
                    root.GetPath(),
                    f"no {wear_settings.VARIANT_SET} variant set on this wear root; run "
                    "usdwear process on the source stage again",
                )
            continue
        names, selected = found
        for story in facts.stories(root):
            if story not in names:
                yield (
                    root.GetPath(),
                    f"story {story!r} has no {wear_settings.VARIANT_SET} variant; run "
                    "usdwear process again",
                )
        if selected not in facts.stories(root):
            continue
        for mesh in facts.meshes(root):
            path = material_path(root, selected, mesh)
            prim = facts.stage.GetPrimAtPath(path)
            if not prim or not prim.IsA(UsdShade.Material):
                yield (
                    mesh.GetPath(),
                    f"{wear_settings.VARIANT_SET}={selected}: no material <{path}>; run "
                    "usdwear process again",
                )
                continue
            for shader_name in TEXTURE_SHADERS:
                shader = UsdShade.Shader(facts.stage.GetPrimAtPath(path.AppendChild(shader_name)))
                value = shader.GetInput("file").Get() if shader else None
                if value is None:
                    continue  # an incomplete network, reported as WearOutputIncomplete
                if not value.resolvedPath or not os.path.isfile(value.resolvedPath):
                    yield (
                        shader.GetPath(),
                        f"inputs:file = @{value.path}@ does not resolve to a file; run "
                        "usdwear process again (or move the texture folder with the overlay)",
                    )


def _connected_source(shader_input: UsdShade.Input) -> tuple[str, str] | None:
    """(source prim name, output name) an input is connected to, or None."""
    if not shader_input or not shader_input.HasConnectedSource():
        return None
    sources, _ = shader_input.GetConnectedSources()
    if not sources:
        return None
    return sources[0].source.GetPrim().GetName(), str(sources[0].sourceName)


def _network_problems(material: UsdShade.Material) -> Iterator[tuple[str, str]]:
    """(site, problem) of a generated material whose network breaks the output contract."""
    path = material.GetPath()
    stage = material.GetPrim().GetStage()
    data = material.GetPrim().GetCustomDataByKey(USDWEAR_KEY)
    if not isinstance(data, dict) or not data.get("inputsHash"):
        yield str(path), "customData usdwear.inputsHash is missing"
    surface = material.GetSurfaceOutput()
    connected = _connected_source(surface) if surface else None
    if connected != ("PreviewSurface", "surface"):
        yield str(path), "outputs:surface is not connected to PreviewSurface.outputs:surface"
    preview = UsdShade.Shader(stage.GetPrimAtPath(path.AppendChild("PreviewSurface")))
    if not preview or preview.GetIdAttr().Get() != "UsdPreviewSurface":
        yield str(path), "no UsdPreviewSurface shader named PreviewSurface"
    else:
        for name, expected in SURFACE_CONNECTIONS.items():
            if _connected_source(preview.GetInput(name)) != expected:
                yield (
                    str(preview.GetPath()),
                    f"inputs:{name} is not connected to {expected[0]}.outputs:{expected[1]}",
                )
    reader = UsdShade.Shader(stage.GetPrimAtPath(path.AppendChild("TexCoordReader")))
    if not reader or reader.GetIdAttr().Get() != "UsdPrimvarReader_float2":
        yield str(path), "no UsdPrimvarReader_float2 shader named TexCoordReader"
    else:
        varname = reader.GetInput("varname")
        if not varname or varname.GetTypeName() != Sdf.ValueTypeNames.String:
            yield str(reader.GetPath()), "inputs:varname must be a string holding the UV set"
    for name in TEXTURE_SHADERS:
        texture = UsdShade.Shader(stage.GetPrimAtPath(path.AppendChild(name)))
        if not texture or texture.GetIdAttr().Get() != "UsdUVTexture":
            yield str(path), f"no UsdUVTexture shader named {name}"
            continue
        if texture.GetInput("file").Get() is None:
            yield str(texture.GetPath()), "inputs:file is not authored"
        for wrap in ("wrapS", "wrapT"):
            value = texture.GetInput(wrap).Get() if texture.GetInput(wrap) else None
            if value != "clamp":
                yield str(texture.GetPath()), f"inputs:{wrap} = {value!r}: must be 'clamp'"
        if _connected_source(texture.GetInput("st")) != ("TexCoordReader", "result"):
            yield str(texture.GetPath()), "inputs:st is not connected to TexCoordReader.result"


def _generated_materials(facts: StageFacts):
    """(root, story, mesh, material) for every wear mesh in the selected story variant."""
    for root, _names, selected in _output_roots(facts):
        if selected not in facts.stories(root):
            continue
        for mesh in facts.meshes(root):
            prim = facts.stage.GetPrimAtPath(material_path(root, selected, mesh))
            if prim and prim.IsA(UsdShade.Material):
                yield root, selected, mesh, UsdShade.Material(prim)


#: material purposes a renderer may resolve: the wear material must win in each (a direct
#: preview- or full-purpose binding in the source beats an allPurpose collection binding)
MATERIAL_PURPOSES = (UsdShade.Tokens.allPurpose, UsdShade.Tokens.preview, UsdShade.Tokens.full)


def _purpose_name(purpose: str) -> str:
    return repr(str(purpose)) if purpose else "allPurpose"


def _check_output_incomplete(facts: StageFacts):
    for root, names, selected in _output_roots(facts):
        if wear_settings.NONE_STORY not in names:
            yield (
                root.GetPath(),
                f"{wear_settings.VARIANT_SET} has no '{wear_settings.NONE_STORY}' variant (the "
                "asset as authored); run usdwear process again",
            )
        if not selected:
            yield root.GetPath(), f"{wear_settings.VARIANT_SET} has no default selection"
    for _root, story, mesh, material in _generated_materials(facts):
        for site, problem in _network_problems(material):
            yield site, f"{problem}; run usdwear process again"
        binding = UsdShade.MaterialBindingAPI(mesh)
        for purpose in MATERIAL_PURPOSES:
            bound, _ = binding.ComputeBoundMaterial(materialPurpose=purpose)
            if bound and bound.GetPath() == material.GetPath():
                continue
            shown = f"<{bound.GetPath()}>" if bound else "nothing"
            yield (
                mesh.GetPath(),
                f"{wear_settings.VARIANT_SET}={story}, material purpose {_purpose_name(purpose)}: "
                f"the mesh is bound to {shown}, not to <{material.GetPath()}>; the wear root's "
                "collection binding must exist for this purpose and be strongerThanDescendants "
                "(run usdwear process again)",
            )


def _expected_hash_function():
    from usdwear.pipeline import expected_inputs_hash

    return expected_inputs_hash


def _check_output_stale(facts: StageFacts):
    for root, names, _selected in _output_roots(facts):
        stories = facts.stories(root)
        for name in names:
            if name != wear_settings.NONE_STORY and name not in stories:
                yield (
                    root.GetPath(),
                    f"{wear_settings.VARIANT_SET} variant {name!r} belongs to no story of the "
                    "wear root any more; run usdwear process again",
                )
    expected_inputs_hash = _expected_hash_function()
    if expected_inputs_hash is None:
        return
    scene = None  # the stage's occluders, read once for every material's bake key
    for _root, story, mesh, material in _generated_materials(facts):
        data = material.GetPrim().GetCustomDataByKey(USDWEAR_KEY)
        recorded = data.get("inputsHash") if isinstance(data, dict) else None
        if not recorded:
            continue  # WearOutputIncomplete
        from usdwear.pipeline import recorded_options
        from usdwear.usd.geometry import scene_meshes

        try:
            if scene is None:
                scene = scene_meshes(facts.stage)
            current = expected_inputs_hash(mesh, story, options=recorded_options(data), scene=scene)
        except (SettingError, GeometryError, TextureError, OSError) as error:
            log.debug("<%s> inputs hash not computable: %s", mesh.GetPath(), error)
            continue  # the input rules report why
        if current != recorded:
            from usdwear.validate.staleness import stale_cause

            cause = stale_cause(mesh, story, material, data, recorded_options(data), scene)
            yield (
                material.GetPath(),
                f"<{mesh.GetPath()}> in story {story!r} no longer has the inputs its textures "
                f"were made from (customData usdwear.inputsHash {recorded[:12]}...): "
                f"{cause.detail}; run usdwear process again",
            )


def _check_output_overridden(facts: StageFacts):
    from usdwear.pipeline import ProcessOptions

    default_rays = ProcessOptions.ao_rays
    for _root, _story, mesh, material in _generated_materials(facts):
        data = material.GetPrim().GetCustomDataByKey(USDWEAR_KEY)
        used = data.get("options") if isinstance(data, dict) else None
        if not isinstance(used, dict):
            continue  # made before options were recorded: nothing to compare
        try:
            wanted = wear_settings.effective_settings(mesh).resolution
        except SettingError:
            wanted = None  # reported by WearParameterOutOfRange
        resolution = int(used.get("resolution") or 0)
        if resolution and wanted is not None and resolution != wanted:
            yield (
                material.GetPath(),
                f"customData usdwear.options.resolution = {resolution} but <{mesh.GetPath()}> "
                f"says wear:resolution = {wanted}: made with a one-off process --resolution "
                f"{resolution}; run usdwear process again without it (or author "
                f"wear:resolution = {resolution})",
            )
        rays = used.get("aoRays")
        if rays is not None and int(rays) < default_rays:
            yield (
                material.GetPath(),
                f"customData usdwear.options.aoRays = {int(rays)}: fewer AO rays than process's "
                f"default {default_rays} (a quick --rays run, noisy occlusion); run usdwear "
                "process again without --rays",
            )


def _texture_expectations(facts: StageFacts, shader: UsdShade.Shader, kind: str):
    """textures.ReaderSettings the file of ``shader`` needs, or None if unknown."""
    from usdwear.textures import reader_settings

    value = shader.GetInput("file").Get() if shader.GetInput("file") else None
    if value is None or not value.resolvedPath:
        return None
    info = facts.image(value.resolvedPath)
    if isinstance(info, TextureError) or info.format not in _BIT_DEPTHS:
        return None
    return reader_settings(kind, _BIT_DEPTHS[info.format])


def _texture_shaders(facts: StageFacts):
    for _root, _story, _mesh, material in _generated_materials(facts):
        for name, kind in TEXTURE_SHADERS.items():
            shader = UsdShade.Shader(
                facts.stage.GetPrimAtPath(material.GetPath().AppendChild(name))
            )
            if shader:
                yield shader, kind


def _check_color_space(facts: StageFacts):
    for shader, kind in _texture_shaders(facts):
        expected = _texture_expectations(facts, shader, kind)
        if expected is None:
            continue
        attr = shader.GetInput("sourceColorSpace")
        value = attr.Get() if attr else None
        if value != expected.source_color_space:
            yield (
                shader.GetPath(),
                f"inputs:sourceColorSpace = {value!r}: a {kind} texture stored like this file "
                f"must say {expected.source_color_space!r} (an unset value means 'auto', read "
                "differently by each renderer)",
            )


def _vector(shader: UsdShade.Shader, name: str, default):
    attr = shader.GetInput(name)
    value = attr.Get() if attr else None
    return tuple(round(float(v), 6) for v in value) if value is not None else default


def _check_normal_encoding(facts: StageFacts):
    for shader, kind in _texture_shaders(facts):
        if kind != "normal":
            continue
        expected = _texture_expectations(facts, shader, kind)
        if expected is None:
            continue
        for name, wanted in (("scale", expected.scale), ("bias", expected.bias)):
            value = _vector(shader, name, (1.0, 1.0, 1.0, 1.0) if name == "scale" else (0.0,) * 4)
            if value != tuple(wanted):
                yield (
                    shader.GetPath(),
                    f"inputs:{name} = {value}: this normal map's file needs {tuple(wanted)} to "
                    "decode tangent-space normals to [-1, 1]",
                )


# --------------------------------------------------------------------------------------------
# the rule set


def _fallback_descriptions() -> dict[str, str]:
    """What ``process`` does instead for each geometry warning (usdwear.usd.geometry): a
    warning never stops the bake, so its description must not say the mesh cannot be baked."""
    from usdwear.usd.geometry import CREASE_ANGLE_DEGREES, FALLBACK_UV_SETS

    return {
        "WearTimeSampledPoints": (
            "The points of a wear mesh vary over time (two or more time samples). process "
            "still bakes it at one instant: the points' default value when one is authored, "
            "else their earliest time sample (the finding names the time used), so the wear "
            "fits that pose only. Fix: author a default (rest) value for points in the pose "
            "to wear (process has no time option)."
        ),
        "WearDegenerateTriangles": (
            "Some faces of a wear mesh have fewer than three vertices, or triangles have "
            "(near) zero area in world space. process drops them and bakes the remaining "
            "triangles; the dropped ones cover no texels (they show nothing anyway)."
        ),
        "WearUVSetFallback": (
            "The UV primvar wear:uvSet names is missing on a wear mesh. process uses the "
            "first UV set it finds instead, in this order: the varname of the bound "
            "material's UsdPrimvarReader_float2 shaders, then "
            + ", ".join(FALLBACK_UV_SETS)
            + " (the finding names it); the wear material reads that set, so wear follows "
            "its layout."
        ),
        "WearBadNormals": (
            "Authored normals of a wear mesh are unusable. process computes normals "
            "instead (area-weighted over welded vertices, split at creases sharper than "
            f"{CREASE_ANGLE_DEGREES:g} degrees): for every corner when the normals have the "
            "wrong count, interpolation or element size, only at the corners whose normal is "
            "zero or not finite otherwise."
        ),
    }


def _geometry_description(entry, fallbacks: dict[str, str]) -> str:
    if entry.severity == ERROR:
        return f"A wear mesh cannot be baked as it is: {entry.description}. Fix: {entry.fix}."
    what = fallbacks.get(entry.code) or (
        f"process bakes the wear mesh anyway, with a fallback: {entry.description}."
    )
    return what if " Fix: " in what else f"{what} Fix: {entry.fix}."


def _geometry_rules() -> list[Rule]:
    from usdwear.usd.geometry import GEOMETRY_CODES

    skip = {"WearOccluderSkipped"}  # an occluder-only issue of process, not of a wear mesh
    fallbacks = _fallback_descriptions()
    return [
        Rule(
            entry.code,
            entry.severity,
            _geometry_description(entry, fallbacks),
            _geometry_check(entry.code, entry.severity),
        )
        for entry in GEOMETRY_CODES.values()
        if entry.code not in skip
    ]


def _input_rules() -> list[Rule]:
    return [
        Rule(
            "WearSchemaNotRegistered",
            ERROR,
            "WearAPI is applied in the stage but USD's schema registry does not know it, so "
            "HasAPI says no and every wear setting falls back to nothing. It happens when a "
            "stage was opened before usdwear was imported; set PXR_PLUGINPATH_NAME to the "
            "folder 'usdwear plugin-path' prints.",
            _check_schema_registered,
        ),
        Rule(
            "WearUnknownAPISchema",
            ERROR,
            "A prim's apiSchemas names a Wear* schema usdwear does not define (a typo such as "
            "WearApi, or WearStoryAPI without a story instance). The prim is silently not "
            "worn; apply WearAPI or WearStoryAPI:<story>.",
            _check_unknown_api,
        ),
        Rule(
            "WearParameterOutOfRange",
            ERROR,
            "An authored wear:* setting lies outside the range the schema documents (e.g. "
            "wear:minUsage above 1, a token not in its allowed list, a usageScale above 4), "
            "or two settings contradict each other (wear:minUsage not below wear:maxUsage, a "
            "wear:uvSet with the primvars: prefix). process would stop on it.",
            _check_parameters,
        ),
        Rule(
            "WearDefaultStoryUnknown",
            ERROR,
            "wear:defaultStory names a story that no WearStoryAPI instance at or under the "
            "wear root declares, so the wearStory variant set cannot select it by default.",
            _check_default_story,
        ),
        Rule(
            "WearInvalidStoryName",
            ERROR,
            "A WearStoryAPI instance name cannot be a story: it must be an identifier (no "
            "'/', '..' or spaces: it becomes a variant name and part of texture paths), not "
            "'none', not a WearStoryAPI property name (usageMap, usageScale), not a keyword.",
            _check_story_names,
        ),
        Rule(
            "WearUsageMapMissing",
            ERROR,
            "A usage map (wear:usageMap or wear:story:<story>:usageMap) that a bake would "
            "read does not resolve to a file. Relative asset paths resolve against the layer "
            "that authors them.",
            _check_usage_missing,
        ),
        Rule(
            "WearUsageMapUnreadable",
            ERROR,
            "A usage map file exists but its header cannot be read as an image (corrupt, "
            "truncated or of a format OpenImageIO does not know).",
            _check_usage_unreadable,
        ),
        Rule(
            "WearUsageMapType",
            ERROR,
            "A usage map has a channel layout usdwear cannot reduce to one usage value (not "
            "grey, grey+alpha, RGB or RGBA) or is empty. Any size and 8/16-bit or float pixels "
            "are fine (resampled; alpha ignored).",
            _check_usage_type,
        ),
        Rule(
            "WearUsageMapNotSquare",
            WARNING,
            "A usage map is not square. It is stretched to the square UV space, so painted "
            "strokes come out distorted; paint usage maps square.",
            _check_usage_aspect,
        ),
        Rule(
            "WearUVOverlap",
            WARNING,
            "UV triangles of a wear mesh overlap (checked by rasterising the UV set on a grid "
            f"of {uv_raster.MIN_RESOLUTION}^2 to {uv_raster.DEFAULT_RESOLUTION}^2 texels, finer "
            "for meshes with more triangles): the overlapping "
            "surfaces share texels, so wear painted or baked for one shows on the other and "
            "AO mixes. Lay the islands out without overlap.",
            _check_uv_overlap,
        ),
        Rule(
            "WearBadEdgeTopology",
            WARNING,
            "A wear mesh has edges shared by three or more triangles (non-manifold) or "
            "neighbouring triangles with opposite winding (checked with trimesh after welding "
            "coincident points). Curvature, which places edge wear and keeps dirt off edges, "
            "assumes a consistently wound 2-manifold; fix the topology in the DCC.",
            _check_topology,
        ),
    ]


def _output_rules() -> list[Rule]:
    return [
        Rule(
            "WearOutputMissing",
            ERROR,
            "Output of usdwear process is missing: an overlay without a wearStory variant set "
            "on a wear root, a story without its variant, a wear mesh without its material in "
            "the selected story, or a texture file that does not resolve.",
            _check_output_missing,
        ),
        Rule(
            "WearOutputIncomplete",
            ERROR,
            "Generated output breaks docs/output_contract.md: no 'none' variant or default "
            "selection, a material network missing a shader, connection, clamp wrap mode or "
            "string varname, missing provenance customData, or a wear mesh not bound to its "
            "story material in the allPurpose, 'preview' or 'full' material purpose (a direct "
            "binding in the source wins, e.g. a preview-purpose one over an allPurpose "
            "collection binding).",
            _check_output_incomplete,
        ),
        Rule(
            "WearOutputStale",
            ERROR,
            "Generated output no longer matches its inputs: a material's customData "
            "usdwear.inputsHash differs from usdwear.pipeline.expected_inputs_hash of its mesh "
            "and story (computed with the options it records), or a variant exists for a story "
            "that was removed. The message names what changed where it can tell: the usage map "
            "(modified after the textures, or newly authored), a wear setting (the bake still "
            "matches a cached one), the geometry or a bake setting (no cached bake matches), "
            "or the usdwear version. Re-run usdwear process.",
            _check_output_stale,
        ),
        Rule(
            "WearOutputOverridden",
            WARNING,
            "Generated output was made with process options that override the stage: a "
            "material's customData usdwear.options records a --resolution different from its "
            "mesh's effective wear:resolution, or fewer AO rays (--rays) than the default. Such "
            "output is not stale (it matches the options it was made with) but is not what the "
            "stage asks for, typically a quick one-off run left behind; re-run usdwear process "
            "without the overrides, or author the setting on the stage. A warning, so CI with "
            "--strict catches it.",
            _check_output_overridden,
        ),
        Rule(
            "WearMaterialColorSpace",
            ERROR,
            "A generated UsdUVTexture's sourceColorSpace does not match its file: 8/16-bit "
            "base colour must be 'sRGB', data maps, normals and EXR colour 'raw'. Unset means "
            "'auto', which Storm and Blender read differently.",
            _check_color_space,
        ),
        Rule(
            "WearNormalMapEncoding",
            ERROR,
            "A generated normal map's scale/bias does not decode its file: 8/16-bit PNG "
            "normals need scale (2, 2, 2, 1) and bias (-1, -1, -1, 0), float EXR none.",
            _check_normal_encoding,
        ),
    ]


def all_rules() -> list[Rule]:
    """Every usdwear rule, in report order (inputs, geometry, output)."""
    return [*_input_rules(), *_geometry_rules(), *_output_rules()]


RULES: dict[str, Rule] = {rule.code: rule for rule in all_rules()}
