"""Rules on the wear schema and its settings as authored: the schema is registered, applied
schema names are usdwear's, every ``wear:*`` value is in range and settings agree, the
default story exists and story names are usable."""

from __future__ import annotations

from pxr import Usd

from usdwear.errors import SettingError, StoryNameError
from usdwear.schema import WEAR_API, WEAR_STORY_API, schema_is_registered, time_samples
from usdwear.schema import settings as wear_settings
from usdwear.schema.look_files import mesh_look
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import ERROR, Rule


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
    """The authored value of attribute ``name`` on ``prim``, or None (also when it cannot
    be read: WearParameterWrongType / WearParameterTimeSamplesOnly report it)."""
    attr = prim.GetAttribute(name)
    if attr and attr.HasAuthoredValue() and not wear_settings.authored_value_problem(attr):
        return attr.Get()
    return None


def _authoring_problems(facts: StageFacts, code: str):
    """What :func:`usdwear.schema.settings.authored_value_problem` (the check ``process``
    stops on) says of every ``wear:*`` attribute authored at or under a wear root."""
    for prim in facts.wear_prims():
        for attr in prim.GetAuthoredAttributes():
            if not attr.GetName().startswith("wear:"):
                continue
            problem = wear_settings.authored_value_problem(attr)
            problem = problem or time_samples.time_sampled_problem(attr)
            if problem is not None and problem.code == code:
                yield problem.prim_path, problem.detail


def _check_types(facts: StageFacts):
    yield from _authoring_problems(facts, wear_settings.WRONG_TYPE)


def _check_time_samples(facts: StageFacts):
    yield from _authoring_problems(facts, wear_settings.TIME_SAMPLES_ONLY)


def _check_time_sampled(facts: StageFacts):
    yield from _authoring_problems(facts, time_samples.TIME_SAMPLED)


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
            yield from _usage_scale_samples_out_of_range(prim, attribute)
    # combinations (min below max, uv set name) resolve per mesh
    seen = set()
    for root in facts.wear_roots():
        for prim in [root, *facts.meshes(root)]:
            try:
                facts.settings(prim)
            except wear_settings.SettingAuthoringError:
                continue  # reported by WearParameterWrongType / WearParameterTimeSamplesOnly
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


def _usage_scale_samples_out_of_range(prim: Usd.Prim, attribute: str):
    """Each time sample of an aging story's usageScale authored on ``prim`` out of range."""
    low, high = wear_settings.USAGE_SCALE_RANGE
    attr = prim.GetAttribute(attribute)
    if not attr or time_samples.time_sampled_problem(attr) is not None:
        return  # not there, or its samples are of another type (WearParameterWrongType)
    for time in attr.GetTimeSamples():
        value = attr.Get(time)
        if value is None or not (low <= float(value) <= high):
            yield (
                prim.GetPath(),
                f"{attribute} (time sample at {time:g}) = {_show(value)}: must be in "
                f"[{low:g}, {high:g}]",
            )


def _show(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if hasattr(value, "__len__") and not isinstance(value, str):
        return "(" + ", ".join(f"{float(v):g}" for v in value) + ")"
    return repr(value)


def _check_look_files(facts: StageFacts):
    """What process would stop on in a mesh's look preset or look file (the file does not
    resolve, is no TOML, has an unknown key or a value out of range), once per problem."""
    seen = set()
    for root in facts.wear_roots():
        for prim in [root, *facts.meshes(root)]:
            try:
                wear = facts.settings(prim)
            except SettingError:
                continue  # WearParameterOutOfRange / WearParameterWrongType report it
            if not (wear.look or wear.look_preset):
                continue
            try:
                mesh_look(prim, wear)
            except SettingError as error:
                if str(error) not in seen:
                    seen.add(str(error))
                    yield error.prim_path, str(error).split("> ", 1)[-1]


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


#: in report order
RULES = [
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
        wear_settings.WRONG_TYPE,
        ERROR,
        "A wear:* attribute is authored with another type than the schema's (a string "
        'wear:stairs = "off", a float wear:resolution, a float3 wear:paintColor). USD '
        "hands back what was authored, so the value would be misread; process stops on it. "
        "Re-author it with the schema's type.",
        _check_types,
    ),
    Rule(
        wear_settings.TIME_SAMPLES_ONLY,
        ERROR,
        "A wear:* attribute has time samples but no default value. usdwear reads settings "
        "at their default value, so the samples would be ignored; process stops on it. "
        "Author a plain value.",
        _check_time_samples,
    ),
    Rule(
        time_samples.TIME_SAMPLED,
        ERROR,
        "A wear:* attribute other than wear:story:<story>:usageScale has time samples beside "
        "its default value. Only a story's usageScale may vary in time (the story ages over "
        "a shot); every other setting is read once per mesh, so the samples would be "
        "ignored; process stops on it. Remove the time samples and keep one value.",
        _check_time_sampled,
    ),
    Rule(
        "WearLookFileInvalid",
        ERROR,
        "A wear:look file (or a wear:lookPreset's file) cannot be used: it does not "
        "resolve through the asset resolver, is not TOML, names a key that is no Look field "
        "or [parameters] entry, or gives a value out of that field's range. The message "
        "names the file, the key, the value and the range; process would stop on it.",
        _check_look_files,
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
        "'none', not a WearStoryAPI property name (usageMap, usageScale, walkersPerDay), "
        "not a keyword.",
        _check_story_names,
    ),
]
