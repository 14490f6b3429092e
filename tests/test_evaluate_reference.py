"""evaluate/reference.py and evaluate/paper_tables.py: what a number is compared with."""
import numpy as np
import pytest

from bindelta import geometry as g
from bindelta.evaluate.metrics import angle_errors_deg


def test_best_constant_pose_is_the_training_pose_with_the_smallest_median_error():
    from bindelta.evaluate.reference import best_constant_pose

    rng = np.random.default_rng(0)
    # 30 poses near azimuth 90, 10 spread: the guess lies in the cluster
    az = np.r_[90 + rng.normal(0, 3, 30), rng.uniform(0, 360, 10)]
    R = g.viewpoint_to_rotation(az, np.full(40, 10.0), np.zeros(40))
    best = best_constant_pose(R)
    med = [np.median(angle_errors_deg(np.repeat(c[None], 40, 0), R)) for c in R]
    assert np.median(angle_errors_deg(np.repeat(best[None], 40, 0), R)) == pytest.approx(min(med))
    a, e, t = g.rotation_to_viewpoint(best)
    assert abs(a - 90) < 6


def test_paper_rows_compare_like_with_like():
    from bindelta.evaluate.paper_tables import MEDERR, paper_row

    assert paper_row("M_G")["K"] == 200 and paper_row("M_G")["mederr"][-1] == 11.44  # Table 1 = Table 3's K = 200
    assert paper_row("M_G", K=100)["mederr"][-1] == 11.48 and paper_row("M_G", K=100)["source"] == "Tables 3 and 5"
    assert paper_row("M_G", K=100, alpha=10)["mederr"][-1] == 11.63
    assert paper_row("M_G+", K=16, alpha=1)["mederr"][-1] == 10.46 and paper_row("M_G+")["mederr"][-1] == 10.10
    assert paper_row("M_G+", K=8, alpha=1)["source"] == "Table 4"
    assert paper_row("M_S", K=50) is None and paper_row("M_G+", alpha="adaptive") is None
    assert paper_row("R_G", K=None)["mederr"] == MEDERR["R_G"] and paper_row("C", K=100)["alpha"] is None


def test_table1_settings_are_the_papers_and_come_from_the_model_table():
    """The K and alpha behind each published Table 1 row, as the paper states them (appendix:
    K 100 for the bin models and 16 for the "+" ones, alpha 1 but 10 for M_G+ and 0.1 for
    M_R / M_R+; M_G's row is Table 3's K = 200 row), read from train/models.py's table."""
    from bindelta.evaluate.paper_tables import TABLE1_SETTINGS

    assert TABLE1_SETTINGS == {"R_E": (None, None), "R_G": (None, None), "C": (100, None), "M_S": (100, 1.0),
                               "M_G": (200, 1.0), "M_R": (100, 0.1), "M_P": (100, 1.0), "M_S+": (16, 1.0),
                               "M_G+": (16, 10.0), "M_R+": (16, 0.1), "M_P+": (16, 1.0)}
