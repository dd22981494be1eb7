"""Validation reports: human text, JSON and JUnit XML (standard library only).

All three carry the same findings. JUnit has one ``testcase`` per (rule, site), named
``<code> <site>`` with the code as ``classname``: a failing one
holds one ``<failure>`` (errors, and warnings under ``--strict``) or, for warnings otherwise,
a ``<system-out>`` note, so GitLab and Jenkins list every problem by rule and prim. A clean
run still has one passing testcase per rule that ran, so CI shows what was checked.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

from usdwear.errors import EXIT_CONTENT, EXIT_OK
from usdwear.json_output import document
from usdwear.validate.findings import ERROR, INFO, STAGE_SITE, WARNING, Finding

#: name of the JUnit ``testsuites`` element
JUNIT_SUITE = "usdwear.validate"


@dataclass(frozen=True)
class Report:
    """The result of validating one or more stages.

    Attributes
    ----------
    stages : tuple of str
        The stage files validated (the source and its overlay when both were checked).
    findings : tuple of Finding
    rules : tuple of str
        Codes / validator names that ran.
    strict : bool
        Warnings count as failures.
    """

    stages: tuple[str, ...]
    findings: tuple[Finding, ...]
    rules: tuple[str, ...]
    strict: bool = False

    def counts(self) -> dict[str, int]:
        counts = {ERROR: 0, WARNING: 0, INFO: 0}
        for finding in self.findings:
            counts[finding.severity] += 1
        return counts

    def failing(self, finding: Finding) -> bool:
        return finding.severity == ERROR or (self.strict and finding.severity == WARNING)

    @property
    def passed(self) -> bool:
        return not any(self.failing(finding) for finding in self.findings)

    def as_dict(self) -> dict:
        return {
            "stages": list(self.stages),
            "passed": self.passed,
            "strict": self.strict,
            "counts": self.counts(),
            "rules": list(self.rules),
            "findings": [finding.as_dict() for finding in self.findings],
        }


def _where(finding: Finding) -> str:
    """Contexts worth printing: nothing when the finding shows in the stage as opened."""
    if not finding.contexts or any("{" not in context for context in finding.contexts):
        return ""
    return " [" + "; ".join(finding.contexts) + "]"


def format_text(report: Report) -> str:
    """``<prim path> CODE: message`` lines (severity-tagged warnings) and a summary line."""
    lines = []
    for finding in report.findings:
        tag = "" if finding.severity == ERROR else f" ({finding.severity})"
        lines.append(
            f"<{finding.prim_path}> {finding.code}{tag}: {finding.message}{_where(finding)}"
        )
    counts = report.counts()
    verdict = "passed" if report.passed else "FAILED"
    lines.append(
        f"usdwear validate: {verdict}: {counts[ERROR]} error(s), {counts[WARNING]} warning(s), "
        f"{counts[INFO]} note(s); {len(report.rules)} rule(s) on {', '.join(report.stages)}"
        + (" (strict)" if report.strict else "")
    )
    return "\n".join(lines)


def format_json(report: Report) -> str:
    """The ``validate`` document of :mod:`usdwear.json_output` (``--format json``, ``--json``)."""
    code = EXIT_OK if report.passed else EXIT_CONTENT
    return json.dumps(document("validate", report.as_dict(), code), indent=2, sort_keys=True)


def _junit_site(site: str, report: Report) -> str:
    """How a testcase names its site: ``<prim path>``, a layer (built-in validators) by its
    identifier, the stage files for stage-level findings (the pseudo-root ``/``)."""
    if site == STAGE_SITE:
        return ", ".join(report.stages) or STAGE_SITE
    if site.startswith("/") and not os.path.isfile(site):  # a layer's identifier is its path
        return f"<{site}>"
    return site


def format_junit(report: Report) -> str:
    """JUnit XML: a ``testsuite`` whose testcases are (rule, site) pairs.

    Each testcase has ``classname`` = the rule code (or built-in validator name) and ``name`` =
    ``<code> <site>`` (``WearOutputStale </Asset/WearMaterials/busy/Mesh>``), so CI lists every
    problem by rule and prim; a rule without findings is one passing ``<code> <stage files>``.
    """
    cases: dict[tuple[str, str], list[Finding]] = {}
    for finding in report.findings:
        cases.setdefault((finding.rule or finding.code, finding.prim_path), []).append(finding)
    with_findings = {rule for rule, _ in cases}
    failures = sum(
        1 for found in cases.values() if any(report.failing(finding) for finding in found)
    )
    clean_rules = [rule for rule in report.rules if rule not in with_findings]
    total = len(cases) + len(clean_rules)
    suites = ET.Element("testsuites", name=JUNIT_SUITE, tests=str(total), failures=str(failures))
    suite = ET.SubElement(
        suites,
        "testsuite",
        name=", ".join(report.stages) or JUNIT_SUITE,
        tests=str(total),
        failures=str(failures),
        errors="0",
        skipped="0",
    )
    for (rule, site), found in cases.items():
        case = ET.SubElement(
            suite,
            "testcase",
            classname=rule,
            name=f"{rule} {_junit_site(site, report)}",
            time="0",
        )
        failing = [finding for finding in found if report.failing(finding)]
        if failing:
            failure = ET.SubElement(
                case,
                "failure",
                type=failing[0].code,
                message=f"<{site}> {failing[0].code}: {failing[0].message}",
            )
            failure.text = "\n".join(_junit_line(finding) for finding in found)
        else:
            out = ET.SubElement(case, "system-out")
            out.text = "\n".join(_junit_line(finding) for finding in found)
    for rule in clean_rules:
        ET.SubElement(
            suite,
            "testcase",
            classname=rule,
            name=f"{rule} {_junit_site(STAGE_SITE, report)}",
            time="0",
        )
    ET.indent(suites)
    return ET.tostring(suites, encoding="unicode", xml_declaration=True)


def _junit_line(finding: Finding) -> str:
    return (
        f"{finding.severity}: <{finding.prim_path}> {finding.code}: {finding.message}"
        f"{_where(finding)}"
    )


FORMATTERS = {"text": format_text, "json": format_json, "junit": format_junit}


def parse_json(text: str) -> list[Finding]:
    """Findings back from :func:`format_json` output (for tools and tests)."""
    return [
        Finding(
            item["prim_path"],
            item["code"],
            item["message"],
            item["severity"],
            item["rule"],
            tuple(item["contexts"]),
        )  # fmt: skip
        for item in json.loads(text)["findings"]
    ]


def parse_junit(text: str) -> list[tuple[str, str, str]]:
    """(site, code, severity) of every finding line in :func:`format_junit` output."""
    found = []
    root = ET.fromstring(text)
    for case in root.iter("testcase"):
        holder = case.find("failure")
        if holder is None:
            holder = case.find("system-out")
        if holder is None or not holder.text:
            continue
        for line in holder.text.splitlines():
            severity, _, rest = line.partition(": <")
            site, _, rest = rest.partition("> ")
            code = rest.partition(": ")[0]
            found.append((site, code, severity))
    return found


def summary_counts(findings: Sequence[Finding]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for finding in findings:
        counts[finding.code] = counts.get(finding.code, 0) + 1
    return counts
