"""Turning a loaded model (trimesh scene in the object frame) into a pyrender scene."""
from __future__ import annotations

from collections.abc import MutableSet

import numpy as np

from bindelta.render.backend import import_pyrender


class OrderedNodeSet(MutableSet):
    """A set that iterates in insertion order (a dict underneath)."""

    def __init__(self, items=()):
        self._d = dict.fromkeys(items)

    def __contains__(self, x):
        return x in self._d

    def __iter__(self):
        return iter(self._d)

    def __len__(self):
        return len(self._d)

    def add(self, x):
        self._d[x] = None

    def discard(self, x):
        self._d.pop(x, None)

    def copy(self):
        return OrderedNodeSet(self._d)


def deterministic_scene(scene):
    """Make a pyrender Scene iterate its nodes in insertion order, and return it.

    pyrender keeps nodes in plain sets, ordered by the nodes' memory addresses: the
    order it binds lights (and so the order the shader sums them, which changes the
    last bit of a pixel) and draws equally distant meshes (which decides coplanar
    faces) then differs between processes. Measured here: the same samples rendered
    by two worker processes differed in their JPEG bytes. Insertion order makes every
    process render the same bytes.
    """
    for attr in ("_nodes", "_mesh_nodes", "_point_light_nodes", "_spot_light_nodes",
                 "_directional_light_nodes", "_camera_nodes"):
        if not getattr(scene, attr):
            setattr(scene, attr, OrderedNodeSet())
    return scene


def sorted_visible_mesh_nodes(scene) -> list:
    """The visible mesh nodes of a pyrender ``scene`` in the order pyrender draws them:
    opaque before transparent, each group farthest from the camera first (a stable sort,
    so equal distances keep the scene's order). pyrender's own ``_sorted_mesh_nodes``
    returns the same order with the hidden nodes mixed in, which every pass then skips."""
    cam = scene.get_pose(scene.main_camera_node)[:3, 3]
    solid, clear = [], []
    for n in scene.mesh_nodes:
        if n.mesh.is_visible:
            (clear if n.mesh.is_transparent else solid).append(n)
    far_first = lambda n: -np.linalg.norm(scene.get_pose(n)[:3, 3] - cam)  # noqa: E731
    return sorted(solid, key=far_first) + sorted(clear, key=far_first)


def look_at_origin(direction) -> np.ndarray:
    """4x4 pose of a node at ``direction`` whose -z axis points at the origin (lights, cameras)."""
    z = np.asarray(direction, float)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    pose[:3, 3] = z * np.linalg.norm(direction)
    return pose


def two_sided(mesh):
    """``mesh`` (trimesh.Trimesh) with every face twice, the copy wound the other way, so
    that under back-face culling each face shows the side facing the camera with a normal
    toward it: the look of Blender's two-sided faces (Render for CNN rendered with Blender).
    Vertices (and so UVs) are shared; per-face colours are doubled with the faces."""
    import trimesh

    faces = np.asarray(mesh.faces)
    kind = getattr(mesh.visual, "kind", None)
    face_colors = np.asarray(mesh.visual.face_colors) if kind == "face" else None
    out = trimesh.Trimesh(vertices=mesh.vertices, faces=np.vstack([faces, faces[:, ::-1]]),
                          visual=mesh.visual.copy() if kind != "face" else None, process=False)
    if face_colors is not None:
        out.visual.face_colors = np.vstack([face_colors, face_colors])
    return out


def model_meshes(trimesh_scene, backend: str | None = None, double_sided: bool = False) -> list:
    """The model as pyrender Meshes: one Mesh holding a primitive per geometry.

    Textures and materials come through pyrender's own trimesh conversion; meshes
    keep their vertex normals (smooth shading, creases where the file has them). One
    Mesh (one scene node) per model keeps pyrender's per-node work per frame small.

    ``double_sided``: draw every face from both sides (:func:`two_sided`, flat shading from
    the faces' own normals). For models made elsewhere: real CAD files (ModelNet, ShapeNet)
    have open surfaces and faces wound either way, which back-face culling would drop
    (a ModelNet airliner rendered one-sided lost about half its faces). The bundled
    library's closed, outward parts need not: its bytes stay as they were.
    """
    pyrender = import_pyrender(backend)
    geometries = list(trimesh_scene.geometry.values())
    if double_sided:
        return [pyrender.Mesh.from_trimesh([two_sided(g) for g in geometries], smooth=False)]
    return [pyrender.Mesh.from_trimesh(geometries, smooth=True)]


def model_scene(trimesh_scene, ambient: float = 0.35, backend: str | None = None, double_sided: bool = False):
    """A pyrender Scene holding every mesh of ``trimesh_scene`` (no camera, no lights but ambient)."""
    pyrender = import_pyrender(backend)
    scene = deterministic_scene(pyrender.Scene(ambient_light=np.full(3, ambient), bg_color=np.zeros(4)))
    for mesh in model_meshes(trimesh_scene, backend, double_sided=double_sided):
        scene.add(mesh)
    return scene


def add_default_lights(scene, backend: str | None = None) -> None:
    """A key light from the upper front-right and a fill from the back-left (for previews)."""
    pyrender = import_pyrender(backend)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=look_at_origin([1.0, -2.0, 2.0]))
    scene.add(pyrender.DirectionalLight(intensity=1.5), pose=look_at_origin([-1.5, 1.5, 1.0]))


def display_scene(trimesh_scene, ambient: float = 0.35, backend: str | None = None, double_sided: bool = False):
    """The scene every picture of a model uses (contact sheets, evaluation galleries, the
    prediction overlay): the model, an ambient light and :func:`add_default_lights`."""
    scene = model_scene(trimesh_scene, ambient=ambient, backend=backend, double_sided=double_sided)
    add_default_lights(scene, backend=backend)
    return scene
