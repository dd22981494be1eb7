"""What a check reports: :class:`Finding`, and :class:`Rule`, a check with a stable code.

A rule reads the stage *as currently composed* (the command switches ``wearStory`` variants
between passes, see :mod:`usdwear.validate.registry`) and yields findings. It never raises for
content problems: a setting out of range, a missing file or a broken mesh is a finding; a rule
that raises anyway is reported as one (:func:`rule_failure`) instead of stopping CI.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from usdwear.validate.facts import StageFacts

log = logging.getLogger(__name__)

ERROR = "error"
WARNING = "warning"
INFO = "info"
SEVERITIES = (ERROR, WARNING, INFO)

#: stage-level findings use the pseudo-root path
STAGE_SITE = "/"
#: code of the finding a rule that raised internally is reported as
RULE_FAILED = "WearValidatorFailed"


@dataclass(frozen=True)
class Finding:
    """One problem found by a rule (or a built-in USD validator).

    Attributes
    ----------
    prim_path : str
        Prim or property path the problem is at (``/`` for the stage, a layer identifier for
        layer-level findings of built-in validators).
    code : str
        Stable code (``WearMissingUVs``; for built-in validators the USD error identifier,
        e.g. ``usdShadeValidators:NormalMapTextureValidator.NonCompliantBiasAndScale``).
    message : str
        One line naming the attribute, the value and the fix.
    severity : str
        ``error``, ``warning`` or ``info``.
    rule : str
        The rule or validator that reported it (``WearMissingUVs``,
        ``usdShadeValidators:NormalMapTextureValidator``).
    contexts : tuple of str
        Where it was seen: ``""`` = the stage as opened, ``</Root>{wearStory=busy}`` = with
        that variant selected, prefixed by the stage file when several stages were validated.
    """

    prim_path: str
    code: str
    message: str
    severity: str = ERROR
    rule: str = ""
    contexts: tuple[str, ...] = ()

    def key(self) -> tuple[str, str, str, str]:
        return (self.prim_path, self.code, self.message, self.severity)

    def as_dict(self) -> dict:
        return {
            "prim_path": self.prim_path,
            "code": self.code,
            "message": self.message,
            "severity": self.severity,
            "rule": self.rule,
            "contexts": list(self.contexts),
        }


@dataclass(frozen=True)
class Rule:
    """A validation rule: a stable code, a severity, a description and a check.

    ``check(facts)`` yields ``(prim_path, message)`` pairs, or full :class:`Finding` objects
    when a finding needs another code or severity (the geometry rules).
    """

    code: str
    severity: str
    description: str
    check: Callable[[StageFacts], Iterable[tuple[str, str] | Finding]] = field(repr=False)

    def run(self, facts: StageFacts) -> list[Finding]:
        """Every finding of this rule on the stage of ``facts``; never raises."""
        found = []
        try:
            for item in self.check(facts):
                if isinstance(item, Finding):
                    found.append(item)
                else:
                    path, message = item
                    found.append(Finding(str(path), self.code, message, self.severity, self.code))
        except Exception as error:  # a bug in a rule is a finding, not a crash of CI
            log.debug("rule %s raised", self.code, exc_info=True)
            found.append(rule_failure(self.code, error))
        return found


def rule_failure(rule: str, error: BaseException) -> Finding:
    """The finding that stands for a rule or validator that raised instead of reporting."""
    return Finding(
        STAGE_SITE,
        RULE_FAILED,
        f"validator {rule} raised {type(error).__name__}: {error}; its checks did not run "
        "(please report this with the stage)",
        ERROR,
        rule,
    )
