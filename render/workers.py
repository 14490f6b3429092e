"""Where a job's shards are rendered: this process, a pool of local processes, or Ray.

:func:`render_shard` renders one :class:`bindelta.render.job.ShardTask` in the process it
runs in (keeping that process's :class:`bindelta.render.engine.SampleRenderer`, one GL
context, between shards of the same recipe) and returns the shard's tar bytes; the
executors send tasks to it and hand each result to ``finish(result, category)`` in the
driver, the only writer of the output folder:

- :func:`run_here`: this process (``--workers 1``);
- :func:`run_processes`: the spawned processes of a :class:`ProcessPool` (started before
  the job is planned, so that they import pyrender meanwhile), each with
  ``cores // workers`` llvmpipe threads, each ending when the driver ends
  (:func:`die_with_parent`);
- :func:`run_ray`: Ray tasks on a cluster (``--ray ADDRESS``, or ``local``).

Progress: every worker puts its count of finished samples on one queue every 8 samples;
the driver moves them to its bar. Nothing here imports torch.
"""
from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bindelta import shards as sh
from bindelta.errors import BindeltaError
from bindelta.render.recipe import TruncationKDE, ViewpointKDE, draw_sample

if TYPE_CHECKING:
    from bindelta.assets.lookup import ModelRef
    from bindelta.render.job import Recipe, ShardTask

RAY_CONNECT_TIMEOUT_S = 15.0


class ExecutorError(BindeltaError):
    """The chosen executor cannot run (one line: what is wrong and what to do)."""


_WORKER: dict = {}


def die_with_parent(parent: int) -> None:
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


def _worker_init(progress_queue=None, threads: int | None = None, parent: int | None = None,
                 backend: str | None = None):
    """Process initializer: llvmpipe threads per process, the progress channel, the rule
    that a worker never outlives the job that started it, and pyrender imported.

    ``threads``: llvmpipe's rasteriser threads in this worker (``LP_NUM_THREADS``, read when
    Mesa makes its first context), unless the user set ``LP_NUM_THREADS`` themselves.
    The job gives cores // workers: llvmpipe's own default is one thread per core in
    every process, so two workers on two cores ran four threads on two cores.

    ``backend``: import pyrender for it now (about 1.5 s here), while the driver still
    plans the job (:class:`ProcessPool`); a failure is left for the first shard to say."""
    if threads and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(threads)
    if parent is not None:
        die_with_parent(parent)
    _WORKER["queue"] = progress_queue
    from bindelta.render import backend as gl_backend

    gl_backend.TORCH_MAY_FOLLOW = False  # a render worker never imports torch (module docstring)
    try:
        gl_backend.import_pyrender(backend)
    except Exception:  # noqa: BLE001 - the shard's own import says it, in one line
        pass


def _started() -> None:
    """A no-op task: submitting one per worker makes the pool spawn them all at once."""


class ProcessPool:
    """``workers`` spawned render processes, started as soon as it is made (a context manager).

    Each imports pyrender in its initializer (:func:`_worker_init`) while the driver still
    checks the models and plans the job (render/job.py makes the pool before planning), and
    then renders the shards :func:`run_processes` sends it; each has ``cores // workers``
    llvmpipe threads and ends when the driver ends (:func:`die_with_parent`)."""

    def __init__(self, workers: int, backend: str | None = None):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no GL state inherited
        self.workers = workers
        self.queue = ctx.Queue()  # handed to the workers as they start (no Manager process that could outlive us)
        threads = max(1, (os.cpu_count() or 1) // workers)
        self.executor = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                            initargs=(self.queue, threads, os.getpid(), backend))
        for _ in range(workers):  # the executor spawns a process per submit while none is idle
            self.executor.submit(_started)

    def __enter__(self) -> ProcessPool:
        return self

    def __exit__(self, *exc) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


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
    from bindelta.assets.lookup import CHECKED, take_checked
    from bindelta.render import model_cache
    from bindelta.render.backgrounds import PhotoBackgrounds
    from bindelta.render.engine import RenderModel, SampleRenderer

    if _WORKER.get("key") != recipe.renderer_key:
        if _WORKER.get("renderer") is not None:
            _WORKER["renderer"].close()
        symmetry = dict(recipe.label_symmetry)

        def load(m: ModelRef) -> RenderModel:
            # the model checked in this process, else its arrays kept by an earlier job
            # (render/model_cache.py), else the file parsed
            double_sided = not in_library(m.path)
            key = model_cache.model_key(m.path, m.frame, double_sided)
            order = symmetry.get(m.model_id, 1)
            if (m.path, m.frame) not in CHECKED and (cached := model_cache.recall(key)) is not None:
                return RenderModel(m.model_id, None, cached["vertices"], double_sided=double_sided, cached=cached,
                                   symmetry=order)
            lm = take_checked(m.path, m.frame)
            verts = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
            return RenderModel(m.model_id, lm.scene, verts, double_sided=double_sided, cache_key=key, symmetry=order)

        models = LoadedOnUse(recipe.models, load)
        photos = PhotoBackgrounds([Path(p) for p in recipe.photos]) if recipe.photos else None
        _WORKER["renderer"] = SampleRenderer(models, size=recipe.size, supersample=recipe.supersample,
                                             photos=photos, image_format=recipe.image_format,
                                             jpeg_quality=recipe.jpeg_quality, save_masks=recipe.save_masks,
                                             backend=recipe.backend, materials=recipe.materials,
                                             single_colour=recipe.single_colour_share)
        _WORKER["key"] = recipe.renderer_key
    return _WORKER["renderer"]


def render_shard(task: ShardTask) -> dict:
    """Render one shard; returns {'shard', 'data' (tar bytes), 'members', 'count'}.

    Every 8 samples, and at the end, the count finished goes on this process's progress
    queue (:func:`_worker_init`, or :func:`run_here`'s bar) when it has one.
    """
    recipe = task.recipe
    renderer = _renderer_for(recipe)
    queue = _WORKER.get("queue")
    report = queue.put if queue is not None else None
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



class _BarQueue:
    """The progress queue of a job rendered in this process: counts go straight to the bar."""

    def __init__(self, bar):
        self.put = bar.update


def run_here(tasks: list[ShardTask], finish, bar) -> None:
    """Render ``tasks`` in this process, one after another (its renderer freed at the end)."""
    _WORKER["queue"] = _BarQueue(bar)
    try:
        for task in tasks:
            finish(render_shard(task), task.recipe.category)
    finally:
        _WORKER.pop("queue", None)
        close_renderer()


def run_processes(tasks: list[ShardTask], pool: ProcessPool, finish, bar) -> None:
    """Render ``tasks`` on the processes of ``pool`` (one GL context each); results reach
    ``finish`` in this process."""
    import queue as queue_mod

    q = pool.queue
    futures = {pool.executor.submit(render_shard, t): t.recipe.category for t in tasks}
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
    """An ExecutorError within RAY_CONNECT_TIMEOUT_S when nothing listens at ``address``
    (ray.init itself waits for minutes)."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise ExecutorError(f"--ray {address}: give HOST:PORT, ray://HOST:PORT, auto or local")
    try:
        socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise ExecutorError(f"--ray {address}: no Ray cluster answers there within {RAY_CONNECT_TIMEOUT_S:.0f} s "
                             f"({exc.strerror or type(exc).__name__}); start one with `ray start --head`, or use "
                             f"--ray local") from None


def run_ray(address: str, tasks: list[ShardTask], finish, bar) -> None:
    """Render ``tasks`` as Ray tasks (one CPU each) on the cluster at ``address`` (``local``
    starts one in this process, ``auto`` finds a running one); results reach ``finish`` here."""
    try:
        import ray
    except ImportError:
        raise ExecutorError("--ray needs Ray: pip install 'bindelta[ray]'") from None
    started = False
    if not ray.is_initialized():
        address = None if address == "local" else address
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
