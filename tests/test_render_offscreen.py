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


def _lit_scene(pyrender, models, hidden, texture_rgb):
    """Two library models (the second hidden), one part textured, three point lights."""
    from bindelta.render.scene import deterministic_scene, model_meshes

    scene = deterministic_scene(pyrender.Scene(bg_color=np.zeros(4), ambient_light=np.full(3, 0.2)))
    for k, m in enumerate(models):
        for mesh in model_meshes(load_scene(m)):
            mesh.is_visible = k != hidden
            if k == 0:
                prim = mesh.primitives[0]
                from bindelta.render.textures import box_uv

                prim.texcoord_0 = box_uv(prim.positions, prim.normals)
                prim.material.baseColorTexture = pyrender.Texture(source=texture_rgb, source_channels="RGB")
            scene.add(mesh)
    for az in (30, 150, 260):
        pose = np.eye(4)
        pose[:3, 3] = g.camera_centre(az, 35, 4.0)
        scene.add(pyrender.PointLight(color=np.ones(3), intensity=40.0), pose=pose)
    return scene


def load_scene(path):
    from bindelta.assets.loaders import load_model

    return load_model(path).scene


def test_lean_renderer_draws_what_pyrender_draws(library):
    """bindelta's renderer (render/offscreen.py: visible meshes only, uniforms set once per
    program) gives the same colour and depth, to the bit, as pyrender's own, over views with
    a hidden model, a texture and point lights, and after the shown model changes."""
    import pyrender

    from bindelta.assets.library import library_models

    models = [m.path for m in library_models(library, category="car")[:2]]
    texture = (np.random.default_rng(0).uniform(0, 255, (32, 32, 3))).astype(np.uint8)
    ours, theirs = _lit_scene(pyrender, models, 1, texture), _lit_scene(pyrender, models, 1, texture)
    plain = pyrender.OffscreenRenderer(SIZE, SIZE)
    with OffscreenRenderer(SIZE, SIZE) as lean:
        for step, (a, e, t) in enumerate([(0, 10, 0), (75, 25, 5), (200, -5, -10), (320, 40, 0)]):
            if step == 2:  # show the other model
                for scene in (ours, theirs):
                    for node in scene.mesh_nodes:
                        node.mesh.is_visible = not node.mesh.is_visible
            pose = g.camera_pose(a, e, t, 2.5)
            mine = lean.render_intrinsics(ours, pose, 220.0, 200.0, SIZE / 2, SIZE / 2 + 3, 1.5, 3.5)
            cam = theirs.add(pyrender.IntrinsicsCamera(fx=220.0, fy=200.0, cx=SIZE / 2, cy=SIZE / 2 + 3,
                                                       znear=1.5, zfar=3.5), pose=pose)
            colour, depth = plain.render(theirs)
            theirs.remove_node(cam)
            assert (depth > 0).mean() > 0.05
            assert np.array_equal(mine[0], colour) and np.array_equal(mine[1], depth), (a, e, t)
    plain.delete()


def test_no_shader_is_compiled_after_the_first_frames(library, tmp_path):
    """pyrender caches a compiled program per set of shader defines: after a job's first
    shard has drawn each kind of part, no later frame compiles one (a cache keyed on
    something that changes per frame, like PyOpenGL 3.1's OSMesa context handle before
    render/backend.py fixed it, recompiles every frame)."""
    from bindelta.render.job import RenderConfig, plan_category
    from bindelta.render.workers import _WORKER, close_renderer, render_shard

    for materials in ("as-is", "textured"):
        config = RenderConfig(categories=["car"], n=60, out=tmp_path / materials, size=64, shard_size=20,
                              library=str(library), materials=materials)
        _, tasks = plan_category(config, "car")
        render_shard(tasks[0])
        compiled = _WORKER["renderer"].renderer.shader_compiles
        assert compiled >= 1
        for task in tasks[1:]:
            render_shard(task)
        assert _WORKER["renderer"].renderer.shader_compiles == compiled, materials
        close_renderer()
