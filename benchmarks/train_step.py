"""Training step throughput per model, and the cost of the per-category heads.

    .venv/bin/python benchmarks/train_step.py [--preset paper|quick] [--models all] [--steps 3] [--device cpu]
        [--size PX] [--rendered-per-category N] [--freeze-stages N] [--layouts]

For each model: images/s of a full training step (forward, loss, backward, Adam) at
the preset's backbone, image size and batch (paper: ResNet-50, 224 px, 96 = 4 real + 4
rendered x 12 categories), on synthetic inputs (the data loader has its own
benchmark). Head overhead: the step time of M_P+ (192 per-bin delta networks and 12
bin networks, batched, every head on the whole batch for the authors' whole-batch
BatchNorm) over the step time of the same backbone with one bare Linear(2048, 3), same
batch. Target: <= 1.10 at the paper preset.

--freeze-stages N times every model a second time with the backbone's stem and first N
stages frozen (``bindelta train --freeze-stages``: no gradients there, BatchNorm in eval
mode) and prints its speed-up over the same model training every weight, in the same run.
--layouts times every model a second time with only the backbone channels_last and the
heads' weights as built, and prints that step's speed-up over the trainer's (every 4-D
weight channels_last, the per-bin heads' first layer (F, G, K, hidden) included, so each
forward copies it to flatten it), in the same run: the trainer's layout stays while this
is below 1.
Inputs are channels_last, as the trainer gives them (train/trainer.py ``setup``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import write_results  # noqa: E402

from bindelta import CATEGORIES
from bindelta.geometry import so3_exp
from bindelta.train.losses import DictionaryTensors, loss, make_targets
from bindelta.train.backbones import build
from bindelta.train.models import MODELS, PoseNet
from bindelta.train.trainer import PRESETS


def timed(step, steps: int, device) -> float:
    step()  # warm-up
    if device.type == "cuda":
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return (time.perf_counter() - t0) / steps


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper", choices=list(PRESETS))
    ap.add_argument("--models", default="all")
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--size", type=int, default=None, help="image side (default: the preset's)")
    ap.add_argument("--rendered-per-category", type=int, default=None, help="default: the preset's")
    ap.add_argument("--freeze-stages", type=int, default=0, help="also time each model with N stages frozen")
    ap.add_argument("--layouts", action="store_true",
                    help="also time each model with only the backbone channels_last, the heads as built")
    args = ap.parse_args()
    t_start = time.perf_counter()
    p = dict(PRESETS[args.preset])
    p.update({k: v for k, v in (("size", args.size), ("rendered_per_category", args.rendered_per_category))
              if v is not None})
    device = torch.device(args.device)
    per_cat = (p["real_per_category"] or 0) + p["rendered_per_category"]
    B, size = per_cat * len(CATEGORIES), p["size"]
    torch.manual_seed(0)
    x = torch.randint(0, 256, (B, 3, size, size), dtype=torch.uint8, device=device)  # as the loader gives them
    cats = torch.arange(len(CATEGORIES), device=device).repeat_interleave(per_cat)
    y = torch.randn(B, 3, device=device)
    R = so3_exp(y)
    cuda = device.type == "cuda"
    x = x.contiguous(memory_format=torch.channels_last)

    def make_step(forward, params, compute_loss):
        opt = torch.optim.Adam(params, lr=1e-4)

        def step():
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cuda):
                out = forward()
            total = compute_loss({k: v.float() for k, v in out.items()})
            opt.zero_grad(set_to_none=True)
            total.backward()
            opt.step()
        return step

    feats = build(p["backbone"], pretrained=False)[0]
    bare = torch.nn.Sequential(feats, torch.nn.Linear(feats.dim, 3)).to(device, memory_format=torch.channels_last)
    t_bare = timed(make_step(lambda: {"y": bare(x)}, bare.parameters(), lambda o: ((o["y"] - y) ** 2).mean()),
                   args.steps, device)

    names = list(MODELS) if args.models == "all" else args.models.split(",")
    rows = [("backbone + bare Linear", round(B / t_bare, 2), round(t_bare * 1000, 1), 1.0)]
    print(f"training step, preset {args.preset} ({p['backbone']}, {size} px, batch {B}) on {device}")
    print(f"  {'backbone + bare Linear':<24}{B / t_bare:9.1f} img/s   {t_bare * 1000:9.1f} ms/step")
    ratio, speedups, layout_speedups = None, {}, {}
    for name in names:
        spec = MODELS[name]
        dic = None
        if spec.head != "regression":
            c = torch.randn(spec.K, 3, device=device)
            dic = DictionaryTensors(c, so3_exp(c), 10.0)
        t = make_targets(R, y, dic)
        times = {}
        variants = [(f, False) for f in sorted({0, args.freeze_stages})] + ([(0, True)] if args.layouts else [])
        for frozen, heads_as_built in variants:
            features = build(p["backbone"], pretrained=False)[0].freeze(frozen)
            net = PoseNet(spec, backbone=p["backbone"], features=features)
            if heads_as_built:
                net = net.to(device)
                net.features.to(memory_format=torch.channels_last)
            else:
                net = net.to(device, memory_format=torch.channels_last)  # as train/trainer.py setup
            net.train()
            dt = times[frozen, heads_as_built] = timed(
                make_step(lambda: net(x, cats), [q for q in net.parameters() if q.requires_grad],
                          lambda o: loss(spec, o, t, dic, spec.alpha)[0]), args.steps, device)
            label = (f"{name}, heads as built" if heads_as_built
                     else name if not frozen else f"{name}, {frozen} stages frozen")
            print(f"  {label:<24}{B / dt:9.1f} img/s   {dt * 1000:9.1f} ms/step   {dt / t_bare:5.2f}x bare")
            rows.append((label, round(B / dt, 2), round(dt * 1000, 1), round(dt / t_bare, 2)))
        if args.freeze_stages:
            speedups[name] = round(times[0, False] / times[args.freeze_stages, False], 2)
            print(f"  {name}: {speedups[name]:.2f}x faster with {args.freeze_stages} stages frozen")
        if args.layouts:
            layout_speedups[name] = round(times[0, False] / times[0, True], 2)
            print(f"  {name}: {layout_speedups[name]:.2f}x faster with the heads as built than channels_last")
        if name == "M_P+":
            ratio = times[0, False] / t_bare

    if ratio is not None:
        print(f"head overhead (M_P+ / bare Linear): {ratio:.3f} (target <= 1.10 at the paper preset)")
    custom = (args.size, args.rendered_per_category) != (None, None) or args.freeze_stages or args.layouts
    note = "Target: M_P+ <= 1.10x the bare step at the paper preset."
    if args.freeze_stages:
        note += (f" With {args.freeze_stages} stages frozen, each model's step is "
                 + ", ".join(f"{n} {v:.2f}x" for n, v in speedups.items()) + " faster than training every weight.")
    if args.layouts:
        note += (" With the heads as built (only the backbone channels_last), each model's step is "
                 + ", ".join(f"{n} {v:.2f}x" for n, v in layout_speedups.items())
                 + " faster than with every 4-D weight channels_last, as the trainer has them.")
    stem = f"train_step_{args.preset}" + (f"_{size}px_batch{B}_freeze{args.freeze_stages}" if custom else "")
    write_results(stem + ("_layouts" if args.layouts else ""),
                  {"preset": args.preset, "backbone": p["backbone"], "size": size, "batch": B, "device": str(device),
                   "steps_timed": args.steps, "freeze_stages": args.freeze_stages, "speedup_frozen": speedups,
                   "speedup_heads_as_built": layout_speedups,
                   "rows": {r[0]: {"img_per_s": r[1], "ms_per_step": r[2], "x_bare": r[3]} for r in rows}},
                  rows, (f"{args.preset}: {p['backbone']}, {size} px, batch {B}, {device}", "img/s", "ms/step",
                         "x bare"), time.perf_counter() - t_start, note=note)


if __name__ == "__main__":
    main()
