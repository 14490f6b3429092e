"""The 11 models of the paper as one table of choices, and the network that runs them.

| name | head           | assignment | delta    | loss on                   | combine        | K   | alpha |
|------|----------------|------------|----------|---------------------------|----------------|-----|-------|
| R_E  | regression     | -          | -        | pose, Euclidean           | -              | -   | -     |
| R_G  | regression     | -          | -        | pose, geodesic            | -              | -   | -     |
| C    | classification | hard       | -        | bin, cross-entropy        | key pose       | 100 | -     |
| M_S  | bin & delta    | hard       | shared   | delta, Euclidean          | add            | 100 | 1     |
| M_G  | bin & delta    | hard       | shared   | final pose, geodesic      | add            | 200 | 1     |
| M_R  | bin & delta    | hard       | shared   | tangent delta, Euclidean  | R~_k exp(delta)| 100 | 0.1   |
| M_P  | bin & delta    | soft (KL)  | shared   | expected geodesic         | add            | 100 | 1     |
| M_S+, M_G+, M_R+, M_P+: the same with one delta network per bin, K = 16; alpha 1, 10, 0.1, 1 |

Every choice below follows the paper (``shared/paper``, section and equation given);
where the paper is silent, the authors' released code (JHUVisionLab/multi-modal-regression,
file and function given). Notation: l* the ground-truth (K-Means) bin, l^ = argmax_k of
the predicted bin scores, z_k the key poses, R~_k = exp(z_k), delta_k the delta of bin k
(the one shared delta in the shared models).

Losses (one function each in :mod:`bindelta.train.losses`):

* R_E ||y* - y||^2 (eq. 1); R_G L(R*, exp(y)) (eq. 2); C CE(l*, logits) (eq. 3).
* M_S: CE(l*) + alpha ||(y* - z_l*) - delta||^2 (eq. 4: the residual target uses the
  ground-truth bin, "delta y*_n = y*_n - z_{l*_n}"). M_S+: the delta network is the
  predicted bin's, delta_l^ (eq. 8 indexes delta by l_n, the predicted label; so does
  ``learnSimpleBDModel_multires.py``: ``my_model.forward`` picks the per-bin output
  by ``torch.max`` of the bin scores).
* M_G, M_G+: CE(l*) + alpha L(R*, exp(z_l^ + delta_l^)) (eqs. 5, 9; ``binDeltaLosses.py``
  ``loss_m1``: ``torch.max`` of the scores selects the key pose).
* M_R, M_R+: CE(l*) + alpha ||log(R~_l^^T R*) - delta_l^||^2: the tangent target is taken
  at the *predicted* bin (eqs. 7, 10 write R~_{l_n} with l_n the predicted label;
  ``binDeltaLosses.py`` ``loss_m2`` selects the residual of the argmax bin from the
  residuals to every key pose, ``dataGenerators.py`` ``get_residuals``).
* M_P, M_P+: KL(p* || softmax(logits)) + alpha sum_k p_k L(R*, exp(z_k + delta_k)), p the
  predicted probabilities (eqs. 6, 11; ``loss_m3`` / ``loss_m4``), with the soft target
  p*_k proportional to exp(-gamma ||y* - z_k||^2) (eq. 6). **gamma = 10**, the authors'
  value (``binDeltaGenerators.py`` ``XPBDGenerator``: ``np.exp(-10.0*cdist(...))``); the
  paper gives no number. With gamma = 1 and K = 100 the target is nearly flat (mean
  max p* about 0.05). ``--gamma`` changes it.
* Reductions are the authors' (the paper's alphas were chosen under them): every
  squared term is a mean over the batch and the 3 components (``nn.MSELoss()``), the KL
  divergence a mean over the batch and the K bins (``nn.KLDivLoss()``), the geodesic and
  expected geodesic terms a mean over the batch (``axisAngle.py`` ``geodesic_loss``,
  ``loss_m3``: ``torch.mean``); :mod:`bindelta.train.losses` gives the lines.
* Regression baselines R_E, R_G end in y = pi tanh(.) per component, as the authors'
  ``axisAngle.py`` ``model_3layer.forward`` (75c8f74, line 88: ``x =
  np.pi*F.tanh(self.fc3(x))``; the pose network of ``learnEuclideanRegressionModel.py`` and
  ``learnGeodesicRegressionModel.py``): each
  component of the axis-angle output lies in (-pi, pi). That bounds the output to the cube
  of half-side pi (the ball of radius pi in the max-norm), not the Euclidean pi-ball the
  paper's bijection uses (theta in [0, pi)); exp of a vector beyond the ball is still a
  rotation, so nothing breaks. The deltas stay linear (``binDeltaModels.py``
  ``res_3layer``, ``res_2layer``).

Prediction (every model, :func:`bindelta.train.predict.predict`): the argmax bin's key
pose plus its delta, z_l^ + delta_l^ (M_R, M_R+: R~_l^ exp(delta_l^); C: the key pose
R~_l^), as eq. 6's "the predicted pose is y_n = z_{l_n} + delta y_n" and every
``testing()`` of the authors' scripts.

K (the pose dictionary). C, M_S, M_R, M_P: 100 (appendix: "2048-1000-500-100 where 100 is
the size of the K-Means dictionary"). "+" models: 16 (appendix). **M_G: 200.** The
appendix says 100, but Table 1's M_G row (11.44 / 0.8439) is exactly the K = 200 row of
the K ablation (Table 3), whose K = 100 row (11.48 / 0.8335) is also the alpha = 1 row of
the alpha ablation (Table 5); and ``learnGeodesicBDModel.py`` defaults to
``--dict_size 200``. So Table 1's M_G used K = 200; ``--kmeans 100`` trains the ablation's
setting, and ``bindelta eval`` then prints the K = 100 row beside it
(:mod:`bindelta.evaluate.paper_tables` says which K and alpha each published row used).

alpha. Appendix: 1 for M_S, M_G, M_P, M_S+, M_P+; 10 for M_G+; 0.1 for M_R, M_R+. This
fixed weight is the default (``--preset paper`` included). ``--alpha adaptive`` is the
weighting of the authors' later ``learnGeodesicBDModel.py``: the regression term is
weighted by exp(-s) with s = log of the previous step's regression loss (geodesic
losses), and in the M_S warm-up by 0.5 exp(-2 s) with s = 0.5 log of it (squared
losses); s starts at 0 in each phase. As far as the evidence goes Table 1 was trained with
the fixed alphas: the paper's alpha ablations (Tables 5 and 6) vary a fixed alpha, Table
1's M_G+ row is Table 6's alpha = 10 row, and the paper-era ``*_multires.py`` scripts
pass fixed weights (``loss_m0(1.0)``, ``loss_m2(0.1, ...)``, the appendix's values).

Initialisation. M_G and M_G+ first train one epoch of M_S and M_S+ (appendix: "we
initialize the network weights with 1 epoch of training over the models M_S and M_S+"),
the same network, then their own epochs. One Adam optimiser runs through both phases
and the learning rate decays by 0.1 per epoch of the main phase, the warm-up at the
initial rate (``learnGeodesicBDModel_multires.py``: one ``optim.Adam``,
``scheduler.step()`` at the start of each main epoch). With the paper preset's epoch
(:mod:`bindelta.train.trainer`) the warm-up is thousands of steps; ``--init-steps``
sets it. Every other model starts from the ImageNet backbone (appendix).

Network: a feature network from :mod:`bindelta.train.backbones` (ResNet-50 up to its
2048-d pooled feature in the paper; ``--backbone``) and, per category, the appendix's
heads: regression 2048-1000-500-3; classification / bin 2048-1000-500-K; shared delta
2048-1000-500-3; per-bin delta 2048-100-3 for each bin (input size = the backbone's
feature size). The heads run on every sample with whole-batch BatchNorm, as the authors'
``OneBinDeltaModel`` (:mod:`bindelta.train.heads`), and always in float32: under CUDA's
bf16 autocast only the backbone runs in bf16.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal, get_args, get_type_hints

import torch
from torch import nn

from bindelta import CATEGORIES
from bindelta.errors import BindeltaError
from bindelta.train.heads import GroupedMLP, PerBinDelta

Head = Literal["regression", "classification", "bindelta"]
LossKind = Literal["euclidean", "geodesic", "bin", "delta", "final_geodesic", "tangent", "expected_geodesic"]
Assignment = Literal["-", "hard", "soft"]
Delta = Literal["-", "shared", "per_bin"]
Combine = Literal["-", "add", "exp", "key"]


class ModelError(BindeltaError):
    """An unknown model name, or a model row whose choices do not exist (one line)."""


@dataclass(frozen=True)
class ModelSpec:
    """One row of the table: the model's choices. Every Literal-typed field is checked when
    the row is made, so a typo (``delta="perbin"``) fails at once instead of building
    another network."""

    name: str
    head: Head
    loss: LossKind
    assignment: Assignment = "-"
    delta: Delta = "-"
    combine: Combine = "-"
    K: int = 0
    alpha: float = 1.0
    init_from: str | None = None
    summary: str = ""

    def __post_init__(self):
        for field_name, kind in get_type_hints(type(self)).items():
            choices = get_args(kind)
            if choices and all(isinstance(c, str) for c in choices) and getattr(self, field_name) not in choices:
                raise ModelError(f"model {self.name}: {field_name} {getattr(self, field_name)!r} is not one of "
                                 f"{', '.join(choices)}")
        if (self.head == "regression") != (self.K == 0) or (self.head == "bindelta") != (self.delta != "-"):
            raise ModelError(f"model {self.name}: K and delta go with the bin heads only")

    def to_dict(self) -> dict:
        return asdict(self)


MODELS: dict[str, ModelSpec] = {m.name: m for m in [
    ModelSpec("R_E", "regression", "euclidean", summary="regression baseline, Euclidean loss on the axis-angle pose"),
    ModelSpec("R_G", "regression", "geodesic", summary="regression baseline, geodesic loss on the pose"),
    ModelSpec("C", "classification", "bin", "hard", combine="key", K=100,
              summary="classification baseline: cross-entropy over 100 K-Means key poses"),
    ModelSpec("M_S", "bindelta", "delta", "hard", "shared", "add", 100, 1.0,
              summary="simple bin & delta: cross-entropy + Euclidean loss on the delta"),
    ModelSpec("M_G", "bindelta", "final_geodesic", "hard", "shared", "add", 200, 1.0, "M_S",
              summary="geodesic bin & delta: cross-entropy + geodesic loss on z_l + delta (K 200; M_S first)"),
    ModelSpec("M_R", "bindelta", "tangent", "hard", "shared", "exp", 100, 0.1,
              summary="Riemannian bin & delta: cross-entropy + Euclidean loss to log(R~_l^T R*)"),
    ModelSpec("M_P", "bindelta", "expected_geodesic", "soft", "shared", "add", 100, 1.0,
              summary="probabilistic bin & delta: KL to soft labels + expected geodesic loss"),
    ModelSpec("M_S+", "bindelta", "delta", "hard", "per_bin", "add", 16, 1.0,
              summary="M_S with one delta network per bin (16 bins)"),
    ModelSpec("M_G+", "bindelta", "final_geodesic", "hard", "per_bin", "add", 16, 10.0, "M_S+",
              summary="M_G with one delta network per bin (16 bins, alpha 10; M_S+ first)"),
    ModelSpec("M_R+", "bindelta", "tangent", "hard", "per_bin", "exp", 16, 0.1,
              summary="M_R with one delta network per bin (16 bins)"),
    ModelSpec("M_P+", "bindelta", "expected_geodesic", "soft", "per_bin", "add", 16, 1.0,
              summary="M_P with one delta network per bin (16 bins)"),
]}


def get_spec(name: str) -> ModelSpec:
    if name not in MODELS:
        raise ModelError(f"unknown model {name!r}; valid: {', '.join(MODELS)} (bindelta train --list)")
    return MODELS[name]


class PoseNet(nn.Module):
    """Feature network + per-category heads for one ModelSpec.

    categories: the categories the network has heads for (default all 12), in
    CATEGORIES order; ``forward`` takes indices into CATEGORIES and maps them to heads.
    features: a built :class:`bindelta.train.backbones.FeatureNetwork` (default: the
    backbone ``backbone`` with random weights, e.g. to load a checkpoint into).

    bounded: the regression output is pi tanh(.) per component (the authors'); False only for
    runs made before that (their config has no ``regression_output``).

    forward(images (B, 3, H, W) uint8 or float in [0, 1], categories (B,) int64) -> dict:
      regression: ``y`` (B, 3) axis-angle;
      classification / bindelta: ``logits`` (B, K);
      bindelta: ``delta`` (B, 3) shared, or (B, K, 3) per bin.
    """

    def __init__(self, spec: ModelSpec, K: int | None = None, backbone: str = "resnet50",
                 categories=CATEGORIES, features: nn.Module | None = None, bounded: bool = True):
        super().__init__()
        from bindelta.train.backbones import build

        self.spec = spec
        # regression output pi tanh(.) (the authors'); False: linear, as runs made before it
        self.bounded = bool(bounded)
        self.K = int(K if K is not None else spec.K)
        self.categories = [c for c in CATEGORIES if c in set(categories)]
        if not self.categories:
            raise ValueError("a PoseNet needs at least one category")
        self.features = features if features is not None else build(backbone, pretrained=False)[0]
        dim = self.features.dim
        slot = torch.full((len(CATEGORIES),), -1, dtype=torch.long)
        slot[[CATEGORIES.index(c) for c in self.categories]] = torch.arange(len(self.categories))
        self.register_buffer("slot", slot, persistent=False)
        G = len(self.categories)
        wide = [dim, 1000, 500]
        if spec.head == "regression":
            self.pose = GroupedMLP(G, wide + [3])
        else:
            self.bin = GroupedMLP(G, wide + [self.K])
            if spec.head == "bindelta":
                self.delta = (GroupedMLP(G, wide + [3]) if spec.delta == "shared"
                              else PerBinDelta(G, self.K, [dim, 100, 3]))

    def heads(self, f: torch.Tensor, categories: torch.Tensor) -> dict:
        """The heads on features f (B, D), float32 even under autocast."""
        groups = self.slot[categories.long()]
        if not self.training and bool((groups < 0).any()):
            missing = sorted({CATEGORIES[int(c)] for c in categories[groups < 0]})
            raise ValueError(f"no head for {', '.join(missing)}: this network was trained on "
                             f"{', '.join(self.categories)}")
        with torch.autocast(f.device.type, enabled=False):
            f = f.float()
            if self.spec.head == "regression":
                # pi tanh per component: the authors' axisAngle.py model_3layer (module docstring)
                y = self.pose(f, groups)
                return {"y": math.pi * torch.tanh(y) if self.bounded else y}
            out = {"logits": self.bin(f, groups)}
            if self.spec.head == "bindelta":
                out["delta"] = self.delta(f, groups)
            return out

    def forward(self, images: torch.Tensor, categories: torch.Tensor, domains: torch.Tensor | None = None) -> dict:
        """domains: (B,) labels (e.g. real True / rendered False) or None. With two or more
        domains in the batch, each domain runs through the network on its own, so every
        BatchNorm (backbone and heads) normalises one domain at a time, as the authors' two
        forward passes (``learnGeodesicBDModel_multires.py``, ``training_m0`` /
        ``training_m1``: ``output_real = model(xdata_real, ...)`` line 124, then
        ``output_render = model(xdata_render, ...)`` line 129, at commit 75c8f74); the outputs
        come back in the batch's order. One
        forward call, so DistributedDataParallel sees one pass per step."""
        if domains is None:
            return self.heads(self.features(images), categories)
        values = torch.unique(domains)
        if len(values) < 2:
            return self.heads(self.features(images), categories)
        index = [torch.nonzero(domains == v).squeeze(1) for v in values]
        parts = [self.heads(self.features(images[i]), categories[i]) for i in index]
        inverse = torch.argsort(torch.cat(index))
        return {k: torch.cat([p[k] for p in parts])[inverse] for k in parts[0]}
