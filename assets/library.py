"""The bundled procedural CAD library: build, manifest, lookup.

``build_library(out, variants)`` draws ``variants`` models per category from the
generators of :mod:`bindelta.assets.categories` and writes each as OBJ + MTL in the
Pascal3D+ object frame (z up, front toward -y), centred on its bounding box and
scaled to a unit bounding-box diagonal, plus ``manifest.json``:

    {"library_version": ..., "generator_hash": ..., "variants": N, "seed": ...,
     "models": [{"id": "car_003", "category": "car", "index": 3, "split": "train",
                 "file": "car/car_003.obj", "sha256": ..., "faces": F, "parts": P,
                 "params": {...generator parameters...}}, ...]}

Model k of a category depends only on (LIBRARY_SEED, category, k), so a larger
``variants`` extends the library without changing the first models, and the files
are byte-for-byte the same on every build (the OBJ writer here fixes the float
format; nothing depends on a mesh library's exporter).

Split: within every block of ten models, indices 7, 8 and 9 are held out (``test``),
the rest ``train``: 30 test models of the default 100 per category.

The library lives in ``$BINDELTA_LIBRARY`` when set, else ``assets/library/`` of the
checkout (ignored by git), and is (re)built on first use when missing or out of date
with the generator code. A library folder carries the marker file ``.bindelta-library``;
bindelta replaces only a folder with that marker (or an empty one, or none), never a
folder of someone's own files, and listing never writes.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bindelta import CATEGORIES
from bindelta.assets.categories import GENERATORS, Model
from bindelta.errors import LIBRARY_MARKER, BindeltaError

log = logging.getLogger(__name__)

LIBRARY_VERSION = 1
LIBRARY_SEED = 20181203  # BMVC 2018
#: models per category of the default library: enough shapes for a network to learn the
#: category rather than a handful of models (1,200 models, about 160 MB, built in about 30 s)
DEFAULT_VARIANTS = 100
TEST_INDICES = (7, 8, 9)  # within each block of 10
ENV_VAR = "BINDELTA_LIBRARY"
MARKER = LIBRARY_MARKER  # (bindelta.errors: outputs inside a library are refused)
_CODE_FILES = ("categories.py", "shapes.py", "library.py")


class LibraryError(BindeltaError):
    """The library cannot be built or read (message says why and what to do)."""


@dataclass(frozen=True)
class LibraryModel:
    """One manifest entry: ``path`` is the absolute path of its OBJ file."""

    id: str
    category: str
    index: int
    split: str
    path: Path
    params: dict
    faces: int


def default_library_dir() -> Path:
    env = os.environ.get(ENV_VAR, "").strip()
    return Path(env).expanduser() if env else Path(__file__).resolve().parent / "library"


def in_library(path: str | Path) -> bool:
    """Whether a model file is one of a bindelta library's (its folder or the one above
    carries the library marker): the library's models are closed and outward-facing."""
    p = Path(str(path).split("#")[0])
    return any((d / MARKER).is_file() for d in (p.parent, p.parent.parent))


def generator_hash() -> str:
    """sha256 of the generator code: a library built by other code is rebuilt."""
    h = hashlib.sha256(f"v{LIBRARY_VERSION}".encode())
    here = Path(__file__).resolve().parent
    for name in _CODE_FILES:
        h.update((here / name).read_bytes())
    return h.hexdigest()[:16]


def split_of(index: int) -> str:
    return "test" if index % 10 in TEST_INDICES else "train"


def model_rng(category: str, index: int) -> np.random.Generator:
    return np.random.default_rng([LIBRARY_SEED, CATEGORIES.index(category), index])


def generate(category: str, index: int) -> Model:
    """Model ``index`` of ``category``, not yet normalised."""
    if category not in GENERATORS:
        raise LibraryError(f"unknown category {category!r}; valid: {', '.join(CATEGORIES)}")
    sample, build = GENERATORS[category]
    params = sample(model_rng(category, index))
    # params go through JSON so that a manifest rebuilds exactly the same model
    return build(json.loads(json.dumps(params)))


def normalise(model: Model) -> tuple[float, np.ndarray]:
    """Centre ``model`` on its bounding box and scale it to a unit diagonal, in place.

    Returns (scale, offset): object = scale * (built - offset)."""
    allv = np.concatenate([p.vertices for p in model.parts])
    lo, hi = allv.min(0), allv.max(0)
    offset = (lo + hi) / 2
    scale = 1.0 / float(np.linalg.norm(hi - lo))
    for p in model.parts:
        p.vertices = (p.vertices - offset) * scale
    return scale, offset


def _fmt_rows(prefix: str, a: np.ndarray) -> str:
    return "".join(f"{prefix} {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in a.tolist())


def write_obj(model: Model, obj_path: Path) -> None:
    """Write ``model`` as OBJ + MTL (same stem), one object group per part, with normals."""
    obj_path = Path(obj_path)
    mtl_path = obj_path.with_suffix(".mtl")
    used = sorted({p.material for p in model.parts})
    mtl = ["# bindelta procedural model materials\n"]
    for name in used:
        mat = model.materials[name]
        r, g, b = mat.rgb
        s = mat.specular
        mtl.append(
            f"newmtl {name}\nKa 0.000000 0.000000 0.000000\nKd {r:.6f} {g:.6f} {b:.6f}\n"
            f"Ks {s:.6f} {s:.6f} {s:.6f}\nNs {mat.shininess:.6f}\nd 1.000000\nillum 2\n\n"
        )
    out = [f"# bindelta procedural {model.category}, Pascal3D+ object frame (z up, front -y)\n",
           f"mtllib {mtl_path.name}\n"]
    base = 1
    for i, part in enumerate(model.parts):
        out.append(f"o part_{i:03d}\nusemtl {part.material}\n")
        out.append(_fmt_rows("v", part.vertices))
        out.append(_fmt_rows("vn", part.normals))
        f = part.faces + base
        out.append("".join(f"f {a}//{a} {b}//{b} {c}//{c}\n" for a, b, c in f.tolist()))
        base += len(part.vertices)
    obj_path.parent.mkdir(parents=True, exist_ok=True)
    mtl_path.write_text("".join(mtl))
    obj_path.write_text("".join(out))


def _write_model(folder: Path, cat: str, k: int, width: int) -> dict:
    """Generate model ``k`` of ``cat``, write its OBJ + MTL under ``folder``; its manifest entry."""
    model = generate(cat, k)
    scale, offset = normalise(model)
    mid = f"{cat}_{k:0{width}d}"
    rel = f"{cat}/{mid}.obj"
    write_obj(model, folder / rel)
    digest = hashlib.sha256((folder / rel).read_bytes() + (folder / rel).with_suffix(".mtl").read_bytes())
    return {
        "id": mid, "category": cat, "index": k, "split": split_of(k), "file": rel,
        "sha256": digest.hexdigest(), "faces": int(sum(len(p.faces) for p in model.parts)),
        "parts": len(model.parts), "params": model.params,
        "normalisation": {"scale": round(scale, 9), "offset": [round(float(o), 9) for o in offset]},
    }


def build_library(out: Path | str | None = None, variants: int = DEFAULT_VARIANTS,
                  categories=CATEGORIES) -> Path:
    """Generate the library into ``out`` (atomically replaced) and return its manifest path.
    Each category's start is logged (INFO) with the count of models done."""
    if variants < 1:
        raise LibraryError(f"--variants must be at least 1 (got {variants})")
    out = Path(out) if out is not None else default_library_dir()
    from bindelta.errors import check_fits, free_disk_bytes

    # the default library: 1,200 models in 157 MB, about 130 kB a model; 50 kB is a lower bound
    check_fits(variants * len(categories) * 50e3, free_disk_bytes(out), f"assets build --variants {variants} "
               f"({variants * len(categories)} models)", f"disk at {out}", "give a smaller --variants")
    check_replaceable(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".library-", dir=out.parent))
    except OSError as exc:
        raise LibraryError(f"{out}: cannot write the library there ({exc.strerror}); give another folder") from None
    try:
        entries = []
        width = max(3, len(str(variants - 1)))
        for ci, cat in enumerate(categories):
            log.info("  [%4d/%d] %s", ci * variants, len(categories) * variants, cat)
            entries += [_write_model(tmp, cat, k, width) for k in range(variants)]
        manifest = {
            "library_version": LIBRARY_VERSION, "generator_hash": generator_hash(), "seed": LIBRARY_SEED,
            "variants": variants, "categories": list(categories),
            "frame": "pascal3d: z up, front -y, x right; centred, unit bounding-box diagonal",
            "split_rule": f"index % 10 in {list(TEST_INDICES)} -> test",
            "models": entries,
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
        (tmp / MARKER).write_text("a bindelta procedural CAD library: bindelta may replace this folder\n")
        if out.exists():
            check_replaceable(out)  # again: nothing of the user's may have appeared meanwhile
            old = Path(tempfile.mkdtemp(prefix=".library-old-", dir=out.parent))
            old.rmdir()
            out.rename(old)  # a fresh name of our own: nothing else is ever deleted
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out / "manifest.json"


def check_replaceable(folder: Path) -> None:
    """LibraryError unless ``folder`` is absent, an empty folder, or a library bindelta made
    (it holds the marker file)."""
    folder = Path(folder)
    if not folder.exists() and not folder.is_symlink():
        return
    if not folder.is_dir():
        raise LibraryError(f"{folder}: exists and is not a folder; give a new or empty folder for the library")
    if (folder / MARKER).is_file() or not any(folder.iterdir()) or _made_before_markers(folder):
        return
    raise LibraryError(f"{folder} holds files bindelta did not make (no {MARKER} marker): refusing to replace it; "
                       f"give a new or empty folder for the library")


def _made_before_markers(folder: Path) -> bool:
    """A library written by bindelta before the marker existed: its manifest is ours and
    the folder holds nothing but the manifest and category folders of OBJ / MTL files."""
    try:
        m = json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError):
        return False
    if not (isinstance(m, dict) and "generator_hash" in m and "library_version" in m):
        return False
    for p in folder.iterdir():
        if p.name == "manifest.json":
            continue
        if not (p.is_dir() and p.name in CATEGORIES and all(f.suffix in (".obj", ".mtl") for f in p.iterdir())):
            return False
    return True


def check_library(library: Path | str) -> list[str]:
    """Rebuild the library's models in a temporary folder and compare with the files on disk.

    Returns one line per model whose OBJ or MTL on disk differs from the rebuild (or is
    missing); empty when the library is bit-for-bit what the code makes.
    """
    library = Path(library)
    old = read_manifest(library)
    with tempfile.TemporaryDirectory() as tmp:
        new = read_manifest(build_library(Path(tmp) / "lib", variants=old["variants"],
                                          categories=old.get("categories", CATEGORIES)).parent)
    rebuilt = {e["id"]: e for e in new["models"]}
    bad = []
    for e in old["models"]:
        obj = library / e["file"]
        try:
            digest = hashlib.sha256(obj.read_bytes() + obj.with_suffix(".mtl").read_bytes()).hexdigest()
        except OSError:
            bad.append(f"{e['id']}: {obj} or its .mtl is missing")
            continue
        if e["id"] not in rebuilt or digest != rebuilt[e["id"]]["sha256"]:
            bad.append(f"{e['id']}: {obj} differs from a rebuild from code")
    missing = sorted(set(rebuilt) - {e["id"] for e in old["models"]})
    bad += [f"{mid}: not in {library}/manifest.json" for mid in missing]
    return bad


def read_manifest(library: Path | str | None = None) -> dict:
    path = (Path(library) if library is not None else default_library_dir()) / "manifest.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise LibraryError(f"no library at {path.parent}; build it with: bindelta assets build") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise LibraryError(f"{path}: unreadable library manifest ({exc}); rebuild with: bindelta assets build") from None


def is_current(library: Path | str | None = None, variants: int | None = None) -> bool:
    """Whether ``library`` exists, was built by this code, and (when ``variants`` is given)
    has at least that many models per category."""
    try:
        m = read_manifest(library)
    except LibraryError:
        return False
    return (m.get("generator_hash") == generator_hash() and m.get("variants", 0) >= (variants or 0)
            and set(m.get("categories", [])) >= set(CATEGORIES))


def ensure_library(library: Path | str | None = None, variants: int | None = None) -> Path:
    """The library folder, built first (``variants`` per category, default DEFAULT_VARIANTS)
    when missing, made by other generator code, or smaller than ``variants``. A current
    library of any size is used as it is (``bindelta assets build --variants N`` chose it)."""
    library = Path(library) if library is not None else default_library_dir()
    if not is_current(library, variants):
        build_library(library, variants=variants or DEFAULT_VARIANTS)
    return library


def planned_models(variants: int = DEFAULT_VARIANTS, categories=CATEGORIES) -> list[dict]:
    """The manifest entries a build would write (id, category, index, split, faces, params),
    generated in memory: what ``bindelta assets list`` shows of a library not built yet."""
    width = max(3, len(str(variants - 1)))
    out = []
    for cat in categories:
        for k in range(variants):
            model = generate(cat, k)
            mid = f"{cat}_{k:0{width}d}"
            out.append({"id": mid, "category": cat, "index": k, "split": split_of(k), "file": f"{cat}/{mid}.obj",
                        "faces": int(sum(len(p.faces) for p in model.parts)), "params": model.params})
    return out


def library_models(library: Path | str | None = None, category: str | None = None,
                   split: str | None = None, variants: int | None = None,
                   entries: list[dict] | None = None) -> list[LibraryModel]:
    """Manifest entries (optionally one category / split / the first ``variants`` per category);
    ``entries``: use these instead of the library's manifest (e.g. :func:`planned_models`)."""
    library = Path(library) if library is not None else default_library_dir()
    if category is not None and category not in CATEGORIES:
        raise LibraryError(f"unknown category {category!r}; valid: {', '.join(CATEGORIES)}")
    if split not in (None, "train", "test"):
        raise LibraryError(f"unknown split {split!r}; use train or test")
    out = []
    for e in (entries if entries is not None else read_manifest(library)["models"]):
        if (category and e["category"] != category) or (split and e["split"] != split):
            continue
        if variants is not None and e["index"] >= variants:
            continue
        out.append(LibraryModel(e["id"], e["category"], e["index"], e["split"], library / e["file"],
                                e["params"], e["faces"]))
    return out


def default_model_path(category: str) -> Path:
    """The OBJ of the category's first bundled model: what evaluation pictures draw when a
    sample names no CAD model of its own (Pascal3D+ photos, `bindelta predict`)."""
    return library_models(ensure_library(), category=category)[0].path


def listing(library: Path | str | None = None, category: str | None = None,
            split: str | None = None) -> tuple[list[LibraryModel], int, bool]:
    """(models, variants per category, whether the library is built) for ``bindelta assets
    list``. Never writes: a library not built yet (or built by other code) is listed from
    the generators in memory, as a build would write it."""
    library = Path(library) if library is not None else default_library_dir()
    if is_current(library):
        return library_models(library, category, split), read_manifest(library)["variants"], True
    if category is not None and category not in CATEGORIES:
        raise LibraryError(f"unknown category {category!r}; valid: {', '.join(CATEGORIES)}")
    entries = planned_models(DEFAULT_VARIANTS, [category] if category else CATEGORIES)
    return library_models(library, category, split, entries=entries), DEFAULT_VARIANTS, False
