"""Rendering throughput of `bindelta render` against a plain pyrender loop, in the same run.

    .venv/bin/python benchmarks/render_throughput.py [--n 2000] [--size 224]

    # the same on the lowest PyOpenGL the project allows (pyproject: PyOpenGL>=3.1.9),
    # installed beside the venv's, not into it:
    .venv/bin/pip install --no-deps --target /tmp/pyopengl-3.1.10 PyOpenGL==3.1.10
    PYTHONPATH=/tmp/pyopengl-3.1.10 .venv/bin/python benchmarks/render_throughput.py --n 400

    (--n 400 there: on PyOpenGL 3.1 the plain loop recompiles every shader each frame and
    keeps them all, and was killed for memory at 2000 frames.)

Every timing is a fresh process, measured from outside (start-up included), on the
bundled car models (100) at ``--size``:

* **plain loop** (the baseline: what a user writes first): pyrender's OffscreenRenderer
  on OSMesa, one Scene per model with one directional light, ``n / 100`` views of each
  model one after the other, each written as PNG;
* **plain loop with bindelta's OSMesa fixes** (render/backend.py; not a target: on
  PyOpenGL 3.1 it shows what pyrender's per-frame shader recompiling costs the plain loop);
* **plain loop at bindelta's views**: the same loop rendering bindelta's own samples
  (its crop cameras, 0-6 point lights, ambient) without compositing, labels or shards:
  it says how much of the gap is the content (a crop shades most of the image, with
  three lights on average) and how much bindelta's own work;
* **bindelta render** with 1 worker and with 2 workers (``run_render_job``: render,
  truncation crop, background composite, JPEG, labels, shard write), as every job after a
  category's first: its models checked and converted before, in bindelta's model caches
  (assets/check_cache.py, render/model_cache.py; a folder of this run, never the user's);
* **bindelta render, 1 worker, first job**: the same job run first, on the empty caches
  (every model parsed to check it and to draw it, and kept), once.

The plain loops and the two later jobs run ``--repeat`` times (default 3) in turn, and
each figure is the median (this machine's speed varies by 20% from run to run).

Then, in one process after a warm-up shard: milliseconds per image by stage (the
target: stages outside GL <= 25% of GL), for llvmpipe at 1 and at 2 threads
(``LP_NUM_THREADS``), with the CPU time of all its threads (so how many cores one
worker keeps busy, and the most two workers can then gain on two cores), the share of
pixels on the object and the shader programs compiled after the first frames
(target 0); and the start-up of
``bindelta render --n 1`` with the caches filled and with ``BINDELTA_CACHE=off`` (and
whether it imported torch).

Targets (issue 28, this 2-core machine): 1 worker >= 1.0x the plain loop; 2 workers >=
1.6x 1 worker. Writes benchmarks/results/render_throughput.{json,md}, one entry per
PyOpenGL version (a run replaces its own version's entry and keeps the others).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import commit, machine  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"

PLAIN = textwrap.dedent('''
    import os, sys, time, json
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    if os.environ.get("FIXED") == "1":  # the same loop with bindelta's OSMesa fixes (render/backend.py)
        from bindelta.render.backend import import_pyrender
        import_pyrender()
    import numpy as np, trimesh, pyrender
    from PIL import Image
    from bindelta.assets.library import ensure_library, library_models
    from bindelta.geometry import camera_pose
    n, size, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    models = library_models(ensure_library(), category="car")
    scenes = []
    for m in models:
        s = pyrender.Scene(ambient_light=[0.3, 0.3, 0.3])
        s.add(pyrender.Mesh.from_trimesh(list(trimesh.load(m.path, force="scene").geometry.values())))
        s.add(pyrender.DirectionalLight(intensity=3.0), pose=camera_pose(30, 40, 0, 5))
        scenes.append((s, s.add(pyrender.PerspectiveCamera(yfov=0.5))))
    r = pyrender.OffscreenRenderer(size, size)
    rng = np.random.default_rng(0)
    per_model = -(-n // len(scenes))
    cover = 0.0
    for i in range(n):
        scene, cam = scenes[i // per_model]
        scene.set_pose(cam, camera_pose(rng.uniform(0, 360), rng.uniform(0, 30), 0, 2.5))
        color, depth = r.render(scene)
        cover += (depth > 0).mean() / n
        Image.fromarray(color).save(os.path.join(out, f"{i:06d}.png"))
    print(json.dumps({"cover": cover, "lights": 1}))
''')

# the plain loop, given bindelta's samples: the same crop camera and lights as render/engine.py
# (crop_camera, point_light_pose), rendered by pyrender's own renderer; no composite, labels or shards
PLAIN_AT_OUR_VIEWS = textwrap.dedent('''
    import os, sys, json
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    import numpy as np, trimesh, pyrender
    import pyrender.renderer as pr
    from PIL import Image
    from bindelta.assets.library import ensure_library, library_models
    from bindelta.assets.loaders import load_model
    from bindelta.geometry import camera_pose
    from bindelta.render.engine import MAX_POINT_LIGHTS, crop_camera, point_light_pose
    from bindelta.render.recipe import draw_sample
    pr.MAX_N_LIGHTS = MAX_POINT_LIGHTS
    n, size, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    models = library_models(ensure_library(), category="car")
    r = pyrender.OffscreenRenderer(size, size)
    per_model = -(-n // len(models))
    cover, lights, i = 0.0, 0, 0
    for k, m in enumerate(models):
        lm = load_model(m.path)
        verts = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
        scene = pyrender.Scene(bg_color=np.zeros(4))
        scene.add(pyrender.Mesh.from_trimesh(list(lm.scene.geometry.values())))
        for j in range(per_model):
            if i == n:
                break
            s = draw_sample(0, "car", k + len(models) * j, len(models))
            a, e, t, d = s.azimuth, s.elevation, s.theta, s.distance
            c = crop_camera(verts, a, e, t, d, s.truncation, size)
            cam = pyrender.IntrinsicsCamera(fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, znear=max(d - 0.6, 0.02), zfar=d + 0.6)
            nodes = [scene.add(cam, pose=camera_pose(a, e, t, d))]
            scene.ambient_light = np.full(3, s.lights.ambient)
            for p in s.lights.points:
                pose, intensity = point_light_pose(p)
                nodes.append(scene.add(pyrender.PointLight(color=np.ones(3), intensity=intensity), pose=pose))
            color, depth = r.render(scene)
            for node in nodes:
                scene.remove_node(node)
            cover += (depth > 0).mean() / n
            lights += len(s.lights.points)
            Image.fromarray(color).save(os.path.join(out, f"{i:06d}.png"))
            i += 1
    print(json.dumps({"cover": cover, "lights": lights / n}))
''')

OURS = textwrap.dedent('''
    import json, sys
    from pathlib import Path
    from bindelta.render.job import RenderConfig, run_render_job
    n, size, out, workers = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
    if __name__ == "__main__":
        run_render_job(RenderConfig(categories=["car"], n=n, out=Path(out), size=size, workers=workers,
                                    shard_size=max(1, n // (8 * workers))), progress_bar=False)
        print(json.dumps({}))
''')

STAGES = textwrap.dedent('''
    import json, sys
    from bindelta.render.job import RenderConfig, plan_category
    try:  # the executors' module since issue 27; render/job.py before (--label runs of older commits)
        from bindelta.render.workers import render_shard, _WORKER
    except ImportError:
        from bindelta.render.job import render_shard, _WORKER
    n, size, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    config = RenderConfig(categories=["car"], n=2 * n, out=out, size=size, shard_size=n)
    try:
        manifest, tasks = plan_category(config, "car")
    except TypeError:  # before issue 27: a warn callback
        manifest, tasks = plan_category(config, "car", print)
    render_shard(tasks[0])  # warm-up: every model loaded and uploaded, every shader compiled
    renderer = _WORKER["renderer"]
    compiles = lambda: getattr(renderer.renderer, "shader_compiles", None)  # (None: code before the count)
    compiled = compiles()
    renderer.timings.clear()
    cover = []
    inner = renderer.renderer.render_intrinsics
    def counting(*args, **kwargs):
        color, depth = inner(*args, **kwargs)
        cover.append(float((depth > 0).mean()))
        return color, depth
    renderer.renderer.render_intrinsics = counting
    import resource, time
    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    render_shard(tasks[1])
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime  # every thread: llvmpipe's too
    t = dict(renderer.timings)
    k = t.pop("samples")
    t.pop("model first use", None)
    print(json.dumps({"ms": {name: 1000 * v / k for name, v in t.items()}, "wall_ms": 1000 * wall / k,
                      "cpu_ms": 1000 * cpu / k,
                      "cover": sum(cover) / len(cover),
                      "compiles_after_warmup": None if compiled is None else compiles() - compiled}))
''')

STARTUP = textwrap.dedent('''
    import sys
    from bindelta.cli import main
    sys.argv = ["bindelta", "render", "--category", "car", "--n", "1", "--out", sys.argv[1]]
    try:
        main()
    except SystemExit as exc:
        if exc.code:
            raise
    print("torch imported" if "torch" in sys.modules else "torch not imported", file=sys.stderr)
    print("{}")
''')


def timed(code: str, *args, env: dict | None = None) -> tuple[float, dict, str]:
    """(wall seconds of a fresh ``python -c code args``, its last stdout line as JSON, stderr)."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                         env=dict(os.environ, **(env or {})))
    wall = time.perf_counter() - t0
    if out.returncode:
        sys.exit(f"benchmark step failed (exit status {out.returncode}; -9 is a kill, e.g. for memory):\n"
                 f"{out.stderr[-2000:]}")
    lines = out.stdout.strip().splitlines()
    return wall, (json.loads(lines[-1]) if lines else {}), out.stderr


def measure(n: int, size: int, stage_n: int, repeat: int) -> dict:
    """Every figure of the module docstring; the timed runs ``repeat`` times, in turn, each the median."""
    from statistics import median

    with tempfile.TemporaryDirectory() as tmp:
        for d in ("plain", "fixed", "views"):
            os.makedirs(f"{tmp}/{d}")
        # bindelta's model caches (assets/check_cache.py, render/model_cache.py) in a folder of
        # this run: the first job finds it empty (every model parsed, and kept), later jobs full
        cache = {"BINDELTA_CACHE": f"{tmp}/cache"}
        first_s = timed(OURS, n, size, f"{tmp}/first", 1, env=cache)[0]
        runs = {"plain": [], "fixed": [], "views": [], "one": [], "two": []}
        for r in range(repeat):
            wall, plain, _ = timed(PLAIN, n, size, f"{tmp}/plain")
            runs["plain"].append(wall)
            runs["fixed"].append(timed(PLAIN, n, size, f"{tmp}/fixed", env={"FIXED": "1"})[0])
            wall, views, _ = timed(PLAIN_AT_OUR_VIEWS, n, size, f"{tmp}/views")
            runs["views"].append(wall)
            runs["one"].append(timed(OURS, n, size, f"{tmp}/one{r}", 1, env=cache)[0])
            runs["two"].append(timed(OURS, n, size, f"{tmp}/two{r}", 2, env=cache)[0])
        plain_s, fixed_s, views_s, one_s, two_s = (median(runs[k]) for k in ("plain", "fixed", "views", "one", "two"))
        stages = {t: timed(STAGES, stage_n, size, f"{tmp}/stages{t}", env={"LP_NUM_THREADS": str(t), **cache})[1]
                  for t in (1, 2)}
        start_s, _, start_err = timed(STARTUP, f"{tmp}/startup", env=cache)
        cold_start_s = timed(STARTUP, f"{tmp}/startup-cold", env={"BINDELTA_CACHE": "off"})[0]
    rate = {"plain loop": n / plain_s, "plain loop with bindelta's OSMesa fixes": n / fixed_s,
            "plain loop at bindelta's views": n / views_s,
            "bindelta render, 1 worker": n / one_s, "bindelta render, 2 workers": n / two_s,
            "bindelta render, 1 worker, first job (every model parsed)": n / first_s}
    two_threads = stages[2]["ms"]
    gl = two_threads["gl render"]
    # one worker already keeps more than one core busy (llvmpipe's second thread): two workers
    # on two cores can then be at most 2 / (cores busy) times as fast as one
    busy = stages[2]["cpu_ms"] / stages[2]["wall_ms"]
    return {
        "images_per_second": {k: round(v, 1) for k, v in rate.items()},
        "ratios": {
            "1 worker / plain loop (target >= 1.0)": round(rate["bindelta render, 1 worker"] / rate["plain loop"], 2),
            "1 worker, first job / plain loop": round(
                rate["bindelta render, 1 worker, first job (every model parsed)"] / rate["plain loop"], 2),
            "1 worker / plain loop at bindelta's views": round(
                rate["bindelta render, 1 worker"] / rate["plain loop at bindelta's views"], 2),
            "2 workers / 1 worker (target >= 1.6)": round(
                rate["bindelta render, 2 workers"] / rate["bindelta render, 1 worker"], 2),
            "stages outside GL / GL, 2 threads (target <= 0.25)": round((sum(two_threads.values()) - gl) / gl, 2),
        },
        "cores_busy_in_one_worker": {"CPU time / wall, 2 llvmpipe threads": round(busy, 2),
                                     "the most 2 workers / 1 worker can be on 2 cores (2 / that)": round(2 / busy, 2)},
        "share_of_pixels_on_the_object": {"plain loop": round(plain["cover"], 3),
                                          "bindelta's views": round(stages[2]["cover"], 3)},
        "point_lights_per_image": {"plain loop": "1 directional", "bindelta's views": round(views["lights"], 2)},
        "ms_per_image_by_stage": {f"LP_NUM_THREADS={t}": {k: round(v, 2) for k, v in s["ms"].items()}
                                  | {"wall (all stages)": round(s["wall_ms"], 2), "CPU time, every thread": round(
                                      s["cpu_ms"], 2)} for t, s in stages.items()},
        "shader_programs_compiled_after_the_first_shard": max((s["compiles_after_warmup"] for s in stages.values()
                                                               if s["compiles_after_warmup"] is not None), default=None),
        "startup_seconds_render_n_1": round(start_s, 2),
        "startup_seconds_render_n_1_cache_off": round(cold_start_s, 2),
        "startup_imports_torch": "torch imported" in start_err,
        "wall_seconds": {"plain loop": round(plain_s, 1), "plain loop, OSMesa fixes": round(fixed_s, 1),
                         "plain loop at bindelta's views": round(views_s, 1),
                         "1 worker": round(one_s, 1), "2 workers": round(two_s, 1),
                         "1 worker, first job": round(first_s, 1)},
        "wall_seconds_every_repeat": {k: [round(v, 1) for v in vs] for k, vs in runs.items()},
        "repeat": repeat,
    }


def markdown(results: dict) -> str:
    lines = ["# Render throughput (benchmarks/render_throughput.py)", "",
             "Written by `benchmarks/render_throughput.py`; one section per PyOpenGL version. "
             "Each figure is a fresh process timed from outside, start-up included.", ""]
    for version, r in sorted(results["runs"].items()):
        lines += [f"## {version}", "",
                  f"`{r['command']}` at {r['commit']}, {r['machine']}, {r['date']}; "
                  f"{r['n']} images of the bundled cars at {r['size']} px.", "",
                  "| | img/s |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in r["images_per_second"].items()]
        lines += ["", "| ratio | value |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in r["ratios"].items()]
        if "cores_busy_in_one_worker" in r:
            busy = r["cores_busy_in_one_worker"]
            lines += ["", f"One worker keeps {busy['CPU time / wall, 2 llvmpipe threads']} cores busy (CPU time / wall "
                          "of the stage run below, llvmpipe at 2 threads), so 2 workers on 2 cores can be at most "
                          f"{busy['the most 2 workers / 1 worker can be on 2 cores (2 / that)']}x one worker."]
        ours = "bindelta's views"
        share, lights = r["share_of_pixels_on_the_object"], r["point_lights_per_image"][ours]
        lines += ["", f"Share of pixels on the object: plain loop {share['plain loop']}, {ours} {share[ours]} "
                      f"(with {lights} point lights an image on average, against the plain loop's one "
                      "directional light).", "",
                  "ms per image by stage, one process after a warm-up shard:", "",
                  "| stage | " + " | ".join(r["ms_per_image_by_stage"]) + " |",
                  "|---|" + "---|" * len(r["ms_per_image_by_stage"])]
        stages = list(next(iter(r["ms_per_image_by_stage"].values())))
        lines += [f"| {s} | " + " | ".join(str(v[s]) for v in r["ms_per_image_by_stage"].values()) + " |"
                  for s in stages]
        compiled = r["shader_programs_compiled_after_the_first_shard"]
        lines += ["", f"Shader programs compiled after the first shard: "
                      f"{'not counted (code before the count)' if compiled is None else compiled}. "
                      f"`bindelta render --category car --n 1`: {r['startup_seconds_render_n_1']} s"
                      + (f" with the model caches filled, {r['startup_seconds_render_n_1_cache_off']} s with "
                         "`BINDELTA_CACHE=off`" if "startup_seconds_render_n_1_cache_off" in r else "")
                      + f" ({'imports' if r['startup_imports_torch'] else 'does not import'} torch).", ""]
        if "repeat" in r:
            lines[-1:-1] = [f"Each timed figure is the median of {r['repeat']} runs taken in turn "
                            f"(every run's seconds: `wall_seconds_every_repeat` in the .json).", ""]
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="images per timed run (default 2000)")
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--stage-n", type=int, default=400, help="images of the in-process stage timing")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs of each, in turn; the median is kept (default 3)")
    ap.add_argument("--no-write", action="store_true", help="print only; leave benchmarks/results as it is")
    ap.add_argument("--label", help="the entry's name in the results file (default: the PyOpenGL version)")
    args = ap.parse_args()
    import OpenGL

    version = args.label or f"PyOpenGL {OpenGL.__version__}"
    t0 = time.perf_counter()
    r = measure(args.n, args.size, args.stage_n, args.repeat)
    import bindelta

    r.update(n=args.n, size=args.size, commit=commit(Path(bindelta.__file__).resolve().parent), machine=machine(), date=time.strftime("%Y-%m-%d"),
             python=platform.python_version(), seconds=round(time.perf_counter() - t0, 1),
             command="benchmarks/render_throughput.py " + " ".join(sys.argv[1:])
             + (f"  (PYTHONPATH={os.environ['PYTHONPATH']})" if os.environ.get("PYTHONPATH") else ""))
    print(json.dumps({version: r}, indent=1))
    if args.no_write:
        return
    path = RESULTS / "render_throughput.json"
    results = json.loads(path.read_text()) if path.is_file() else {"runs": {}}
    results["runs"][version] = r
    path.write_text(json.dumps(results, indent=1) + "\n")
    (RESULTS / "render_throughput.md").write_text(markdown(results))
    print(f"wrote {path} and render_throughput.md")


if __name__ == "__main__":
    main()
