"""Rules on the ``.mtlx`` documents a stage references (``references = @look.mtlx@</MaterialX>``,
the layout usdMtlx gives a document, as public assets such as the chess set's pieces use).

usd-core ships no usdMtlx file-format plugin: such a reference composes nothing there, and
USD's own validators then report the reference as a composition error and the binding to a
material inside it as invalid, although the asset is fine and usdwear reads the document with
the ``materialx`` package. In a USD build without that plugin those two built-in findings are
replaced by one note per document (``WearMtlxReadDirectly``, :func:`covered_by_mtlx_note`); a
document that does not resolve at all is an error (``WearMtlxUnresolved``) in every build.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Iterator
from typing import NamedTuple

import MaterialX as mx
from pxr import Sdf, Usd

from usdwear.files.assets import read_asset
from usdwear.source.usd_network import MTLX_EXTENSION, resolve_asset
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import ERROR, INFO, Finding, Rule

#: the built-in findings a .mtlx reference gives in a USD build that cannot read it
_COMPOSITION_ERROR = "usdValidation:CompositionErrorTest.CompositionError"
_INVALID_BINDING = "usdShadeValidators:MaterialBindingCollectionValidator.InvalidResourcePath"
#: the asset a composition error names: a file, or a file in a package (``p.usdz[look.mtlx]``)
_ASSET_IN_MESSAGE = re.compile(r"@([^@]+\.mtlx\]*)(?::SDF_FORMAT_ARGS:[^@]*)?@", re.IGNORECASE)
#: where usdMtlx puts a document's materials: ``<referenced prim>/Materials/<name>``, the
#: document read as the layer of a ``/MaterialX`` prim
MATERIALS_SCOPE = "Materials"
MTLX_ROOT = Sdf.Path("/MaterialX")
_TARGET_IN_MESSAGE = re.compile(r"invalid material <([^>]+)>")


class MtlxReference(NamedTuple):
    """A reference to a ``.mtlx`` document authored on ``prim`` in ``layer``."""

    prim: Sdf.Path
    authored: str
    layer: str
    resolved: str  # '' when it does not resolve
    target: Sdf.Path  # the referenced prim ('' : the default prim)
    materials: frozenset  # names of the document's materials (empty if it cannot be read)


@functools.cache
def usd_reads_mtlx() -> bool:
    """Whether this USD build has a file format for ``.mtlx`` (usd-core has none)."""
    return Sdf.FileFormat.FindByExtension("mtlx") is not None


def mtlx_references(stage: Usd.Stage) -> list[MtlxReference]:
    """Every ``.mtlx`` reference of the composed stage (instance proxies included), in
    traversal order, each resolved through Ar against the layer that authors it."""
    found: dict[tuple, MtlxReference] = {}
    parsed: dict[str, frozenset] = {}  # a document many prims reference is read once
    predicate = Usd.TraverseInstanceProxies(Usd.PrimAllPrimsPredicate)
    for prim in Usd.PrimRange.Stage(stage, predicate):
        for spec in prim.GetPrimStack():
            if not spec.HasInfo("references"):
                continue
            for reference in spec.GetInfo("references").ApplyOperations([]):
                asset = reference.assetPath
                if not asset.rstrip("]").lower().endswith(MTLX_EXTENSION):
                    continue
                key = (str(prim.GetPath()), asset, spec.layer.identifier)
                if key not in found:
                    resolved = resolve_asset(spec.layer, asset) or ""
                    if resolved and resolved not in parsed:
                        parsed[resolved] = document_materials(resolved)
                    found[key] = MtlxReference(
                        prim.GetPath(), asset, spec.layer.identifier, resolved, reference.primPath,
                        parsed.get(resolved, frozenset()),
                    )  # fmt: skip
    return list(found.values())


def document_materials(resolved: str) -> frozenset:
    """Names of the materials of the ``.mtlx`` document ``resolved`` (read through Ar; empty
    when it cannot be read)."""
    document = mx.createDocument()
    try:
        mx.readFromXmlString(document, read_asset(resolved).data.decode("utf-8"))
    except Exception:  # noqa: BLE001 - MaterialX raises its own types; unreadable: no names
        return frozenset()
    return frozenset(m.getName() for m in document.getMaterialNodes())


def _readable(facts: StageFacts) -> list[MtlxReference]:
    """References that resolve, to the document's root as usdMtlx lays it out."""
    return [
        r
        for r in _references(facts)
        if r.resolved and (r.target.isEmpty or r.target == MTLX_ROOT) and r.materials
    ]


def _references(facts: StageFacts) -> list[MtlxReference]:
    return facts.per_pass("mtlx_references", lambda: mtlx_references(facts.stage))


def covered_by_mtlx_note(facts: StageFacts, finding: Finding) -> bool:
    """True for a built-in finding that only says this USD build cannot compose a ``.mtlx``
    reference that resolves (and that :data:`RULES`' note reports instead): the reference's
    composition error, and a binding to a material inside the referenced document."""
    if usd_reads_mtlx() or finding.code not in (_COMPOSITION_ERROR, _INVALID_BINDING):
        return False
    readable = _readable(facts)
    if finding.code == _COMPOSITION_ERROR:
        match = _ASSET_IN_MESSAGE.search(finding.message)
        if match is None:
            return False
        named = _same_file(match.group(1))
        return any(
            _same_file(r.resolved) == named and str(r.prim) == finding.prim_path for r in readable
        )
    match = _TARGET_IN_MESSAGE.search(finding.message)
    if match is None or not Sdf.Path.IsValidPathString(match.group(1)):
        return False
    # a binding to a material the document has, where usdMtlx would put it (a typo stays)
    target = Sdf.Path(match.group(1))
    return any(
        target.GetParentPath() == r.prim.AppendChild(MATERIALS_SCOPE) and target.name in r.materials
        for r in readable
    )


def _same_file(path: str) -> str:
    """``path`` comparable with another spelling of it (a package path is kept as written)."""
    return path if path.endswith("]") else os.path.realpath(path)


def _check_unresolved(facts: StageFacts) -> Iterator[tuple[str, str]]:
    for reference in _references(facts):
        if not reference.resolved:
            yield (
                reference.prim,
                f"references the MaterialX document @{reference.authored}@ (in "
                f"{reference.layer}), which does not resolve: the materials inside it do not "
                "exist, so every renderer and usdwear (wear:finish = bound) fall back to "
                "defaults. Fix: the path, or the asset search paths",
            )


def _check_read_directly(facts: StageFacts) -> Iterator[Finding]:
    if usd_reads_mtlx():
        return
    for reference in _readable(facts):
        yield Finding(
            str(reference.prim),
            "WearMtlxReadDirectly",
            f"references the MaterialX document {reference.resolved}: this USD build has no "
            "MaterialX file-format plugin (usd-core), so it composes nothing there; usdwear "
            "reads the document with the materialx package, and USD's composition and binding "
            "findings on it are left out of this report",
            INFO,
            "WearMtlxReadDirectly",
        )


RULES = [
    Rule(
        "WearMtlxUnresolved",
        ERROR,
        "A reference to a .mtlx MaterialX document does not resolve (through the asset "
        "resolver, relative to the layer that authors it). The materials it should bring do "
        "not exist: renderers show defaults, and a wear finish or under-material read from it "
        "(bound) uses UsdPreviewSurface defaults. Fix: the path or the search paths.",
        _check_unresolved,
    ),
    Rule(
        "WearMtlxReadDirectly",
        INFO,
        "A .mtlx document is referenced and resolves, but this USD build (usd-core) has no "
        "MaterialX file-format plugin: usdwear reads the document with the materialx package. "
        "USD's own CompositionError on the reference and InvalidResourcePath on bindings into "
        "it are left out (they say only that this build cannot compose it).",
        _check_read_directly,
    ),
]
