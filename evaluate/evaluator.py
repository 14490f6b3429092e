"""`bindelta eval`: a run's checkpoints on a test split, in the paper's terms.

Splits: ``pascal-val`` (Pascal3D+ root; the standard test filters) and ``rendered``
(a DATA folder; the held-out models by default). A run folder holding ``trial-k/``
runs is evaluated per trial and summarised as mean +- std across trials.

Written to ``--out`` (default RUN/eval-{split}/): ``metrics.json`` (per category n,
MedErr, Acc_pi/6; the means; per trial), ``table.md``, ``table.csv``,
``predictions.jsonl`` (one line per test sample and trial: id, category, rotation,
rotation_gt, error, and for bin models the top-k bins with probabilities and refined
rotations), and PNGs: per-category bars, error CDFs, best/worst galleries.
"""
from __future__ import annotations

import csv
import errno
import io
import json
import logging
from pathlib import Path

import numpy as np
import torch

from bindelta import CATEGORIES
from bindelta.errors import BindeltaError, BindeltaFailure
from bindelta.evaluate.metrics import (angle_errors_deg, authors_errors_deg, combine_trials, flip_note, format_table, summarize,
                                       table_rows)
from bindelta.evaluate.paper_tables import CITATION, paper_row

log = logging.getLogger(__name__)


class EvaluationError(BindeltaError):
    """The evaluation cannot run (one line)."""


class EvaluationFailure(EvaluationError, BindeltaFailure):
    """The evaluation ran and could not write its results (a full disk, a read-only folder): exit 1."""


#: ``eval --which``: the checkpoint file of a run folder
WHICH = {"last": "checkpoint.pt", "best": "best.pt"}
#: ``eval --tta``: none, the paper's prediction from the image; mirror, the image and its
#: left-right mirror image pooled (bindelta.train.predict.predict_mirrored; not the paper's)
TTA = ("none", "mirror")


def find_trials(run: str | Path, which: str = "last") -> list[Path]:
    """The checkpoints to evaluate: RUN's own, or its trial-k folders' (``which``: last is
    checkpoint.pt, the end of training; best is best.pt, the lowest validation MedErr)."""
    if which not in WHICH:
        raise EvaluationError(f"--which {which!r}: use last or best")
    run, name = Path(run), WHICH[which]
    if (run / name).is_file():
        return [run / name]
    trials = sorted(p / name for p in run.glob("trial-*") if (p / name).is_file())
    if not trials:
        hint = ("best.pt is written by runs that validate during training (train --val)" if which == "best"
                else "train with: bindelta train")
        raise EvaluationError(f"{run}: no {name} and no trial-*/{name} ({hint})")
    return trials


def left_out_lines(left: dict) -> list[str]:
    """One line per kind of test object an evaluation left out, with its count (empty: none)."""
    lines = []
    if left.get("categories"):
        n = sum(left["categories"].values())
        per = ", ".join(f"{c} {k}" for c, k in left["categories"].items())
        lines.append(f"left out {n} test objects of categories this run has no heads for ({per})")
    if left.get("unreadable"):
        lines.append(f"left out {len(left['unreadable'])} images or annotations that could not be read (named in "
                     f"metrics.json, left_out.unreadable)")
    return lines


def test_set(split: str, root, size: int, models: str = "test", keep_difficult: bool = False, categories=None):
    """(dataset, per-sample info dicts with id, category and the CAD model to draw, what was
    left out: {categories: {category: objects the run has no heads for}, unreadable: [lines]})."""
    run_cats = list(categories or CATEGORIES)
    others = [c for c in CATEGORIES if c not in run_cats]
    if split == "pascal-val":
        from bindelta.data.datasets import Pascal3DCrops
        from bindelta.data.pascal3d import Pascal3DError, load_split

        try:
            res = load_split(root, "pascal-val", run_cats, keep_difficult=keep_difficult)
            # the root's objects of other categories: counted, so that leaving them out is said
            rest = load_split(root, "pascal-val", others, keep_difficult=keep_difficult).samples if others else []
        except Pascal3DError as exc:
            raise EvaluationError(str(exc)) from exc
        counts = {c: sum(1 for s in rest if s.category == c) for c in others}
        left = {"categories": {c: k for c, k in counts.items() if k}, "unreadable": list(res.skipped)}
        info = [{"id": s.id, "category": s.category, "model": None} for s in res.samples]
        return Pascal3DCrops(res.samples, size, train=False), info, left
    if split == "rendered":
        from bindelta.data.datasets import RenderedImages
        from bindelta.data.rendered import RenderedDataError, load_rendered
        from bindelta.shards import ShardError, categories_present, read_manifest

        present = categories_present(root, run_cats)
        if not present:
            raise EvaluationError(f"{root}: no rendered data of the checkpoint's categories "
                                  f"(DATA/{{category}}/manifest.json)")
        try:
            samples = load_rendered(root, present, models=models)
        except RenderedDataError as exc:
            raise EvaluationError(str(exc)) from exc
        models_of = {}  # (category, model id) -> (mesh path, the frame it was rendered in)
        for c in {s.category for s in samples}:
            m = read_manifest(Path(root) / c)
            models_of.update({(c, k): (v.path, v.frame or None) for k, v in m.models.items()})
        info = [dict(zip(("id", "category", "model_id", "model", "frame"),
                         (s.id, s.category, s.model_id, *models_of.get((s.category, s.model_id), (None, None)))))
                for s in samples]
        left = {"categories": {}, "unreadable": []}
        for c in categories_present(root, others):
            try:
                m = read_manifest(Path(root) / c)
            except ShardError:  # a category this run does not use: its count is unknown, not an error
                m = None
            left["categories"][c] = m.count if m else 0
        return RenderedImages(samples, size), info, left
    raise EvaluationError(f"unknown --split {split!r}; use pascal-val or rendered")


def run_inference(net, spec, dic, dataset, batch: int = 64, top_k: int = 3, device: str = "cpu", tta: str = "none",
                  members: tuple = ()):
    """(R_pred (N, 3, 3), R_true (N, 3, 3), top-k list or None) over the dataset (the same
    inference as validation during training: :func:`bindelta.train.validation.predict_all`;
    ``tta`` one of TTA; ``members`` an ensemble's other (net, dic) pairs, pooled)."""
    from bindelta.train.validation import predict_all

    R_pred, R_true, _, tops = predict_all(net, spec, dic, dataset, batch, device, top_k, mirror=tta == "mirror",
                                          members=members)
    return R_pred, R_true, tops


#: the files ``eval`` writes into its folder (besides the PNGs)
EVAL_FILES = ("metrics.json", "table.md", "table.csv", "predictions.jsonl")


def _ours(folder: Path) -> bool:
    """Whether ``folder`` holds an evaluation bindelta wrote (its metrics.json is of our kind)."""
    try:
        m = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(m, dict) and {"split", "model", "per_trial"} <= set(m)


def check_output_folder(out: Path, names, overwrite: bool) -> None:
    """EvaluationError (one line) before any work when ``out`` is a file, or would have files of
    the user's replaced: each of ``names`` already there must be bindelta's (listed in the
    folder's outputs, or the folder an evaluation of ours), unless ``overwrite``."""
    from bindelta.errors import check_output

    if out.is_symlink() and not out.exists():
        raise EvaluationError(f"--out {out}: a symlink that leads nowhere (or loops); give a folder")
    if out.exists() and not out.is_dir():
        raise EvaluationError(f"--out {out}: exists and is not a folder; give a folder for the evaluation")
    if _ours(out):
        return
    for name in names:
        try:
            check_output(out / name, "--out", overwrite=overwrite)
        except BindeltaError as exc:
            raise EvaluationError(str(exc)) from exc


def _write(path: Path, text: str) -> None:
    """Write one output file and list it as bindelta's; a full disk or a read-only folder is one
    line (exit 1), and no half-written file is left behind."""
    from bindelta.errors import record_output

    try:
        path.write_text(text)
        record_output(path)
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            path.unlink(missing_ok=True)
        raise EvaluationFailure(f"{path}: cannot write it ({exc.strerror}); free space or give another --out") from None


def evaluate_run(run, split: str, root, out=None, models: str = "test", keep_difficult: bool = False,
                 batch: int = 64, top_k: int = 3, device: str | None = None, pictures: bool = True,
                 overwrite: bool = False, which: str = "last", tta: str = "none", ensemble=()) -> dict:
    """Evaluate every trial of ``run``; returns the metrics dict (also written to ``out``).
    Each trial's mean line and the test set's left-out counts are logged (INFO).

    overwrite: replace files in ``out`` that bindelta did not write (refused otherwise).
    which: last (checkpoint.pt) or best (best.pt), :func:`find_trials`.
    tta: none (the paper's prediction) or mirror (TTA: the image and its mirror image pooled).
    ensemble: other run folders of the same model (e.g. other training seeds): each trial's
    answers are pooled with all of theirs (:func:`ensemble_members`; not the paper's)."""
    device = device or ("cuda" if torch.cuda.is_available() else "cpu")
    models = None if models == "all" else models
    if batch < 1 or top_k < 1:
        raise EvaluationError(f"--batch and --top-k must be at least 1 (got {batch}, {top_k})")
    if split not in ("pascal-val", "rendered"):
        raise EvaluationError(f"unknown --split {split!r}; use pascal-val or rendered")
    if tta not in TTA:
        raise EvaluationError(f"--tta {tta!r}: use {' or '.join(TTA)}")
    if split == "rendered" and root is None:
        raise EvaluationError("--split rendered needs --root DATA (the folder bindelta render wrote)")
    trials = find_trials(run, which)
    out = Path(out) if out else Path(run) / (f"eval-{split}" + ("-best" if which == "best" else ""))
    _prepare_out(out, overwrite)
    members, member_files = ensemble_members(ensemble, which, device)
    per_trial, pred_lines, model_name, gallery_rows, resolved = [], [], None, None, {}
    sets: dict = {}  # trials of one run share their test set: read once
    for k, trial in enumerate(trials):
        net, dic, cfg = _load_trial(trial, device)
        model_name, resolved = cfg["model"], cfg.get("resolved") or {}
        check_members(trial, cfg, members)
        summary, lines, rows, left_out = _evaluate_trial(k, net, dic, cfg, sets, split, root, models,
                                                         keep_difficult, batch, top_k, device, tta,
                                                         tuple((m, d) for m, d, _ in members))
        per_trial.append({"run": str(trial.parent), **summary})
        pred_lines += lines
        gallery_rows = gallery_rows or rows
        log.info("%s: mean MedErr %.2f deg, Acc_pi/6 %.4f on %d %s objects", trial.parent if which == "last" else trial,
                 summary["mean"]["mederr_deg"], summary["mean"]["acc"], len(rows[4]), split)
    metrics, combined = _combine(per_trial, split, model_name, run, resolved, left_out)
    metrics["tta"] = tta
    if member_files:
        metrics["ensemble"] = member_files
    _write_results(out, metrics, combined, pred_lines, split, model_name, len(per_trial), left_out)
    metrics["table"] = format_table(*table_rows(combined, metrics["paper"],
                                                combined["authors_convention"] if split == "pascal-val" else None))
    if pictures:
        _pictures(out, model_name, split, combined, gallery_rows, trials[0].parent)
    return metrics


def ensemble_members(runs, which: str, device: str) -> tuple[list, list[str]]:
    """([(net, dic, cfg)], their checkpoint files) of ``eval --ensemble``: every trial of each
    run folder (:func:`find_trials`), loaded as the evaluated run's own."""
    members, files = [], []
    for run in runs:
        for trial in find_trials(run, which):
            members.append(_load_trial(trial, device))
            files.append(str(trial))
    return members, files


def check_members(trial: Path, cfg: dict, members: list) -> None:
    """EvaluationError (one line) unless every ensemble member is the trial's model, trained
    at its input size on its categories (their answers are pooled image by image)."""
    def key(c: dict) -> tuple:
        return c["model"], c["size"], tuple(c.get("categories", CATEGORIES))

    for _, _, c in members:
        if key(c) != key(cfg):
            raise EvaluationError(f"--ensemble: a {c['model']} at {c['size']} px on {len(key(c)[2])} categories "
                                  f"cannot be pooled with {trial} ({cfg['model']} at {cfg['size']} px on "
                                  f"{len(key(cfg)[2])}); give runs of the same model, size and categories")


def _prepare_out(out: Path, overwrite: bool) -> None:
    """Refuse files in ``out`` that bindelta did not write (unless ``overwrite``), and check
    that the folder can be written before any work."""
    check_output_folder(out, EVAL_FILES + ("per_category.png", "error_cdf.png", "training.png"), overwrite)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".bindelta-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise EvaluationFailure(f"--out {out}: cannot write there ({exc.strerror}); give another folder") from None


def _load_trial(trial: Path, device: str):
    """(net, dictionary, config) of a trial's checkpoint; a damaged file stays exit 1."""
    from bindelta.train.checkpoint import CheckpointCorrupt, CheckpointError, load_model

    try:
        return load_model(trial, device)
    except CheckpointCorrupt:
        raise  # exit 1: the work's own file is damaged
    except CheckpointError as exc:
        raise EvaluationError(str(exc)) from exc


def _evaluate_trial(k: int, net, dic, cfg: dict, sets: dict, split: str, root, models, keep_difficult: bool,
                    batch: int, top_k: int, device: str, tta: str = "none",
                    members: tuple = ()) -> tuple[dict, list[str], tuple, dict]:
    """(summary, prediction lines, gallery rows, left-out counts) of trial ``k`` on its test
    set (read into ``sets`` the first time its size and categories are met)."""
    key = (cfg["size"], tuple(cfg.get("categories", CATEGORIES)))
    if key not in sets:
        sets[key] = test_set(split, root, key[0], models, keep_difficult, list(key[1]))
        for line in left_out_lines(sets[key][2]):
            log.info("%s", line)
    dataset, info, left_out = sets[key]
    if len(dataset) == 0:
        raise EvaluationError(f"no {split} test samples for the checkpoint's categories")
    R_pred, R_true, tops = run_inference(net, net.spec, dic, dataset, batch, top_k, device, tta, members)
    errors = angle_errors_deg(R_pred, R_true)
    cats = [i["category"] for i in info]
    # rendered test sets also per model (the real-CAD development set is read per model)
    summary = summarize(errors, cats, [i["model_id"] for i in info] if split == "rendered" else None)
    # the same predictions, errors computed with the authors' R = Rz(theta) Rx(e) Rz(a)
    summary["authors_convention"] = summarize(authors_errors_deg(R_pred, R_true), cats)
    lines = []
    for i, meta in enumerate(info):
        line = {"trial": k, "id": meta["id"], "category": meta["category"], "rotation": np.round(R_pred[i], 6).tolist(),
                "rotation_gt": np.round(R_true[i], 6).tolist(), "error_deg": round(float(errors[i]), 4)}
        if tops:
            line["top_k"] = tops[i]
        lines.append(json.dumps(line))
    return summary, lines, (dataset, info, R_pred, R_true, errors), left_out


def _combine(per_trial: list[dict], split: str, model_name: str, run, resolved: dict, left_out: dict):
    """(metrics.json's dict, the trials combined: mean +- std over trials)."""
    combined = combine_trials(per_trial) if len(per_trial) > 1 else {**per_trial[0], "trials": 1}
    if len(per_trial) > 1 and "per_model" in per_trial[0]:
        combined["per_model"] = per_trial[0]["per_model"]  # (the first trial's; per_trial holds each)
    combined.pop("run", None)
    authors = [t["authors_convention"] for t in per_trial]
    combined["authors_convention"] = combine_trials(authors) if len(authors) > 1 else authors[0]
    # the published row trained with the run's K and alpha (Table 1, or an ablation row)
    paper = paper_row(model_name, resolved.get("K"), resolved.get("alpha")) if split == "pascal-val" else None
    metrics = {"split": split, "model": model_name, "run": str(run), "per_trial": per_trial, **combined,
               "left_out": left_out,
               "K": resolved.get("K"), "alpha": resolved.get("alpha"),
               "paper": ({"citation": CITATION, **paper} if paper else None)}
    return metrics, combined


def _write_results(out: Path, metrics: dict, combined: dict, pred_lines: list[str], split: str, model_name: str,
                   trials: int, left_out: dict) -> None:
    """metrics.json, table.md (with its notes), table.csv and predictions.jsonl."""
    _write(out / "metrics.json", json.dumps(metrics, indent=1) + "\n")
    header, rows = table_rows(combined, metrics["paper"], combined["authors_convention"] if split == "pascal-val" else None)
    notes = "".join(f"\n{line}.\n" for line in [flip_note(combined)] + left_out_lines(left_out) if line)
    tta = " with --tta mirror (the image and its mirror image pooled; not the paper's prediction)" \
        if metrics.get("tta") == "mirror" else ""
    if metrics.get("ensemble"):
        tta += f", pooled with {len(metrics['ensemble'])} more model(s) (--ensemble: {', '.join(metrics['ensemble'])})"
    _write(out / "table.md", f"{model_name} on {split} ({trials} trial(s)){tta}\n\n"
           + format_table(header, rows, markdown=True) + notes)
    buf = io.StringIO()
    csv.writer(buf).writerows([header] + rows)
    _write(out / "table.csv", buf.getvalue())
    _write(out / "predictions.jsonl", "\n".join(pred_lines) + "\n")


def _pictures(out: Path, model_name: str, split: str, summary: dict, rows, run: Path) -> None:
    """per_category.png, error_cdf.png, a gallery per category and (from the run's
    metrics.jsonl) training.png: the loss terms and the validation MedErr against the step."""
    from bindelta.assets.library import default_model_path
    from bindelta.assets.loaders import load_model as load_cad
    from bindelta.evaluate.plots import category_bars, error_cdf, gallery, training_figure

    dataset, info, R_pred, R_true, errors = rows
    cats = [i["category"] for i in info]
    category_bars(summary, out / "per_category.png", f"{model_name} on {split}")
    error_cdf(errors, cats, out / "error_cdf.png", f"{model_name} on {split}: error CDF")
    cad_cache: dict = {}
    from bindelta.assets.library import in_library

    def cad(meta):
        key = meta["model"] or meta["category"]
        if key not in cad_cache:
            path = meta["model"] or str(default_model_path(meta["category"]))
            cad_cache[key] = load_cad(path, frame=meta.get("frame") if meta["model"] else "pascal3d").scene
        return cad_cache[key]

    for c in sorted(set(cats)):
        idx = [i for i in range(len(cats)) if cats[i] == c]
        order = sorted(idx, key=lambda i: errors[i])
        pick = order[:4] + [i for i in order[-4:] if i not in order[:4]]
        gallery_rows = []
        for i in pick:
            img = dataset[i]["image"].numpy().transpose(1, 2, 0)  # uint8 RGB
            gallery_rows.append({"image": img, "model": cad(info[i]), "double_sided": bool(info[i].get("model")) and
                                 not in_library(info[i]["model"]),  # models made elsewhere: both sides (render.scene)
                                 "R_pred": R_pred[i], "R_true": R_true[i], "error": float(errors[i]),
                                 "label": "best" if i in order[:4] else "worst"})
        gallery(gallery_rows, out / f"gallery_{c}.png")
    from bindelta.errors import record_output

    written = ["per_category.png", "error_cdf.png"] + [f"gallery_{c}.png" for c in sorted(set(cats))]
    if training_figure({model_name: run}, out / "training.png"):
        written.append("training.png")
    for name in written:
        record_output(out / name)


def compare_runs(runs: list, split: str, out=None, overwrite: bool = False) -> str:
    """One table across models from each RUN/eval-{split}/metrics.json (mean +- std over trials).

    out: also write compare_mederr_deg.md, compare_acc.md, models.png and training.png (every
    run's training loss and validation MedErr overlaid) there (files of the user's are
    refused, unless ``overwrite``)."""
    from bindelta.errors import check_output, record_output
    from bindelta.evaluate.metrics import SHORT, _cell

    if out:
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise EvaluationError(f"--out {out}: exists and is not a folder; give a folder for the comparison")
        for name in ("compare_mederr_deg.md", "compare_acc.md", "models.png", "training.png"):
            try:
                check_output(out / name, "--out", overwrite=overwrite)
            except BindeltaError as exc:
                raise EvaluationError(str(exc)) from exc

    summaries, folders = {}, {}
    for run in runs:
        path = Path(run) / f"eval-{split}" / "metrics.json"
        if not path.is_file():
            raise EvaluationError(f"{path}: missing; run first: bindelta eval --split {split} --checkpoint {run}")
        m = json.loads(path.read_text())
        name = m["model"] if m["model"] not in summaries else f"{m['model']} ({run})"
        summaries[name] = m
        logs = [Path(run) / "metrics.jsonl"] + sorted(Path(run).glob("trial-*/metrics.jsonl"))
        folders[name] = next((p.parent for p in logs if p.is_file()), Path(run))  # trials: the first's curves
    cats = [c for c in CATEGORIES if all(c in m["per_category"] for m in summaries.values())]
    header = ["model"] + [SHORT.get(c, c) for c in cats] + ["Mean"]
    text = []
    for title, key, fmt, mfmt in (("MedErr (degrees)", "mederr_deg", ".1f", ".2f"), ("Acc_pi/6", "acc", ".2f", ".4f")):
        rows = [[n] + [_cell(m["per_category"][c], key, fmt) for c in cats] + [_cell(m["mean"], key, mfmt)]
                for n, m in summaries.items()]
        text.append(f"{title} on {split}\n" + format_table(header, rows))
        if out:
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise EvaluationFailure(f"--out {out}: cannot write there ({exc.strerror})") from None
            _write(out / f"compare_{key}.md", format_table(header, rows, markdown=True))
    if out:
        from bindelta.evaluate.plots import models_figure, training_figure

        models_figure(summaries, out / "models.png")
        record_output(out / "models.png")
        if training_figure(folders, out / "training.png"):
            record_output(out / "training.png")
    return "\n".join(text)
