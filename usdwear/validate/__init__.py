"""``usdwear validate``: named, CI-friendly checks of wear inputs and process output.

Public API::

    from usdwear.validate import validate_file, validate_stage, RULES, register_validators
    report = validate_file("shot.usda", strict=True)      # source (+ shot.wear.usda if present)
    findings = validate_stage(stage, codes=["WearMissingUVs"])

Rules live in :mod:`~usdwear.validate.rules` (gathered from ``settings_rules``,
``usage_rules``, ``geometry_rules``, ``output_rules`` and ``texture_rules``, named after what
they check; :mod:`~usdwear.validate.findings` and :mod:`~usdwear.validate.facts` are what they
share), their registration in USD's ``UsdValidation.ValidationRegistry`` (keyword ``usdwear``)
and the variant-by-variant runner in :mod:`~usdwear.validate.registry`, reports in
:mod:`~usdwear.validate.report`. What ``process`` writes is checked by
:mod:`usdwear.output.contract` and :mod:`usdwear.pipeline.provenance`, never by names of
validate's own.
"""

from __future__ import annotations

import importlib

#: public name -> the module that defines it. Loaded on first use (PEP 562), so that
#: ``usdwear process`` building its command line (which registers the validate command) does not
#: import every rule: 1.3 s of a warm run's start
_PUBLIC = {
    "KEYWORD": "usdwear.validate.registry",
    "RULES": "usdwear.validate.rules",
    "Finding": "usdwear.validate.findings",
    "Report": "usdwear.validate.report",
    "Rule": "usdwear.validate.findings",
    "builtin_validator_names": "usdwear.validate.registry",
    "overlay_beside": "usdwear.validate.stage_file",
    "register_validators": "usdwear.validate.registry",
    "validate_file": "usdwear.validate.stage_file",
    "validate_stage": "usdwear.validate.registry",
    "validator_name": "usdwear.validate.registry",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'usdwear.validate' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
