"""A scene that makes the camera convention visible at a glance.

An "orientation box" in the Pascal3D+ object frame whose faces are coloured by the
direction they face: front (-y) red, back (+y) blue, right (+x) green, left (-x)
yellow, top (+z) white, bottom (-z) dark grey, with a red nose cone pointing to the
front. Rendered at azimuth 0, elevation 0, theta 0 the camera faces the red front
with white on top; at azimuth 90 it sees the green right side (the camera sits on
+x). ``bindelta info`` renders it to prove offscreen rendering works, and
``make demo`` writes a contact sheet of it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: face colours by outward normal, RGB
FACE_COLOURS = {
    (0, -1, 0): (220, 30, 30),   # front: red
    (0, 1, 0): (40, 60, 220),    # back: blue
    (1, 0, 0): (30, 180, 40),    # right: green
    (-1, 0, 0): (230, 210, 30),  # left: yellow
    (0, 0, 1): (245, 245, 245),  # top: white
    (0, 0, -1): (60, 60, 60),    # bottom: dark grey
}

#: (azimuth, elevation, theta) of the test sheet, degrees
TEST_VIEWS = [
    (0, 0, 0), (45, 15, 0), (90, 0, 0), (135, 15, 0),
    (180, 0, 0), (270, 0, 0), (0, 60, 0), (0, 0, 30),
]

#: camera distance and vertical field of view used for the test scene
TEST_DISTANCE = 3.0
TEST_YFOV_DEG = 30.0


def orientation_mesh():
    """The orientation box (1.0 x 0.7 x 0.5, centred at the origin) plus nose cone, as a trimesh."""
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 0.7, 0.5))
    normals = np.round(box.face_normals).astype(int)
    colours = np.array([FACE_COLOURS[tuple(n)] for n in normals], dtype=np.uint8)
    box.visual.face_colors = np.concatenate([colours, np.full((len(colours), 1), 255, np.uint8)], 1)
    nose = trimesh.creation.cone(radius=0.12, height=0.3, sections=24)
    # the cone points along +z; turn it to point along -y and put it on the front face
    nose.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    nose.apply_translation([0.0, -0.35, 0.0])
    nose.visual.face_colors = (150, 0, 0, 255)
    return trimesh.util.concatenate([box, nose])


def orientation_scene(backend: str | None = None):
    """A pyrender Scene with the orientation box and its lights (no camera)."""
    from bindelta.render.backend import import_pyrender

    pyrender = import_pyrender(backend)

    scene = pyrender.Scene(ambient_light=np.full(3, 0.55), bg_color=np.zeros(4))
    scene.add(pyrender.Mesh.from_trimesh(orientation_mesh(), smooth=False))
    for direction in ([0.3, -1.0, 0.8], [-0.6, 0.8, 0.5]):
        # a directional light shines along its node's -z: aim it from `direction` at the origin
        z = np.asarray(direction, float) / np.linalg.norm(direction)
        x = np.cross([0.0, 0.0, 1.0], z)
        x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0.0, 0.0])
        pose = np.eye(4)
        pose[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
        scene.add(pyrender.DirectionalLight(intensity=2.0), pose=pose)
    return scene


def render_test_views(size: int = 128, backend: str | None = None, views=TEST_VIEWS):
    """Render the orientation scene at ``views``; returns a list of :class:`~bindelta.render.offscreen.View`."""
    from bindelta.render.offscreen import OffscreenRenderer

    scene = orientation_scene(backend)
    with OffscreenRenderer(size, size, backend=backend) as renderer:
        return [renderer.render(scene, a, e, t, TEST_DISTANCE, TEST_YFOV_DEG) for a, e, t in views]


def write_test_sheet(path: str | Path, size: int = 160, backend: str | None = None) -> Path:
    """Render :data:`TEST_VIEWS` and save a labelled contact sheet (PNG) at ``path``."""
    from bindelta.render.sheet import contact_sheet

    views = render_test_views(size=size, backend=backend)
    labels = [f"a{a} e{e} t{t}" for a, e, t in TEST_VIEWS]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    contact_sheet([v.color for v in views], labels, columns=4).save(path)
    return path


def check_offscreen(backend: str, sheet: str | Path | None = None) -> str:
    """Render the 64 x 64 test scene; a one-line summary (RenderBackendError when it fails),
    and the contact sheet of :func:`write_test_sheet` when ``sheet`` is given."""
    import time

    from bindelta.render.backend import RenderBackendError
    from bindelta.render.offscreen import OffscreenRenderer

    t0 = time.perf_counter()
    with OffscreenRenderer(64, 64, backend=backend) as renderer:
        view = renderer.render(orientation_scene(), 30, 15, 0, TEST_DISTANCE, TEST_YFOV_DEG)
        gl = renderer.gl_renderer_name()
    seconds = time.perf_counter() - t0
    if not view.mask.any():
        raise RenderBackendError("the test scene rendered as an empty image")
    line = f"rendered a 64x64 test scene in {seconds:.2f} s on {gl} ({view.mask.mean():.0%} object pixels)"
    if sheet is not None:
        path = write_test_sheet(sheet, backend=backend)
        line += f"; contact sheet written to {path}"
    return line
