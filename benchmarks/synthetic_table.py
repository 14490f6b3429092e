"""The 11-model synthetic benchmark: train models -> held-out models of the bundled library.

    .venv/bin/python benchmarks/synthetic_table.py [--categories aeroplane,car,chair,sofa] [--n 1500] [--variants 10]
                                                   [--steps 100] [--epochs 3] [--trials 3]
    .venv/bin/python benchmarks/synthetic_table.py --preset paper --n 5000 --steps 500   # where a GPU is lent

Renders a fixed data set from the bundled CAD library (seed 0, ``--n`` images per category at
the preset's input size, over the library's first ``--variants`` models of each category;
models 7-9 of every ten are held out), trains each of the 11
models ``--trials`` times (seeds 0, 1, 2) with ``--preset`` (quick: the bundled ImageNet
EfficientNet-Lite0 at 64 px; paper: ResNet-50 at 224 px, ImageNet weights with ``--weights``),
``--steps`` batches of ``--per-category`` images of each category per epoch, ``--epochs``
epochs (M_G, M_G+ after ``--init-steps`` of M_S, M_S+), evaluates every run on the held-out
models' renders, and writes the paper's Table 1 / Table 2 layout (MedErr and Acc_pi/6 per
category and mean, mean +- std over trials) beside the two references of
:mod:`bindelta.evaluate.reference`, with the command, the machine and the time, to
``benchmarks/results/synthetic_table.{md,json}``, followed by the paper's four findings
checked against these numbers (gaps in units of the trial std). Nothing is tuned to make
them hold. ``--work`` keeps the renders and runs: an interrupted benchmark started again
skips the finished trials.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bindelta import CATEGORIES
from bindelta.evaluate.evaluator import evaluate_run
from bindelta.evaluate.metrics import SHORT, _cell, format_table
from bindelta.evaluate.report import references
from bindelta.render.job import RenderConfig, run_render_job
from bindelta.train.models import MODELS
from bindelta.train.trainer import PRESETS, TrainConfig, train_trials

HERE = Path(__file__).resolve().parent


def _gap(res: dict, better: str, worse: str, key: str = "mederr_deg") -> str:
    """'worse - better = gap (g std)': the gap in units of the pooled trial std of the two."""
    mb, mw = res[better]["mean"], res[worse]["mean"]
    sign = 1.0 if key == "mederr_deg" else -1.0  # MedErr: lower is better; Acc: higher
    gap = sign * (mw[key] - mb[key])
    std = float(np.sqrt((mb.get(key + "_std", 0.0) ** 2 + mw.get(key + "_std", 0.0) ** 2) / 2))
    unit = f"{gap / std:+.1f} std" if std > 0 else "no spread"
    fmt = ".1f" if key == "mederr_deg" else ".3f"
    return f"{better} {mb[key]:{fmt}} vs {worse} {mw[key]:{fmt}}: {gap:+{fmt}} ({unit})"


def findings(res: dict) -> list[str]:
    """The paper's Results (1)-(4), each stated as holding or not, with the gaps in units of
    the pooled trial std (sqrt of the mean of the two variances across trials)."""
    med = {k: v["mean"]["mederr_deg"] for k, v in res.items()}
    acc = {k: v["mean"]["acc"] for k, v in res.items()}
    out = []
    pairs = [("M_S", "M_S+"), ("M_G", "M_G+"), ("M_R", "M_R+"), ("M_P", "M_P+")]
    wins = [(a, b) for a, b in pairs if med[b] < med[a]]
    out.append(f"(1) one delta network per bin beats one shared delta (MedErr): {len(wins)} of 4 pairs hold; "
               + "; ".join(_gap(res, b, a) for a, b in pairs))
    geo = ["M_G", "M_P", "M_G+", "M_P+"]
    rest = ["M_S", "M_R", "M_S+", "M_R+", "C", "R_E", "R_G"]
    best_rest = min(rest, key=med.get)
    beat = [m for m in geo if med[m] < med[best_rest]]
    out.append(f"(2) a geodesic loss on the final pose beats the component losses and the baselines: {len(beat)} of 4 "
               f"beat the best other model, {best_rest} (MedErr); " + "; ".join(_gap(res, m, best_rest) for m in geo))
    out.append(f"(3) R_G beats C on MedErr ({'holds' if med['R_G'] < med['C'] else 'does not hold'}: "
               f"{_gap(res, 'R_G', 'C')}) but not on Acc_pi/6 ({'holds' if acc['R_G'] <= acc['C'] else 'does not hold'}: "
               f"{_gap(res, 'C', 'R_G', 'acc')})")
    out.append(f"(4) R_G beats R_E ({'holds' if med['R_G'] < med['R_E'] else 'does not hold'} on MedErr: "
               f"{_gap(res, 'R_G', 'R_E')}; Acc_pi/6 {_gap(res, 'R_G', 'R_E', 'acc')})")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="quick", choices=sorted(PRESETS))
    ap.add_argument("--categories", default="aeroplane,car,chair,sofa",
                    help="comma-separated, or all (the 12); default: the demo's four")
    ap.add_argument("--n", type=int, default=1500, help="renders per category (70%% from the train models)")
    ap.add_argument("--variants", type=int, default=None,
                    help="library models per category (default: all of the library's; the committed table: 10)")
    ap.add_argument("--steps", type=int, default=100, help="batches per epoch")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--init-steps", type=int, default=None, help="M_G, M_G+ warm-up steps (default one epoch)")
    ap.add_argument("--per-category", type=int, default=None, help="images per category per batch (preset's)")
    ap.add_argument("--lr", type=float, default=None, help="learning rate (preset's)")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--weights", default=None, help="ImageNet weights of the backbone (default: bundled or cached)")
    ap.add_argument("--work", default="runs/benchmark")
    ap.add_argument("--models", default="all")
    args = ap.parse_args()
    work = Path(args.work)
    names = list(MODELS) if args.models == "all" else args.models.split(",")
    cats = list(CATEGORIES) if args.categories == "all" else args.categories.split(",")

    def config(name: str) -> TrainConfig:
        """The run's config: the preset, then this benchmark's overrides (None keeps the preset's)."""
        return TrainConfig.resolve(name, str(work / name), args.preset, rendered=str(work / "data"),
                                   real_per_category=0, rendered_per_category=args.per_category,
                                   steps_per_epoch=args.steps, epochs=args.epochs, init_steps=args.init_steps,
                                   lr=args.lr, weights=args.weights, categories=cats)

    ref = config(names[0])   # size, backbone, batch and schedule are the same for every model
    size, batch = ref.size, len(cats) * ref.rendered_per_category
    t0 = time.perf_counter()
    run_render_job(RenderConfig(categories=cats, n=args.n, size=size, seed=0,
                                shard_size=min(args.n, 1000), out=work / "data", variants=args.variants,
                                workers=min(os.cpu_count() or 1, 16)), progress_bar=False)
    print(f"data: {args.n} renders per category at {size} px in {work / 'data'} "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)
    results = {}
    for name in names:
        t = time.perf_counter()
        train_trials(config(name), trials=args.trials, resume=True)
        m = evaluate_run(work / name, "rendered", work / "data", pictures=False)
        m.pop("table", None)
        results[name] = m
        print(f"{name}: mean MedErr {m['mean']['mederr_deg']:.2f}, Acc {m['mean']['acc']:.4f} "
              f"({time.perf_counter() - t:.0f} s)", flush=True)
    refs = references(work / names[0], "rendered")
    variants = len(json.loads((work / "data" / cats[0] / "manifest.json").read_text())["models"])
    minutes = (time.perf_counter() - t0) / 60
    weights = "ImageNet weights (bundled)" if ref.pretrained and "efficientnet" in ref.backbone else (
        f"weights {args.weights}" if args.weights else "ImageNet weights if cached, else random")
    header = ["model"] + [SHORT.get(c, c) for c in cats] + ["Mean"]
    md = [f"# Synthetic benchmark: {len(names)} models x {args.trials} trials", "",
          f"Command: `{' '.join([Path(sys.executable).name, *sys.argv])}`", "",
          f"Machine: {platform.platform()}, {os.cpu_count()} cores, torch {torch.__version__}, no GPU"
          if not torch.cuda.is_available() else f"Machine: {torch.cuda.get_device_name(0)}", "",
          f"Time: {minutes:.1f} minutes. Data: {args.n} renders per category of {len(cats)} categories at {size} px "
          f"(seed 0) over the bundled library's {variants} models per category; train on its train models "
          f"(0-6 of every ten), test on the held-out ones (7-9 of every ten). Each run: {args.preset} "
          f"preset ({ref.backbone}, {weights}), {args.epochs} epochs of {args.steps} batches of {batch} rendered "
          f"images (lr {ref.lr:g} x {ref.lr_decay:g} per epoch; M_G, M_G+ first "
          f"{ref.init_steps or args.steps} steps of M_S, M_S+). Rows below the line: the references of "
          f"bindelta.evaluate.reference on the same test objects.", ""]
    for title, key, fmt, mfmt in (("MedErr (degrees, lower is better)", "mederr_deg", ".1f", ".2f"),
                                  ("Acc_pi/6 (higher is better)", "acc", ".2f", ".4f")):
        rows = [[n] + [_cell(r["per_category"][c], key, fmt) for c in cats] + [_cell(r["mean"], key, mfmt)]
                for n, r in results.items()]
        rows += [[f"({label})"] + [_cell(refs[k]["per_category"][c], key, fmt) for c in cats]
                 + [_cell(refs[k]["mean"], key, mfmt)]
                 for k, label in (("constant", "best image-independent guess"), ("random", "random rotation"))]
        md += [f"## {title}", "", format_table(header, rows, markdown=True)]
        print(f"\n{title}\n" + format_table(header, rows))
    if len(results) == len(MODELS):
        found = findings(results)
        md += ["## The paper's findings on this benchmark", "",
               "Gaps in degrees (MedErr) or fractions (Acc_pi/6), and in units of the pooled trial std.", ""]
        md += [f"- {f}" for f in found] + [""]
        print("\n".join(found))
    out = HERE / "results" if len(results) == len(MODELS) else work   # a subset never replaces the committed table
    out.mkdir(parents=True, exist_ok=True)
    (out / "synthetic_table.md").write_text("\n".join(md) + "\n")
    (out / "synthetic_table.json").write_text(json.dumps({"args": vars(args), "minutes": minutes, "results": results,
                                                         "references": refs}, indent=1) + "\n")
    print(f"\nwrote {out / 'synthetic_table.md'} ({minutes:.1f} minutes)")


if __name__ == "__main__":
    main()
