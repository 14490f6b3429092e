"""The paper's published results on Pascal3D+ pascal-val, as data.

S. Mahendran, H. Ali, R. Vidal, "A mixed classification-regression framework for 3D pose
estimation from 2D images", BMVC 2018: Table 1 (MedErr, degrees) and Table 2 (Acc_pi/6),
mean over three trials. Columns are the 12 categories in CATEGORIES order, then Mean.
"""
from __future__ import annotations

from bindelta.train.models import MODELS

CITATION = ('Mahendran, Ali, Vidal, "A mixed classification-regression framework for 3D pose estimation '
            'from 2D images", BMVC 2018, Tables 1 and 2')

MEDERR = {
    "R_E": [14.5, 17.7, 39.3, 7.4, 4.0, 7.8, 15.2, 26.6, 17.5, 10.5, 11.5, 14.1, 15.50],
    "R_G": [11.8, 15.9, 27.2, 7.2, 2.9, 5.2, 11.6, 15.0, 14.3, 10.8, 5.4, 12.4, 11.63],
    "C": [11.7, 15.3, 21.5, 9.3, 4.1, 7.4, 11.2, 17.8, 17.0, 11.0, 7.0, 13.1, 12.20],
    "M_S": [11.0, 15.5, 21.0, 8.8, 3.8, 7.0, 10.8, 21.0, 16.6, 10.7, 6.5, 13.1, 12.14],
    "M_G": [10.6, 16.4, 21.6, 8.1, 3.2, 6.0, 9.9, 14.6, 16.0, 11.1, 6.3, 13.4, 11.44],
    "M_R": [12.8, 15.2, 23.4, 9.0, 4.0, 7.4, 11.1, 16.8, 16.1, 10.7, 6.6, 12.3, 12.11],
    "M_P": [11.4, 16.3, 25.6, 7.0, 2.6, 5.1, 11.3, 16.0, 13.6, 10.2, 5.5, 12.0, 11.38],
    "M_S+": [12.2, 15.7, 24.4, 9.9, 3.6, 6.5, 12.0, 14.8, 14.4, 11.9, 6.4, 11.6, 11.95],
    "M_G+": [8.5, 14.8, 20.5, 7.0, 3.1, 5.1, 9.3, 11.3, 14.2, 10.2, 5.6, 11.7, 10.10],
    "M_R+": [12.3, 16.7, 24.7, 7.5, 3.6, 6.5, 11.5, 15.5, 15.1, 11.1, 7.3, 12.1, 11.99],
    "M_P+": [10.6, 15.0, 23.9, 6.7, 2.7, 4.7, 9.8, 12.6, 13.9, 9.7, 5.3, 11.7, 10.54],
}

ACC = {
    "R_E": [0.77, 0.75, 0.41, 0.96, 0.91, 0.83, 0.72, 0.56, 0.75, 0.90, 0.75, 0.87, 0.7656],
    "R_G": [0.80, 0.78, 0.54, 0.97, 0.95, 0.93, 0.83, 0.59, 0.82, 0.91, 0.81, 0.86, 0.8166],
    "C": [0.84, 0.77, 0.60, 0.95, 0.97, 0.95, 0.90, 0.63, 0.78, 0.94, 0.81, 0.87, 0.8350],
    "M_S": [0.83, 0.78, 0.61, 0.96, 0.96, 0.94, 0.90, 0.56, 0.79, 0.95, 0.82, 0.87, 0.8303],
    "M_G": [0.84, 0.76, 0.62, 0.96, 0.98, 0.94, 0.92, 0.65, 0.80, 0.96, 0.82, 0.87, 0.8439],
    "M_R": [0.83, 0.77, 0.58, 0.96, 0.96, 0.94, 0.91, 0.71, 0.81, 0.93, 0.81, 0.87, 0.8410],
    "M_P": [0.80, 0.77, 0.56, 0.97, 0.97, 0.93, 0.82, 0.57, 0.81, 0.92, 0.82, 0.88, 0.8185],
    "M_S+": [0.82, 0.80, 0.59, 0.94, 0.97, 0.94, 0.91, 0.63, 0.81, 0.97, 0.83, 0.87, 0.8387],
    "M_G+": [0.87, 0.81, 0.64, 0.96, 0.97, 0.95, 0.92, 0.67, 0.85, 0.97, 0.82, 0.88, 0.8588],
    "M_R+": [0.81, 0.77, 0.56, 0.96, 0.97, 0.92, 0.86, 0.73, 0.79, 0.93, 0.80, 0.89, 0.8329],
    "M_P+": [0.84, 0.82, 0.59, 0.97, 0.97, 0.95, 0.88, 0.68, 0.84, 0.93, 0.81, 0.89, 0.8470],
}

#: The K-Means dictionary size and alpha behind each published row. Table 1 / 2 rows use the
#: appendix's settings except M_G, whose row is Table 3's K = 200 row (the appendix says 100;
#: see bindelta.train.models). Tables 3-6 are the ablations on pascal-val: K for M_G
#: (alpha 1) and M_G+ (alpha 1), alpha for M_G (K 100) and M_G+ (K 16).
#: Read from the model table (train/models.py holds each model's K and alpha with its source),
#: so the two cannot disagree: (K, alpha), None where a model has no dictionary or no alpha.
TABLE1_SETTINGS = {name: (spec.K if spec.head != "regression" else None, spec.alpha if spec.head == "bindelta" else None)
                   for name, spec in MODELS.items()}

ABLATIONS = {
    # (model, K, alpha): (table, MedErr row, Acc row)
    ("M_G", 24, 1.0): ("Table 3", [12.4, 16.3, 23.5, 8.7, 2.7, 5.4, 11.6, 17.4, 16.3, 13.7, 6.2, 15.6, 12.48],
                       [0.84, 0.82, 0.58, 0.95, 0.97, 0.94, 0.89, 0.57, 0.77, 0.91, 0.81, 0.86, 0.8266]),
    ("M_G", 50, 1.0): ("Table 3", [12.9, 16.0, 21.1, 8.3, 3.3, 6.1, 11.2, 22.2, 17.7, 11.8, 5.8, 13.9, 12.53],
                       [0.82, 0.80, 0.59, 0.95, 0.97, 0.94, 0.92, 0.54, 0.78, 0.91, 0.83, 0.89, 0.8281]),
    ("M_G", 100, 1.0): ("Tables 3 and 5", [12.1, 16.0, 19.9, 8.9, 3.4, 6.5, 10.8, 15.2, 16.4, 9.6, 5.9, 13.0, 11.48],
                        [0.83, 0.76, 0.63, 0.96, 0.97, 0.93, 0.91, 0.57, 0.78, 0.95, 0.82, 0.88, 0.8335]),
    ("M_G", 100, 0.1): ("Table 5", [11.8, 16.1, 20.8, 8.4, 3.3, 6.4, 10.6, 28.5, 15.0, 11.2, 6.0, 12.3, 12.53],
                        [0.84, 0.77, 0.62, 0.96, 0.96, 0.94, 0.91, 0.51, 0.82, 0.96, 0.81, 0.88, 0.8306]),
    ("M_G", 100, 10.0): ("Table 5", [12.1, 14.5, 22.8, 8.7, 3.1, 6.5, 10.9, 15.1, 16.3, 10.6, 6.0, 13.0, 11.63],
                         [0.82, 0.79, 0.59, 0.96, 0.97, 0.94, 0.91, 0.67, 0.81, 0.95, 0.82, 0.88, 0.8424]),
    ("M_G+", 4, 1.0): ("Table 4", [10.4, 13.3, 21.9, 7.2, 2.9, 5.3, 9.9, 16.3, 14.1, 10.4, 5.0, 12.5, 10.78],
                       [0.85, 0.80, 0.61, 0.97, 0.97, 0.95, 0.87, 0.67, 0.84, 0.93, 0.83, 0.86, 0.8453]),
    ("M_G+", 8, 1.0): ("Table 4", [10.5, 14.8, 21.5, 6.8, 2.7, 4.9, 9.7, 16.1, 14.9, 10.2, 5.6, 12.3, 10.85],
                       [0.83, 0.79, 0.60, 0.97, 0.96, 0.95, 0.91, 0.62, 0.81, 0.95, 0.83, 0.89, 0.8427]),
    ("M_G+", 16, 1.0): ("Tables 4 and 6", [9.9, 14.3, 21.3, 7.3, 2.7, 4.9, 9.6, 13.0, 14.7, 10.8, 5.2, 11.7, 10.46],
                        [0.84, 0.82, 0.61, 0.96, 0.98, 0.96, 0.92, 0.67, 0.82, 0.97, 0.82, 0.90, 0.8553]),
    ("M_G+", 24, 1.0): ("Table 4", [9.7, 15.3, 23.5, 7.1, 2.9, 5.0, 10.0, 13.3, 14.4, 11.3, 5.3, 13.1, 10.91],
                        [0.87, 0.80, 0.60, 0.96, 0.97, 0.95, 0.90, 0.65, 0.83, 0.94, 0.82, 0.87, 0.8467]),
    ("M_G+", 16, 0.1): ("Table 6", [10.3, 16.0, 24.0, 7.1, 3.2, 5.5, 10.3, 11.8, 15.2, 10.6, 6.0, 12.3, 11.01],
                        [0.86, 0.81, 0.59, 0.96, 0.98, 0.95, 0.90, 0.65, 0.80, 0.96, 0.82, 0.89, 0.8473]),
}


def paper_row(model: str, K: int | None = None, alpha: float | str | None = None) -> dict | None:
    """The published pascal-val row trained with the same K and alpha as a run, or None.

    K, alpha: the run's (None: the model's Table 1 setting). Returns {source, K, alpha,
    mederr, acc} (13 values each: the 12 categories, then Mean), or None when no table
    holds that setting (for example ``--alpha adaptive``, or M_S with K = 50).
    """
    if model not in MEDERR:
        return None
    k1, a1 = TABLE1_SETTINGS[model]
    K = k1 if K is None else int(K) if k1 is not None else None
    if alpha == "adaptive":
        return None
    alpha = a1 if (alpha is None or a1 is None) else float(alpha)
    if (K, alpha) == (k1, a1):
        return {"source": "Table 1 / Table 2", "K": K, "alpha": alpha, "mederr": MEDERR[model], "acc": ACC[model]}
    hit = ABLATIONS.get((model, K, alpha))
    if hit is None:
        return None
    return {"source": hit[0], "K": K, "alpha": alpha, "mederr": hit[1], "acc": hit[2]}
