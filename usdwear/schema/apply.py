"""``usdwear.apply_wear``: the Python twin of ``usdwear apply``.

Authors WearAPI (and a story) on a prim of a live stage at its current edit target; the caller
saves. Values are range-checked first, so a bad one authors nothing.
"""

from __future__ import annotations

import difflib

from pxr import Usd

from usdwear.errors import StageError
from usdwear.schema import finish, require_registered, settings


def apply_wear(
    stage: Usd.Stage,
    prim_path: str,
    *,
    story: str | None = None,
    story_usage_map: str | None = None,
    story_usage_scale: float | None = None,
    finish_material: str | None = None,
    under_material_material: str | None = None,
    **values,
) -> Usd.Prim:
    """Apply WearAPI to ``prim_path`` and author ``values`` (fields of
    ``usdwear.schema.settings.WearSettings``: ``under_material``, ``paint_color``,
    ``usage_map``, ``min_usage``, ``max_usage``, ``stairs``, ``pattern_scale``, ``seed``,
    ``resolution``, ``texel_density``, ``grain_axis``, ``look_preset``, ``look``, ``uv_set``,
    ``default_story``, ``ao_distance``, ``bake_alone``, ``auto_uv``). ``look`` takes a path
    (a relative one anchors to the layer it is authored in); the file is read when the mesh
    is processed.
    ``finish`` (``paint`` | ``bound``) and ``under_material = "bound"`` use the prim's own
    material; ``finish_material`` / ``under_material_material`` (absolute Material prim paths)
    author ``wear:finish:material`` / ``wear:underMaterial:material`` to name another one.
    Both bound and reading one material is a ``BoundTwiceError`` (nothing would be revealed).

    With ``story``, also apply ``WearStoryAPI:<story>`` and author its usage map and scale.
    Values must have the schema's kind (``stairs=True``, not ``"off"``; ``resolution=1024``,
    not ``32.7``), and ``uv_set`` must be a USD property name. Returns the prim. Raises
    ``StageError`` for a missing prim (with close matches), ``SettingError`` /
    ``StoryNameError`` for a bad value (nothing authored), and ``SchemaRegistrationError``
    when USD does not know the schema.
    """
    require_registered()
    prim = stage.GetPrimAtPath(prim_path)
    if not prim:
        paths = [str(p.GetPath()) for p in stage.Traverse()]
        close = difflib.get_close_matches(str(prim_path), paths, n=3, cutoff=0.75)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        where = stage.GetRootLayer().identifier
        raise StageError(f"<{prim_path}> no such prim in {where}{hint}")
    if (story_usage_map is not None or story_usage_scale is not None) and not story:
        raise StageError(
            f"<{prim_path}> story_usage_map / story_usage_scale belong to a story: pass story="
        )
    color = values.get("paint_color")
    if color is not None and hasattr(color, "__len__") and not isinstance(color, str):
        values["paint_color"] = tuple(color)  # a list or a Gf.Vec3f
    values = {k: v for k, v in values.items() if v is not None}
    if story:
        # before anything is authored
        settings.check_story_values(
            prim, story, usage_map=story_usage_map, usage_scale=story_usage_scale
        )
    settings.apply_wear(prim, **values)
    finish.author_bound_materials(
        prim, finish_material=finish_material, under_material=under_material_material
    )
    if story:
        settings.apply_story(prim, story, usage_map=story_usage_map, usage_scale=story_usage_scale)
    # re-read to range-check the combination (e.g. min < max) and what the stage already
    # holds there (a value of the wrong type in a weaker layer, ...)
    finish.bound_materials(prim, settings.effective_settings(prim))
    if story:
        settings.story_settings(prim, story)
    return prim
