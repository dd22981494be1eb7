"""Which asset an authored asset path (a usage map, a look file) names, resolved through Ar:
the one beside the layer that authors it (inside its package, for a layer in a ``.usdz``),
on the stage's search paths, or what a custom resolver makes of it; never one in the current
directory.

USD's default resolver tries a search-style path (``maps/x.png``) against the process's
current directory before its search paths, and an unresolved ``./x.png`` comes back as the
bare authored string, which ``open`` also reads against the current directory: run from
another folder, a missing map was silently replaced by an unrelated file. Here a relative
path is anchored with ``Sdf.Layer.ComputeAbsolutePath`` (Ar's ``CreateIdentifier`` with the
layer as anchor, package-aware) and resolved with ``Ar.GetResolver().Resolve`` in the stage's
resolver context; a search-style path that Ar found only in the current directory counts as
unresolved. A relative path in an in-memory (anonymous) layer has no folder to anchor to:
only the search paths may resolve it.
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


def _search_folders(stage: Usd.Stage | None) -> list[str]:
    """Folders the stage's default resolver context searches (the root layer's folder for a
    stage opened from a file), then :data:`SEARCH_PATH_VARIABLE`'s."""
    folders = []
    if stage is not None:
        for context in stage.GetPathResolverContext().Get():
            if isinstance(context, Ar.DefaultResolverContext):
                folders += context.GetSearchPath()
    return folders + [f for f in os.environ.get(SEARCH_PATH_VARIABLE, "").split(os.pathsep) if f]


def _same_file(first: str, second: str) -> bool:
    return os.path.normpath(first) == os.path.normpath(second) or (
        os.path.realpath(first) == os.path.realpath(second)
    )


def is_absolute(path: str) -> bool:
    """An absolute file path, a package path with an absolute package, or a URI: a path that
    means the same from any layer and any current directory."""
    if Ar.IsPackageRelativePath(path):
        path = Ar.SplitPackageRelativePathOuter(path)[0]
    return os.path.isabs(path) or bool(URI_PATTERN.match(path))


def _resolve(stage: Usd.Stage | None, identifier: str) -> str:
    resolver = Ar.GetResolver()
    if stage is None:
        return str(resolver.Resolve(identifier))
    with Ar.ResolverContextBinder(stage.GetPathResolverContext()):
        return str(resolver.Resolve(identifier))


def resolve_asset(layer: Sdf.Layer | None, stage: Usd.Stage | None, path: str) -> tuple[str, str]:
    """(resolved path or ``""``, where it was looked for) of ``path`` authored in ``layer``.

    ``where`` is the anchored identifier (``/show/maps/x.png``, ``/show/set.usdz[maps/x.png]``),
    for messages; for a relative path in an anonymous layer, the path itself."""
    if is_absolute(path):
        return _resolve(stage, path), path
    anchored = layer is not None and not layer.anonymous
    identifier = layer.ComputeAbsolutePath(path) if anchored else path
    resolved = _resolve(stage, identifier)
    if resolved and not is_absolute(identifier):
        # a search-style path Ar did not find beside the layer: it looks in the current
        # directory first, which is no search path unless the context names it
        searched = [os.path.join(folder, identifier) for folder in _search_folders(stage)]
        if not any(_same_file(resolved, candidate) for candidate in searched):
            resolved = ""
    if not resolved and anchored and not is_absolute(identifier):
        identifier = layer.ComputeAbsolutePath("./" + path)  # beside the layer, for messages
    return resolved, identifier


def asset_file(attr: Usd.Attribute | None, value) -> tuple[str | None, str | None]:
    """(asset to read, authored path) of the ``Sdf.AssetPath`` ``value`` of ``attr``.

    ``(None, None)`` when nothing is authored. The asset to read is the resolved path
    (:func:`resolve_asset`: a file, a packaged file ``pkg.usdz[maps/x.png]``, a resolver's
    path); when it does not resolve, where it was looked for (beside the layer: it does not
    exist, so readers report it as not found instead of reading whatever the current
    directory holds).
    """
    if value is None or not value.path:
        return None, None
    authored = value.path
    path = value.evaluatedPath or authored  # after `${VAR}` expression variables
    stage = attr.GetStage() if attr is not None else None
    resolved, looked_for = resolve_asset(authoring_layer(attr), stage, path)
    return resolved or looked_for, authored


def relative_to_folder(path: str, folder: str, *, base: str | None = None) -> str:
    """``path`` as given on a command line (relative to ``base``, the current directory by
    default) re-written relative to ``folder``, the folder of the layer it is authored in:
    ``./x.png`` or ``../maps/x.png``, so the layer finds the same file from anywhere.
    Absolute paths, package paths, URIs and expression paths (``` `...` ```) are kept as given."""
    text = str(path)
    if not text or is_absolute(text) or text.startswith("`"):
        return text
    absolute = os.path.abspath(os.path.join(base or os.getcwd(), text))
    relative = os.path.relpath(absolute, os.path.abspath(folder)).replace(os.sep, "/")
    return relative if relative.startswith("../") else "./" + relative
