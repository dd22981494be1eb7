"""The occluder index: exactly the occluders within reach, in a deterministic order, and the
very triangles (same bytes, same bake key) that testing every triangle of the stage gives."""

from __future__ import annotations

import meshes
import numpy as np
import pytest

from usdwear.bake import BakeSettings, occluder_triangles
from usdwear.bake.occluder_index import OccluderIndex
from usdwear.cache import bake_key


def _every_triangle(geometry, occluders, reach):
    """The reference: every triangle of every occluder tested against the grown bounds."""
    lo, hi = geometry.bounds()
    lo, hi = lo - reach, hi + reach
    kept = []
    for other in occluders:
        if other is geometry or other.triangle_count == 0:
            continue
        corners = other.corner_positions()
        near = np.all((corners.max(axis=1) >= lo) & (corners.min(axis=1) <= hi), axis=1)
        kept.append(corners[near])
    return np.concatenate(kept) if kept else np.zeros((0, 3, 3))


def _cube(x, y=0.0, *, size=1.0, name=None):
    return meshes.translated(
        meshes.box((size, size, size), prim_path=name or f"/Box_{x}_{y}"), (x, y, 0.0)
    )


@pytest.mark.parametrize("reach", [0.0, 0.5, 1.0, 1.999, 2.0, 2.001, 5.0, 11.0])
def test_occluders_farther_than_reach_are_never_selected_and_all_within_are(reach):
    # unit cubes at x = 3k: the gap between the query cube [0, 1] and cube k is 3k - 1
    row = [_cube(3.0 * k) for k in range(1, 8)]
    index = OccluderIndex(row)
    query = _cube(0.0, name="/Query")
    lo, hi = query.bounds()
    selected = set(index.near(lo, hi, reach).tolist())
    assert selected == {k - 1 for k in range(1, 8) if 3 * k - 1 <= reach}


def test_a_diagonal_neighbour_is_judged_by_its_box_not_its_centre():
    # the corner of the cube at (2, 2) is 1 away from the query's corner along each axis: in
    # reach 1 (the boxes meet the grown box), though its centre is 2.83 from the query's
    index = OccluderIndex([_cube(2.0, 2.0), _cube(2.0, 2.0 + 1e-6 + 1.0)])
    lo, hi = _cube(0.0, name="/Query").bounds()
    assert index.near(lo, hi, 1.0).tolist() == [0]
    assert index.near(lo, hi, 2.1).tolist() == [0, 1]


def test_a_large_occluder_is_found_from_anywhere_it_reaches():
    # a floor far larger than the props is tested on its own, never lost by the KD-tree radius
    floor = meshes.translated(meshes.plane(200.0, prim_path="/Floor"), (0.0, 0.0, -0.5))
    props = [_cube(4.0 * k, 4.0 * j) for k in range(-5, 6) for j in range(-5, 6)]
    index = OccluderIndex([*props, floor])
    for where in ((0.0, 0.0), (60.0, -80.0), (-99.0, 99.0)):
        lo, hi = _cube(*where, name="/Query").bounds()
        assert len(props) in index.near(lo, hi, 0.5).tolist()
        assert len(props) not in index.near(lo, hi, 0.49).tolist()


def test_triangles_equal_the_every_triangle_reference_byte_for_byte():
    rng = np.random.default_rng(5)
    scene = [
        meshes.translated(
            meshes.box(tuple(rng.uniform(0.2, 1.5, 3)), subdivisions=2, prim_path=f"/M{k}"),
            tuple(rng.uniform(-6, 6, 3)),
        )
        for k in range(60)
    ]
    scene.append(meshes.translated(meshes.plane(30.0, prim_path="/Floor"), (0, 0, -7)))
    index = OccluderIndex(scene)
    for geometry in scene[:20]:
        for reach in (0.0, 0.3, 2.5):
            want = _every_triangle(geometry, scene, reach)
            got = index.triangles(geometry, reach)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert got.tobytes() == want.tobytes()
            assert occluder_triangles(geometry, scene, reach).tobytes() == want.tobytes()


def test_order_follows_the_occluders_given_whatever_the_positions():
    scene = [_cube(x, name=f"/B{k}") for k, x in enumerate((6.0, -4.0, 2.0, -2.0, 4.0))]
    query = _cube(0.0, size=0.5, name="/Query")
    got = OccluderIndex(scene).triangles(query, 10.0)
    want = np.concatenate([g.corner_positions() for g in scene])
    assert got.tobytes() == want.tobytes()
    # a reversed scene gives the reversed order of meshes (the caller's order is the contract)
    back = OccluderIndex(scene[::-1]).triangles(query, 10.0)
    assert back.tobytes() == np.concatenate([g.corner_positions() for g in scene[::-1]]).tobytes()


def test_the_mesh_itself_and_an_excluded_path_are_skipped():
    query = _cube(0.0, name="/Query")
    neighbour = _cube(1.5, name="/Neighbour")
    index = OccluderIndex([query, neighbour])
    assert index.triangles(query, 2.0).tobytes() == neighbour.corner_positions().tobytes()
    assert len(index.excluding("/Neighbour").triangles(query, 2.0)) == 0
    same_path = _cube(0.0, name="/Query")  # the task's own mesh, extracted again
    assert index.excluding("/Query").triangles(same_path, 2.0).tobytes() == (
        neighbour.corner_positions().tobytes()
    )


def test_the_bake_key_is_the_same_through_the_index_and_moves_only_with_what_is_in_reach():
    settings = BakeSettings(resolution=16, ao_rays=4, ao_distance=0.5)
    floor = meshes.plane(2.0, subdivisions=2, prim_path="/Floor")
    near, far = _cube(1.2, name="/Near"), _cube(9.0, name="/Far")  # gaps 0.2 and 8
    key = bake_key(floor, [near, far], settings)
    assert bake_key(floor, OccluderIndex([near, far]).excluding("/Floor"), settings) == key
    moved_far = OccluderIndex([near, _cube(12.0, name="/Far")]).excluding("/Floor")
    assert bake_key(floor, moved_far, settings) == key
    moved_near = OccluderIndex([_cube(1.3, name="/Near"), far]).excluding("/Floor")
    assert bake_key(floor, moved_near, settings) != key


def test_an_empty_index_selects_nothing():
    query = _cube(0.0, name="/Query")
    assert OccluderIndex([]).triangles(query, 100.0).shape == (0, 3, 3)
    assert OccluderIndex([]).near(*query.bounds(), 100.0).tolist() == []


def test_an_index_pickles_for_worker_processes_and_selects_the_same():
    import pickle

    scene = [_cube(3.0 * k, name=f"/B{k}") for k in range(5)]
    index = OccluderIndex(scene)
    query = _cube(-1.5, name="/Query")
    before = index.triangles(query, 2.0)  # fills the corner cache
    copy = pickle.loads(pickle.dumps(index.excluding("/B0")))
    assert copy.triangles(query, 2.0).shape[0] == 0  # /B0 is the only one within reach
    assert pickle.loads(pickle.dumps(index)).triangles(query, 2.0).tobytes() == before.tobytes()
