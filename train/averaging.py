"""Weight averaging over the end of training (``train --average-from EPOCH``; not the paper's).

Stochastic weight averaging (Izmailov et al., UAI 2018, "Averaging Weights Leads to Wider
Optima and Better Generalization"): the uniform mean of the weights after every optimiser
step from main-phase epoch ``average_from`` on, its BatchNorm statistics then measured
again on training batches through the averaged network (their ``bn_update``; torch's
``torch.optim.swa_utils.update_bn``), since averaged weights have statistics of their own.
Cha et al. (NeurIPS 2021, "SWAD: Domain Generalization by Seeking Flat Minima") found the
dense average of every step better out of the training domain than the last weights, which
is the synthetic-to-real question of ``make transfer``. Neither the paper nor the authors'
scripts average: off in both presets.

The average rides in the checkpoint (``average``: {model, n, bn_batches}); training resumes
from the last weights (``model``) and the average together, and a finished run's network is
the average (:func:`bindelta.train.checkpoint.load_model`).
"""
from __future__ import annotations

import copy

import torch

#: training batches that measure the averaged network's BatchNorm statistics again
BN_BATCHES = 50


class WeightAverage:
    """The running uniform mean of a network's floating-point weights and buffers over ``n``
    steps (integer buffers, BatchNorm's step counts, as the last network's)."""

    def __init__(self, net: torch.nn.Module, state: dict | None = None):
        self.net = copy.deepcopy(net)
        self.n = 0
        self.bn_batches = 0
        if state is not None:
            self.net.load_state_dict(state["model"])
            self.n, self.bn_batches = int(state["n"]), int(state.get("bn_batches", 0))

    @torch.no_grad()
    def update(self, net: torch.nn.Module) -> None:
        """Take ``net``'s weights into the mean: mean += (w - mean) / (n + 1)."""
        self.n += 1
        ours, theirs = self.net.state_dict(), net.state_dict()
        for k, mean in ours.items():
            if mean.is_floating_point():
                mean.add_(theirs[k].detach() - mean, alpha=1.0 / self.n)
            else:
                mean.copy_(theirs[k])

    @torch.no_grad()
    def update_batchnorm(self, batches, forward) -> None:
        """Measure the BatchNorm statistics of the averaged network again: their running
        means and variances reset, then the plain mean over ``batches`` (momentum None), each
        batch through ``forward(net, batch)`` in training mode. Those of frozen backbone
        stages (which stay in eval mode, :meth:`FeatureNetwork.train`) keep theirs."""
        was_training = self.net.training
        self.net.train()
        norms = [m for m in self.net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm) and m.training]
        momenta = [m.momentum for m in norms]
        for m in norms:
            m.reset_running_stats()
            m.momentum = None
        try:
            count = 0
            for batch in batches:
                forward(self.net, batch)
                count += 1
        finally:
            for m, momentum in zip(norms, momenta):
                m.momentum = momentum
            self.net.train(was_training)
        self.bn_batches = count

    def state_dict(self) -> dict:
        return {"model": self.net.state_dict(), "n": self.n, "bn_batches": self.bn_batches}
