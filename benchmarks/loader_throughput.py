"""How fast the data loader feeds training, beside what a training step consumes.

    .venv/bin/python benchmarks/loader_throughput.py [--images 300] [--batch 96] [--backbone resnet50]

Loader: Pascal3D+-style real crops (500x375 JPEG photos made here) through the
training path: decode + mirror + 3D pose jitter (exact homography) + crop + resize to
224 + ImageNet normalisation, in category-balanced batches; in process (one worker's
rate) and with a DataLoader of 1 and 2 workers. Consumer: one training step of the
backbone (forward, backward, Adam) on a batch of the same size on this machine.
Targets: >= 100 img/s per worker, and never below 2x what the step consumes.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import write_results  # noqa: E402

from bindelta import CATEGORIES
from bindelta.data.datasets import CategoryBalancedBatchSampler, Pascal3DCrops, make_loader
from bindelta.data.pascal3d import Pascal3DSample
from bindelta.geometry import viewpoint_to_rotation
from bindelta.render.backgrounds import procedural_background


def make_samples(folder: Path, n: int) -> list[Pascal3DSample]:
    """n photos with one annotated object each, spread over the 12 categories."""
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        path = folder / f"{i:05d}.jpg"
        Image.fromarray(procedural_background(0, 0, i, (500, 375))).save(path, quality=90)
        a, e, t = rng.uniform(0, 360), rng.uniform(-10, 40), rng.normal(0, 5)
        x1, y1 = rng.uniform(1, 200), rng.uniform(1, 150)
        box = np.array([x1, y1, x1 + rng.uniform(100, 290), y1 + rng.uniform(80, 220)])
        out.append(Pascal3DSample(
            id=f"bench/{i}", category=CATEGORIES[i % 12], image=path, imgsize=(500, 375), bbox=box, azimuth=a,
            elevation=e, theta=t, distance=5.0, rotation=viewpoint_to_rotation(a, e, t),
            camera={"focal": 1.0, "viewport": 3000.0, "px": 250.0, "py": 188.0}))
    return out


def loader_rate(ds, sampler, workers: int, batches: int) -> float:
    loader = make_loader(ds, sampler, workers=workers, pin_memory=False)
    it = iter(loader)
    next(it)  # start-up (worker spawn) is not throughput
    t0 = time.perf_counter()
    n = 0
    for _ in range(batches):
        n += len(next(it)["image"])
    return n / (time.perf_counter() - t0)


def step_rate(backbone: str, batch: int) -> float:
    import torchvision

    model = torchvision.models.get_model(backbone, weights=None)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    x = torch.randn(batch, 3, 224, 224)
    for i in range(2):  # the first step warms up
        t0 = time.perf_counter()
        opt.zero_grad()
        model(x).square().mean().backward()
        opt.step()
        seconds = time.perf_counter() - t0
    return batch / seconds


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=300)
    ap.add_argument("--batch", type=int, default=96)
    ap.add_argument("--backbone", default="resnet50")
    args = ap.parse_args()
    t_start = time.perf_counter()
    per_cat = max(1, args.batch // 12)
    with tempfile.TemporaryDirectory() as tmp:
        samples = make_samples(Path(tmp), args.images)
        ds = Pascal3DCrops(samples, size=224, train=True, jitter="grid")
        cats = [CATEGORIES.index(s.category) for s in samples]
        sampler = CategoryBalancedBatchSampler(cats, [], real_per_category=per_cat, rendered_per_category=0,
                                               batches=1000)
        batches = max(2, 600 // sampler.batch_size)
        one = loader_rate(ds, sampler, 0, batches)
        w1 = loader_rate(ds, sampler, 1, batches)
        w2 = loader_rate(ds, sampler, 2, batches)
    step = step_rate(args.backbone, sampler.batch_size)
    print(f"loader throughput at 224 px, batches of {sampler.batch_size} ({os.cpu_count()} cores, "
          f"torch threads {torch.get_num_threads()})")
    print(f"  in process (one worker's work)    {one:8.1f} img/s   (target >= 100)")
    print(f"  DataLoader, 1 worker              {w1:8.1f} img/s")
    print(f"  DataLoader, 2 workers             {w2:8.1f} img/s   {w2 / w1:.2f}x 1 worker")
    print(f"  training step, {args.backbone:<12} {step:11.1f} img/s consumed (forward + backward + Adam, CPU)")
    print(f"  loader (2 workers) / step         {w2 / step:8.1f}x   (target >= 2)")
    r = lambda v: round(v, 1)  # noqa: E731
    write_results("loader_throughput", {
        "in process (one worker's work), img/s": r(one), "DataLoader 1 worker, img/s": r(w1),
        "DataLoader 2 workers, img/s": r(w2), f"training step {args.backbone}, img/s consumed": r(step),
        "loader (2 workers) / step": r(w2 / step), "batch": sampler.batch_size, "torch_threads": torch.get_num_threads()},
        [("in process (one worker's work)", r(one), "target >= 100"), ("DataLoader, 1 worker", r(w1), ""),
         ("DataLoader, 2 workers", r(w2), f"{w2 / w1:.2f}x 1 worker"),
         (f"training step, {args.backbone} (forward + backward + Adam)", r(step), "consumed"),
         ("loader (2 workers) / step", r(w2 / step), "target >= 2")],
        ("224 px crops, batches of " + str(sampler.batch_size), "img/s", ""), time.perf_counter() - t_start)


if __name__ == "__main__":
    main()
