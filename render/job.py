"""A rendering job: models -> shards of samples, resumable, on local processes or Ray.

``run_render_job(config)`` renders ``config.n`` samples per category into
``config.out/{category}/`` (see :mod:`bindelta.render.shards`). Sample i depends
only on (seed, category, i): the same command gives the same bytes, shards can be
rendered in any order or place, and a killed job started again renders only the
shards its manifest does not list as complete (a larger ``n`` extends the set).

Work is split by shard: ``workers`` local processes (spawned, one GL context each)
or the tasks of a Ray cluster (``ray_address``), each returning the shard's bytes to
this process, the only writer of ``out``. Nothing here imports torch.
"""
from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from bindelta import CATEGORIES, __version__
from bindelta.render import shards as sh
from bindelta.render.recipe import VIEWPOINT_MODES, TruncationKDE, ViewpointKDE, draw_sample

SHAPENET_SYNSETS = {
    "aeroplane": "02691156", "bicycle": "02834778", "boat": "04530566", "bottle": "02876657",
    "bus": "02924116", "car": "02958343", "chair": "03001627", "diningtable": "04379243",
    "motorbike": "03790512", "sofa": "04256520", "train": "04468005", "tvmonitor": "03211117",
}


class RenderJobError(RuntimeError):
    """The job cannot run as asked (one line: what is wrong and what to do)."""


@dataclass
class RenderConfig:
    """What to render. ``models`` None means the bundled procedural library."""

    categories: list[str]
    n: int
    out: Path
    models: str | None = None
    frame: str | None = None
    backgrounds: str | None = None
    size: int = 224
    seed: int = 0
    workers: int = 1
    ray_address: str | None = None
    shard_size: int = 1000
    save_masks: bool = False
    viewpoints: str = "prior"
    pascal3d: str | None = None
    image_format: str = "jpg"
    jpeg_quality: int = 90
    supersample: int = 1
    backend: str | None = None
    library: str | None = None


@dataclass
class ModelRef:
    """A model to render: id, the file (or ``file.mat#k``), its frame, split, and to_object."""

    model_id: str
    path: str
    frame: str | None
    split: str
    to_object: list = field(default_factory=list)
    faces: int = 0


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


def _has_category_entry(root: Path, category: str) -> bool:
    return any(c.exists() for c in (root / category, root / SHAPENET_SYNSETS[category], root / f"{category}.mat"))


def category_model_files(root: Path, category: str) -> Path:
    """Where a user's models of ``category`` are under ``root`` for ``--category all``:
    ROOT/{category}/, ROOT/{shapenet synset}/, ROOT/{category}.mat or ROOT/{category}/."""
    for cand in (root / category, root / SHAPENET_SYNSETS[category], root / f"{category}.mat"):
        if cand.exists():
            return cand
    raise RenderJobError(
        f"--models {root}: no models for {category} (looked for {category}/, {SHAPENET_SYNSETS[category]}/ "
        f"and {category}.mat)")


def resolve_models(config: RenderConfig, category: str, warn) -> list[ModelRef]:
    """The category's usable models (refs for the manifest and the render tasks).

    Every file is loaded once here to check it: unusable files are skipped with one
    warning each; no usable model is an error.
    """
    from bindelta.assets.loaders import AssetError, list_models, load_model

    refs: list[ModelRef] = []
    if config.models is None:
        from bindelta.assets.library import ensure_library, library_models

        lib = ensure_library(config.library)
        entries = [(str(e.path), e.id, e.split, "pascal3d") for e in library_models(lib, category=category)]
    else:
        root = Path(config.models).expanduser()
        if not root.exists():
            raise RenderJobError(f"--models {root}: no such file or folder")
        # a folder of categories (Pascal3D+ CAD/, a ShapeNetCore root, {category}/ folders)
        # gives each category its own part; otherwise a single category takes the whole path
        if root.is_dir() and (len(config.categories) > 1 or _has_category_entry(root, category)):
            where = category_model_files(root, category)
        else:
            where = root
        try:
            files = list_models(where)
        except AssetError as exc:
            raise RenderJobError(str(exc)) from None
        from bindelta.assets.library import split_of

        entries = []
        seen: dict[str, int] = {}
        for i, ref in enumerate(files):
            mid = _model_id(ref, root)
            seen[mid] = seen.get(mid, 0) + 1
            if seen[mid] > 1:
                mid = f"{mid}_{seen[mid]}"
            entries.append((ref, mid, split_of(i), config.frame))
    for ref, mid, split, frame in entries:
        try:
            lm = load_model(ref, frame=frame)
        except AssetError as exc:
            warn(f"skipped model: {exc}")
            continue
        for w in lm.warnings:
            warn(w)
        refs.append(ModelRef(mid, ref, lm.frame, split, np.round(lm.to_object, 12).tolist(), lm.faces))
    if not refs:
        raise RenderJobError(f"no usable {category} model (every file was skipped; see the warnings above)")
    return refs


# --------------------------------------------------------------------------- #
# the worker side
# --------------------------------------------------------------------------- #
_WORKER: dict = {}


def _worker_init(progress_queue=None, threads: int | None = None):
    """Process initializer: llvmpipe threads per process, and the progress channel."""
    if threads:
        os.environ["LP_NUM_THREADS"] = str(threads)
    _WORKER["queue"] = progress_queue


def _renderer_for(task: dict):
    """This process's SampleRenderer for the task's models (kept between shards)."""
    from bindelta.assets.loaders import load_model
    from bindelta.render.backgrounds import PhotoBackgrounds
    from bindelta.render.engine import RenderModel, SampleRenderer

    key = (task["category"], tuple(m["path"] for m in task["models"]), task["size"], task["supersample"],
           task["image_format"], task["save_masks"], tuple(task["photos"] or ()), task["backend"])
    if _WORKER.get("key") != key:
        if _WORKER.get("renderer") is not None:
            _WORKER["renderer"].close()
        models = []
        for m in task["models"]:
            lm = load_model(m["path"], frame=m["frame"])
            verts = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
            models.append(RenderModel(m["model_id"], lm.scene, verts))
        photos = PhotoBackgrounds([Path(p) for p in task["photos"]]) if task["photos"] else None
        _WORKER["renderer"] = SampleRenderer(models, size=task["size"], supersample=task["supersample"],
                                             photos=photos, image_format=task["image_format"],
                                             jpeg_quality=task["jpeg_quality"], save_masks=task["save_masks"],
                                             backend=task["backend"])
        _WORKER["key"] = key
    return _WORKER["renderer"]


def render_shard(task: dict, progress=None) -> dict:
    """Render one shard; returns {'shard', 'data' (tar bytes), 'members', 'count'}.

    ``progress``: callable(n) told every few samples how many were finished.
    """
    renderer = _renderer_for(task)
    queue = _WORKER.get("queue")
    report = progress or ((lambda n: queue.put(n)) if queue is not None else None)
    samples, pending = [], 0
    vkde = ViewpointKDE(**task["viewpoint_kde"]) if task["viewpoint_kde"] else None
    tkde = TruncationKDE(**task["truncation_kde"]) if task["truncation_kde"] else None
    for i in range(task["first"], task["first"] + task["count"]):
        spec = draw_sample(task["seed"], task["category"], i, len(task["models"]), task["viewpoints"], vkde, tkde,
                           have_photos=bool(task["photos"]))
        key = sh.sample_key(task["category"], i)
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
    return {"shard": task["shard"], "data": data, "members": members, "count": len(samples)}


def _ray_render_shard(task):  # module-level so Ray can pickle it by reference
    return render_shard(task)


# --------------------------------------------------------------------------- #
# the driver side
# --------------------------------------------------------------------------- #
def _photos(config: RenderConfig) -> list[str]:
    if not config.backgrounds:
        return []
    from bindelta.render.backgrounds import BackgroundError, list_photos

    try:
        return [str(p) for p in list_photos(config.backgrounds)]
    except BackgroundError as exc:
        raise RenderJobError(str(exc)) from None


def _kdes(config: RenderConfig, category: str):
    if config.viewpoints != "kde" and not config.pascal3d:
        return None, None
    if not config.pascal3d:
        raise RenderJobError("--viewpoints kde needs --pascal3d ROOT (a Pascal3D+ release 1.1 folder)")
    from bindelta.render.pascal3d_fit import Pascal3DFitError, fit_kdes

    try:
        vkde, tkde = fit_kdes(config.pascal3d, category)
    except Pascal3DFitError as exc:
        raise RenderJobError(str(exc)) from None
    return (vkde if config.viewpoints == "kde" else None), tkde


def _generation_config(config: RenderConfig, category: str, refs: list[ModelRef], photos: list[str],
                       vkde, tkde) -> dict:
    """Everything that decides the bytes of a sample (compared on resume)."""
    return {
        "format_version": sh.FORMAT_VERSION, "category": category, "seed": config.seed, "size": config.size,
        "viewpoints": config.viewpoints, "image_format": config.image_format, "jpeg_quality": config.jpeg_quality,
        "supersample": config.supersample, "save_masks": config.save_masks, "shard_size": config.shard_size,
        "models": [m.model_id for m in refs],
        "backgrounds": {"folder": config.backgrounds, "photos": len(photos),
                        "names_sha256": hashlib.sha256("\n".join(photos).encode()).hexdigest()[:16]} if photos else None,
        "viewpoint_kde": vkde.to_json() if vkde else None,
        "truncation_kde": tkde.to_json() if tkde else None,
    }


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"bindelta": __version__, "python": sys.version.split()[0]}
    for dist in ("pyrender2", "PyOpenGL", "trimesh", "numpy", "pillow"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            pass
    return out


def plan_category(config: RenderConfig, category: str, warn) -> tuple[dict, list[dict]]:
    """The category's manifest (existing or new) and the shard tasks still to render."""
    if config.n <= 0:
        raise RenderJobError(f"--n must be positive (got {config.n})")
    folder = Path(config.out) / category
    refs = resolve_models(config, category, warn)
    photos = _photos(config)
    vkde, tkde = _kdes(config, category)
    gen = _generation_config(config, category, refs, photos, vkde, tkde)
    try:
        manifest = sh.read_manifest(folder)
    except RuntimeError as exc:
        raise RenderJobError(str(exc)) from None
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
        "seed": config.seed, "versions": _versions(),
        "models": {m.model_id: {"path": str(Path(m.path.split("#")[0]).resolve()) + ("#" + m.path.split("#")[1] if "#" in m.path else ""),
                                "to_object": m.to_object, "split": m.split, "frame": m.frame, "faces": m.faces}
                   for m in refs},
        "model_order": [m.model_id for m in refs],
        "labels": "per-sample {key}.json: Pascal3D+ azimuth/elevation/theta (degrees), rotation R "
                  "(object to camera, CONVENTIONS.md), K/R_cv/t_cv (OpenCV, saved-image pixels)",
    })
    done = {s["shard"]: s for s in manifest["shards"]}
    tasks = []
    S = config.shard_size
    model_dicts = [{"model_id": m.model_id, "path": m.path, "frame": m.frame} for m in refs]
    for k in range(math.ceil(config.n / S)):
        first = k * S
        count = min(S, config.n - first)
        have = done.get(k)
        if have and have["count"] >= count and (folder / have["file"]).is_file() \
                and (folder / have["file"]).stat().st_size == have["bytes"]:
            continue
        tasks.append({
            "category": category, "shard": k, "first": first, "count": max(count, have["count"] if have else 0),
            "seed": config.seed, "size": config.size, "supersample": config.supersample,
            "image_format": config.image_format, "jpeg_quality": config.jpeg_quality, "save_masks": config.save_masks,
            "viewpoints": config.viewpoints, "models": model_dicts, "photos": photos, "backend": config.backend,
            "viewpoint_kde": {"data": vkde.data, "bandwidth": vkde.bandwidth} if vkde else None,
            "truncation_kde": {"data": tkde.data, "bandwidth": tkde.bandwidth} if tkde else None,
        })
    return manifest, tasks


MANIFEST_EVERY_S = 10.0  # a killed job re-renders at most this much work that its manifest missed


def _record_shard(folder: Path, manifest: dict, result: dict, last_write: dict) -> None:
    """Write a finished shard (atomically) and list it in the manifest.

    The manifest (which holds every shard's member index) is rewritten after the first
    shard and then at most every MANIFEST_EVERY_S seconds, not after every shard, so a
    large job does not rewrite a growing file thousands of times; run_render_job writes
    it once more at the end.
    """
    name = sh.shard_name(result["shard"])
    sh.write_atomic(folder / name, result["data"])
    shards = [s for s in manifest["shards"] if s["shard"] != result["shard"]]
    shards.append({"shard": result["shard"], "file": name, "count": result["count"], "bytes": len(result["data"]),
                   "first": result["shard"] * manifest["generation"]["shard_size"], "members": result["members"]})
    manifest["shards"] = sorted(shards, key=lambda s: s["shard"])
    manifest["n"] = sum(s["count"] for s in manifest["shards"])
    now = time.monotonic()
    if now - last_write.get(str(folder), -1e9) >= MANIFEST_EVERY_S:
        sh.write_manifest(folder, manifest)
        last_write[str(folder)] = now


def run_render_job(config: RenderConfig, progress_bar: bool = True, warn=None) -> dict:
    """Render every category of ``config``; returns {category: manifest}."""
    warn = warn or (lambda msg: print(f"warning: {msg}", file=sys.stderr))
    for c in config.categories:
        if c not in CATEGORIES:
            raise RenderJobError(f"unknown category {c!r}; valid: {', '.join(CATEGORIES)} or all")
    if config.viewpoints not in VIEWPOINT_MODES:
        raise RenderJobError(f"unknown --viewpoints {config.viewpoints!r}; use one of {', '.join(VIEWPOINT_MODES)}")
    if config.image_format not in ("jpg", "png"):
        raise RenderJobError(f"unknown image format {config.image_format!r}; use jpg or png")
    if config.size < 8 or config.shard_size < 1 or config.workers < 1 or config.supersample < 1:
        raise RenderJobError("--size must be >= 8 and --shard-size, --workers, --supersample >= 1")
    from bindelta.render.backend import RenderBackendError, backend_library_problem, select_backend

    try:
        problem = backend_library_problem(select_backend(config.backend))
    except RenderBackendError as exc:
        raise RenderJobError(str(exc)) from None
    if problem:
        raise RenderJobError(problem)

    plans = {}
    for c in config.categories:
        folder = Path(config.out) / c
        folder.mkdir(parents=True, exist_ok=True)
        for stale in folder.glob("*.tmp"):
            stale.unlink()
        plans[c] = plan_category(config, c, warn)
    total = sum(t["count"] for _, tasks in plans.values() for t in tasks)
    already = sum(m.get("n", 0) for m, _ in plans.values())
    from tqdm import tqdm

    bar = tqdm(total=total, unit="img", disable=not progress_bar, dynamic_ncols=True, file=sys.stderr,
               desc=f"render {','.join(config.categories) if len(config.categories) < 4 else 'all'}")
    if already and total:
        bar.write(f"resuming: {already} samples already rendered, {total} to go", file=sys.stderr)
    t0 = time.perf_counter()
    all_tasks = [t for _, tasks in plans.values() for t in tasks]
    folder_of = {c: Path(config.out) / c for c in config.categories}

    last_write: dict = {}

    def finish(result, category):
        _record_shard(folder_of[category], plans[category][0], result, last_write)

    try:
        if config.ray_address and all_tasks:
            _run_ray(config, all_tasks, finish, bar)
        elif config.workers == 1 or len(all_tasks) <= 1:
            for task in all_tasks:
                finish(render_shard(task, progress=bar.update), task["category"])
        else:
            _run_processes(config, all_tasks, finish, bar)
    finally:
        bar.close()
        # also on an error or Ctrl-C: list every shard that reached the disk
        elapsed = time.perf_counter() - t0
        for c, (manifest, tasks) in plans.items():
            manifest["last_run"] = {"planned": sum(t["count"] for t in tasks), "seconds": round(elapsed, 2)}
            sh.write_manifest(folder_of[c], manifest)
    return {c: m for c, (m, _) in plans.items()}


def _run_processes(config: RenderConfig, tasks: list[dict], finish, bar) -> None:
    import multiprocessing as mp
    import queue as queue_mod
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no GL state inherited
    q = ctx.Manager().Queue()
    threads = max(1, (os.cpu_count() or 1) // config.workers)
    with ProcessPoolExecutor(max_workers=config.workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(q, threads)) as pool:
        futures = {pool.submit(render_shard, t): t["category"] for t in tasks}
        pending = set(futures)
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
        try:
            while True:
                bar.update(q.get_nowait())
        except queue_mod.Empty:
            pass


def _run_ray(config: RenderConfig, tasks: list[dict], finish, bar) -> None:
    try:
        import ray
    except ImportError:
        raise RenderJobError("--ray needs Ray: pip install 'bindelta[ray]'") from None
    started = False
    if not ray.is_initialized():
        address = None if config.ray_address == "local" else config.ray_address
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
                finish(result, refs[r]["category"])
                bar.update(result["count"])
    finally:
        if started:
            ray.shutdown()
