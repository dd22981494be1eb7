"""usdwear rules as validators in USD's own registry, and the runner ``usdwear validate`` uses.

:func:`register_validators` registers every rule of :mod:`usdwear.validate.rules` as a stage
validator ``usdwear:<Code>`` with the keyword ``usdwear`` in ``UsdValidation.ValidationRegistry()``
(idempotent: a name the registry already has is skipped, since registering twice fails
silently). So any USD tool can run them::

    from pxr import UsdValidation
    import usdwear.validate
    usdwear.validate.register_validators()
    errors = UsdValidation.ValidationContext(keywords=["usdwear"]).Validate(stage)

Each validator catches whatever its rule raises and reports it as a ``WearValidatorFailed``
error (an exception inside a Python validator would otherwise escape ``Validate()``).

:func:`validate_stage` runs the chosen usdwear validators plus (by default) every built-in
validator, for the stage as opened and then with every ``wearStory`` variant of every wear
root selected. Selections are authored in the session layer and restored afterwards. Passes
are shared between roots: pass *k* selects the *k*-th variant of every root at once (roots are
disjoint prims, so their selections do not interact), which costs as many passes as the
largest variant set, not the sum over roots.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from pxr import Sdf, Sdr, Tf, Usd, UsdShade, UsdUtils, UsdValidation

from usdwear.output import contract
from usdwear.schema import settings as wear_settings
from usdwear.validate.facts import StageFacts, file_input_files
from usdwear.validate.findings import ERROR, INFO, STAGE_SITE, WARNING, Finding, Rule, rule_failure
from usdwear.validate.formats import covered_by_format_warning
from usdwear.validate.mtlx_rules import covered_by_mtlx_note
from usdwear.validate.rules import RULES

log = logging.getLogger(__name__)

#: keyword of every usdwear validator in the USD registry
KEYWORD = "usdwear"
#: prefix of usdwear validator names: ``usdwear:WearMissingUVs``
NAME_PREFIX = "usdwear:"

_SEVERITY_TYPES = {
    ERROR: UsdValidation.ValidationErrorType.Error,
    WARNING: UsdValidation.ValidationErrorType.Warn,
    INFO: UsdValidation.ValidationErrorType.Info,
}


def validator_name(code: str) -> str:
    return NAME_PREFIX + code


# --------------------------------------------------------------------------------------------
# the facts shared between the validators of one pass


class _ActiveFacts:
    """The StageFacts of the stage the runner is validating (None outside a run).

    USD calls each validator with the stage only; the runner publishes its facts here so the
    rules of one pass share one walk of the stage. A validator called on any other stage (a
    user running ``ValidationContext`` directly) builds facts of its own for that call.
    """

    facts: StageFacts | None = None


def _facts_for(stage: Usd.Stage) -> StageFacts:
    active = _ActiveFacts.facts
    if active is not None and active.stage == stage:
        return active
    return StageFacts(stage)


def _to_error(stage: Usd.Stage, finding: Finding) -> UsdValidation.ValidationError:
    path = Sdf.Path(finding.prim_path) if Sdf.Path.IsValidPathString(finding.prim_path) else None
    sites = [UsdValidation.ValidationErrorSite(stage, path or Sdf.Path.absoluteRootPath)]
    return UsdValidation.ValidationError(
        finding.code, _SEVERITY_TYPES[finding.severity], sites, finding.message
    )


def _stage_validator(rule: Rule):
    def validate(stage: Usd.Stage, _time_range=None):
        try:
            findings = rule.run(_facts_for(stage))
        except Exception as error:  # rule.run already catches; this guards the facts
            findings = [rule_failure(rule.code, error)]
        return [_to_error(stage, finding) for finding in findings]

    return validate


def register_rule(rule: Rule, registry: UsdValidation.ValidationRegistry | None = None) -> bool:
    """Register one rule as ``usdwear:<code>``; False if that name was already registered."""
    registry = registry or UsdValidation.ValidationRegistry()
    name = validator_name(rule.code)
    if registry.HasValidator(name):
        return False
    metadata = UsdValidation.ValidatorMetadata(
        name=name,
        doc=rule.description,
        keywords=[KEYWORD],
        schemaTypes=[],
        isTimeDependent=False,
        isSuite=False,
    )
    registry.RegisterStageValidator(metadata, _stage_validator(rule))
    return True


def register_validators(rules: Iterable[Rule] | None = None) -> list[str]:
    """Register every usdwear rule with USD (idempotent); the names of all usdwear validators."""
    registry = UsdValidation.ValidationRegistry()
    chosen = list(rules) if rules is not None else list(RULES.values())
    for rule in chosen:
        register_rule(rule, registry)
    return [validator_name(rule.code) for rule in chosen]


def builtin_validator_names() -> list[str]:
    """Names of every non-usdwear, non-suite validator the registry knows, sorted."""
    registry = UsdValidation.ValidationRegistry()
    return sorted(
        str(meta.name)
        for meta in registry.GetAllValidatorMetadata()
        if not meta.isSuite and KEYWORD not in [str(k) for k in meta.GetKeywords()]
    )


# --------------------------------------------------------------------------------------------
# running


def _site_path(site: UsdValidation.ValidationErrorSite) -> str:
    if site.IsProperty():
        return str(site.GetProperty().GetPath())
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    layer = site.GetLayer()
    return layer.identifier if layer else STAGE_SITE


def _severity(error: UsdValidation.ValidationError) -> str:
    kind = error.GetType()
    if kind == UsdValidation.ValidationErrorType.Error:
        return ERROR
    if kind == UsdValidation.ValidationErrorType.Warn:
        return WARNING
    return INFO


def _from_error(error: UsdValidation.ValidationError) -> list[Finding]:
    validator = error.GetValidator()
    name = str(validator.GetMetadata().name) if validator else ""
    ours = name.startswith(NAME_PREFIX)
    code = str(error.GetName()) if ours else str(error.GetIdentifier())
    rule = name[len(NAME_PREFIX) :] if ours else name
    sites = [_site_path(site) for site in error.GetSites()] or [STAGE_SITE]
    return [Finding(path, code, str(error.GetMessage()), _severity(error), rule) for path in sites]


@dataclass
class _Collector:
    """Findings merged over passes: one per (site, code, message), with every context seen."""

    order: list[tuple] = field(default_factory=list)
    findings: dict[tuple, Finding] = field(default_factory=dict)
    contexts: dict[tuple, list[str]] = field(default_factory=dict)

    def add(self, finding: Finding, context: str) -> None:
        key = finding.key()
        if key not in self.findings:
            self.order.append(key)
            self.findings[key] = finding
            self.contexts[key] = []
        if context not in self.contexts[key]:
            self.contexts[key].append(context)

    def result(self) -> list[Finding]:
        out = []
        for key in self.order:
            base = self.findings[key]
            out.append(
                Finding(
                    base.prim_path, base.code, base.message, base.severity, base.rule,
                    tuple(self.contexts[key]),
                )
            )  # fmt: skip
        return out


#: C++ functions whose TF_WARNINGs a built-in validator also reports as findings (the missing-
#: reference validator's dependency walk): not printed a second time
_ECHOED_BY_FINDINGS = {"_EnqueueDependency"}


def _run_pass(
    context: UsdValidation.ValidationContext,
    facts: StageFacts,
    names: Sequence[str],
    told: set | None = None,
) -> list[Finding]:
    """Findings of one validation pass; ``told``: warnings already shown in this run."""
    told = set() if told is None else told
    _ActiveFacts.facts = facts
    # validators (e.g. the built-in missing-reference one) also print TF_WARNINGs for what they
    # report as findings: collect them instead of printing each twice beside the report
    diagnostics = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        errors = context.Validate(facts.stage)
    except (Tf.ErrorException, RuntimeError, Exception) as error:
        # a foreign Python validator that does not catch its own exceptions
        return [rule_failure(", ".join(names) or "UsdValidation", error)]
    finally:
        _ActiveFacts.facts = None
        for diagnostic in diagnostics.TakeUncoalescedDiagnostics():
            # what a validator also reports as a finding stays out of the way (debug); any
            # other warning may be the only sign of a problem: shown once
            echo = diagnostic.sourceFunction.rsplit("::", 1)[-1] in _ECHOED_BY_FINDINGS
            if echo or diagnostic.commentary in told:
                log.debug("during validation: %s", diagnostic.commentary)
            else:
                told.add(diagnostic.commentary)
                log.warning("during validation: %s", diagnostic.commentary)
        del diagnostics
    found = []
    for error in errors:
        if not error.HasNoError():
            found.extend(_from_error(error))
    return [
        f
        for f in found
        if not _unknowable_mtlx_id(facts.stage, f)
        and not _unreadable_udim(facts.stage, f)
        and not covered_by_mtlx_note(facts, f)
        and not covered_by_format_warning(facts, f)
    ]


#: the built-in finding of a normal map texture whose file it cannot open
_NORMAL_MAP_INVALID_FILE = "usdShadeValidators:NormalMapTextureValidator.InvalidFile"


def _unreadable_udim(stage: Usd.Stage, finding: Finding) -> bool:
    """True for NormalMapTextureValidator's "invalid or unresolvable inputs:file" on a
    ``<UDIM>`` normal map whose tiles resolve: the validator reads one file and does not
    expand the token (UsdShade.UdimUtils does). WearOutputMissing checks every tile the
    material records, the texture rules check the tiles' encoding."""
    if finding.code != _NORMAL_MAP_INVALID_FILE:
        return False
    path = Sdf.Path(finding.prim_path) if Sdf.Path.IsValidPathString(finding.prim_path) else None
    shader = UsdShade.Shader(stage.GetPrimAtPath(path.GetPrimPath())) if path else None
    if not shader:
        return False
    if shader.GetShaderId() != "UsdUVTexture":  # the surface: follow its normal input
        normal = shader.GetInput("normal")
        sources = normal.GetConnectedSources()[0] if normal else []
        if not sources:
            return False
        shader = UsdShade.Shader(sources[0].source.GetPrim())
    value, files = file_input_files(shader)
    if value is None or not UsdShade.UdimUtils.IsUdimIdentifier(value.path) or not files:
        return False
    log.debug("%s: %s (a <UDIM> path with tiles)", finding.prim_path, finding.code)
    return True


#: the built-in finding of a shader id Sdr does not know
_MISSING_SHADER_ID = "usdShadeValidators:ShaderSdrCompliance.MissingShaderIdInRegistry"


@functools.cache
def _sdr_knows_materialx() -> bool:
    """Whether this USD build's Sdr registry holds MaterialX nodes (usd-core ships no UsdMtlx
    plugin, so its Sdr knows UsdPreviewSurface but no ``ND_*`` nodedef)."""
    return "mtlx" in Sdr.Registry().GetAllShaderNodeSourceTypes()


def unknowable_mtlx_error(stage: Usd.Stage, error: UsdValidation.ValidationError) -> bool:
    """True for a built-in validator's error that only says this USD build cannot know
    MaterialX: a node id of usdwear's output (see :func:`_unknowable_mtlx_id`), or a ``.mtlx``
    reference that resolves and a binding into it (:func:`mtlx_rules.covered_by_mtlx_note`),
    or a reference to a file of another format it has no plugin for
    (:func:`formats.covered_by_format_warning`), for callers that run ``UsdValidation``
    themselves."""
    findings = _from_error(error)
    if not findings:
        return False
    if all(_unknowable_mtlx_id(stage, f) for f in findings):
        return True
    facts = _facts_for(stage)  # the pass's own facts while one runs
    return all(
        _unknowable_mtlx_id(stage, f)
        or covered_by_mtlx_note(facts, f)
        or covered_by_format_warning(facts, f)
        for f in findings
    )


def _unknowable_mtlx_id(stage: Usd.Stage, finding: Finding) -> bool:
    """True for ShaderSdrCompliance's "not found in sdrRegistry" on a MaterialX node of the
    output contract, in a USD build without MaterialX: the id is not wrong, this USD cannot
    know it (WearOutputIncomplete checks those ids against the contract instead)."""
    if finding.code != _MISSING_SHADER_ID or _sdr_knows_materialx():
        return False
    path = Sdf.Path(finding.prim_path) if Sdf.Path.IsValidPathString(finding.prim_path) else None
    prim = stage.GetPrimAtPath(path.GetPrimPath()) if path is not None else None
    if not prim or not prim.IsA(UsdShade.Shader):
        return False
    if UsdShade.Shader(prim).GetIdAttr().Get() not in contract.MTLX_NODE_IDS:
        return False
    log.debug("%s: %s (no MaterialX in this USD's Sdr)", finding.prim_path, finding.code)
    return True


def _variant_passes(facts: StageFacts) -> list[list[tuple[Usd.Prim, str]]]:
    """Pass k: (root, variant) for the k-th wearStory variant of every root that has one."""
    per_root = []
    for root in facts.wear_roots():
        if root.IsInstanceProxy():
            # no selection can be authored inside an instance (process de-instances what
            # holds a wear root; a source stage inside an instance has no variants to try)
            continue
        sets = root.GetVariantSets()
        if sets.HasVariantSet(wear_settings.VARIANT_SET):
            names = list(sets.GetVariantSet(wear_settings.VARIANT_SET).GetVariantNames())
            per_root.append((root, names))
    count = max((len(names) for _, names in per_root), default=0)
    return [[(root, names[k]) for root, names in per_root if k < len(names)] for k in range(count)]


def _select(stage: Usd.Stage, choices: list[tuple[Usd.Prim, str]]) -> dict:
    """Author the selections in the session layer; what was there before, for restoring.

    Returns ``{root path: (previous selection or None, paths of session specs created)}``.
    """
    session = stage.GetSessionLayer()
    previous = {}
    with Usd.EditContext(stage, session):
        for root, variant in choices:
            path = root.GetPath()
            created = [p for p in path.GetPrefixes() if session.GetPrimAtPath(p) is None]
            spec = session.GetPrimAtPath(path)
            before = spec.variantSelections.get(wear_settings.VARIANT_SET) if spec else None
            previous[path] = (before, created)
            variant_set = root.GetVariantSets().GetVariantSet(wear_settings.VARIANT_SET)
            variant_set.SetVariantSelection(variant)
    return previous


def _restore(stage: Usd.Stage, previous: dict) -> None:
    """Undo :func:`_select`: the session layer holds what it held before."""
    session = stage.GetSessionLayer()
    for path, (selection, created) in previous.items():
        spec = session.GetPrimAtPath(path)
        if spec is None:
            continue
        if selection is None:
            if wear_settings.VARIANT_SET in spec.variantSelections:
                del spec.variantSelections[wear_settings.VARIANT_SET]
        else:
            spec.variantSelections[wear_settings.VARIANT_SET] = selection
        for created_path in reversed(created):  # deepest first
            created_spec = session.GetPrimAtPath(created_path)
            if created_spec is not None:
                session.ScheduleRemoveIfInert(created_spec)


def _context_label(choices: list[tuple[Usd.Prim, str]]) -> str:
    return " ".join(f"<{root.GetPath()}>{{{wear_settings.VARIANT_SET}={v}}}" for root, v in choices)


def validate_stage(
    stage: Usd.Stage,
    *,
    codes: Sequence[str] | None = None,
    builtins: bool = True,
    variants: bool = True,
    label: str = "",
    shared: dict | None = None,
) -> list[Finding]:
    """Run usdwear rules and built-in USD validators on ``stage`` and each wearStory variant.

    Parameters
    ----------
    stage : Usd.Stage
        Left as it was: variant selections go to its session layer and are removed again.
    codes : sequence of str, optional
        Only these: usdwear codes (``WearMissingUVs``) and/or built-in validator names
        (``usdShadeValidators:NormalMapTextureValidator``). ``None`` = every usdwear rule,
        plus every built-in one when ``builtins``.
    builtins : bool
        Add every built-in validator (ignored when ``codes`` is given).
    variants : bool
        Also validate with every wearStory variant of every wear root selected.
    label : str
        Prefix of each finding's contexts (the stage file when several stages are checked).
    shared : dict, optional
        A memo kept across the stages of one run (a source and its overlay): what reads only
        the source's own opinions is computed once (``StageFacts.across_stages``).

    Returns
    -------
    list of Finding
        One per (site, code, message), in discovery order; ``contexts`` lists the passes it
        was seen in (``""`` = as opened).

    Raises
    ------
    KeyError
        A name in ``codes`` is neither a usdwear code nor a registered validator.
    """
    names = _validator_names(codes, builtins=builtins)
    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadValidatorsByName(names)
    context = UsdValidation.ValidationContext(validators=validators)
    facts = StageFacts(stage, shared)
    collector = _Collector()
    prefix = f"{label} " if label else ""
    told: set = set()  # a warning is shown once per run, not once per variant pass
    for finding in _run_pass(context, facts, names, told):
        collector.add(finding, label)
    if variants:
        for choices in _variant_passes(facts):
            previous = _select(stage, choices)
            try:
                facts.recompose()
                context_label = prefix + _context_label(choices)  # once per pass
                for finding in _run_pass(context, facts, names, told):
                    collector.add(finding, context_label)
            finally:
                _restore(stage, previous)
                facts.recompose()
    return collector.result()


def _validator_names(codes: Sequence[str] | None, *, builtins: bool) -> list[str]:
    register_validators()
    if codes is None:
        names = [validator_name(code) for code in RULES]
        return names + (builtin_validator_names() if builtins else [])
    known_builtins = set(builtin_validator_names())
    names = []
    for code in codes:
        if code in RULES:
            names.append(validator_name(code))
        elif code in known_builtins:
            names.append(code)
        elif UsdValidation.ValidationRegistry().HasValidator(validator_name(code)):
            names.append(validator_name(code))  # a rule registered with register_rule
        else:
            raise KeyError(code)
    return names
