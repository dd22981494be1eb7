"""References and payloads to files the running USD build has no file format for.

A studio's USD build has file-format plugins a pip ``usd-core`` lacks: ``usdMtlx`` (``.mtlx``
MaterialX documents, which the public chess set and every MaterialX asset reference),
``usdAbc`` (Alembic), ``usdDraco``. Where the plugin is missing, a reference to such a file
composes nothing, and USD's own validators report the asset as broken: a ``CompositionError``
on the reference ("Cannot determine file format") and an ``InvalidResourcePath`` on every
binding to a material the file would have brought. The asset is fine; the machine that
validates it cannot read it. A pipeline must not fail CI on that, yet must keep failing on a
reference that is really broken.

So, for a reference or payload whose file **resolves** and whose extension this USD has no
:class:`Sdf.FileFormat` for (:func:`readable_extension`), those two built-in findings are
replaced by one environment finding per missing plugin that names the plugin and the files
(:func:`covered_by_format_warning`; ``.mtlx`` is usdwear's own case, read with the
``materialx`` package: :mod:`usdwear.validate.mtlx_rules`). A reference that does not resolve,
a file USD can read but fails to open, a binding outside what such a reference brings: all
stay USD's errors.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Iterator
from typing import NamedTuple

from pxr import Sdf, Usd

from usdwear.source.usd_network import resolve_asset
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import STAGE_SITE, WARNING, Finding, Rule

#: the plugin that reads each extension in a full USD build (named in the finding)
PLUGINS = {"mtlx": "usdMtlx", "abc": "usdAbc", "drc": "usdDraco"}
#: the built-in findings a reference to an unreadable format gives
COMPOSITION_ERROR = "usdValidation:CompositionErrorTest.CompositionError"
INVALID_BINDING = "usdShadeValidators:MaterialBindingCollectionValidator.InvalidResourcePath"
#: "Could not open asset @FILE@ for reference introduced by ..." (format args stripped)
_OPENED_IN_MESSAGE = re.compile(
    r"Could not open asset @([^@]+?)(?::SDF_FORMAT_ARGS:[^@]*)?@ for (?:reference|payload)"
)
_NO_FORMAT = "Cannot determine file format"
#: "... targets an invalid material <PATH>."
_TARGET_IN_MESSAGE = re.compile(r"invalid material <([^>]+)>")


class FormatReference(NamedTuple):
    """A reference or payload authored on ``prim`` (in ``layer``) to a file of an extension
    this USD build cannot read."""

    prim: Sdf.Path
    authored: str
    layer: str
    resolved: str  # '' when it does not resolve
    target: Sdf.Path  # the referenced prim ('': the default prim)
    extension: str  # lower case, no dot: 'mtlx'


def extension_of(asset: str) -> str:
    """The extension of the file ``asset`` names, lower case without the dot (a file inside a
    package, ``p.usdz[look.mtlx]``: the inner file's)."""
    inner = asset.rstrip("]").rsplit("[", 1)[-1]
    return os.path.splitext(inner)[1].lstrip(".").lower()


@functools.cache
def readable_extension(extension: str) -> bool:
    """Whether this USD build has a file format for ``extension`` (usd-core: usd, usda, usdc,
    usdz only)."""
    return Sdf.FileFormat.FindByExtension(extension) is not None


def plugin_for(extension: str) -> str:
    return PLUGINS.get(extension, f"a file-format plugin for .{extension}")


def _arcs(spec: Sdf.PrimSpec) -> Iterator[tuple[str, Sdf.Path]]:
    """(asset path, prim path) of every reference and payload ``spec`` authors."""
    for field in ("references", "payload"):
        if spec.HasInfo(field):
            for arc in spec.GetInfo(field).ApplyOperations([]):
                yield arc.assetPath, arc.primPath


def unreadable_references(stage: Usd.Stage) -> list[FormatReference]:
    """Every reference and payload of the composed stage (instance proxies included) to a
    file of an extension this USD cannot read, in traversal order, each resolved through Ar
    against the layer that authors it."""
    found: dict[tuple, FormatReference] = {}
    predicate = Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)
    for prim in Usd.PrimRange.Stage(stage, predicate):
        for spec in prim.GetPrimStack():
            for asset, target in _arcs(spec):
                extension = extension_of(asset)
                if not asset or not extension or readable_extension(extension):
                    continue
                key = (str(prim.GetPath()), asset, spec.layer.identifier)
                if key not in found:
                    resolved = resolve_asset(spec.layer, asset) or ""
                    found[key] = FormatReference(
                        prim.GetPath(), asset, spec.layer.identifier, resolved, target, extension
                    )
    return list(found.values())


def references(facts: StageFacts) -> list[FormatReference]:
    """:func:`unreadable_references` of the pass's stage, once per pass."""
    return facts.per_pass("format references", lambda: unreadable_references(facts.stage))


def same_file(path: str) -> str:
    """``path`` comparable with another spelling of it (a package path is kept as written)."""
    return path if path.endswith("]") else os.path.realpath(path)


def is_composition_error_on(finding: Finding, reference: FormatReference) -> bool:
    """True for USD's CompositionError on ``reference`` (resolving, so the file is there):
    its prim, its file, and the file-format failure."""
    if finding.code != COMPOSITION_ERROR or not reference.resolved:
        return False
    match = _OPENED_IN_MESSAGE.search(finding.message)
    if match is None or _NO_FORMAT not in finding.message:
        return False
    same = same_file(match.group(1)) == same_file(reference.resolved)
    return same and finding.prim_path == str(reference.prim)


def binding_target(finding: Finding) -> Sdf.Path | None:
    """The material an InvalidResourcePath finding names, None for any other finding."""
    if finding.code != INVALID_BINDING:
        return None
    match = _TARGET_IN_MESSAGE.search(finding.message)
    if match is None or not Sdf.Path.IsValidPathString(match.group(1)):
        return None
    return Sdf.Path(match.group(1))


def _generic(facts: StageFacts) -> list[FormatReference]:
    """Resolving references to unreadable formats usdwear has no reader for (not ``.mtlx``)."""
    return [r for r in references(facts) if r.resolved and r.extension != "mtlx"]


def covered_by_format_warning(facts: StageFacts, finding: Finding) -> bool:
    """True for a built-in finding that only says this USD build has no plugin for the format
    of a file that is there (``WearFileFormatUnavailable`` reports it instead): the
    reference's composition error, and a binding to a material under the prim that
    reference would fill (usdwear cannot read such a file to tell a typo apart)."""
    if finding.code not in (COMPOSITION_ERROR, INVALID_BINDING):
        return False
    generic = _generic(facts)
    if not generic:
        return False
    target = binding_target(finding)
    if target is None:
        return any(is_composition_error_on(finding, r) for r in generic)
    return any(target.HasPrefix(r.prim) for r in generic)


def _check_unavailable(facts: StageFacts) -> Iterator[Finding]:
    by_extension: dict[str, list[FormatReference]] = {}
    for reference in _generic(facts):
        by_extension.setdefault(reference.extension, []).append(reference)
    version = ".".join(str(part) for part in Usd.GetVersion())
    for extension, found in sorted(by_extension.items()):
        files = sorted({r.resolved for r in found})
        prims = sorted({str(r.prim) for r in found})
        yield Finding(
            STAGE_SITE,
            "WearFileFormatUnavailable",
            f"this USD build ({version}) has no {plugin_for(extension)} file-format plugin: "
            f"{len(files)} .{extension} file(s) referenced from {len(prims)} prim(s) exist but "
            f"compose nothing here, so what they bring was not validated: "
            f"{', '.join(files)}. USD's CompositionError on them and InvalidResourcePath on "
            f"bindings into them are left out; validate with a USD build that has "
            f"{plugin_for(extension)} to check them",
            WARNING,
            "WearFileFormatUnavailable",
        )


RULES = [
    Rule(
        "WearFileFormatUnavailable",
        WARNING,
        "A reference or payload names a file that exists but whose format this USD build has "
        "no plugin for (an .abc without usdAbc, a .drc without usdDraco): it composes nothing "
        "here, so what it brings is not validated. One finding per missing plugin, naming it "
        "and the files. USD's own CompositionError on those references and InvalidResourcePath "
        "on bindings into them are left out (the asset is not broken; this machine cannot "
        "read it); a reference that does not resolve stays USD's error. (.mtlx documents are "
        "read by usdwear itself: WearMtlxReadDirectly.)",
        _check_unavailable,
    ),
]
