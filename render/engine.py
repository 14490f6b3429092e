"""Rendering one sample: camera, lights, truncation crop, background, encoding, label.

The camera is the Pascal3D+ camera of ``geometry.py`` looking at the object centre
from (azimuth, elevation, distance) and rolled by theta. Render for CNN renders a
960x540 image at a fixed 49-degree field of view, crops the object's (truncated) box
and resizes it to the network's input; bindelta renders that crop window directly at
``--size`` (same camera centre and rotation, a pinhole with the crop's focal lengths
and principal point): the same image without rendering and throwing away the
pixels outside the crop. The "full render" the crop box refers to is a square
virtual image of side 2 * size whose field of view holds the model's bounding
sphere with a 10% margin.

A crop is resized to the square output without keeping its aspect ratio, as box
crops of Pascal3D+ are resized in the paper; the label's intrinsics K (fx != fy)
record it exactly.
"""
from __future__ import annotations

import io
import math
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from PIL import Image

from bindelta import CATEGORIES
from bindelta.geometry import (camera_centre, canonical_azimuth, extrinsics_from_rotation, pose_from_rotation,
                               so3_log, viewpoint_to_rotation)
from bindelta.render.backend import import_pyrender
from bindelta.render.backgrounds import ProceduralBackgrounds, grey_background
from bindelta.render.recipe import MARKER_FINISHES, SampleSpec, random_colours, single_colour
from bindelta.render.textures import box_uv, make_texture, random_textures
from bindelta.shards import ABSENT, Label

#: MAX point lights pyrender compiles into its shader (its default 4 < Render for CNN's 6)
MAX_POINT_LIGHTS = 8
FULL_RENDER_MARGIN = 1.1
BOUNDING_RADIUS = 0.5  # unit bounding-box diagonal, centred: the box's circumscribed sphere


@dataclass
class RenderModel:
    """A model ready to render: its id, the object-frame trimesh scene, and its vertices (V, 3).

    ``cached``: the model's arrays from render/model_cache.py instead of a scene (``scene``
    None: nothing parsed). ``cache_key``: where to keep its arrays once its meshes are made."""

    model_id: str
    scene: object  # trimesh.Scene in the object frame (None when ``cached``)
    vertices: np.ndarray
    double_sided: bool = False  # faces drawn from both sides (scene.model_meshes): models made elsewhere
    cached: dict | None = None
    cache_key: str | None = None
    symmetry: int = 1  # the label's canonical azimuth (geometry.canonical_azimuth); 1: the azimuth drawn


@dataclass
class EncodedSample:
    """Encoded files of one sample: ``files`` maps extension ('jpg', 'json', 'mask.png') to bytes."""

    key: str
    files: dict[str, bytes]
    label: Label
    image: Image.Image  # RGB, size x size, as saved (before encoding); np.asarray: (size, size, 3) uint8


def _r(x, nd=6):
    return np.round(np.asarray(x, dtype=np.float64), nd).tolist()


def full_render_camera(distance: float, size: int) -> tuple[float, float, int]:
    """(focal f0, principal point c0, side W0) of the virtual full render (pixels, edge convention)."""
    w0 = 2 * size
    half = math.asin(min(BOUNDING_RADIUS / distance, 0.999))
    f0 = (w0 / 2) / (math.tan(half) * FULL_RENDER_MARGIN)
    return f0, w0 / 2, w0


def tight_box(vertices: np.ndarray, R: np.ndarray, C: np.ndarray, f0: float, c0: float) -> np.ndarray:
    """Tight box [x1, y1, x2, y2] of the projected vertices in the full render (edge-convention pixels)."""
    P = (vertices - C) @ R.T
    depth = np.maximum(-P[:, 2], 1e-6)
    u = c0 + f0 * P[:, 0] / depth
    v = c0 - f0 * P[:, 1] / depth
    return np.array([u.min(), v.min(), u.max(), v.max()])


def crop_box(box: np.ndarray, offsets: np.ndarray, w0: int) -> np.ndarray:
    """Move each side of ``box`` outward by offset * box size, clip to the full render."""
    w, h = box[2] - box[0], box[3] - box[1]
    left, right, top, bottom = offsets
    crop = np.array([box[0] - left * w, box[1] - top * h, box[2] + right * w, box[3] + bottom * h])
    crop = np.clip(crop, 0.0, float(w0))
    # never collapse: keep at least a pixel-wide window on the object
    if crop[2] - crop[0] < 1.0:
        crop[[0, 2]] = np.clip([(box[0] + box[2]) / 2 - 0.5, (box[0] + box[2]) / 2 + 0.5], 0, w0)
    if crop[3] - crop[1] < 1.0:
        crop[[1, 3]] = np.clip([(box[1] + box[3]) / 2 - 0.5, (box[1] + box[3]) / 2 + 0.5], 0, w0)
    return crop


@dataclass
class _Parts:
    """A model as the SampleRenderer holds it: its pyrender meshes (in the scene) and,
    per primitive in draw order, the primitive, its own base colour (RGBA), whether it
    keeps that colour under --materials random/textured, and its own texture (or None)."""

    meshes: list
    primitives: list
    own_colours: list
    kept: list
    own_textures: list


class CropCamera(NamedTuple):
    """A sample's camera: the object's tight ``box`` and the ``crop`` window in the virtual
    full render (focal ``f0``, principal point ``c0``, side ``w0``; edge-convention pixels),
    the pinhole that renders that window at the output side (``fx``, ``fy``, ``cx``, ``cy``),
    and the viewpoint's rotation ``R`` (3, 3; object to camera) and camera centre ``C`` (3,)
    (geometry.viewpoint_to_rotation, camera_centre), computed once for the pose and the label."""

    box: np.ndarray
    crop: np.ndarray
    f0: float
    c0: float
    w0: int
    fx: float
    fy: float
    cx: float
    cy: float
    R: np.ndarray
    C: np.ndarray


def crop_camera(vertices: np.ndarray, a: float, e: float, t: float, d: float, truncation, size: int) -> CropCamera:
    """The :class:`CropCamera` of a viewpoint (degrees, distance) and truncation offsets for
    a model's (V, 3) object-frame vertices at output side ``size`` (the module docstring)."""
    f0, c0, w0 = full_render_camera(d, size)
    R, C = viewpoint_to_rotation(a, e, t), camera_centre(a, e, d)
    box = tight_box(vertices, R, C, f0, c0)
    crop = crop_box(box, truncation, w0)
    sx, sy = size / (crop[2] - crop[0]), size / (crop[3] - crop[1])
    return CropCamera(box, crop, f0, c0, w0, f0 * sx, f0 * sy, (c0 - crop[0]) * sx, (c0 - crop[1]) * sy, R, C)


def point_light_pose(point) -> tuple[np.ndarray, float]:
    """(4x4 pose, pyrender intensity) of one of the recipe's point lights (``LightSpec.points``):
    at its (azimuth, elevation, distance) from the object centre; Blender's point-lamp energy
    at the object ~ pyrender's intensity / distance^2."""
    pose = np.eye(4)
    pose[:3, 3] = camera_centre(point.azimuth, point.elevation, point.distance)
    return pose, point.energy * point.distance ** 2


class SampleRenderer:
    """One GL context and the pyrender scenes of a category's models; renders samples.

    Args:
        models: the models, indexed by ``SampleSpec.model``; a sequence that may load
            each on first access (only the models a sample shows are asked for).
        size: output side in pixels. supersample: render at size * k and average k x k
            blocks (anti-aliasing; 1 = off, the fastest).
        photos: a :class:`~bindelta.render.backgrounds.PhotoBackgrounds` or None.
        image_format: 'jpg' (quality ``jpeg_quality``) or 'png'. save_masks: also
            encode ``{key}.mask.png`` (8-bit alpha).
        materials: render/recipe.py MATERIALS. single_colour: under random / textured, the
            share of samples drawn in one colour (recipe.SINGLE_COLOUR_SHARE, recipe.single_colour).
    """

    def __init__(self, models: Sequence[RenderModel], size: int = 224, supersample: int = 1, photos=None,
                 image_format: str = "jpg", jpeg_quality: int = 90, save_masks: bool = False,
                 backend: str | None = None, materials: str = "as-is", single_colour: float = 0.0):
        pyrender = import_pyrender(backend)
        import pyrender.renderer as _pr

        _pr.MAX_N_LIGHTS = max(_pr.MAX_N_LIGHTS, MAX_POINT_LIGHTS)
        from bindelta.render.offscreen import OffscreenRenderer

        from bindelta.render.scene import deterministic_scene

        self._pyrender, self._backend = pyrender, backend
        self.models = models
        self.size, self.ss = int(size), int(supersample)
        self.photos = photos
        self._procedural: dict[tuple, ProceduralBackgrounds] = {}
        self.image_format, self.jpeg_quality, self.save_masks = image_format, int(jpeg_quality), save_masks
        self.renderer = OffscreenRenderer(self.size * self.ss, self.size * self.ss, backend=backend)
        # One scene holds every model met so far; a sample shows only its own. (Switching
        # pyrender scenes re-uploads meshes on every switch.) A model joins the scene the
        # first time a sample shows it, so a short job loads and uploads only what it draws.
        self.scene = deterministic_scene(pyrender.Scene(bg_color=np.zeros(4)))
        self._parts: dict[int, _Parts] = {}
        self._shown: int | None = None
        # point-light nodes made once and reused (a new pyrender Node derives a quaternion
        # from its pose, and adding or removing nodes drops the scene's cached node paths):
        # the first len(points) of them are in the scene, in order
        self._light_pool: list = []
        self._lights_in_scene = 0
        self.materials = materials
        self.single_colour = float(single_colour)  # recipe.SINGLE_COLOUR_SHARE: the share of one-colour samples
        #: seconds spent per stage since construction (for benchmarks)
        self.timings: dict[str, float] = defaultdict(float)

    def _parts_of(self, k: int) -> "_Parts":
        """Model ``k``'s meshes in the scene (hidden) and its parts' own colours and textures,
        made the first time it is asked for."""
        if k in self._parts:
            return self._parts[k]
        from bindelta.render import model_cache
        from bindelta.render.scene import model_meshes

        m = self.models[k]
        if m.cached is not None:
            meshes, kept = model_cache.unpack(m.cached, self._pyrender)
            prims = [p for mesh in meshes for p in mesh.primitives]
        else:
            meshes = model_meshes(m.scene, self._backend, double_sided=m.double_sided)
            prims = [p for mesh in meshes for p in mesh.primitives]
            # whether each part keeps its own colour under random materials (recipe.MARKER_FINISHES:
            # the part's material name, as the OBJ's usemtl / the glTF material names it); one
            # primitive a geometry, else keep nothing
            kept = [getattr(getattr(g.visual, "material", None), "name", None) in MARKER_FINISHES
                    for g in m.scene.geometry.values()]
            if len(kept) != len(prims):
                kept = [False] * len(prims)
            # kept as made, before the textured branch below or any sample changes a primitive
            model_cache.remember(m.cache_key, model_cache.pack(m.vertices, meshes, kept) if m.cache_key else None)
        if self.materials == "textured":
            # box-projected UVs on every primitive, set before the first upload (a part's
            # own texture, e.g. a ShapeNet model's wood, keeps its own UVs)
            for prim in prims:
                if prim.texcoord_0 is None:
                    prim.texcoord_0 = box_uv(prim.positions, prim.normals)
        for mesh in meshes:
            mesh.is_visible = False
            self.scene.add(mesh)
        self._parts[k] = _Parts(meshes=meshes, primitives=prims,
                                own_colours=[np.array(p.material.baseColorFactor, float) for p in prims],
                                kept=kept, own_textures=[p.material.baseColorTexture for p in prims])
        return self._parts[k]

    def _show(self, k: int) -> None:
        if self._shown == k:
            return
        for i in (self._shown, k):
            if i is not None:
                for mesh in self._parts_of(i).meshes:
                    mesh.is_visible = i == k
        self._shown = k

    def _set_lights(self, spec: SampleSpec) -> list[dict]:
        """The spec's ambient and point lights in the scene (point lights in the spec's order,
        the order pyrender binds and sums them); returns their description for the label."""
        pyrender, scene, pool = self._pyrender, self.scene, self._light_pool
        points = spec.lights.points
        while len(pool) < len(points):
            pool.append(pyrender.Node(light=pyrender.PointLight(color=np.ones(3), intensity=1.0)))
        # only the tail changes (the scene's node sets keep insertion order: still 0, 1, ...)
        for node in pool[len(points):self._lights_in_scene]:
            scene.remove_node(node)
        for node in pool[self._lights_in_scene:len(points)]:
            scene.add_node(node)
        self._lights_in_scene = len(points)
        scene.ambient_light = np.full(3, spec.lights.ambient)
        out = []
        for p, node in zip(points, pool):
            pose, intensity = point_light_pose(p)
            node.light.intensity = intensity
            scene.set_pose(node, pose)
            out.append({"azimuth": p.azimuth, "elevation": p.elevation, "distance": p.distance, "energy": p.energy,
                        "position": _r(pose[:3, 3])})
        return out

    def _background(self, spec: SampleSpec) -> tuple[Image.Image, dict]:
        """The sample's background (an RGB PIL image of the output size) and its description."""
        size = (self.size, self.size)
        if spec.background_kind == "grey":
            return grey_background(spec.grey, size)
        if spec.background_kind == "photo" and self.photos is not None:
            return self.photos.window(spec.background_choice, spec.background_window, size)
        key = (spec.seed, spec.category)
        if key not in self._procedural:
            self._procedural[key] = ProceduralBackgrounds(spec.seed, CATEGORIES.index(spec.category), 2 * self.size)
        return self._procedural[key].window(spec.background_choice, spec.background_window, size)

    def _set_materials(self, spec: SampleSpec) -> tuple[list | None, list | None]:
        """--materials random / textured: this sample's colour of every part and (textured)
        its texture plan (each part restored from its own colour and texture each time, so
        samples do not depend on each other)."""
        if self.materials not in ("random", "textured"):
            return None, None
        parts = self._parts_of(spec.model)
        own, prims, own_textures = parts.own_colours, parts.primitives, parts.own_textures
        colours = random_colours(spec.material_seed, own, parts.kept)
        plan = random_textures(spec.material_seed, len(prims), self.photos is not None, parts.kept) \
            if self.materials == "textured" else [None] * len(prims)
        one = single_colour(spec.material_seed, self.single_colour)
        if one is not None:  # the whole model in one colour, as an uncoloured file renders
            colours, plan, own_textures = [one] * len(prims), [None] * len(prims), [None] * len(prims)
        for prim, rgb, base, own_texture, part in zip(prims, colours, own, own_textures, plan):
            if part is None:
                prim.material.baseColorFactor = np.array([*rgb, base[3]], dtype=np.float32)
                prim.material.baseColorTexture = own_texture
                continue
            texture = make_texture(np.random.default_rng(part["seed"]), part["kind"], rgb, self.photos)
            prim.material.baseColorFactor = np.array([1.0, 1.0, 1.0, base[3]], dtype=np.float32)
            prim.material.baseColorTexture = self._pyrender.Texture(source=texture, source_channels="RGB")
        return colours, ([p and p["kind"] for p in plan] if self.materials == "textured" else None)

    def render(self, spec: SampleSpec, key: str) -> EncodedSample:
        """One sample: the model at the spec's viewpoint, lights and materials, cropped,
        over its background, encoded with its :class:`bindelta.shards.Label`."""
        clock = time.perf_counter
        t_load = clock()
        model = self.models[spec.model]
        self._show(spec.model)
        t_start = clock()  # (a model's first sample loads and uploads it: its own stage)
        part_colours, part_textures = self._set_materials(spec)
        a, e, t, d = spec.azimuth, spec.elevation, spec.theta, spec.distance
        camera = crop_camera(model.vertices, a, e, t, d, spec.truncation, self.size)
        fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
        lights = self._set_lights(spec)
        k = self.ss
        t_gl = clock()
        color, depth = self.renderer.render_intrinsics(
            self.scene, pose_from_rotation(camera.R, camera.C), fx * k, fy * k, cx * k, cy * k,
            znear=max(d - 0.6, 0.02), zfar=d + 0.6)
        t_composite = clock()
        bg, bg_info = self._background(spec)
        image, alpha = self._composite(color, depth > 0, bg)
        t_encode = clock()
        label = self._label(spec, key, model, camera, lights, bg_info, part_colours, part_textures)
        files = {self.image_format: _encode(image, self.image_format, self.jpeg_quality), "json": label.encode()}
        if self.save_masks:
            files["mask.png"] = _encode(np.clip(np.round(alpha * 255), 0, 255).astype(np.uint8), "png")
        t_end = clock()
        for stage, seconds in (("model first use", t_start - t_load), ("camera+lights", t_gl - t_start),
                               ("gl render", t_composite - t_gl), ("composite", t_encode - t_composite),
                               ("labels+encode", t_end - t_encode)):
            self.timings[stage] += seconds
        self.timings["samples"] += 1
        return EncodedSample(key=key, files=files, label=label, image=image)

    def _composite(self, color: np.ndarray, mask: np.ndarray, bg: Image.Image) -> tuple[Image.Image, np.ndarray]:
        """(image, alpha) of the render ``color`` (H, W, >= 3) uint8 over ``bg`` (a PIL image):
        the image an RGB PIL image of the output size, alpha (size, size) in [0, 1]; with
        k x k supersampling, the k x k blocks averaged first."""
        k = self.ss
        if k == 1:  # alpha is 0 or 1: the blend of the else branch would pick one side exactly,
            # as PIL's composite does with a 0/255 mask (the same pixels as numpy's where,
            # and 3-4x faster here with the copies to and from PIL it saves)
            stencil = Image.fromarray(np.asarray(mask, bool).view(np.uint8) * np.uint8(255))
            return Image.composite(Image.fromarray(color[..., :3]), bg, stencil), mask
        bg = np.asarray(bg)
        n = self.size
        color = color[..., :3].astype(np.float32).reshape(n, k, n, k, 3).mean((1, 3))
        alpha = mask.astype(np.float32).reshape(n, k, n, k).mean((1, 3))
        # colours were averaged with black where empty: un-premultiply
        color = color / np.maximum(alpha, 1e-6)[..., None]
        image = color * alpha[..., None] + bg.astype(np.float32) * (1.0 - alpha[..., None])
        return Image.fromarray(np.clip(np.round(image), 0, 255).astype(np.uint8)), alpha

    def _label(self, spec: SampleSpec, key: str, model: RenderModel, camera: tuple, lights: list, bg_info,
               part_colours, part_textures) -> Label:
        """The sample's label: its viewpoint, rotation, the saved image's OpenCV camera, crop and
        how it was lit and coloured (``camera``: :func:`crop_camera`'s tuple).

        A model with a rotational symmetry (``model.symmetry`` != 1) is labelled at the
        equivalent azimuth nearest 0 (geometry.canonical_azimuth): the image is the same, and
        the rotation, axis-angle and OpenCV extrinsics are those of that azimuth; the label
        adds ``symmetry`` and the azimuth drawn (``azimuth_drawn``)."""
        a, e, t, d = spec.azimuth, spec.elevation, spec.theta, spec.distance
        box, crop, f0, c0, w0, fx, fy, cx, cy, R, C = camera
        extra = {}
        if model.symmetry != 1:
            extra = {"symmetry": model.symmetry, "azimuth_drawn": round(a % 360.0, 6)}
            a = float(canonical_azimuth(a, model.symmetry))
            R, C = viewpoint_to_rotation(a, e, t), camera_centre(a, e, d)
        R_cv, t_cv = extrinsics_from_rotation(R, C)
        K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])  # OpenCV: pixel centres at integers
        return Label(
            key=key, category=spec.category, model_id=model.model_id, index=spec.index,
            azimuth=round(a % 360.0, 6), elevation=round(e, 6), theta=round(t, 6), distance=round(d, 6),
            rotation=_r(R), axis_angle=_r(so3_log(R)),
            K=_r(K), R_cv=_r(R_cv), t_cv=_r(t_cv), size=[self.size, self.size],
            crop=_r(crop, 4), tight_box=_r(box, 4), truncation=_r(spec.truncation),
            full_render={"width": w0, "height": w0, "K": _r([[f0, 0, c0 - 0.5], [0, f0, c0 - 0.5], [0, 0, 1]])},
            lights={"ambient": round(spec.lights.ambient, 6), "points": lights},
            background=bg_info, seed=spec.seed, supersample=self.ss,
            pixel_convention="OpenCV: x right, y down, pixel centres at integer coordinates",
            materials=ABSENT if part_colours is None else part_colours,
            textures=ABSENT if part_textures is None else part_textures,  # per part: None (flat colour) or its kind
            **extra,
        )

    def close(self):
        self.renderer.close()


def _encode(image: Image.Image | np.ndarray, fmt: str, quality: int = 90) -> bytes:
    """The bytes of ``image`` (a PIL image or a uint8 array) as 'jpg' (at ``quality``) or 'png'."""
    buf = io.BytesIO()
    im = image if isinstance(image, Image.Image) else Image.fromarray(image)
    if fmt == "jpg":
        im.save(buf, format="JPEG", quality=quality, optimize=False)
    else:
        im.save(buf, format="PNG", compress_level=6)
    return buf.getvalue()
