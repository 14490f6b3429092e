"""Render-ready models kept between jobs: a model's pyrender primitives as arrays, so that a
renderer shows a model it met before without parsing its file or converting it again.

A render process used to read every model it draws: trimesh parses the file (about
18 ms a library car here), :func:`bindelta.assets.loaders.load_model` moves it into the
object frame, and pyrender's ``Mesh.from_trimesh`` derives its vertex normals and
materials (about 10 ms more). With 2 worker processes each does all of it again. This
cache keeps what that work ends in, per model: for every primitive its ``positions``,
``normals``, ``texcoord_0`` and ``indices`` exactly as pyrender holds them (float32),
the scalar and colour fields of its material, the model's object-frame vertices
(float64, for the crop camera) and which parts keep their own colour
(``SampleRenderer``'s ``kept``). Rebuilt, they are the same primitives: the same arrays
and material values, so the same images (tests/test_render_model_cache.py compares
every field, and the render-bytes check the images).

Only models whose materials are plain (pyrender ``MetallicRoughnessMaterial`` without
textures, no vertex colours) are kept: the bundled library and untextured user files.
A textured model (a ShapeNet chair's wood) is loaded as before.

The key is the model's check key (:func:`bindelta.assets.check_cache.check_key`: its
bytes, MTL, textures, frame, the loader's version and trimesh's and pyrender's), whether
its faces are drawn from both sides, and :data:`VERSION`. Entries are ``.npz`` files loaded with
``allow_pickle=False`` (strings are stored as numpy unicode arrays), written atomically
beside the check cache (``$BINDELTA_CACHE/render-models``; ``BINDELTA_CACHE=off`` turns
both off). An entry that cannot be read is ignored and the model loaded.
"""
from __future__ import annotations

import hashlib
import json
import logging
import zipfile
from pathlib import Path

import numpy as np

from bindelta.assets import check_cache

log = logging.getLogger(__name__)

#: bump when what a cached model rebuilds into would change
VERSION = 2
KIND = "render-models"
#: the material fields kept (every one pyrender's MetallicRoughnessMaterial takes but textures)
MATERIAL_FIELDS = ("name", "emissiveFactor", "alphaMode", "alphaCutoff", "doubleSided", "smooth", "wireframe",
                   "baseColorFactor", "metallicFactor", "roughnessFactor")
TEXTURE_FIELDS = ("normalTexture", "occlusionTexture", "emissiveTexture", "baseColorTexture",
                  "metallicRoughnessTexture")
PRIMITIVE_ARRAYS = ("positions", "normals", "texcoord_0", "indices")
#: primitive attributes a kept model must not have (they would not be rebuilt)
PRIMITIVE_ABSENT = ("tangents", "texcoord_1", "color_0", "joints_0", "weights_0", "poses")


def model_key(path: str, frame: str, double_sided: bool) -> str | None:
    """The cache key of a model file (``file`` or ``file.mat#k``) read in ``frame``, or None
    when the file cannot be read."""
    from bindelta.assets.loaders import split_mat_ref

    file, entry = split_mat_ref(path)
    check = check_cache.check_key(file, entry, frame)
    if check is None:
        return None
    text = f"{check} double_sided {bool(double_sided)} render-model {VERSION}"  # (versions: in the check key)
    return hashlib.sha256(text.encode()).hexdigest()


def _entry(key: str) -> Path | None:
    folder = check_cache.cache_dir(KIND)
    return None if folder is None else folder / f"{key}.npz"


def pack(vertices: np.ndarray, meshes: list, kept: list[bool]) -> dict[str, np.ndarray] | None:
    """The arrays of a model's pyrender ``meshes`` (as ``scene.model_meshes`` made them, before
    any sample changed a material), or None when a primitive has what is not kept.

    A few arrays a model (each read from an .npz costs a header parse): every primitive's
    ``positions``, ``normals``, ``texcoord_0`` and ``indices`` one after another, ``rows``
    (P, 4) how many rows of each it has (0: absent), and its material fields as JSON."""
    from pyrender.constants import GLTF
    from pyrender.material import MetallicRoughnessMaterial

    prims = [p for m in meshes for p in m.primitives]
    rows, materials, parts = [], [], {f: [] for f in PRIMITIVE_ARRAYS}
    for p in prims:
        mat = p.material
        if (type(mat) is not MetallicRoughnessMaterial or p.mode != GLTF.TRIANGLES
                or any(getattr(mat, f) is not None for f in TEXTURE_FIELDS)
                or any(getattr(p, f, None) is not None for f in PRIMITIVE_ABSENT)):
            return None
        row = []
        for f in PRIMITIVE_ARRAYS:
            value = getattr(p, f)
            row.append(0 if value is None else len(value))
            if value is not None:
                parts[f].append(value)
        rows.append(row)
        # float32 colours through JSON: float32 -> float64 -> float32 gives the same bits back
        materials.append({f: (v.tolist() if isinstance(v, np.ndarray) else v) for f in MATERIAL_FIELDS
                          if (v := getattr(mat, f)) is not None})
    arrays = {"vertices": np.asarray(vertices, dtype=np.float64), "kept": np.asarray(kept, dtype=bool),
              "primitives_per_mesh": np.array([len(m.primitives) for m in meshes], dtype=np.int64),
              "rows": np.array(rows, dtype=np.int64).reshape(-1, len(PRIMITIVE_ARRAYS)),
              "materials": np.array(json.dumps(materials))}
    for f, values in parts.items():
        width = {"texcoord_0": 2}.get(f, 3)
        arrays[f] = np.concatenate(values).astype(np.float32, copy=False) if values else np.zeros((0, width), np.float32)
    return arrays


def unpack(arrays: dict[str, np.ndarray], pyrender) -> tuple[list, list[bool]]:
    """(pyrender Meshes, kept) rebuilt from :func:`pack`'s arrays."""
    from pyrender.constants import GLTF

    materials = json.loads(str(arrays["materials"]))
    starts = {f: 0 for f in PRIMITIVE_ARRAYS}
    meshes, i = [], 0
    for count in arrays["primitives_per_mesh"].tolist():
        prims = []
        for _ in range(count):
            fields = {}
            for f, n in zip(PRIMITIVE_ARRAYS, arrays["rows"][i].tolist()):
                fields[f] = arrays[f][starts[f]:starts[f] + n] if n else None
                starts[f] += n
            material = pyrender.MetallicRoughnessMaterial(**materials[i])
            prims.append(pyrender.Primitive(**fields, material=material, mode=GLTF.TRIANGLES))
            i += 1
        meshes.append(pyrender.Mesh(primitives=prims))
    return meshes, arrays["kept"].tolist()


ENTRY_ARRAYS = ("vertices", "kept", "primitives_per_mesh", "rows", "materials") + PRIMITIVE_ARRAYS


def recall(key: str | None) -> dict[str, np.ndarray] | None:
    """The arrays kept for ``key``, or None (no entry, cache off, or an entry that cannot be read)."""
    path = _entry(key) if key else None
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in ENTRY_ARRAYS}
        if arrays["rows"].shape != (int(arrays["primitives_per_mesh"].sum()), len(PRIMITIVE_ARRAYS)):
            raise ValueError("rows do not match the primitives")
        return arrays
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        log.debug("render-model cache entry %s ignored (%s)", path, exc)
        return None


def remember(key: str | None, arrays: dict[str, np.ndarray] | None) -> None:
    """Keep a model's :func:`pack` arrays under ``key`` (nothing when either is None or the
    cache cannot be written)."""
    path = _entry(key) if key else None
    if path is None or arrays is None:
        return
    check_cache.write_atomically(path, lambda f: np.savez_compressed(f, **arrays))
