"""The trimesh-based edge-topology kernel behind WearBadEdgeTopology."""

from __future__ import annotations

import numpy as np
import trimesh

from usdwear.validate.topology import mesh_topology


def test_closed_box_is_manifold_and_consistent():
    box = trimesh.creation.box()
    topology = mesh_topology(box.vertices, box.faces)
    assert topology.non_manifold_edges == 0 and topology.winding_consistent


def test_duplicated_seam_points_are_welded_first():
    # the same box with every triangle's corners unshared (as split along UV seams)
    box = trimesh.creation.box()
    soup = box.vertices[box.faces].reshape(-1, 3)
    faces = np.arange(len(soup)).reshape(-1, 3)
    topology = mesh_topology(soup, faces)
    assert topology.non_manifold_edges == 0 and topology.winding_consistent


def test_fin_and_flip_are_found():
    points = np.array([(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, -1, 0), (0.5, 0, 1)], float)
    fin = mesh_topology(points, np.array([(0, 1, 2), (1, 0, 3), (0, 1, 4)]))
    assert fin.non_manifold_edges == 1
    flipped = mesh_topology(points, np.array([(0, 1, 2), (0, 1, 3)]))
    assert flipped.non_manifold_edges == 0 and not flipped.winding_consistent
