"""Edge topology of a wear mesh, through trimesh (the field's mesh-analysis library).

Curvature and dilation assume every edge joins at most two triangles that agree on their
winding; fans of three or more triangles on one edge (non-manifold) or flipped neighbours make
convex edges read as concave and the other way round. Pure arrays in, counts out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass(frozen=True)
class Topology:
    """Edge facts of one triangle mesh.

    Attributes
    ----------
    non_manifold_edges : int
        Edges (after welding coincident points) shared by more than two triangles.
    winding_consistent : bool
        Every manifold edge is walked in opposite directions by its two triangles.
    """

    non_manifold_edges: int
    winding_consistent: bool


def mesh_topology(points: np.ndarray, triangles: np.ndarray) -> Topology:
    """Edge topology of ``points`` (n, 3) float and ``triangles`` (m, 3) int.

    Coincident points are welded first (trimesh's ``process``), so a mesh authored with
    duplicated points along its UV seams is judged by its surface, not by its point list.
    """
    mesh = trimesh.Trimesh(
        vertices=np.asarray(points, np.float64),
        faces=np.asarray(triangles, np.int64),
        process=True,
        validate=False,
    )
    if len(mesh.faces) == 0:
        return Topology(0, True)
    # one int64 key per edge: np.unique over rows (axis=0) sorts a structured view, 2-3x
    # slower than a plain sort (1.9 of 5.5 s on 180 k triangles)
    edges = mesh.edges_sorted.astype(np.int64)
    keys = edges[:, 0] * np.int64(max(len(mesh.vertices), 1)) + edges[:, 1]
    _, counts = np.unique(keys, return_counts=True)
    non_manifold = int(np.count_nonzero(counts > 2))
    return Topology(non_manifold, bool(mesh.is_winding_consistent))
