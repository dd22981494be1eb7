"""Applied-schema queries that do not depend on the plugin, and the prims a setting of a wear
mesh may come from.

Reading raw ``apiSchemas`` metadata (not ``HasAPI``) keeps this working even where the plugin
is missing (USD_NOTES: ``HasAPI`` then silently says no). Composing that list-op is the costly
part of reading a setting, so :func:`settings_chain` finds a prim's wear root once for all of
its settings.
"""

from __future__ import annotations

from pxr import Usd

from usdwear.schema import WEAR_API, WEAR_STORY_API


def applied_schemas(prim: Usd.Prim) -> list[str]:
    """The prim's ``apiSchemas`` list-op as composed, read from raw metadata."""
    listop = prim.GetMetadata("apiSchemas")
    if listop is None:
        return []
    return [str(item) for item in listop.ApplyOperations([])]


def has_wear_api(prim: Usd.Prim) -> bool:
    return WEAR_API in applied_schemas(prim)


def story_instances(prim: Usd.Prim) -> list[str]:
    """Story names declared by ``WearStoryAPI:<story>`` on this prim, in authored order."""
    prefix = WEAR_STORY_API + ":"
    return [s[len(prefix) :] for s in applied_schemas(prim) if s.startswith(prefix)]


def settings_chain(prim: Usd.Prim) -> list[Usd.Prim]:
    """``prim`` and its ancestors up to and including its wear root (the highest of them
    carrying WearAPI), nearest first: where its settings may be authored (opinions above the
    wear root are not wear settings). Every ancestor when none carries WearAPI."""
    chain = []
    while prim and not prim.IsPseudoRoot():
        chain.append(prim)
        prim = prim.GetParent()
    for k in range(len(chain) - 1, -1, -1):
        if has_wear_api(chain[k]):
            return chain[: k + 1]
    return chain
