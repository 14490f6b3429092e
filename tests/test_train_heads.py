"""train/heads.py: the batched heads are the authors' per-category networks run on the whole batch."""
import pytest
import torch
from torch import nn

from bindelta.train.heads import GroupedMLP, PerBinDelta


def reference_networks(mlp: GroupedMLP) -> list[nn.Sequential]:
    """One torch network per group with the grouped weights, as the authors' bin_3layer."""
    nets = []
    sizes = mlp.sizes
    G = mlp.groups
    for g in range(G):
        layers = []
        weights = [mlp.first[:, g]] + [w[g] for w in mlp.hidden]
        for j, (w, h) in enumerate(zip(weights, sizes[1:-1])):
            lin = nn.Linear(w.shape[0], w.shape[1], bias=False)
            lin.weight.data = w.detach().T.clone()
            bn = nn.BatchNorm1d(h)
            sl = slice(g * h, (g + 1) * h)
            src = mlp.norms[j]
            bn.weight.data, bn.bias.data = src.weight.data[sl].clone(), src.bias.data[sl].clone()
            bn.running_mean.data, bn.running_var.data = src.running_mean[sl].clone(), src.running_var[sl].clone()
            layers += [lin, bn, nn.ReLU()]
        last = nn.Linear(sizes[-2], sizes[-1])
        last.weight.data, last.bias.data = mlp.last[g].detach().T.clone(), mlp.last_bias[g].detach().clone()
        nets.append(nn.Sequential(*layers, last))
    return nets


@pytest.mark.parametrize("train", [True, False])
def test_grouped_mlp_equals_one_network_per_category_on_the_whole_batch(train):
    torch.manual_seed(0)
    mlp = GroupedMLP(3, [8, 6, 5, 2])
    for bn in mlp.norms:  # non-trivial running statistics and affine parameters
        bn.running_mean.uniform_(-1, 1)
        bn.running_var.uniform_(0.5, 2)
        bn.weight.data.uniform_(0.5, 1.5)
        bn.bias.data.uniform_(-0.5, 0.5)
    refs = reference_networks(mlp)
    mlp.train(train)
    for r in refs:
        r.train(train)
    x = torch.randn(10, 8)
    groups = torch.tensor([2, 0, 0, 1, 2, 2, 0, 1, 1, 2])
    out = mlp(x, groups)
    # the authors: every category's network on the whole batch, then select by category
    full = torch.stack([r(x) for r in refs], 1)  # (B, G, out)
    torch.testing.assert_close(out, full[torch.arange(10), groups])
    if train:  # running statistics from the whole batch, per group
        for j, h in enumerate(mlp.sizes[1:-1]):
            for g, r in enumerate(refs):
                torch.testing.assert_close(mlp.norms[j].running_mean[g * h:(g + 1) * h], r[3 * j + 1].running_mean)


def test_one_sample_per_category_still_depends_on_its_image():
    """Per-category BatchNorm over one sample would output the bias alone: whole-batch
    BatchNorm keeps every head's output a function of its sample."""
    torch.manual_seed(0)
    mlp = GroupedMLP(12, [16, 10, 8, 3]).train()
    delta = PerBinDelta(12, 4, [16, 5, 3]).train()
    x = torch.randn(12, 16)
    groups = torch.arange(12)  # one sample of each category
    a, da = mlp(x, groups), delta(x, groups)
    for i in range(12):
        x2 = x.clone()
        x2[i] += torch.randn(16)
        b, db = mlp(x2, groups), delta(x2, groups)
        assert (a[i] - b[i]).abs().max() > 1e-3, i
        assert (da[i] - db[i]).abs().max() > 1e-3, i


def test_per_bin_delta_equals_one_small_network_per_bin():
    torch.manual_seed(0)
    G, K, F, H = 2, 3, 6, 4
    net = PerBinDelta(G, K, [F, H, 3]).eval()
    net.norm.running_mean.uniform_(-1, 1)
    net.norm.running_var.uniform_(0.5, 2)
    x = torch.randn(5, F)
    groups = torch.tensor([1, 0, 1, 1, 0])
    out = net(x, groups)
    assert out.shape == (5, K, 3)
    for i in range(5):
        g = groups[i]
        for k in range(K):
            sl = slice((g * K + k) * H, (g * K + k + 1) * H)
            h = x[i] @ net.first[:, g, k]
            h = (h - net.norm.running_mean[sl]) / torch.sqrt(net.norm.running_var[sl] + net.norm.eps)
            h = torch.relu(h * net.norm.weight[sl] + net.norm.bias[sl])
            torch.testing.assert_close(out[i, k], h @ net.second[g, k] + net.second_bias[g, k])


def test_batch_statistics_do_not_depend_on_how_the_batch_splits_into_categories():
    torch.manual_seed(0)
    mlp = GroupedMLP(4, [8, 6, 2]).train()
    x = torch.randn(12, 8)
    a = mlp(x, torch.zeros(12, dtype=torch.long))  # all category 0
    b = mlp(x, torch.tensor([0] + [1] * 11))  # one sample of category 0
    torch.testing.assert_close(a[0], b[0])
