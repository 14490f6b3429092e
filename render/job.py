"""A rendering job: models -> shards of samples, resumable, on local processes or Ray.

``run_render_job(config)`` renders ``config.n`` samples per category into
``config.out/{category}/`` (the shard format of :mod:`bindelta.shards`). Sample i depends
only on (seed, category, i): the same command gives the same bytes, shards can be
rendered in any order or place, and a killed job started again renders only the shards
its manifest does not list as complete and intact (size and sha256 checked; a larger
``n`` extends the set).

The parts: models come from :func:`bindelta.assets.lookup.resolve_models`; the shards are
rendered by an executor of :mod:`bindelta.render.workers` (this process, local processes
or Ray); this module plans (:func:`plan_category`) and writes.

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
import logging
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from bindelta import CATEGORIES, package_versions
from bindelta import shards as sh
from bindelta.assets.lookup import CHECKED, ModelRef, resolve_models
from bindelta.errors import BindeltaError
from bindelta.render import workers
from bindelta.render.recipe import CROPS, MATERIALS, SINGLE_COLOUR_SHARE, SYMMETRIC_LABELS, VIEWPOINT_MODES

log = logging.getLogger(__name__)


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
    single_colour: float = SINGLE_COLOUR_SHARE  # under random / textured materials: render/recipe.py
    symmetric_labels: str = "canonical"  # render/recipe.py SYMMETRIC_LABELS
    kde: str | None = None
    image_format: str = "jpg"
    jpeg_quality: int = 90
    supersample: int = 1
    backend: str | None = None
    library: str | None = None
    variants: int | None = None  # the bundled library: only its first N models of each category


@dataclass(frozen=True, kw_only=True)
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
    single_colour: float = 0.0
    symmetric_labels: str = "canonical"
    viewpoint_kde: dict | None = field(default=None, hash=False)
    truncation_kde: dict | None = field(default=None, hash=False)

    @property
    def renderer_key(self) -> tuple:
        """What a worker's SampleRenderer depends on (kept between shards of equal keys)."""
        return (self.category, tuple(m.path for m in self.models), self.size, self.supersample, self.image_format,
                self.jpeg_quality, self.save_masks, self.photos, self.backend, self.materials, self.single_colour_share,
                self.label_symmetry)

    @property
    def single_colour_share(self) -> float:
        """The share of one-colour samples (render/recipe.py SINGLE_COLOUR_SHARE): 0 under as-is."""
        return float(self.single_colour) if self.materials in ("random", "textured") else 0.0

    @property
    def label_symmetry(self) -> tuple:
        """(model id, symmetry) of the models whose labels take a canonical azimuth
        (render/recipe.py SYMMETRIC_LABELS; empty under "drawn" or when no model is symmetric)."""
        if self.symmetric_labels != "canonical":
            return ()
        return tuple((m.model_id, m.symmetry) for m in self.models if m.symmetry != 1)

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
            **({"single_colour": self.single_colour_share} if self.single_colour_share else {}),
            **({"label_symmetry": dict(self.label_symmetry)} if self.label_symmetry else {}),
        }


@dataclass(frozen=True)
class ShardTask:
    """One shard to render: samples [first, first + count) of the recipe's category."""

    recipe: Recipe
    shard: int
    first: int
    count: int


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


def recipe_for(config: RenderConfig, category: str) -> Recipe:
    """The category's recipe: its models checked (:func:`resolve_models`), its photos, its KDEs."""
    keep = config.workers == 1 and not config.ray_address  # this process renders: keep what it loaded
    refs = resolve_models(category, config.models, several=len(config.categories) > 1, frame=config.frame,
                          library=config.library, variants=config.variants, keep=keep)
    vkde = tkde = None
    if config.viewpoints == "kde" and not config.kde:
        raise RenderJobError("--viewpoints kde needs --pascal3d ROOT (a Pascal3D+ release 1.1 folder) or --kde FOLDER")
    if config.kde:
        vkde, tkde = read_kde_file(config.kde, category)
        if config.viewpoints == "kde" and vkde is None:
            raise RenderJobError(f"--kde {config.kde}: {category}.json has no viewpoint KDE")
        vkde = vkde if config.viewpoints == "kde" else None
    return Recipe(category=category, seed=config.seed, size=config.size, viewpoints=config.viewpoints,
                  image_format=config.image_format, jpeg_quality=config.jpeg_quality, supersample=config.supersample,
                  save_masks=config.save_masks, shard_size=config.shard_size, models=tuple(refs),
                  photos=_photos(config), backend=config.backend, backgrounds=config.backgrounds, crop=config.crop,
                  materials=config.materials, single_colour=config.single_colour,
                  symmetric_labels=config.symmetric_labels, viewpoint_kde=vkde, truncation_kde=tkde)


def _model_entry(m: ModelRef) -> sh.ModelEntry:
    """The manifest's record of a model: its file as an absolute path (``#k`` kept)."""
    file, _, entry = m.path.partition("#")
    return sh.ModelEntry(path=str(Path(file).resolve()) + (f"#{entry}" if entry else ""), split=m.split,
                         to_object=[list(r) for r in m.to_object], frame=m.frame, faces=m.faces)


def plan_category(config: RenderConfig, category: str) -> tuple[sh.Manifest, list[ShardTask]]:
    """The category's manifest (existing or new) and the shard tasks still to render."""
    folder = Path(config.out) / category
    recipe = recipe_for(config, category)
    gen = recipe.generation()
    manifest = sh.read_manifest(folder)
    if manifest is not None and manifest.generation != gen:
        old = manifest.generation
        diff = sorted(k for k in set(old) | set(gen) if old.get(k) != gen.get(k))
        raise RenderJobError(
            f"{folder} was rendered with other settings ({', '.join(diff)} differ); "
            f"use another --out, or delete {folder} to start again")
    manifest = manifest or sh.Manifest(generation=gen)
    manifest.category, manifest.seed = category, config.seed
    manifest.config = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(config).items()}
    manifest.versions = package_versions("pyrender2", "PyOpenGL", "trimesh", "numpy", "pillow")
    manifest.models = {m.model_id: _model_entry(m) for m in recipe.models}
    manifest.model_order = [m.model_id for m in recipe.models]
    manifest.labels = ("per-sample {key}.json: Pascal3D+ azimuth/elevation/theta (degrees), rotation R "
                       "(object to camera, CONVENTIONS.md), K/R_cv/t_cv (OpenCV, saved-image pixels)")
    done = {s.shard: s for s in manifest.shards}
    tasks = []
    S = config.shard_size
    for k in range(math.ceil(config.n / S)):
        first = k * S
        count = min(S, config.n - first)
        have = done.get(k)
        if have and have.count >= count and sh.shard_is_intact(folder, have):
            continue
        tasks.append(ShardTask(recipe, k, first, max(count, have.count if have else 0)))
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
            m = sh.read_manifest(out / c)
            done += m.count if m else 0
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


def check_config(config: RenderConfig) -> RenderConfig:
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
              (config.materials in MATERIALS, f"unknown --materials {config.materials!r}; use {', '.join(MATERIALS)}"),
              (0.0 <= config.single_colour <= 1.0,
               f"--single-colour is a share of the samples: give a number from 0 to 1 (got {config.single_colour})"),
              (config.symmetric_labels in SYMMETRIC_LABELS,
               f"unknown --symmetric-labels {config.symmetric_labels!r}; use {' or '.join(SYMMETRIC_LABELS)}")]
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
        log.warning("--workers %d: this machine has %d CPUs; using %d (--force-workers to insist)",
                    config.workers, cpus, cpus)
        config = RenderConfig(**{**asdict(config), "workers": cpus})
    return config


def run_render_job(config: RenderConfig, progress_bar: bool = True) -> dict[str, sh.Manifest]:
    """Render every category of ``config``; returns {category: its manifest}."""
    config = check_config(config)
    from bindelta.render.backend import backend_library_problem, select_backend

    backend = select_backend(config.backend)
    problem = backend_library_problem(backend)
    if problem:
        raise RenderJobError(problem)
    if backend == "egl" and not config.ray_address:  # a GPU context here first: one line when there is none
        from bindelta.render.offscreen import OffscreenRenderer

        with OffscreenRenderer(8, 8, backend=backend):
            pass
    try:
        return _render_planned(config, progress_bar)
    finally:
        CHECKED.clear()  # the models resolve_models kept, also when a later category's planning failed


def _render_planned(config: RenderConfig, progress_bar: bool) -> dict[str, sh.Manifest]:
    """run_render_job's work once the backend is checked: plan each category, render, write."""
    from contextlib import ExitStack

    with ExitStack() as stack:
        # worker processes start first: they import pyrender while this process plans
        pool = None
        if not config.ray_address and config.workers > 1 and len(config.categories) * math.ceil(
                config.n / config.shard_size) > 1:
            pool = stack.enter_context(workers.ProcessPool(config.workers, config.backend))
        plans, writers = {}, {}
        for c in config.categories:
            manifest, tasks = plan_category(config, c)
            writers[c] = stack.enter_context(sh.ShardWriter(Path(config.out) / c, manifest, "bindelta render"))
            plans[c] = (manifest, tasks)
        total = sum(t.count for _, tasks in plans.values() for t in tasks)
        already = sum(m.count for m, _ in plans.values())
        from tqdm import tqdm

        bar = tqdm(total=total, unit="img", disable=not progress_bar, dynamic_ncols=True, file=sys.stderr,
                   mininterval=0.5 if sys.stderr.isatty() else 10.0,
                   desc=f"render {','.join(config.categories) if len(config.categories) < 4 else 'all'}")
        if already and total:
            bar.write(f"resuming: {already} samples already rendered, {total} to go", file=sys.stderr)
        t0 = time.perf_counter()
        all_tasks = [t for _, tasks in plans.values() for t in tasks]
        if not config.ray_address and 0 < len(all_tasks) < config.workers:
            # a shard is one process's work: fewer shards than workers leave workers idle
            k = len(all_tasks)
            bar.write(f"--workers {config.workers}: {k} shard{'s' * (k > 1)} to render, so {k} "
                      f"process{'es' * (k > 1)} will work; a smaller --shard-size (now {config.shard_size}) "
                      "gives every worker shards of its own", file=sys.stderr)

        def finish(result, category):
            writers[category].add_shard(result["shard"], result["data"], result["members"], result["count"])

        try:
            if config.ray_address and all_tasks:
                workers.run_ray(config.ray_address, all_tasks, finish, bar)
            elif pool is None or len(all_tasks) <= 1:
                workers.run_here(all_tasks, finish, bar)
            else:
                workers.run_processes(all_tasks, pool, finish, bar)
        finally:
            bar.close()
            elapsed = time.perf_counter() - t0
            for manifest, tasks in plans.values():  # the writers list every shard that reached the disk on close
                manifest.last_run = {"planned": sum(t.count for t in tasks), "seconds": round(elapsed, 2)}
    return {c: m for c, (m, _) in plans.items()}


