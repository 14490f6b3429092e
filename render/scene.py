"""Turning a loaded model (trimesh scene in the object frame) into a pyrender scene."""
from __future__ import annotations

import numpy as np

from bindelta.render.backend import import_pyrender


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


def model_scene(trimesh_scene, ambient: float = 0.35, backend: str | None = None):
    """A pyrender Scene holding every mesh of ``trimesh_scene`` (no camera, no lights but ambient).

    Textures and materials come through pyrender's own trimesh conversion; meshes
    keep their vertex normals (smooth shading, creases where the file has them).
    """
    pyrender = import_pyrender(backend)
    scene = pyrender.Scene(ambient_light=np.full(3, ambient), bg_color=np.zeros(4))
    for geom in trimesh_scene.geometry.values():
        scene.add(pyrender.Mesh.from_trimesh(geom, smooth=True))
    return scene


def add_default_lights(scene, backend: str | None = None) -> None:
    """A key light from the upper front-right and a fill from the back-left (for previews)."""
    pyrender = import_pyrender(backend)
    scene.add(pyrender.DirectionalLight(intensity=3.0), pose=look_at_origin([1.0, -2.0, 2.0]))
    scene.add(pyrender.DirectionalLight(intensity=1.5), pose=look_at_origin([-1.5, 1.5, 1.0]))
