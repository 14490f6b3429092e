"""MedErr and Acc_pi/6 exactly as CONVENTIONS.md, and the paper's table layout.

Error d(R1, R2) = arccos((tr(R1^T R2) - 1) / 2) clamped = ||log(R1^T R2)||_F / sqrt(2), in
degrees (``geometry.geodesic_distance``). MedErr: the median over a category's test
objects; Acc_pi/6: the fraction with d strictly below pi/6 (30 degrees); Mean: the
plain mean of the per-category values of the categories present. Trials: mean and
standard deviation (numpy's, ddof 0) across trials.
"""
from __future__ import annotations

import numpy as np

from bindelta import CATEGORIES
# the errors, the thresholds and the per-category summary are validation's during training
# too: one implementation, in the lower stage (train/validation.py)
from bindelta.train.validation import (ACC_THRESHOLD_DEG, FLIP_THRESHOLD_DEG, angle_errors_deg,  # noqa: F401
                                       summarize)

SHORT = {"aeroplane": "aero", "bicycle": "bike", "diningtable": "dtable", "motorbike": "mbike", "tvmonitor": "tv"}


def authors_rotation(azimuth, elevation, theta, degrees: bool = True):
    """The authors' rotation of a viewpoint, R = Rz(theta) Rx(e) Rz(a) (75c8f74
    ``helperFunctions.py`` ``rotation_matrix`` line 44: ``R = np.dot(np.dot(Rc, Rb), Ra)``;
    ``get_R.m``; real Pascal3D+ images in ``dataGenerators.py`` line 56 ``R =
    rotation_matrix(az, el, ct)``).
    Not the Pascal3D+ camera of CONVENTIONS.md (Rz(theta) Rx(e - pi/2) Rz(-a), bindelta's
    target): the two differ by more than a fixed rotation, so the same predictions give
    different errors. (...) -> (..., 3, 3)."""
    from bindelta.geometry import rot_x, rot_z

    k = np.pi / 180.0 if degrees else 1.0
    a, e, t = (np.asarray(v, dtype=np.float64) * k for v in (azimuth, elevation, theta))
    return rot_z(t) @ rot_x(e) @ rot_z(a)


def authors_errors_deg(R_pred, R_true) -> np.ndarray:
    """(N,) errors in degrees computed the authors' way from the same predictions: each
    rotation (bindelta's convention) read back as its viewpoint (a, e, theta), rebuilt as
    :func:`authors_rotation`, and the geodesic distance taken between those. The figure to
    set beside the paper's Table 1 (docs: "Two conventions, two errors")."""
    from bindelta.geometry import rotation_to_viewpoint

    rebuilt = [authors_rotation(*rotation_to_viewpoint(np.asarray(R, np.float64))) for R in (R_pred, R_true)]
    return angle_errors_deg(*rebuilt)


def flip_note(summary: dict) -> str:
    """One line: the share of errors above 150 degrees per category and their mean."""
    per = summary["per_category"]
    cells = ", ".join(f"{SHORT.get(c, c)} {100 * v['flip']:.0f}%" for c, v in per.items() if "flip" in v)
    if not cells:
        return ""
    return (f"Errors above {FLIP_THRESHOLD_DEG:g} degrees (seen from the wrong end; not a metric of the paper): "
            f"{cells}; mean {100 * summary['mean'].get('flip', float('nan')):.1f}%")


def combine_trials(trials: list[dict]) -> dict:
    """Mean and std across trials of every per-category and mean value."""
    cats = [c for c in CATEGORIES if all(c in t["per_category"] for t in trials)]
    out = {"per_category": {}, "mean": {}, "trials": len(trials)}
    for c in cats:
        out["per_category"][c] = {"n": trials[0]["per_category"][c]["n"]}
        for k in ("mederr_deg", "acc", "flip"):
            if not all(k in t["per_category"][c] for t in trials):
                continue  # (metrics of an older bindelta have no flip share)
            v = [t["per_category"][c][k] for t in trials]
            out["per_category"][c][k], out["per_category"][c][k + "_std"] = float(np.mean(v)), float(np.std(v))
    for k in ("mederr_deg", "acc", "flip"):
        if not all(k in t["mean"] for t in trials):
            continue
        v = [t["mean"][k] for t in trials]
        out["mean"][k], out["mean"][k + "_std"] = float(np.mean(v)), float(np.std(v))
    return out


def _cell(d: dict, key: str, fmt: str) -> str:
    s = format(d[key], fmt)
    if d.get(key + "_std") is not None:
        s += " ± " + format(d[key + "_std"], fmt)
    return s


def _metric_rows(summary: dict, cats: list, suffix: str = "") -> list[list[str]]:
    return [[f"MedErr{suffix}"] + [_cell(summary["per_category"][c], "mederr_deg", ".1f") for c in cats]
            + [_cell(summary["mean"], "mederr_deg", ".2f")],
            [f"Acc_pi/6{suffix}"] + [_cell(summary["per_category"][c], "acc", ".2f") for c in cats]
            + [_cell(summary["mean"], "acc", ".4f")]]


def table_rows(summary: dict, paper: dict | None = None, authors: dict | None = None) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the paper's layout: rows MedErr and Acc_pi/6, then (``authors``, the
    summary of :func:`authors_errors_deg`) the same predictions' errors in the authors'
    convention, then the paper's rows."""
    cats = list(summary["per_category"])
    header = ["metric"] + [SHORT.get(c, c) for c in cats] + ["Mean"]
    rows = _metric_rows(summary, cats)
    if authors:
        rows += _metric_rows(authors, cats, " (authors' R)")
    if paper:
        idx = [CATEGORIES.index(c) for c in cats]
        for name, table, fmt in (("MedErr (paper)", paper["mederr"], ".1f"), ("Acc_pi/6 (paper)", paper["acc"], ".2f")):
            vals = [table[i] for i in idx]
            rows.append([name] + [format(v, fmt) for v in vals] + [format(table[12], ".2f" if fmt == ".1f" else ".4f")
                                                                    if len(cats) == 12 else "-"])
    return header, rows


def format_table(header, rows, markdown: bool = False) -> str:
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    fmt = lambda r: "  ".join(str(x).rjust(w) if i else str(x).ljust(w) for i, (x, w) in enumerate(zip(r, widths)))  # noqa: E731
    return "\n".join([fmt(header)] + [fmt(r) for r in rows]) + "\n"
