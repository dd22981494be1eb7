"""Build polygon meshes whose every chart has its own place in the UV square.

A :class:`MeshBuilder` collects *charts*: a set of coplanar polygons projected onto their
plane (:meth:`MeshBuilder.add_planar`, :meth:`MeshBuilder.add_rect`) or a grid of quads with
its own flattening (:meth:`MeshBuilder.add_grid`, for curved strips). Chart coordinates are
world lengths, so packing all charts at one scale gives a uniform texel density. On
:meth:`MeshBuilder.build` the builder welds equal points, splits rectangles too long to fit,
removes T-junctions (a vertex of one face lying on the edge of another gets inserted there),
triangulates only the faces that are no longer strictly convex and packs the charts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .uvpack import pack_charts

#: Decimals kept when welding points (1e-6 stage units).
WELD_DECIMALS = 6
#: Decimals kept in authored normals (keeps the .usda text small; 1e-4 is far below shading).
NORMAL_DECIMALS = 4
#: Relative tolerance (of the mesh size) for a point to count as lying on an edge.
EDGE_TOLERANCE = 1e-7
#: Expected share of the UV square the charts fill; sizes the longest chart before packing.
EXPECTED_FILL = 0.6
#: Longest chart side as a fraction of the UV square, at the expected fill.
MAX_CHART_SIDE = 0.9
#: Default UV padding around each chart: 4 texels of a 1024 map.
DEFAULT_PADDING = 4.0 / 1024.0


@dataclass(frozen=True, eq=False)
class BuiltMesh:
    """One finished mesh, ready to author and to paint.

    Attributes
    ----------
    points : (n, 3) float64
        Object-space positions, stage units.
    face_vertex_counts : (f,) int32
    face_vertex_indices : (c,) int32
        Counter-clockwise seen from outside (right-handed).
    st_values : (q, 2) float32
        Distinct UVs, all in [0, 1]; ``st_indices`` (c,) int32 points into them per corner.
    st_indices : (c,) int32
    normals : (c, 3) float32
        Face-varying unit normals.
    triangles : (m, 3) int32
        Fan triangulation of the faces (what a consumer will bake).
    triangle_uvs : (m, 3, 2) float64
    triangle_normals : (m, 3) float64
        Geometric unit normal of each triangle.
    triangle_tags : (m,) int32
        Caller-defined surface kind of each triangle (tread, riser, ...), for painting.
    uv_scale : float
        UV units per stage unit (uniform texel density of the mesh).
    """

    points: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    st_values: np.ndarray
    st_indices: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    triangle_uvs: np.ndarray
    triangle_normals: np.ndarray
    triangle_tags: np.ndarray
    uv_scale: float

    def extent(self) -> np.ndarray:
        """(2, 3) float64 object-space bounds."""
        return np.stack([self.points.min(axis=0), self.points.max(axis=0)])


@dataclass
class _Chart:
    origin: np.ndarray | None = None  # planar charts: projection origin and axes
    u_axis: np.ndarray | None = None
    v_axis: np.ndarray | None = None


@dataclass
class _Face:
    corners: list  # (k, 3) float64 positions before welding
    uvs: list  # (k, 2) chart-local UVs, world units
    normals: list  # (k, 3)
    chart: int
    tag: int
    planar: bool
    vids: list = field(default_factory=list)


def _unit(vector) -> np.ndarray:
    vector = np.asarray(vector, dtype=np.float64)
    return vector / np.linalg.norm(vector)


def _newell_normal(polygon: np.ndarray) -> np.ndarray:
    following = np.roll(polygon, -1, axis=0)
    return np.cross(polygon, following).sum(axis=0)


def _signed_area_2d(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _cross_2d(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _strictly_convex(polygon: np.ndarray, tolerance: float) -> bool:
    count = len(polygon)
    return all(
        _cross_2d(polygon[i - 1], polygon[i], polygon[(i + 1) % count]) > tolerance
        for i in range(count)
    )


def _ear_clip(polygon: np.ndarray, tolerance: float) -> list[tuple[int, int, int]]:
    """Triangulate a simple counter-clockwise 2D polygon, keeping every vertex.

    Collinear vertices (inserted on edges) are never clipped alone, so no triangle is
    degenerate. Among the valid ears the one with the widest smallest angle goes first.
    """
    remaining = list(range(len(polygon)))
    triangles = []
    while len(remaining) > 3:
        best, best_quality = None, -1.0
        count = len(remaining)
        for position in range(count):
            a, b = remaining[position - 1], remaining[position]
            c = remaining[(position + 1) % count]
            pa, pb, pc = polygon[a], polygon[b], polygon[c]
            if _cross_2d(pa, pb, pc) <= tolerance:
                continue
            others = [k for k in remaining if k not in (a, b, c)]
            if others and _points_in_triangle(polygon[others], pa, pb, pc, tolerance):
                continue
            quality = _min_angle(pa, pb, pc)
            if quality > best_quality:
                best, best_quality = position, quality
        if best is None:
            raise ValueError("polygon cannot be triangulated without degenerate triangles")
        triangles.append((remaining[best - 1], remaining[best], remaining[(best + 1) % count]))
        del remaining[best]
    triangles.append(tuple(remaining))
    if _cross_2d(*polygon[list(triangles[-1])]) <= tolerance:
        raise ValueError("polygon leaves a degenerate last triangle")
    return triangles


def _points_in_triangle(points, a, b, c, tolerance) -> bool:
    def side(p, q):
        return (q[0] - p[0]) * (points[:, 1] - p[1]) - (q[1] - p[1]) * (points[:, 0] - p[0])

    inside = (side(a, b) >= -tolerance) & (side(b, c) >= -tolerance) & (side(c, a) >= -tolerance)
    return bool(inside.any())


def _min_angle(a, b, c) -> float:
    angles = []
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        u, v = q - p, r - p
        cosine = float(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)))
        angles.append(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return float(min(angles))


class MeshBuilder:
    """Accumulate charts, then :meth:`build` one welded, UV-packed mesh.

    Parameters
    ----------
    padding : float
        UV margin around every chart (two charts are ``2 * padding`` apart).
    """

    def __init__(self, *, padding: float = DEFAULT_PADDING) -> None:
        self._padding = padding
        self._charts: list[_Chart] = []
        self._faces: list[_Face] = []
        self._rects: list[tuple] = []

    # -- adding charts -------------------------------------------------------------------
    def add_planar(self, polygons, normal, *, tag: int, u_axis=None) -> None:
        """Add coplanar polygons as one chart, projected onto their plane.

        Parameters
        ----------
        polygons : sequence of (k, 3) array-like
            Simple polygons in one plane; their winding is fixed to face ``normal``.
        normal : (3,) array-like
            Outward direction of the surface.
        tag : int
            Surface kind stored on every triangle (for painting).
        u_axis : (3,) array-like, optional
            Direction of the chart's u in the plane (default: derived from the normal).
        """
        normal = _unit(normal)
        if u_axis is None:
            helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
            u_axis = np.cross(helper, normal)
        u_axis = _unit(np.asarray(u_axis, float) - np.dot(u_axis, normal) * normal)
        v_axis = np.cross(normal, u_axis)
        polygons = [np.asarray(p, dtype=np.float64) for p in polygons]
        origin = polygons[0][0].copy()
        chart = len(self._charts)
        self._charts.append(_Chart(origin, u_axis, v_axis))
        for polygon in polygons:
            if np.dot(_newell_normal(polygon), normal) < 0:
                polygon = np.concatenate([polygon[:1], polygon[:0:-1]])
            uvs = np.stack([(polygon - origin) @ u_axis, (polygon - origin) @ v_axis], axis=1)
            self._faces.append(
                _Face(list(polygon), list(uvs), [normal] * len(polygon), chart, tag, True)
            )

    def add_rect(self, origin, edge_u, edge_v, *, tag: int) -> None:
        """Add the rectangle ``origin + a*edge_u + b*edge_v`` (a, b in [0, 1]).

        Its outward normal is ``edge_u x edge_v``. A rectangle too long for the UV square
        is split into several charts on :meth:`build`.
        """
        self._rects.append(
            (np.asarray(origin, float), np.asarray(edge_u, float), np.asarray(edge_v, float), tag)
        )

    def add_box(self, lo, hi, *, tag: int, skip=()) -> None:
        """Add the faces of an axis-aligned box; ``skip`` names faces to leave out.

        Face names: ``-x +x -y +y -z +z`` (the outward normal).
        """
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        size = hi - lo
        ex, ey, ez = np.diag(size)
        faces = {
            "-x": (lo, ez, ey),
            "+x": (lo + ex, ey, ez),
            "-y": (lo, ex, ez),
            "+y": (lo + ey, ez, ex),
            "-z": (lo, ey, ex),
            "+z": (lo + ez, ex, ey),
        }
        for name, (origin, edge_u, edge_v) in faces.items():
            if name not in skip:
                self.add_rect(origin, edge_u, edge_v, tag=tag)

    def add_grid(self, positions, uvs, normals, *, tag: int) -> None:
        """Add a grid of quads as one chart with a caller-given flattening.

        Parameters
        ----------
        positions : (a, b, 3) array-like
            Grid points; quads are (i, j), (i+1, j), (i+1, j+1), (i, j+1). Rows that collapse
            to one point (a pole) give triangles.
        uvs : (a, b, 2) array-like
            Chart-local flattening in world units; it must be injective on the grid.
        normals : (a, b, 3) array-like
            Outward unit shading normals.
        tag : int
            Surface kind of every triangle.
        """
        positions = np.asarray(positions, float)
        uvs = np.asarray(uvs, float)
        normals = np.asarray(normals, float)
        chart = len(self._charts)
        self._charts.append(_Chart())
        rows, cols = positions.shape[:2]
        # Orientation: flip the quad order when it winds against the normals, and mirror the
        # chart when its UV winding disagrees with the 3D winding (no mirrored UVs).
        corner_ids = [(0, 0), (1, 0), (1, 1), (0, 1)]
        quads = np.stack(
            [positions[:-1, :-1], positions[1:, :-1], positions[1:, 1:], positions[:-1, 1:]], 2
        )
        quad_uvs = np.stack([uvs[:-1, :-1], uvs[1:, :-1], uvs[1:, 1:], uvs[:-1, 1:]], 2)
        # Newell normals of all quads, against the shading normals.
        newell = np.cross(quads, np.roll(quads, -1, axis=2)).sum(axis=2)
        area_3d = float(np.sum(newell * (normals[:-1, :-1] + normals[1:, 1:])))
        u, v = quad_uvs[..., 0], quad_uvs[..., 1]
        area_uv = float(np.sum(u * np.roll(v, -1, axis=2) - np.roll(u, -1, axis=2) * v))
        flip_winding = area_3d < 0
        mirror_u = (area_uv < 0) != flip_winding
        if flip_winding:
            corner_ids = corner_ids[::-1]
        if mirror_u:
            uvs = uvs * np.array([-1.0, 1.0])
        for i in range(rows - 1):
            for j in range(cols - 1):
                picks = [(i + di, j + dj) for di, dj in corner_ids]
                self._faces.append(
                    _Face(
                        [positions[p] for p in picks],
                        [uvs[p] for p in picks],
                        [_unit(normals[p]) for p in picks],
                        chart,
                        tag,
                        False,
                    )
                )

    # -- building ------------------------------------------------------------------------
    def build(self) -> BuiltMesh:
        """Weld, split, fix T-junctions, triangulate where needed and pack the charts."""
        self._split_rects()
        points, keys = [], {}

        def weld(position) -> int:
            key = tuple(np.round(position, WELD_DECIMALS) + 0.0)
            if key not in keys:
                keys[key] = len(points)
                points.append(np.asarray(position, float))
            return keys[key]

        for face in self._faces:
            face.vids = [weld(p) for p in face.corners]
        points = np.array(points)
        size = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
        self._insert_t_junctions(points, size * EDGE_TOLERANCE)
        faces = self._polygons(points, size)

        chart_ids = sorted({f[2] for f in faces})
        lo = {c: np.min([uv for f in faces if f[2] == c for uv in f[1]], axis=0) for c in chart_ids}
        hi = {c: np.max([uv for f in faces if f[2] == c for uv in f[1]], axis=0) for c in chart_ids}
        sizes = np.array([hi[c] - lo[c] for c in chart_ids])
        offsets, rotated, scale = pack_charts(sizes, padding=self._padding)
        place = {c: (lo[c], sizes[k], offsets[k], rotated[k]) for k, c in enumerate(chart_ids)}

        st_keys, st_values = {}, []
        counts, indices, st_indices, normals = [], [], [], []
        tris, tri_uvs, tri_tags = [], [], []
        for vids, uvs, chart, tag, corner_normals in faces:
            low, extent, offset, turn = place[chart]
            packed = []
            for vid, uv in zip(vids, uvs, strict=True):
                local = np.asarray(uv) - low
                if turn:
                    local = np.array([extent[1] - local[1], local[0]])
                value = local * scale + offset
                # A closed strip (a cylinder side) holds one point at both chart ends.
                key = (chart, vid, *np.round(local, WELD_DECIMALS + 3))
                if key not in st_keys:
                    st_keys[key] = len(st_values)
                    st_values.append(value)
                packed.append(st_values[st_keys[key]])
                st_indices.append(st_keys[key])
            counts.append(len(vids))
            indices.extend(vids)
            normals.extend(corner_normals)
            for k in range(1, len(vids) - 1):
                corner = [0, k, k + 1]
                tris.append([vids[c] for c in corner])
                tri_uvs.append([packed[c] for c in corner])
                tri_tags.append(tag)
        tris = np.array(tris, np.int32)
        corners = points[tris]
        tri_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        tri_normals /= np.linalg.norm(tri_normals, axis=1, keepdims=True)
        return BuiltMesh(
            points=points,
            face_vertex_counts=np.array(counts, np.int32),
            face_vertex_indices=np.array(indices, np.int32),
            st_values=np.array(st_values, np.float32),
            st_indices=np.array(st_indices, np.int32),
            normals=np.round(np.array(normals), NORMAL_DECIMALS).astype(np.float32),
            triangles=tris,
            triangle_uvs=np.array(tri_uvs, np.float64),
            triangle_normals=tri_normals,
            triangle_tags=np.array(tri_tags, np.int32),
            uv_scale=float(scale),
        )

    def _split_rects(self) -> None:
        """Turn pending rectangles into planar charts, splitting any that would not fit."""
        area = sum(np.linalg.norm(np.cross(eu, ev)) for _, eu, ev, _ in self._rects)
        for face in self._faces:
            area += 0.5 * np.linalg.norm(_newell_normal(np.array(face.corners)))
        expected_scale = np.sqrt(EXPECTED_FILL / area)
        longest = MAX_CHART_SIDE / expected_scale
        for origin, edge_u, edge_v, tag in self._rects:
            pieces_u = int(np.ceil(np.linalg.norm(edge_u) / longest))
            pieces_v = int(np.ceil(np.linalg.norm(edge_v) / longest))
            normal = np.cross(edge_u, edge_v)
            for a in range(pieces_u):
                for b in range(pieces_v):
                    corner = origin + edge_u * (a / pieces_u) + edge_v * (b / pieces_v)
                    du, dv = edge_u / pieces_u, edge_v / pieces_v
                    quad = [corner, corner + du, corner + du + dv, corner + dv]
                    self.add_planar([quad], normal, tag=tag, u_axis=edge_u)
        self._rects = []

    def _insert_t_junctions(self, points: np.ndarray, tolerance: float) -> None:
        """Insert every planar-face point that lies inside an edge of a planar face."""
        planar_ids = np.unique(
            np.array([v for f in self._faces if f.planar for v in f.vids], dtype=np.int64)
        )
        if planar_ids.size == 0:
            return
        candidates = points[planar_ids]
        for face in self._faces:
            if not face.planar:
                continue
            chart = self._charts[face.chart]
            new_vids, new_corners = [], []
            count = len(face.vids)
            for k in range(count):
                a, b = face.vids[k], face.vids[(k + 1) % count]
                new_vids.append(a)
                new_corners.append(points[a])
                edge = points[b] - points[a]
                length2 = float(np.dot(edge, edge))
                t = (candidates - points[a]) @ edge / length2
                foot = points[a] + t[:, None] * edge
                distance = np.linalg.norm(candidates - foot, axis=1)
                margin = tolerance / np.sqrt(length2)
                on_edge = (t > margin) & (t < 1 - margin) & (distance < tolerance)
                for index in np.argsort(t[on_edge], kind="stable"):
                    vid = int(planar_ids[on_edge][index])
                    new_vids.append(vid)
                    new_corners.append(points[vid])
            if len(new_vids) != count:
                relative = np.array(new_corners) - chart.origin
                face.vids = new_vids
                face.corners = new_corners
                face.uvs = list(np.stack([relative @ chart.u_axis, relative @ chart.v_axis], 1))
                face.normals = [face.normals[0]] * len(new_vids)

    def _polygons(self, points: np.ndarray, size: float) -> list[tuple]:
        """Final faces ``(vids, uvs, chart, tag, normals)``; non-convex ones become triangles."""
        result = []
        for face in self._faces:
            vids, uvs, normals = [], [], []
            for k, vid in enumerate(face.vids):  # drop repeats (collapsed pole rows)
                if vids and vids[-1] == vid:
                    continue
                vids.append(vid)
                uvs.append(face.uvs[k])
                normals.append(face.normals[k])
            if len(vids) > 1 and vids[0] == vids[-1]:
                vids, uvs, normals = vids[:-1], uvs[:-1], normals[:-1]
            if len(vids) < 3:
                continue
            flat = np.array(uvs)
            tolerance = (size * 1e-6) ** 2
            if len(vids) == 3 or _strictly_convex(flat, tolerance):
                result.append((vids, uvs, face.chart, face.tag, normals))
                continue
            for tri in _ear_clip(flat, tolerance):
                result.append(
                    (
                        [vids[k] for k in tri],
                        [uvs[k] for k in tri],
                        face.chart,
                        face.tag,
                        [normals[k] for k in tri],
                    )
                )
        return result
