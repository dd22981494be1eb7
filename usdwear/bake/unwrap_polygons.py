"""Polygons kept whole in an automatic UV layout (:mod:`usdwear.bake.unwrap`).

xatlas charts triangles. A polygon's triangles may land in two charts (a non-planar quad of a
sculpt folds along its diagonal, and xatlas cuts there), but the overlay authors the unwrap as
a faceVarying primvar on the mesh's own polygons: one UV per face-vertex, so every triangle of
a polygon must give its shared face-vertices the same UV.

:func:`mend` makes it so: in a polygon split across charts, the triangle of largest UV area
stays where xatlas put it and the others follow it, triangle by triangle across their shared
edges: a neighbour whose UVs already agree on that edge keeps its own (it lies in the same
chart), one that does not is unfolded across the edge isometrically (its shape on the surface,
the chart's scale, the chart's winding). The polygon then lies whole in one chart; the charts
changed this way are packed again (xatlas, its own islands kept) so nothing overlaps, and
what packing leaves inconsistent (xatlas collapses sliver triangles of long fans) is mended
once more in place.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

#: UVs of one face-vertex from two triangles of its polygon may differ by this much (UV units,
#: the same as the overlay's faceVarying check)
SAME_UV = 1e-6


def polygon_groups(corners: np.ndarray) -> np.ndarray:
    """(m,) int: the polygon of each triangle, as connected components of triangles that
    share a face-vertex id (``corners`` (m, 3))."""
    count = len(corners)
    ids = np.asarray(corners, np.int64).reshape(-1)
    incidence = coo_matrix(
        (np.ones(ids.size, np.int8), (np.repeat(np.arange(count), 3), ids)),
        shape=(count, int(ids.max()) + 1 if ids.size else 0),
    ).tocsr()
    return connected_components(incidence @ incidence.T, directed=False)[1]


def split_polygons(corners: np.ndarray, uvs: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Sorted ids (of ``groups``) of the polygons whose triangles disagree on the UV of a
    shared face-vertex."""
    ids = np.asarray(corners, np.int64).reshape(-1)
    flat = np.asarray(uvs, np.float64).reshape(-1, 2)
    first = np.full((int(ids.max()) + 1 if ids.size else 0, 2), np.nan)
    first[ids[::-1]] = flat[::-1]  # the first triangle's UV of each face-vertex
    differs = np.abs(first[ids] - flat).max(axis=1) > SAME_UV
    return np.unique(groups[np.repeat(np.arange(len(corners)), 3)[differs]])


def _twice_area(uv: np.ndarray) -> float:
    (ax, ay), (bx, by), (cx, cy) = uv
    return float((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))


def _unfolded(uv_a, uv_b, p_a, p_b, p_c, winding: float) -> np.ndarray:
    """The UV of corner ``c`` of the triangle (a, b, c) laid flat beside the edge a-b at
    ``uv_a``, ``uv_b``: the same shape as on the surface, at that edge's scale, on the side
    ``winding`` (the chart's sign of area) gives."""
    edge = p_b - p_a
    length_sq = float(edge @ edge)
    along = float((p_c - p_a) @ edge) / length_sq
    height = float(np.linalg.norm(np.cross(edge, p_c - p_a))) / np.sqrt(length_sq)
    span = uv_b - uv_a
    span_length = float(np.hypot(*span))
    left = np.array([-span[1], span[0]]) / max(span_length, 1e-30)
    return uv_a + along * span + winding * left * height * span_length / np.sqrt(length_sq)


def _mend_polygon(
    points, triangles, corners, uvs, members, moved: list, unfold: bool, anchor=None
) -> bool:
    """Lay polygon ``members`` (triangle indices) whole into its largest triangle's chart,
    in place in ``uvs`` (the triangles unfolded into it are added to ``moved``); False when
    its triangles are not connected through shared edges, or one would have to be unfolded
    and ``unfold`` is False (``uvs`` then holds a partial mend of it)."""
    if anchor is None:
        anchor = max(members, key=lambda t: abs(_twice_area(uvs[t])))
    winding = np.sign(_twice_area(uvs[anchor])) or 1.0
    placed = {int(c): uvs[anchor, k].copy() for k, c in enumerate(corners[anchor])}
    todo = [int(t) for t in members if t != anchor]
    while todo:
        left = []
        for t in todo:
            ids = [int(c) for c in corners[t]]
            known = [k for k in range(3) if ids[k] in placed]
            if len(known) < 2:
                left.append(t)
                continue
            if len(known) == 2:
                free = 3 - sum(known)
                if all(np.abs(uvs[t, k] - placed[ids[k]]).max() <= SAME_UV for k in known):
                    placed[ids[free]] = uvs[t, free].copy()  # the same chart: its own UV
                elif not unfold:
                    return False
                else:
                    a, b = (free + 1) % 3, (free + 2) % 3  # (a, b, free) in the triangle's order
                    pa, pb, pc = (points[triangles[t, k]] for k in (a, b, free))
                    placed[ids[free]] = _unfolded(
                        placed[ids[a]], placed[ids[b]], pa, pb, pc, winding
                    )
                    moved.append(t)
            uvs[t] = [placed[c] for c in ids]
        if len(left) == len(todo):
            return False
        todo = left
    return True


def mend(points, triangles, corners, uvs, *, unfold: bool = True, groups=None):
    """``(uvs, moved, unmended)``: the (m, 3, 2) float64 UVs with every split polygon laid
    whole into one chart (module doc), the triangles unfolded to get there, and the polygons
    (triangle index arrays) that could not be (their triangles share no edge path, or one
    needs unfolding and ``unfold`` is False). ``groups``: :func:`polygon_groups` of
    ``corners``, when already known."""
    uvs = np.array(uvs, dtype=np.float64)
    points = np.asarray(points, np.float64)
    groups = polygon_groups(corners) if groups is None else groups
    split = split_polygons(corners, uvs, groups)
    moved: list[int] = []
    unmended = []
    order = np.argsort(groups, kind="stable")
    bounds = np.searchsorted(groups[order], split)
    ends = np.searchsorted(groups[order], split, side="right")
    for first, last in zip(bounds, ends, strict=True):
        members = order[first:last]
        if not _mend_polygon(points, triangles, corners, uvs, members, moved, unfold):
            unmended.append(members)
    return uvs, np.asarray(moved, np.int64), unmended


def polygons_of(triangles_wanted: np.ndarray, groups: np.ndarray) -> list[np.ndarray]:
    """The polygons (triangle index arrays) holding any of ``triangles_wanted`` (``groups``:
    :func:`polygon_groups`)."""
    return [np.flatnonzero(groups == g) for g in np.unique(groups[triangles_wanted])]


def detach(points, triangles, corners, uvs, polygons) -> np.ndarray:
    """``uvs`` with each polygon of ``polygons`` (triangle index arrays) as an island of its
    own, laid flat triangle by triangle from its largest one (each unfolded across the edge
    it shares with one already laid: true shapes, none turned over, even where a non-planar
    polygon folds) at the layout's mean scale (UV per metre), each placed apart from the
    layout and from the others (no two share a UV at a shared point; packing moves them)."""
    uvs = np.array(uvs, dtype=np.float64)
    points = np.asarray(points, np.float64)
    corner_points = points[np.asarray(triangles, np.int64)]
    edges = corner_points[:, 1:] - corner_points[:, :1]
    surface = np.linalg.norm(np.cross(edges[:, 0], edges[:, 1]), axis=1)
    scale = metric_scale(points, triangles, uvs)
    for k, members in enumerate(polygons):
        anchor = int(members[np.argmax(surface[members])])
        pa, pb, pc = corner_points[anchor]
        first = np.zeros(2)
        second = np.array([float(np.linalg.norm(pb - pa)), 0.0])
        uvs[members] = np.nan  # nothing agrees: every other triangle is unfolded
        uvs[anchor] = [first, second, _unfolded(first, second, pa, pb, pc, 1.0)]
        _mend_polygon(points, triangles, corners, uvs, members, [], True, anchor=anchor)
        island = uvs[members] * scale
        uvs[members] = island - np.nanmin(island.reshape(-1, 2), axis=0) + (2.0 + 2.0 * k, 0.0)
    return uvs


def metric_scale(points, triangles, uvs) -> float:
    """UV units per metre of a layout: sqrt(UV area / surface area) over its triangles."""
    corner_points = np.asarray(points, np.float64)[np.asarray(triangles, np.int64)]
    edges = corner_points[:, 1:] - corner_points[:, :1]
    surface = float(np.linalg.norm(np.cross(edges[:, 0], edges[:, 1]), axis=1).sum())
    uvs = np.asarray(uvs, np.float64)
    flat = np.abs(
        (uvs[:, 1, 0] - uvs[:, 0, 0]) * (uvs[:, 2, 1] - uvs[:, 0, 1])
        - (uvs[:, 1, 1] - uvs[:, 0, 1]) * (uvs[:, 2, 0] - uvs[:, 0, 0])
    ).sum()
    return float(np.sqrt(flat / max(surface, 1e-30)))


def bisected(points, triangles, corners, members) -> tuple[np.ndarray, np.ndarray]:
    """Triangles ``members`` in two halves of about equal count, cut across the longest
    extent of their centres (each polygon whole on one side: by the centre of its first
    triangle when ``corners`` are known)."""
    members = np.asarray(members)
    centres = np.asarray(points, np.float64)[np.asarray(triangles)[members]].mean(axis=1)
    if corners is not None:
        groups = polygon_groups(np.asarray(corners)[members])
        _, first = np.unique(groups, return_index=True)
        centres = centres[first][groups]  # every triangle at its polygon's first centre
    axis = int(np.argmax(np.ptp(centres, axis=0)))
    order = np.argsort(centres[:, axis], kind="stable")
    cut = centres[order[len(order) // 2], axis]
    lower = centres[:, axis] < cut
    if lower.all() or not lower.any():  # every centre on the cut: split by order
        lower = np.zeros(len(members), bool)
        lower[order[: len(order) // 2]] = True
    return members[lower], members[~lower]


def welded(triangles: np.ndarray, uvs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(point_of_vertex, vertex_triangles, vertex_uvs)``: one vertex per distinct (point,
    UV) pair of the triangle corners, so a chart's triangles stay connected for repacking and
    its seams stay open."""
    key = np.concatenate(
        [np.asarray(triangles, np.float64).reshape(-1, 1), np.asarray(uvs).reshape(-1, 2)], axis=1
    )
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    vertex_triangles = inverse.reshape(-1).reshape(-1, 3).astype(np.uint32)
    return unique[:, 0].astype(np.int64), vertex_triangles, unique[:, 1:].astype(np.float32)
