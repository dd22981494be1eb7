"""Small procedural ``MeshGeometry`` builders for tests and benchmarks (pure numpy, no USD).

Every builder returns world-space geometry in stage units with face-varying UVs inside [0, 1]
(islands separated by a margin) and per-corner shading normals. Z is up unless ``up_axis`` is
given.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from usdwear.arrays.mesh import MeshGeometry

#: gap between UV islands of the atlas layouts, in UV units
ISLAND_MARGIN = 0.04


def face_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m, 3) float64 unit geometric normal of each counter-clockwise triangle."""
    corners = points[triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    return normal / np.where(length > 0, length, 1.0)


def make_geometry(
    points,
    triangles,
    uvs,
    *,
    normals=None,
    up_axis=(0.0, 0.0, 1.0),
    meters_per_unit: float = 1.0,
    object_points=None,
    prim_path: str = "/Test/Mesh",
) -> MeshGeometry:
    """Assemble a ``MeshGeometry``; ``normals`` default to flat (per-face) shading normals."""
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int32)
    if normals is None:
        normals = np.repeat(face_normals(points, triangles)[:, None, :], 3, axis=1)
    return MeshGeometry(
        prim_path=prim_path,
        points=points,
        triangles=triangles,
        uvs=None if uvs is None else np.asarray(uvs, dtype=np.float32),
        normals=np.asarray(normals, dtype=np.float32),
        object_points=points.copy() if object_points is None else np.asarray(object_points),
        up_axis=np.asarray(up_axis, dtype=np.float64),
        meters_per_unit=float(meters_per_unit),
        face_indices=np.arange(len(triangles), dtype=np.int32),
    )


def transformed(geometry: MeshGeometry, matrix, *, scale: float = 1.0) -> MeshGeometry:
    """The same surface moved by rotation ``matrix`` (3, 3) and scaled by ``scale``.

    ``meters_per_unit`` is divided by ``scale`` so the geometry keeps its size in metres; the
    up axis turns with the geometry.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    return MeshGeometry(
        prim_path=geometry.prim_path,
        points=geometry.points @ matrix.T * scale,
        triangles=geometry.triangles,
        uvs=geometry.uvs,
        normals=(geometry.normals.astype(np.float64) @ matrix.T).astype(np.float32),
        object_points=geometry.object_points * scale,
        up_axis=matrix @ geometry.up_axis,
        meters_per_unit=geometry.meters_per_unit / scale,
        face_indices=geometry.face_indices,
    )


def translated(geometry: MeshGeometry, offset) -> MeshGeometry:
    """The same mesh moved by ``offset`` (3,) in world space (object space unchanged)."""
    return MeshGeometry(
        prim_path=geometry.prim_path,
        points=geometry.points + np.asarray(offset, dtype=np.float64),
        triangles=geometry.triangles,
        uvs=geometry.uvs,
        normals=geometry.normals,
        object_points=geometry.object_points,
        up_axis=geometry.up_axis,
        meters_per_unit=geometry.meters_per_unit,
        face_indices=geometry.face_indices,
    )


def _grid(subdivisions: int):
    """Unit-square grid: (k, 2) float64 vertices and (m, 3) counter-clockwise triangles."""
    n = subdivisions + 1
    s = np.linspace(0.0, 1.0, n)
    gx, gy = np.meshgrid(s, s, indexing="xy")
    vertices = np.stack([gx.ravel(), gy.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(subdivisions), np.arange(subdivisions), indexing="xy")
    v00 = (j * n + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + n, v00 + n + 1
    triangles = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)], axis=0)
    return vertices, triangles


def plane(size: float = 1.0, *, subdivisions: int = 1, uv_inset: float = 0.0, **kwargs):
    """Square in the XY plane (z = 0) facing +Z, centred at 0; UVs span [inset, 1-inset]."""
    grid, triangles = _grid(subdivisions)
    points = np.column_stack([(grid - 0.5) * size, np.zeros(len(grid))])
    uv = uv_inset + grid * (1.0 - 2.0 * uv_inset)
    return make_geometry(points, triangles, uv[triangles], **kwargs)


def retriangulated_quad(size: float = 1.0, *, interior_points: int = 200, seed: int = 0, **kw):
    """The same square as :func:`plane`, split into an irregular Delaunay triangulation."""
    rng = np.random.default_rng(seed)
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    inner = rng.uniform(0.02, 0.98, size=(interior_points, 2))
    edge_t = rng.uniform(0.05, 0.95, size=(4, 5))
    edges = np.concatenate(
        [
            np.column_stack([edge_t[0], np.zeros(5)]),
            np.column_stack([np.ones(5), edge_t[1]]),
            np.column_stack([edge_t[2], np.ones(5)]),
            np.column_stack([np.zeros(5), edge_t[3]]),
        ]
    )
    grid = np.concatenate([corners, edges, inner])
    triangles = Delaunay(grid).simplices.astype(np.int32)
    # Delaunay does not promise a winding: make every triangle counter-clockwise (+Z)
    a, b, c = grid[triangles[:, 0]], grid[triangles[:, 1]], grid[triangles[:, 2]]
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    triangles[cross < 0] = triangles[cross < 0][:, [0, 2, 1]]
    points = np.column_stack([(grid - 0.5) * size, np.zeros(len(grid))])
    return make_geometry(points, triangles, grid[triangles], **kw)


#: (origin, u axis, v axis) of the six box faces on the unit cube [0, 1]^3, normals outward
_BOX_FACES = {
    "bottom": ((0, 1, 0), (1, 0, 0), (0, -1, 0)),
    "top": ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    "front": ((0, 0, 0), (1, 0, 0), (0, 0, 1)),
    "back": ((1, 1, 0), (-1, 0, 0), (0, 0, 1)),
    "left": ((0, 1, 0), (0, -1, 0), (0, 0, 1)),
    "right": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
}


def box(
    size=(1.0, 1.0, 1.0),
    *,
    subdivisions: int = 1,
    faces=tuple(_BOX_FACES),
    inside_out: bool = False,
    **kwargs,
):
    """Axis-aligned box with its min corner at the origin, flat-shaded, one UV island per face.

    ``faces`` selects which of bottom, top, front (y=0), back, left (x=0), right to build (an
    open box leaves some out). ``inside_out`` flips every face so normals point into the box:
    the inside of a room (the floor looks up, walls look inward).
    Islands are laid out on a 3 x 2 atlas with :data:`ISLAND_MARGIN` between them.
    """
    size = np.asarray(size, dtype=np.float64)
    grid, grid_triangles = _grid(subdivisions)
    cell = (1.0 - 4 * ISLAND_MARGIN) / 3.0
    points, triangles, uvs = [], [], []
    offset = 0
    for slot, name in enumerate(_BOX_FACES):
        if name not in faces:
            continue
        origin, axis_u, axis_v = (np.asarray(a, dtype=np.float64) for a in _BOX_FACES[name])
        face_points = origin + grid[:, :1] * axis_u + grid[:, 1:] * axis_v
        tris = grid_triangles[:, [0, 2, 1]] if inside_out else grid_triangles
        col, row = slot % 3, slot // 3
        uv0 = np.array(
            [
                ISLAND_MARGIN + col * (cell + ISLAND_MARGIN),
                ISLAND_MARGIN + row * (cell + ISLAND_MARGIN),
            ]
        )
        points.append(face_points * size)
        triangles.append(tris + offset)
        uvs.append((uv0 + grid * cell)[tris])
        offset += len(face_points)
    return make_geometry(
        np.concatenate(points), np.concatenate(triangles), np.concatenate(uvs), **kwargs
    )


def uv_sphere(
    radius: float = 1.0,
    *,
    rings: int = 24,
    segments: int = 48,
    center=(0, 0, 0),
    inward: bool = False,
    latitude_max: float = np.pi / 2,
    **kwargs,
):
    """Latitude-longitude sphere with smooth normals and an equirectangular UV layout.

    ``latitude_max`` < pi/2 cuts it below the north pole (a bowl when combined with
    ``inward=True``: the inside of a spherical cap seen from its centre, concave).
    """
    center = np.asarray(center, dtype=np.float64)
    lat = np.linspace(-np.pi / 2, latitude_max, rings + 1)
    lon = np.linspace(0.0, 2 * np.pi, segments + 1)
    glon, glat = np.meshgrid(lon, lat, indexing="xy")
    direction = np.stack(
        [np.cos(glat) * np.cos(glon), np.cos(glat) * np.sin(glon), np.sin(glat)], axis=-1
    ).reshape(-1, 3)
    uv = np.stack(
        [glon / (2 * np.pi), (glat + np.pi / 2) / (latitude_max + np.pi / 2)], axis=-1
    ).reshape(-1, 2)
    uv = 0.005 + 0.99 * uv
    n = segments + 1
    i, j = np.meshgrid(np.arange(segments), np.arange(rings), indexing="xy")
    v00 = (j * n + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + n, v00 + n + 1
    triangles = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    corner = center + radius * direction
    # drop the zero-area triangles at the poles
    tri_points = corner[triangles]
    area = np.linalg.norm(
        np.cross(tri_points[:, 1] - tri_points[:, 0], tri_points[:, 2] - tri_points[:, 0]), axis=1
    )
    triangles = triangles[area > 1e-12 * radius * radius]
    normals = direction[triangles]
    if inward:
        triangles = triangles[:, [0, 2, 1]]
        normals = -direction[triangles]
    return make_geometry(corner, triangles, uv[triangles], normals=normals, **kwargs)


def bowl(radius: float = 1.0, *, rings: int = 16, segments: int = 48, **kwargs):
    """The inside of the lower hemisphere of a sphere: a concave dish, normals toward its centre."""
    return uv_sphere(
        radius, rings=rings, segments=segments, inward=True, latitude_max=0.0, **kwargs
    )


def stair_block(
    steps: int = 12,
    *,
    width: float = 2.0,
    rise: float = 0.18,
    run: float = 0.28,
    subdivisions: int = 8,
    **kwargs,
):
    """A closed flight of stairs (treads, risers, two sides, back, bottom), Z up, stage metres.

    Each step contributes a tread and a riser island; triangle count is about
    ``4 * steps * subdivisions**2 + sides``. UV islands are packed on a grid.
    """
    quads = []  # (origin, edge_u, edge_v) counter-clockwise seen from outside
    for k in range(steps):
        y0, z0 = k * run, k * rise
        quads.append(((0, y0, z0), (width, 0, 0), (0, 0, rise)))  # riser, faces -Y
        quads.append(((0, y0, z0 + rise), (width, 0, 0), (0, run, 0)))  # tread, faces +Z
    depth, height = steps * run, steps * rise
    quads.append(((0, depth, height), (width, 0, 0), (0, 0, -height)))  # back wall, faces +Y
    quads.append(((0, depth, 0), (width, 0, 0), (0, -depth, 0)))  # bottom, faces -Z
    grid, grid_triangles = _grid(subdivisions)
    side_points, side_triangles = [], []
    # side walls: staircase profile polygons, triangulated in the YZ plane
    profile = [(0.0, 0.0)]
    for k in range(steps):
        profile += [(k * run, (k + 1) * rise), ((k + 1) * run, (k + 1) * rise)]
    profile += [(depth, 0.0)]
    profile = np.array(profile)
    # every step column is a rectangle from z=0 to the tread: two triangles per step
    for k in range(steps):
        y0, y1, z1 = k * run, (k + 1) * run, (k + 1) * rise
        side_points.append(np.array([[y0, 0.0], [y1, 0.0], [y1, z1], [y0, z1]]))
        side_triangles.append(np.array([[0, 1, 2], [0, 2, 3]]) + 4 * k)
    side_yz = np.concatenate(side_points)
    side_tris = np.concatenate(side_triangles)
    islands = len(quads) + 2
    per_row = int(np.ceil(np.sqrt(islands)))
    cell = (1.0 - (per_row + 1) * ISLAND_MARGIN / 2) / per_row
    margin = ISLAND_MARGIN / 2

    def slot_origin(slot):
        col, row = slot % per_row, slot // per_row
        return np.array([margin + col * (cell + margin), margin + row * (cell + margin)])

    points, triangles, uvs = [], [], []
    offset = 0
    for slot, (origin, eu, ev) in enumerate(quads):
        origin, eu, ev = (np.asarray(a, dtype=np.float64) for a in (origin, eu, ev))
        points.append(origin + grid[:, :1] * eu + grid[:, 1:] * ev)
        triangles.append(grid_triangles + offset)
        uvs.append((slot_origin(slot) + grid * cell)[grid_triangles])
        offset += len(grid)
    extent = max(depth, height)
    for side, x in enumerate((0.0, width)):
        pts = np.column_stack([np.full(len(side_yz), x), side_yz])
        # left side (x=0) faces -X: the YZ profile is clockwise seen from -X, so flip it
        tris = side_tris[:, [0, 2, 1]] if side == 0 else side_tris
        points.append(pts)
        triangles.append(tris + offset)
        uvs.append((slot_origin(len(quads) + side) + side_yz / extent * cell)[tris])
        offset += len(pts)
    return make_geometry(
        np.concatenate(points), np.concatenate(triangles), np.concatenate(uvs), **kwargs
    )
