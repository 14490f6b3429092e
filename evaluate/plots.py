"""The pictures people look at before the numbers: bars, error CDFs, best/worst galleries."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bindelta import CATEGORIES

GALLERY_DISTANCE = 2.2
GALLERY_YFOV_DEG = 30.0


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def category_bars(summary: dict, path: Path, title: str) -> Path:
    """MedErr and Acc_pi/6 per category (error bars: std across trials)."""
    plt = _plt()
    cats = list(summary["per_category"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
    for ax, key, label in ((axes[0], "mederr_deg", "MedErr (degrees)"), (axes[1], "acc", "Acc_pi/6")):
        v = [summary["per_category"][c][key] for c in cats]
        err = [summary["per_category"][c].get(key + "_std", 0.0) for c in cats]
        ax.bar(range(len(cats)), v, yerr=err, color="#4878a8", capsize=3)
        ax.set_xticks(range(len(cats)), cats, rotation=45, ha="right")
        ax.set_ylabel(label)
        ax.axhline(summary["mean"][key], color="k", lw=1, ls="--", label=f"mean {summary['mean'][key]:.3g}")
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def error_cdf(errors_deg, categories, path: Path, title: str) -> Path:
    """Cumulative distribution of the error per category, with the pi/6 line."""
    plt = _plt()
    e, cats = np.asarray(errors_deg), np.asarray(categories)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    colours = plt.cm.tab20(np.arange(len(CATEGORIES)) / len(CATEGORIES))  # 12 distinct colours
    for c, colour in zip(CATEGORIES, colours):
        m = cats == c
        if m.any():
            x = np.sort(e[m])
            ax.plot(x, np.arange(1, len(x) + 1) / len(x), label=f"{c} ({m.sum()})", color=colour)
    ax.axvline(30, color="k", ls="--", lw=1)
    ax.set_xlim(0, 180)
    ax.set_xlabel("geodesic error (degrees)")
    ax.set_ylabel("fraction of test objects")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def model_figure(renderer, scene, R: np.ndarray, with_mask: bool = False):
    """(H, W, 3) uint8 image of ``scene`` (object frame) seen with object-to-camera rotation R
    on a light background (and its (H, W) bool mask with ``with_mask``)."""
    pose = np.eye(4)
    pose[:3, :3] = R.T
    pose[:3, 3] = R.T @ np.array([0.0, 0.0, GALLERY_DISTANCE])
    h = renderer.height
    f = (h / 2) / np.tan(np.radians(GALLERY_YFOV_DEG) / 2)
    color, depth = renderer.render_intrinsics(scene, pose, f, f, h / 2, h / 2, 0.1, 10.0)
    image = np.where((depth > 0)[..., None], color, 245).astype(np.uint8)
    return (image, depth > 0) if with_mask else image


def gallery(rows: list[dict], path: Path, size: int = 96, backend: str | None = None) -> Path:
    """Best and worst test images of a category: image | model at the predicted pose | at the truth.

    rows: dicts with 'image' (H, W, 3) uint8, 'model' (object-frame trimesh scene),
    'R_pred', 'R_true', 'error', 'label', and optionally 'double_sided' (draw the model's
    faces from both sides: a model made elsewhere, render.scene.model_meshes).
    """
    from PIL import Image

    from bindelta.render.offscreen import OffscreenRenderer
    from bindelta.render.scene import display_scene
    from bindelta.render.sheet import contact_sheet

    tiles, labels = [], []
    scenes = {}
    with OffscreenRenderer(size, size, backend=backend) as r:
        for row in rows:
            key = id(row["model"])
            if key not in scenes:
                scenes[key] = display_scene(row["model"], ambient=0.5, backend=backend,
                                            double_sided=row.get("double_sided", False))
            img = np.asarray(Image.fromarray(row["image"]).resize((size, size)))
            tiles += [img, model_figure(r, scenes[key], row["R_pred"]), model_figure(r, scenes[key], row["R_true"])]
            labels += [f"{row['label']} {row['error']:.0f} deg", "predicted", "ground truth"]
    contact_sheet(tiles, labels, columns=6).save(path)
    return path


def models_figure(summaries: dict, path: Path) -> Path:
    """The paper's Figure 5 style: mean MedErr and mean Acc_pi/6 per model, std error bars."""
    plt = _plt()
    names = list(summaries)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, key, label in ((axes[0], "mederr_deg", "mean MedErr (degrees)"), (axes[1], "acc", "mean Acc_pi/6")):
        v = [summaries[n]["mean"][key] for n in names]
        err = [summaries[n]["mean"].get(key + "_std", 0.0) for n in names]
        ax.bar(range(len(names)), v, yerr=err, color="#c06040", capsize=3)
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
        ax.set_ylabel(label)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def read_training_log(run: Path) -> tuple[list[dict], list[dict]]:
    """(step records, validation records) of ``RUN/metrics.jsonl`` in training order, each
    with ``global_step``. A resumed run wrote the steps after its last checkpoint twice: the
    later line of a step wins. Runs made before the global step was logged get it counted."""
    import json

    path = Path(run) / "metrics.jsonl"
    if not path.is_file():
        return [], []
    steps, vals, order = {}, [], {}
    for line in path.read_text().splitlines():
        try:
            r = json.loads(line)
        except ValueError:
            continue  # a line cut short by a kill
        if "val" in r:
            vals.append(r)
        elif "step" in r and "loss" in r:
            key = (r.get("phase"), r.get("epoch"), r["step"])
            order.setdefault(r.get("phase"), len(order))
            steps[key] = r
    rows = sorted(steps.values(), key=lambda r: (order[r.get("phase")], r.get("epoch", 0), r["step"]))
    for i, r in enumerate(rows):
        r.setdefault("global_step", i)
    seen = {}
    for v in vals:  # a validation repeated after a resume: the later one
        seen[v.get("global_step", len(seen))] = v
    return rows, [seen[k] for k in sorted(seen)]


def _average_validations(run) -> list[dict]:
    """RUN/metrics.jsonl's validations of --average-from's averaged weights (``val_average``)."""
    import json

    path = Path(run) / "metrics.jsonl"
    out = []
    for line in path.read_text().splitlines() if path.is_file() else []:
        if '"val_average"' in line:
            try:
                out.append(json.loads(line))
            except ValueError:
                continue  # a line cut short by a kill
    return out


def _trailing_mean(y: np.ndarray, segment: np.ndarray, k: int) -> np.ndarray:
    """The mean of each value and up to k - 1 before it within its segment (a phase),
    NaN where the term is absent: a loss curve smoothed without mixing phases (cumulative
    sums per segment, so a run of 100,000 steps costs no Python loop over its steps)."""
    out = np.full(len(y), np.nan)
    starts = np.flatnonzero(np.r_[True, segment[1:] != segment[:-1]])
    for a, b in zip(starts, np.r_[starts[1:], len(y)]):  # one pass a phase
        v = y[a:b]
        ok = np.isfinite(v)
        total = np.r_[0.0, np.cumsum(np.where(ok, v, 0.0))]
        count = np.r_[0, np.cumsum(ok)]
        hi = np.arange(1, b - a + 1)
        lo = np.maximum(hi - k, 0)
        n = count[hi] - count[lo]
        with np.errstate(invalid="ignore", divide="ignore"):
            out[a:b] = np.where(n > 0, (total[hi] - total[lo]) / n, np.nan)
    return out


#: step-record keys that are not loss terms
_NOT_TERMS = ("phase", "model", "epoch", "step", "global_step", "lr", "img_per_s", "alpha", "regression")


def training_figure(runs: dict, path: Path) -> Path | None:
    """Training curves of one run or several (``runs``: {name: run folder}): above, each
    loss term (one run) or the total loss (several) against the step, the warm-up phase
    shaded, the learning rate on a second axis (one run); below, the validation MedErr.
    None when no run has a metrics.jsonl."""
    plt = _plt()
    logs = {name: read_training_log(run) for name, run in runs.items()}
    logs = {k: v for k, v in logs.items() if v[0]}
    if not logs:
        return None
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.4), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    one = len(logs) == 1
    for name, (steps, vals) in logs.items():
        x = np.array([r["global_step"] for r in steps])
        terms = ([k for k in dict.fromkeys(k for r in steps for k in r)
                  if k not in _NOT_TERMS and isinstance(steps[-1].get(k, steps[0].get(k)), (int, float))]
                 if one else ["loss"])
        phase = np.array([str(r.get("phase")) for r in steps])
        for term in terms:
            y = np.array([r.get(term, np.nan) for r in steps], dtype=float)
            top.plot(x, _trailing_mean(y, phase, max(1, len(y) // 100)), lw=1.2, label=term if one else name)
        if vals:
            bottom.plot([v["global_step"] for v in vals], [v["mederr_deg"] for v in vals], "o-", ms=4,
                        label=f"{name} ({vals[-1]['val']})")
        for v in _average_validations(runs[name]):  # train --average-from: the averaged weights, a star
            bottom.plot([v["global_step"]], [v["mederr_deg"]], "*", ms=11,
                        label=f"{name}, the mean of the last {v['steps_averaged']} steps' weights")
        warm = [r["global_step"] for r in steps if r.get("phase") == "init"]
        if warm:
            for ax in (top, bottom):
                ax.axvspan(min(warm), max(warm) + 1, color="#e8e0c8", alpha=0.6, lw=0,
                           label="warm-up" if ax is top and name == next(iter(logs)) else None)
        if one:
            lr_ax = top.twinx()
            lr_ax.plot(x, [r.get("lr", np.nan) for r in steps], color="#999999", lw=1, ls="--")
            lr_ax.set_ylabel("learning rate (dashed)")
    top.set_ylabel("loss")
    top.set_yscale("log")
    top.legend(loc="upper right", fontsize=8)
    bottom.set_ylabel("validation MedErr (degrees)")
    bottom.set_xlabel("optimiser step")
    if bottom.lines:
        bottom.legend(loc="upper right", fontsize=8)
    else:
        bottom.text(0.5, 0.5, "no validation during training", ha="center", va="center", transform=bottom.transAxes)
    fig.suptitle(next(iter(logs)) if one else "training")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
