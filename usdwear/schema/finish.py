"""``wear:finish`` / ``wear:underMaterial = bound``: which of the prim's materials wears.

``wear:finish = bound`` makes the prim's own bound material the finish (what is on top and
wears); ``wear:underMaterial = bound`` makes it what worn paint reveals. The relationships
``wear:finish:material`` and ``wear:underMaterial:material`` name a Material prim to use
instead of the bound one. Both read from the mesh or its nearest ancestor up to the wear root,
like every wear setting.

:func:`bound_materials` returns, for each role that is ``bound``, the Material path to read
(``None``: the prim's composed binding, GeomSubsets included). Both roles bound and reading
the same material (no relationship, or both naming one prim) would reveal nothing: that is the
named error :class:`BoundTwiceError`.
"""

from __future__ import annotations

from typing import NamedTuple

from pxr import Sdf, Usd

from usdwear.errors import SettingError
from usdwear.schema.settings import WearSettings, has_wear_api, wear_root_of

FINISH_MATERIAL = "wear:finish:material"
UNDER_MATERIAL_MATERIAL = "wear:underMaterial:material"
BOUND = "bound"


class BoundTwiceError(SettingError):
    """``wear:finish = bound`` and ``wear:underMaterial = bound`` read the same material."""


class BoundMaterials(NamedTuple):
    """What the bound roles of one prim read: ``finish`` / ``under`` is False when that role
    is not ``bound``; ``*_material`` is the named Material path, or None for the binding."""

    finish: bool
    under: bool
    finish_material: str | None = None
    under_material: str | None = None

    @property
    def any(self) -> bool:
        return self.finish or self.under


def _nearest_target(prim: Usd.Prim, name: str) -> str | None:
    """The single target of relationship ``name`` on ``prim`` or its nearest ancestor up to
    and including the wear root."""
    while prim and not prim.IsPseudoRoot():
        rel = prim.GetRelationship(name)
        if rel and rel.HasAuthoredTargets():
            targets = rel.GetForwardedTargets()
            if len(targets) != 1:
                raise SettingError(
                    prim.GetPath(), name, [str(t) for t in targets], "must name one Material prim"
                )
            return str(targets[0])
        if has_wear_api(prim) and wear_root_of(prim) == prim:
            return None
        prim = prim.GetParent()
    return None


def bound_materials(prim: Usd.Prim, settings: WearSettings) -> BoundMaterials:
    """The bound roles of ``prim`` (its effective ``settings``), checked.

    Raises :class:`BoundTwiceError` when finish and under-material are both ``bound`` and
    read the same material, and SettingError for a relationship with other than one target.
    """
    finish = settings.finish == BOUND
    under = settings.under_material == BOUND
    finish_path = _nearest_target(prim, FINISH_MATERIAL) if finish else None
    under_path = _nearest_target(prim, UNDER_MATERIAL_MATERIAL) if under else None
    if finish and under and finish_path == under_path:
        named = f" (both name {finish_path})" if finish_path else ""
        raise BoundTwiceError(
            prim.GetPath(),
            "wear:finish, wear:underMaterial",
            "bound, bound",
            f"BoundTwice: both read the prim's bound material{named}: nothing would be "
            f"revealed; name the one to use with {FINISH_MATERIAL} or {UNDER_MATERIAL_MATERIAL} "
            "(usdwear apply --finish-material / --under-material-material), or set one of "
            "them to paint / cement / wood",
        )
    return BoundMaterials(finish, under, finish_path, under_path)


def author_bound_materials(
    prim: Usd.Prim, *, finish_material: str | None = None, under_material: str | None = None
) -> None:
    """Author ``wear:finish:material`` / ``wear:underMaterial:material`` on ``prim`` (an
    absolute Material prim path each; the caller has applied WearAPI)."""
    pairs = ((FINISH_MATERIAL, finish_material), (UNDER_MATERIAL_MATERIAL, under_material))
    for name, path in pairs:
        if path is None:
            continue
        target = Sdf.Path(str(path))
        if not target.IsAbsolutePath() or not target.IsPrimPath():
            raise SettingError(prim.GetPath(), name, str(path), "must be an absolute prim path")
        material = prim.GetStage().GetPrimAtPath(target)
        if not material or material.GetTypeName() != "Material":
            raise SettingError(prim.GetPath(), name, str(path), "must name a Material prim")
        rel = prim.GetRelationship(name) or prim.CreateRelationship(name, custom=False)
        rel.SetTargets([target])
