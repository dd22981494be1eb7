"""``usdwear apply`` and ``usdwear info``: authoring and listing the wear schema."""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from pxr import Ar, Sdf, Tf, Usd, UsdUtils

from usdwear.cli.codes import EXIT_OK
from usdwear.errors import SettingError, StoryNameError
from usdwear.errors import UsageError as _UsageError
from usdwear.files.layer_lock import layer_lock
from usdwear.json_output import add_json_flag, emit
from usdwear.schema import settings as wear_settings
from usdwear.schema.apply import apply_wear
from usdwear.schema.asset_paths import URI_PATTERN, relative_to_folder
from usdwear.usd.stage_io import open_stage, reanchor_relative_paths, save_layer_atomically

# --- apply ---------------------------------------------------------------------------------

log = logging.getLogger("usdwear")


_APPLY_OPTIONS = (
    # (flag, field, type, help)
    (
        "--finish",
        "finish",
        str,
        "paint | bound: what is on top and wears (bound: the prim's own material)",
    ),
    (
        "--under-material",
        "under_material",
        str,
        "cement | wood | bound: what the finish covers (bound: the prim's own material)",
    ),
    (
        "--finish-material",
        "finish_material",
        str,
        "with --finish bound: the Material prim to use instead of the bound one",
    ),
    (
        "--under-material-material",
        "under_material_material",
        str,
        "with --under-material bound: the Material prim to reveal instead of the bound one",
    ),
    (
        "--paint-color",
        "paint_color",
        float,
        "linear RGB of the paint, three numbers in [0.02, 0.9]",
    ),
    (
        "--default-usage-map",
        "usage_map",
        str,
        "usage map for every story without its own (a path from the current folder, stored "
        "relative to the edited layer)",
    ),
    ("--min-usage", "min_usage", float, "lower end of the usage remap, [0, 1]"),
    ("--max-usage", "max_usage", float, "upper end of the usage remap, [0, 1]"),
    ("--stairs", "stairs", None, "extra wear on up-facing step edges (on/off)"),
    ("--pattern-scale", "pattern_scale", float, "pattern size in metres, [0.01, 100]"),
    ("--seed", "seed", int, "pattern seed"),
    ("--resolution", "resolution", int, "texture size in texels, [16, 8192] (wins over density)"),
    (
        "--texel-density",
        "texel_density",
        float,
        "texels per metre, [1, 100000] (default 512): sizes meshes without wear:resolution",
    ),
    ("--grain-axis", "grain_axis", str, "wood grain axis: auto, x, y or z (object space)"),
    ("--look-preset", "look_preset", str, "shipped look preset: cement, wood or new"),
    (
        "--look",
        "look",
        str,
        "TOML look file (fields override the preset's; a path from the current folder, stored "
        "relative to the edited layer)",
    ),
    ("--uv-set", "uv_set", str, "UV primvar name (default st)"),
    ("--default-story", "default_story", str, "story selected by default"),
    ("--ao-distance", "ao_distance", float, "AO ray length in metres, 0 = automatic"),
    ("--bake-alone", "bake_alone", None, "bake AO from the mesh alone (on/off)"),
    (
        "--auto-uv",
        "auto_uv",
        None,
        "automatic UVs (xatlas, authored as primvars:wear:st) where a targeted mesh's own UVs "
        "are missing, tile or overlap (on/off, default on; off: unusable UVs are an error)",
    ),
)


def _on_off(text: str) -> bool:
    value = text.lower()
    if value in ("on", "true", "1", "yes"):
        return True
    if value in ("off", "false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected on or off, got {text!r}")


def add_apply(sub):
    p = sub.add_parser(
        "apply",
        help="apply WearAPI (and a story) to a prim and author settings",
        description="Apply WearAPI to PRIM_PATH in STAGE (its root layer is edited and saved "
        "atomically, or written to -o) and author the given settings. With --story, also "
        "apply WearStoryAPI:<story> and author its usage map and scale.",
    )
    p.add_argument("prim_path", metavar="PRIM_PATH")
    p.add_argument("stage", metavar="STAGE")
    p.add_argument("--story", help="story context to declare (an identifier, not 'none')")
    # dest names apart from the WearAPI fields: --default-usage-map is the field usage_map
    p.add_argument(
        "--usage-map",
        dest="story_usage_map",
        metavar="FILE",
        help="usage map of --story: a path from the current folder, stored relative to the "
        "edited layer (absolute and resolver paths are stored as given)",
    )
    p.add_argument(
        "--usage-scale",
        dest="story_usage_scale",
        type=float,
        metavar="X",
        help="usage scale of --story, [0, 4]",
    )
    for flag, field, kind, text in _APPLY_OPTIONS:
        if field == "paint_color":
            p.add_argument(
                flag, dest=field, type=float, nargs=3, metavar=("R", "G", "B"), help=text
            )
        else:
            p.add_argument(flag, dest=field, type=kind or _on_off, help=text)
    p.add_argument("-o", "--output", help="write the edited root layer here instead")
    add_json_flag(p, "what was applied and where")
    p.set_defaults(run=_run_apply)


#: file names apply -o may write (it writes a layer; a usdz package cannot be written)
_LAYER_EXTENSIONS = (".usda", ".usdc", ".usd")


def _run_apply(args) -> int:
    if (args.story_usage_map or args.story_usage_scale is not None) and not args.story:
        raise _UsageError("--usage-map and --usage-scale belong to a story: add --story NAME")
    stage = open_stage(args.stage)
    package = stage.GetRootLayer().GetFileFormat().IsPackage()
    if package and not args.output:
        raise _UsageError(
            f"{args.stage}: a usdz package is read-only: apply on the layer it was packaged "
            "from, or write a new layer over the package with -o FILE.usda"
        )
    if args.output:
        _check_apply_output(stage, args.stage, args.output)
    if package:
        stage = _stage_over_package(stage, args.stage)
    # the values are refused (a usage error) before anything is written, the lock file too
    prim = _apply(stage, args)
    target = args.output or args.stage
    # one edit of a layer at a time: a concurrent apply or traffic saved meanwhile is read
    # again before this edit, so neither edit is lost (usdwear.files.layer_lock)
    with layer_lock(target, "apply"):
        if not package and os.path.realpath(target) == os.path.realpath(args.stage):
            stage.GetRootLayer().Reload(force=True)  # drops the edit above: made again
            prim = _apply(stage, args)
        return _save_applied(stage, prim, args, package)


def _apply(stage, args):
    """Author the command line's settings on the stage's root layer (in memory); return the
    prim. UsageError naming the flag for a value that is refused."""
    values = {f: getattr(args, f) for _, f, _, _ in _APPLY_OPTIONS if getattr(args, f) is not None}
    # paths on the command line are the shell's (relative to the current directory): stored
    # relative to the layer they are authored in (-o re-anchors them below), so the layer
    # finds the same files from wherever it is opened
    folder = os.path.dirname(os.path.abspath(args.stage))
    for field in ("usage_map", "look"):
        if values.get(field):
            values[field] = relative_to_folder(values[field], folder)
    story_map = args.story_usage_map and relative_to_folder(args.story_usage_map, folder)
    stage.SetEditTarget(stage.GetRootLayer())
    try:
        return apply_wear(
            stage,
            args.prim_path,
            story=args.story,
            story_usage_map=story_map,
            story_usage_scale=args.story_usage_scale,
            **values,
        )
    except (SettingError, StoryNameError) as error:
        # the values came from this command line: a usage error, and nothing is saved
        raise _UsageError(_name_the_flag(error, args)) from error


def _save_applied(stage, prim, args, package: bool) -> int:
    _warn_about_apply(stage, prim, args)
    layer = stage.GetRootLayer()
    if args.output:
        moved = reanchor_relative_paths(layer, Path(args.stage).parent, Path(args.output).parent)
        if moved:
            log.info("re-anchored %d relative asset path(s) for %s", moved, args.output)
        if package:
            # on a copy: the open stage would recompose (and warn) against the anonymous
            # layer's folder
            written = Sdf.Layer.CreateAnonymous(".usda")
            written.TransferContent(layer)
            written.subLayerPaths[0] = _relative_asset_path(args.stage, Path(args.output).parent)
            layer = written
    out = save_layer_atomically(layer, args.output or args.stage)
    if args.json:
        payload = {
            "prim": args.prim_path,
            "story": args.story,
            "layer": str(out),
            "over": str(args.stage) if package else None,
        }
        return emit("apply", payload)
    print(
        f"applied WearAPI to <{args.prim_path}>"
        + (f", story {args.story}" if args.story else "")
        + (f" -> {out} (over {args.stage})" if package else f" -> {out}")
    )
    return EXIT_OK


def _name_the_flag(error, args) -> str:
    """The refused setting's message led by the flag that sets it; for a value already in
    the stage (apply re-reads the result), the flag that would re-author it."""
    if not isinstance(error, SettingError):
        return str(error)
    flags = {
        wear_settings.SPECS_BY_FIELD[f].attribute: (flag, f)
        for flag, f, _, _ in _APPLY_OPTIONS
        if f in wear_settings.SPECS_BY_FIELD
    }
    if args.story:
        story_map = wear_settings.story_attribute(args.story, "usageMap")
        flags[story_map] = ("--usage-map", "story_usage_map")
        flags[wear_settings.story_attribute(args.story, "usageScale")] = (
            "--usage-scale",
            "story_usage_scale",
        )
    flag, field = flags.get(error.attribute, (None, None))
    if flag is None:
        return str(error)
    if getattr(args, field) is not None:
        return f"{flag}: {error}"
    return f"{error} (in the stage already; {flag} re-authors it)"


def _check_apply_output(stage, stage_path: str, output: str) -> None:
    """UsageError unless ``output`` may receive the edited layer: a USD layer file name that
    the stage does not read. apply writes layer text, so -o onto a sublayer, a referenced
    layer or a texture of the stage would destroy it (a sublayer would even sublayer
    itself). ``-o STAGE`` is the in-place edit."""
    if Path(output).suffix.lower() not in _LAYER_EXTENSIONS:
        raise _UsageError(
            f"-o {output}: not a USD layer file name: apply writes a layer; use a .usda, .usdc "
            "or .usd file name (a usdz package cannot be written)"
        )
    target = os.path.realpath(output)
    if target == os.path.realpath(stage_path):
        return
    read = _files_the_stage_reads(stage, stage_path)
    if target in read:
        raise _UsageError(
            f"-o {output}: {stage_path} reads this file ({read[target]}); apply -o writes a "
            "file the stage does not read: pick a new file name"
        )


def _files_the_stage_reads(stage, stage_path: str) -> dict[str, str]:
    """realpath -> what it is, of every file ``stage`` reads or would read: its layers,
    used or not loaded yet, the assets they name, and the paths that do not resolve yet
    (anchored to every layer's folder, as USD would try them)."""
    read: dict[str, str] = {}

    def outer(path: str) -> str:
        if Ar.IsPackageRelativePath(path):
            path = Ar.SplitPackageRelativePathOuter(path)[0]
        return os.path.realpath(path)

    # its warnings repeat what opening the stage told (a sublayer that does not resolve)
    diagnostics = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        layers, assets, unresolved = UsdUtils.ComputeAllDependencies(stage_path)
    except Tf.ErrorException:
        layers, assets, unresolved = [], [], []
    finally:
        for diagnostic in diagnostics.TakeUncoalescedDiagnostics():
            log.debug("while listing the stage's files: %s", diagnostic.commentary)
        del diagnostics
    layers = [*layers, *stage.GetUsedLayers()]
    folders = set()
    for layer in layers:
        if layer and not layer.anonymous and layer.realPath:
            read.setdefault(outer(layer.realPath), "a layer it composes")
            folders.add(os.path.dirname(outer(layer.realPath)))
    for asset in assets:
        read.setdefault(outer(asset), "an asset it reads")
    for path in unresolved:
        candidates = [path] if os.path.isabs(path) else [os.path.join(f, path) for f in folders]
        for candidate in candidates:
            read.setdefault(outer(candidate), "a path it names that does not exist yet")
    return read


def _stage_over_package(package_stage, package_path: str):
    """A stage whose root is a new anonymous layer over the usdz package (sublayered), with
    the package's stage metadata: apply authors there and -o writes it, the package stays
    as it is."""
    over = Sdf.Layer.CreateAnonymous(".usda")
    UsdUtils.CopyLayerMetadata(package_stage.GetRootLayer(), over, True)  # skip sublayers
    over.subLayerPaths.append(os.path.abspath(package_path))
    return Usd.Stage.Open(over)


def _relative_asset_path(path: str, folder: Path) -> str:
    relative = os.path.relpath(os.path.abspath(path), os.path.abspath(folder))
    return relative if relative.startswith("../") else "./" + relative


def _warn_about_apply(stage, prim, args) -> None:
    """Warnings for settings that are valid but probably not what was meant (nothing is
    refused: the map may be painted later, the story declared next)."""
    # paths given are the shell's: relative to the current directory
    for flag, given in (
        ("--default-usage-map", args.usage_map),
        ("--usage-map", args.story_usage_map),
        ("--look", args.look),
    ):
        if given and not URI_PATTERN.match(given) and not os.path.isfile(given):
            log.warning(
                "%s %s: no such file (relative to the current folder %s): process will fail "
                "on it until it exists",
                flag,
                given,
                os.getcwd(),
            )
    if args.default_story:
        root = wear_settings.wear_root_of(prim) or prim
        known = wear_settings.stories(root)
        if args.default_story not in known:
            log.warning(
                "--default-story %s: <%s> declares no such story yet (stories: %s); declare it "
                "with --story %s",
                args.default_story,
                root.GetPath(),
                ", ".join(known),
                args.default_story,
            )


# --- info ----------------------------------------------------------------------------------


def add_info(sub):
    p = sub.add_parser(
        "info",
        help="list wear roots, meshes, stories and effective settings",
        description="List every wear root of STAGE with its meshes, stories and the "
        "effective settings of each mesh (nearest ancestor-or-self wins), and what process "
        "makes of them: each mesh's resolution and where it comes from (--resolution, "
        "wear:resolution or wear:texelDensity), its grain axis and its look (preset, file), "
        "and every mesh process skips with the reason: guide, proxy, invisible, or a helper "
        "mesh whose UVs cannot carry a wear texture.",
    )
    p.add_argument("stage", metavar="STAGE")
    add_json_flag(p, "the description")
    p.set_defaults(run=_run_info)


def _run_info(args) -> int:
    from pxr import UsdGeom

    from usdwear.pipeline.tasks import effective_summary
    from usdwear.schema.info import describe_stage, format_description
    from usdwear.usd.stage_io import open_stage

    cache = UsdGeom.XformCache()
    description = describe_stage(
        open_stage(args.stage),
        lambda mesh, **how: effective_summary(mesh, xform_cache=cache, **how),
    )
    if args.json:
        return emit("info", description)
    else:
        print(format_description(description))
    return EXIT_OK
