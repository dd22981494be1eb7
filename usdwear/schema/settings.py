"""Typed access to the WearAPI / WearStoryAPI settings of a prim.

Every ``wear:*`` attribute resolves *nearest ancestor-or-self wins*: the value authored on the
prim itself, else on its nearest ancestor (up to the wear root) that authors it, else the
schema fallback. So defaults go on the wear root and one mesh overrides a single value.

Reading raw ``apiSchemas`` metadata (not ``HasAPI``) keeps this working even where the plugin
is missing (USD_NOTES: ``HasAPI`` then silently says no).
"""

from __future__ import annotations

import functools
import keyword
import os
import re
from dataclasses import dataclass, fields
from pathlib import Path

from pxr import Sdf, Usd, UsdGeom

from usdwear.errors import SettingError, StoryNameError
from usdwear.schema import WEAR_API, WEAR_STORY_API
from usdwear.schema.applied import (  # noqa: F401  (applied_schemas: re-exported)
    applied_schemas,
    has_wear_api,
    settings_chain,
    story_instances,
)
from usdwear.schema.asset_paths import asset_file
from usdwear.schema.value_kinds import kind_problem, show_authored

#: variant of the wearStory set that shows the asset exactly as authored
NONE_STORY = "none"
#: the story used when a wear root declares none
IMPLICIT_STORY = "default"
#: name of the variant set usdwear authors on every wear root
VARIANT_SET = "wearStory"
#: primvar a mesh without a usage map may carry (painted as vertex colour in a DCC)
USAGE_PRIMVAR = "primvars:wear:usage"

UNDER_MATERIALS = ("cement", "wood", "bound")
#: wear:finish: usdwear's paint coat, or the prim's own bound material
FINISHES = ("paint", "bound")
GRAIN_AXES = ("auto", "x", "y", "z")
#: look presets shipped in usdwear/presets/<name>.toml ("" = none)
PRESET_DIR = Path(__file__).resolve().parents[1] / "presets"
LOOK_PRESETS = ("", *sorted(p.stem for p in PRESET_DIR.glob("*.toml")))
#: story instance names that collide with WearStoryAPI property base names (USD_NOTES)
_STORY_PROPERTY_NAMES = ("usageMap", "usageScale", "walkersPerDay")
_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: keep story names usable as file and variant names on every file system
MAX_STORY_NAME = 64
#: WearStoryAPI's property namespace (``wear:story:<story>:<name>``)
_STORY_NAMESPACE = "wear:story"

#: codes of :class:`SettingAuthoringError`, shared with ``usdwear validate``'s rules
WRONG_TYPE = "WearParameterWrongType"
TIME_SAMPLES_ONLY = "WearParameterTimeSamplesOnly"
#: base names of settings whose time samples usdwear reads (a story ages: the others are read
#: at their default value, schema/time_samples.py refuses samples beside one)
TIME_SAMPLED_SETTINGS: frozenset[str] = frozenset({"usageScale"})


class SettingAuthoringError(SettingError):
    """A ``wear:*`` attribute is authored in a way usdwear cannot read: not of the schema's
    type, or only as time samples. ``code`` is :data:`WRONG_TYPE` or
    :data:`TIME_SAMPLES_ONLY`; ``detail`` is the message without the prim."""

    def __init__(self, prim_path, attribute: str, value, requirement: str, *, code: str):
        super().__init__(prim_path, attribute, value, requirement)
        self.code = code
        self.detail = f"{attribute}{requirement}"
        self.args = (f"<{self.prim_path}> {self.detail}",)


@dataclass(frozen=True)
class _Spec:
    """How one WearAPI attribute maps to a Python field, with its valid range."""

    field: str
    attribute: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None


_SPECS = (
    _Spec("finish", "wear:finish", choices=FINISHES),
    _Spec("under_material", "wear:underMaterial", choices=UNDER_MATERIALS),
    _Spec("paint_color", "wear:paintColor", 0.02, 0.9),
    _Spec("usage_map", "wear:usageMap"),
    _Spec("min_usage", "wear:minUsage", 0.0, 1.0),
    _Spec("max_usage", "wear:maxUsage", 0.0, 1.0),
    _Spec("stairs", "wear:stairs"),
    _Spec("pattern_scale", "wear:patternScale", 0.01, 100.0),
    _Spec("seed", "wear:seed", 0, 2**31 - 1),
    _Spec("resolution", "wear:resolution", 16, 8192),
    _Spec("texel_density", "wear:texelDensity", 1.0, 100000.0),
    _Spec("grain_axis", "wear:grainAxis", choices=GRAIN_AXES),
    _Spec("look_preset", "wear:lookPreset", choices=LOOK_PRESETS),
    _Spec("look", "wear:look"),
    _Spec("uv_set", "wear:uvSet"),
    _Spec("default_story", "wear:defaultStory"),
    _Spec("ao_distance", "wear:aoDistance", 0.0, 1000.0),
    _Spec("bake_alone", "wear:bakeAlone"),
    _Spec("auto_uv", "wear:autoUV"),
)
SPECS_BY_FIELD = {spec.field: spec for spec in _SPECS}
SPECS_BY_ATTRIBUTE = {spec.attribute: spec for spec in _SPECS}
USAGE_SCALE_RANGE = (0.0, 4.0)


@dataclass(frozen=True)
class WearSettings:
    """Effective WearAPI settings of one prim (see the schema docs for units and ranges).

    ``usage_map`` is the file to read (:func:`~usdwear.schema.asset_paths.asset_file`: beside
    the authoring layer; where it was looked for if it does not resolve, never the current
    directory; ``None`` if nothing is authored); ``usage_map_authored`` keeps the asset path.
    ``resolution`` is None where no ``wear:resolution`` is authored: the pipeline derives it
    per mesh from ``texel_density``. ``look`` is the authored ``wear:look`` path (read by
    :mod:`usdwear.schema.look_files`, through Ar, anchored to its layer), or None.
    """

    finish: str
    under_material: str
    paint_color: tuple[float, float, float]
    usage_map: str | None
    min_usage: float
    max_usage: float
    stairs: bool
    pattern_scale: float
    seed: int
    resolution: int | None
    texel_density: float
    grain_axis: str
    look_preset: str
    look: str | None
    uv_set: str
    default_story: str
    ao_distance: float
    bake_alone: bool
    auto_uv: bool = True
    usage_map_authored: str | None = None

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class StorySettings:
    """Effective WearStoryAPI settings of one prim for one story."""

    story: str
    usage_map: str | None
    usage_scale: float
    usage_map_authored: str | None = None
    #: the attribute the usage map comes from (``wear:story:<story>:usageMap`` where a prim
    #: at or above authors one, else ``wear:usageMap``) and the prim that authors the story's
    #: own (``""`` for the default map): what messages and findings name
    usage_map_attribute: str = "wear:usageMap"
    usage_map_owner: str = ""

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _traverse(prim: Usd.Prim) -> Usd.PrimRange:
    # what a render sees: active, loaded, defined, non-abstract prims (no classes, no pure
    # overs), instance proxies included
    return Usd.PrimRange(prim, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))


def find_wear_roots(stage: Usd.Stage) -> list[Usd.Prim]:
    """The highest prims carrying WearAPI (instance proxies included), in stage order."""
    roots = []
    it = iter(_traverse(stage.GetPseudoRoot()))
    for prim in it:
        if has_wear_api(prim):
            roots.append(prim)
            it.PruneChildren()
    return roots


def wear_root_of(prim: Usd.Prim) -> Usd.Prim | None:
    """The highest ancestor-or-self of ``prim`` carrying WearAPI, or None."""
    root = None
    while prim and not prim.IsPseudoRoot():
        if has_wear_api(prim):
            root = prim
        prim = prim.GetParent()
    return root


def not_rendered(prim: Usd.Prim) -> str | None:
    """Why a render does not show ``prim``: ``guide`` or ``proxy`` (its computed purpose),
    ``invisible`` (computed visibility at the default time), else None."""
    purpose = UsdGeom.Imageable(prim).ComputePurpose()
    if purpose in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
        return str(purpose)
    if UsdGeom.Imageable(prim).ComputeVisibility() == UsdGeom.Tokens.invisible:
        return "invisible"
    return None


def wear_meshes(root: Usd.Prim, *, skipped: list | None = None) -> list[Usd.Prim]:
    """Every rendered UsdGeom.Mesh at or under a wear root (instance proxies included), in
    stage order. Guide, proxy and invisible meshes are skipped (:func:`not_rendered`); each
    is appended to ``skipped`` as ``(prim, reason)`` when given."""
    meshes = []
    for prim in _traverse(root):
        if prim.IsA(UsdGeom.Mesh):
            reason = not_rendered(prim)
            if reason is None:
                meshes.append(prim)
            elif skipped is not None:
                skipped.append((prim, reason))
    return meshes


def stories(root: Usd.Prim) -> list[str]:
    """Story names of a wear root: every ``WearStoryAPI`` instance at or under it, sorted.

    A wear root that declares none has the single implicit story ``default``.
    """
    found = set()
    for prim in _traverse(root):
        found.update(story_instances(prim))
    return sorted(found) or [IMPLICIT_STORY]


def default_story(root: Usd.Prim) -> str:
    """The story the wearStory variant set selects by default."""
    names = stories(root)
    chosen = effective_settings(root).default_story
    if chosen:
        if chosen not in names:
            raise SettingError(
                root.GetPath(), "wear:defaultStory", chosen, f"must be one of {names}"
            )
        return chosen
    return names[0]


# --- story names ---------------------------------------------------------------------------


def check_story_name(name: str) -> str:
    """Return ``name`` if it can be a story, else raise StoryNameError saying why.

    A story is a USD variant name, a multiple-apply instance name and part of file names, so
    it must be an identifier (which also rules out ``/``, ``..`` and spaces), not ``none``
    (the as-authored variant), not a WearStoryAPI property name, not a Python keyword.
    """
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        raise StoryNameError(
            f"story name {name!r} is not an identifier: use letters, digits and '_', "
            "starting with a letter (e.g. busy, elevator, dailyUse)"
        )
    if len(name) > MAX_STORY_NAME:
        raise StoryNameError(f"story name {name!r} is longer than {MAX_STORY_NAME} characters")
    if name == NONE_STORY:
        raise StoryNameError(
            f"story name {name!r} is reserved: the '{NONE_STORY}' variant shows the asset as "
            "authored; pick another name"
        )
    if name in _STORY_PROPERTY_NAMES:
        raise StoryNameError(
            f"story name {name!r} is a WearStoryAPI property name and cannot be an instance "
            f"name; reserved: {', '.join(_STORY_PROPERTY_NAMES)}"
        )
    if keyword.iskeyword(name):
        raise StoryNameError(f"story name {name!r} is a reserved word; pick another name")
    return name


# --- resolution: nearest ancestor-or-self wins ---------------------------------------------


def nearest_authored(prim: Usd.Prim, name: str, chain=None) -> Usd.Attribute | None:
    """The attribute ``name`` authored on ``prim`` or its nearest ancestor, up to and
    including the wear root (opinions above the wear root are not wear settings);
    ``chain``: :func:`~usdwear.schema.applied.settings_chain` of ``prim`` if already known."""
    for above in settings_chain(prim) if chain is None else chain:
        attr = above.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            return attr
    return None


def _fallback(name: str, api: str = WEAR_API):
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(api)
    if definition is None:
        return None
    return definition.GetAttributeFallbackValue(name)


def _story_base_name(attribute: str) -> str | None:
    """``usageScale`` for ``wear:story:<story>:usageScale``, else None."""
    head, _, rest = attribute.rpartition(":")
    story_namespace, _, story = head.rpartition(":")
    if story_namespace == _STORY_NAMESPACE and story:
        return rest
    return None


@functools.cache
def schema_type(attribute: str) -> Sdf.ValueTypeName | None:
    """The type WearAPI / WearStoryAPI give ``attribute`` (``wear:stairs`` -> bool,
    ``wear:story:busy:usageScale`` -> float), or None for no wear setting (or without the
    plugin)."""
    base = _story_base_name(attribute)
    if base is not None:
        api = WEAR_STORY_API
        name = Usd.SchemaRegistry.MakeMultipleApplyNameTemplate(_STORY_NAMESPACE, base)
    else:
        api, name = WEAR_API, attribute
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(api)
    if definition is None:
        return None
    spec = definition.GetSchemaAttributeSpec(name)
    return spec.typeName if spec else None


def authored_value_problem(attr: Usd.Attribute) -> SettingAuthoringError | None:
    """Why usdwear cannot read the value authored on the wear setting ``attr``, or None.

    usdwear reads the default value (not time samples) of the strongest opinion that has
    one, and that opinion must have the schema's type: USD hands back whatever was authored
    (a ``string wear:stairs = "off"`` reads as the truthy string "off"). The one check
    ``process`` (through :func:`effective_settings`) and ``validate`` share.
    """
    name = attr.GetName()
    source = next(
        (spec for spec in attr.GetPropertyStack(Usd.TimeCode.Default()) if spec.HasDefaultValue()),
        None,
    )
    where = attr.GetPrim().GetPath()
    if source is None:
        samples = attr.GetNumTimeSamples()
        base = _story_base_name(name) or name.rpartition(":")[2]
        if not samples or base in TIME_SAMPLED_SETTINGS:
            return None
        return SettingAuthoringError(
            where,
            name,
            None,
            f" has only time samples ({samples}); usdwear reads the default value: author "
            "one with a plain value",
            code=TIME_SAMPLES_ONLY,
        )
    if isinstance(source.default, Sdf.ValueBlock):
        return None  # blocked: the fallback is read, whatever the block's type
    expected = schema_type(name)
    if expected is None or source.typeName == expected:
        return None
    return SettingAuthoringError(
        where,
        name,
        source.default,
        f": authored as {source.typeName} {show_authored(source.default)}, the schema says "
        f"{expected}: re-author it as {expected}",
        code=WRONG_TYPE,
    )


def _read(prim: Usd.Prim, name: str, api: str = WEAR_API, chain=None):
    """(attribute it comes from or None, value) of setting ``name`` of ``prim``: nearest
    ancestor-or-self wins, else the schema fallback. SettingAuthoringError if the value
    authored there cannot be read (wrong type, only time samples)."""
    attr = nearest_authored(prim, name, chain)
    if attr is None:
        return None, _fallback(name, api)
    problem = authored_value_problem(attr)
    if problem is not None:
        raise problem
    return attr, attr.Get()


def _asset(value, attr: Usd.Attribute | None) -> tuple[str | None, str | None]:
    """(file to read, authored path) of an Sdf.AssetPath value of ``attr``."""
    return asset_file(attr, value)


def _check(prim_path, spec: _Spec, value):
    if spec.choices is not None and value not in spec.choices:
        raise SettingError(prim_path, spec.attribute, value, f"must be one of {list(spec.choices)}")
    if spec.low is not None:
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if not (spec.low <= v <= spec.high):  # also rejects NaN
                raise SettingError(
                    prim_path, spec.attribute, value, f"must be in [{spec.low:g}, {spec.high:g}]"
                )


_TOKEN_FIELDS = ("finish", "under_material", "uv_set", "default_story", "grain_axis", "look_preset")


def _convert(spec: _Spec, value):
    # values come as float32 from USD: round to float32's precision so reports and hashes
    # show 0.42, not 0.41999998688697815
    if spec.field == "paint_color":
        return tuple(round(float(c), 6) for c in value)
    if spec.field in ("stairs", "bake_alone", "auto_uv"):
        return bool(value)
    if spec.field in ("seed", "resolution"):
        return int(value)
    if spec.field in _TOKEN_FIELDS:
        return str(value)
    return round(float(value), 6)


def _check_uv_set(prim_path, uv_set: str) -> None:
    if uv_set.startswith("primvars:") or not uv_set:
        raise SettingError(
            prim_path,
            "wear:uvSet",
            uv_set,
            "name the primvar without the 'primvars:' prefix, e.g. st",
        )
    if not Sdf.Path.IsValidNamespacedIdentifier(uv_set):
        # it becomes the property name primvars:<uvSet> and a shader's varname
        raise SettingError(
            prim_path,
            "wear:uvSet",
            uv_set,
            "not a USD property name (letters, digits and '_', not starting with a digit; "
            "':' between namespaces), e.g. st or UVMap",
        )


def effective_settings(prim: Usd.Prim) -> WearSettings:
    """Effective WearAPI settings of ``prim``, validated (raises SettingError; a
    SettingAuthoringError for a value authored with the wrong type or only as time
    samples)."""
    values, chain = {}, settings_chain(prim)
    for spec in _SPECS:
        attr, raw = _read(prim, spec.attribute, chain=chain)
        if spec.field == "usage_map":
            values["usage_map"], values["usage_map_authored"] = _asset(raw, attr)
            continue
        if spec.field == "look":  # read through Ar by look_files, anchored to its layer
            values["look"] = raw.path if raw and raw.path else None
            continue
        if raw is None:  # no wear:resolution authored: derived per mesh from the density
            values[spec.field] = None
            continue
        where = attr.GetPrim().GetPath() if attr else prim.GetPath()
        value = _convert(spec, raw)
        _check(where, spec, value)
        values[spec.field] = value
    if values["min_usage"] >= values["max_usage"]:
        raise SettingError(
            prim.GetPath(),
            "wear:minUsage",
            values["min_usage"],
            f"must be below wear:maxUsage = {values['max_usage']:g}",
        )
    _check_uv_set(prim.GetPath(), values["uv_set"])
    return WearSettings(**values)


def story_attribute(story: str, name: str) -> str:
    """Full attribute name of a WearStoryAPI property, e.g. ``wear:story:busy:usageMap``."""
    return f"wear:story:{story}:{name}"


def story_settings(
    prim: Usd.Prim,
    story: str,
    base: WearSettings | None = None,
    *,
    chain: list[Usd.Prim] | None = None,
) -> StorySettings:
    """Effective settings of ``prim`` in ``story`` (nearest ancestor-or-self wins).

    The usage map falls back to the effective ``wear:usageMap`` (``base``: the
    :func:`effective_settings` of ``prim`` if already read); the scale to 1. ``chain``: its
    :func:`~usdwear.schema.applied.settings_chain` if already known (finding it composes the
    ``apiSchemas`` of every ancestor, each as long as the root's stories: read once per mesh,
    not once per story, or a root of 300 stories costs stories x stories).
    """
    chain = settings_chain(prim) if chain is None else chain
    map_attr, map_value = _read(prim, story_attribute(story, "usageMap"), WEAR_STORY_API, chain)
    if map_attr:
        usage_map, authored = _asset(map_value, map_attr)
        attribute, owner = map_attr.GetName(), str(map_attr.GetPrim().GetPath())
    else:
        base = base or effective_settings(prim)
        usage_map, authored = base.usage_map, base.usage_map_authored
        attribute, owner = "wear:usageMap", ""
    scale_attr, scale_value = _read(
        prim, story_attribute(story, "usageScale"), WEAR_STORY_API, chain
    )
    scale = round(float(scale_value), 6) if scale_value is not None else 1.0
    low, high = USAGE_SCALE_RANGE
    if not (low <= scale <= high):
        raise SettingError(
            scale_attr.GetPrim().GetPath(),
            story_attribute(story, "usageScale"),
            scale,
            f"must be in [{low:g}, {high:g}]",
        )
    return StorySettings(story, usage_map, scale, authored, attribute, owner)


# --- authoring -----------------------------------------------------------------------------


def _check_kind(prim_path, attribute: str, value) -> None:
    problem = kind_problem(value, schema_type(attribute))
    if problem:
        raise SettingError(prim_path, attribute, value, problem)


def _asset_value(value) -> Sdf.AssetPath:
    return value if isinstance(value, Sdf.AssetPath) else Sdf.AssetPath(os.fspath(value))


def _edit_target_spec(prim: Usd.Prim, attribute: str):
    target = prim.GetStage().GetEditTarget()
    return target.GetPropertySpecForScenePath(prim.GetPath().AppendProperty(attribute))


def _check_retypable(prim: Usd.Prim, attribute: str) -> None:
    """SettingAuthoringError if the edit target holds ``attribute`` with another type than
    the schema's in a way :func:`_retype` cannot repair without losing something."""
    spec = _edit_target_spec(prim, attribute)
    expected = schema_type(attribute)
    if spec is None or expected is None:
        return
    layer = prim.GetStage().GetEditTarget().GetLayer().identifier
    if not isinstance(spec, Sdf.AttributeSpec):
        why = "is authored as a relationship"
    elif spec.typeName != expected and spec.HasInfo("timeSamples"):
        why = f"is authored as {spec.typeName} with time samples"
    else:
        return
    raise SettingAuthoringError(
        prim.GetPath(),
        attribute,
        None,
        f" {why} in {layer}, the schema says {expected}: remove it there, then apply again",
        code=WRONG_TYPE,
    )


def _retype(prim: Usd.Prim, attribute: str) -> None:
    """Give the edit target's spec of ``attribute`` the schema's type before a value is set:
    USD would write the new value under the old type (``string wear:stairs = 0``), which
    does not even parse back. Its metadata (doc, custom data) is kept, its time samples not."""
    spec = _edit_target_spec(prim, attribute)
    if spec is not None and spec.HasInfo("timeSamples"):  # the value set replaces them
        spec.ClearInfo("timeSamples")
    expected = schema_type(attribute)
    if spec is None or expected is None or spec.typeName == expected:
        return
    spec.ClearDefaultValue()
    spec.SetInfo("typeName", str(expected))


def apply_wear(prim: Usd.Prim, **values) -> None:
    """Apply WearAPI to ``prim`` and author the given settings (field names of WearSettings).

    Values are type- and range-checked before anything is authored (``stairs="off"`` is
    refused, not read as True); ``usage_map`` takes a path string. An attribute authored
    with another type than the schema's at the edit target is re-typed.
    """
    unknown = sorted(set(values) - set(SPECS_BY_FIELD))
    if unknown:
        raise SettingError(
            prim.GetPath(),
            unknown[0],
            values[unknown[0]],
            f"unknown setting; valid: {', '.join(SPECS_BY_FIELD)}",
        )
    converted = {}
    for name, value in values.items():
        spec = SPECS_BY_FIELD[name]
        _check_kind(prim.GetPath(), spec.attribute, value)
        _check_retypable(prim, spec.attribute)
        if name in ("usage_map", "look"):
            converted[name] = _asset_value(value)
            continue
        value = _convert(spec, value)
        _check(prim.GetPath(), spec, value)
        if name == "uv_set":
            _check_uv_set(prim.GetPath(), value)
        converted[name] = value
    if "default_story" in converted and converted["default_story"]:
        check_story_name(converted["default_story"])
    prim.ApplyAPI(WEAR_API)
    for name, value in converted.items():
        spec = SPECS_BY_FIELD[name]
        _retype(prim, spec.attribute)
        prim.GetAttribute(spec.attribute).Set(value)


def check_story_values(
    prim: Usd.Prim,
    story: str,
    *,
    usage_map: str | Path | None = None,
    usage_scale: float | None = None,
) -> None:
    """Raise what :func:`apply_story` would refuse (StoryNameError, SettingError), authoring
    nothing, so a caller can check a story before it authors anything else."""
    check_story_name(story)
    given = {"usageMap": usage_map, "usageScale": usage_scale}
    for name, value in given.items():
        if value is not None:
            _check_kind(prim.GetPath(), story_attribute(story, name), value)
            _check_retypable(prim, story_attribute(story, name))
    if usage_scale is not None:
        low, high = USAGE_SCALE_RANGE
        if not (low <= float(usage_scale) <= high):
            raise SettingError(
                prim.GetPath(),
                story_attribute(story, "usageScale"),
                usage_scale,
                f"must be in [{low:g}, {high:g}]",
            )


def apply_story(
    prim: Usd.Prim,
    story: str,
    *,
    usage_map: str | Path | None = None,
    usage_scale: float | None = None,
) -> None:
    """Apply ``WearStoryAPI:<story>`` to ``prim`` and author its usage map and/or scale."""
    check_story_values(prim, story, usage_map=usage_map, usage_scale=usage_scale)
    if not prim.ApplyAPI(WEAR_STORY_API, story):
        raise StoryNameError(f"<{prim.GetPath()}> cannot apply {WEAR_STORY_API}:{story}")
    for name, value in (("usageMap", usage_map), ("usageScale", usage_scale)):
        if value is not None:
            _retype(prim, story_attribute(story, name))
    if usage_map is not None:
        prim.GetAttribute(story_attribute(story, "usageMap")).Set(_asset_value(usage_map))
    if usage_scale is not None:
        prim.GetAttribute(story_attribute(story, "usageScale")).Set(float(usage_scale))
