"""Per-category pose heads as batched tensor operations.

The paper has one pose network per category, chosen by the ground-truth category.
Here all categories' networks live in stacked weight tensors, and a batch is packed
into a (groups, rows, features) layout once (samples of a category together, padded
to the largest group), so every layer is one ``bmm`` over all categories and no
Python loop runs over categories or bins. With the paper's balanced batches (8 images
of every category) the padding is empty.

Layers are Linear (no bias) - BatchNorm - ReLU (hidden) and a final Linear with bias,
as the paper's appendix. BatchNorm statistics are per category (each category's
network has its own BatchNorm, as separate networks would).
"""
from __future__ import annotations

import math

import torch
from torch import nn


class Packing:
    """Where each sample of a batch sits in the (groups, rows) layout.

    groups: (B,) int64 group (category) of each sample; n_groups: total groups.
    """

    def __init__(self, groups: torch.Tensor, n_groups: int):
        groups = groups.long()
        B = groups.numel()
        order = torch.argsort(groups, stable=True)
        counts = torch.bincount(groups, minlength=n_groups)
        starts = torch.cumsum(counts, 0) - counts
        sorted_groups = groups[order]
        rank = torch.arange(B, device=groups.device) - starts[sorted_groups]
        self.rows = int(counts.max().item()) if B else 0
        self.n_groups = n_groups
        self.group_of = sorted_groups  # (B,) per packed entry
        self.row_of = rank
        self.order = order
        self.counts = counts
        mask = torch.zeros(n_groups, max(self.rows, 1), dtype=torch.bool, device=groups.device)
        mask[sorted_groups, rank] = True
        self.mask = mask  # (G, rows)

    def pack(self, x: torch.Tensor) -> torch.Tensor:
        """(B, F) -> (G, rows, F), zeros where padded."""
        out = x.new_zeros(self.n_groups, max(self.rows, 1), x.shape[-1])
        out[self.group_of, self.row_of] = x[self.order]
        return out

    def unpack(self, y: torch.Tensor) -> torch.Tensor:
        """(G, rows, ...) -> (B, ...) in the batch's original order."""
        packed = y[self.group_of, self.row_of]
        out = torch.empty_like(packed)
        out[self.order] = packed
        return out


class GroupedBatchNorm(nn.Module):
    """BatchNorm1d with separate statistics and affine parameters per group, on packed input."""

    def __init__(self, groups: int, features: int, momentum: float = 0.1, eps: float = 1e-5):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(groups, features))
        self.bias = nn.Parameter(torch.zeros(groups, features))
        self.register_buffer("running_mean", torch.zeros(groups, features))
        self.register_buffer("running_var", torch.ones(groups, features))
        self.momentum, self.eps = momentum, eps

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """x: (G, rows, F) packed; mask: (G, rows) valid rows."""
        if self.training:
            m = mask.unsqueeze(-1).to(x.dtype)
            n = m.sum(1)  # (G, 1)
            present = (n > 0).to(x.dtype)
            mean = (x * m).sum(1) / n.clamp(min=1)
            var = (((x - mean.unsqueeze(1)) ** 2) * m).sum(1) / n.clamp(min=1)
            with torch.no_grad():
                unbiased = var * n / (n - 1).clamp(min=1)
                upd = self.momentum * present
                self.running_mean.mul_(1 - upd).add_(upd * mean.detach())
                self.running_var.mul_(1 - upd).add_(upd * unbiased.detach())
        else:
            mean, var = self.running_mean.to(x.dtype), self.running_var.to(x.dtype)
        y = (x - mean.unsqueeze(1)) * torch.rsqrt(var.unsqueeze(1) + self.eps)
        return y * self.weight.unsqueeze(1) + self.bias.unsqueeze(1)


class GroupedLinear(nn.Module):
    """One Linear per group, stacked: weight (G, in, out)."""

    def __init__(self, groups: int, fan_in: int, fan_out: int, bias: bool = True):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(groups, fan_in, fan_out))
        self.bias = nn.Parameter(torch.empty(groups, 1, fan_out)) if bias else None
        bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        if self.bias is not None:
            nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.bmm(x, self.weight.to(x.dtype))
        return y + self.bias.to(x.dtype) if self.bias is not None else y


class GroupedMLP(nn.Module):
    """``sizes`` = [in, hidden..., out]: (Linear no bias - BN - ReLU) per hidden layer, then Linear.

    Applied to packed input (G, rows, in) with its mask; one network per group.
    """

    def __init__(self, groups: int, sizes: list[int]):
        super().__init__()
        self.sizes = list(sizes)
        self.linears = nn.ModuleList(
            [GroupedLinear(groups, a, b, bias=False) for a, b in zip(sizes[:-2], sizes[1:-1])]
            + [GroupedLinear(groups, sizes[-2], sizes[-1], bias=True)])
        self.norms = nn.ModuleList([GroupedBatchNorm(groups, b) for b in sizes[1:-1]])

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        for lin, bn in zip(self.linears[:-1], self.norms):
            x = torch.relu(bn(lin(x), mask))
        return self.linears[-1](x)


class PerBinDelta(nn.Module):
    """One delta network per bin per category (the "+" models): K nets of ``sizes`` per group,
    e.g. 2048-100-3, evaluated for every bin at once. Output (G, rows, K, out)."""

    def __init__(self, groups: int, bins: int, sizes: list[int]):
        super().__init__()
        if len(sizes) != 3:
            raise ValueError("a per-bin delta network is in-hidden-out (the paper's 2048-100-3)")
        fan_in, hidden, out = sizes
        self.bins, self.hidden, self.out = bins, hidden, out
        self.first = GroupedLinear(groups, fan_in, bins * hidden, bias=False)
        self.norm = GroupedBatchNorm(groups, bins * hidden)
        self.second = nn.Parameter(torch.empty(groups, bins, hidden, out))
        self.second_bias = nn.Parameter(torch.empty(groups, 1, bins, out))
        bound = 1.0 / math.sqrt(hidden)
        nn.init.uniform_(self.second, -bound, bound)
        nn.init.uniform_(self.second_bias, -bound, bound)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        G, rows, _ = x.shape
        h = torch.relu(self.norm(self.first(x), mask)).view(G, rows, self.bins, self.hidden)
        y = torch.einsum("gnkh,gkho->gnko", h, self.second.to(h.dtype))
        return y + self.second_bias.to(h.dtype)
