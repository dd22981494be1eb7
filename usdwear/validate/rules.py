"""The usdwear validation rules: every :class:`Rule`, by code, in report order.

The rules live with what they check:

- :mod:`~usdwear.validate.settings_rules`: the wear schema and its ``wear:*`` settings;
- :mod:`~usdwear.validate.source_rules`: the asset's own material where it wears
  (``wear:finish`` / ``wear:underMaterial = bound``);
- :mod:`~usdwear.validate.mtlx_rules`: the ``.mtlx`` documents the stage references;
- :mod:`~usdwear.validate.formats`: references to files this USD build has no file-format
  plugin for (an environment finding, not the asset's error);
- :mod:`~usdwear.validate.usage_rules`: the usage maps a bake would read;
- :mod:`~usdwear.validate.geometry_rules`: UV layout, edge topology and what extraction for a
  bake says of each wear mesh (the codes of :data:`usdwear.usd.geometry.GEOMETRY_CODES`,
  shared with ``usdwear process``);
- :mod:`~usdwear.validate.output_rules`: what ``process`` wrote: present, complete, fresh,
  made with the stage's own settings;
- :mod:`~usdwear.validate.texture_rules`: how each generated texture shader decodes its file;
- :mod:`~usdwear.validate.time_rules`: the overlay's time metadata is still the source's.

All read one :class:`~usdwear.validate.facts.StageFacts` per stage and report
:class:`~usdwear.validate.findings.Finding` objects. Codes are stable identifiers (tests and CI
filters match them, never the wording).
"""

from __future__ import annotations

from usdwear.validate import (
    formats,
    geometry_rules,
    mtlx_rules,
    output_rules,
    settings_rules,
    source_rules,
    texture_rules,
    time_rules,
    usage_rules,
)
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import (
    ERROR,
    INFO,
    RULE_FAILED,
    SEVERITIES,
    STAGE_SITE,
    WARNING,
    Finding,
    Rule,
    rule_failure,
)

__all__ = [
    "ERROR",
    "INFO",
    "RULES",
    "RULE_FAILED",
    "SEVERITIES",
    "STAGE_SITE",
    "WARNING",
    "Finding",
    "Rule",
    "StageFacts",
    "all_rules",
    "rule_failure",
]


def all_rules() -> list[Rule]:
    """Every usdwear rule, in report order (inputs, geometry, output)."""
    return [
        *settings_rules.RULES,
        *source_rules.RULES,
        *mtlx_rules.RULES,
        *formats.RULES,
        *usage_rules.RULES,
        *geometry_rules.MESH_RULES,
        *geometry_rules.EXTRACTION_RULES,
        *output_rules.RULES,
        *texture_rules.RULES,
        *time_rules.RULES,
    ]


RULES: dict[str, Rule] = {rule.code: rule for rule in all_rules()}
