"""Typed access to the WearAPI / WearStoryAPI settings of a prim.

Every ``wear:*`` attribute resolves *nearest ancestor-or-self wins*: the value authored on the
prim itself, else on its nearest ancestor (up to the wear root) that authors it, else the
schema fallback. So defaults go on the wear root and one mesh overrides a single value.

Reading raw ``apiSchemas`` metadata (not ``HasAPI``) keeps this working even where the plugin
is missing (USD_NOTES: ``HasAPI`` then silently says no).
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass, fields
from pathlib import Path

from pxr import Sdf, Usd, UsdGeom

from usdwear.errors import SettingError, StoryNameError
from usdwear.schema import WEAR_API, WEAR_STORY_API

#: variant of the wearStory set that shows the asset exactly as authored
NONE_STORY = "none"
#: the story used when a wear root declares none
IMPLICIT_STORY = "default"
#: name of the variant set usdwear authors on every wear root
VARIANT_SET = "wearStory"
#: primvar a mesh without a usage map may carry (painted as vertex colour in a DCC)
USAGE_PRIMVAR = "primvars:wear:usage"

UNDER_MATERIALS = ("cement", "wood")
#: story instance names that collide with WearStoryAPI property base names (USD_NOTES)
_STORY_PROPERTY_NAMES = ("usageMap", "usageScale")
_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: keep story names usable as file and variant names on every file system
MAX_STORY_NAME = 64


@dataclass(frozen=True)
class _Spec:
    """How one WearAPI attribute maps to a Python field, with its valid range."""

    field: str
    attribute: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None


_SPECS = (
    _Spec("under_material", "wear:underMaterial", choices=UNDER_MATERIALS),
    _Spec("paint_color", "wear:paintColor", 0.02, 0.9),
    _Spec("usage_map", "wear:usageMap"),
    _Spec("min_usage", "wear:minUsage", 0.0, 1.0),
    _Spec("max_usage", "wear:maxUsage", 0.0, 1.0),
    _Spec("stairs", "wear:stairs"),
    _Spec("pattern_scale", "wear:patternScale", 0.01, 100.0),
    _Spec("seed", "wear:seed", 0, 2**31 - 1),
    _Spec("resolution", "wear:resolution", 16, 8192),
    _Spec("uv_set", "wear:uvSet"),
    _Spec("default_story", "wear:defaultStory"),
    _Spec("ao_distance", "wear:aoDistance", 0.0, 1000.0),
    _Spec("bake_alone", "wear:bakeAlone"),
)
SPECS_BY_FIELD = {spec.field: spec for spec in _SPECS}
SPECS_BY_ATTRIBUTE = {spec.attribute: spec for spec in _SPECS}
USAGE_SCALE_RANGE = (0.0, 4.0)


@dataclass(frozen=True)
class WearSettings:
    """Effective WearAPI settings of one prim (see the schema docs for units and ranges).

    ``usage_map`` is the resolved file path (or the authored path if it does not resolve, or
    ``None`` if nothing is authored); ``usage_map_authored`` keeps the authored asset path.
    """

    under_material: str
    paint_color: tuple[float, float, float]
    usage_map: str | None
    min_usage: float
    max_usage: float
    stairs: bool
    pattern_scale: float
    seed: int
    resolution: int
    uv_set: str
    default_story: str
    ao_distance: float
    bake_alone: bool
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

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# --- applied-schema queries that do not depend on the plugin ------------------------------


def applied_schemas(prim: Usd.Prim) -> list[str]:
    """The prim's ``apiSchemas`` list-op as composed, read from raw metadata."""
    listop = prim.GetMetadata("apiSchemas")
    if listop is None:
        return []
    return [str(item) for item in listop.ApplyOperations([])]


def has_wear_api(prim: Usd.Prim) -> bool:
    return WEAR_API in applied_schemas(prim)


def story_instances(prim: Usd.Prim) -> list[str]:
    """Story names declared by ``WearStoryAPI:<story>`` on this prim, in authored order."""
    prefix = WEAR_STORY_API + ":"
    return [s[len(prefix) :] for s in applied_schemas(prim) if s.startswith(prefix)]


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


def wear_meshes(root: Usd.Prim) -> list[Usd.Prim]:
    """Every UsdGeom.Mesh at or under a wear root (instance proxies included), in stage order.

    Meshes whose purpose is ``guide`` or ``proxy`` are skipped: they are not rendered.
    """
    meshes = []
    for prim in _traverse(root):
        if prim.IsA(UsdGeom.Mesh):
            purpose = UsdGeom.Imageable(prim).ComputePurpose()
            if purpose in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                continue
            meshes.append(prim)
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


def _nearest_authored(prim: Usd.Prim, name: str) -> Usd.Attribute | None:
    """The attribute ``name`` authored on ``prim`` or its nearest ancestor, up to and
    including the wear root (opinions above the wear root are not wear settings)."""
    while prim and not prim.IsPseudoRoot():
        attr = prim.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            return attr
        if has_wear_api(prim) and wear_root_of(prim) == prim:
            return None
        prim = prim.GetParent()
    return None


def _fallback(name: str, api: str = WEAR_API):
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(api)
    if definition is None:
        return None
    return definition.GetAttributeFallbackValue(name)


def _asset(value) -> tuple[str | None, str | None]:
    """(resolved-or-authored path, authored path) of an Sdf.AssetPath value."""
    if value is None or not value.path:
        return None, None
    return (value.resolvedPath or value.path), value.path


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


def _convert(spec: _Spec, value):
    # values come as float32 from USD: round to float32's precision so reports and hashes
    # show 0.42, not 0.41999998688697815
    if spec.field == "paint_color":
        return tuple(round(float(c), 6) for c in value)
    if spec.field in ("stairs", "bake_alone"):
        return bool(value)
    if spec.field in ("seed", "resolution"):
        return int(value)
    if spec.field in ("under_material", "uv_set", "default_story"):
        return str(value)
    return round(float(value), 6)


def effective_settings(prim: Usd.Prim) -> WearSettings:
    """Effective WearAPI settings of ``prim``, validated (raises SettingError)."""
    values = {}
    for spec in _SPECS:
        attr = _nearest_authored(prim, spec.attribute)
        raw = attr.Get() if attr else _fallback(spec.attribute)
        if spec.field == "usage_map":
            values["usage_map"], values["usage_map_authored"] = _asset(raw)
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
    if values["uv_set"].startswith("primvars:") or not values["uv_set"]:
        raise SettingError(
            prim.GetPath(),
            "wear:uvSet",
            values["uv_set"],
            "name the primvar without the 'primvars:' prefix, e.g. st",
        )
    return WearSettings(**values)


def story_attribute(story: str, name: str) -> str:
    """Full attribute name of a WearStoryAPI property, e.g. ``wear:story:busy:usageMap``."""
    return f"wear:story:{story}:{name}"


def story_settings(prim: Usd.Prim, story: str) -> StorySettings:
    """Effective settings of ``prim`` in ``story`` (nearest ancestor-or-self wins).

    The usage map falls back to the effective ``wear:usageMap``; the scale to 1.
    """
    map_attr = _nearest_authored(prim, story_attribute(story, "usageMap"))
    if map_attr:
        usage_map, authored = _asset(map_attr.Get())
    else:
        base = effective_settings(prim)
        usage_map, authored = base.usage_map, base.usage_map_authored
    scale_attr = _nearest_authored(prim, story_attribute(story, "usageScale"))
    scale = round(float(scale_attr.Get()), 6) if scale_attr else 1.0
    low, high = USAGE_SCALE_RANGE
    if not (low <= scale <= high):
        raise SettingError(
            scale_attr.GetPrim().GetPath(),
            story_attribute(story, "usageScale"),
            scale,
            f"must be in [{low:g}, {high:g}]",
        )
    return StorySettings(story, usage_map, scale, authored)


# --- authoring -----------------------------------------------------------------------------


def apply_wear(prim: Usd.Prim, **values) -> None:
    """Apply WearAPI to ``prim`` and author the given settings (field names of WearSettings).

    Values are range-checked before anything is authored; ``usage_map`` takes a path string.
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
        if name == "usage_map":
            converted[name] = Sdf.AssetPath(str(value))
            continue
        value = _convert(spec, value)
        _check(prim.GetPath(), spec, value)
        converted[name] = value
    if "default_story" in converted and converted["default_story"]:
        check_story_name(converted["default_story"])
    prim.ApplyAPI(WEAR_API)
    for name, value in converted.items():
        spec = SPECS_BY_FIELD[name]
        prim.GetAttribute(spec.attribute).Set(value)


def apply_story(
    prim: Usd.Prim,
    story: str,
    *,
    usage_map: str | Path | None = None,
    usage_scale: float | None = None,
) -> None:
    """Apply ``WearStoryAPI:<story>`` to ``prim`` and author its usage map and/or scale."""
    check_story_name(story)
    if usage_scale is not None:
        low, high = USAGE_SCALE_RANGE
        if not (low <= float(usage_scale) <= high):
            raise SettingError(
                prim.GetPath(),
                story_attribute(story, "usageScale"),
                usage_scale,
                f"must be in [{low:g}, {high:g}]",
            )
    if not prim.ApplyAPI(WEAR_STORY_API, story):
        raise StoryNameError(f"<{prim.GetPath()}> cannot apply {WEAR_STORY_API}:{story}")
    if usage_map is not None:
        prim.GetAttribute(story_attribute(story, "usageMap")).Set(Sdf.AssetPath(str(usage_map)))
    if usage_scale is not None:
        prim.GetAttribute(story_attribute(story, "usageScale")).Set(float(usage_scale))
