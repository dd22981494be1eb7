"""Rules on the ``.mtlx`` documents a stage references (``references = @look.mtlx@</MaterialX>``,
or ``@look.mtlx@</MaterialX/Materials>`` as the public chess set's looks do: the layout usdMtlx
gives a document).

usd-core ships no usdMtlx file-format plugin: such a reference composes nothing there, and
USD's own validators then report the reference as a composition error and the binding to a
material inside it as invalid, although the asset is fine and usdwear reads the document with
the ``materialx`` package. In a USD build without that plugin those two built-in findings are
replaced by one note for the stage naming the plugin and the documents
(``WearMtlxReadDirectly``, :func:`covered_by_mtlx_note`; other formats without a plugin:
:mod:`usdwear.validate.formats`); a document that does not resolve is an error
(``WearMtlxUnresolved``) in every build, and a binding to a material the document does not
have stays USD's finding.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from typing import NamedTuple

import MaterialX as mx
from pxr import Sdf, Usd

from usdwear.files.assets import read_asset
from usdwear.source.usd_network import MTLX_EXTENSION, resolve_asset
from usdwear.validate import formats
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import ERROR, INFO, STAGE_SITE, Finding, Rule

#: where usdMtlx puts a document's materials: ``/MaterialX/Materials/<name>``, the document
#: read as the layer of a ``/MaterialX`` prim; a reference maps its target prim (``/MaterialX``,
#: ``/MaterialX/Materials``; none: the default prim, ``/MaterialX``) onto the referencing prim
MATERIALS_SCOPE = "Materials"
MTLX_ROOT = Sdf.Path("/MaterialX")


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
    return formats.readable_extension(MTLX_EXTENSION.lstrip("."))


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


def material_paths(reference: MtlxReference) -> set[Sdf.Path]:
    """Where the document's materials compose on the stage where usdMtlx reads it: each
    ``/MaterialX/Materials/<name>`` under the reference's target prim, moved onto the
    referencing prim."""
    target = MTLX_ROOT if reference.target.isEmpty else reference.target
    found = set()
    for name in reference.materials:
        inside = MTLX_ROOT.AppendChild(MATERIALS_SCOPE).AppendChild(name)
        if inside.HasPrefix(target):
            found.add(inside.ReplacePrefix(target, reference.prim))
    return found


def _readable(facts: StageFacts) -> list[MtlxReference]:
    """References that resolve to a readable document, to a prim of usdMtlx's layout."""
    return [
        r
        for r in _references(facts)
        if r.resolved and r.materials and (r.target.isEmpty or r.target.HasPrefix(MTLX_ROOT))
    ]


def _references(facts: StageFacts) -> list[MtlxReference]:
    return facts.per_pass("mtlx_references", lambda: mtlx_references(facts.stage))


def covered_by_mtlx_note(facts: StageFacts, finding: Finding) -> bool:
    """True for a built-in finding that only says this USD build cannot compose a ``.mtlx``
    reference that resolves (and that :data:`RULES`' note reports instead): the reference's
    composition error ("Cannot determine file format"), and a binding to a material the
    referenced document has, where usdMtlx would compose it (a typo stays USD's finding)."""
    codes = (formats.COMPOSITION_ERROR, formats.INVALID_BINDING)
    if usd_reads_mtlx() or finding.code not in codes:
        return False
    readable = _readable(facts)
    target = formats.binding_target(finding)
    if target is None:
        return any(formats.is_composition_error_on(finding, r) for r in readable)
    return any(target in material_paths(r) for r in readable)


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
    readable = _readable(facts)
    if not readable:
        return
    files = sorted({r.resolved for r in readable})
    prims = {str(r.prim) for r in readable}
    version = ".".join(str(part) for part in Usd.GetVersion())
    yield Finding(
        STAGE_SITE,
        "WearMtlxReadDirectly",
        f"this USD build ({version}) has no {formats.plugin_for('mtlx')} file-format plugin "
        f"(usd-core has none): {len(files)} MaterialX document(s) referenced from "
        f"{len(prims)} prim(s) compose nothing here: {', '.join(files)}. usdwear reads them "
        "with the materialx package; USD's CompositionError on those references and "
        "InvalidResourcePath on bindings to materials they have are left out of this report "
        "(an environment note, not a problem of the asset)",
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
        "MaterialX file-format plugin (usdMtlx): usdwear reads the document with the materialx "
        "package. One note for the stage names the plugin and the documents; USD's own "
        "CompositionError on the references and InvalidResourcePath on bindings to materials "
        "the documents have are left out (they say only that this build cannot compose them).",
        _check_read_directly,
    ),
]
