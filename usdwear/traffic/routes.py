"""Walking routes and handrails read from a stage: every BasisCurves under the given prims.

A route's points run along (on or just above) the walked surfaces in walking order; its
``widths`` give the lane width (default :data:`DEFAULT_LANE_WIDTH`); its
``wear:story:<story>:walkersPerDay`` overrides the command's walker count; ``wear:handrail =
true`` makes it a handrail, which hands touch instead of feet. Everything is returned in
world space and **metres** (the stage's ``metersPerUnit`` and the curve's transforms applied),
so the walker and splat code never sees stage units.

Curves of ``type = "cubic"`` are read as the polyline of their points (the control points of
a Bezier or B-spline route lie on or near the walked path: a lane 0.6 m wide does not need
the exact curve).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from usdwear.errors import UsageError, UsdwearError
from usdwear.kernels.fixedmath import matmul3
from usdwear.schema.settings import story_attribute

#: lane width of a route whose curve authors no widths, metres
DEFAULT_LANE_WIDTH = 0.6
#: the handrail flag (WearRouteAPI)
HANDRAIL_ATTRIBUTE = "wear:handrail"
#: narrowest lane accepted, metres (a width of 0 would put every walker on one line)
MIN_LANE_WIDTH = 0.05


class RouteError(UsdwearError):
    """A ``--paths`` prim cannot give routes (missing, or no BasisCurves under it): exit 2."""

    exit_code = 2


@dataclass(frozen=True, eq=False)
class Route:
    """One curve of a BasisCurves prim, ready to walk.

    Attributes
    ----------
    path : str
        The BasisCurves prim (``path`` plus ``[i]`` when the prim holds several curves).
    points : (n, 3) float64
        World-space points in metres, in walking order (n >= 2, consecutive duplicates removed).
    widths : (n,) float64
        Lane width at each point, metres.
    walkers_per_day : float
        Walkers per day in the story (the curve's attribute, else the command's).
    handrail : bool
        Hands touch the surfaces along it; nobody walks on it.
    """

    path: str
    points: np.ndarray
    widths: np.ndarray
    walkers_per_day: float
    handrail: bool


def check_count(name: str, value, where: str) -> float:
    """``value`` as a float if finite and >= 0, else UsageError naming ``where`` and ``name``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number) or number < 0:
        raise UsageError(f"{where} {name} = {value!r}: must be a finite number >= 0")
    return number


def _curve_prims(stage: Usd.Stage, prim_path: str) -> list[Usd.Prim]:
    prim = stage.GetPrimAtPath(prim_path) if prim_path.startswith("/") else Usd.Prim()
    if not prim or not prim.IsValid():
        raise RouteError(
            f"--paths {prim_path}: no such prim on the stage; give the prim (a BasisCurves or "
            "a group of them) that holds the walking routes"
        )
    found = [p for p in Usd.PrimRange(prim) if p.IsA(UsdGeom.BasisCurves)]
    if not found:
        kinds = sorted({p.GetTypeName() or "untyped" for p in Usd.PrimRange(prim)})
        raise RouteError(
            f"--paths <{prim_path}>: holds no BasisCurves (found {', '.join(kinds)}); routes "
            "are BasisCurves whose points run along the walked surfaces"
        )
    return found


def _widths(curve: UsdGeom.BasisCurves, counts: list[int], path: str, units: float):
    """Per-point lane widths in metres (constant, uniform or per-vertex widths)."""
    total = sum(counts)
    raw = curve.GetWidthsAttr().Get(Usd.TimeCode.Default())
    if raw is None or len(raw) == 0:
        return np.full(total, DEFAULT_LANE_WIDTH)
    values = np.asarray(raw, dtype=np.float64) * units
    if len(values) == 1:
        values = np.full(total, values[0])
    elif len(values) == len(counts):  # uniform: one per curve
        values = np.repeat(values, counts)
    elif len(values) != total:
        raise RouteError(
            f"<{path}> widths: {len(values)} values for {total} points in {len(counts)} "
            "curves; author one width, one per curve or one per point"
        )
    if not np.all(np.isfinite(values)) or values.min() < MIN_LANE_WIDTH:
        raise RouteError(
            f"<{path}> widths: lane widths must be finite and at least {MIN_LANE_WIDTH} m "
            f"(got {values.min():.3g} m); author the lane width in stage units"
        )
    return values


def read_routes(
    stage: Usd.Stage,
    prim_paths: list[str],
    story: str,
    default_walkers: float,
    *,
    xform_cache: UsdGeom.XformCache | None = None,
) -> list[Route]:
    """Every curve of every BasisCurves at or under ``prim_paths``, in path order.

    Raises
    ------
    RouteError
        A prim is missing or holds no BasisCurves; widths are unusable; a curve has fewer
        than two distinct points.
    UsageError
        A route's ``wear:story:<story>:walkersPerDay`` is negative or not finite.
    """
    cache = xform_cache or UsdGeom.XformCache()
    units = float(UsdGeom.GetStageMetersPerUnit(stage))
    seen, routes = set(), []
    for prim_path in prim_paths:
        for prim in _curve_prims(stage, prim_path):
            path = str(prim.GetPath())
            if path in seen:
                continue
            seen.add(path)
            routes.extend(_routes_of(prim, story, default_walkers, cache, units))
    return routes


def _routes_of(prim, story, default_walkers, cache, units) -> list[Route]:
    path = str(prim.GetPath())
    curve = UsdGeom.BasisCurves(prim)
    points = curve.GetPointsAttr().Get(Usd.TimeCode.Default())
    points = np.asarray(points if points is not None else [], dtype=np.float64).reshape(-1, 3)
    counts = list(curve.GetCurveVertexCountsAttr().Get() or [len(points)])
    if sum(counts) != len(points) or min(counts, default=0) < 1:
        raise RouteError(
            f"<{path}> curveVertexCounts {counts} do not add up to its {len(points)} points"
        )
    matrix = np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64)
    world = (matmul3(points, matrix[:3, :3]) + matrix[3, :3]) * units
    widths = _widths(curve, counts, path, units)
    walkers = default_walkers
    name = story_attribute(story, "walkersPerDay")  # a route's walker count in the story
    attribute = prim.GetAttribute(name)
    if attribute and attribute.HasAuthoredValue():
        walkers = check_count(name, attribute.Get(), f"<{path}>")
    handrail_attribute = prim.GetAttribute(HANDRAIL_ATTRIBUTE)
    handrail = bool(handrail_attribute.Get()) if handrail_attribute else False
    routes, start = [], 0
    for index, count in enumerate(counts):
        name = path if len(counts) == 1 else f"{path}[{index}]"
        own = world[start : start + count]
        own_widths = widths[start : start + count]
        bad = np.flatnonzero(~np.all(np.isfinite(own), axis=1))
        if len(bad):  # before dropping repeats: a NaN compares unequal to everything
            raise RouteError(
                f"<{name}> point {int(bad[0])} (of {count}) = {tuple(points[start + bad[0]])}: "
                "every route point must be finite; fix or remove it"
            )
        start += count
        keep = np.ones(len(own), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(own, axis=0), axis=1) > 1e-9
        own, own_widths = own[keep], own_widths[keep]
        if len(own) < 2 or not np.all(np.isfinite(own)):
            raise RouteError(
                f"<{name}> needs at least two distinct, finite points to be walked (has {len(own)})"
            )
        routes.append(Route(name, own, own_widths, walkers, handrail))
    return routes
