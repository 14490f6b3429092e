"""The paper's loss terms (equations 1-12), each one function, and the regression weight.
Which bin each term indexes, and why, is in :mod:`bindelta.train.models`; the prediction
rule is :mod:`bindelta.train.predict`.

Shapes: B samples, K key poses. ``y`` axis-angle (B, 3); ``R`` rotations (B, 3, 3);
``logits`` (B, K); ``delta`` (B, 3) shared or (B, K, 3) per bin; ``centres`` z_k (K, 3)
and ``key_R`` R~_k = exp(z_k) (K, 3, 3) from the pose dictionary. Angles in radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from bindelta.geometry import geodesic_distance, so3_exp, so3_log
from bindelta.train.models import ModelSpec


@dataclass
class DictionaryTensors:
    """The pose dictionary on the training device."""

    centres: torch.Tensor  # (K, 3)
    key_R: torch.Tensor  # (K, 3, 3)
    gamma: float

    @classmethod
    def from_dictionary(cls, d, device) -> "DictionaryTensors":
        c = torch.as_tensor(d.centres, dtype=torch.float32, device=device)
        return cls(c, so3_exp(c), float(d.gamma))


@dataclass
class Targets:
    """Per-sample targets from the ground truth and the dictionary (the same as
    :class:`bindelta.data.dictionary.PoseDictionary` computes in numpy)."""

    R: torch.Tensor  # (B, 3, 3) R*
    y: torch.Tensor  # (B, 3) y* = log R*
    labels: torch.Tensor  # (B,) hard label l* = argmin_k ||y* - z_k||
    soft: torch.Tensor  # (B, K) p*_k proportional to exp(-gamma ||y* - z_k||^2)
    residual: torch.Tensor  # (B, 3) y* - z_l*

    def subset(self, mask: torch.Tensor) -> "Targets":
        """The targets of the samples where ``mask`` (B,) is true."""
        return Targets(self.R[mask], self.y[mask], self.labels[mask], self.soft[mask], self.residual[mask])


def make_targets(R: torch.Tensor, y: torch.Tensor, dic: DictionaryTensors | None) -> Targets:
    if dic is None:
        z = torch.zeros(len(y), dtype=torch.long, device=y.device)
        return Targets(R, y, z, y.new_zeros(len(y), 0), y)
    d2 = ((y[:, None, :] - dic.centres[None]) ** 2).sum(-1)
    labels = d2.argmin(1)
    soft = torch.softmax(-dic.gamma * d2, dim=1)
    return Targets(R, y, labels, soft, y - dic.centres[labels])


def tangent_residual(dic: DictionaryTensors, R: torch.Tensor, bins: torch.Tensor) -> torch.Tensor:
    """(B, 3) log(R~_bins^T R*): the Riemannian residual at each sample's bin (eq. 7)."""
    return so3_log(dic.key_R[bins].transpose(-1, -2) @ R)


# --------------------------------------------------------------------------- #
# loss terms
# --------------------------------------------------------------------------- #
def euclidean(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """||a - b||^2 / 3: the mean over the batch *and* the 3 components.

    The authors' reduction: every squared term of theirs is ``nn.MSELoss()`` with its
    default mean over all B x 3 elements (paper-era commit 75c8f74:
    ``learnEuclideanRegressionModel.py`` line 157 ``criterion = nn.MSELoss()``;
    ``binDeltaModels.py`` ``loss_m0`` line 90 and ``loss_m2`` line 129 ``self.mse =
    nn.MSELoss()``; HEAD ``binDeltaLosses.py`` the same), and the paper's alphas (appendix;
    Tables 5, 6) were chosen under it. The paper's eq. 1 and 4 write the plain norm; the sum over the
    components weighed these terms 3x (M_R's alpha 0.1 acting as 0.3).
    """
    return ((a - b) ** 2).mean()


def geodesic(y: torch.Tensor, R_true: torch.Tensor) -> torch.Tensor:
    """Mean geodesic distance (radians) between exp(y) and R*: L_p of the paper."""
    return geodesic_distance(so3_exp(y), R_true).mean()


def cross_entropy(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """L_c(l*, logits), mean over the batch."""
    return F.cross_entropy(logits, labels)


def kl_divergence(soft_true: torch.Tensor, logits: torch.Tensor) -> torch.Tensor:
    """KL(p* || p) / K = sum_k p*_k (log p*_k - log p_k) / K, p = softmax(logits): the mean
    over the batch *and* the K bins.

    The authors' reduction: ``loss_m3`` / ``loss_m4``: ``self.kl = nn.KLDivLoss()``
    (75c8f74 ``binDeltaModels.py`` line 155; HEAD ``binDeltaLosses.py`` line 311), whose
    default (``size_average``; today ``reduction="mean"``) averages over all B x K
    elements; the paper's alpha 1 for M_P / M_P+ was chosen under it. The
    batch mean alone (``batchmean``, the KL as eq. 6 writes it) weighs the KL term K times
    more (100x for M_P, 16x for M_P+). Spelled as ``reduction="none"`` then ``mean`` because
    torch warns on ``reduction="mean"`` for this loss.
    """
    return F.kl_div(torch.log_softmax(logits, dim=1), soft_true, reduction="none").mean()


def expected_geodesic(probs: torch.Tensor, centres: torch.Tensor, delta: torch.Tensor,
                      R_true: torch.Tensor) -> torch.Tensor:
    """sum_k p_k L(R*, exp(z_k + delta_k)), mean over the batch (delta shared or per bin)."""
    d = delta if delta.dim() == 3 else delta[:, None, :].expand(-1, centres.shape[0], -1)
    dist = geodesic_distance(so3_exp(centres[None] + d), R_true[:, None])  # (B, K)
    return (probs * dist).sum(1).mean()


def delta_of(delta: torch.Tensor, bins: torch.Tensor) -> torch.Tensor:
    """The delta of bin ``bins`` (B,) when there is one per bin (B, K, 3), else the shared one (B, 3)."""
    if delta.dim() == 2:
        return delta
    return delta[torch.arange(len(bins), device=delta.device), bins]


SQUARED_LOSSES = ("euclidean", "delta", "tangent")


class RegressionWeight:
    """alpha, the weight of a bin & delta model's regression term.

    A number: the paper's fixed alpha. ``"adaptive"``: the authors' later
    ``learnGeodesicBDModel.py``: w = exp(-s) with s = log(L_prev) for a distance loss, and
    w = 0.5 exp(-2 s) with s = 0.5 log(L_prev) for a squared loss (so w = 1 / L_prev and
    0.5 / L_prev), L_prev the previous step's regression loss; s = 0 at the first step.
    """

    def __init__(self, alpha, loss_kind: str, s: float = 0.0):
        self.adaptive = alpha == "adaptive"
        self.alpha = None if self.adaptive else float(alpha)
        self.squared = loss_kind in SQUARED_LOSSES
        self.s = float(s)

    @property
    def value(self) -> float:
        if not self.adaptive:
            return self.alpha
        return 0.5 * math.exp(-2.0 * self.s) if self.squared else math.exp(-self.s)

    def observe(self, regression_loss: float) -> None:
        """After a step: remember its regression loss (adaptive weight only)."""
        if self.adaptive and regression_loss > 0 and math.isfinite(regression_loss):
            self.s = (0.5 if self.squared else 1.0) * math.log(regression_loss)


def _num(t: torch.Tensor) -> float:
    return float(t.detach())


def loss(spec: ModelSpec, out: dict, t: Targets, dic: DictionaryTensors | None,
         alpha: float | RegressionWeight) -> tuple[torch.Tensor, dict]:
    """The model's training loss and its parts (floats, for the log; ``regression`` is
    the unweighted regression term of a bin & delta model, ``alpha`` its weight)."""
    kind = spec.loss
    if kind == "euclidean":
        total = euclidean(out["y"], t.y)
        return total, {"euclidean": _num(total)}
    if kind == "geodesic":
        total = geodesic(out["y"], t.R)
        return total, {"geodesic": _num(total)}
    logits = out["logits"]
    if kind == "expected_geodesic":
        cls = kl_divergence(t.soft, logits)
        reg = expected_geodesic(torch.softmax(logits, 1), dic.centres, out["delta"], t.R)
        parts = {"kl": _num(cls)}
    else:
        cls = cross_entropy(logits, t.labels)
        parts = {"cross_entropy": _num(cls)}
        if kind == "bin":
            return cls, parts
        l_hat = logits.argmax(1)
        delta = delta_of(out["delta"], l_hat)
        if kind == "delta":
            reg = euclidean(delta, t.residual)
        elif kind == "tangent":
            reg = euclidean(delta, tangent_residual(dic, t.R, l_hat))
        elif kind == "final_geodesic":
            reg = geodesic(dic.centres[l_hat] + delta, t.R)
        else:
            raise ValueError(f"unknown loss {kind!r}")
    w = alpha.value if isinstance(alpha, RegressionWeight) else float(alpha)
    return cls + w * reg, {**parts, kind: _num(reg), "regression": _num(reg), "alpha": w}


def loss_over_domains(spec: ModelSpec, out: dict, t: Targets, dic: DictionaryTensors | None,
                      alpha: float | RegressionWeight, domains: torch.Tensor | None = None) -> tuple[torch.Tensor, dict]:
    """:func:`loss` of a batch that may hold several domains (real and rendered): the sum
    over the domains of each domain's mean loss, as the authors' ``loss = loss_real +
    loss_render`` (``learnGeodesicBDModel_multires.py``, ``training_m0`` / ``training_m1``;
    ``learnEuclideanRegressionModel.py`` ``training``). The parts are summed the same way
    (``alpha`` is the one weight). domains: (B,) labels, or None for one domain.
    Source lines (75c8f74 ``learnGeodesicBDModel_multires.py``): 124 ``output_real =
    model(xdata_real, label_real)``, 129 ``output_render = model(xdata_render, ...)``, 131
    ``loss = loss_real + loss_render``."""
    values = torch.unique(domains) if domains is not None else None
    if values is None or len(values) < 2:
        return loss(spec, out, t, dic, alpha)
    total, parts = 0.0, {}
    for v in values:
        m = domains == v
        part_total, part = loss(spec, {k: o[m] for k, o in out.items()}, t.subset(m), dic, alpha)
        total = total + part_total
        for k, x in part.items():
            parts[k] = x if k == "alpha" else parts.get(k, 0.0) + x
    return total, parts
