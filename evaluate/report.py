"""A markdown report of evaluated runs: the paper-style tables, a random-pose reference, pictures."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from bindelta.evaluate.metrics import angle_errors_deg, format_table, summarize, table_rows


def random_pose_reference(predictions: Path, seed: int = 0) -> dict:
    """The metrics of rotations drawn uniformly on SO(3) against the same test set."""
    from scipy.spatial.transform import Rotation

    rows = [json.loads(line) for line in predictions.read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r.get("trial", 0) == 0]
    R_true = np.array([r["rotation_gt"] for r in rows])
    R_rand = Rotation.random(len(rows), random_state=seed).as_matrix()
    return summarize(angle_errors_deg(R_rand, R_true), [r["category"] for r in rows])


def write_report(runs: list, split: str, out: str | Path, commands: list[str] | None = None) -> Path:
    """Write ``out`` (markdown) for runs evaluated on ``split`` (RUN/eval-SPLIT/)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# bindelta report: {split}", ""]
    if commands:
        lines += ["Made by:", "", "```", *commands, "```", ""]
    reference = None
    means = {}
    for run in runs:
        ev = Path(run) / f"eval-{split}"
        metrics_path = ev / "metrics.json"
        if not metrics_path.is_file():
            raise FileNotFoundError(f"{metrics_path}: missing; run first: bindelta eval --split {split} --checkpoint {run}")
        m = json.loads(metrics_path.read_text())
        if reference is None:
            reference = random_pose_reference(ev / "predictions.jsonl")
        header, rows = table_rows(m)
        n = sum(v["n"] for v in m["per_category"].values())
        lines += [f"## {m['model']} ({run}, {m.get('trials', 1)} trial(s), {n} test objects)", "",
                  format_table(header, rows, markdown=True)]
        rel = lambda p: os.path.relpath(p, out.parent)  # noqa: E731
        lines += [f"![per category]({rel(ev / 'per_category.png')})", "", f"![error CDF]({rel(ev / 'error_cdf.png')})", ""]
        galleries = sorted(ev.glob("gallery_*.png"))
        if galleries:
            lines += ["Best and worst test images (image, model at the predicted pose, at the true pose):", ""]
            lines += [f"![{g.stem}]({rel(g)})" for g in galleries[:12]] + [""]
        means[m["model"]] = m["mean"]
    header, rows = table_rows(reference)
    lines += ["## Reference: a uniformly random rotation for every test object", "",
              format_table(header, rows, markdown=True)]
    lines += ["## Against the random reference", ""]
    for name, mean in means.items():
        lines.append(f"- {name}: mean MedErr {mean['mederr_deg']:.1f} degrees vs {reference['mean']['mederr_deg']:.1f} "
                     f"random ({reference['mean']['mederr_deg'] - mean['mederr_deg']:.1f} lower); mean Acc_pi/6 "
                     f"{mean['acc']:.3f} vs {reference['mean']['acc']:.3f} random "
                     f"({mean['acc'] / max(reference['mean']['acc'], 1e-9):.1f}x).")
    out.write_text("\n".join(lines) + "\n")
    return out
