"""End-to-end rendering throughput against a plain pyrender loop, in the same run.

    .venv/bin/python benchmarks/render_throughput.py [--n 600] [--size 224]

Baseline (a separate process, as a user writes it first): one process, pyrender's
OffscreenRenderer on OSMesa, one Scene per bundled car model, each model's views
rendered one after the other (n / 10 per model), each image written as PNG. Ours: `bindelta render`'s
job (render + truncation crop + background composite + JPEG + label + shard write)
with 1 worker and with 2 workers, each in fresh processes. Prints images/s, the
ratios (targets on a 2-core machine: ours >= 2x the baseline with one worker; 2
workers >= 1.7x one worker) and ms per stage of our pipeline.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap


BASELINE = textwrap.dedent('''
    import os, sys, time, json
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    if os.environ.get("FIXED") == "1":  # the same loop with bindelta's OSMesa fixes applied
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
    t0 = time.perf_counter()
    per_model = -(-n // len(scenes))
    for i in range(n):
        scene, cam = scenes[i // per_model]
        scene.set_pose(cam, camera_pose(rng.uniform(0, 360), rng.uniform(0, 30), 0, 2.5))
        color, depth = r.render(scene)
        Image.fromarray(color).save(os.path.join(out, f"{i:06d}.png"))
    print(json.dumps({"seconds": time.perf_counter() - t0}))
''')

OURS = textwrap.dedent('''
    import json, sys, time
    from pathlib import Path
    from bindelta.render.job import RenderConfig, run_render_job
    n, size, out, workers = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
    t0 = time.perf_counter()
    run_render_job(RenderConfig(categories=["car"], n=n, out=Path(out), size=size, workers=workers,
                                shard_size=max(1, n // (4 * workers))), progress_bar=False)
    print(json.dumps({"seconds": time.perf_counter() - t0}))
''')

STAGES = textwrap.dedent('''
    import json, sys
    from bindelta.render.job import RenderConfig, plan_category, render_shard, _WORKER
    n, size, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    manifest, tasks = plan_category(RenderConfig(categories=["car"], n=n, out=out, size=size, shard_size=n), "car", print)
    render_shard(tasks[0])
    t = dict(_WORKER["renderer"].timings)
    k = t.pop("samples")
    print(json.dumps({name: 1000 * v / k for name, v in t.items()}))
''')


def run(code: str, *args, env=None) -> dict:
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, check=True,
                         env=dict(os.environ, **(env or {})))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=600)
    ap.add_argument("--size", type=int, default=224)
    args = ap.parse_args()
    n, size = args.n, args.size
    with tempfile.TemporaryDirectory() as tmp:
        os.makedirs(f"{tmp}/base")
        # plain pyrender on OSMesa recompiles every shader each frame and never frees them
        # (see render/backend.py): 2000 frames were killed for memory here, so cap it
        nb = min(n, 400)
        base = nb / run(BASELINE, nb, size, f"{tmp}/base")["seconds"]
        os.makedirs(f"{tmp}/fixed")
        fixed = n / run(BASELINE, n, size, f"{tmp}/fixed", env={"FIXED": "1"})["seconds"]
        one = n / run(OURS, n, size, f"{tmp}/one", 1)["seconds"]
        two = n / run(OURS, n, size, f"{tmp}/two", 2)["seconds"]
        stages = run(STAGES, min(n, 200), size, f"{tmp}/stages")
    print(f"render throughput, {n} images of the bundled car models at {size} px ({os.cpu_count()} cores)")
    print(f"  baseline: plain pyrender loop + PNG      {base:8.1f} img/s   ({nb} images)")
    print(f"  the same loop with bindelta's OSMesa fixes {fixed:6.1f} img/s   (not a target: shows the fixes' share)")
    print(f"  bindelta render, 1 worker                {one:8.1f} img/s   {one / base:5.2f}x baseline (target >= 2), "
          f"{one / fixed:.2f}x the fixed loop")
    print(f"  bindelta render, 2 workers               {two:8.1f} img/s   {two / one:5.2f}x 1 worker (target >= 1.7)")
    print("  ms per image by stage (1 worker, in process):")
    for name, ms in stages.items():
        print(f"    {name:<16}{ms:7.2f}")



if __name__ == "__main__":
    main()
