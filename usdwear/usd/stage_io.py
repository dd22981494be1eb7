"""Opening stages and saving layers safely."""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path

from pxr import Pcp, Sdf, Tf, Usd, UsdUtils

from usdwear.errors import BrokenStageError, StageError, StorageError, UnresolvedDependencyError
from usdwear.files.assets import exists
from usdwear.files.atomic import (
    free_space,
    fsync_file,
    os_error_reason,
    replacing,
    write_bytes_synced,
)

log = logging.getLogger(__name__)


#: longest reason quoted from a Tf error (a parser may quote a whole line of binary junk)
MAX_REASON_CHARACTERS = 240


def _commentary(error) -> str:
    """The text of one ``Tf.Error``, or of the exception itself. Boost.Python decodes USD's
    message strictly as UTF-8, and a parser quoting the bytes of a broken file raises
    UnicodeDecodeError: its ``object`` still holds the bytes, decoded here with replacement."""
    try:
        return str(getattr(error, "commentary", error))
    except UnicodeDecodeError as undecodable:
        return bytes(undecodable.object).decode("utf-8", errors="replace")


def tf_error_reason(error: Tf.ErrorException) -> str:
    """The most useful line of a Tf error: a parser's ``file:line:col: message`` if there is
    one (a syntax error), else the last error, without USD's C++ location prefix; printable
    and at most :data:`MAX_REASON_CHARACTERS` long."""
    reasons = []
    for part in error.args or (error,):
        for line in _commentary(part).splitlines():
            line = "".join(c if c.isprintable() and c != "\ufffd" else "?" for c in line)
            line = line.strip()
            if not line:
                continue
            # drop USD's "Error in '<function>' at line N in file <cpp> : " prefix
            reasons.append(line.rsplit(" : ", 1)[-1].strip().strip("'"))
    if not reasons:
        return "unknown error"
    located = [r for r in reasons if re.match(r".+:\d+:\d+: ", r)]
    reason = located[0] if located else reasons[-1]
    if len(reason) > MAX_REASON_CHARACTERS:
        reason = reason[: MAX_REASON_CHARACTERS - 3] + "..."
    return reason


def open_stage(path: str | os.PathLike, *, load_payloads: bool = True) -> Usd.Stage:
    """Open a stage from a file, or raise StageError naming the file and the reason."""
    path = Path(path)
    if path.is_dir():
        raise StageError(f"{path}: is a folder, not a stage file; name the .usd/.usda/.usdc/.usdz")
    if not path.is_file():
        raise StageError(f"{path}: no such stage file; check the path")
    diagnostics = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        load = Usd.Stage.LoadAll if load_payloads else Usd.Stage.LoadNone
        stage = Usd.Stage.Open(str(path), load)
    except Tf.ErrorException as error:
        raise BrokenStageError(
            f"{path}: USD cannot open this stage: {tf_error_reason(error)}"
        ) from error
    finally:
        _log_diagnostics(diagnostics)
        del diagnostics
    if stage is None:
        raise BrokenStageError(f"{path}: USD cannot open this stage")
    return stage


def _log_diagnostics(diagnostics: UsdUtils.CoalescingDiagnosticDelegate) -> None:
    """USD's warnings while opening, each once, as one line through ``logging``; unresolved
    dependencies (a missing sublayer or reference) only at debug level: callers name them
    (:func:`require_resolved_dependencies` for process, validate's composition rules)."""
    told = set()
    for diagnostic in diagnostics.TakeUncoalescedDiagnostics():
        text = " ".join(_commentary(diagnostic).split())
        if text in told:
            continue
        told.add(text)
        named = any(pattern.search(text) for pattern in _DEPENDENCY_TEXT.values())
        log.log(logging.DEBUG if named else logging.WARNING, "USD: %s", text)


#: composition errors that mean a layer, or a prim in one, that the stage names did not resolve
_UNRESOLVED_ERRORS = {
    Pcp.ErrorType_InvalidSublayerPath: "sublayer",
    Pcp.ErrorType_InvalidAssetPath: "asset",
    Pcp.ErrorType_UnresolvedPrimPath: "prim",
    # a cycle composes nothing past the arc that closes it: as broken as a missing layer
    Pcp.ErrorType_SublayerCycle: "sublayer cycle",
    Pcp.ErrorType_ArcCycle: "arc cycle",
}
#: the parts of those errors' text (USD says no more in Python): what was looked for, where
_DEPENDENCY_TEXT = {
    "sublayer": re.compile(r"sublayer @(?P<asset>[^@]*)@ of layer @(?P<layer>[^@]*)@"),
    "asset": re.compile(
        r"asset @(?P<asset>[^@]*)@ for (?P<arc>\w+) introduced by @(?P<layer>[^@]*)@"
        r"(?P<site><[^>]*>)?"
    ),
    "prim": re.compile(
        r"Unresolved (?P<arc>\w+) prim path @(?P<asset>[^@]*)@(?P<target><[^>]*>) "
        r"introduced by @(?P<layer>[^@]*)@(?P<site><[^>]*>)?"
    ),
}
#: unresolved dependencies named one by one in an error message; the rest are counted
MAX_LISTED_DEPENDENCIES = 8


@dataclass(frozen=True)
class UnresolvedDependency:
    """A layer, or a prim in one, that the stage names and that does not resolve.

    Attributes
    ----------
    kind : str
        ``sublayer``, ``reference`` or ``payload`` (the layer does not open), ``reference
        prim`` or ``payload prim`` (the layer opens; the prim the arc targets is missing).
    asset : str
        The layer looked for, anchored as USD anchors it; ``target`` the missing prim
        (``</Nope>``, ``<defaultPrim>``) or ``""``.
    layer, site : str
        The layer that names it and the prim there whose arc does (``""`` for a sublayer).
    """

    kind: str
    asset: str
    target: str
    layer: str
    site: str

    def describe(self) -> str:
        if self.layer == "?":  # USD's own sentence, not parsed (a cycle, an unknown wording)
            return f"{self.kind}: {' '.join(self.asset.split())}"
        return f"{self.kind} @{self.asset}@{self.target} named by @{self.layer}@{self.site}"


def _dependency(kind: str, text: str) -> UnresolvedDependency:
    pattern = _DEPENDENCY_TEXT.get(kind)
    match = pattern.search(text) if pattern is not None else None
    if match is None:  # a cycle, or a wording this code does not know: keep USD's sentence
        return UnresolvedDependency(kind, text, "", "?", "")
    found = {"arc": kind, "target": "", "site": ""}
    found.update({k: v for k, v in match.groupdict().items() if v})
    if kind == "prim":
        kind = f"{found['arc']} prim"
    elif kind == "asset":
        kind = found["arc"]
    return UnresolvedDependency(
        kind, found["asset"], found["target"], found["layer"], found["site"]
    )


def unresolved_dependencies(stage: Usd.Stage) -> list[UnresolvedDependency]:
    """Sublayers, references and payloads of ``stage`` that do not resolve (a layer that does
    not open, or a prim missing from one), each once, in the order USD reports them.

    Read from the stage's composition errors, so only arcs it composed count: a reference in
    an unselected variant or in an unloaded payload does not. Asset-valued attributes (usage
    maps, textures) are not dependencies of composition: their readers report them.
    """
    found = {}
    for error in stage.GetCompositionErrors():
        kind = _UNRESOLVED_ERRORS.get(error.errorType)
        if kind is not None:
            dependency = _dependency(kind, _commentary(error))
            if not _readable_mtlx(dependency):
                found.setdefault(dependency, None)
    return list(found)


def _readable_mtlx(dependency: UnresolvedDependency) -> bool:
    """A ``.mtlx`` document that exists but that this USD cannot compose (usd-core ships no
    usdMtlx file format): not missing, ``usdwear.source`` reads it with MaterialX itself."""
    asset = dependency.asset
    return (
        dependency.kind in ("reference", "payload")
        and asset.rstrip("]").lower().endswith(".mtlx")  # in a package: `p.usdz[look.mtlx]`
        and Sdf.FileFormat.FindByExtension("mtlx") is None
        and exists(asset)  # a file, or a file in a usdz
    )


def require_resolved_dependencies(stage: Usd.Stage) -> None:
    """Raise UnresolvedDependencyError (exit 1) naming every dependency of ``stage`` that
    does not resolve (:func:`unresolved_dependencies`), and which layer names it."""
    missing = unresolved_dependencies(stage)
    if not missing:
        return
    where = stage.GetRootLayer().realPath or stage.GetRootLayer().identifier
    listed = "; ".join(d.describe() for d in missing[:MAX_LISTED_DEPENDENCIES])
    if len(missing) > MAX_LISTED_DEPENDENCIES:
        listed += f"; and {len(missing) - MAX_LISTED_DEPENDENCIES} more"
    raise UnresolvedDependencyError(
        f"{where}: {len(missing)} layer(s) or prim(s) it names do not resolve or form a cycle: "
        f"{listed}; restore the files or fix the asset paths (usdwear validate lists them too)",
        missing,
    )


def save_layer_atomically(layer: Sdf.Layer, path: str | os.PathLike) -> Path:
    """Write ``layer`` to ``path`` through a temp file + rename: never a half-written file.

    The layer's own identifier is left untouched (it may be anonymous).
    """
    path = Path(path)
    try:
        with replacing(path, suffix=path.suffix) as temporary:
            _export_verified(layer, temporary, path)
    except OSError as error:
        raise StorageError(
            f"{path}: the layer could not be written ({os_error_reason(error, path.parent)})"
        ) from None
    return path


def _export_verified(layer: Sdf.Layer, temporary: Path, path: Path) -> None:
    """Write ``layer`` to ``temporary`` and make sure it is all there before it is renamed:
    a text layer is written by us (a full disk is an OSError, its size is checked), any other
    format by USD, then flushed and read back (USD may report a short write as success)."""
    file_format = Sdf.FileFormat.FindByExtension(path.suffix.lstrip("."))
    if file_format is not None and file_format.formatId == "usda":
        write_bytes_synced(temporary, layer.ExportToString().encode("utf-8"))
        return
    try:
        written = layer.Export(str(temporary))
    except Tf.ErrorException as error:
        written, reason = False, tf_error_reason(error)
    else:
        reason = "USD reported a failed write"
    if written:
        fsync_file(temporary)
        if Sdf.Layer.OpenAsAnonymous(str(temporary)) is None:
            written, reason = False, "it does not read back"
    if not written:
        raise StorageError(
            f"{path}: the layer could not be written ({reason}; {free_space(path.parent)})"
        )


def reanchor_relative_paths(layer: Sdf.Layer, source_dir: Path, target_dir: Path) -> int:
    """Rewrite ``layer``'s relative asset paths (``./x``, ``../x``, and search paths such as
    ``maps/x`` that name a file next to the source: sublayers, references, payloads, asset
    attributes) written for ``source_dir`` so they still name the same files from
    ``target_dir``; return how many changed. For a layer saved elsewhere
    (``apply -o``): without it every relative path would resolve next to the new file."""
    # lexical, as USD anchors them (resolving symlinks would point elsewhere once USD applies
    # the path to the new layer's folder as written)
    source_dir = Path(os.path.abspath(source_dir))
    target_dir = Path(os.path.abspath(target_dir))
    changed = 0

    def move(path: str) -> str:
        nonlocal changed
        anchored = path.startswith(("./", "../"))
        # a search path ("maps/x.png") resolves next to the layer first: one that does so
        # from the source folder is re-anchored too; absolute and resolver paths stay
        nearby = (
            not anchored
            and path
            and not os.path.isabs(path)
            and ":" not in path
            and (source_dir / path).exists()
        )
        if not (anchored or nearby):
            return path
        target = os.path.relpath(os.path.normpath(source_dir / path), target_dir)
        moved = target if target.startswith("../") else "./" + target
        if moved != path:
            changed += 1
        return moved

    if source_dir != target_dir:
        UsdUtils.ModifyAssetPaths(layer, move)
    return changed
