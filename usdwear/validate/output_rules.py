"""Rules on what ``usdwear process`` wrote (docs/output_contract.md): it is all there, its
material networks and bindings are as the contract says, it still matches its inputs, and it
was not made with options that override the stage.

Every name and key comes from :mod:`usdwear.output.contract` and the expected inputs hash from
:mod:`usdwear.pipeline.provenance`, the definitions ``process`` writes by: validate spells
none of its own. The walk of an overlay's generated materials (:func:`generated_materials`)
is shared with :mod:`usdwear.validate.texture_rules`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator

from pxr import Sdf, Usd, UsdShade

from usdwear.arrays import udim
from usdwear.errors import GeometryError, SettingError, TextureError
from usdwear.output import contract
from usdwear.pipeline import provenance
from usdwear.pipeline.tasks import (
    ProcessOptions,
)
from usdwear.schema import settings as wear_settings
from usdwear.validate import run_inputs
from usdwear.validate.facts import StageFacts, file_samples, material_tiles
from usdwear.validate.findings import ERROR, WARNING, Rule
from usdwear.validate.staleness import aging_cause, stale_cause

log = logging.getLogger(__name__)

_KEY = contract.PROVENANCE_KEY
#: the wiring of the channels a material has only when it needs them (metallic)
_OPTIONAL = (contract.OPTIONAL_WIRING, contract.OPTIONAL_MTLX_WIRING)
#: PreviewSurface input -> (texture shader, its output), as process wires them
_SURFACE_CONNECTIONS = {
    wiring.surface_input: (wiring.shader, wiring.output) for wiring in contract.WIRING.values()
}


# --------------------------------------------------------------------------------------------
# the overlay's prims


def material_path(facts: StageFacts, root: Usd.Prim, story: str, mesh: Usd.Prim) -> Sdf.Path:
    """Where ``process`` puts the wear material of ``mesh`` in ``story``."""
    return Sdf.Path(contract.material_path(str(root.GetPath()), story, facts.mesh_id(root, mesh)))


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


def generated_materials(facts: StageFacts):
    """(root, story, mesh, material) for every wear mesh in the selected story variant."""
    for root, _names, selected in _output_roots(facts):
        if selected not in facts.stories(root):
            continue
        for mesh in facts.meshes(root):
            prim = facts.stage.GetPrimAtPath(material_path(facts, root, selected, mesh))
            if prim and prim.IsA(UsdShade.Material):
                yield root, selected, mesh, UsdShade.Material(prim)


def _provenance(material: UsdShade.Material) -> dict | None:
    """The material's ``customData.usdwear``, or None."""
    data = material.GetPrim().GetCustomDataByKey(_KEY)
    return data if isinstance(data, dict) else None


def _at(time: float | None) -> str:
    return "" if time is None else f" (time sample at {time:g})"


def _recorded_times(data: dict | None) -> list[float]:
    """The time codes a material's ``customData.usdwear.timeSamples`` records, sorted."""
    samples = (data or {}).get(contract.TIME_SAMPLES_KEY)
    return sorted(contract.time_code_of(key) for key in samples) if samples else []


# --------------------------------------------------------------------------------------------
# WearOutputMissing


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
            path = material_path(facts, root, selected, mesh)
            prim = facts.stage.GetPrimAtPath(path)
            if not prim or not prim.IsA(UsdShade.Material):
                yield (
                    mesh.GetPath(),
                    f"{wear_settings.VARIANT_SET}={selected}: no material <{path}>; run "
                    "usdwear process again",
                )
                continue
            wirings = (contract.WIRING, contract.MTLX_WIRING) + _OPTIONAL
            shaders = [w.shader for table in wirings for w in table.values()]
            tiles = material_tiles(prim)
            for name in shaders:
                shader = UsdShade.Shader(facts.stage.GetPrimAtPath(path.AppendChild(name)))
                samples = file_samples(shader)
                if not samples:
                    continue  # an incomplete network, reported as WearOutputIncomplete
                # every time sample's file too (a shot reads them frame by frame), and each
                # one's every tile
                for time, value, files in samples:
                    found = {_tile_of(f) for f in files} if udim.is_tiled(value.path) else None
                    missing = [t for t in tiles if t not in found] if found is not None else []
                    if not files or missing:
                        what = (
                            f"has no file for UDIM tile {', '.join(map(str, missing))} of the "
                            f"tiles the material records ({', '.join(map(str, tiles))})"
                            if missing and files
                            else "does not resolve to a file"
                        )
                        yield (
                            shader.GetPath(),
                            f"inputs:file{_at(time)} = @{value.path}@ {what}; run usdwear "
                            "process again (or move the texture folder with the overlay)",
                        )


# --------------------------------------------------------------------------------------------
# WearOutputIncomplete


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
    data = _provenance(material)
    if not data or not data.get("inputsHash"):
        yield str(path), f"customData {_KEY}.inputsHash is missing"
    surface_name, reader_name = contract.SURFACE_SHADER, contract.TEXCOORD_READER
    surface = material.GetSurfaceOutput()
    connected = _connected_source(surface) if surface else None
    if connected != (surface_name, "surface"):
        yield str(path), f"outputs:surface is not connected to {surface_name}.outputs:surface"
    preview = UsdShade.Shader(stage.GetPrimAtPath(path.AppendChild(surface_name)))
    if not preview or preview.GetIdAttr().Get() != "UsdPreviewSurface":
        yield str(path), f"no UsdPreviewSurface shader named {surface_name}"
    else:
        for name, expected in _SURFACE_CONNECTIONS.items():
            if _connected_source(preview.GetInput(name)) != expected:
                yield (
                    str(preview.GetPath()),
                    f"inputs:{name} is not connected to {expected[0]}.outputs:{expected[1]}",
                )
    reader = UsdShade.Shader(stage.GetPrimAtPath(path.AppendChild(reader_name)))
    if not reader or reader.GetIdAttr().Get() != "UsdPrimvarReader_float2":
        yield str(path), f"no UsdPrimvarReader_float2 shader named {reader_name}"
    else:
        varname = reader.GetInput("varname")
        if not varname or varname.GetTypeName() != Sdf.ValueTypeNames.String:
            yield str(reader.GetPath()), "inputs:varname must be a string holding the UV set"
    for wiring in contract.WIRING.values():
        name = wiring.shader
        texture = UsdShade.Shader(stage.GetPrimAtPath(path.AppendChild(name)))
        if not texture or texture.GetIdAttr().Get() != "UsdUVTexture":
            yield str(path), f"no UsdUVTexture shader named {name}"
            continue
        if texture.GetInput("file").Get() is None:
            yield str(texture.GetPath()), "inputs:file is not authored"
        times = list(texture.GetInput("file").GetAttr().GetTimeSamples())
        if times != _recorded_times(data):
            yield (
                str(texture.GetPath()),
                f"inputs:file has time samples at {_times(times)} but customData "
                f"{_KEY}.{contract.TIME_SAMPLES_KEY} records {_times(_recorded_times(data))}",
            )
        for wrap in ("wrapS", "wrapT"):
            value = texture.GetInput(wrap).Get() if texture.GetInput(wrap) else None
            if value != contract.WRAP:
                yield (
                    str(texture.GetPath()),
                    f"inputs:{wrap} = {value!r}: must be {contract.WRAP!r}",
                )
        if _connected_source(texture.GetInput("st")) != (reader_name, "result"):
            yield str(texture.GetPath()), f"inputs:st is not connected to {reader_name}.result"
        fallback = texture.GetInput("fallback")
        value = _rounded(fallback.Get()) if fallback else None
        if value != _rounded(wiring.fallback):
            yield (
                str(texture.GetPath()),
                f"inputs:fallback = {value}: must be {wiring.fallback} (what the channel means "
                "where its file is missing)",
            )
    if _connected_source(material.GetSurfaceOutput(contract.MTLX_CONTEXT)) is not None:
        varname = (
            reader.GetInput("varname").Get() if reader and reader.GetInput("varname") else None
        )
        yield from _mtlx_network_problems(material, varname)


def _times(times) -> str:
    return "[" + ", ".join(f"{t:g}" for t in times) + "]" if times else "none"


def _rounded(value) -> tuple | None:
    return tuple(round(float(v), 6) for v in value) if value is not None else None


def _mtlx_shader(material: UsdShade.Material, node: contract.MtlxNode):
    """(the shader of ``node`` in ``material``, or None; problem if it is missing or wrong)."""
    shader = UsdShade.Shader(material.GetPrim().GetStage().GetPrimAtPath(
        material.GetPath().AppendChild(node.shader)
    ))  # fmt: skip
    if not shader or shader.GetIdAttr().Get() != node.node_id:
        return None, (str(material.GetPath()), f"no {node.node_id} shader named {node.shader}")
    return shader, None


def _mtlx_network_problems(material: UsdShade.Material, varname) -> Iterator[tuple[str, str]]:
    """(site, problem) of a MaterialX context that breaks the output contract (its files are
    compared with the preview's by WearOutputContextsDiffer)."""
    out = contract.MTLX_OUTPUT
    surface, problem = _mtlx_shader(material, contract.MTLX_SURFACE)
    if problem:
        yield problem
    elif _connected_source(material.GetSurfaceOutput(contract.MTLX_CONTEXT)) != (
        contract.MTLX_SURFACE.shader,
        out,
    ):
        yield (
            str(material.GetPath()),
            f"outputs:{contract.MTLX_CONTEXT}:surface is not connected to "
            f"{contract.MTLX_SURFACE.shader}.outputs:{out}",
        )
    reader, problem = _mtlx_shader(material, contract.MTLX_TEXCOORD_READER)
    if problem:
        yield problem
    else:
        geomprop = reader.GetInput(contract.MTLX_TEXCOORD_INPUT)
        value = geomprop.Get() if geomprop else None
        if value != varname:
            yield (
                str(reader.GetPath()),
                f"inputs:{contract.MTLX_TEXCOORD_INPUT} = {value!r}: must name the UV set the "
                f"UsdPreviewSurface context reads ({varname!r})",
            )
    for channel, wiring in contract.MTLX_WIRING.items():
        image, problem = _mtlx_shader(material, contract.MtlxNode(wiring.shader, wiring.node_id))
        if problem:
            yield problem
            continue
        source = (wiring.shader, out)
        if channel == "normal":
            normal_map, problem = _mtlx_shader(material, contract.MTLX_NORMAL_MAP)
            if problem:
                yield problem
            elif _connected_source(normal_map.GetInput(contract.MTLX_NORMAL_MAP_INPUT)) != source:
                yield (
                    str(normal_map.GetPath()),
                    f"inputs:{contract.MTLX_NORMAL_MAP_INPUT} is not connected to "
                    f"{wiring.shader}.outputs:{out}",
                )
            source = (contract.MTLX_NORMAL_MAP.shader, out)
        if surface and _connected_source(surface.GetInput(wiring.surface_input)) != source:
            yield (
                str(surface.GetPath()),
                f"inputs:{wiring.surface_input} is not connected to {source[0]}.outputs:{out}",
            )
        texcoord = image.GetInput(contract.MTLX_IMAGE_TEXCOORD)
        if _connected_source(texcoord) != (contract.MTLX_TEXCOORD_READER.shader, out):
            yield (
                str(image.GetPath()),
                f"inputs:{contract.MTLX_IMAGE_TEXCOORD} is not connected to "
                f"{contract.MTLX_TEXCOORD_READER.shader}.outputs:{out}",
            )
        for address in contract.MTLX_ADDRESS_INPUTS:
            value = image.GetInput(address).Get() if image.GetInput(address) else None
            if value != contract.MTLX_ADDRESS_MODE:
                yield (
                    str(image.GetPath()),
                    f"inputs:{address} = {value!r}: must be {contract.MTLX_ADDRESS_MODE!r}",
                )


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
    for _root, story, mesh, material in generated_materials(facts):
        for site, problem in _network_problems(material):
            yield site, f"{problem}; run usdwear process again"
        binding = UsdShade.MaterialBindingAPI(mesh)
        # the wear material must win in every purpose a renderer may resolve (a direct preview-
        # or full-purpose binding in the source beats an allPurpose collection binding)
        for purpose in contract.MATERIAL_PURPOSES:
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


# --------------------------------------------------------------------------------------------
# WearOutputContextsDiffer

#: how far upstream of a surface input a file is looked for (image <- normal map <- ...)
_MAX_UPSTREAM = 4


def _context_surface(material: UsdShade.Material, context: str) -> UsdShade.Shader | None:
    """The shader the material's ``outputs[:<context>]:surface`` is connected to, or None."""
    output = material.GetSurfaceOutput(context)
    if not output or not output.HasConnectedSource():
        return None
    sources, _ = output.GetConnectedSources()
    return UsdShade.Shader(sources[0].source.GetPrim()) if sources else None


def _file_feeding(
    shader_input: UsdShade.Input,
    time=Usd.TimeCode.Default(),  # noqa: B008
) -> tuple[str, Sdf.AssetPath] | None:
    """(shader path, ``inputs:file`` value at ``time``) of the first shader upstream of an
    input that reads a file, following connections as a renderer does (through a normal map
    node), or None."""
    current = shader_input
    for _ in range(_MAX_UPSTREAM):
        sources, _ = current.GetConnectedSources() if current else ([], [])
        if not sources:
            return None
        shader = UsdShade.Shader(sources[0].source.GetPrim())
        file_input = shader.GetInput("file")
        if file_input and file_input.Get(time) is not None:
            return str(shader.GetPath()), file_input.Get(time)
        upstream = [i for i in shader.GetInputs() if i.HasConnectedSource()]
        if len(upstream) != 1:
            return None
        current = upstream[0]
    return None


def _file_key(value: Sdf.AssetPath) -> str:
    """What two contexts must agree on: the resolved file (the authored path if unresolved,
    as a ``<UDIM>`` path always is: both contexts name the same tiles by the same path)."""
    return os.path.normpath(value.resolvedPath) if value.resolvedPath else f"@{value.path}@"


def _tile_of(path: str) -> int:
    """The tile number of a tile file usdwear wrote (``<name>.<channel>.1001.png``)."""
    return int(path.rsplit(".", 2)[-2])


def _context_files(
    surface: UsdShade.Shader,
    time=Usd.TimeCode.Default(),  # noqa: B008
) -> dict[str, tuple[str, Sdf.AssetPath]]:
    """surface input name -> (shader path, file at ``time``) for every input of ``surface``
    fed by a file."""
    files = {}
    for shader_input in surface.GetInputs():
        found = _file_feeding(shader_input, time)
        if found is not None:
            files[shader_input.GetBaseName()] = found
    return files


def _contexts_problems(material: UsdShade.Material) -> Iterator[tuple[str, str]]:
    mtlx_output = f"outputs:{contract.MTLX_CONTEXT}:surface"
    preview = _context_surface(material, "")
    mtlx = _context_surface(material, contract.MTLX_CONTEXT)
    for surface, output, other in ((preview, "outputs:surface", mtlx_output),
                                   (mtlx, mtlx_output, "outputs:surface")):  # fmt: skip
        if surface is None:
            yield (
                str(material.GetPath()),
                f"{output} is not connected to a surface shader: renderers that read it do not "
                f"see the wear textures {other} reads; run usdwear process again",
            )
    if preview is None or mtlx is None:
        return
    # an aging story: the two contexts must read the same file at every time sample too
    times = [Usd.TimeCode.Default(), *map(Usd.TimeCode, _recorded_times(_provenance(material)))]
    for time in times:
        yield from _contexts_files_differ(preview, mtlx, time)


def _contexts_files_differ(preview: UsdShade.Shader, mtlx: UsdShade.Shader, time):
    at = "" if time.IsDefault() else f" at time {time.GetValue():g}"
    preview_files, mtlx_files = _context_files(preview, time), _context_files(mtlx, time)
    wired = set()
    preview_wiring = contract.ALL_WIRING
    for channel, wiring in contract.ALL_MTLX_WIRING.items():
        want = preview_files.get(preview_wiring[channel].surface_input)
        have = mtlx_files.get(wiring.surface_input)
        wired.add(wiring.surface_input)
        if want is None:
            continue  # an incomplete preview network, reported as WearOutputIncomplete
        if have is None:
            yield (
                str(mtlx.GetPath()),
                f"{channel}: inputs:{wiring.surface_input} reads no file{at}, the "
                f"UsdPreviewSurface context reads @{want[1].path}@ ({want[0]}); run usdwear "
                "process again",
            )
        elif _file_key(have[1]) != _file_key(want[1]):
            yield (
                have[0],
                f"{channel}: the MaterialX context reads @{have[1].path}@{at} but the "
                f"UsdPreviewSurface context reads @{want[1].path}@ ({want[0]}): renderers "
                "would show different wear; run usdwear process again",
            )
    read_by_preview = {_file_key(value) for _site, value in preview_files.values()}
    for name, (site, value) in sorted(mtlx_files.items()):
        if name not in wired and _file_key(value) not in read_by_preview:
            yield (
                site,
                f"inputs:{name} of the MaterialX surface reads @{value.path}@{at}, a file the "
                "UsdPreviewSurface context does not read; run usdwear process again",
            )


def _check_contexts_differ(facts: StageFacts):
    for _root, _story, _mesh, material in generated_materials(facts):
        yield from _contexts_problems(material)


# --------------------------------------------------------------------------------------------
# WearOutputStale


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
    for _root, story, mesh, material in generated_materials(facts):
        data = _provenance(material)
        recorded = data.get("inputsHash") if data else None
        if not recorded:
            continue  # WearOutputIncomplete
        try:
            options = provenance.recorded_options(data)
            scene = run_inputs.scene(facts)
            current = run_inputs.current_inputs(facts, mesh, story, options)
        except (SettingError, GeometryError, TextureError, OSError) as error:
            log.debug("<%s> inputs hash not computable: %s", mesh.GetPath(), error)
            continue  # the input rules report why
        moved = aging_cause(data, current, story)
        if moved is not None:  # the story ages now, no more, or at other times
            yield (
                material.GetPath(),
                f"<{mesh.GetPath()}> in story {story!r}: {moved.detail}; run usdwear process again",
            )
            continue
        if provenance.record_digest(current.record) != recorded:
            cause = stale_cause(mesh, story, material, data, options, scene, current=current)
            yield (
                material.GetPath(),
                f"<{mesh.GetPath()}> in story {story!r} no longer has the inputs its textures "
                f"were made from (customData {_KEY}.inputsHash "
                f"{recorded[: contract.HASH_CHARS]}...): "
                f"{cause.detail}; run usdwear process again",
            )
        yield from _stale_samples(mesh, story, material, data, options, scene, current)


def _stale_samples(mesh, story: str, material, data: dict, options, scene, current):
    """WearOutputStale of each time sample of an aging story whose inputs moved (a sample of
    the default time's texture set is judged with the default)."""
    for key, sample in sorted((data.get(contract.TIME_SAMPLES_KEY) or {}).items()):
        recorded = sample.get("inputsHash") if isinstance(sample, dict) else None
        if not recorded or recorded == data.get("inputsHash"):
            continue
        time = contract.time_code_of(key)
        at = provenance.inputs_at(current, story, time, options)
        if provenance.record_digest(at.record) == recorded:
            continue
        cause = stale_cause(mesh, story, material, {**data, **sample}, options, scene, current=at)
        yield (
            material.GetPath(),
            f"<{mesh.GetPath()}> in story {story!r} at time {time:g} no longer has the inputs "
            f"that time sample's textures were made from (customData {_KEY}."
            f"{contract.TIME_SAMPLES_KEY}[{key!r}].inputsHash {recorded[: contract.HASH_CHARS]}"
            f"...): {cause.detail}; run usdwear process again",
        )


# --------------------------------------------------------------------------------------------
# WearOutputOverridden


def _check_output_overridden(facts: StageFacts):
    default_rays = ProcessOptions.ao_rays
    for _root, story, mesh, material in generated_materials(facts):
        data = _provenance(material)
        if not data or not isinstance(data.get("options"), dict):
            continue  # made before options were recorded: nothing to compare
        used = provenance.recorded_options(data)
        resolution = int(used.resolution or 0)
        wanted = None
        if resolution:
            natural = run_inputs.natural_resolution(facts, mesh, story, used)
            if natural is not None:
                wanted, source = natural
        if resolution and wanted is not None and resolution != wanted:
            yield (
                material.GetPath(),
                f"customData {_KEY}.options.resolution = {resolution} but <{mesh.GetPath()}> "
                f"gets {wanted} from {source}: made with a one-off process --resolution "
                f"{resolution}; run usdwear process again without it (or author "
                f"wear:resolution = {resolution})",
            )
        if used.ao_rays < default_rays:
            yield (
                material.GetPath(),
                f"customData {_KEY}.options.aoRays = {used.ao_rays}: fewer AO rays than "
                f"process's default {default_rays} (a quick --rays run, noisy occlusion); run "
                "usdwear process again without --rays",
            )


#: in report order
RULES = [
    Rule(
        "WearOutputMissing",
        ERROR,
        "Output of usdwear process is missing: an overlay without a wearStory variant set "
        "on a wear root, a story without its variant, a wear mesh without its material in "
        "the selected story, or a texture file (of either render context) that does not "
        "resolve.",
        _check_output_missing,
    ),
    Rule(
        "WearOutputIncomplete",
        ERROR,
        "Generated output breaks docs/output_contract.md: no 'none' variant or default "
        "selection, a material network (UsdPreviewSurface or MaterialX) missing a shader, "
        "node id, connection, clamp wrap mode, fallback or UV set name, missing provenance "
        "customData, or a wear mesh not bound to its "
        "story material in the allPurpose, 'preview' or 'full' material purpose (a direct "
        "binding in the source wins, e.g. a preview-purpose one over an allPurpose "
        "collection binding).",
        _check_output_incomplete,
    ),
    Rule(
        "WearOutputContextsDiffer",
        ERROR,
        "A generated material's two render contexts do not read the same textures: "
        "outputs:surface (UsdPreviewSurface, what Storm and Blender's importer read) and "
        "outputs:mtlx:surface (MaterialX OpenPBR, what MaterialX renderers read) must both be "
        "connected, and base colour, roughness and normal must come from the same resolved "
        "file in each (following connections, through the normal map node). Occlusion is read "
        "by the UsdPreviewSurface context only. Otherwise a preview and a final render show "
        "different wear.",
        _check_contexts_differ,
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
        "the look's numbers, or usdwear's derivation code or version. Re-run usdwear process.",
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
]
