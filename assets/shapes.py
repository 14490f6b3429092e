"""Mesh primitives for the procedural CAD library, in plain numpy.

Every primitive returns a :class:`Part`: a closed triangle mesh with outward-facing
(counter-clockwise) triangles, per-vertex normals, and the name of its material.
Vertices are duplicated along creases (box edges, cylinder rims, loft segments) so
that the stored normals shade flat faces flat and round surfaces round.

Written here rather than taken from trimesh.creation so that the library's bytes
depend only on this code and numpy (``bindelta assets build`` is bit-for-bit
reproducible), not on the version of a mesh library. Units are arbitrary; the
library normalises each model afterwards. Axes are the Pascal3D+ object frame
(z up, front toward -y, x to the object's right).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np


@dataclass
class Part:
    """A closed triangle mesh of one material.

    vertices: (V, 3) float64; faces: (F, 3) int64 indices, counter-clockwise seen
    from outside; normals: (V, 3) unit vertex normals; material: a key of
    :data:`bindelta.assets.materials.MATERIALS` or a model-specific material name.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    material: str

    def transformed(self, matrix: np.ndarray) -> "Part":
        """This part under a 4x4 similarity transform (rotation, uniform scale, translation)."""
        m = np.asarray(matrix, dtype=np.float64)
        v = self.vertices @ m[:3, :3].T + m[:3, 3]
        n = self.normals @ m[:3, :3].T
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        # a mirror turns counter-clockwise triangles clockwise: reverse them
        faces = self.faces if np.linalg.det(m[:3, :3]) > 0 else self.faces[:, ::-1].copy()
        return Part(v, faces, n, self.material)

    def mirrored_x(self) -> "Part":
        """The mirror image across the plane x = 0 (left <-> right)."""
        return self.transformed(np.diag([-1.0, 1.0, 1.0, 1.0]))


def _normals_from_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(norm, 1e-12)


def _part(vertices, faces, material) -> Part:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    return Part(v, f, _normals_from_faces(v, f), material)


def merge(parts: Iterable[Part]) -> Part:
    """Concatenate parts of the same material into one part (normals kept)."""
    parts = list(parts)
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    return Part(
        np.concatenate([p.vertices for p in parts]),
        np.concatenate([p.faces + o for p, o in zip(parts, offsets)]),
        np.concatenate([p.normals for p in parts]),
        parts[0].material,
    )


# --------------------------------------------------------------------------- #
# frames for oriented primitives
# --------------------------------------------------------------------------- #
def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors u, v with (u, v, axis) right-handed orthonormal."""
    axis = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, axis)
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def circle(center, axis, radius, sections: int = 24, rz: float | None = None) -> np.ndarray:
    """(sections, 3) points of a circle (or ellipse with second radius rz) around ``axis``,
    counter-clockwise about the axis."""
    axis = np.asarray(axis, dtype=np.float64)
    u, v = _frame(axis)
    t = np.arange(sections) * (2 * np.pi / sections)
    r2 = radius if rz is None else rz
    return np.asarray(center, float) + np.outer(np.cos(t) * radius, u) + np.outer(np.sin(t) * r2, v)


def rounded_rect_y(y: float, width: float, z_bottom: float, z_top: float, radius: float,
                   corner_sections: int = 4, x_center: float = 0.0) -> np.ndarray:
    """A rounded rectangle in the plane at ``y`` (x across, z up), counter-clockwise about +y.

    ``radius`` is clipped to half the smaller side. Used as loft cross-sections of
    vehicle bodies running along y.
    """
    h = z_top - z_bottom
    r = float(np.clip(radius, 1e-4, 0.5 * min(width, h) - 1e-6))
    cx = [x_center + width / 2 - r, x_center - width / 2 + r]
    cz = [z_bottom + r, z_top - r]
    # counter-clockwise about +y: seen from +y looking toward -y, x points left; the
    # sequence below (angles measured in the (z, x) plane) is CCW about +y.
    pts = []
    # corners by increasing angle: (top, +x), (bottom, +x), (bottom, -x), (top, -x)
    corners = [(cz[1], cx[0], 0.0), (cz[0], cx[0], 0.5), (cz[0], cx[1], 1.0), (cz[1], cx[1], 1.5)]
    for zc, xc, start in corners:
        for k in range(corner_sections + 1):
            a = np.pi * (start + 0.5 * k / corner_sections)
            pts.append([xc + r * np.sin(a), y, zc + r * np.cos(a)])
    return np.asarray(pts)


# --------------------------------------------------------------------------- #
# primitives
# --------------------------------------------------------------------------- #
def box(center, size, material: str) -> Part:
    """Axis-aligned box of ``size`` (sx, sy, sz) at ``center``, 24 vertices (flat faces)."""
    c = np.asarray(center, float)
    s = np.asarray(size, float) / 2
    verts, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u_axis, v_axis = [(1, 2), (2, 0), (0, 1)][axis]
            u = np.zeros(3); u[u_axis] = 1.0
            v = np.zeros(3); v[v_axis] = 1.0
            if sign < 0:
                u, v = v, u
            base = len(verts)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(c + n * s + (u * a + v * b) * s)
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return _part(verts, faces, material)


def loft(rings: Sequence[np.ndarray], material: str, smooth_along: bool = False,
         cap_start: bool = True, cap_end: bool = True) -> Part:
    """Skin a sequence of planar convex rings into a closed tube.

    rings: list of (N, 3) loops, all with the same N, each counter-clockwise about
    the direction from the first ring to the last. A ring may shrink to (nearly) a
    point. ``smooth_along`` shares vertices between segments (round along the
    length, e.g. a bottle); otherwise each segment has its own vertices, so a bend
    between segments stays a crease (a car's bonnet and windscreen). Caps are flat.
    """
    rings = [np.asarray(r, dtype=np.float64) for r in rings]
    n = len(rings[0])
    if any(len(r) != n for r in rings):
        raise ValueError("loft rings must all have the same number of points")
    j = np.arange(n)
    jn = (j + 1) % n
    parts = []
    if smooth_along:
        verts = np.concatenate(rings)
        faces = []
        for i in range(len(rings) - 1):
            a, b, c, e = i * n + j, i * n + jn, (i + 1) * n + jn, (i + 1) * n + j
            faces += [np.stack([a, b, c], 1), np.stack([a, c, e], 1)]
        parts.append(_part(verts, np.concatenate(faces), material))
    else:
        for i in range(len(rings) - 1):
            verts = np.concatenate([rings[i], rings[i + 1]])
            a, b, c, e = j, jn, n + jn, n + j
            faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, e], 1)])
            parts.append(_part(verts, faces, material))
    for ring, is_start, wanted in ((rings[0], True, cap_start), (rings[-1], False, cap_end)):
        if not wanted:
            continue
        centre = ring.mean(0)
        verts = np.concatenate([ring, centre[None]])
        faces = np.stack([np.full(n, n), jn, j], 1) if is_start else np.stack([np.full(n, n), j, jn], 1)
        parts.append(_part(verts, faces, material))
    return merge(parts)


def cylinder(p0, p1, radius: float, material: str, sections: int = 20, radius1: float | None = None) -> Part:
    """A closed cylinder (or truncated cone: radius at p0, ``radius1`` at p1) from p0 to p1."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    r1 = radius if radius1 is None else radius1
    return loft([circle(p0, axis, radius, sections), circle(p1, axis, r1, sections)], material)


def tube(points: Sequence, radius: float, material: str, sections: int = 12) -> Part:
    """A polyline of cylinders of one radius, with a sphere at each inner joint."""
    pts = [np.asarray(p, float) for p in points]
    parts = [cylinder(a, b, radius, material, sections) for a, b in zip(pts[:-1], pts[1:])]
    parts += [ellipsoid(p, (radius, radius, radius), material, 8, sections) for p in pts[1:-1]]
    return merge(parts)


def lathe(profile: Sequence[tuple[float, float]], material: str, center=(0.0, 0.0, 0.0),
          sections: int = 32, smooth: bool = True) -> Part:
    """A solid of revolution about the z axis through ``center``.

    profile: (radius, z) pairs from bottom to top; radii > 0 (use a tiny radius to
    close a tip). ``smooth`` rounds the surface along the profile too.
    """
    c = np.asarray(center, float)
    rings = [circle(c + [0.0, 0.0, z], [0.0, 0.0, 1.0], max(r, 1e-4), sections) for r, z in profile]
    return loft(rings, material, smooth_along=smooth)


def ellipsoid(center, radii, material: str, stacks: int = 12, slices: int = 20) -> Part:
    """An ellipsoid with semi-axes ``radii`` (rx, ry, rz), smooth."""
    c, r = np.asarray(center, float), np.asarray(radii, float)
    phi = np.linspace(0.0, np.pi, stacks + 1)[1:-1]
    theta = np.arange(slices) * (2 * np.pi / slices)
    ring = np.stack(
        [np.outer(np.sin(phi), np.cos(theta)), np.outer(np.sin(phi), np.sin(theta)),
         np.outer(-np.cos(phi), np.ones_like(theta))], -1
    ).reshape(-1, 3)
    verts = np.concatenate([[[0.0, 0.0, -1.0]], ring, [[0.0, 0.0, 1.0]]])
    faces = []
    j = np.arange(slices)
    jn = (j + 1) % slices
    faces.append(np.stack([np.zeros(slices, int), 1 + jn, 1 + j], 1))
    for i in range(stacks - 2):
        a, b = 1 + i * slices + j, 1 + i * slices + jn
        c2, d = 1 + (i + 1) * slices + jn, 1 + (i + 1) * slices + j
        faces += [np.stack([a, b, c2], 1), np.stack([a, c2, d], 1)]
    top = len(verts) - 1
    last = 1 + (stacks - 2) * slices
    faces.append(np.stack([np.full(slices, top), last + j, last + jn], 1))
    unit = verts
    verts = c + unit * r
    normals = unit / np.where(r == 0, 1.0, r)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Part(verts, np.concatenate(faces).astype(np.int64), normals, material)


def torus(center, axis, major_radius: float, minor_radius: float, material: str,
          major_sections: int = 32, minor_sections: int = 12) -> Part:
    """A torus around ``axis`` (a tyre: axis along x for a wheel rolling along y)."""
    c = np.asarray(center, float)
    ax = np.asarray(axis, float) / np.linalg.norm(axis)
    u, v = _frame(ax)
    t = np.arange(major_sections) * (2 * np.pi / major_sections)
    p = np.arange(minor_sections) * (2 * np.pi / minor_sections)
    radial = np.outer(np.cos(t), u) + np.outer(np.sin(t), v)  # (M, 3)
    normals = (radial[:, None, :] * np.cos(p)[None, :, None] + ax[None, None, :] * np.sin(p)[None, :, None])
    verts = c + radial[:, None, :] * major_radius + normals * minor_radius
    M, m = major_sections, minor_sections
    i, k = np.meshgrid(np.arange(M), np.arange(m), indexing="ij")
    i, k = i.ravel(), k.ravel()
    idx = lambda a, b: (a % M) * m + (b % m)  # noqa: E731
    a, b, c2, d = idx(i, k), idx(i + 1, k), idx(i + 1, k + 1), idx(i, k + 1)
    faces = np.concatenate([np.stack([a, b, c2], 1), np.stack([a, c2, d], 1)])
    return Part(verts.reshape(-1, 3), faces.astype(np.int64), normals.reshape(-1, 3), material)


def wheel(center, radius: float, width: float, tyre: str, hub: str, sections: int = 24) -> list[Part]:
    """A car-style wheel rolling along y (axle along x): tyre cylinder plus hub caps."""
    c = np.asarray(center, float)
    half = np.array([width / 2, 0.0, 0.0])
    parts = [cylinder(c - half, c + half, radius, tyre, sections)]
    cap = np.array([width * 0.04, 0.0, 0.0])
    parts.append(cylinder(c + half - cap, c + half + cap, radius * 0.6, hub, sections))
    parts.append(cylinder(c - half - cap, c - half + cap, radius * 0.6, hub, sections))
    return parts


def panel(corners: Sequence, thickness: float, material: str) -> Part:
    """A thin slab over a planar convex polygon ``corners`` (counter-clockwise seen from
    the side its normal points to), extruded by ``thickness`` along the normal both ways."""
    pts = np.asarray(corners, float)
    n = np.cross(pts[1] - pts[0], pts[2] - pts[0])
    n /= np.linalg.norm(n)
    off = n * thickness / 2
    return loft([pts - off, pts + off], material)
