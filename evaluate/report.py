"""A markdown report of evaluated runs: the paper-style tables beside two references that
say what the numbers mean (:mod:`bindelta.evaluate.reference`), and the pictures."""
from __future__ import annotations

import json
import os
from pathlib import Path

from bindelta.errors import BindeltaError
from bindelta.evaluate.metrics import format_table, table_rows
from bindelta.evaluate.reference import constant_guess_reference, random_pose_reference, training_rotations


class ReportError(BindeltaError):
    """A report cannot be written (one line)."""


def _run_config(run: Path) -> dict:
    for folder in [run, *sorted(run.glob("trial-*"))]:
        if (folder / "config.json").is_file():
            return json.loads((folder / "config.json").read_text())
    raise ReportError(f"{run}: no config.json (is it a bindelta train run folder?)")


def references(run: Path, split: str, training: dict | None = None) -> dict:
    """{'random': summary, 'constant': summary} on the test set of ``run``'s evaluation;
    ``training``: the run's training rotations when already read (:func:`run_training_rotations`)."""
    predictions = run / f"eval-{split}" / "predictions.jsonl"
    if training is None:
        training = run_training_rotations(run)
    return {"random": random_pose_reference(predictions), "constant": constant_guess_reference(predictions, training)}


def run_training_rotations(run: Path) -> dict:
    """{category: (N, 3, 3)} the rotations ``run`` trained on (read from its data on disk)."""
    return training_rotations(_run_config(Path(run)))


def margin_line(name: str, mean: dict, refs: dict) -> str:
    """One line: the run's means against both references, with the ratios."""
    c, r = refs["constant"]["mean"], refs["random"]["mean"]
    ratio = c["mederr_deg"] / max(mean["mederr_deg"], 1e-9)
    versus = (f"{ratio:.1f}x lower" if ratio >= 1 else
              f"{1 / ratio:.1f}x higher: no better than ignoring the image")
    return (f"- {name}: mean MedErr {mean['mederr_deg']:.1f} degrees against {c['mederr_deg']:.1f} for the best "
            f"image-independent guess ({versus}) and "
            f"{r['mederr_deg']:.1f} for a random rotation; mean Acc_pi/6 {mean['acc']:.3f} against {c['acc']:.3f} "
            f"and {r['acc']:.3f}.")


def write_report(runs: list, split: str, out: str | Path, commands: list[str] | None = None) -> tuple[Path, list[str]]:
    """Write ``out`` (markdown) for runs evaluated on ``split`` (RUN/eval-SPLIT/); returns
    (the file, each run's margin line against the references)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"# bindelta report: {split}", ""]
    if commands:
        lines += ["Made by:", "", "```", *commands, "```", ""]
    refs = None
    means = {}
    for run in map(Path, runs):
        ev = run / f"eval-{split}"
        metrics_path = ev / "metrics.json"
        if not metrics_path.is_file():
            raise ReportError(f"{metrics_path}: missing; run first: bindelta eval --split {split} --checkpoint {run}")
        m = json.loads(metrics_path.read_text())
        if refs is None:
            refs = references(run, split)
        header, rows = table_rows(m)
        n = sum(v["n"] for v in m["per_category"].values())
        lines += [f"## {m['model']} ({run}, {m.get('trials', 1)} trial(s), {n} test objects)", "",
                  format_table(header, rows, markdown=True)]
        rel = lambda p: os.path.relpath(p, out.parent)  # noqa: E731
        lines += [f"![per category]({rel(ev / 'per_category.png')})", "", f"![error CDF]({rel(ev / 'error_cdf.png')})", ""]
        curves = ev / "training.png"
        if not curves.is_file():  # an evaluation made before eval drew it
            from bindelta.evaluate.plots import training_figure

            curves = training_figure({m["model"]: run}, out.parent / f"training_{m['model']}.png")
        if curves:
            lines += ["Training (each loss term and the validation MedErr against the step; warm-up shaded):", "",
                      f"![training]({rel(curves)})", ""]
        galleries = sorted(ev.glob("gallery_*.png"))
        if galleries:
            lines += ["Best and worst test images (image, model at the predicted pose, at the true pose):", ""]
            lines += [f"![{g.stem}]({rel(g)})" for g in galleries[:12]] + [""]
        means[m["model"]] = m["mean"]
    for key, title in (("constant", "the best image-independent guess: per category, the training pose with the "
                                    "smallest median error to the training poses, for every test object"),
                       ("random", "a uniformly random rotation for every test object")):
        header, rows = table_rows(refs[key])
        lines += [f"## Reference: {title}", "", format_table(header, rows, markdown=True)]
    margins = [margin_line(n, mean, refs) for n, mean in means.items()]
    lines += ["## Against the references", ""] + margins
    out.write_text("\n".join(lines) + "\n")
    return out, margins
