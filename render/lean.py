"""pyrender's ``Renderer`` with its per-frame Python work cut to what the frame draws, and a
program cache whose programs skip uniforms they already hold: :class:`LeanRenderer`,
:class:`CachingProgramCache`.

Import this module only through :func:`bindelta.render.offscreen.lean_renderer_class`, after
:func:`bindelta.render.backend.import_pyrender` has chosen the GL platform (it imports
pyrender at its top).

A bindelta scene holds every model of a category (100 for the library) and shows
one per sample (``mesh.is_visible``). pyrender's renderer walks all of them on every
frame twice: it sorts every mesh node by transparency and distance before drawing
only the visible ones, and gathers every primitive's textures to keep the GL
context's set current. Measured here (issue 28, 100 car models, 224 px, PyOpenGL
4.0, llvmpipe): those two loops took 8.7 of the 21 ms a frame cost under cProfile.

This subclass draws exactly what pyrender draws, in the same order:

* ``_sorted_mesh_nodes`` sorts only the visible nodes (every pass skips the others,
  and the stable sort keeps the visible ones' relative order);
* ``_update_context`` adds and removes meshes exactly as pyrender does, and keeps
  each hidden mesh's textures uploaded as they were when it was last shown: a
  mesh's texture set is recomputed whenever it is visible (so what is drawn always
  has its textures in the context), and a mesh that leaves the scene takes its
  entry with it. Shadow textures are handled as pyrender does.

And its programs (:class:`UniformCachingProgram`) skip a uniform set to the value the
program holds: pyrender binds the camera and every light again for each primitive
(eight for a library car), about 170 ``glUniform`` calls a frame through PyOpenGL.
The cache counts compiles (``compiles``), so a test can check that none happen
after a job's first frames. The lights a context allows per kind (``_compute_max_n_lights``,
a GL query each call in pyrender) are asked once per render flags.
"""
from __future__ import annotations

import sys

import numpy as np
from pyrender.constants import RenderFlags
from pyrender.light import DirectionalLight, PointLight, SpotLight
from pyrender.renderer import Renderer
from pyrender.shader_program import ShaderProgram, ShaderProgramCache

from bindelta.render.scene import sorted_visible_mesh_nodes


class UniformCachingProgram(ShaderProgram):
    """A shader program that skips a ``set_uniform`` whose value the program already
    holds (GL keeps uniform values per program until it is linked again): pyrender sets
    the camera, every light and the model matrix again for each primitive of a mesh."""

    def set_uniform(self, name, value, unsigned=False):
        held = self.__dict__.setdefault("_held", {})
        key = ((value.dtype.str, value.shape, value.tobytes()) if isinstance(value, np.ndarray)
               else (type(value), value)) + (unsigned,)
        if held.get(name) != key:
            super().set_uniform(name, value, unsigned)
            held[name] = key

    def _add_to_context(self):
        self.__dict__.pop("_held", None)
        super()._add_to_context()
        self.__dict__["compiles"] = self.__dict__.get("compiles", 0) + 1

    def _remove_from_context(self):
        self.__dict__.pop("_held", None)
        super()._remove_from_context()


class CachingProgramCache(ShaderProgramCache):
    """pyrender's program cache, handing out :class:`UniformCachingProgram` s (swapped
    in before pyrender compiles them), and counting compiles (``compiles``)."""

    def get_program(self, *args, **kwargs):
        program = super().get_program(*args, **kwargs)
        if type(program) is ShaderProgram:
            program.__class__ = UniformCachingProgram
        return program

    @property
    def compiles(self) -> int:
        return sum(p.__dict__.get("compiles", 0) for p in self._program_cache.values())


class LeanRenderer(Renderer):
    """pyrender's Renderer drawing the same frames with less Python work (the module's docstring)."""

    def render(self, scene, flags, seg_node_map=None):
        self._frame = getattr(self, "_frame", 0) + 1
        return super().render(scene, flags, seg_node_map)

    def _bind_lighting(self, scene, program, node, flags):
        # the lights of a frame are the same for every primitive: a program that holds
        # them for this node already (it holds its uniforms) needs nothing bound again;
        # shadow maps bind texture units per draw, so with shadows pyrender's way is kept
        shadows = flags & (RenderFlags.SHADOWS_DIRECTIONAL | RenderFlags.SHADOWS_SPOT | RenderFlags.SHADOWS_POINT)
        key = (self._frame, node)
        if not shadows and program.__dict__.get("_lit") == key:
            return
        super()._bind_lighting(scene, program, node, flags)
        program.__dict__["_lit"] = key

    def _compute_max_n_lights(self, flags):
        # pyrender asks GL for its texture-unit count each time, nine times a frame here (a
        # PyOpenGL query each); the count is fixed for a context, so the answer for given flags is too
        known = self.__dict__.setdefault("_max_n_lights", {})
        if flags not in known:
            known[flags] = super()._compute_max_n_lights(flags)
        return list(known[flags])

    def read_depth_buf(self):
        # pyrender's read_depth_buf, its float32 arithmetic on every pixel at once
        # instead of through a boolean index (the same values; 0 where nothing was drawn)
        from OpenGL import GL

        if sys.platform == "darwin":  # pyrender resizes for the retina scale there
            return super().read_depth_buf()
        width, height = self.viewport_width, self.viewport_height
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, 0)
        GL.glReadBuffer(GL.GL_FRONT)
        raw = GL.glReadPixels(0, 0, width, height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
        depth = np.flip(np.frombuffer(raw, dtype=np.float32).reshape(height, width), axis=0)
        empty = depth == 1.0
        ndc = 2.0 * depth - 1.0
        z_near, z_far = self._latest_znear, self._latest_zfar
        with np.errstate(divide="ignore", invalid="ignore"):
            if z_far is None:
                linear = 2 * z_near / (1.0 - ndc)
            else:
                linear = (2.0 * z_near * z_far) / (z_far + z_near - ndc * (z_far - z_near))
        linear[empty] = 0.0
        return linear

    def _sorted_mesh_nodes(self, scene):
        return sorted_visible_mesh_nodes(scene)

    def _update_context(self, scene, flags):
        textures_of = self.__dict__.setdefault("_textures_of", {})
        meshes = scene.meshes
        for mesh in meshes - self._meshes:
            for p in mesh.primitives:
                p._add_to_context()
        for mesh in self._meshes - meshes:
            for p in mesh.primitives:
                p.delete()
            textures_of.pop(mesh, None)
        self._meshes = meshes.copy()
        for mesh in meshes:
            if mesh.is_visible or mesh not in textures_of:
                textures_of[mesh] = set().union(*(p.material.textures for p in mesh.primitives))
        textures = set().union(*textures_of.values())
        for texture in textures - self._mesh_textures:
            texture._add_to_context()
        for texture in self._mesh_textures - textures:
            texture.delete()
        self._mesh_textures = textures

        shadowed = ((DirectionalLight, RenderFlags.SHADOWS_DIRECTIONAL), (PointLight, RenderFlags.SHADOWS_POINT),
                    (SpotLight, RenderFlags.SHADOWS_SPOT))
        shadow_textures = set()
        for light in scene.lights:
            if light.shadow_texture is None and any(isinstance(light, kind) and flags & flag
                                                    for kind, flag in shadowed):
                light._generate_shadow_texture()
            if light.shadow_texture is not None:
                shadow_textures.add(light.shadow_texture)
        for texture in shadow_textures - self._shadow_textures:
            texture._add_to_context()
        for texture in self._shadow_textures - shadow_textures:
            texture.delete()
        self._shadow_textures = shadow_textures
