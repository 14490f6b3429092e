"""A rendering job: models -> shards of samples, resumable, on local processes or Ray.

``run_render_job(config)`` renders ``config.n`` samples per category into
``config.out/{category}/`` (the shard format of :mod:`bindelta.shards`). Sample i depends
only on (seed, category, i): the same command gives the same bytes, shards can be
rendered in any order or place, and a killed job started again renders only the shards
its manifest does not list as complete and intact (size and sha256 checked; a larger
``n`` extends the set).

A category's :class:`Recipe` is everything that decides its bytes (compared with the
manifest on resume); a :class:`ShardTask` is one shard of it, a frozen, picklable value
sent to a local process (spawned, one GL context each, dying with this process) or a
Ray task, each returning the shard's bytes to this process, the only writer of
``out`` (:class:`bindelta.shards.ShardWriter`, which locks each category folder).
Viewpoint and truncation KDEs come as files (``kde``: a folder of ``{category}.json``
written by ``bindelta.data.pascal3d_fit``): render reads files, never another stage's
code. Nothing here imports torch.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from bindelta import CATEGORIES, package_versions
from bindelta import shards as sh
from bindelta.errors import BindeltaError
from bindelta.render.recipe import CROPS, MATERIALS, VIEWPOINT_MODES, TruncationKDE, ViewpointKDE, draw_sample

SHAPENET_SYNSETS = {
    "aeroplane": "02691156", "bicycle": "02834778", "boat": "04530566", "bottle": "02876657",
    "bus": "02924116", "car": "02958343", "chair": "03001627", "diningtable": "04379243",
    "motorbike": "03790512", "sofa": "04256520", "train": "04468005", "tvmonitor": "03211117",
}
RAY_CONNECT_TIMEOUT_S = 15.0


class RenderJobError(BindeltaError):
    """The job cannot run as asked (one line: what is wrong and what to do)."""


@dataclass
class RenderConfig:
    """What to render. ``models`` None means the bundled procedural library; ``kde`` a
    folder of per-category KDE files (``{category}.json``, from ``bindelta.data.pascal3d_fit``)."""

    categories: list[str]
    n: int
    out: Path
    models: str | None = None
    frame: str | None = None
    backgrounds: str | None = None
    size: int = 224
    seed: int = 0
    workers: int = 1
    force_workers: bool = False
    ray_address: str | None = None
    shard_size: int = 1000
    save_masks: bool = False
    viewpoints: str = "prior"
    crop: str = "truncated"
    materials: str = "as-is"
    kde: str | None = None
    image_format: str = "jpg"
    jpeg_quality: int = 90
    supersample: int = 1
    backend: str | None = None
    library: str | None = None
    variants: int | None = None  # the bundled library: only its first N models of each category


@dataclass(frozen=True)
class ModelRef:
    """A model to render: id, the file (or ``file.mat#k``), its frame, split, and to_object."""

    model_id: str
    path: str
    frame: str | None
    split: str = "train"
    to_object: tuple = ()
    faces: int = 0


@dataclass(frozen=True)
class Recipe:
    """Everything that decides the bytes of a category's samples.

    kdes: the viewpoint and truncation KDEs as JSON-ready dicts (``data``, ``bandwidth``,
    ...) or None. ``generation()`` is the manifest's record of it, compared on resume.
    """

    category: str
    seed: int
    size: int
    viewpoints: str
    image_format: str
    jpeg_quality: int
    supersample: int
    save_masks: bool
    shard_size: int
    models: tuple[ModelRef, ...]
    photos: tuple[str, ...] = ()
    backend: str | None = None
    backgrounds: str | None = None
    crop: str = "truncated"
    materials: str = "as-is"
    viewpoint_kde: dict | None = field(default=None, hash=False)
    truncation_kde: dict | None = field(default=None, hash=False)

    @property
    def renderer_key(self) -> tuple:
        """What a worker's SampleRenderer depends on (kept between shards of equal keys)."""
        return (self.category, tuple(m.path for m in self.models), self.size, self.supersample, self.image_format,
                self.jpeg_quality, self.save_masks, self.photos, self.backend, self.materials)

    def generation(self) -> dict:
        def kde_summary(k):
            return None if k is None else {key: v for key, v in k.items() if key != "data"} | {"n": len(k["data"])}

        return {
            "format_version": sh.FORMAT_VERSION, "category": self.category, "seed": self.seed, "size": self.size,
            "viewpoints": self.viewpoints, "image_format": self.image_format, "jpeg_quality": self.jpeg_quality,
            "supersample": self.supersample, "save_masks": self.save_masks, "shard_size": self.shard_size,
            "models": [m.model_id for m in self.models],
            "backgrounds": {"folder": self.backgrounds, "photos": len(self.photos),
                            "names_sha256": hashlib.sha256("\n".join(self.photos).encode()).hexdigest()[:16]}
            if self.photos else None,
            "viewpoint_kde": kde_summary(self.viewpoint_kde), "truncation_kde": kde_summary(self.truncation_kde),
            **({"crop": self.crop} if self.crop != "truncated" else {}),
            **({"materials": self.materials} if self.materials != "as-is" else {}),
        }


@dataclass(frozen=True)
class ShardTask:
    """One shard to render: samples [first, first + count) of the recipe's category."""

    recipe: Recipe
    shard: int
    first: int
    count: int


# --------------------------------------------------------------------------- #
# models
# --------------------------------------------------------------------------- #
def _model_id(ref: str, root: Path) -> str:
    p = Path(ref.split("#")[0])
    suffix = "_" + ref.split("#")[1] if "#" in ref else ""
    if p.name in ("model.obj", "model_normalized.obj"):
        parent = p.parent.parent if p.parent.name == "models" else p.parent
        return parent.name + suffix
    return p.stem + suffix


def _model_folders(root: Path, category: str) -> list[Path]:
    """ROOT/{category}_*/ folders: one model a folder, named by its category (the layout
    of ../shared/reference/real_cad: ``car_kenney_suv/suv.glb`` beside its source.txt)."""
    return sorted(p for p in root.glob(f"{category}_*") if p.is_dir())


def _has_category_entry(root: Path, category: str) -> bool:
    return any(c.exists() for c in (root / category, root / SHAPENET_SYNSETS[category], root / f"{category}.mat")) \
        or bool(_model_folders(root, category))


def models_by_category(root: Path) -> list[str]:
    """The categories (in CATEGORIES order) a folder of models holds, as
    :func:`category_model_files` finds them."""
    return [c for c in CATEGORIES if _has_category_entry(root, c)]


def category_model_files(root: Path, category: str) -> list[Path]:
    """Where a user's models of ``category`` are under ``root`` for ``--category all``:
    ROOT/{category}/, ROOT/{shapenet synset}/, ROOT/{category}.mat, or one folder a model
    named ROOT/{category}_NAME/ (each such folder's name is its model's id)."""
    for cand in (root / category, root / SHAPENET_SYNSETS[category], root / f"{category}.mat"):
        if cand.exists():
            return [cand]
    folders = _model_folders(root, category)
    if folders:
        return folders
    raise RenderJobError(
        f"--models {root}: no models for {category} (looked for {category}/, {SHAPENET_SYNSETS[category]}/, "
        f"{category}.mat and {category}_*/ folders)")


#: models resolve_models loaded to check them, kept (up to KEEP_CHECKED_FACES faces in all)
#: when this process renders them itself (--workers 1), so that its renderer does not load
#: them a second time; keyed by (file, frame), each taken once; emptied when the job ends
_CHECKED: dict = {}
KEEP_CHECKED_FACES = 2_000_000


def resolve_models(config: RenderConfig, category: str, warn) -> list[ModelRef]:
    """The category's usable models (refs for the manifest and the render tasks).

    Every file is loaded once here to check it: unusable files are skipped with one
    warning each; no usable model is an error.
    """
    from bindelta.assets.loaders import AssetError, list_models, load_model

    if config.models is None:
        from bindelta.assets.library import ensure_library, library_models

        lib = ensure_library(config.library, config.variants)
        entries = [(str(e.path), e.id, e.split, "pascal3d")
                   for e in library_models(lib, category=category, variants=config.variants)]
    else:
        root = Path(config.models).expanduser()
        if not root.exists() and "#" not in root.name:  # CAD/car.mat#5 names an entry of a file
            raise RenderJobError(f"--models {root}: no such file or folder")
        # a folder of categories (Pascal3D+ CAD/, a ShapeNetCore root, {category}/ folders)
        # gives each category its own part; otherwise a single category takes the whole path
        if root.is_dir() and (len(config.categories) > 1 or _has_category_entry(root, category)):
            where = category_model_files(root, category)
        else:
            where = [root]
        per_folder = where != [root] and all(w.name.startswith(f"{category}_") for w in where)
        files = [(ref, w) for w in where for ref in list_models(w)]
        from bindelta.assets.library import split_of

        entries = []
        seen: dict[str, int] = {}
        for i, (ref, folder) in enumerate(files):
            mid = folder.name if per_folder else _model_id(ref, root)
            seen[mid] = seen.get(mid, 0) + 1
            if seen[mid] > 1:
                mid = f"{mid}_{seen[mid]}"
            entries.append((ref, mid, split_of(i), config.frame))
    refs: list[ModelRef] = []
    keep = config.workers == 1 and not config.ray_address  # this process renders: keep what it loaded
    kept_faces = sum(m.faces for m in _CHECKED.values())
    for ref, mid, split, frame in entries:
        try:
            lm = load_model(ref, frame=frame)
        except AssetError as exc:
            warn(f"skipped model: {exc}")
            continue
        for w in lm.warnings:
            warn(w)
        if keep and kept_faces + lm.faces <= KEEP_CHECKED_FACES:
            _CHECKED[(ref, lm.frame)] = lm
            kept_faces += lm.faces
        refs.append(ModelRef(mid, ref, lm.frame, split, tuple(map(tuple, np.round(lm.to_object, 12).tolist())),
                             lm.faces))
    if not refs:
        raise RenderJobError(f"no usable {category} model (every file was skipped; see the warnings above)")
    return refs


# --------------------------------------------------------------------------- #
# the worker side
# --------------------------------------------------------------------------- #
_WORKER: dict = {}


def _die_with_parent(parent: int) -> None:
    """End this worker when the process that started it ends (SIGTERM, SIGKILL or a crash).

    Linux: the kernel sends SIGTERM (prctl PR_SET_PDEATHSIG); anywhere: a watchdog thread
    sees the parent change."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(1.0)

    threading.Thread(target=watch, daemon=True).start()


def _worker_init(progress_queue=None, threads: int | None = None, parent: int | None = None):
    """Process initializer: llvmpipe threads per process, the progress channel, and the
    rule that a worker never outlives the job that started it.

    ``threads``: llvmpipe's rasteriser threads in this worker (``LP_NUM_THREADS``, read when
    Mesa makes its first context), unless the user set ``LP_NUM_THREADS`` themselves.
    The job gives cores // workers: llvmpipe's own default is one thread per core in
    every process, so two workers on two cores ran four threads on two cores."""
    if threads and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(threads)
    if parent is not None:
        _die_with_parent(parent)
    _WORKER["queue"] = progress_queue


class LoadedOnUse(Sequence):
    """``load(item)`` of each item of ``items``, made the first time it is indexed and kept:
    a worker loads only the model files its samples show (``--n 1`` loads one model, not
    the category's hundred)."""

    def __init__(self, items, load):
        self._items, self._load, self._done = list(items), load, {}

    def __len__(self):
        return len(self._items)

    def __getitem__(self, k):
        if k not in self._done:
            self._done[k] = self._load(self._items[k])
        return self._done[k]


def _renderer_for(recipe: Recipe):
    """This process's SampleRenderer for the recipe's models (kept between shards)."""
    from bindelta.assets.library import in_library
    from bindelta.assets.loaders import load_model
    from bindelta.render.backgrounds import PhotoBackgrounds
    from bindelta.render.engine import RenderModel, SampleRenderer

    if _WORKER.get("key") != recipe.renderer_key:
        if _WORKER.get("renderer") is not None:
            _WORKER["renderer"].close()
        def load(m: ModelRef) -> RenderModel:
            lm = _CHECKED.pop((m.path, m.frame), None) or load_model(m.path, frame=m.frame)
            verts = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
            return RenderModel(m.model_id, lm.scene, verts, double_sided=not in_library(m.path))

        models = LoadedOnUse(recipe.models, load)
        photos = PhotoBackgrounds([Path(p) for p in recipe.photos]) if recipe.photos else None
        _WORKER["renderer"] = SampleRenderer(models, size=recipe.size, supersample=recipe.supersample,
                                             photos=photos, image_format=recipe.image_format,
                                             jpeg_quality=recipe.jpeg_quality, save_masks=recipe.save_masks,
                                             backend=recipe.backend, materials=recipe.materials)
        _WORKER["key"] = recipe.renderer_key
    return _WORKER["renderer"]


def render_shard(task: ShardTask, progress=None) -> dict:
    """Render one shard; returns {'shard', 'data' (tar bytes), 'members', 'count'}.

    ``progress``: callable(n) told every few samples how many were finished.
    """
    recipe = task.recipe
    renderer = _renderer_for(recipe)
    queue = _WORKER.get("queue")
    report = progress or ((lambda n: queue.put(n)) if queue is not None else None)
    samples, pending = [], 0
    vkde = ViewpointKDE.from_json(recipe.viewpoint_kde) if recipe.viewpoint_kde else None
    tkde = TruncationKDE.from_json(recipe.truncation_kde) if recipe.truncation_kde else None
    for i in range(task.first, task.first + task.count):
        spec = draw_sample(recipe.seed, recipe.category, i, len(recipe.models), recipe.viewpoints, vkde, tkde,
                           have_photos=bool(recipe.photos), crop=recipe.crop)
        key = sh.sample_key(recipe.category, i)
        samples.append((key, renderer.render(spec, key).files))
        pending += 1
        if report and pending >= 8:
            report(pending)
            pending = 0
    if report and pending:
        report(pending)
    t0 = time.perf_counter()
    data, members = sh.pack_shard(samples)
    renderer.timings["shard pack"] += time.perf_counter() - t0
    return {"shard": task.shard, "data": data, "members": members, "count": len(samples)}


def _ray_render_shard(task):  # module-level so Ray can pickle it by reference
    return render_shard(task)


def close_renderer() -> None:
    """Free this process's renderer (its GL context) before the interpreter shuts down."""
    renderer = _WORKER.pop("renderer", None)
    _WORKER.pop("key", None)
    if renderer is not None:
        renderer.close()


# --------------------------------------------------------------------------- #
# the driver side
# --------------------------------------------------------------------------- #
def _photos(config: RenderConfig) -> tuple[str, ...]:
    """The background photos; at least one of them must open (the others are skipped
    with a warning when they are met)."""
    if not config.backgrounds:
        return ()
    from PIL import Image

    from bindelta.render.backgrounds import list_photos

    photos = list_photos(config.backgrounds)
    for p in photos:
        try:
            with Image.open(p) as im:
                im.size  # noqa: B018 - reads the header
            break
        except Exception:  # noqa: BLE001 - PIL raises many kinds for bad files
            continue
    else:
        raise RenderJobError(f"--backgrounds {config.backgrounds}: none of its {len(photos)} photos is a readable "
                             f"image")
    return tuple(str(p) for p in photos)


def read_kde_file(folder: str | Path, category: str) -> tuple[dict | None, dict | None]:
    """(viewpoint KDE, truncation KDE) JSON dicts of ``folder/{category}.json`` (either may be None)."""
    path = Path(folder) / f"{category}.json"
    try:
        d = json.loads(path.read_text())
        return d.get("viewpoint"), d.get("truncation")
    except FileNotFoundError:
        raise RenderJobError(f"--kde {folder}: no {category}.json (fit one with: bindelta render --pascal3d ROOT, "
                             f"or bindelta.data.pascal3d_fit.write_kde_files)") from None
    except (OSError, ValueError, AttributeError) as exc:
        raise RenderJobError(f"{path}: not a KDE file ({type(exc).__name__})") from None


def recipe_for(config: RenderConfig, category: str, warn) -> Recipe:
    refs = resolve_models(config, category, warn)
    vkde = tkde = None
    if config.viewpoints == "kde" and not config.kde:
        raise RenderJobError("--viewpoints kde needs --pascal3d ROOT (a Pascal3D+ release 1.1 folder) or --kde FOLDER")
    if config.kde:
        vkde, tkde = read_kde_file(config.kde, category)
        if config.viewpoints == "kde" and vkde is None:
            raise RenderJobError(f"--kde {config.kde}: {category}.json has no viewpoint KDE")
        vkde = vkde if config.viewpoints == "kde" else None
    return Recipe(category, config.seed, config.size, config.viewpoints, config.image_format, config.jpeg_quality,
                  config.supersample, config.save_masks, config.shard_size, tuple(refs), _photos(config),
                  config.backend, config.backgrounds, config.crop, config.materials, vkde, tkde)


def plan_category(config: RenderConfig, category: str, warn) -> tuple[dict, list[ShardTask]]:
    """The category's manifest (existing or new) and the shard tasks still to render."""
    folder = Path(config.out) / category
    recipe = recipe_for(config, category, warn)
    gen = recipe.generation()
    manifest = sh.read_manifest(folder)
    if manifest is not None and manifest.get("generation") != gen:
        old = manifest.get("generation") or {}
        diff = sorted(k for k in set(old) | set(gen) if old.get(k) != gen.get(k))
        raise RenderJobError(
            f"{folder} was rendered with other settings ({', '.join(diff)} differ); "
            f"use another --out, or delete {folder} to start again")
    if manifest is None:
        manifest = {"generation": gen, "shards": []}
    manifest.update({
        "category": category, "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(config).items()},
        "seed": config.seed, "versions": package_versions("pyrender2", "PyOpenGL", "trimesh", "numpy", "pillow"),
        "models": {m.model_id: {"path": str(Path(m.path.split("#")[0]).resolve()) + ("#" + m.path.split("#")[1] if "#" in m.path else ""),
                                "to_object": [list(r) for r in m.to_object], "split": m.split, "frame": m.frame,
                                "faces": m.faces}
                   for m in recipe.models},
        "model_order": [m.model_id for m in recipe.models],
        "labels": "per-sample {key}.json: Pascal3D+ azimuth/elevation/theta (degrees), rotation R "
                  "(object to camera, CONVENTIONS.md), K/R_cv/t_cv (OpenCV, saved-image pixels)",
    })
    done = {s["shard"]: s for s in manifest["shards"]}
    tasks = []
    S = config.shard_size
    for k in range(math.ceil(config.n / S)):
        first = k * S
        count = min(S, config.n - first)
        have = done.get(k)
        if have and have["count"] >= count and sh.shard_is_intact(folder, have):
            continue
        tasks.append(ShardTask(recipe, k, first, max(count, have["count"] if have else 0)))
    return manifest, tasks


#: a lower bound on a sample's bytes on disk: two 512-byte tar headers, the label, and the
#: image at 0.15 bytes a pixel (a JPEG of a plain render; the demo's 64 px samples take 5.5 kB)
SAMPLE_BYTES_FIXED, SAMPLE_BYTES_PER_PIXEL = 1024 + 200, 0.15


def _check_disk(config: RenderConfig, out: Path) -> None:
    """TooBigError before anything is planned when the renders still to make cannot fit the disk."""
    from bindelta.errors import available_memory_bytes, check_fits, free_disk_bytes

    done = 0
    for c in config.categories:
        try:
            done += int((sh.read_manifest(out / c) or {}).get("n", 0))
        except sh.ShardError:
            pass  # said in one line when the category is planned
    todo = max(0, config.n * len(config.categories) - done)
    need = todo * (SAMPLE_BYTES_FIXED + SAMPLE_BYTES_PER_PIXEL * config.size ** 2)
    check_fits(need, free_disk_bytes(out), f"render --n {config.n} of {len(config.categories)} categories at "
               f"{config.size} px ({todo} images to make)", f"disk at {out}",
               "render fewer or smaller images, or free space there")
    # each render process holds at least its RGBA colour and float depth buffers of (k x size)^2 pixels
    side = config.size * config.supersample
    check_fits(8 * side ** 2 * min(config.workers, os.cpu_count() or 1), available_memory_bytes(),
               f"rendering at {config.size} px (x{config.supersample} supersampling)", "available memory",
               "give a smaller --size or --supersample")


def check_config(config: RenderConfig, warn) -> RenderConfig:
    """One line for every option out of range; caps --workers at the CPU count."""
    for c in config.categories:
        if c not in CATEGORIES:
            raise RenderJobError(f"unknown category {c!r}; valid: {', '.join(CATEGORIES)} or all")
    if not config.categories:
        raise RenderJobError("--category: give a category, several (car,chair) or all")
    checks = [(config.n > 0, f"--n must be positive (got {config.n})"),
              (config.seed >= 0, f"--seed must be 0 or more (got {config.seed})"),
              (config.size >= 8, f"--size must be at least 8 pixels (got {config.size})"),
              (config.shard_size >= 1, f"--shard-size must be at least 1 (got {config.shard_size})"),
              (config.workers >= 1, f"--workers must be at least 1 (got {config.workers})"),
              (config.variants is None or config.variants >= 1, f"--variants must be at least 1 (got {config.variants})"),
              (config.supersample >= 1, f"--supersample must be at least 1 (got {config.supersample})"),
              (1 <= config.jpeg_quality <= 100, f"JPEG quality must be 1-100 (got {config.jpeg_quality})"),
              (config.viewpoints in VIEWPOINT_MODES,
               f"unknown --viewpoints {config.viewpoints!r}; use one of {', '.join(VIEWPOINT_MODES)}"),
              (config.image_format in ("jpg", "png"), f"unknown --format {config.image_format!r}; use jpg or png"),
              (config.crop in CROPS, f"unknown --crop {config.crop!r}; use {' or '.join(CROPS)}"),
              (config.materials in MATERIALS, f"unknown --materials {config.materials!r}; use {', '.join(MATERIALS)}")]
    for ok, message in checks:
        if not ok:
            raise RenderJobError(message)
    out = Path(config.out)
    if out.exists() and not out.is_dir():
        raise RenderJobError(f"--out {out}: exists and is not a folder; give a folder for the data")
    from bindelta.errors import LIBRARY_MARKER

    for folder in (out.absolute(), *out.absolute().parents):
        if (folder / LIBRARY_MARKER).is_file():
            raise RenderJobError(f"--out {out} is inside the CAD library {folder}, which bindelta rebuilds (and would "
                                 f"delete the renders with it); give a folder outside it")
    _check_disk(config, out)
    cpus = os.cpu_count() or 1
    if config.workers > cpus and not config.force_workers and not config.ray_address:
        warn(f"--workers {config.workers}: this machine has {cpus} CPUs; using {cpus} (--force-workers to insist)")
        config = RenderConfig(**{**asdict(config), "workers": cpus})
    return config


def run_render_job(config: RenderConfig, progress_bar: bool = True, warn=None) -> dict:
    """Render every category of ``config``; returns {category: manifest}."""
    from contextlib import ExitStack

    warn = warn or (lambda msg: print(f"warning: {msg}", file=sys.stderr))
    config = check_config(config, warn)
    from bindelta.render.backend import backend_library_problem, select_backend

    backend = select_backend(config.backend)
    problem = backend_library_problem(backend)
    if problem:
        raise RenderJobError(problem)
    if backend == "egl" and not config.ray_address:  # a GPU context here first: one line when there is none
        from bindelta.render.offscreen import OffscreenRenderer

        with OffscreenRenderer(8, 8, backend=backend):
            pass
    with ExitStack() as stack:
        plans, writers = {}, {}
        for c in config.categories:
            manifest, tasks = plan_category(config, c, warn)
            writers[c] = stack.enter_context(sh.ShardWriter(Path(config.out) / c, manifest, "bindelta render"))
            plans[c] = (manifest, tasks)
        total = sum(t.count for _, tasks in plans.values() for t in tasks)
        already = sum(m.get("n", 0) for m, _ in plans.values())
        from tqdm import tqdm

        bar = tqdm(total=total, unit="img", disable=not progress_bar, dynamic_ncols=True, file=sys.stderr,
                   mininterval=0.5 if sys.stderr.isatty() else 10.0,
                   desc=f"render {','.join(config.categories) if len(config.categories) < 4 else 'all'}")
        if already and total:
            bar.write(f"resuming: {already} samples already rendered, {total} to go", file=sys.stderr)
        t0 = time.perf_counter()
        all_tasks = [t for _, tasks in plans.values() for t in tasks]

        def finish(result, category):
            writers[category].add_shard(result["shard"], result["data"], result["members"], result["count"])

        try:
            if config.ray_address and all_tasks:
                _run_ray(config, all_tasks, finish, bar)
            elif config.workers == 1 or len(all_tasks) <= 1:
                try:
                    for task in all_tasks:
                        finish(render_shard(task, progress=bar.update), task.recipe.category)
                finally:
                    close_renderer()
            else:
                _run_processes(config, all_tasks, finish, bar)
        finally:
            _CHECKED.clear()
            bar.close()
            elapsed = time.perf_counter() - t0
            for manifest, tasks in plans.values():  # the writers list every shard that reached the disk on close
                manifest["last_run"] = {"planned": sum(t.count for t in tasks), "seconds": round(elapsed, 2)}
    return {c: m for c, (m, _) in plans.items()}


def _run_processes(config: RenderConfig, tasks: list[ShardTask], finish, bar) -> None:
    import multiprocessing as mp
    import queue as queue_mod
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no GL state inherited
    q = ctx.Queue()  # handed to the workers as they start (no Manager process that could outlive us)
    threads = max(1, (os.cpu_count() or 1) // config.workers)
    with ProcessPoolExecutor(max_workers=config.workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(q, threads, os.getpid())) as pool:
        futures = {pool.submit(render_shard, t): t.recipe.category for t in tasks}
        pending = set(futures)
        try:
            while pending:
                try:
                    while True:
                        bar.update(q.get_nowait())
                except queue_mod.Empty:
                    pass
                done = [f for f in pending if f.done()]
                for f in done:
                    pending.discard(f)
                    finish(f.result(), futures[f])
                if not done:
                    time.sleep(0.05)
        except BaseException:
            for f in pending:
                f.cancel()
            raise
        try:
            while True:
                bar.update(q.get_nowait())
        except queue_mod.Empty:
            pass


def _check_ray_address(address: str) -> None:
    """A RenderJobError within RAY_CONNECT_TIMEOUT_S when nothing listens at ``address``
    (ray.init itself waits for minutes)."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise RenderJobError(f"--ray {address}: give HOST:PORT, ray://HOST:PORT, auto or local")
    try:
        socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise RenderJobError(f"--ray {address}: no Ray cluster answers there within {RAY_CONNECT_TIMEOUT_S:.0f} s "
                             f"({exc.strerror or type(exc).__name__}); start one with `ray start --head`, or use "
                             f"--ray local") from None


def _run_ray(config: RenderConfig, tasks: list[ShardTask], finish, bar) -> None:
    try:
        import ray
    except ImportError:
        raise RenderJobError("--ray needs Ray: pip install 'bindelta[ray]'") from None
    started = False
    if not ray.is_initialized():
        address = None if config.ray_address == "local" else config.ray_address
        if address not in (None, "auto"):
            _check_ray_address(address)
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "osmesa")}})
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_ray_render_shard)
        refs = {remote.remote(t): t for t in tasks}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for r in ready:
                result = ray.get(r)
                finish(result, refs[r].recipe.category)
                bar.update(result["count"])
    finally:
        if started:
            ray.shutdown()
