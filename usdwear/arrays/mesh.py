"""The geometry of one mesh as pure arrays: what every bake kernel reads.

Built from USD by :mod:`usdwear.usd.geometry`; consumed by :mod:`usdwear.bake` without any
knowledge of prims or paths. Conventions used everywhere in usdwear:

- ``points`` are in **world space, stage units** (multiply by ``meters_per_unit`` for metres).
- Triangles wind counter-clockwise seen from the side their normal points to (right-handed;
  ``leftHanded`` meshes are flipped on extraction).
- UVs follow USD's ``st`` convention: (0, 0) is the *lower-left* of the image. An image row
  ``r`` of an ``N``-texel map covers ``t`` in ``[1 - (r+1)/N, 1 - r/N]``: row 0 is the top.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class AutoUV:
    """What automatic UVs replaced on a mesh (``wear:autoUV``).

    reason : why its own UVs could not carry a wear texture (the ``WearAutoUV`` warning's cause);
    source_uvs : (m, 3, 2) float32 or None, its own UVs (the usage map is read through them);
    source_uv_set : their UV set's name; values : (k, 2) float32, the automatic UVs per
    face-vertex of the source mesh, what the overlay authors as ``primvars:wear:st``.
    """

    reason: str
    source_uvs: np.ndarray | None
    source_uv_set: str | None
    values: np.ndarray


@dataclass(frozen=True, eq=False)
class MeshGeometry:
    """Triangulated geometry of one mesh.

    Attributes
    ----------
    prim_path : str
        Path of the source prim, for messages only.
    points : (n, 3) float64
        World-space positions, stage units.
    triangles : (m, 3) int32
        Indices into ``points``, counter-clockwise (right-handed).
    uvs : (m, 3, 2) float32 or None
        UV of each triangle corner (face-varying, flattened), ``st`` convention. ``None`` for a
        mesh read only as an occluder.
    normals : (m, 3, 3) float32
        Unit world-space shading normal of each triangle corner (authored, else computed).
    object_points : (n, 3) float64
        Positions in the prim's own (object) space, stage units: seam-free 3D patterns are
        evaluated here so they stay put when the asset moves.
    up_axis : (3,) float64
        Unit world-space up vector of the stage (from ``upAxis``; never assume Z).
    meters_per_unit : float
        The stage's ``metersPerUnit``.
    face_indices : (m,) int32
        Source face each triangle comes from (for messages and uniform primvars).
    corner_usage : (m, 3) float32 or None
        Painted usage from the ``primvars:wear:usage`` primvar, per triangle corner, if any.
    uv_set : str or None
        Name of the UV set ``uvs`` came from (a fallback's when the asked one is missing;
        :data:`usdwear.pipeline.auto_uv.AUTO_UV_SET` for automatic UVs).
    uv_problem : str or None
        Why the mesh's own UVs cannot carry a wear texture (read with ``uv_problem`` allowed).
    normals_source : str or None
        The attribute the normals came from, or ``"computed"``.
    orientation : str
        The mesh's ``orientation`` (``rightHanded`` / ``leftHanded``).
    mirrored : bool
        Its world transform mirrors (negative determinant).
    time : float or None
        The time code the points were read at; None for the default time.
    warnings : tuple of (code, message)
        What extraction fell back on (``usdwear.usd.geometry_codes``).
    corner_ids : (m, 3) int32 or None
        The source face-vertex of each triangle corner.
    corner_count : int
        The source mesh's face-vertex count.
    auto_uv : AutoUV or None
        Set when ``uvs`` are automatic UVs (why, and the mesh's own UVs).
    """

    prim_path: str
    points: np.ndarray
    triangles: np.ndarray
    uvs: np.ndarray | None
    normals: np.ndarray
    object_points: np.ndarray
    up_axis: np.ndarray
    meters_per_unit: float
    face_indices: np.ndarray
    corner_usage: np.ndarray | None = None
    uv_set: str | None = None
    uv_problem: str | None = None
    normals_source: str | None = None
    orientation: str = "rightHanded"
    mirrored: bool = False
    time: float | None = None
    warnings: tuple[tuple[str, str], ...] = ()
    corner_ids: np.ndarray | None = None
    corner_count: int = 0
    auto_uv: AutoUV | None = None

    @property
    def triangle_count(self) -> int:
        return int(self.triangles.shape[0])

    def corner_positions(self) -> np.ndarray:
        """(m, 3, 3) float64 world-space position of each triangle corner."""
        return self.points[self.triangles]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space axis-aligned bounds ``(lo, hi)``, each (3,) float64, stage units."""
        used = self.points[np.unique(self.triangles)]
        return used.min(axis=0), used.max(axis=0)
