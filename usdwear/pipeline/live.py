"""A live ``Usd.Stage`` handed to ``usdwear.process`` by a DCC: where its overlay goes, and its
own view of the overlay, muted while a run reads the asset as authored."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from pxr import Sdf, Usd

from usdwear.errors import UsageError
from usdwear.pipeline import scaleout
from usdwear.pipeline.tasks import ProcessOptions

log = logging.getLogger(__name__)


def source_of(stage: Usd.Stage, options: ProcessOptions) -> Path | None:
    """The file of a live stage's root layer; None (and an output required) if anonymous."""
    if options.dask is not None:  # workers open its files: they must hold the whole stage
        scaleout.check_live_stage(stage)
    root = stage.GetRootLayer()
    if root.anonymous:
        if not options.output:
            raise UsageError(
                f"the stage's root layer {root.identifier} is anonymous (never saved): pass "
                "ProcessOptions(output=PATH) for the overlay, then insert it into the stage's "
                "layer stack (it cannot sublayer an anonymous layer)"
            )
        return None
    if root.dirty:
        log.warning(
            "%s has unsaved changes: the textures follow the stage in memory, but the overlay "
            "sublayers the file on disk; save the layer before rendering the overlay",
            root.identifier,
        )
    return Path(root.realPath or root.identifier)


def mute_overlay(stage: Usd.Stage, overlay: Path) -> str | None:
    """Mute the overlay in a live stage's layer stack, if a DCC put it there to look at the
    wear: the run must read the asset as authored, not its own last output."""
    target = os.path.realpath(overlay)
    for layer in stage.GetLayerStack(includeSessionLayers=True):
        if layer.realPath and os.path.realpath(layer.realPath) == target:
            if layer == stage.GetRootLayer():
                return None  # the overlay is the stage itself: refused just below
            identifier = layer.identifier  # muting releases the layer: read it first
            stage.MuteLayer(identifier)
            return identifier
    return None


def unmute_overlay(stage: Usd.Stage, identifier: str) -> None:
    """Unmute the overlay :func:`mute_overlay` muted, reloaded from what the run wrote."""
    layer = Sdf.Layer.Find(identifier)
    if layer is not None:
        layer.Reload()
    stage.UnmuteLayer(identifier)
