"""Rules on the overlay's time metadata: it must still be the source's.

``process`` copies the source root layer's ``timeCodesPerSecond``, ``framesPerSecond`` and
start/end time codes into the overlay, whose root layer is the stronger one: opened through
the overlay, a stage plays at the overlay's rate. A source edited afterwards (a shot re-timed
from 24 to 30 fps) would be masked by the old values, and an aging story's texture samples
would land on other frames than the ones the shot shows.
"""

from __future__ import annotations

from collections.abc import Iterator

from pxr import Sdf

from usdwear.output import contract
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import STAGE_SITE, WARNING, Rule


def _source_layer(overlay: Sdf.Layer) -> Sdf.Layer | None:
    """The source layer the overlay sublayers (its provenance names it), if it opens."""
    provenance = overlay.customLayerData.get(contract.PROVENANCE_KEY) or {}
    source = provenance.get("source") or ""
    if not source:
        return None
    return Sdf.Layer.FindOrOpen(overlay.ComputeAbsolutePath(source))


def _check_time_metadata(facts: StageFacts) -> Iterator[tuple[str, str]]:
    if not facts.is_overlay():
        return
    overlay = facts.stage.GetRootLayer()
    source = _source_layer(overlay)
    if source is None:
        return  # the missing source is the output rules' finding
    for key in contract.TIME_METADATA:
        mine = overlay.pseudoRoot.GetInfo(key) if overlay.pseudoRoot.HasInfo(key) else None
        theirs = source.pseudoRoot.GetInfo(key) if source.pseudoRoot.HasInfo(key) else None
        if mine != theirs:
            yield (
                STAGE_SITE,
                f"the overlay's {key} is {mine if mine is not None else 'not authored'}, the "
                f"source's {theirs if theirs is not None else 'not authored'}: opened through "
                "the overlay, the stage plays with the overlay's (and an aging story's texture "
                "samples land on those frames). Fix: run usdwear process again (it copies the "
                "source's time metadata)",
            )


RULES = [
    Rule(
        "WearOutputTimeMetadata",
        WARNING,
        "The overlay's time metadata (timeCodesPerSecond, framesPerSecond, startTimeCode, "
        "endTimeCode) differs from its source's: the overlay's root layer is the stronger one, "
        "so a re-timed source is masked and an aging story's texture samples land on other "
        "frames. Fix: run usdwear process again.",
        _check_time_metadata,
    ),
]
