"""Time samples on wear settings: the one setting that may age, and the ones that may not.

``wear:story:<story>:usageScale`` may be time-sampled: a shot from frame 1 to 100 can show
the asset aging (``usdwear process`` writes one texture set per distinct sample and authors
``inputs:file`` time samples, see ``docs/output_contract.md``). Every other wear setting is
read once per mesh (a resolution, a seed, a look), so time samples on one are a named error
(:data:`TIME_SAMPLED`): usdwear would silently ignore them otherwise.

Times are stage times (``Usd.Attribute.GetTimeSamples``: layer offsets and
``timeCodesPerSecond`` of the layer that authors them already applied). A default authored
beside the samples is not derived from (USD reads the samples at every frame too); what stands
for the default time (``usdwear info``, the overlay's default ``inputs:file`` a non-time-aware
importer reads) is the **last** sample: the wear the story arrives at.
"""

from __future__ import annotations

import math

from pxr import Usd

from usdwear.errors import SettingError
from usdwear.schema import settings as wear_settings

#: code of :class:`~usdwear.schema.settings.SettingAuthoringError` for time samples on a
#: setting that cannot vary in time (shared with ``usdwear validate``'s rule)
TIME_SAMPLED = "WearParameterTimeSampled"
#: the WearStoryAPI property that may be time-sampled
AGING_PROPERTY = "usageScale"


def _aging_attribute(name: str) -> bool:
    head, _, base = name.rpartition(":")
    return base == AGING_PROPERTY and head.startswith("wear:story:")


def time_sampled_problem(attr: Usd.Attribute) -> wear_settings.SettingAuthoringError | None:
    """Why usdwear cannot read the time samples of the wear setting ``attr``, or None:
    :data:`TIME_SAMPLED` if it may not vary in time (anything but
    ``wear:story:<story>:usageScale``), ``WearParameterWrongType`` for usage scale samples
    not of the schema's type.

    An attribute with *only* time samples is ``WearParameterTimeSamplesOnly``'s
    (:func:`usdwear.schema.settings.authored_value_problem`), reported first.
    """
    name = attr.GetName()
    if _aging_attribute(name):
        return _aging_type_problem(attr)
    samples = attr.GetNumTimeSamples()
    if not samples or wear_settings.authored_value_problem(attr) is not None:
        return None
    return wear_settings.SettingAuthoringError(
        attr.GetPrim().GetPath(),
        name,
        None,
        f" has {samples} time sample(s) beside its default value; only "
        f"wear:story:<story>:{AGING_PROPERTY} may vary in time (usdwear reads {name} once "
        "per mesh and would ignore them): remove the time samples and keep one value",
        code=TIME_SAMPLED,
    )


def _aging_type_problem(attr: Usd.Attribute) -> wear_settings.SettingAuthoringError | None:
    """WearParameterWrongType for usage scale time samples not of the schema's type."""
    expected = wear_settings.schema_type(attr.GetName())
    if not attr.GetNumTimeSamples() or expected is None or attr.GetTypeName() == expected:
        return None
    return wear_settings.SettingAuthoringError(
        attr.GetPrim().GetPath(),
        attr.GetName(),
        None,
        f": time samples authored as {attr.GetTypeName()}, the schema says {expected}: "
        f"re-author them as {expected}",
        code=wear_settings.WRONG_TYPE,
    )


def check_constant_settings(prim: Usd.Prim) -> None:
    """Raise the first :func:`time_sampled_problem` of a ``wear:*`` attribute authored on
    ``prim`` or an ancestor up to its wear root (what ``validate`` reports of each)."""
    while prim and not prim.IsPseudoRoot():
        for attr in prim.GetAuthoredAttributes():
            if attr.GetName().startswith("wear:"):
                problem = time_sampled_problem(attr)
                if problem is not None:
                    raise problem
        if wear_settings.has_wear_api(prim) and wear_settings.wear_root_of(prim) == prim:
            return
        prim = prim.GetParent()


def usage_scale_samples(
    prim: Usd.Prim, story: str, chain: list[Usd.Prim] | None = None
) -> tuple[tuple[float, float], ...]:
    """``((time, usage scale), ...)`` of ``prim`` in ``story``, sorted by time; ``()`` where
    the story's ``usageScale`` (nearest ancestor-or-self) is not time-sampled. ``chain``: the
    prim's settings chain if already known.

    Raises SettingAuthoringError (``WearParameterWrongType``) for samples not of the schema's
    ``float`` and SettingError for a sample out of ``[0, 4]`` (naming its time code).
    """
    name = wear_settings.story_attribute(story, AGING_PROPERTY)
    attr = wear_settings.nearest_authored(prim, name, chain)
    if attr is None or not attr.GetNumTimeSamples():
        return ()
    problem = _aging_type_problem(attr)
    if problem is not None:
        raise problem
    where = attr.GetPrim().GetPath()
    low, high = wear_settings.USAGE_SCALE_RANGE
    samples = []
    for time in attr.GetTimeSamples():
        value = attr.Get(time)
        scale = round(float(value), 6) if value is not None else math.nan
        if not (low <= scale <= high):  # also rejects NaN and a blocked sample
            raise SettingError(
                where, name, value, f"(time sample at {time:g}) must be in [{low:g}, {high:g}]"
            )
        samples.append((float(time), scale))
    return tuple(samples)


def default_time_scale(samples: tuple[tuple[float, float], ...]) -> float:
    """The usage scale a reader of the default time gets: the last sample's."""
    return samples[-1][1]
