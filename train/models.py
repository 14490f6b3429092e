"""The 11 models of the paper as one table of choices, and the network that runs them.

| name | head           | assignment | delta    | loss on                   | combine        |
|------|----------------|------------|----------|---------------------------|----------------|
| R_E  | regression     | -          | -        | pose, Euclidean           | -              |
| R_G  | regression     | -          | -        | pose, geodesic            | -              |
| C    | classification | hard       | -        | bin, cross-entropy        | key pose       |
| M_S  | bin & delta    | hard       | shared   | delta, Euclidean          | add            |
| M_G  | bin & delta    | hard       | shared   | final pose, geodesic      | add            |
| M_R  | bin & delta    | hard       | shared   | tangent delta, Euclidean  | R~_k exp(delta)|
| M_P  | bin & delta    | soft (KL)  | shared   | expected geodesic         | add            |
| M_S+, M_G+, M_R+, M_P+: the same with one delta network per bin (K = 16)  |

Choices the paper's notation leaves open follow the authors' released code:
* the bin that enters a final-pose loss (M_G, M_G+) and every prediction is the
  argmax predicted bin;
* M_S and M_R (and their "+" variants) take the residual target, and in the "+"
  variants the delta network, from the ground-truth bin l*;
* at test time the pose is z_argmax + delta_argmax (M_R, M_R+: R~_argmax exp(delta));
* C predicts the key pose of the argmax bin;
* M_P, M_P+: KL(p* || p) with p = softmax(bin logits), plus alpha sum_k p_k L(R*, exp(z_k +
  delta_k)) (delta_k = the shared delta in M_P); gradients flow through p_k as written.
* M_G, M_G+ start from one epoch of M_S, M_S+ (``init_from``).

Network: a torchvision feature network (ResNet-50 up to the 2048-d pooled feature by
default) and, per category, the heads of the paper's appendix: regression
2048-1000-500-3; classification / bin 2048-1000-500-K; shared delta 2048-1000-500-3;
per-bin delta 2048-100-3 for each of the 16 bins. All categories' heads are batched
(:mod:`bindelta.train.heads`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from bindelta import CATEGORIES
from bindelta.train.heads import GroupedMLP, Packing, PerBinDelta


@dataclass(frozen=True)
class ModelSpec:
    name: str
    head: str  # "regression" | "classification" | "bindelta"
    loss: str  # "euclidean" | "geodesic" | "bin" | "delta" | "final_geodesic" | "tangent" | "expected_geodesic"
    assignment: str = "-"  # "hard" | "soft"
    delta: str = "-"  # "shared" | "per_bin"
    combine: str = "-"  # "add" | "exp" | "key"
    K: int = 0
    alpha: float = 1.0
    init_from: str | None = None
    summary: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


MODELS: dict[str, ModelSpec] = {m.name: m for m in [
    ModelSpec("R_E", "regression", "euclidean", summary="regression baseline, Euclidean loss on the axis-angle pose"),
    ModelSpec("R_G", "regression", "geodesic", summary="regression baseline, geodesic loss on the pose"),
    ModelSpec("C", "classification", "bin", "hard", combine="key", K=100,
              summary="classification baseline: cross-entropy over 100 K-Means key poses"),
    ModelSpec("M_S", "bindelta", "delta", "hard", "shared", "add", 100, 1.0,
              summary="simple bin & delta: cross-entropy + Euclidean loss on the delta"),
    ModelSpec("M_G", "bindelta", "final_geodesic", "hard", "shared", "add", 100, 1.0, "M_S",
              summary="geodesic bin & delta: cross-entropy + geodesic loss on z_l + delta (1 epoch of M_S first)"),
    ModelSpec("M_R", "bindelta", "tangent", "hard", "shared", "exp", 100, 0.1,
              summary="Riemannian bin & delta: cross-entropy + Euclidean loss to log(R~_l^T R*)"),
    ModelSpec("M_P", "bindelta", "expected_geodesic", "soft", "shared", "add", 100, 1.0,
              summary="probabilistic bin & delta: KL to soft labels + expected geodesic loss"),
    ModelSpec("M_S+", "bindelta", "delta", "hard", "per_bin", "add", 16, 1.0,
              summary="M_S with one delta network per bin (16 bins)"),
    ModelSpec("M_G+", "bindelta", "final_geodesic", "hard", "per_bin", "add", 16, 10.0, "M_S+",
              summary="M_G with one delta network per bin (16 bins, alpha 10; 1 epoch of M_S+ first)"),
    ModelSpec("M_R+", "bindelta", "tangent", "hard", "per_bin", "exp", 16, 0.1,
              summary="M_R with one delta network per bin (16 bins)"),
    ModelSpec("M_P+", "bindelta", "expected_geodesic", "soft", "per_bin", "add", 16, 1.0,
              summary="M_P with one delta network per bin (16 bins)"),
]}


def get_spec(name: str) -> ModelSpec:
    if name not in MODELS:
        raise KeyError(f"unknown model {name!r}; valid: {', '.join(MODELS)} (bindelta train --list)")
    return MODELS[name]


def feature_network(backbone: str = "resnet50") -> tuple[nn.Module, int]:
    """torchvision ``backbone`` without its classifier, and its feature size (2048 for ResNet-50)."""
    import torchvision

    try:
        net = torchvision.models.get_model(backbone, weights=None)
    except ValueError:
        raise ValueError(f"unknown --backbone {backbone!r}; use a torchvision model such as resnet18, resnet50") from None
    if hasattr(net, "fc") and isinstance(net.fc, nn.Linear):
        dim = net.fc.in_features
        net.fc = nn.Identity()
    else:
        raise ValueError(f"--backbone {backbone}: only torchvision ResNet-style networks (with .fc) are supported")
    return net, dim


class PoseNet(nn.Module):
    """Feature network + per-category heads for one ModelSpec.

    forward(images (B, 3, H, W), categories (B,)) -> dict with, by head:
      regression: ``y`` (B, 3) axis-angle;
      classification / bindelta: ``logits`` (B, K);
      bindelta: ``delta`` (B, 3) shared, or (B, K, 3) per bin.
    """

    def __init__(self, spec: ModelSpec, K: int | None = None, backbone: str = "resnet50",
                 n_categories: int = len(CATEGORIES)):
        super().__init__()
        self.spec = spec
        self.K = int(K if K is not None else spec.K)
        self.features, dim = feature_network(backbone)
        self.n_categories = n_categories
        wide = [dim, 1000, 500]
        if spec.head == "regression":
            self.pose = GroupedMLP(n_categories, wide + [3])
        else:
            self.bin = GroupedMLP(n_categories, wide + [self.K])
            if spec.head == "bindelta":
                self.delta = (GroupedMLP(n_categories, wide + [3]) if spec.delta == "shared"
                              else PerBinDelta(n_categories, self.K, [dim, 100, 3]))

    def heads(self, f: torch.Tensor, categories: torch.Tensor) -> dict:
        p = Packing(categories, self.n_categories)
        x = p.pack(f)
        if self.spec.head == "regression":
            return {"y": p.unpack(self.pose(x, p.mask))}
        out = {"logits": p.unpack(self.bin(x, p.mask))}
        if self.spec.head == "bindelta":
            out["delta"] = p.unpack(self.delta(x, p.mask))
        return out

    def forward(self, images: torch.Tensor, categories: torch.Tensor) -> dict:
        f = self.features(images)
        return self.heads(f.float(), categories)
