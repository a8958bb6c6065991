"""Triangle meshes for the viewer: MuJoCo primitive geoms tessellated, transformed, coloured and merged (numpy)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

_SEGMENTS = 20  # around a circle
_RINGS = 10  # pole to pole


@dataclass(frozen=True)
class TriMesh:
    """``vertices`` (V, 3) float32, ``faces`` (F, 3) uint32 indices, ``colors`` (V, 4) uint8 RGBA or None."""

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray | None = None

    def transformed(self, R: np.ndarray, p: np.ndarray) -> TriMesh:
        v = (np.asarray(self.vertices, dtype=np.float64) @ np.asarray(R).T + np.asarray(p)).astype(np.float32)
        return TriMesh(v, self.faces, self.colors)

    def colored(self, rgba: np.ndarray) -> TriMesh:
        """One colour (floats 0..1) for every vertex."""
        c = np.clip(np.round(np.asarray(rgba, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)
        return TriMesh(self.vertices, self.faces, np.broadcast_to(c, (len(self.vertices), 4)).copy())


def decimate(mesh: TriMesh, keep: float, min_faces: int = 200) -> TriMesh:
    """Fewer triangles (``keep``: the share kept, 1 = all) by quadric decimation (fast-simplification); meshes
    with fewer than ``min_faces`` are left alone. Colours must be assigned afterwards."""
    if keep >= 1.0 or len(mesh.faces) < min_faces:
        return mesh
    import fast_simplification

    v, f = fast_simplification.simplify(
        mesh.vertices.astype(np.float32), mesh.faces.astype(np.int64), target_reduction=1.0 - keep, agg=7
    )
    if len(f) == 0:
        return mesh
    return TriMesh(np.asarray(v, np.float32), np.asarray(f, np.uint32))


def merge(meshes: list[TriMesh]) -> TriMesh:
    """One mesh holding all of ``meshes`` (colours kept; a mesh without colours gets mid grey)."""
    verts, faces, colors = [], [], []
    offset = 0
    for m in meshes:
        verts.append(m.vertices)
        faces.append(m.faces.astype(np.uint32) + np.uint32(offset))
        c = m.colors if m.colors is not None else np.full((len(m.vertices), 4), (128, 128, 128, 255), np.uint8)
        colors.append(c)
        offset += len(m.vertices)
    return TriMesh(np.concatenate(verts), np.concatenate(faces), np.concatenate(colors))


def box_mesh(half: np.ndarray) -> TriMesh:
    hx, hy, hz = (float(x) for x in half[:3])
    v = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float32)
    # vertex index = 4*ix + 2*iy + iz
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [(a, b, c) for a, b, c, _ in quads] + [(a, c, d) for a, _, c, d in quads]
    return TriMesh(v, np.array(f, np.uint32))


def _ring_faces(n_rings: int, n_seg: int, start: int = 0) -> list[tuple[int, int, int]]:
    """Quads between consecutive rings of ``n_seg`` vertices each, split in triangles."""
    out = []
    for r in range(n_rings - 1):
        for s in range(n_seg):
            a = start + r * n_seg + s
            b = start + r * n_seg + (s + 1) % n_seg
            c, d = a + n_seg, b + n_seg
            out += [(a, d, b), (a, c, d)]  # outward: ring r + 1 lies below ring r
    return out


def ellipsoid_mesh(half: np.ndarray) -> TriMesh:
    theta = np.linspace(0.0, np.pi, _RINGS + 1)[1:-1]
    phi = np.linspace(0.0, 2 * np.pi, _SEGMENTS, endpoint=False)
    ring = np.stack(
        [
            np.sin(theta)[:, None] * np.cos(phi)[None, :],
            np.sin(theta)[:, None] * np.sin(phi)[None, :],
            np.repeat(np.cos(theta)[:, None], _SEGMENTS, 1),
        ],
        axis=-1,
    ).reshape(-1, 3)
    v = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]]) * np.asarray(half[:3], dtype=np.float64)
    n = len(theta)
    top, bottom = 0, len(v) - 1
    f = [(top, 1 + s, 1 + (s + 1) % _SEGMENTS) for s in range(_SEGMENTS)]
    f += _ring_faces(n, _SEGMENTS, start=1)
    last = 1 + (n - 1) * _SEGMENTS
    f += [(bottom, last + (s + 1) % _SEGMENTS, last + s) for s in range(_SEGMENTS)]
    return TriMesh(v.astype(np.float32), np.array(f, np.uint32))


def cylinder_mesh(radius: float, half_length: float) -> TriMesh:
    phi = np.linspace(0.0, 2 * np.pi, _SEGMENTS, endpoint=False)
    circle = np.stack([radius * np.cos(phi), radius * np.sin(phi)], axis=-1)
    rings = [np.column_stack([circle, np.full(_SEGMENTS, z)]) for z in (half_length, -half_length)]
    v = np.concatenate([*rings, [[0.0, 0.0, half_length], [0.0, 0.0, -half_length]]])
    f = _ring_faces(2, _SEGMENTS)
    top, bottom = 2 * _SEGMENTS, 2 * _SEGMENTS + 1
    f += [(top, s, (s + 1) % _SEGMENTS) for s in range(_SEGMENTS)]
    f += [(bottom, _SEGMENTS + (s + 1) % _SEGMENTS, _SEGMENTS + s) for s in range(_SEGMENTS)]
    return TriMesh(v.astype(np.float32), np.array(f, np.uint32))


def capsule_mesh(radius: float, half_length: float) -> TriMesh:
    cyl = cylinder_mesh(radius, half_length)
    caps = [
        ellipsoid_mesh(np.array([radius] * 3)).transformed(np.eye(3), np.array([0.0, 0.0, z]))
        for z in (half_length, -half_length)
    ]
    return merge([cyl, *caps])


def primitive_mesh(geom_type: int, size: np.ndarray) -> TriMesh | None:
    """A MuJoCo primitive geom (``mjtGeom``, ``geom_size`` semantics) as a mesh in its own frame; None for
    types the viewer does not draw (planes, height fields, SDFs)."""
    s = np.asarray(size, dtype=np.float64)
    if geom_type == mujoco.mjtGeom.mjGEOM_BOX:
        return box_mesh(s)
    if geom_type == mujoco.mjtGeom.mjGEOM_SPHERE:
        return ellipsoid_mesh(np.array([s[0]] * 3))
    if geom_type == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return ellipsoid_mesh(s)
    if geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return cylinder_mesh(float(s[0]), float(s[1]))
    if geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return capsule_mesh(float(s[0]), float(s[1]))
    return None
