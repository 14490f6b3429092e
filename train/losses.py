"""The paper's loss terms (equations 1-12), each one function, and the prediction rule.

Shapes: B samples, K key poses. ``y`` axis-angle (B, 3); ``R`` rotations (B, 3, 3);
``logits`` (B, K); ``delta`` (B, 3) shared or (B, K, 3) per bin; ``centres`` z_k (K, 3)
and ``key_R`` R~_k = exp(z_k) (K, 3, 3) from the pose dictionary.
"""
from __future__ import annotations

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
    """Per-sample targets derived from the ground truth and the dictionary."""

    R: torch.Tensor  # (B, 3, 3)
    y: torch.Tensor  # (B, 3)
    labels: torch.Tensor  # (B,) hard label l*
    soft: torch.Tensor  # (B, K) p*
    residual: torch.Tensor  # (B, 3) y* - z_l*
    tangent: torch.Tensor  # (B, 3) log(R~_l*^T R*)


def make_targets(R: torch.Tensor, y: torch.Tensor, dic: DictionaryTensors | None) -> Targets:
    if dic is None:
        z = torch.zeros(len(y), dtype=torch.long, device=y.device)
        empty = y.new_zeros(len(y), 0)
        return Targets(R, y, z, empty, y, y)
    d2 = ((y[:, None, :] - dic.centres[None]) ** 2).sum(-1)
    labels = d2.argmin(1)
    soft = torch.softmax(-dic.gamma * d2, dim=1)
    tangent = so3_log(dic.key_R[labels].transpose(-1, -2) @ R)
    return Targets(R, y, labels, soft, y - dic.centres[labels], tangent)


# --------------------------------------------------------------------------- #
# loss terms
# --------------------------------------------------------------------------- #
def euclidean(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Mean squared Euclidean distance ||a - b||^2 over the batch."""
    return ((a - b) ** 2).sum(-1).mean()


def geodesic(y: torch.Tensor, R_true: torch.Tensor) -> torch.Tensor:
    """Mean geodesic distance (radians) between exp(y) and R*: L_p of the paper."""
    return geodesic_distance(so3_exp(y), R_true).mean()


def cross_entropy(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    return F.cross_entropy(logits, labels)


def kl_divergence(soft_true: torch.Tensor, logits: torch.Tensor) -> torch.Tensor:
    """KL(p* || softmax(logits)), mean over the batch."""
    return F.kl_div(torch.log_softmax(logits, dim=1), soft_true, reduction="batchmean")


def expected_geodesic(probs: torch.Tensor, centres: torch.Tensor, delta: torch.Tensor,
                      R_true: torch.Tensor) -> torch.Tensor:
    """sum_k p_k L(R*, exp(z_k + delta_k)), mean over the batch (delta shared or per bin)."""
    d = delta if delta.dim() == 3 else delta[:, None, :].expand(-1, centres.shape[0], -1)
    poses = centres[None] + d  # (B, K, 3)
    dist = geodesic_distance(so3_exp(poses), R_true[:, None])  # (B, K)
    return (probs * dist).sum(1).mean()


def _num(t: torch.Tensor) -> float:
    return float(t.detach())


def _delta_of(delta: torch.Tensor, bins: torch.Tensor) -> torch.Tensor:
    """The delta of bin ``bins`` (B,) when there is one per bin, else the shared one."""
    if delta.dim() == 2:
        return delta
    return delta[torch.arange(len(bins), device=delta.device), bins]


def loss(spec: ModelSpec, out: dict, t: Targets, dic: DictionaryTensors | None, alpha: float) -> tuple[torch.Tensor, dict]:
    """The model's training loss and its parts (floats, for the log)."""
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
        return cls + alpha * reg, {"kl": _num(cls), "expected_geodesic": _num(reg)}
    cls = cross_entropy(logits, t.labels)
    if kind == "bin":
        return cls, {"cross_entropy": _num(cls)}
    delta = out["delta"]
    if kind == "delta":
        reg = euclidean(_delta_of(delta, t.labels), t.residual)
    elif kind == "tangent":
        reg = euclidean(_delta_of(delta, t.labels), t.tangent)
    elif kind == "final_geodesic":
        l_hat = logits.argmax(1)
        reg = geodesic(dic.centres[l_hat] + _delta_of(delta, l_hat), t.R)
    else:
        raise ValueError(f"unknown loss {kind!r}")
    return cls + alpha * reg, {"cross_entropy": _num(cls), kind: _num(reg)}


def predict(spec: ModelSpec, out: dict, dic: DictionaryTensors | None) -> tuple[torch.Tensor, torch.Tensor | None]:
    """(R (B, 3, 3), bin probabilities (B, K) or None): the argmax bin's key pose plus its delta."""
    if spec.head == "regression":
        return so3_exp(out["y"]), None
    probs = torch.softmax(out["logits"], 1)
    l_hat = probs.argmax(1)
    if spec.head == "classification":
        return dic.key_R[l_hat], probs
    delta = _delta_of(out["delta"], l_hat)
    if spec.combine == "exp":
        return dic.key_R[l_hat] @ so3_exp(delta), probs
    return so3_exp(dic.centres[l_hat] + delta), probs


def top_k_poses(spec: ModelSpec, out: dict, dic: DictionaryTensors, k: int = 3):
    """For bin models: (bins (B, k), probabilities (B, k), refined rotations (B, k, 3, 3)).

    The refined pose of bin j is z_j + delta_j (M_R: R~_j exp(delta_j); C: the key pose
    R~_j) with delta_j the bin's own delta (shared models: the one delta). Several high
    bins are the multimodal answer for symmetric objects.
    """
    probs = torch.softmax(out["logits"], 1)
    k = min(k, probs.shape[1])
    p, bins = probs.topk(k, dim=1)
    if spec.head == "classification":
        return bins, p, dic.key_R[bins]
    delta = out["delta"]
    d = delta[torch.arange(len(bins), device=delta.device)[:, None], bins] if delta.dim() == 3 \
        else delta[:, None, :].expand(-1, k, -1)
    if spec.combine == "exp":
        return bins, p, dic.key_R[bins] @ so3_exp(d)
    return bins, p, so3_exp(dic.centres[bins] + d)
