"""What ``usdwear info`` reports: wear roots, meshes, stories and effective settings."""

from __future__ import annotations

from pxr import Usd

from usdwear.errors import UsdwearError
from usdwear.files import assets
from usdwear.schema import settings, targets, time_samples

#: settings.not_rendered's reasons, as info words them
_NOT_RENDERED = {
    "guide": "purpose guide: not rendered",
    "proxy": "purpose proxy: not rendered (its render-purpose sibling is)",
    "invisible": "invisible (computed visibility): not rendered",
}


def _story(mesh: Usd.Prim, story: str) -> dict:
    """A mesh's settings in one story; an aging story's ``usage_scale`` is the last sample's
    and ``usage_scale_samples`` lists ``[time, value]`` pairs (schema/time_samples.py)."""
    described = settings.story_settings(mesh, story).as_dict()
    samples = time_samples.usage_scale_samples(mesh, story)
    if samples:
        described["usage_scale"] = time_samples.default_time_scale(samples)
        described["usage_scale_samples"] = [list(sample) for sample in samples]
    return described


def describe_stage(stage: Usd.Stage, effective=None) -> dict:
    """A JSON-ready description of every wear root of ``stage``.

    Settings problems are reported per mesh under ``"error"`` rather than raised, so one bad
    value does not hide the rest of the stage. ``effective``: a function of a mesh prim giving
    what the pipeline makes of it (``usdwear.pipeline.tasks.effective_summary``: resolution
    and where from, grain axis, look), kept under ``"effective"``. Each root's ``"skipped"``
    lists the meshes ``process`` leaves out, with a ``reason``: ``guide``, ``proxy``,
    ``invisible`` (not rendered) or ``helper`` (UVs that cannot carry a wear texture on a mesh
    nobody targeted, :mod:`usdwear.schema.targets`; only known with ``effective``).
    """
    from pxr import UsdGeom

    roots = []
    for root in settings.find_wear_roots(stage):
        names = settings.stories(root)
        try:
            default = settings.default_story(root)
        except UsdwearError as error:
            default, root_error = None, str(error)
        else:
            root_error = None
        meshes, not_rendered, failures = [], [], {}
        for mesh in settings.wear_meshes(root, skipped=not_rendered):
            entry = {"path": str(mesh.GetPath())}
            try:
                entry["settings"] = settings.effective_settings(mesh).as_dict()
                entry["stories"] = {name: _story(mesh, name) for name in names}
                time_samples.check_constant_settings(mesh)  # as process stops on
            except UsdwearError as error:
                entry["error"] = str(error)
            if effective is not None and "error" not in entry:
                try:  # a look file or the geometry may fail where the settings did not
                    entry["effective"] = effective(mesh)
                except UsdwearError as error:
                    entry["effective_error"] = str(error)
                    failures[entry["path"]] = error
            meshes.append(entry)
        # what process leaves out, and why: not rendered, or a helper mesh of the scene
        skipped = [
            {"path": str(m.GetPath()), "reason": why, "detail": _NOT_RENDERED[why]}
            for m, why in not_rendered
        ]
        helpers = targets.helper_meshes(root, [m["path"] for m in meshes], failures)
        skipped += [{"path": m, "reason": "helper", "detail": why} for m, why in helpers.items()]
        meshes = [m for m in meshes if m["path"] not in helpers]
        for entry in meshes:  # no helper: with wear:autoUV on, unusable UVs get automatic UVs
            failed = failures.get(entry["path"])
            if getattr(failed, "unusable_uvs", False) and targets.auto_uv_setting(
                root.GetStage().GetPrimAtPath(entry["path"])
            ):
                try:
                    mesh = root.GetStage().GetPrimAtPath(entry["path"])
                    entry["effective"] = effective(mesh, targeted=True)
                    del entry["effective_error"]
                except UsdwearError as error:
                    entry["effective_error"] = str(error)
        roots.append(
            {
                "path": str(root.GetPath()),
                "stories": names,
                "default_story": default,
                "error": root_error,
                "meshes": meshes,
                "skipped": skipped,
            }
        )
    return {
        "stage": stage.GetRootLayer().realPath or stage.GetRootLayer().identifier,
        "up_axis": str(UsdGeom.GetStageUpAxis(stage)),
        "meters_per_unit": UsdGeom.GetStageMetersPerUnit(stage),
        "wear_roots": roots,
    }


def _format_value(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return "(" + ", ".join(_format_value(v) for v in value) + ")"
    return str(value)


def _missing(path) -> str:
    """`` (missing)`` for a usage map path that names no asset (a file inside a usdz is one)."""
    return " (missing)" if path and assets.is_missing(assets.asset_problem(str(path))) else ""


def _format_effective(effective: dict) -> str:
    words = [
        f"resolution {effective['resolution']} (from {effective['resolution_from']})",
        f"grain axis {effective['grain_axis']}",
        f"look {effective['look_digest'][:12]}",
    ]
    if effective.get("look_preset"):
        words.append(f"preset {effective['look_preset']}")
    if effective.get("look_file"):
        words.append(f"file {effective['look_file']}")
    given = effective.get("parameters_from_look") or {}
    if given:
        words.append("from the look: " + ", ".join(sorted(given)))
    if effective.get("auto_uv"):  # why its own UVs are not used (WearAutoUV)
        words.append("automatic UVs (primvars:wear:st)")
    return "effective: " + "  ".join(words)


def format_description(description: dict) -> str:
    """Human-readable text of :func:`describe_stage`'s result."""
    lines = [
        f"{description['stage']}  (upAxis {description['up_axis']}, "
        f"metersPerUnit {description['meters_per_unit']:g})"
    ]
    if not description["wear_roots"]:
        lines.append("  no wear roots: apply WearAPI with 'usdwear apply PRIM STAGE'")
    for root in description["wear_roots"]:
        lines.append(
            f"wear root <{root['path']}>  stories: {', '.join(root['stories'])}  "
            f"(default {root['default_story']})"
        )
        if root["error"]:
            lines.append(f"  error: {root['error']}")
        for mesh in root["meshes"]:
            lines.append(f"  mesh <{mesh['path']}>")
            if "error" in mesh:
                lines.append(f"    error: {mesh['error']}")
                continue
            # the default story is the root's (shown above), not a per-mesh setting
            skip = {"usage_map_authored", "default_story"}
            shown = {k: v for k, v in mesh["settings"].items() if k not in skip}
            words = [f"{k}={_format_value(v)}" for k, v in shown.items()]
            words = [w + _missing(shown.get("usage_map")) if w.startswith("usage_map=") else w
                     for w in words]  # fmt: skip
            lines.append("    " + "  ".join(words))
            if "effective" in mesh:
                lines.append("    " + _format_effective(mesh["effective"]))
            if "effective_error" in mesh:
                lines.append(f"    error: {mesh['effective_error']}")
            for name, story in mesh["stories"].items():
                lines.append(
                    f"    story {name}: usage_map={story['usage_map_authored']}"
                    f"{_missing(story.get('usage_map'))} usage_scale={story['usage_scale']:g}"
                    + _aging(story)
                )
        for mesh in root.get("skipped", []):
            lines.append(f"  skipped <{mesh['path']}>: {mesh['detail']}")
    return "\n".join(lines)


def _aging(story: dict) -> str:
    samples = story.get("usage_scale_samples")
    if not samples:
        return ""
    return " (ages: " + ", ".join(f"{t:g}: {v:g}" for t, v in samples) + ")"
