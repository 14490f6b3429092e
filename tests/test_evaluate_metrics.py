"""evaluate/metrics.py: the geodesic error, MedErr, Acc_pi/6 and Mean exactly as CONVENTIONS.md."""
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from bindelta import geometry as g
from bindelta.evaluate.metrics import angle_errors_deg, combine_trials, summarize


def test_metric_is_the_frobenius_logm_form_and_not_the_spectral_one():
    R1 = Rotation.random(50, random_state=1).as_matrix()
    R2 = Rotation.random(50, random_state=2).as_matrix()
    e = angle_errors_deg(R1, R2)
    ref = [np.degrees(np.linalg.norm(scipy.linalg.logm(a.T @ b), "fro") / math.sqrt(2)) for a, b in zip(R1, R2)]
    np.testing.assert_allclose(e, ref, atol=1e-6)
    spectral = [np.degrees(np.linalg.norm(scipy.linalg.logm(a.T @ b), 2) / math.sqrt(2)) for a, b in zip(R1, R2)]
    assert np.all(np.asarray(spectral) < 0.75 * e)


def test_medErr_acc_strictly_below_30_and_mean_of_categories():
    angles = {"car": [10.0, 20.0, 29.9, 30.1, 90.0], "chair": [5.0, 50.0]}
    R_true, R_pred, cats = [], [], []
    for c, degs in angles.items():
        for d in degs:
            R_true.append(np.eye(3))
            R_pred.append(g.rot_z(np.radians(d)))
            cats.append(c)
    s = summarize(angle_errors_deg(np.array(R_pred), np.array(R_true)), cats)
    assert s["per_category"]["car"] == pytest.approx({"n": 5, "mederr_deg": 29.9, "acc": 0.6})
    assert s["per_category"]["chair"] == pytest.approx({"n": 2, "mederr_deg": 27.5, "acc": 0.5})
    assert s["mean"] == pytest.approx({"mederr_deg": (29.9 + 27.5) / 2, "acc": 0.55})
    both = combine_trials([s, {**s, "mean": {"mederr_deg": 30.7, "acc": 0.45}}])
    assert both["mean"]["acc"] == pytest.approx(0.5) and both["mean"]["acc_std"] == pytest.approx(0.05)
