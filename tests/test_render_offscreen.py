"""The real pyrender/OSMesa renderer agrees with geometry.py's Pascal3D+ camera."""
import math

import numpy as np
import pytest

from bindelta import geometry as g
from bindelta.render.backend import RenderBackendError, select_backend
from bindelta.render.offscreen import OffscreenRenderer
from bindelta.render.testscene import FACE_COLOURS, TEST_DISTANCE, TEST_YFOV_DEG, orientation_scene, write_test_sheet

SIZE = 96


@pytest.fixture(scope="module")
def renderer():
    with OffscreenRenderer(SIZE, SIZE) as r:
        yield r


def closest_face(rgb):
    """Which face colour an observed (lit) colour is: achromatic by brightness, else by hue."""
    names = {(0, -1, 0): "front", (0, 1, 0): "back", (1, 0, 0): "right", (-1, 0, 0): "left"}
    if rgb.max() - rgb.min() < 40:
        return "top" if rgb.mean() > 140 else "bottom"
    unit = lambda c: np.asarray(c, float) / np.linalg.norm(c)  # noqa: E731
    return names[max(names, key=lambda n: unit(FACE_COLOURS[n]) @ unit(rgb))]


@pytest.mark.parametrize(
    "view,face",
    [((0, 0, 0), "front"), ((90, 0, 0), "right"), ((180, 0, 0), "back"),
     ((270, 0, 0), "left"), ((30, 89, 0), "top"), ((30, -89, 0), "bottom")],
)
def test_viewpoint_shows_the_expected_face(renderer, view, face):
    scene = orientation_scene()
    v = renderer.render(scene, *view, TEST_DISTANCE, TEST_YFOV_DEG)
    assert v.color.shape == (SIZE, SIZE, 3) and v.mask.dtype == bool
    rgb = v.color[SIZE // 2 - 12 : SIZE // 2 - 6, SIZE // 2 + 10 : SIZE // 2 + 16].reshape(-1, 3).mean(0)
    assert closest_face(rgb) == face


def test_rendered_marker_lands_where_project_says(renderer):
    """A small sphere at a known object point appears at geometry.project's pixel, theta included."""
    import pyrender
    import trimesh

    point = np.array([0.25, -0.1, 0.15])
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    sphere.apply_translation(point)
    scene = pyrender.Scene(ambient_light=np.ones(3))
    scene.add(pyrender.Mesh.from_trimesh(sphere))
    focal_px = (SIZE / 2) / math.tan(math.radians(TEST_YFOV_DEG) / 2)
    for a, e, t in [(0, 0, 0), (40, 20, 0), (200, -15, 25), (310, 45, -60)]:
        view = renderer.render(scene, a, e, t, 2.0, TEST_YFOV_DEG)
        ys, xs = np.nonzero(view.mask)
        assert len(xs) > 5
        # pixel centres are at +0.5
        centroid = np.array([xs.mean() + 0.5, ys.mean() + 0.5])
        expected = g.project(point[None], a, e, t, 2.0, focal_px, np.array([SIZE / 2, SIZE / 2]), 1.0)[0]
        assert np.linalg.norm(centroid - expected) < 0.75, (a, e, t, centroid, expected)


def test_unknown_backend_is_one_clear_line():
    with pytest.raises(RenderBackendError, match="use one of osmesa, egl"):
        select_backend("vulkan")


def test_write_test_sheet(tmp_path):
    from PIL import Image

    path = write_test_sheet(tmp_path / "sheet.png", size=48)
    im = np.asarray(Image.open(path))
    assert im.ndim == 3 and im.shape[0] > 48 and im.shape[1] > 4 * 48
    # the sheet holds rendered colour (red front, green right), not only background
    assert (im[..., 0] > 150).any() and (im[..., 1] > 150).any()
