"""Choosing the OpenGL platform for offscreen rendering.

pyrender renders offscreen through PyOpenGL, and PyOpenGL fixes its platform from
the environment variable ``PYOPENGL_PLATFORM`` the first time ``OpenGL`` is
imported. bindelta supports two:

* ``osmesa``: Mesa's software rasteriser on the CPU (Debian package ``libosmesa6``);
  the default, works on any Linux machine without a display or GPU.
* ``egl``: hardware rendering on a GPU through EGL (NVIDIA driver or Mesa); pick the
  GPU with ``EGL_DEVICE_ID``.

Call :func:`select_backend` before anything imports ``OpenGL`` or ``pyrender``;
every renderer in :mod:`bindelta.render` does so itself.
"""
from __future__ import annotations

import ctypes.util
import os
import sys

from bindelta.errors import BindeltaError

BACKENDS = ("osmesa", "egl")
DEFAULT_BACKEND = "osmesa"
ENV_VAR = "PYOPENGL_PLATFORM"

OSMESA_INSTALL_HINT = "sudo apt-get install -y libosmesa6"
#: whether this process may import torch after rendering (then triton is loaded before Mesa's
#: LLVM: :func:`_preload_triton`); bindelta's render worker processes set it False
TORCH_MAY_FOLLOW = True


class RenderBackendError(BindeltaError):
    """Offscreen rendering cannot work with the requested backend (message says why and what to do)."""


def select_backend(name: str | None = None) -> str:
    """Set ``PYOPENGL_PLATFORM`` for offscreen rendering and return the backend name.

    ``name`` None keeps ``$PYOPENGL_PLATFORM`` when it names a supported backend,
    else uses ``osmesa``. Raises :class:`RenderBackendError` for an unknown name, or
    when PyOpenGL was already imported with another platform in this process.
    """
    if name is None:
        env = os.environ.get(ENV_VAR, "").strip().lower()
        name = env if env in BACKENDS else DEFAULT_BACKEND
    name = name.strip().lower()
    if name not in BACKENDS:
        raise RenderBackendError(f"unknown render backend {name!r}: use one of {', '.join(BACKENDS)}")
    if "OpenGL" in sys.modules and os.environ.get(ENV_VAR, "").lower() != name:
        current = os.environ.get(ENV_VAR) or "(unset)"
        raise RenderBackendError(
            f"PyOpenGL is already loaded with PYOPENGL_PLATFORM={current}; the {name} backend must be "
            "chosen before OpenGL is imported (start a new process, or set PYOPENGL_PLATFORM)"
        )
    os.environ[ENV_VAR] = name
    return name


def import_pyrender(backend: str | None = None):
    """Select the backend (see :func:`select_backend`) and return the ``pyrender`` module.

    Every bindelta module gets pyrender through this, so that the platform is set
    before PyOpenGL loads. Raises :class:`RenderBackendError` with one line when the
    backend's system library is missing or pyrender cannot be imported.
    """
    name = select_backend(backend)
    problem = backend_library_problem(name)
    if problem:
        raise RenderBackendError(problem)
    if name == "osmesa" and TORCH_MAY_FOLLOW:
        _preload_triton()
    if "OpenGL" not in sys.modules:
        import OpenGL

        # PyOpenGL checks glGetError after every call; that Python overhead is a large
        # share of a small frame. BINDELTA_GL_ERROR_CHECKING=1 turns it back on for debugging.
        OpenGL.ERROR_CHECKING = os.environ.get("BINDELTA_GL_ERROR_CHECKING", "0") == "1"
    try:
        import pyrender
    except ImportError as exc:
        raise RenderBackendError(f"cannot import pyrender ({exc}); reinstall with: pip install -e .") from exc
    if name == "osmesa":
        _hashable_osmesa_context()
    return pyrender


def _hashable_osmesa_context() -> None:
    """Make PyOpenGL's OSMesa ``GetCurrentContext`` return the context's address (an int).

    PyOpenGL 3.1's OSMesa platform declares the result as a ctypes pointer type, so
    every call returns a new, identity-hashed object. pyrender keys its shader cache
    on it (``ShaderProgramCache.get_program``) and PyOpenGL its per-context storage:
    measured here, every frame recompiled every shader (about 40% of the frame) and
    grew that storage without bound. EGL already returns ``c_void_p``; this does
    the same for OSMesa.
    """
    import ctypes

    from OpenGL import platform as gl_platform

    function = gl_platform.PLATFORM.GetCurrentContext
    if function.restype is not ctypes.c_void_p:
        function.restype = ctypes.c_void_p


def _preload_triton() -> None:
    """Load triton (when installed) before Mesa's LLVM.

    Measured here (torch 2.14.1 CUDA build, Mesa 22.3 llvmpipe): once an OSMesa
    context has loaded Mesa's libLLVM, a later ``import triton`` (which torch._dynamo
    and torchvision.ops do) crashes the process with a segmentation fault; in the other
    order both work. Loading triton first costs about 0.2 s, so it is done whenever
    triton is installed, since the same process may later import torchvision.
    """
    import importlib.util

    if "triton" not in sys.modules and importlib.util.find_spec("triton") is not None:
        try:
            import triton  # noqa: F401
        except Exception:  # noqa: BLE001 - a broken triton only matters to torch
            pass


def backend_library_problem(name: str) -> str | None:
    """One line saying which system library the backend lacks, or None when it is present."""
    if name == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        return f"the OSMesa library (libOSMesa) is not installed; run: {OSMESA_INSTALL_HINT}"
    if name == "egl" and ctypes.util.find_library("EGL") is None:
        return "no EGL library (libEGL) found; install the GPU driver's EGL or Debian's libegl1"
    return None
