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


def model_meshes(trimesh_scene, backend: str | None = None) -> list:
    """The model as pyrender Meshes: one Mesh holding a primitive per geometry.

    Textures and materials come through pyrender's own trimesh conversion; meshes
    keep their vertex normals (smooth shading, creases where the file has them). One
    Mesh (one scene node) per model keeps pyrender's per-node work per frame small.
    """
    pyrender = import_pyrender(backend)
    return [pyrender.Mesh.from_trimesh(list(trimesh_scene.geometry.values()), smooth=True)]


def model_scene(trimesh_scene, ambient: float = 0.35, backend: str | None = None):
    """A pyrender Scene holding every mesh of ``trimesh_scene`` (no camera, no lights but ambient)."""
    pyrender = import_pyrender(backend)
    scene = deterministic_scene(pyrender.Scene(ambient_light=np.full(3, ambient), bg_color=np.zeros(4)))
    for mesh in model_meshes(trimesh_scene, backend):
        scene.add(mesh)
    return scene


def add_default_lights(scene, backend: str | None = None) -> None:
    """A key light from the upper front-right and a fill from the back-left (for previews)."""
    pyrender = import_pyrender(backend)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=look_at_origin([1.0, -2.0, 2.0]))
    scene.add(pyrender.DirectionalLight(intensity=1.5), pose=look_at_origin([-1.5, 1.5, 1.0]))


def display_scene(trimesh_scene, ambient: float = 0.35, backend: str | None = None):
    """The scene every picture of a model uses (contact sheets, evaluation galleries, the
    prediction overlay): the model, an ambient light and :func:`add_default_lights`."""
    scene = model_scene(trimesh_scene, ambient=ambient, backend=backend)
    add_default_lights(scene, backend=backend)
    return scene
