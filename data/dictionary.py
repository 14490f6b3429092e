"""The K-Means pose dictionary of the bin & delta models (paper, Section 3).

Key poses z_k are K-Means centres of the training poses' axis-angle vectors y (as the
authors' code: Euclidean K-Means in axis-angle space), one dictionary pooled over all
categories. The targets it defines for a pose y* with rotation R* are computed in one place,
on the training device (:func:`bindelta.train.losses.make_targets` and
:func:`bindelta.train.losses.tangent_residual`):

* the hard label l* = argmin_k ||y* - z_k|| and the residual y* - z_l* (M_S, M_G),
* the Riemannian residual log(R~_l*^T R*) with R~_k = exp(z_k) (M_R),
* the soft assignment p*_k proportional to exp(-gamma ||y* - z_k||^2) (M_P), gamma = 10 by
  default: the paper gives no value; the authors' ``binDeltaGenerators.py``
  (``XPBDGenerator``) uses ``np.exp(-10.0*cdist(ydata, centres, 'sqeuclidean'))``.

Fitting follows the authors' ``learnKmeansDictionary.py``: full (Lloyd) K-Means of
scikit-learn (line 41 ``KMeans(num_clusters, verbose=1, n_jobs=10)``, so scikit-learn's defaults
of then: 10 initialisations of k-means++, at most 300 iterations) on the poses of the
*rendered* training images only (line 17 ``image_path = 'data/renderforcnn'``; the trainer picks
those poses, :func:`bindelta.train.trainer.build_data`). Deterministic by seed. Full
K-Means costs minutes for 200k poses at K = 200 on a 2-core CPU (seconds at K = 16); the
MiniBatchKMeans bindelta used above 20k poses before was faster but not the authors'. ``state_dict`` holds only
arrays and numbers, so the dictionary is saved inside a checkpoint and loaded with
``torch.load(weights_only=True)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bindelta.geometry import so3_exp

DEFAULT_GAMMA = 10.0


@dataclass
class PoseDictionary:
    """centres: (K, 3) float64 axis-angle key poses; gamma: the soft-assignment sharpness."""

    centres: np.ndarray
    gamma: float = DEFAULT_GAMMA
    seed: int = 0

    @property
    def K(self) -> int:
        return len(self.centres)

    @property
    def key_rotations(self) -> np.ndarray:
        """(K, 3, 3) R~_k = exp([z_k]x)."""
        return so3_exp(self.centres)

    @classmethod
    def fit(cls, axis_angles: np.ndarray, K: int = 100, seed: int = 0, gamma: float = DEFAULT_GAMMA) -> "PoseDictionary":
        """Full K-Means (10 k-means++ starts, at most 300 Lloyd iterations, the authors'
        scikit-learn defaults) over (N, 3) axis-angle vectors."""
        from sklearn.cluster import KMeans

        y = np.asarray(axis_angles, dtype=np.float64).reshape(-1, 3)
        if len(y) < K:
            raise ValueError(f"K-Means with K={K} needs at least {K} poses (got {len(y)})")
        km = KMeans(n_clusters=K, random_state=seed, n_init=10, max_iter=300, algorithm="lloyd")
        km.fit(y)
        return cls(np.asarray(km.cluster_centers_, dtype=np.float64), float(gamma), int(seed))

    def state_dict(self) -> dict:
        return {"centres": self.centres.copy(), "gamma": float(self.gamma), "seed": int(self.seed)}

    @classmethod
    def from_state_dict(cls, state: dict) -> "PoseDictionary":
        centres = np.asarray(state["centres"], dtype=np.float64)
        if centres.ndim != 2 or centres.shape[1] != 3:
            raise ValueError(f"a pose dictionary has (K, 3) centres, got {centres.shape}")
        return cls(centres, float(state["gamma"]), int(state.get("seed", 0)))

