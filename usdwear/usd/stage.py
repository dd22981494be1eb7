"""Stage-level facts every bake needs: which way is up and how long a stage unit is.

USD_NOTES: public assets are often Y-up and in centimetres, so neither is ever assumed.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdGeom

from usdwear.errors import SettingError

#: unit world-space up vector for each ``upAxis`` token USD allows
UP_VECTORS = {
    "Y": (0.0, 1.0, 0.0),
    "Z": (0.0, 0.0, 1.0),
}


def stage_up_axis(stage: Usd.Stage) -> np.ndarray:
    """Unit world-space up vector of ``stage``.

    Returns
    -------
    (3,) float64
        ``(0, 1, 0)`` for ``upAxis = "Y"`` (also USD's fallback when nothing is authored),
        ``(0, 0, 1)`` for ``"Z"``.

    Raises
    ------
    SettingError
        If the root layer authors any other token.
    """
    axis = str(UsdGeom.GetStageUpAxis(stage))
    if axis not in UP_VECTORS:
        raise SettingError(
            "/", "upAxis", axis, f"must be one of {sorted(UP_VECTORS)}; fix the stage metadata"
        )
    return np.array(UP_VECTORS[axis], dtype=np.float64)


def stage_meters_per_unit(stage: Usd.Stage) -> float:
    """Length of one stage unit in metres (``metersPerUnit``; USD's fallback is 0.01).

    Raises
    ------
    SettingError
        If the authored value is not a positive finite number.
    """
    value = float(UsdGeom.GetStageMetersPerUnit(stage))
    if not (math.isfinite(value) and value > 0.0):
        raise SettingError(
            "/", "metersPerUnit", value, "must be a positive finite number of metres per unit"
        )
    return value
