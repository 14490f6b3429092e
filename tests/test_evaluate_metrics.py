"""evaluate/metrics.py: the geodesic error, MedErr, Acc_pi/6 and Mean exactly as CONVENTIONS.md."""
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from bindelta import geometry as g
from bindelta.evaluate.metrics import angle_errors_deg, combine_trials, flip_note, summarize


def test_metric_is_the_frobenius_logm_form_and_not_the_spectral_one():
    R1 = Rotation.random(50, random_state=1).as_matrix()
    R2 = Rotation.random(50, random_state=2).as_matrix()
    e = angle_errors_deg(R1, R2)
    ref = [np.degrees(np.linalg.norm(scipy.linalg.logm(a.T @ b), "fro") / math.sqrt(2)) for a, b in zip(R1, R2)]
    np.testing.assert_allclose(e, ref, atol=1e-6)
    spectral = [np.degrees(np.linalg.norm(scipy.linalg.logm(a.T @ b), 2) / math.sqrt(2)) for a, b in zip(R1, R2)]
    assert np.all(np.asarray(spectral) < 0.75 * e)


def test_medErr_acc_strictly_below_30_and_mean_of_categories():
    angles = {"car": [10.0, 20.0, 29.9, 30.1, 170.0], "chair": [5.0, 50.0]}
    R_true, R_pred, cats = [], [], []
    for c, degs in angles.items():
        for d in degs:
            R_true.append(np.eye(3))
            R_pred.append(g.rot_z(np.radians(d)))
            cats.append(c)
    s = summarize(angle_errors_deg(np.array(R_pred), np.array(R_true)), cats)
    # flip: the share above 150 degrees (issue 23), the 170-degree car error only
    assert s["per_category"]["car"] == pytest.approx({"n": 5, "mederr_deg": 29.9, "acc": 0.6, "flip": 0.2})
    assert s["per_category"]["chair"] == pytest.approx({"n": 2, "mederr_deg": 27.5, "acc": 0.5, "flip": 0.0})
    assert s["mean"] == pytest.approx({"mederr_deg": (29.9 + 27.5) / 2, "acc": 0.55, "flip": 0.1})
    assert flip_note(s).endswith("car 20%, chair 0%; mean 10.0%")
    both = combine_trials([s, {**s, "mean": {"mederr_deg": 30.7, "acc": 0.45, "flip": 0.3}}])
    assert both["mean"]["acc"] == pytest.approx(0.5) and both["mean"]["acc_std"] == pytest.approx(0.05)
    assert both["mean"]["flip"] == pytest.approx(0.2)
    # per model: each model's own median, share and flip
    by_model = summarize(angle_errors_deg(np.array(R_pred), np.array(R_true)), cats,
                         ["car_a", "car_a", "car_a", "car_b", "car_b", "chair_a", "chair_a"])
    assert by_model["per_model"]["car_b"] == pytest.approx({"category": "car", "n": 2, "mederr_deg": 100.05,
                                                             "acc": 0.0, "flip": 0.5})


def test_authors_convention_error_of_a_known_pair():
    """The same predictions' error with the authors' R = Rz(theta) Rx(e) Rz(a): a known pair
    where it differs from the Pascal3D+ camera's (bindelta's) error, each checked against
    scipy's Euler angles."""
    from bindelta.evaluate.metrics import authors_errors_deg, authors_rotation

    true, pred = (30.0, 10.0, 0.0), (40.0, 20.0, 10.0)  # 10 degrees off in a, e and theta
    R_true, R_pred = (g.viewpoint_to_rotation(*v)[None] for v in (true, pred))
    ours = angle_errors_deg(R_pred, R_true)[0]
    authors = authors_errors_deg(R_pred, R_true)[0]

    def scipy_angle(conv, v1, v2):
        r = [Rotation.from_euler("ZXZ", conv(*v), degrees=True) for v in (v1, v2)]
        return np.degrees((r[0].inv() * r[1]).magnitude())

    # R = Rz(t) Rx(e) Rz(a) is scipy's intrinsic ZXZ with angles (t, e, a); ours (t, e - 90, -a)
    assert authors == pytest.approx(scipy_angle(lambda a, e, t: (t, e, a), true, pred), abs=1e-9)
    assert ours == pytest.approx(scipy_angle(lambda a, e, t: (t, e - 90, -a), true, pred), abs=1e-9)
    assert authors == pytest.approx(22.2015, abs=1e-3) and ours == pytest.approx(15.7298, abs=1e-3)
    np.testing.assert_allclose(authors_rotation(*true), Rotation.from_euler("ZXZ", [0, 10, 30], degrees=True).as_matrix(),
                               atol=1e-12)
    # a pure azimuth error is the same in both conventions
    same = authors_errors_deg(g.viewpoint_to_rotation(55.0, 10.0, 0.0)[None], R_true)[0]
    assert same == pytest.approx(25.0, abs=1e-9) == angle_errors_deg(g.viewpoint_to_rotation(55.0, 10.0, 0.0)[None], R_true)[0]
