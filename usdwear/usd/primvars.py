"""Primvar values per triangle corner: flattening, lookup with inheritance, expansion.

:func:`expand_to_corners` is the array kernel; :func:`corner_primvar` applies it to a
``UsdGeom.Primvar`` and turns its failures into ``WearBadPrimvar``. ``layout`` arguments are
the keyword arguments of :func:`expand_to_corners` (the triangulation of one mesh).
"""

from __future__ import annotations

import numpy as np
from pxr import UsdGeom

from usdwear.usd.geometry_codes import geometry_error


def as_array(value, dtype, width: int | None = None) -> np.ndarray:
    """A Vt array (or None) as a numpy array of ``dtype``; (k, width) when ``width`` is set."""
    if value is None:
        shape = (0,) if width is None else (0, width)
        return np.zeros(shape, dtype=dtype)
    result = np.asarray(value, dtype=dtype)
    if width is not None:
        result = result.reshape(-1, width)
    return result


#: interpolations whose values are given per point
_PER_POINT = (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying)


def expand_to_corners(
    values: np.ndarray,
    interpolation: str,
    *,
    corner_ids: np.ndarray,
    triangles: np.ndarray,
    face_indices: np.ndarray,
    face_count: int,
    point_count: int,
    corner_count: int,
) -> np.ndarray:
    """Expand (already flattened) primvar values to one value per triangle corner.

    Parameters
    ----------
    values : (k, ...) array
        Flattened primvar values (indices applied).
    interpolation : str
        ``constant``, ``uniform`` (per face), ``vertex`` / ``varying`` (per point) or
        ``faceVarying`` (per face-vertex).
    corner_ids : (m, 3) int
        Face-vertex index of each triangle corner (from :func:`fan_triangulate`).
    triangles : (m, 3) int
        Point index of each triangle corner.
    face_indices : (m,) int
        Source face of each triangle.
    face_count, point_count, corner_count : int
        Number of faces, points and face-vertices of the mesh, to check ``k``.

    Returns
    -------
    (m, 3, ...) array, same dtype as ``values``.

    Raises
    ------
    ValueError
        Unknown interpolation or a number of values that does not match it.
    """
    values = np.asarray(values)
    if interpolation == UsdGeom.Tokens.constant:
        if values.shape[0] < 1:
            raise ValueError("constant interpolation needs one value, got none")
        shape = (corner_ids.shape[0], 3, *values.shape[1:])
        return np.broadcast_to(values[0], shape).copy()
    if interpolation == UsdGeom.Tokens.uniform:
        needed, lookup = face_count, np.repeat(face_indices[:, None], 3, axis=1)
    elif interpolation in _PER_POINT:
        needed, lookup = point_count, triangles
    elif interpolation == UsdGeom.Tokens.faceVarying:
        needed, lookup = corner_count, corner_ids
    else:
        raise ValueError(f"unknown interpolation {interpolation!r}")
    if values.shape[0] != needed:
        got = values.shape[0]
        raise ValueError(f"{interpolation} interpolation needs {needed} values, got {got}")
    return values[lookup]


def find_primvar(primvars: UsdGeom.PrimvarsAPI, name: str) -> UsdGeom.Primvar | None:
    """The primvar ``name`` on the prim or inherited (constant) from an ancestor, if valued."""
    if not UsdGeom.Primvar.IsValidPrimvarName("primvars:" + name):
        return None
    primvar = primvars.FindPrimvarWithInheritance(name)
    if primvar and primvar.HasValue():
        return primvar
    return None


def corner_primvar(primvar: UsdGeom.Primvar, width: int | None, time, layout: dict, path: str):
    """Flatten ``primvar`` and expand it per triangle corner; GeometryError on mismatch."""
    name = primvar.GetName()
    interpolation = primvar.GetInterpolation()
    if primvar.GetElementSize() != 1:
        raise geometry_error(
            path, "WearBadPrimvar", f"{name} elementSize = {primvar.GetElementSize()}: must be 1"
        )
    flattened = primvar.ComputeFlattened(time)
    if flattened is None:
        raise geometry_error(path, "WearBadPrimvar", f"{name}: indices do not fit its values")
    try:
        values = as_array(flattened, np.float64, width)
    except (TypeError, ValueError) as exc:
        kind = primvar.GetTypeName()
        raise geometry_error(
            path, "WearBadPrimvar", f"{name} of type {kind}: not usable ({exc})"
        ) from None
    try:
        return expand_to_corners(values, interpolation, **layout)
    except ValueError as exc:
        raise geometry_error(path, "WearBadPrimvar", f"{name}: {exc}") from None
