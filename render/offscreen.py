"""Offscreen rendering of a mesh in the Pascal3D+ object frame from a viewpoint.

The object sits at the world origin in its object frame (z up, front -y); the
camera is placed with :func:`bindelta.geometry.camera_pose`, i.e. exactly the
Pascal3D+ camera of ``CONVENTIONS.md``: what a rendered image shows at
(azimuth, elevation, theta) is what an annotation with those angles means.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bindelta.geometry import camera_pose
from bindelta.render.backend import RenderBackendError, import_pyrender, select_backend


def lean_renderer_class():
    """(:class:`bindelta.render.lean.LeanRenderer`, :class:`bindelta.render.lean.CachingProgramCache`),
    imported once pyrender is (the platform chosen first)."""
    import_pyrender()
    from bindelta.render.lean import CachingProgramCache, LeanRenderer

    return LeanRenderer, CachingProgramCache


@dataclass
class View:
    """One rendered view.

    color: (H, W, 3) uint8 RGB, black where nothing was drawn.
    mask: (H, W) bool, True on the object's pixels.
    depth: (H, W) float32 distance along the camera axis, 0 off the object.
    """

    color: np.ndarray
    mask: np.ndarray
    depth: np.ndarray


class OffscreenRenderer:
    """A pyrender offscreen context of a fixed size, reused for many views.

    Args:
        width, height: image size in pixels.
        backend: ``osmesa`` or ``egl`` (see :mod:`bindelta.render.backend`);
            None takes ``$PYOPENGL_PLATFORM`` or osmesa.
    Raises:
        RenderBackendError with one line naming the missing library or the reason
        the context could not be made.
    """

    def __init__(self, width: int, height: int, backend: str | None = None):
        pyrender = import_pyrender(backend)
        self.backend = select_backend(backend)
        self._pyrender = pyrender
        self.width, self.height = int(width), int(height)
        try:
            self._renderer = pyrender.OffscreenRenderer(self.width, self.height)
            inner = self._renderer._renderer
            inner.__class__, cache = lean_renderer_class()
            inner._program_cache = cache()
        except Exception as exc:  # noqa: BLE001 - any GL failure becomes one clear line
            hint = ("; EGL needs a GPU with its driver's libEGL (use --backend osmesa on a CPU)"
                    if self.backend == "egl" else "")
            raise RenderBackendError(
                f"could not create an offscreen {self.backend} OpenGL context ({type(exc).__name__}: "
                f"{str(exc).splitlines()[0][:160] if str(exc) else 'no detail'}){hint}"
            ) from exc

    @property
    def shader_compiles(self) -> int:
        """How many shader programs this context has compiled so far."""
        return self._renderer._renderer._program_cache.compiles

    def gl_renderer_name(self) -> str:
        """The GL_RENDERER string of the context (e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)')."""
        from OpenGL import GL

        self._renderer._platform.make_current()
        try:
            name = GL.glGetString(GL.GL_RENDERER)
            return name.decode() if isinstance(name, bytes) else str(name)
        finally:
            self._renderer._platform.make_uncurrent()

    def render(
        self,
        scene,
        azimuth: float,
        elevation: float,
        theta: float,
        distance: float,
        yfov_deg: float,
        aspect: float | None = None,
    ) -> View:
        """Render ``scene`` (a ``pyrender.Scene`` without camera) from a Pascal3D+ viewpoint.

        Angles in degrees; ``distance`` in model units from the object centre (origin);
        ``yfov_deg`` the vertical field of view. The camera is added for this view
        and removed again, so one scene serves many views.
        """
        pyrender = self._pyrender
        camera = pyrender.PerspectiveCamera(
            yfov=math.radians(yfov_deg),
            aspectRatio=aspect if aspect is not None else self.width / self.height,
            znear=max(1e-3, distance * 0.01),
            zfar=distance * 10.0 + 10.0,
        )
        pose = camera_pose(azimuth, elevation, theta, distance)
        node = scene.add(camera, pose=pose)
        try:
            color, depth = self._renderer.render(scene)
        finally:
            scene.remove_node(node)
        color = np.array(color[..., :3], copy=True)
        depth = np.array(depth, dtype=np.float32, copy=True)
        return View(color=color, mask=depth > 0, depth=depth)

    def render_intrinsics(self, scene, pose: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                          znear: float, zfar: float):
        """Render ``scene`` through a pinhole camera with focal lengths and principal
        point in pixels of this renderer's image (x right, y down, pixel i spanning
        [i, i + 1)), placed at the 4x4 camera-to-object ``pose`` (OpenGL axes).

        Returns (color (H, W, 3) uint8, depth (H, W) float32, 0 where empty).
        """
        pyrender = self._pyrender
        camera = pyrender.IntrinsicsCamera(fx=fx, fy=fy, cx=cx, cy=cy, znear=znear, zfar=zfar)
        node = scene.add(camera, pose=pose)
        try:
            color, depth = self._renderer.render(scene)
        finally:
            scene.remove_node(node)
        return color, depth

    def close(self) -> None:
        """Free the OpenGL context (also done at garbage collection)."""
        if getattr(self, "_renderer", None) is not None:
            self._renderer.delete()
            self._renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
