"""Which file an authored asset path (a usage map) names: the one beside the layer that
authors it, never one in the current directory.

USD's default resolver tries a search-style path (``maps/x.png``) against the process's
current directory before its search paths, and an unresolved ``./x.png`` comes back as the
bare authored string, which ``open`` also reads against the current directory: run from
another folder, a missing map was silently replaced by an unrelated file.
"""

from __future__ import annotations

import os
import re

from pxr import Ar, Sdf, Usd

#: ``scheme:`` of a URI or resolver-specific path (two letters at least: not a drive letter)
URI_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]+:")
#: the default resolver's global search path (read once by USD at start-up, like here)
SEARCH_PATH_VARIABLE = "PXR_AR_DEFAULT_SEARCH_PATH"


def authoring_layer(attr: Usd.Attribute | None) -> Sdf.Layer | None:
    """The layer whose default value of ``attr`` wins (the strongest spec holding one)."""
    if attr is None:
        return None
    for spec in attr.GetPropertyStack(Usd.TimeCode.Default()):
        if spec.HasDefaultValue():
            return spec.layer
    return None


def _search_folders(stage: Usd.Stage) -> list[str]:
    """Folders the stage's default resolver context searches (the root layer's folder for a
    stage opened from a file), then :data:`SEARCH_PATH_VARIABLE`'s."""
    folders = []
    for context in stage.GetPathResolverContext().Get():
        if isinstance(context, Ar.DefaultResolverContext):
            folders += context.GetSearchPath()
    return folders + [f for f in os.environ.get(SEARCH_PATH_VARIABLE, "").split(os.pathsep) if f]


def _same_file(first: str, second: str) -> bool:
    return os.path.normpath(first) == os.path.normpath(second) or (
        os.path.realpath(first) == os.path.realpath(second)
    )


def asset_file(attr: Usd.Attribute | None, value) -> tuple[str | None, str | None]:
    """(file to read, authored path) of the ``Sdf.AssetPath`` ``value`` of ``attr``.

    ``(None, None)`` when nothing is authored. A relative path names the file beside the
    layer authoring the value (USD's anchoring) or, for a search-style path (``maps/x.png``,
    not ``./``), one found on the stage's search paths. When neither exists, the file to read
    is the absolute path beside the layer: it does not exist, so readers report it as not
    found instead of reading whatever the current directory holds. An in-memory (anonymous)
    layer has no folder: as in USD, its relative paths anchor to the current directory.
    Absolute paths and URIs (``scheme:...``) are left to the resolver.
    """
    if value is None or not value.path:
        return None, None
    authored, resolved = value.path, value.resolvedPath
    path = value.evaluatedPath or authored  # after `${VAR}` expression variables
    if os.path.isabs(path) or URI_PATTERN.match(path):
        return resolved or path, authored
    layer = authoring_layer(attr)
    if layer is None or not layer.realPath:
        return resolved or os.path.abspath(path), authored
    anchored = os.path.normpath(os.path.join(os.path.dirname(layer.realPath), path))
    if resolved and _same_file(resolved, anchored):
        return resolved, authored
    if resolved and not path.startswith(("./", "../")):
        searched = [os.path.join(folder, path) for folder in _search_folders(attr.GetStage())]
        if any(_same_file(resolved, candidate) for candidate in searched):
            return resolved, authored
    return anchored, authored
