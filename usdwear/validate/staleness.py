"""Why a generated material is stale: what changed since ``usdwear process`` made it.

A material records the sha256 ``inputsHash`` of its inputs
(:func:`usdwear.pipeline.provenance.inputs_record`: the digest of usdwear's derivation code,
the digest of the look's numbers, bake key, wear settings, usage scale, usage map bytes,
``primvars:wear:usage``, texture format, resolution) and the options it was made with, so the
cause of a mismatch is named from what can be checked now, in this order:

1. the recorded inputs record (``contract.INPUTS_RECORD_KEY``: the JSON of the record the hash
   was taken of; overlays written before it was recorded lack it): compared entry by entry, so
   the changed setting is named with its old and new value, a changed ``look`` digest as the
   look's numbers (:data:`LOOK`) and a changed ``code`` digest as usdwear's derivation code
   (:data:`PIPELINE`; a record from before the code was digested holds a hand-bumped
   ``pipeline`` version instead);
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

from usdwear.cache.bake import BakeCache
from usdwear.files import assets
from usdwear.output import contract
from usdwear.pipeline import provenance
from usdwear.pipeline.tasks import ProcessOptions, cache_directory
from usdwear.schema import settings as wear_settings
from usdwear.validate.facts import file_input_files
from usdwear.version import __version__

#: cause codes, in the order they are looked for
USAGE_MAP, USAGE_PRIMVAR, SETTINGS, GEOMETRY, LOOK, PIPELINE, UNKNOWN = (
    "usage_map",
    "usage_primvar",
    "settings",
    "geometry",
    "look",
    "pipeline",
    "unknown",
)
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


def _inputs(mesh: Usd.Prim, story: str, current: provenance.CurrentInputs) -> _Inputs:
    """The record ``process`` hashes (:func:`provenance.current_inputs`) for the stage now.

    Plus ``mesh_bake``: the bake key of the mesh alone (no occluders), which is not hashed but
    tells the mesh's own geometry from its neighbours' (``process`` records it too).
    """
    chosen = current.task.stories[story]
    return _Inputs(
        dict(current.record, mesh_bake=current.mesh_bake_key),
        provenance.record_digest(current.record),
        chosen.usage_map_attribute,
        chosen.usage_map_authored,
        chosen.usage_map,
        current.bake_key,
    )


def _written_ns(material: UsdShade.Material) -> int | None:
    """When the material's textures were written (the oldest file), in ns; None if unknown."""
    times = []
    for wiring in contract.WIRING.values():
        shader = UsdShade.Shader(material.GetPrim().GetChild(wiring.shader))
        for path in file_input_files(shader)[1]:  # every tile's file of a <UDIM> path
            try:
                times.append(os.stat(path).st_mtime_ns)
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
    bake_code_changed = recorded.get("bake_code") != current.get("bake_code")
    if bake_code_changed and "code" in recorded:
        found.append(
            (
                PIPELINE,
                "usdwear's bake code changed (bake code digest "
                f"{_short(recorded.get('bake_code'))} -> {_short(current.get('bake_code'))})",
            )
        )
    if recorded.get("bake") != current["bake"] and not (bake_settings_changed or bake_code_changed):
        if recorded.get("mesh_bake") == current["mesh_bake"]:
            found.append((GEOMETRY, "a neighbouring mesh within AO reach (an occluder) changed"))
        else:
            found.append((GEOMETRY, "the mesh's geometry (points, topology, UVs, normals or "
                                    "transform) changed"))  # fmt: skip
    if "look" in recorded and recorded["look"] != current["look"]:
        found.append(
            (
                LOOK,
                f"the look's numbers changed (look digest {_short(recorded['look'])} -> "
                f"{_short(current['look'])})",
            )
        )
    if "code" not in recorded:
        # a record of a usdwear that versioned its derivation by hand
        found.append(
            (
                PIPELINE,
                f"usdwear's derivation changed (pipeline version {recorded.get('pipeline')} -> "
                f"code digest {_short(current['code'])})",
            )
        )
    elif recorded["code"] != current["code"]:
        found.append(
            (
                PIPELINE,
                f"usdwear's derivation code changed (code digest {_short(recorded['code'])} -> "
                f"{_short(current['code'])})",
            )
        )
    if not found:
        return None
    return StaleCause(found[0][0], "; ".join(detail for _, detail in found))


def _short(digest) -> str:
    return str(digest)[: contract.HASH_CHARS]


def _value(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_value(v) for v in value) + ")"
    return repr(value) if isinstance(value, str) else str(value)


def _times(times) -> str:
    return ", ".join(f"{t:g}" for t in times)


def aging_cause(data: dict, current: provenance.CurrentInputs, story: str) -> StaleCause | None:
    """The cause when the story's ``usageScale`` time samples are not at the time codes the
    material records (``customData.usdwear.timeSamples``): the story ages now, no longer
    ages, or its samples moved. None when the time codes agree (each sample's inputs are then
    judged by its own hash)."""
    recorded = sorted(
        contract.time_code_of(key) for key in data.get(contract.TIME_SAMPLES_KEY) or {}
    )
    now = [time for time, _ in current.task.usage_scale_samples.get(story, ())]
    if recorded == now:
        return None
    attribute = wear_settings.story_attribute(story, "usageScale")
    if not recorded:
        detail = f"{attribute} is time-sampled now (at {_times(now)}); the material was made "
        detail += "from one value"
    elif not now:
        detail = f"{attribute} is no longer time-sampled; the material has texture sets for "
        detail += f"time samples at {_times(recorded)}"
    else:
        detail = f"{attribute}'s time samples moved: the material has texture sets for "
        detail += f"{_times(recorded)}, the stage samples it at {_times(now)}"
    return StaleCause(SETTINGS, detail)


def _bake_cached(stage: Usd.Stage, key: str) -> bool | None:
    """Whether the overlay's bake cache has an entry for ``key``; None: no cache to ask."""
    overlay = stage.GetRootLayer().realPath
    if not overlay:
        return None
    folder = cache_directory(ProcessOptions(), Path(overlay))
    if not folder.is_dir():
        return None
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
    options: ProcessOptions,
    scene: list,
    *,
    current: provenance.CurrentInputs | None = None,
) -> StaleCause:
    """What changed since ``process`` made ``material`` (whose recorded hash no longer
    matches ``expected_inputs_hash(mesh, story, options=options)``). ``current``: the
    :func:`provenance.current_inputs` of ``mesh`` in ``story`` with ``options`` when the
    caller has them (else computed here). Never raises for content problems; ``unknown`` when
    nothing can be told."""
    recorded_hash = data.get("inputsHash")
    try:
        if current is None:
            current = provenance.current_inputs(mesh, story, options=options, scene=scene)
        inputs = _inputs(mesh, story, current)
    except Exception:  # the input rules report unreadable inputs; name no cause from them
        inputs = None
    usable = inputs is not None
    if usable:
        text = data.get(contract.INPUTS_RECORD_KEY)
        try:
            recorded = json.loads(text) if isinstance(text, str) else None
        except ValueError:
            recorded = None
        if isinstance(recorded, dict):
            found = _from_record(recorded, inputs.record, story)
            if found is not None:
                return found
    written = _written_ns(material)
    usage = inputs.usage_path if inputs else None
    seen = assets.fingerprint(usage) if usage else None  # the package of a packaged map
    if seen is not None and written is not None:
        modified = seen[0]
        if modified > written:
            return StaleCause(
                USAGE_MAP,
                f"the usage map {inputs.usage_attribute} = @{inputs.usage_authored}@ was "
                f"modified ({_show_time(modified)}) after process wrote the textures "
                f"({_show_time(written)})",
            )
    if usable and usage:
        without = dict(inputs.record, usage_map="none")
        without.pop("mesh_bake", None)
        if provenance.record_digest(without) == recorded_hash:
            return StaleCause(
                USAGE_MAP,
                f"{inputs.usage_attribute} = @{inputs.usage_authored}@ was authored after "
                "process ran (the story read no usage map then)",
            )
    if usable:
        cached = _bake_cached(mesh.GetStage(), inputs.bake_key)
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
    if version and version != __version__:
        return StaleCause(
            PIPELINE,
            f"the material was written by usdwear {version}, this is {__version__} "
            "(its derivation may differ)",
        )
    return StaleCause(
        UNKNOWN,
        "the usage map is older than the textures, so a wear setting or the geometry changed "
        "(the overlay records too little to tell which)",
    )
