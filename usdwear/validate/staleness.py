"""Why a generated material is stale: what changed since ``usdwear process`` made it.

A material records only the sha256 ``inputsHash`` of its inputs (``usdwear.pipeline.inputs_hash``:
pipeline version, bake key, wear settings, usage scale, usage map bytes, ``primvars:wear:usage``,
texture format, resolution) and the options it was made with, so the cause of a mismatch is
named from what can be checked now, in this order:

1. the recorded ``inputsRecord`` (the JSON of the record the hash was taken of,
   ``usdwear.pipeline.inputs_record``; overlays written before it was recorded lack it):
   compared entry by entry, so the changed setting is named with its old and new value;
2. the usage map the story reads: modified after the textures were written (file times), or
   authored since (the recorded hash is that of the current inputs without a usage map);
3. the bake: when the overlay's bake cache holds an entry for the current bake key, the
   geometry and bake settings are those of an earlier run, so a wear setting changed; when the
   cache has entries but none for this key, the geometry (the mesh, a neighbour within AO reach)
   or a bake setting changed;
4. the usdwear version that wrote the material, when it is not this one.

Otherwise the cause is ``unknown``. Each cause has a stable :attr:`StaleCause.code`.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from pxr import Usd, UsdShade

from usdwear.schema import settings as wear_settings

#: cause codes, in the order they are looked for
USAGE_MAP, USAGE_PRIMVAR, SETTINGS, GEOMETRY, PIPELINE, UNKNOWN = (
    "usage_map",
    "usage_primvar",
    "settings",
    "geometry",
    "pipeline",
    "unknown",
)
#: key of the (optional) recorded inputs record in the material's ``customData.usdwear``
RECORD_KEY = "inputsRecord"  # = usdwear.pipeline.INPUTS_RECORD_KEY
#: texture shaders whose files tell when the material's textures were written
_TEXTURE_SHADERS = ("BaseColor", "Roughness", "Normal", "Occlusion")
#: settings that change the bake (the rest change only the derivation from it)
_BAKE_FIELDS = ("resolution", "ao_distance", "seed", "bake_alone")


@dataclass(frozen=True)
class StaleCause:
    """What changed: a stable ``code`` (one of the constants above) and a one-line ``detail``."""

    code: str
    detail: str


@dataclass
class _Inputs:
    """The current inputs of one (mesh, story), as ``process`` would hash them."""

    record: dict
    digest: str
    usage_attribute: str
    usage_authored: str | None
    usage_path: str | None
    bake_key: str


def inputs_record(mesh: Usd.Prim, story: str, options, scene: list) -> _Inputs:
    """The record ``usdwear.pipeline.inputs_hash`` hashes (``pipeline.current_inputs``), for
    the current stage.

    Plus ``mesh_bake``: the bake key of the mesh alone (no occluders), which is not hashed but
    tells the mesh's own geometry from its neighbours' (``process`` records it too).
    """
    from usdwear import pipeline

    current = pipeline.current_inputs(mesh, story, options=options, scene=scene)
    chosen = current.task.stories[story]
    return _Inputs(
        dict(current.record, mesh_bake=current.mesh_bake_key),
        pipeline.record_digest(current.record),
        _usage_attribute(mesh, story),
        chosen.usage_map_authored,
        chosen.usage_map,
        current.bake_key,
    )


def _digest(record: dict) -> str:
    from usdwear.pipeline import record_digest

    return record_digest(record)


def _usage_attribute(prim: Usd.Prim, story: str) -> str:
    name = wear_settings.story_attribute(story, "usageMap")
    while prim and not prim.IsPseudoRoot():
        attr = prim.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            return name
        prim = prim.GetParent()
    return "wear:usageMap"


def _written_ns(material: UsdShade.Material) -> int | None:
    """When the material's textures were written (the oldest file), in ns; None if unknown."""
    times = []
    for name in _TEXTURE_SHADERS:
        shader = UsdShade.Shader(material.GetPrim().GetChild(name))
        value = shader.GetInput("file").Get() if shader and shader.GetInput("file") else None
        if value is None or not value.resolvedPath:
            continue
        try:
            times.append(os.stat(value.resolvedPath).st_mtime_ns)
        except OSError:
            continue
    return min(times) if times else None


def _show_time(ns: int) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(ns / 1e9))


def _attribute_of(field: str) -> str:
    spec = wear_settings.SPECS_BY_FIELD.get(field)
    return spec.attribute if spec else field


def _from_record(recorded: dict, current: dict, story: str) -> StaleCause | None:
    """The cause from a recorded inputs record, entry by entry; None if nothing differs."""
    found: list[tuple[str, str]] = []
    if recorded.get("usage_map") != current["usage_map"]:
        if recorded.get("usage_map") == "none":
            found.append((USAGE_MAP, "a usage map was authored since (none then)"))
        elif current["usage_map"] == "none":
            found.append((USAGE_MAP, "the story no longer reads a usage map"))
        else:
            found.append((USAGE_MAP, "the usage map's content changed"))
    if recorded.get("corner_usage") != current["corner_usage"]:
        found.append((USAGE_PRIMVAR, f"{wear_settings.USAGE_PRIMVAR} primvar values changed"))
    old_settings = recorded.get("settings") or {}
    changed = sorted(
        k for k in set(old_settings) | set(current["settings"])
        if json.dumps(old_settings.get(k), default=str)
        != json.dumps(current["settings"].get(k), default=str)
    )  # fmt: skip
    for name in changed:
        found.append(
            (
                SETTINGS,
                f"{_attribute_of(name)} {_value(old_settings.get(name))} -> "
                f"{_value(current['settings'].get(name))}",
            )
        )
    if recorded.get("usage_scale") != current["usage_scale"]:
        attribute = wear_settings.story_attribute(story, "usageScale")
        found.append(
            (
                SETTINGS,
                f"{attribute} {_value(recorded.get('usage_scale'))} -> "
                f"{_value(current['usage_scale'])}",
            )
        )
    bake_settings_changed = any(name in _BAKE_FIELDS for name in changed)
    if recorded.get("bake") != current["bake"] and not bake_settings_changed:
        if recorded.get("mesh_bake") == current["mesh_bake"]:
            found.append((GEOMETRY, "a neighbouring mesh within AO reach (an occluder) changed"))
        else:
            found.append((GEOMETRY, "the mesh's geometry (points, topology, UVs, normals or "
                                    "transform) changed"))  # fmt: skip
    if recorded.get("pipeline") != current["pipeline"]:
        found.append(
            (
                PIPELINE,
                f"usdwear's derivation changed (pipeline version {recorded.get('pipeline')} -> "
                f"{current['pipeline']})",
            )
        )
    if not found:
        return None
    return StaleCause(found[0][0], "; ".join(detail for _, detail in found))


def _value(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_value(v) for v in value) + ")"
    return repr(value) if isinstance(value, str) else str(value)


def _bake_cached(stage: Usd.Stage, key: str) -> bool | None:
    """Whether the overlay's bake cache has an entry for ``key``; None: no cache to ask."""
    from usdwear.pipeline import ProcessOptions, cache_directory

    overlay = stage.GetRootLayer().realPath
    if not overlay:
        return None
    folder = cache_directory(ProcessOptions(), Path(overlay))
    if not folder.is_dir():
        return None
    from usdwear.cache.bake import BakeCache

    entry = BakeCache(folder).path_for(key)  # the folder exists: nothing is created
    if entry.is_file():
        return True
    suffix = entry.name[len(key) :]
    has_entries = any(
        p.name.endswith(suffix) for p in folder.iterdir() if not p.name.startswith(".")
    )
    return False if has_entries else None


def stale_cause(
    mesh: Usd.Prim,
    story: str,
    material: UsdShade.Material,
    data: dict,
    options,
    scene: list,
) -> StaleCause:
    """What changed since ``process`` made ``material`` (whose recorded hash no longer
    matches ``expected_inputs_hash(mesh, story, options=options)``). Never raises for content
    problems; ``unknown`` when nothing can be told."""
    import usdwear

    recorded_hash = data.get("inputsHash")
    try:
        current = inputs_record(mesh, story, options, scene)
    except Exception:  # the input rules report unreadable inputs; name no cause from them
        current = None
    usable = current is not None
    if usable:
        text = data.get(RECORD_KEY)
        try:
            recorded = json.loads(text) if isinstance(text, str) else None
        except ValueError:
            recorded = None
        if isinstance(recorded, dict):
            found = _from_record(recorded, current.record, story)
            if found is not None:
                return found
    written = _written_ns(material)
    usage = current.usage_path if current else None
    if usage and written is not None and os.path.isfile(usage):
        modified = os.stat(usage).st_mtime_ns
        if modified > written:
            return StaleCause(
                USAGE_MAP,
                f"the usage map {current.usage_attribute} = @{current.usage_authored}@ was "
                f"modified ({_show_time(modified)}) after process wrote the textures "
                f"({_show_time(written)})",
            )
    if usable and usage:
        without = dict(current.record, usage_map="none")
        without.pop("mesh_bake", None)
        if _digest(without) == recorded_hash:
            return StaleCause(
                USAGE_MAP,
                f"{current.usage_attribute} = @{current.usage_authored}@ was authored after "
                "process ran (the story read no usage map then)",
            )
    if usable:
        cached = _bake_cached(mesh.GetStage(), current.bake_key)
        if cached is True:
            return StaleCause(
                SETTINGS,
                "the bake inputs match a cached bake and the usage map is older than the "
                "textures, so most likely a wear setting changed (wear:underMaterial, "
                "paintColor, minUsage, maxUsage, stairs, patternScale, uvSet, "
                f"wear:story:{story}:usageScale) or the {wear_settings.USAGE_PRIMVAR} primvar",
            )
        if cached is False:
            return StaleCause(
                GEOMETRY,
                "no cached bake matches the current bake inputs: the mesh's geometry, a "
                "neighbouring mesh within AO reach or a bake setting (wear:resolution, "
                "aoDistance, seed, bakeAlone) changed",
            )
    version = data.get("version")
    if version and version != usdwear.__version__:
        return StaleCause(
            PIPELINE,
            f"the material was written by usdwear {version}, this is {usdwear.__version__} "
            "(its derivation may differ)",
        )
    return StaleCause(
        UNKNOWN,
        "the usage map is older than the textures, so a wear setting or the geometry changed "
        "(the overlay records too little to tell which)",
    )
