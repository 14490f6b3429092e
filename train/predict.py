"""The prediction rule of every model: the argmax bin refined by its delta (one ``refine``
shared by the single prediction and the top-k hypotheses). Sources in :mod:`bindelta.train.models`.

Shapes: B samples, K key poses; ``out`` the network's outputs (``y`` (B, 3); ``logits``
(B, K); ``delta`` (B, 3) shared or (B, K, 3) per bin); rotations (..., 3, 3).
"""
from __future__ import annotations

import torch

from bindelta.geometry import so3_exp
from bindelta.train.losses import DictionaryTensors
from bindelta.train.models import ModelSpec


def refine(spec: ModelSpec, out: dict, dic: DictionaryTensors, bins: torch.Tensor) -> torch.Tensor:
    """(B, k, 3, 3) the pose of each of the bins (B, k): z_j + delta_j (M_R, M_R+:
    R~_j exp(delta_j); C: the key pose R~_j), delta_j the bin's own delta (shared
    models: the one delta)."""
    if spec.head == "classification":
        return dic.key_R[bins]
    delta = out["delta"]
    d = (delta[torch.arange(len(bins), device=delta.device)[:, None], bins] if delta.dim() == 3
         else delta[:, None, :].expand(-1, bins.shape[1], -1))
    if spec.combine == "exp":
        return dic.key_R[bins] @ so3_exp(d)
    return so3_exp(dic.centres[bins] + d)


def predict(spec: ModelSpec, out: dict, dic: DictionaryTensors | None) -> tuple[torch.Tensor, torch.Tensor | None]:
    """(R (B, 3, 3), bin probabilities (B, K) or None): the argmax bin refined by its delta."""
    if spec.head == "regression":
        return so3_exp(out["y"]), None
    probs = torch.softmax(out["logits"], 1)
    return refine(spec, out, dic, probs.argmax(1, keepdim=True))[:, 0], probs


def top_k_poses(spec: ModelSpec, out: dict, dic: DictionaryTensors, k: int = 3):
    """For bin models: (bins (B, k), probabilities (B, k), refined rotations (B, k, 3, 3)),
    the most likely bins first. Several high bins are the multimodal answer for symmetric
    objects."""
    probs = torch.softmax(out["logits"], 1)
    p, bins = probs.topk(min(k, probs.shape[1]), dim=1)
    return bins, p, refine(spec, out, dic, bins)
