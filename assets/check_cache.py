"""What checking a model file found, remembered by the file's content.

:func:`bindelta.assets.lookup.resolve_models` loads every model file to check it and to
record its face count and ``to_object`` transform. For the bundled library that is
100 OBJ parses a category before the first image (about 2 s here, and trimesh's
import, 1-2 s more), repeated by every job, and thrown away by a job whose worker
processes load the models again. A file whose bytes were checked before need not be
parsed again to be known good: this cache keeps, per checked file, its face count,
its ``to_object`` (float64, exactly) and its frame, under a key that covers
everything the result depends on:

* the model file's bytes (a ``file.mat#k`` entry: the file's bytes and ``k``);
* for an OBJ, the bytes of every material library it names and of every texture
  those name (and which of them are missing); for a glTF (.gltf, .glb), the bytes of
  every buffer and image file its JSON names (a glTF whose JSON cannot be read is not kept);
  the other formats (PLY, STL, OFF, .mat) are one file each;
* the frame it is read in, :data:`LOADER_VERSION`, and trimesh's and pyrender's versions.

Only successful checks are kept; a file that failed is loaded (and fails, with its
line) every time. The warnings a check prints (missing textures) are found again
from the files each time (``bindelta.assets.loaders.missing_textures``), not kept.

Where: ``$BINDELTA_CACHE/checked-models/`` when ``BINDELTA_CACHE`` is set (``off``
turns the cache off), else ``$XDG_CACHE_HOME/bindelta/`` or ``~/.cache/bindelta/``.
One small JSON file per key, written atomically (a temporary file renamed), so
concurrent jobs and an interrupted one leave no partial entry; a cache that cannot
be written or read is skipped (the file is then parsed as without it). JSON only:
nothing here unpickles anything.
"""
from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import struct
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)

#: bump when load_model's faces or to_object for the same bytes would change
LOADER_VERSION = 1
ENV_VAR = "BINDELTA_CACHE"
#: the MTL statements that name a file the loaded model depends on
_MAPS = ("map_Kd", "map_Ka", "map_Ks", "map_Ns", "map_d", "map_bump", "bump", "map_Pr", "map_Pm", "norm", "disp")


def cache_dir(kind: str = "checked-models") -> Path | None:
    """The folder of one kind of cache entry (``checked-models`` here; ``render-models``:
    bindelta.render.model_cache), or None when the cache is off."""
    env = os.environ.get(ENV_VAR)
    if env is not None and env.strip().lower() in ("off", "0", "none", ""):
        return None
    try:
        if env:
            root = Path(env).expanduser()
        else:
            root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "bindelta"
    except (RuntimeError, KeyError):  # no home folder to be found: no cache
        return None
    return root / kind


def write_atomically(path: Path, write) -> None:
    """``write(file object)`` into a temporary file beside ``path``, then renamed onto it (so a
    reader never sees a partial entry); an OSError is logged at debug level and dropped."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=path.suffix)
        try:
            with os.fdopen(fd, "wb") as f:
                write(f)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as exc:
        log.debug("cache entry %s not written (%s)", path, exc)


@functools.lru_cache(maxsize=1)
def dependency_versions() -> str:
    """The versions a kept result depends on (trimesh's parser; pyrender's primitives, for
    bindelta.render.model_cache), read once a process (importlib.metadata scans every
    installed distribution)."""
    from bindelta import package_versions

    return " ".join(f"{name} {v}" for name, v in package_versions("trimesh", "pyrender2").items()
                    if name in ("trimesh", "pyrender2"))


def _obj_dependencies(obj: Path, data: bytes) -> list[Path]:
    """The material libraries an OBJ names and the textures they name, in order (present or not)."""
    from bindelta.assets.loaders import directive_values, texture_file

    out = []
    for name in directive_values(data.decode("utf-8", "replace"), "mtllib"):
        mtl = obj.parent / name
        out.append(mtl)
        try:
            text = mtl.read_text(errors="replace")
        except OSError:
            continue
        out += [mtl.parent / texture_file(v) for kind in _MAPS for v in directive_values(text, kind)]
    return out


def _gltf_dependencies(file: Path, data: bytes) -> list[Path] | None:
    """The files a glTF names (its buffers' and images' URIs that are not ``data:``), from a
    .gltf's JSON or a .glb's JSON chunk; None when that JSON cannot be read (then no key)."""
    from urllib.parse import unquote

    try:
        if file.suffix.lower() == ".glb":
            length, kind = struct.unpack_from("<I4s", data, 12)
            if kind != b"JSON":
                return None
            data = data[20:20 + length]
        doc = json.loads(data.decode("utf-8"))
        uris = [item.get("uri") for part in ("buffers", "images") for item in doc.get(part) or ()]
    except (ValueError, struct.error, AttributeError, TypeError):
        return None
    return [file.parent / unquote(u) for u in uris if isinstance(u, str) and not u.startswith("data:")]


def check_key(file: Path, entry: int | None, frame: str, normalise: bool = True) -> str | None:
    """The cache key of checking ``file`` (entry ``entry`` of a .mat) in ``frame``, or None
    when the file (or a glTF's JSON) cannot be read: then it is loaded, and its error said,
    as without a cache."""
    h = hashlib.sha256()
    try:
        data = file.read_bytes()
    except OSError:
        return None
    h.update(f"bindelta-check {LOADER_VERSION} {dependency_versions()} frame {frame} "
             f"normalise {normalise} entry {entry}\n".encode())
    h.update(hashlib.sha256(data).digest())
    suffix = file.suffix.lower()
    deps = (_obj_dependencies(file, data) if suffix == ".obj"
            else _gltf_dependencies(file, data) if suffix in (".gltf", ".glb") else [])
    if deps is None:  # a glTF whose files cannot be listed: always loaded (and checked)
        return None
    for dep in deps:
        try:
            digest = hashlib.sha256(dep.read_bytes()).hexdigest()
        except OSError:
            digest = "missing"
        h.update(f"\n{dep.name} {digest}".encode())
    return h.hexdigest()


def recall(key: str | None) -> dict | None:
    """The entry kept for ``key`` ({'faces', 'to_object' (4x4 nested lists), 'frame'}), or None."""
    folder = cache_dir()
    if key is None or folder is None:
        return None
    try:
        entry = json.loads((folder / f"{key}.json").read_text())
        if isinstance(entry.get("faces"), int) and len(entry.get("to_object", ())) == 4 and entry.get("frame"):
            return entry
    except (OSError, ValueError, AttributeError):
        pass
    return None


def remember(key: str | None, faces: int, to_object, frame: str) -> None:
    """Keep a successful check under ``key`` (silently nothing when the cache cannot be written)."""
    folder = cache_dir()
    if key is None or folder is None:
        return
    entry = {"faces": int(faces), "to_object": [[float(x) for x in row] for row in to_object], "frame": frame}
    write_atomically(folder / f"{key}.json", lambda f: f.write(json.dumps(entry).encode()))
