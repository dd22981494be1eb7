"""Look presets (``wear:lookPreset``) and look files (``wear:look``): TOML on top of the look.

Both are TOML tables whose keys mirror :meth:`usdwear.look.Look.as_dict` (``[dirt.stain]
amount = 0.6``); a field not named keeps the value of the look underneath. An optional
``[parameters]`` table gives values of the wear settings in :data:`PARAMETER_FIELDS`
(``paint_color``, ``under_material``, ``pattern_scale``, ``stairs``), used only where the
``wear:*`` attribute itself is not authored at or above the mesh.

Precedence, weakest first (each resolves nearest ancestor-or-self, independently):

1. the run's look (``ProcessOptions.look``; :data:`~usdwear.look.DEFAULT_LOOK` when none);
2. the preset ``wear:lookPreset`` names (``usdwear/presets/<name>.toml``);
3. the file ``wear:look`` names, read through Ar (``Resolve`` + ``OpenAsset``): a relative
   path anchors to the layer that authors the attribute, so a file beside a layer, or inside
   the same usdz package, is found wherever the stage is opened from;
4. authored ``wear:*`` attributes (for the ``[parameters]`` fields).

So stage-authored, per-asset choices override a run-wide default, and an explicit attribute
on a prim beats any table. Every problem is a :class:`~usdwear.errors.SettingError` naming the
prim and attribute that point at the table, the file, the key, the value and what it must be:
``</Asset> wear:look = './worn.toml': /show/worn.toml: dirt.stain.amount = 1.4: must be a
number in [0, 1]``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass

from pxr import Usd

from usdwear.errors import AssetError, SettingError, UsageInputError
from usdwear.files.assets import read_asset
from usdwear.look import DEFAULT_LOOK, Look
from usdwear.schema import settings
from usdwear.schema.asset_paths import authoring_layer, resolve_asset

#: the table of wear-setting values in a preset or look file
PARAMETERS = "parameters"
#: WearSettings fields a ``[parameters]`` table may give
PARAMETER_FIELDS = ("paint_color", "under_material", "pattern_scale", "stairs")


class _TableProblem(Exception):
    """A problem inside one table: the key, the value and the requirement."""

    def __init__(self, key: str, value, requirement: str):
        super().__init__(key, value, requirement)
        self.key, self.value, self.requirement = key, value, requirement

    def describe(self) -> str:
        shown = "" if self.key is None else f"{self.key} = {self.value!r}: "
        return shown + self.requirement


@dataclass(frozen=True, eq=False)
class LookTable:
    """One preset or look file, parsed and checked.

    ``path`` is the file read (a package path such as ``set.usdz[look.toml]`` for a file in
    a usdz); ``look`` the nested look changes; ``parameters`` checked WearSettings values;
    ``digest`` the sha256 of the file's bytes. Compared by identity: one object per distinct
    (path, bytes) (:func:`parse_table` caches), so a look applied once per table is reused.
    """

    path: str
    look: Mapping
    parameters: Mapping
    digest: str


@dataclass(frozen=True)
class MeshLook:
    """What one mesh's look is made of (:func:`mesh_look`)."""

    #: the mesh's effective settings with the tables' ``[parameters]`` applied
    settings: settings.WearSettings
    look: Look
    preset: str
    #: (file read, prim authoring wear:look) or None
    file: tuple[str, str] | None
    #: WearSettings fields that come from a table, with the table's path
    parameters_from: Mapping


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_parameter(key: str, value):
    """The WearSettings value of ``[parameters] key = value``, or _TableProblem."""
    spec = settings.SPECS_BY_FIELD[key]
    shown = f"{PARAMETERS}.{key}"
    if key == "stairs":
        if not isinstance(value, bool):
            raise _TableProblem(shown, value, "must be true or false")
        return value
    if key == "under_material":
        # "bound" names the asset's own material: a stage choice, never a look file's
        choices = [c for c in spec.choices if c != "bound"]
        if value not in choices:
            raise _TableProblem(shown, value, f"must be one of {choices}")
        return value
    span = f"[{spec.low:g}, {spec.high:g}]"
    if key == "paint_color":
        ok = isinstance(value, list) and len(value) == 3 and all(_number(c) for c in value)
        if not ok or not all(spec.low <= c <= spec.high for c in value):
            raise _TableProblem(shown, value, f"must be 3 numbers (linear R, G, B) in {span}")
        return tuple(round(float(c), 6) for c in value)
    if not _number(value) or not spec.low <= value <= spec.high:
        raise _TableProblem(shown, value, f"must be a number in {span}")
    return round(float(value), 6)


def _checked_look(changes: Mapping) -> None:
    """_TableProblem for a look key or value the default look refuses (the key as written in
    TOML: ``dirt.stain.amount``)."""
    try:
        DEFAULT_LOOK.replace(**changes)
    except UsageInputError as error:
        raise _TableProblem(_toml_key(error.argument), error.value, error.requirement) from None


def _toml_key(argument: str) -> str:
    return argument.split(".", 1)[1] if argument.startswith("Look.") else argument


@functools.lru_cache(maxsize=256)
def parse_table(data: bytes, path: str) -> LookTable:
    """Parse and check the TOML ``data`` of ``path`` (raises _TableProblem). Cached by the
    bytes: a thousand meshes under one wear:look parse it once, an edited file anew."""
    try:
        table = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise _TableProblem(None, None, f"not valid UTF-8 TOML ({error})") from None
    except RecursionError:  # arrays or tables nested thousands deep: no look is
        raise _TableProblem(None, None, "nested too deep to be a look file") from None
    parameters = table.pop(PARAMETERS, {})
    if not isinstance(parameters, dict):
        raise _TableProblem(PARAMETERS, parameters, "must be a table ([parameters])")
    checked = {}
    for key, value in parameters.items():
        if key not in PARAMETER_FIELDS:
            raise _TableProblem(
                f"{PARAMETERS}.{key}", value, f"not a parameter; valid: {list(PARAMETER_FIELDS)}"
            )
        checked[key] = _check_parameter(key, value)
    _checked_look(table)
    return LookTable(path, table, checked, hashlib.sha256(data).hexdigest())


@functools.cache
def preset_table(name: str) -> LookTable:
    """The shipped preset ``name`` (one of :data:`~usdwear.schema.settings.LOOK_PRESETS`);
    raises _TableProblem if it does not parse (a broken install)."""
    path = settings.PRESET_DIR / f"{name}.toml"
    return parse_table(path.read_bytes(), str(path))


#: largest look file read (bytes): a TOML table of numbers is a few kB
MAX_LOOK_FILE_BYTES = 1 << 20


def read_look_file(attr: Usd.Attribute) -> LookTable:
    """Read and check the TOML file ``attr`` (a ``wear:look``) names, through Ar
    (:func:`~usdwear.schema.asset_paths.resolve_asset`, then
    :func:`usdwear.files.assets.read_asset`), as usage maps are read.

    Raises SettingError naming the prim, the attribute, the file and what is wrong."""
    value = attr.Get()
    authored = value.path
    prim_path = attr.GetPrim().GetPath()
    resolved, looked_for = resolve_asset(
        authoring_layer(attr), attr.GetStage(), value.evaluatedPath or authored
    )
    if not resolved:
        raise SettingError(
            prim_path,
            attr.GetName(),
            authored,
            f"does not resolve (looked for {looked_for}); point it at a TOML look file",
        )
    try:
        asset = read_asset(resolved, max_bytes=MAX_LOOK_FILE_BYTES)
    except AssetError as error:
        raise SettingError(prim_path, attr.GetName(), authored, f"{resolved}: {error}") from None
    try:
        return parse_table(asset.data, resolved)
    except _TableProblem as problem:
        raise SettingError(
            prim_path, attr.GetName(), authored, f"{resolved}: {problem.describe()}"
        ) from None


@functools.lru_cache(maxsize=256)
def _replaced(look: Look, table: LookTable) -> Look:
    return look.replace(**table.look)


def _apply(look: Look, table: LookTable, prim_path, attribute: str, value) -> Look:
    """``look`` with ``table``'s changes (a base other than the default may refuse them)."""
    try:
        return _replaced(look, table)
    except UsageInputError as error:
        problem = _TableProblem(_toml_key(error.argument), error.value, error.requirement)
        raise SettingError(
            prim_path, attribute, value, f"{table.path}: {problem.describe()}"
        ) from None


def mesh_look(
    prim: Usd.Prim, wear: settings.WearSettings | None = None, base: Look | None = None
) -> MeshLook:
    """The look of ``prim`` (a wear mesh) and its settings with the tables' parameters, in
    the precedence of the module doc. ``wear``: its effective settings if already read."""
    wear = wear if wear is not None else settings.effective_settings(prim)
    look = base if base is not None else DEFAULT_LOOK
    tables = []
    if wear.look_preset:
        owner = settings.nearest_authored(prim, "wear:lookPreset").GetPrim().GetPath()
        try:
            table = preset_table(wear.look_preset)
        except _TableProblem as problem:  # a broken install: name the shipped file
            path = settings.PRESET_DIR / f"{wear.look_preset}.toml"
            raise SettingError(
                owner, "wear:lookPreset", wear.look_preset, f"{path}: {problem.describe()}"
            ) from None
        look = _apply(look, table, owner, "wear:lookPreset", wear.look_preset)
        tables.append(table)
    file = None
    if wear.look:
        attr = settings.nearest_authored(prim, "wear:look")
        table = read_look_file(attr)
        owner = attr.GetPrim().GetPath()
        look = _apply(look, table, owner, "wear:look", wear.look)
        tables.append(table)
        file = (table.path, str(owner))
    changes, parameters_from = {}, {}
    for table in tables:  # the file after the preset: its values win
        for key, value in table.parameters.items():
            attribute = settings.SPECS_BY_FIELD[key].attribute
            if settings.nearest_authored(prim, attribute) is None:
                changes[key], parameters_from[key] = value, table.path
    if changes:
        wear = dataclasses.replace(wear, **changes)
    return MeshLook(wear, look, wear.look_preset, file, parameters_from)
