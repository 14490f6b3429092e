"""Per-category pose heads as batched tensor operations, with the authors' whole-batch BatchNorm.

The paper has one pose network per category, its output chosen by the object's
category. The authors' code (``binDeltaModels.py``, ``OneBinDeltaModel.forward``) runs
every category's network on the whole batch and then selects each sample's output by
its category, so each head's BatchNorm statistics come from all samples of the batch,
however few of them belong to that head's category. Here the same happens in a few
large tensor operations, with no Python loop over categories or bins:

* the first layer of all G heads is one matrix product (B, F) @ (F, G * H);
* hidden layers are one ``einsum`` over the G stacked weights;
* BatchNorm is one ``nn.BatchNorm1d`` over the G * H features of the batch (so every
  head normalises over all B samples, and keeps its own affine and running statistics);
* the last layer's outputs are selected by each sample's group.

So statistics do not depend on how many samples of a category a batch (or a rank under
DDP) holds: with one car in the batch the car head still normalises over the batch.
Cost: each head runs on every sample, about 1% of a ResNet-50 step at the paper's
sizes (benchmarks/train_step.py).

Layers: Linear (no bias) - BatchNorm - ReLU per hidden layer, then Linear with bias,
as the paper's appendix ("Input-FC-BN-ReLU-FC-BN-ReLU-FC-Output"). Weights start as
``nn.Linear`` does: uniform in +-1/sqrt(fan_in).

Shapes: B samples, F input features, G groups (categories), K bins.
"""
from __future__ import annotations

import math

import torch
from torch import nn


def _uniform(shape, fan_in: int) -> nn.Parameter:
    bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation
    return nn.Parameter(torch.empty(shape).uniform_(-bound, bound))


def _select(y: torch.Tensor, groups: torch.Tensor) -> torch.Tensor:
    """(B, G, ...) -> (B, ...): each sample's own group."""
    return y[torch.arange(len(groups), device=y.device), groups]


class GroupedMLP(nn.Module):
    """G networks of ``sizes`` = [in, hidden..., out], applied to every sample.

    forward(x (B, in), groups (B,) int64 in [0, G)) -> (B, out): sample i's output from
    network ``groups[i]``; every network's BatchNorm sees all B samples.
    Parameters: ``first`` (in, G, h1); ``hidden[j]`` (G, h_j, h_j+1); ``last`` (G, h, out)
    and ``last_bias`` (G, out); ``norms[j]`` BatchNorm1d(G * h_j).
    """

    def __init__(self, groups: int, sizes: list[int]):
        super().__init__()
        if len(sizes) < 3:
            raise ValueError("a pose network has at least one hidden layer: [in, hidden, ..., out]")
        self.groups, self.sizes = groups, list(sizes)
        fan_in, *hidden, out = sizes
        self.first = _uniform((fan_in, groups, hidden[0]), fan_in)
        self.hidden = nn.ParameterList([_uniform((groups, a, b), a) for a, b in zip(hidden[:-1], hidden[1:])])
        self.norms = nn.ModuleList([nn.BatchNorm1d(groups * h) for h in hidden])
        self.last = _uniform((groups, hidden[-1], out), hidden[-1])
        self.last_bias = _uniform((groups, out), hidden[-1])

    def _bn_relu(self, j: int, h: torch.Tensor) -> torch.Tensor:
        """(B, G, h) -> BatchNorm over the batch, per group and feature -> ReLU."""
        B, G, H = h.shape
        return torch.relu(self.norms[j](h.reshape(B, G * H))).view(B, G, H)

    def forward(self, x: torch.Tensor, groups: torch.Tensor) -> torch.Tensor:
        B = x.shape[0]
        h = self._bn_relu(0, (x @ self.first.flatten(1)).view(B, self.groups, -1))
        for j, w in enumerate(self.hidden):
            h = self._bn_relu(j + 1, torch.einsum("bgi,gio->bgo", h, w))
        return _select(torch.einsum("bgh,gho->bgo", h, self.last) + self.last_bias, groups)


class PerBinDelta(nn.Module):
    """One delta network per bin per group (the "+" models), ``sizes`` = [in, hidden, out]
    (the paper's 2048-100-3), evaluated for every bin at once.

    forward(x (B, in), groups (B,)) -> (B, K, out): the K bins' deltas of each sample's group.
    Parameters: ``first`` (in, G, K, hidden), ``norm`` BatchNorm1d(G * K * hidden),
    ``second`` (G, K, hidden, out), ``second_bias`` (G, K, out).
    """

    def __init__(self, groups: int, bins: int, sizes: list[int]):
        super().__init__()
        if len(sizes) != 3:
            raise ValueError("a per-bin delta network is in-hidden-out (the paper's 2048-100-3)")
        fan_in, hidden, out = sizes
        self.groups, self.bins, self.hidden_size = groups, bins, hidden
        self.first = _uniform((fan_in, groups, bins, hidden), fan_in)
        self.norm = nn.BatchNorm1d(groups * bins * hidden)
        self.second = _uniform((groups, bins, hidden, out), hidden)
        self.second_bias = _uniform((groups, bins, out), hidden)

    def forward(self, x: torch.Tensor, groups: torch.Tensor) -> torch.Tensor:
        B = x.shape[0]
        h = torch.relu(self.norm(x @ self.first.flatten(1)))
        h = _select(h.view(B, self.groups, self.bins, self.hidden_size), groups)  # (B, K, hidden)
        return torch.einsum("bkh,bkho->bko", h, self.second[groups]) + self.second_bias[groups]
