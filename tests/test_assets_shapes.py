"""Mesh primitives: closed, outward-facing, correct sizes."""
import numpy as np
import pytest

from bindelta.assets import shapes


def signed_volume(part):
    t = part.vertices[part.faces]
    return np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0


def closed_by_position(part):
    """Every edge (by vertex positions) is shared by exactly two triangles, in opposite directions."""
    key = {tuple(np.round(v, 9)): i for i, v in enumerate(part.vertices)}
    ids = np.array([key[tuple(np.round(v, 9))] for v in part.vertices])
    f = ids[part.faces]
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    directed = directed[directed[:, 0] != directed[:, 1]]
    fwd = {tuple(e) for e in directed.tolist()}
    return len(fwd) == len(directed) and all((b, a) in fwd for a, b in fwd)


@pytest.mark.parametrize("make,volume", [
    (lambda: shapes.box([1, 2, 3], [2, 3, 4], "m"), 24.0),
    (lambda: shapes.cylinder([0, 0, 0], [0, 0, 2], 1.0, "m", sections=64), 2 * np.pi * (64 / (2 * np.pi)) * np.sin(2 * np.pi / 64)),
    (lambda: shapes.cylinder([0, 0, 0], [1, 1, 0], 0.5, "m", radius1=0.2), None),
    (lambda: shapes.ellipsoid([0, 0, 0], [1, 2, 3], "m", 24, 48), 4 / 3 * np.pi * 6),
    (lambda: shapes.torus([0, 0, 0], [1, 0, 0], 2.0, 0.5, "m", 64, 32), 2 * np.pi ** 2 * 2.0 * 0.25),
    (lambda: shapes.lathe([(1.0, 0.0), (1.0, 1.0), (0.3, 1.5)], "m"), None),
    (lambda: shapes.panel([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], 0.1, "m"), 0.1),
    (lambda: shapes.loft([shapes.rounded_rect_y(0.0, 1.0, 0.0, 1.0, 0.2), shapes.rounded_rect_y(2.0, 1.0, 0.0, 1.0, 0.2)], "m"), None),
])
def test_primitives_are_closed_and_outward(make, volume):
    part = make()
    assert part.faces.min() >= 0 and part.faces.max() < len(part.vertices)
    np.testing.assert_allclose(np.linalg.norm(part.normals, axis=1), 1.0, atol=1e-9)
    v = signed_volume(part)
    assert v > 0, "triangles must face outward (counter-clockwise seen from outside)"
    if volume is not None:
        assert abs(v - volume) / volume < 0.02
    assert closed_by_position(part)


def test_tube_components_are_outward():
    """A tube is cylinders plus joint spheres (overlapping closed shells)."""
    part = shapes.tube([[0, 0, 0], [1, 0, 0], [1, 1, 0]], 0.1, "m")
    assert signed_volume(part) > 2 * np.pi * 0.01 * 0.9


def test_normals_point_outward():
    part = shapes.ellipsoid([0, 0, 0], [1, 1, 1], "m")
    assert np.all(np.einsum("ij,ij->i", part.normals, part.vertices) > 0)
    box = shapes.box([0, 0, 0], [1, 1, 1], "m")
    assert np.all(np.einsum("ij,ij->i", box.normals, box.vertices) > 0)


def test_mirror_keeps_outward_faces():
    part = shapes.cylinder([0.5, 0, 0], [1.5, 0.2, 0.3], 0.2, "m")
    mirrored = part.mirrored_x()
    assert signed_volume(mirrored) == pytest.approx(signed_volume(part))
    np.testing.assert_allclose(mirrored.vertices[:, 0], -part.vertices[:, 0])


def test_rounded_rect_ring_is_counter_clockwise_about_y():
    ring = shapes.rounded_rect_y(0.0, 2.0, 0.0, 1.0, 0.2)
    xz = ring[:, [2, 0]]  # (z, x): counter-clockwise about +y means positive area in the (z, x) plane
    area = 0.5 * np.sum(xz[:, 0] * np.roll(xz[:, 1], -1) - np.roll(xz[:, 0], -1) * xz[:, 1])
    assert area > 0
    assert ring[:, 0].max() == pytest.approx(1.0) and ring[:, 2].max() == pytest.approx(1.0)
