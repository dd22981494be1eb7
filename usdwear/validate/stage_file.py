"""``validate_file``: a stage file (and the overlay beside it) validated, the findings of every
pass merged into one :class:`~usdwear.validate.report.Report` (the public API is
:mod:`usdwear.validate`)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from usdwear.output import contract
from usdwear.schema import settings as wear_settings
from usdwear.source import memo
from usdwear.usd.stage_io import open_stage
from usdwear.validate.findings import ERROR, WARNING, Finding
from usdwear.validate.registry import builtin_validator_names, validate_stage
from usdwear.validate.report import Report
from usdwear.validate.rules import RULES


def overlay_beside(path: str | os.PathLike) -> Path | None:
    """The overlay ``usdwear process`` writes for a source stage, if it exists.

    That is :func:`usdwear.output.contract.default_overlay_path`: the same suffix as the source
    (``cube.usd`` -> ``cube.wear.usd``, ``shot.usdc`` -> ``shot.wear.usdc``). None when there is
    no such file, or when it is ``path`` itself.
    """
    path = Path(path)
    candidate = contract.default_overlay_path(path)
    if not candidate.is_file() or os.path.realpath(candidate) == os.path.realpath(path):
        return None
    return candidate


def _no_overlay_beside(path: Path, stage) -> list[Finding]:
    """A warning per wear root of a source stage that has no overlay beside it and no input
    error: WearAPI is there, so it is meant to be processed, yet validate would pass it without
    a word about the output (issue 25). A warning, not an error: CI may validate sources
    before process runs; ``--strict`` makes it fail."""
    if contract.PROVENANCE_KEY in stage.GetRootLayer().customLayerData:
        return []  # an overlay itself
    expected = contract.default_overlay_path(path)
    return [
        Finding(
            str(root.GetPath()),
            "WearOutputMissing",
            f"WearAPI is applied here but there is no overlay beside the stage "
            f"({expected.name}): run usdwear process {path.name}, or validate the overlay "
            "where it was written (-o)",
            WARNING,
            "WearOutputMissing",
        )
        for root in wear_settings.find_wear_roots(stage)
    ]


def validate_file(
    path: str | os.PathLike,
    *,
    codes: Sequence[str] | None = None,
    builtins: bool = True,
    strict: bool = False,
    variants: bool = True,
) -> Report:
    """Validate a source stage (and its overlay beside it, if any) or an overlay stage.

    A source stage gets the input checks (and the built-in validators); when the overlay
    ``process`` writes for it (:func:`overlay_beside`: ``<stem>.wear<suffix>``) exists beside
    it, the overlay is validated too, so stale or incomplete output is reported. An overlay
    stage (root layer ``customLayerData`` holds ``usdwear``) composes its source, so one
    stage covers both.

    Raises
    ------
    StageError
        A stage cannot be opened (the CLI exits 2).
    KeyError
        ``codes`` names an unknown rule.
    """
    path = Path(path)
    stage = open_stage(path)
    targets = [(path, stage)]
    overlay = overlay_beside(path)
    if overlay is not None and contract.PROVENANCE_KEY not in stage.GetRootLayer().customLayerData:
        targets.append((overlay, open_stage(overlay)))
    label_files = len(targets) > 1
    merged: dict[tuple, Finding] = {}
    shared: dict = {}  # the overlay composes the source: what reads only the source, once
    with memo.reading_once():  # a .mtlx or texture many meshes read: once in the run
        found = [
            finding
            for target_path, target in targets
            for finding in validate_stage(
                target,
                codes=codes,
                builtins=builtins,
                variants=variants,
                label=str(target_path) if label_files else "",
                shared=shared,
            )  # fmt: skip
        ]
    for finding in found:
        key = finding.key()
        if key in merged:
            contexts = merged[key].contexts + tuple(
                c for c in finding.contexts if c not in merged[key].contexts
            )
            finding = Finding(
                finding.prim_path, finding.code, finding.message, finding.severity,
                finding.rule, contexts,
            )  # fmt: skip
        merged[key] = finding
    wanted = codes is None or "WearOutputMissing" in codes
    if len(targets) == 1 and wanted and not any(f.severity == ERROR for f in merged.values()):
        # inputs process would take, and no output: say so (inputs with errors come first)
        for finding in _no_overlay_beside(path, stage):
            merged[finding.key()] = finding
    ran = (
        tuple(codes)
        if codes is not None
        else tuple(RULES) + (tuple(builtin_validator_names()) if builtins else ())
    )
    return Report(
        stages=tuple(str(p) for p, _ in targets),
        findings=tuple(merged.values()),
        rules=ran,
        strict=strict,
    )
