"""Hand edits of an overlay: ``shot.wear.usda`` is usdwear's output, rewritten whole by every
run that authors it, so an opinion someone adds or changes there by hand cannot survive. It
is not dropped without a word:

- every overlay usdwear writes carries the sha256 of its own content in
  ``customLayerData.usdwear.layerDigest`` (:func:`stamp`, over the layer as text, the digest
  itself left out);
- before a run replaces an overlay, :func:`find_hand_edits` hashes the one on disk again. A
  different digest means someone edited it since usdwear wrote it: the run keeps its bytes as
  ``<overlay>.edited``, and the warning names the opinions it drops (prims and properties the
  new overlay lacks or authors differently, up to :data:`NAMED`) and where they belong instead:
  the source layer, or a stronger layer that sublayers the overlay.

An overlay without a digest (an older usdwear's) is not judged.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

from pxr import Sdf

from usdwear.output import contract

#: customLayerData.usdwear key of the overlay's own content digest
DIGEST_KEY = "layerDigest"
#: the hand-edited bytes are kept beside the overlay under this suffix
EDITED_SUFFIX = ".edited"
#: at most this many opinions are named in the warning
NAMED = 8


def _provenance(layer: Sdf.Layer) -> dict:
    return dict(dict(layer.customLayerData).get(contract.PROVENANCE_KEY, {}) or {})


def layer_digest(layer: Sdf.Layer) -> str:
    """sha256 hex of ``layer`` as usda text, its own digest entry left out."""
    copy = Sdf.Layer.CreateAnonymous(".usda")
    copy.TransferContent(layer)
    data = dict(copy.customLayerData)
    provenance = _provenance(copy)
    if DIGEST_KEY in provenance:
        del provenance[DIGEST_KEY]
        data[contract.PROVENANCE_KEY] = provenance
        copy.customLayerData = data
    return hashlib.sha256(copy.ExportToString().encode("utf-8")).hexdigest()


def stamp(layer: Sdf.Layer) -> None:
    """Record ``layer``'s content digest in its customLayerData (call it last)."""
    digest = layer_digest(layer)
    data = dict(layer.customLayerData)
    data[contract.PROVENANCE_KEY] = {**_provenance(layer), DIGEST_KEY: digest}
    layer.customLayerData = data


def edited_by_hand(on_disk: Sdf.Layer | None) -> bool:
    """Whether the overlay on disk differs from what usdwear wrote (False without a digest)."""
    if on_disk is None:
        return False
    recorded = _provenance(on_disk).get(DIGEST_KEY)
    return bool(recorded) and recorded != layer_digest(on_disk)


def _value(spec) -> object:
    if isinstance(spec, Sdf.AttributeSpec):
        samples = {
            t: spec.layer.QueryTimeSample(spec.path, t)
            for t in spec.layer.ListTimeSamplesForPath(spec.path)
        }
        return (spec.default, samples, list(spec.connectionPathList.GetAddedOrExplicitItems()))
    if isinstance(spec, Sdf.RelationshipSpec):
        return list(spec.targetPathList.GetAddedOrExplicitItems())
    return None


def _differences(on_disk: Sdf.Layer, new: Sdf.Layer) -> list[str]:
    """The prims and properties ``on_disk`` holds that ``new`` lacks (``added``) or authors
    with another value (``changed``), texture file paths aside (usdwear renames those)."""
    found = []

    def visit(path: Sdf.Path) -> None:
        if not (path.IsPrimPath() or path.IsPrimPropertyPath()):
            return
        spec = on_disk.GetObjectAtPath(path)
        other = new.GetObjectAtPath(path)
        if other is None:
            found.append(f"<{path}> (added)")
            return
        if path.IsPropertyPath():
            mine = _value(spec)
            if isinstance(spec, Sdf.AttributeSpec) and isinstance(spec.default, Sdf.AssetPath):
                return  # a texture path: a new hash is a new name, not an edit
            if mine != _value(other):
                found.append(f"<{path}> (changed)")

    on_disk.Traverse(Sdf.Path.absoluteRootPath, visit)
    return sorted(set(found))


def find_hand_edits(overlay: Path, on_disk: Sdf.Layer | None, new: Sdf.Layer) -> str | None:
    """The warning for an overlay edited by hand since usdwear wrote it (its bytes are kept
    as ``<overlay>.edited`` first), or None if it was not."""
    if not edited_by_hand(on_disk):
        return None
    overlay = Path(overlay)
    kept = overlay.with_name(overlay.name + EDITED_SUFFIX)
    shutil.copyfile(overlay, kept)
    named = _differences(on_disk, new)
    listed = ", ".join(named[:NAMED]) + (
        f" and {len(named) - NAMED} more" if len(named) > NAMED else ""
    )
    what = f"these opinions are dropped: {listed}" if named else "the edit is dropped"
    return (
        f"{overlay} was edited by hand since usdwear wrote it; usdwear rewrites it whole on "
        f"every run, so {what}. The edited file is kept as {kept.name}: author them in the "
        "source layer, or in a stronger layer that sublayers the overlay"
    )
