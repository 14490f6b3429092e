"""Does a trained model read an image and its mirror image as mirrored poses?

    .venv/bin/python benchmarks/mirror_consistency.py --checkpoint runs/transfer/M_G+ \\
        --data runs/transfer/test-library runs/transfer/test-real-prior runs/transfer/test-real-azimuth \\
        [--results benchmarks/results] [--name mirror_consistency] [--note "..."]

For every render of each ``--data`` folder (bindelta render output, every model in it), the
checkpoint predicts the pose of the image and of the image flipped left-right; the second
answer is mirrored back (R -> S R S, S = diag(-1, 1, 1): the viewpoint (a, e, theta) ->
(-a, e, -theta), geometry.flip_rotation). For a left-right symmetric object the two answers
should agree. Writes ``RESULTS/NAME.{md,json}``: per category (library folders, whose models
are many) or per model (folders of real models), the MedErr of each answer, its flip share
(errors above 150 degrees), the share of renders whose two answers lie more than 90
degrees apart, and the MedErr and flip share of the two pooled as ``eval --tta mirror``
pools them (train/predict.py predict_mirrored), here for every category, boats too (eval
leaves boats to the image alone: this column is what says why).

Why (issue 23): the development set's OpenMATERIAL coupe, rendered in colours after its
material names (Paint_Red, Rubber_Black, Glass: its glTF gives them none), was read from the
wrong end in most views of its right side and in few of its left (stop 49, a diagnostic
outside the repository), as if the model's answer depended on the image's handedness; this
measures how far that holds for every model and category. A carrier, whose island stands on
one side, need not agree with its mirror image. (Mirroring half the training renders did
not make the answers agree more: docs/synthetic-to-real.md, "Mirrored renders".)
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from provenance import commit, machine  # noqa: E402

#: two answers further apart than this (degrees) disagree
DISAGREE_DEG = 90.0


def summarise(R: np.ndarray, R_mirror: np.ndarray, R_true: np.ndarray, groups: list[str],
              R_pooled: np.ndarray | None = None) -> dict:
    """{group: {n, mederr_deg, mederr_mirror_deg, flip, flip_mirror, disagree[, mederr_pooled_deg,
    flip_pooled]}} of predictions R, mirrored-back predictions R_mirror and pooled predictions
    R_pooled (N, 3, 3) against R_true, grouped by ``groups`` (N,)."""
    from bindelta.train.validation import angle_errors_deg

    e, em, apart = angle_errors_deg(R, R_true), angle_errors_deg(R_mirror, R_true), angle_errors_deg(R, R_mirror)
    ep = angle_errors_deg(R_pooled, R_true) if R_pooled is not None else None
    out = {}
    for g in sorted(set(groups)):
        k = np.asarray([x == g for x in groups])
        out[g] = {"n": int(k.sum()), "mederr_deg": float(np.median(e[k])), "mederr_mirror_deg": float(np.median(em[k])),
                  "flip": float(np.mean(e[k] > 150)), "flip_mirror": float(np.mean(em[k] > 150)),
                  "disagree": float(np.mean(apart[k] > DISAGREE_DEG))}
        if ep is not None:
            out[g].update(mederr_pooled_deg=float(np.median(ep[k])), flip_pooled=float(np.mean(ep[k] > 150)))
    return out


class _Mirrored:
    """A test set whose images are flipped left-right (labels as they are)."""

    def __init__(self, dataset):
        self.dataset = dataset

    def __len__(self):
        return len(self.dataset)

    def __getitem__(self, index):
        item = dict(self.dataset[index])
        item["image"] = item["image"].flip(-1)
        return item


def predict_both(checkpoint: Path, data: Path):
    """(R, R_mirror, R_true (N, 3, 3), per-render group: the category for the bundled library's
    models (many a category), else the model id, R_pooled (N, 3, 3)), by the inference of
    validation and eval (bindelta.train.validation.predict_all) on the images, on their mirror
    images, and pooled as eval --tta mirror pools them, every category included."""
    from bindelta.assets.library import in_library
    from bindelta.evaluate.evaluator import _load_trial, find_trials, test_set
    from bindelta.geometry import flip_rotation
    from bindelta.train.validation import predict_all

    net, dic, cfg = _load_trial(find_trials(checkpoint)[0], "cpu")
    dataset, info, _ = test_set("rendered", data, cfg["size"], models=None, categories=cfg.get("categories"))
    R, R_true, _, _ = predict_all(net, net.spec, dic, dataset)
    R_on_mirror = predict_all(net, net.spec, dic, _Mirrored(dataset))[0]
    R_pooled = predict_all(net, net.spec, dic, dataset, mirror=True, mirror_asymmetric=())[0]
    library = all(i["model"] and in_library(i["model"]) for i in info)
    groups = [i["category"] if library else i["model_id"] for i in info]
    return R, flip_rotation(R_on_mirror), R_true, groups, R_pooled


def write(results: Path, name: str, checkpoint: Path, figures: dict, note: str) -> None:
    lines = ["# Mirror consistency: an image and its mirror image", "",
             f"Command: `python benchmarks/mirror_consistency.py --checkpoint {checkpoint} --data {' '.join(figures)}`", "",
             f"Commit: {commit()}", "", f"Machine: {machine()}", "", *([note, ""] if note else []),
             "Per render: the pose predicted on the image, and on the image flipped left-right mirrored back "
             "((a, e, theta) -> (-a, e, -theta)). flip: errors above 150 degrees; disagree: the two answers more than "
             f"{DISAGREE_DEG:.0f} degrees apart; pooled: the two pooled as `bindelta eval --tta mirror` pools them, "
             "here for every category (eval leaves boats to the image alone).", ""]
    for data, rows in figures.items():
        lines += [f"## {data}", "", "| | n | MedErr | flip | MedErr, mirrored back | flip | disagree | MedErr, pooled | "
                  "flip |", "|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {g} | {r['n']} | {r['mederr_deg']:.1f} | {100 * r['flip']:.0f}% | {r['mederr_mirror_deg']:.1f} | "
                  f"{100 * r['flip_mirror']:.0f}% | {100 * r['disagree']:.0f}% | {r['mederr_pooled_deg']:.1f} | "
                  f"{100 * r['flip_pooled']:.0f}% |" for g, r in rows.items()]
        lines.append("")
    results.mkdir(parents=True, exist_ok=True)
    (results / f"{name}.md").write_text("\n".join(lines))
    (results / f"{name}.json").write_text(json.dumps({"checkpoint": str(checkpoint), "commit": commit(), "note": note,
                                                      "per_folder": figures}, indent=1) + "\n")
    print("\n".join(lines))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", type=Path, required=True, help="a trained run (bindelta train --out)")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="bindelta render output folders")
    p.add_argument("--results", type=Path, default=HERE / "results")
    p.add_argument("--name", default="mirror_consistency")
    p.add_argument("--note", default="", help="a line for the header")
    a = p.parse_args(argv)
    figures = {str(d): summarise(*predict_both(a.checkpoint, d)) for d in a.data}
    write(a.results, a.name, a.checkpoint, figures, a.note)


if __name__ == "__main__":
    main()
