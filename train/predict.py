"""The prediction rule of every model: the argmax bin refined by its delta (one ``refine``
shared by the single prediction and the top-k hypotheses), and, as an option of eval and
predict (``--tta mirror``), the same pooled with the answer on the image's mirror image.
Sources in :mod:`bindelta.train.models`.

Shapes: B samples, K key poses; ``out`` the network's outputs (``y`` (B, 3); ``logits``
(B, K); ``delta`` (B, 3) shared or (B, K, 3) per bin); rotations (..., 3, 3).
"""
from __future__ import annotations

import math

import torch

from bindelta.geometry import geodesic_distance, so3_exp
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


# --------------------------------------------------------------------------- #
# mirror test-time augmentation (eval / predict --tta mirror; not in the paper)
# --------------------------------------------------------------------------- #
#: the categories --tta mirror leaves to the image alone: their objects need not be their own
#: mirror images. An aircraft carrier's island stands on its starboard side (the library's
#: carriers too, assets/categories.py), so a carrier's mirror image shows a ship the library
#: never renders. Chosen on the development set's one boat: with make transfer's recipe at
#: training seeds 0-2 the real carrier's mirror images read at 104.9-126.8 degrees against
#: 57.9-117.9 for its images, and pooled over every category the carrier read worse in 4 of
#: its 6 figures (benchmarks/results/mirror_consistency{,_seed1,_seed2}.md, the "pooled"
#: column; docs/synthetic-to-real.md, "Mirror test-time augmentation"). The other 11
#: categories' CAD frames are mirror-symmetric about x = 0 (geometry.flip_viewpoint).
MIRROR_ASYMMETRIC = ("boat",)

#: how hypotheses of the two passes are pooled (:func:`fuse_hypotheses`): the kernel width in
#: degrees, and how many of each pass's most likely bins compete as the answer. Set before the
#: pooling was first measured and not tuned since: 20 degrees is under the 30 of Acc_pi/6 and
#: under the spacing of the quick preset's 16 key poses, so that two passes pool only poses
#: that are the same answer; 3 is eval's --top-k.
FUSION_SIGMA_DEG, FUSION_CANDIDATES = 20.0, 3


def hypotheses(spec: ModelSpec, out: dict, dic: DictionaryTensors | None) -> tuple[torch.Tensor, torch.Tensor]:
    """(probabilities (B, n), poses (B, n, 3, 3)): every bin with its refined pose (bin
    models, n = K), or the one regressed pose with probability 1 (n = 1)."""
    if spec.head == "regression":
        R = so3_exp(out["y"])[:, None]
        return torch.ones(R.shape[:2], dtype=R.dtype, device=R.device), R
    probs = torch.softmax(out["logits"], 1)
    bins = torch.arange(probs.shape[1], device=probs.device).expand(len(probs), -1)
    return probs, refine(spec, out, dic, bins)


def fuse_hypotheses(passes: list[tuple[torch.Tensor, torch.Tensor]], sigma_deg: float = FUSION_SIGMA_DEG,
                    candidates: int = FUSION_CANDIDATES) -> torch.Tensor:
    """(B, 3, 3): the pose most likely under the passes' pooled answers.

    ``passes``: per forward pass (probabilities (B, n), poses (B, n, 3, 3)), each pass's
    poses in the same frame. Each pass is a mixture of its poses weighted by their
    probabilities, smoothed by a Gaussian kernel of ``sigma_deg`` on the geodesic angle; the
    answer is, of each pass's ``candidates`` most likely poses, the one where the mixtures'
    sum is highest. Two passes that agree reinforce each other; where they disagree (the
    front read for the back in one of them), the pose with more of both passes' mass near
    it wins, which the argmax of either pass alone cannot see."""
    cands = []
    for p, R in passes:
        top = p.topk(min(candidates, p.shape[1]), dim=1).indices
        cands.append(R[torch.arange(len(p), device=p.device)[:, None], top])
    cands = torch.cat(cands, 1)  # (B, C, 3, 3)
    sigma = math.radians(sigma_deg)
    score = sum((p[:, None] * torch.exp(-0.5 * (geodesic_distance(cands[:, :, None], R[:, None]) / sigma) ** 2)).sum(-1)
                for p, R in passes)  # (B, C)
    return cands[torch.arange(len(cands), device=cands.device), score.argmax(1)]


def predict_mirrored(spec: ModelSpec, out: dict, out_mirror: dict | None, dic: DictionaryTensors | None,
                     use_mirror: torch.Tensor, members: tuple = ()) -> torch.Tensor:
    """(B, 3, 3): the pose from an image and its left-right mirror image (``out_mirror``:
    the network's outputs on ``image.flip(-1)``), the mirror pass's poses taken back by
    S R S (geometry.flip_rotation: (a, e, theta) -> (-a, e, -theta)) and the two pooled by
    :func:`fuse_hypotheses`. Where ``use_mirror`` (B,) is False (MIRROR_ASYMMETRIC), or
    ``out_mirror`` is None, the image's own prediction (:func:`predict`).

    ``members``: an ensemble's other networks (eval --ensemble), each ``(out, out_mirror,
    dic)`` on the same images (``out_mirror`` None without the mirror pass); every network's
    passes are pooled alike, and where the mirror is not used its networks' image passes."""
    from bindelta.geometry import flip_rotation

    answers = [(out, out_mirror, dic), *members]
    plain = [hypotheses(spec, o, d) for o, _, d in answers]
    mirrored = [(pm, flip_rotation(Rm.clone())) for pm, Rm in
                (hypotheses(spec, om, d) for _, om, d in answers if om is not None)]
    alone = fuse_hypotheses(plain) if members else predict(spec, out, dic)[0]
    if not mirrored:
        return alone
    fused = fuse_hypotheses(plain + mirrored)
    return torch.where(use_mirror.to(fused.device)[:, None, None], fused, alone)
