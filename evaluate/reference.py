"""What a number means: the errors of two guesses that never look at the image.

* a uniformly random rotation for every test object (about 126 degrees median error
  on any test set: the floor of "knows nothing");
* the best image-independent guess: per category, the one training pose with the
  smallest median geodesic error to the category's training poses, given to every test
  object of the category. This knows the pose prior (objects upright, seen from slightly
  above) but not the image; a model that has learned pose must beat it by a wide margin.

Both are scored exactly as a model is (:mod:`bindelta.evaluate.metrics`), on the same test
objects (the run's ``predictions.jsonl``).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bindelta import CATEGORIES
from bindelta.evaluate.metrics import angle_errors_deg, summarize


def _test_rows(predictions: Path) -> list[dict]:
    rows = [json.loads(line) for line in Path(predictions).read_text().splitlines() if line.strip()]
    return [r for r in rows if r.get("trial", 0) == 0]


def random_pose_reference(predictions: Path, seed: int = 0) -> dict:
    """The metrics of rotations drawn uniformly on SO(3) against the same test set."""
    from scipy.spatial.transform import Rotation

    rows = _test_rows(predictions)
    R_true = np.array([r["rotation_gt"] for r in rows])
    R_rand = Rotation.random(len(rows), random_state=seed).as_matrix()
    return summarize(angle_errors_deg(R_rand, R_true), [r["category"] for r in rows])


def best_constant_pose(rotations: np.ndarray, max_poses: int = 2000, seed: int = 0) -> np.ndarray:
    """(3, 3) the training pose whose median geodesic error to the training poses is smallest.

    rotations: (N, 3, 3) one category's training poses; above ``max_poses`` a random
    subset (seeded) serves as candidates and as the poses scored against.
    """
    R = np.asarray(rotations, np.float64)
    if len(R) > max_poses:
        R = R[np.random.default_rng(seed).choice(len(R), max_poses, replace=False)]
    # cos of the geodesic distance between every pair: (tr(Ri^T Rj) - 1) / 2
    traces = np.einsum("iab,jab->ij", R, R)
    median_cos = np.median((traces - 1.0) / 2.0, axis=1)  # arccos is decreasing: max median cos = min median angle
    return R[int(np.argmax(median_cos))]


def constant_guess_reference(predictions: Path, training: dict) -> dict:
    """The metrics of the best image-independent guess (:func:`best_constant_pose` of each
    category's training poses, ``training`` {category: (N, 3, 3)}) on the test set."""
    rows = [r for r in _test_rows(predictions) if r["category"] in training]
    guess = {c: best_constant_pose(R) for c, R in training.items() if len(R)}
    R_true = np.array([r["rotation_gt"] for r in rows])
    R_guess = np.array([guess[r["category"]] for r in rows])
    return summarize(angle_errors_deg(R_guess, R_true), [r["category"] for r in rows])


def training_rotations(config: dict) -> dict:
    """{category: (N, 3, 3)} the rotations a run trained on (its rendered train models and
    Pascal3D+ train split, as its config names them), read from the data on disk."""
    out: dict = {}
    cats = config.get("categories")
    if config.get("rendered"):
        from bindelta.data.rendered import load_rendered
        from bindelta.shards import categories_present

        present = categories_present(config["rendered"], cats or CATEGORIES)
        for s in load_rendered(config["rendered"], present or None, models="train"):
            out.setdefault(s.category, []).append(s.rotation)
    if config.get("pascal3d") and config.get("real_per_category", 0) > 0:
        from bindelta.data.pascal3d import load_split

        for s in load_split(config["pascal3d"], "train", cats).samples:
            out.setdefault(s.category, []).append(s.rotation)
    return {c: np.asarray(v) for c, v in out.items()}
