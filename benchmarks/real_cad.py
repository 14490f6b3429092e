"""Synthetic to real: train on the bundled library, test on a real ShapeNet chair.

    .venv/bin/python benchmarks/real_cad.py [--categories aeroplane,car,chair] [--curve 10,30,100,300]
                                            [--levers all] [--model M_G+] [--n 1500] [--size 96]
                                            [--materials textured] [--work runs/real_cad]

What a model trained on the procedural library is worth on real CAD: every run trains
``--model`` (quick preset) on the library's train models of ``--categories`` and is
evaluated on two test sets rendered alike (at the run's size, the object's ground-truth
box as Pascal3D+ crops are cut, over the SUN photos of ``../shared/reference/backgrounds``,
which no training set ever shows: training backgrounds are procedural):

* held-out library: the library's test models (indices 7, 8, 9 of every ten);
* real chair: the ShapeNetCore chair of ``../shared/reference/shapenet_chair``
  (``--frame shapenet``), a model made elsewhere;
* real CAD, at the prior and at every azimuth (``--viewpoints azimuth``): every model of
  ``../shared/reference/real_cad`` of the run's categories (one folder a model, its axes
  in its ``source.txt``), 80 renders a category; the mean MedErr over the categories it
  covers, with the flip share (errors above 150 degrees) in brackets, per model in the json.

It prints and writes (``benchmarks/results/real_cad.{md,json}``, the curve as
``real_cad_curve.png``) both errors side by side for

* the learning curve in the number of library models per category (``--curve``), with
  the transfer recipe (96 px, ``--materials textured``, photo-like augmentation, ImageNet
  weights);
* the levers (:data:`LEVERS`), each changed alone from the recipe at ``--lever-variants``
  models: no augmentation, random colours without textures, the library's own colours, a
  backbone from random weights, 64 px, no learning-rate ramp (``--lr-ramp``, make
  transfer's 100 steps by default; :func:`bindelta.train.trainer._lr` says why).

The library is built in ``WORK/library`` (the curve's largest size), so the bundled one
is left as it is. Needs ../shared/reference (the real chair and the SUN photos); without
it, it says so and stops. Every run of one invocation uses the same data seeds.

Not a blind test: the real chair has been looked at. Two of the recipe's choices came
from its failures under the first recipe (64 px, no low-back armchairs in the library):
the 96 px input and the library's low-back "captain" chair kind. The held-out library
column is the blind one; a second real chair would be needed to measure transfer to
unseen real shapes without that bias.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent
REFERENCE = Path(os.environ.get("BINDELTA_REFERENCE", HERE.parents[1] / "shared" / "reference"))


def render(out: Path, categories, n: int, size: int = 64, **kw) -> Path:
    from bindelta.render.job import RenderConfig, run_render_job

    run_render_job(RenderConfig(categories=list(categories), n=n, size=size, out=out, shard_size=500,
                                workers=min(2, os.cpu_count() or 1), **kw), progress_bar=False)
    return out


def test_sets(work: Path, categories, n_test: int, size: int, library: Path) -> dict:
    """{name: (DATA, eval --models)}: the held-out library models and the real chair, both
    box crops over the SUN photos, rendered at ``size`` (the training size)."""
    photos = str(REFERENCE / "backgrounds")
    library = render(work / f"test-library-{size}px", categories, n_test, size, crop="box", backgrounds=photos, seed=1,
                     library=str(library))
    chair = render(work / f"test-real-chair-{size}px", ["chair"], n_test, size, crop="box", backgrounds=photos, seed=1,
                   models=str(REFERENCE / "shapenet_chair" / "model.obj"), frame="shapenet")
    sets = {"held-out library": (library, "test"), "real chair": (chair, "all")}
    # every model of the real-CAD development set of the run's categories (one folder a
    # model, its frame line in source.txt), at the library's prior and at every azimuth
    from bindelta.assets.lookup import models_by_category

    real = REFERENCE / "real_cad"
    held = [c for c in (models_by_category(real) if real.is_dir() else []) if c in categories]
    for viewpoints in ("prior", "azimuth") if held else ():
        sets[f"real CAD {viewpoints}"] = (render(work / f"test-real-cad-{viewpoints}-{size}px", held, REAL_N, size,
                                                 crop="box", backgrounds=photos, seed=1, models=str(real),
                                                 viewpoints=viewpoints), "all")
    return sets


#: renders per category of the real-CAD development set, per viewpoint distribution (make transfer's)
REAL_N = 80


#: each lever changes one thing of the recipe (textured materials, augmentation, ImageNet
#: weights, 96 px, the learning-rate ramp of the main phase)
LEVERS = {"augment": ("no augmentation", {"augment": False}),
          "textures": ("random colours, no textures", {"materials": "random"}),
          "materials": ("the library's own colours", {"materials": "as-is"}),
          "pretrained": ("backbone from random weights", {"pretrained": False}),
          "size": ("64 px", {"size": 64}),
          "ramp": ("no learning-rate ramp", {"lr_ramp": 0})}


def run_one(work: Path, name: str, model: str, categories, variants: int, n: int, tests, augment: bool,
            materials: str, pretrained: bool, schedule_overrides: dict, size: int, library: Path,
            lr_ramp: int) -> dict:
    """Render the training set, train, evaluate on both test sets (``tests(size)``); the numbers."""
    from bindelta.evaluate.evaluator import evaluate_run
    from bindelta.train.trainer import TrainConfig, train

    t0 = time.perf_counter()
    data = render(work / f"train-v{variants}-{materials}-{size}px", categories, n, size, variants=variants,
                  materials=materials, library=str(library))
    cfg = TrainConfig.resolve(model, str(work / name), "quick", rendered=str(data), augment=augment, size=size,
                              pretrained=pretrained, categories=list(categories), lr_ramp=lr_ramp, **schedule_overrides)
    train(cfg, resume=True)
    out = {"variants": variants, "augment": augment, "materials": materials, "pretrained": pretrained, "size": size,
           "lr_ramp": lr_ramp}
    for test, (root, models) in tests(size).items():
        m = evaluate_run(work / name, "rendered", root, out=work / name / f"eval-{test.replace(' ', '-')}",
                         models=models, pictures=False)
        out[test] = {"mean": m["mean"], "per_category": m["per_category"], "per_model": m.get("per_model", {})}
    out["minutes"] = round((time.perf_counter() - t0) / 60, 1)
    return out


def schedule(model: str, **overrides) -> str:
    """The quick preset's schedule for ``model`` (with ``overrides``), in words, from its resolved TrainConfig."""
    from bindelta.train.trainer import TrainConfig

    c = TrainConfig.resolve(model, "unused", "quick", **overrides)
    warm = f" after {c.init_steps} warm-up steps" if c.init_steps and model in ("M_G", "M_G+") else ""
    return (f"{c.backbone}, {c.epochs} epochs of {c.steps_per_epoch} steps{warm}, "
            f"{c.rendered_per_category} per category a batch, Adam {c.lr:g} x {c.lr_decay:g} per epoch"
            + (f", the main phase's learning rate ramped over its first {c.lr_ramp} steps" if c.lr_ramp else ""))


def row(label: str, r: dict) -> str:
    lib, chair = r["held-out library"], r["real chair"]
    real = [r.get(f"real CAD {v}", {}).get("mean", {}) for v in ("prior", "azimuth")]
    return (f"| {label} | {lib['mean']['mederr_deg']:.1f} | {lib['mean']['acc']:.3f} | "
            f"{lib['per_category'].get('chair', {}).get('mederr_deg', float('nan')):.1f} | "
            f"{chair['mean']['mederr_deg']:.1f} | {chair['mean']['acc']:.3f} | "
            + " | ".join(f"{m['mederr_deg']:.1f} ({100 * m['flip']:.0f}%)" if m else "-" for m in real)
            + f" | {r['minutes']} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--categories", default="aeroplane,car,chair")
    ap.add_argument("--model", default="M_G+")
    ap.add_argument("--curve", default="10,30,100,300", help="library models per category, comma-separated")
    ap.add_argument("--levers", default="all", help="all, none, or some of " + ",".join(LEVERS))
    ap.add_argument("--lever-variants", type=int, default=100)
    ap.add_argument("--n", type=int, default=1500, help="training renders per category")
    ap.add_argument("--n-test", type=int, default=600, help="renders per test set and category")
    ap.add_argument("--materials", default="textured", help="the recipe's --materials (textured, random or as-is)")
    ap.add_argument("--size", type=int, default=96, help="the recipe's image size, of renders and training (pixels)")
    ap.add_argument("--work", default="runs/real_cad")
    ap.add_argument("--results", default=str(HERE / "results"), help="where real_cad.{md,json} and the curve go")
    ap.add_argument("--steps-per-epoch", type=int, default=None, help="default: the quick preset's")
    ap.add_argument("--init-steps", type=int, default=None, help="M_G / M_G+ warm-up; default: the quick preset's")
    ap.add_argument("--lr-ramp", type=int, default=100, help="the recipe's learning-rate ramp over the first steps of "
                                                             "the main phase (make transfer's; 0: none)")
    args = ap.parse_args()
    levers = list(LEVERS) if args.levers == "all" else [x for x in args.levers.split(",") if x and x != "none"]
    for lever in levers:
        if lever not in LEVERS:
            sys.exit(f"unknown lever {lever!r}; use all, none or some of {','.join(LEVERS)}")
    if args.lr_ramp < 0:
        sys.exit(f"--lr-ramp must be 0 or more steps (got {args.lr_ramp})")
    if not (REFERENCE / "shapenet_chair" / "model.obj").is_file() or not (REFERENCE / "backgrounds").is_dir():
        sys.exit(f"benchmarks/real_cad.py needs the real chair and SUN photos of {REFERENCE} (set BINDELTA_REFERENCE)")
    work = Path(args.work)
    cats = args.categories.split(",")
    t0 = time.perf_counter()
    from bindelta.assets.library import ensure_library

    # a library of its own (the curve's largest size), so the bundled one is left as it is
    library = ensure_library(work / "library", variants=max([int(v) for v in args.curve.split(",")]
                                                             + [args.lever_variants]))
    made = {}

    def tests(size):
        if size not in made:
            made[size] = test_sets(work, cats, args.n_test, size, library)
        return made[size]
    sched = {k: v for k, v in (("steps_per_epoch", args.steps_per_epoch), ("init_steps", args.init_steps))
             if v is not None}
    recipe = {"augment": True, "materials": args.materials, "pretrained": True, "schedule_overrides": sched,
              "size": args.size, "library": library, "lr_ramp": args.lr_ramp}
    results = {"curve": {}, "levers": {}}
    for v in [int(x) for x in args.curve.split(",") if x]:
        results["curve"][v] = run_one(work, f"{args.model}-v{v}", args.model, cats, v, args.n, tests, **recipe)
        print(row(f"{v} models", results["curve"][v]), flush=True)
    for lever in levers:
        label, change = LEVERS[lever]
        results["levers"][label] = run_one(work, f"{args.model}-v{args.lever_variants}-{lever}", args.model, cats,
                                           args.lever_variants, args.n, tests, **{**recipe, **change})
        print(row(label, results["levers"][label]), flush=True)
    minutes = (time.perf_counter() - t0) / 60
    # what the numbers mean: the references of evaluate/reference.py on the same test sets
    # (the training poses of the first run: every run draws the same viewpoints)
    from bindelta.evaluate.report import references

    first = f"{args.model}-v{next(iter(results['curve']))}" if results["curve"] else None
    refs = {test: references(work / first, test.replace(" ", "-")) for test in tests(args.size)} if first else {}
    results["references"] = {t: {k: v["mean"] for k, v in r.items()} for t, r in refs.items()}
    header = ("| run | held-out library MedErr | Acc_pi/6 | library chairs MedErr | real chair MedErr | Acc_pi/6 "
              "| real CAD, prior: MedErr (flip) | real CAD, every azimuth | minutes |\n|---|---|---|---|---|---|---|---|---|")
    md = [f"# Synthetic to real: {args.model} on {', '.join(cats)}", "",
          f"Command: `{' '.join([Path(sys.executable).name, *sys.argv])}`", "",
          f"Machine: {platform.platform()}, {os.cpu_count()} cores, torch {torch.__version__}"
          + (f", {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else ", no GPU"), "",
          f"Time: {minutes:.1f} minutes. Each run: {args.n} training renders per category ({args.size} px unless "
          f"the lever says otherwise, truncated crops, procedural backgrounds, --materials {args.materials}), "
          f"{args.model} with the quick preset ({schedule(args.model, lr_ramp=args.lr_ramp, **sched)}). "
          f"Test sets: {args.n_test} renders per category, "
          f"ground-truth box crops over the 8 SUN photos of shared/reference (never used in training).", "",
          f"## Learning curve in library models per category (recipe: {args.size} px, --materials "
          f"{args.materials}, augmentation, ImageNet weights)", "", header] + [row(f"{v} models", r) for v, r in results["curve"].items()]
    if refs:
        md += ["", "References on the same test sets (mean MedErr / Acc_pi/6): "
               + "; ".join(f"{test}: best image-independent guess {r['constant']['mean']['mederr_deg']:.1f} / "
                           f"{r['constant']['mean']['acc']:.3f}, random rotation {r['random']['mean']['mederr_deg']:.1f}"
                           f" / {r['random']['mean']['acc']:.3f}" for test, r in refs.items()) + "."]
    if results["levers"]:
        md += ["", f"## Levers, each changed alone from the recipe at {args.lever_variants} models", "", header]
        md += [row(f"{args.lever_variants} models, recipe", results["curve"][args.lever_variants])] \
            if args.lever_variants in results["curve"] else []
        md += [row(label, r) for label, r in results["levers"].items()]
    out = Path(args.results)
    out.mkdir(parents=True, exist_ok=True)
    (out / "real_cad.md").write_text("\n".join(md) + "\n")
    args_out = {**vars(args), "results": os.path.relpath(args.results, HERE.parent)}  # no machine paths
    (out / "real_cad.json").write_text(json.dumps({"args": args_out, "minutes": minutes, **results}, indent=1) + "\n")
    if len(results["curve"]) > 1:
        plot_curve(results["curve"], out / "real_cad_curve.png")
    print("\n".join(md))


def plot_curve(curve: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = sorted(curve)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, key, label in ((axes[0], "mederr_deg", "mean MedErr (degrees)"), (axes[1], "acc", "mean Acc_pi/6")):
        for test, style in (("held-out library", "o-"), ("real chair", "s-")):
            ax.plot(v, [curve[x][test]["mean"][key] for x in v], style, label=test)
        ax.set_xscale("log")
        ax.set_xticks(v, [str(x) for x in v])
        ax.set_xlabel("library models per category")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
