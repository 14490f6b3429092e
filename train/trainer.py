"""One trainer for all 11 models: set-up, one epoch, checkpoints, resume, DDP.

``train(cfg)`` is a short main over :func:`setup` (data, pose dictionary, network,
optimiser, resume state), :func:`train_one_epoch` and checkpointing, as torchvision's
``references/classification/train.py``.

A run folder holds ``config.json`` (the configuration and, under ``resolved``, what it
resolved to: K, alpha, gamma, the epoch length and its rule, the warm-up, the weights),
``checkpoint.pt`` (:mod:`bindelta.train.checkpoint`), ``metrics.jsonl`` (one line per
step and per epoch) and, with trials, ``trial-k/`` folders. Training order is a function
of the seed (batches by epoch, augmentation by (seed, epoch, index, draw)), so
``--resume`` after a kill reaches the same weights as an uninterrupted run.

What an epoch is:

* ``--preset paper``: the authors' epoch. Their loaders yield one image of every
  category per item, as many items as the largest category has images, 4 items a batch,
  and an epoch ends with the shorter of the real and rendered loaders; their real set
  holds all 90 jitter variants of every object (``setupDataAugmented_pascal3d.m``). So
  an epoch is ``min(ceil(90 max_c n_real_c / 4), ceil(max_c n_rendered_c / 4))`` batches
  (:class:`bindelta.data.datasets.CategoryBalancedBatchSampler`): tens of thousands of
  steps on the full Pascal3D+ and Render for CNN sets, and the learning rate falls by
  0.1 only after each of them.
* ``--preset quick`` (and any ``--steps-per-epoch N``): N batches.

Phases: M_G and M_G+ first train M_S / M_S+ (the same network) for ``init_steps`` steps
(default: one epoch), then their own epochs; one Adam optimiser runs through both, the
learning rate ``lr * lr_decay ** epoch`` in the main phase and ``lr`` in the warm-up
(:mod:`bindelta.train.models` gives the sources).

Multi-GPU / multi-node: under ``torchrun`` (WORLD_SIZE > 1) each rank takes its share
of every balanced batch and DistributedDataParallel averages the gradients (gloo on
the CPU, NCCL on CUDA); rank 0 writes the run folder. The heads' BatchNorm runs over
each rank's whole share (:mod:`bindelta.train.heads`).
"""
from __future__ import annotations

import gc
import json
import logging
import math
import os
import time
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from bindelta import CATEGORIES, package_versions
from bindelta.errors import LIMIT_ERRNOS, BindeltaError, BindeltaFailure, FolderLock, write_failure
from bindelta.train.averaging import BN_BATCHES, WeightAverage
from bindelta.train.checkpoint import (CheckpointCorrupt, CheckpointError, read_checkpoint, regression_bounded,
                                       save_checkpoint)
from bindelta.train.losses import DictionaryTensors, RegressionWeight, loss_over_domains, make_targets
from bindelta.train.models import MODELS, ModelError, ModelSpec, PoseNet, get_spec
from bindelta.train.validation import VAL_CHOICES, ValidationError, draw_axes, predict_all, scores, validation_set

log = logging.getLogger(__name__)

if TYPE_CHECKING:  # the types of Run's fields, imported where they are built
    from bindelta.data.datasets import CategoryBalancedBatchSampler
    from bindelta.data.dictionary import PoseDictionary
    from bindelta.train.monitor import RunLog

PRESETS = {
    # the paper's appendix: ResNet-50 at 224 px, 4 real + 4 rendered per category, Adam 1e-4 x 0.1
    # per epoch; 3 epochs as the authors' scripts (``num_epochs = 3``), each the authors' epoch
    "paper": {"backbone": "resnet50", "size": 224, "real_per_category": 4, "rendered_per_category": 4,
              "epochs": 3, "lr": 1e-4, "lr_decay": 0.1, "workers": 4, "steps_per_epoch": None,
              "init_steps": None, "cache_images": False},
    # a 2-core CPU in minutes: the bundled ImageNet EfficientNet-Lite0 at 64 px, rendered data
    # only, 16 per category per batch, 3 epochs of 100 steps (M_G, M_G+: after 150 warm-up
    # steps), decoded images cached in the training process (the Makefile's demo: the sizes
    # measured there)
    "quick": {"backbone": "efficientnet_lite0", "size": 64, "real_per_category": 0, "rendered_per_category": 16,
              "epochs": 3, "lr": 1e-3, "lr_decay": 0.3, "workers": 0, "steps_per_epoch": 100,
              "init_steps": 150, "cache_images": True},
}


class TrainingError(BindeltaError):
    """Training cannot start as asked (one line: what is wrong and what to do)."""


class TrainingFailure(TrainingError, BindeltaFailure):
    """Training started and could not go on (a diverged loss, non-finite weights): one line
    saying what happened and what was kept; exit code 1."""


def _stage_count(n) -> bool:
    """Whether ``n`` can be a number of frozen stages (an int, 0 or more)."""
    return isinstance(n, int) and not isinstance(n, bool) and n >= 0


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


@dataclass
class TrainConfig:
    """Everything a run depends on (``config.json``; compared on ``--resume``).

    alpha: a number, "adaptive" (the authors' later weighting,
    :class:`bindelta.train.losses.RegressionWeight`) or None (the paper's per model).
    freeze_stages: the backbone's stem and first ``freeze_stages`` stages of blocks keep
    their ImageNet weights and BatchNorm statistics (:meth:`bindelta.train.backbones.
    FeatureNetwork.freeze`); 0, both presets' value, trains every weight, as the authors
    (75c8f74 learnGeodesicBDModel_multires.py: ``optim.Adam(model.parameters(), ...)``
    over the whole ResNet-50). Training on renders alone, Hinterstoisser et al. (ECCV
    workshops 2018, "On pre-trained image features and synthetic images for deep
    learning") keep the pretrained features fixed, so that they do not adapt to the look
    of renders. ``make transfer`` measured 3 and trains every weight (its Makefile says why).
    init_freeze_stages: the stages frozen in the M_S / M_S+ warm-up of M_G / M_G+ alone (None:
    ``freeze_stages``, as the main phase); the main phase then trains what ``freeze_stages``
    leaves free, with Adam's state for the weights the warm-up kept fixed starting there.
    The paper initialises M_G / M_G+ with 1 epoch of M_S / M_S+ over the whole network (its
    appendix "Implementation details"); Kumar et al. (ICLR 2022, "Fine-Tuning can Distort
    Pretrained Features and Underperform Out-of-Distribution") fit the heads on fixed
    pretrained features first (LP-FT), so that fine-tuning starts from heads that already
    fit and moves the features less, which held up better out of distribution in their
    experiments. Off in both presets.
    kmeans: K (None: the model's). init_steps: the M_S / M_S+ warm-up of M_G / M_G+
    (None: one epoch). lr_ramp: the learning rate rises linearly over the first
    ``lr_ramp`` steps of the main phase (0: none, both presets and the authors' scripts; see
    :func:`_lr`). cache_images: keep decoded renders in memory. augment: photo-like
    augmentation of the renders (:class:`bindelta.data.augment.Augmentation`: box jitter,
    colour, blur, noise, JPEG), off in both presets (the paper's recipe has none). erase: with
    ``augment``, the probability of Random Erasing a rectangle of each render
    (:class:`Augmentation`'s ``erase_p``; 0, both presets: none).
    rendered_only: ``--preset paper`` without real images, said so (the paper trains on
    both; without it such a run is refused). val, val_every, val_limit: validation after
    each epoch (and every ``val_every`` steps; 0: at epoch ends only) on at most
    ``val_limit`` objects a category (:mod:`bindelta.train.validation`). tensorboard:
    write ``RUN/tb/`` when tensorboard is installed (:mod:`bindelta.train.monitor`).
    average_from: the main-phase epoch (0 the first) from which the weights of every step are
    averaged, the run's network then the average (:mod:`bindelta.train.averaging`); None,
    both presets' value: the last weights, as the paper.
    """

    model: str
    out: str
    rendered: str | None = None
    pascal3d: str | None = None
    preset: str = "quick"
    backbone: str = "efficientnet_lite0"
    weights: str | None = None
    pretrained: bool = True
    freeze_stages: int = 0
    init_freeze_stages: int | None = None
    size: int = 64
    epochs: int = 3
    steps_per_epoch: int | None = None
    init_steps: int | None = None
    lr: float = 1e-3
    lr_decay: float = 0.3
    lr_ramp: int = 0
    average_from: int | None = None
    alpha: float | str | None = None
    kmeans: int | None = None
    gamma: float = 10.0
    real_per_category: int = 0
    rendered_per_category: int = 8
    jitter: str = "grid"
    workers: int = 0
    cache_images: bool = False
    augment: bool = False
    erase: float = 0.0
    rendered_only: bool = False
    seed: int = 0
    checkpoint_every: int = 50
    val: str = "auto"
    val_every: int = 0
    val_limit: int = 200
    tensorboard: bool = True
    device: str | None = None
    categories: list[str] = field(default_factory=lambda: list(CATEGORIES))

    @classmethod
    def resolve(cls, model: str, out: str, preset: str = "quick", **overrides) -> "TrainConfig":
        """Preset values, then every override that is not None."""
        if preset not in PRESETS:
            raise TrainingError(f"unknown --preset {preset!r}; use {', '.join(PRESETS)}")
        values = dict(PRESETS[preset])
        values.update({k: v for k, v in overrides.items() if v is not None})
        names = {f.name for f in fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise TrainingError(f"unknown options {sorted(unknown)}")
        cfg = cls(model=model, out=str(out), preset=preset, **values)
        cfg.check()
        return cfg

    def check(self) -> None:
        """TrainingError (one line) for the first option out of range."""
        from bindelta.train.backbones import BACKBONES

        if self.model not in MODELS:  # the model's spec itself is looked up once, in setup
            raise ModelError(f"unknown model {self.model!r}; valid: {', '.join(MODELS)} (bindelta train --list)")

        rules = [
            (self.backbone in BACKBONES, f"unknown --backbone {self.backbone!r}; valid: {', '.join(BACKBONES)}"),
            (self.size >= 16, f"--size must be at least 16 pixels (got {self.size})"),
            (_stage_count(self.freeze_stages), f"--freeze-stages must be 0 or more stages (got {self.freeze_stages})"),
            (self.init_freeze_stages is None or _stage_count(self.init_freeze_stages),
             f"--init-freeze-stages must be 0 or more stages (got {self.init_freeze_stages})"),
            (self.epochs >= 1, f"--epochs must be at least 1 (got {self.epochs})"),
            (self.steps_per_epoch is None or self.steps_per_epoch >= 1,
             f"--steps-per-epoch must be at least 1 (got {self.steps_per_epoch})"),
            (self.init_steps is None or self.init_steps >= 1, f"--init-steps must be at least 1 (got {self.init_steps})"),
            (isinstance(self.lr_ramp, int) and self.lr_ramp >= 0, f"--lr-ramp must be 0 or more steps (got {self.lr_ramp})"),
            (self.average_from is None or (isinstance(self.average_from, int) and 0 <= self.average_from < self.epochs),
             f"--average-from must be a main-phase epoch from 0 to {self.epochs - 1} (got {self.average_from})"),
            (_finite(self.erase) and 0 <= self.erase <= 1, f"--erase must be a probability in [0, 1] (got {self.erase})"),
            (not self.erase or self.augment, f"--erase {self.erase} is part of the augmentation: add --augment"),
            (_finite(self.lr) and self.lr > 0, f"--lr must be a positive number (got {self.lr})"),
            (_finite(self.lr_decay) and 0 < self.lr_decay <= 1, f"--lr-decay must be in (0, 1] (got {self.lr_decay})"),
            (self.alpha is None or self.alpha == "adaptive" or (_finite(self.alpha) and self.alpha >= 0),
             f"--alpha must be a number >= 0 or 'adaptive' (got {self.alpha})"),
            (self.kmeans is None or self.kmeans >= 2, f"--kmeans must be at least 2 (got {self.kmeans})"),
            (_finite(self.gamma) and self.gamma > 0, f"--gamma must be a positive number (got {self.gamma})"),
            (self.real_per_category >= 0 and self.rendered_per_category >= 0,
             "--real-per-category and --rendered-per-category must be 0 or more"),
            (not self.rendered or self.rendered_per_category >= 1,
             f"--rendered-per-category must be at least 1 with --rendered (got {self.rendered_per_category})"),
            (self.jitter in ("grid", "continuous"), f"unknown jitter {self.jitter!r}; use grid or continuous"),
            (self.workers >= 0, f"--workers must be 0 or more (got {self.workers})"),
            (self.seed >= 0, f"--seed must be 0 or more (got {self.seed})"),
            (self.checkpoint_every >= 1, f"checkpoint_every must be at least 1 (got {self.checkpoint_every})"),
            (self.val in VAL_CHOICES, f"--val {self.val!r}: use one of {', '.join(VAL_CHOICES)}"),
            (isinstance(self.val_every, int) and self.val_every >= 0,
             f"--val-every must be 0 (epoch ends only) or more steps (got {self.val_every})"),
            (isinstance(self.val_limit, int) and self.val_limit >= 1,
             f"--val-limit must be at least 1 object a category (got {self.val_limit})"),
            (all(c in CATEGORIES for c in self.categories) and self.categories,
             f"unknown categories in {self.categories}; valid: {', '.join(CATEGORIES)}"),
            (self.weights is None or Path(self.weights).is_file(), f"--weights {self.weights}: no such file"),
            # the paper trains on real and rendered images (appendix: "a batch of 4 real and 4
            # rendered images"; 75c8f74 learnGeodesicBDModel_multires.py zips real_loader and
            # render_loader in every training loop)
            (self.preset != "paper" or self.pascal3d or self.rendered_only,
             "--preset paper trains on real and rendered images as the paper: give --pascal3d ROOT, "
             "or --rendered-only to train on the renders alone"),
            (not (self.rendered_only and self.pascal3d), "--rendered-only and --pascal3d contradict each other; give one"),
        ]
        for ok, message in rules:
            if not ok:
                raise TrainingError(message)
        self._check_device()

    def _check_device(self) -> None:
        if self.device:
            try:
                device = torch.device(self.device)
            except RuntimeError:
                raise TrainingError(f"--device {self.device!r}: not a device; use cpu, cuda or cuda:N") from None
            if device.type == "cuda" and (not torch.cuda.is_available()
                                          or (device.index or 0) >= torch.cuda.device_count()):
                raise TrainingError(f"--device {self.device}: no such CUDA device here "
                                    f"({torch.cuda.device_count()} found); use --device cpu")


# --------------------------------------------------------------------------- #
# set-up
# --------------------------------------------------------------------------- #
def build_data(cfg: TrainConfig):
    """(TrainingSet, sampler, the rotations the pose dictionary is fitted on (N, 3, 3),
    categories present).

    The dictionary's poses are the rendered training images' (the authors'
    ``learnKmeansDictionary.py`` reads ``data/renderforcnn`` only); the real ones only when
    the run has no renders."""
    from bindelta.data.datasets import CategoryBalancedBatchSampler, Pascal3DCrops, RenderedImages, TrainingSet

    real, rendered = [], []
    if cfg.pascal3d and cfg.real_per_category > 0:
        from bindelta.data.pascal3d import Pascal3DError, load_split

        try:
            result = load_split(cfg.pascal3d, "train", cfg.categories)
        except Pascal3DError as exc:
            raise TrainingError(str(exc)) from exc
        real = result.samples
    if cfg.rendered:
        from bindelta.data.rendered import RenderedDataError, load_rendered
        from bindelta.shards import categories_present

        present = categories_present(cfg.rendered, cfg.categories)
        if not present:
            raise TrainingError(f"--rendered {cfg.rendered}: no DATA/{{category}}/manifest.json of the categories "
                                f"{', '.join(cfg.categories)} (render them with: bindelta render --out {cfg.rendered})")
        try:
            rendered = load_rendered(cfg.rendered, present, models="train")
        except RenderedDataError as exc:
            raise TrainingError(str(exc)) from exc
    if not real and not rendered:
        raise TrainingError("no training data: give --rendered DATA (bindelta render's output) and/or --pascal3d ROOT")
    real_set = Pascal3DCrops(real, cfg.size, train=True, jitter=cfg.jitter, seed=cfg.seed)
    from bindelta.data.augment import Augmentation

    dataset = TrainingSet(real_set, RenderedImages(rendered, cfg.size, cache=cfg.cache_images,
                                                   augment=Augmentation(erase_p=cfg.erase) if cfg.augment else None, seed=cfg.seed))
    sampler = CategoryBalancedBatchSampler(
        [CATEGORIES.index(s.category) for s in real], [CATEGORIES.index(s.category) for s in rendered],
        real_per_category=cfg.real_per_category if real else 0, rendered_per_category=cfg.rendered_per_category,
        batches=cfg.steps_per_epoch, seed=cfg.seed, encode_epoch=True, real_variants=real_set.variants)
    rotations = np.array([s.rotation for s in (rendered or real)])
    present = [c for c in CATEGORIES if c in {s.category for s in real} | {s.category for s in rendered}]
    return dataset, sampler, rotations, present


def epoch_rule(cfg: TrainConfig, sampler) -> str:
    """What this run's epoch is, in words (config.json and the log)."""
    if cfg.steps_per_epoch:
        return f"{cfg.steps_per_epoch} batches (--steps-per-epoch / the {cfg.preset} preset)"
    return (f"the authors' epoch: {len(sampler)} batches = min over the real and rendered sources of "
            f"ceil(largest category x variants / per category)")


def _distributed() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
    rank = torch.distributed.get_rank() if world > 1 else 0
    return rank, world


def _device(cfg: TrainConfig, rank: int) -> torch.device:
    if cfg.device:
        return torch.device(cfg.device)
    if torch.cuda.is_available():
        return torch.device("cuda", int(os.environ.get("LOCAL_RANK", rank)) % torch.cuda.device_count())
    return torch.device("cpu")


@dataclass(frozen=True)
class Phase:
    """One phase of a run: ``init`` (the M_S / M_S+ warm-up of M_G / M_G+) or ``main``; the
    model it trains (its name and spec: head, loss, alpha) and its epochs of ``steps`` batches."""

    name: str
    model: str
    spec: ModelSpec
    epochs: int
    steps: int

    def to_json(self) -> dict:
        """{name, model, epochs, steps}: the phase as config.json's ``resolved`` lists it."""
        return {"name": self.name, "model": self.model, "epochs": self.epochs, "steps": self.steps}


def phases(cfg: TrainConfig, steps_per_epoch: int, spec: ModelSpec) -> list[Phase]:
    """The run's phases, resolved once (``spec``: ``cfg.model``'s): [warm-up (M_G, M_G+ only), main]."""
    out = []
    if spec.init_from:
        out.append(Phase("init", spec.init_from, get_spec(spec.init_from), 1, int(cfg.init_steps or steps_per_epoch)))
    out.append(Phase("main", cfg.model, spec, int(cfg.epochs), int(steps_per_epoch)))
    return out


@dataclass
class Run:
    """A set-up run: what :func:`train_one_epoch` needs (``domains``: the batch holds real and
    rendered images, each forwarded on its own, :meth:`PoseNet.forward`)."""

    cfg: TrainConfig
    out: Path
    net: PoseNet
    model: torch.nn.Module  # net, or net wrapped in DDP
    optimizer: torch.optim.Optimizer
    loader: torch.utils.data.DataLoader
    sampler: CategoryBalancedBatchSampler
    dic: DictionaryTensors | None
    dictionary: PoseDictionary | None
    device: torch.device
    rank: int
    world: int
    phases: list[Phase]
    resolved: dict
    log: RunLog | None = None  # rank 0's

    steps_done: int = 0
    domains: bool = False
    val_set: torch.utils.data.Dataset | None = None
    val_name: str | None = None
    best: dict | None = None  # the best validation so far: {mederr_deg, acc, phase, epoch, step}
    average: WeightAverage | None = None  # --average-from: the running mean of the weights

    def say(self, msg: str, level: int = logging.INFO) -> None:
        """A line of the run's log (rank 0's only)."""
        _say(self.rank, msg, level)

    @property
    def total_steps(self) -> int:
        return sum(p.epochs * p.steps for p in self.phases)

    def global_step(self, p_index: int, epoch: int, step: int) -> int:
        """The step's index over the whole run (all phases and epochs), from 0."""
        return sum(p.epochs * p.steps for p in self.phases[:p_index]) + epoch * self.phases[p_index].steps + step


def adam(params, lr: float) -> torch.optim.Optimizer:
    """Adam (the paper's optimiser), the fused kernel where this torch has one (the same
    update, fewer passes over the weights: the per-bin heads hold tens of millions)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=lr)


#: the loss reductions (:mod:`bindelta.train.losses`), as config.json and the first log line say them
REDUCTIONS = ("squared terms: mean over batch x 3 (nn.MSELoss); KL: mean over batch x K (nn.KLDivLoss); "
              "geodesic terms: mean over the batch")


def forward_rule(dataset) -> str:
    """How a step forwards its batch, in words."""
    if len(dataset.real) and len(dataset.rendered):
        return "real and rendered in two forward passes (BatchNorm per domain), loss = sum of the two means"
    return f"one forward pass ({'real' if len(dataset.real) else 'rendered'} images only)"


def describe_weights(backbone: str, weights_from: str) -> dict:
    """{file, sha256, torchvision}: the backbone's starting weights ("random": file "random")."""
    from bindelta.errors import sha256_of
    from bindelta.train.weights import weights_name

    if weights_from == "random":
        return {"file": "random", "sha256": None, "torchvision": None}
    return {"file": weights_from, "sha256": sha256_of(Path(weights_from)), "torchvision": weights_name(backbone, weights_from)}


def resolved_settings(cfg: TrainConfig, sampler, dataset, K, weights, present, run_phases) -> dict:
    """What the config resolved to, for config.json, the checkpoint and ``bindelta eval``."""
    spec = run_phases[-1].spec  # the main phase's: the run's model
    alpha = cfg.alpha if cfg.alpha is not None else spec.alpha
    return {"K": K, "alpha": alpha if spec.head == "bindelta" else None,
            "gamma": cfg.gamma if spec.assignment == "soft" else None,
            "steps_per_epoch": len(sampler), "epoch": epoch_rule(cfg, sampler), "batch": sampler.batch_size,
            "samples": {"real": len(dataset.real), "rendered": len(dataset.rendered)},
            "real_variants": dataset.real.variants if len(dataset.real) else None,
            "frozen": _frozen_words(cfg.freeze_stages),
            "frozen_in_warm_up": _frozen_words(frozen_stages(cfg, run_phases[0])) if run_phases[0].name == "init"
            else None,
            "phases": [p.to_json() for p in run_phases], "backbone_weights": weights["file"], "backbone_weights_sha256": weights["sha256"],
            "backbone_weights_torchvision": weights["torchvision"], "categories": present,
            "reductions": REDUCTIONS, "forward": forward_rule(dataset),
            "dictionary_poses": ("rendered" if len(dataset.rendered) else "real") if K else None,
            "rendered_only": bool(cfg.rendered_only),
            "regression_output": "pi tanh per component" if spec.head == "regression" else None,
            "weights": ("the last step's" if cfg.average_from is None else
                        f"the mean of every step's from main epoch {cfg.average_from} on, BatchNorm measured again "
                        f"on {BN_BATCHES} training batches (stochastic weight averaging)"),
            "lr_schedule": f"{cfg.lr:g} x {cfg.lr_decay:g}^epoch in the main phase"
                            + (f" (rising linearly over its first {cfg.lr_ramp} steps)" if cfg.lr_ramp else "")
                            + f", {cfg.lr:g} in the warm-up"}


def _say(rank: int, msg: str, level: int = logging.INFO) -> None:
    """A line of the run's log, from rank 0 only (the other ranks would repeat it)."""
    if rank == 0:
        log.log(level, "%s", msg)


def setup(cfg: TrainConfig, state: dict | None) -> Run:
    """Data, dictionary, network (ImageNet weights), optimiser and, on resume, their state."""
    from bindelta.data.datasets import make_loader

    rank, world = _distributed()
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    device = _device(cfg, rank)
    spec = get_spec(cfg.model)
    features, weights_from = _backbone(cfg, state)
    dataset, sampler, rotations, present = build_data(cfg)
    check_memory(cfg, sampler.batch_size, len(dataset.rendered), device)
    dictionary = _dictionary(cfg, spec, rotations)
    K = dictionary.K if dictionary is not None else None
    dic = DictionaryTensors.from_dictionary(dictionary, device) if dictionary is not None else None
    # a run resumed from before the authors' pi tanh bound keeps its linear output
    bounded = state is None or regression_bounded(state.get("resolved") or {})
    net = PoseNet(spec, K=K, backbone=cfg.backbone, categories=present, features=features, bounded=bounded)
    if state is not None:
        net.load_state_dict(state["model"])
        old = state.get("resolved", {})
        weights = {"file": old.get("backbone_weights", weights_from), "sha256": old.get("backbone_weights_sha256"),
                   "torchvision": old.get("backbone_weights_torchvision")}
    else:
        weights = describe_weights(cfg.backbone, weights_from)
    # channels_last on the GPU and the CPU alike: EfficientNet-Lite0 trains 1.6x faster in it
    # on this project's 2-core CPU (benchmarks/train_step.py). The heads' 4-D weights turn
    # channels_last too (each forward then copies the per-bin delta networks' first layer to
    # flatten it), yet benchmarks/train_step.py --layouts, run four times here, put M_G+ with its
    # heads as built above 1x twice and below it twice, M_S+ below it three times of four
    # (docs/benchmarks.md, "The heads' layout"): no gain this CPU's noise can show, so every
    # weight stays channels_last
    net = net.to(device, memory_format=torch.channels_last)
    cuda = device.type == "cuda"
    run_phases = phases(cfg, len(sampler), spec)
    if cfg.init_freeze_stages is not None and run_phases[0].name != "init":
        _say(rank, f"note: --init-freeze-stages is for the warm-up of M_G / M_G+; {cfg.model} has none, so it "
                   f"changes nothing", logging.WARNING)
    net.features.freeze(frozen_stages(cfg, run_phases[min(state["phase"], len(run_phases) - 1) if state else 0]))
    model = _wrap(net, device, world)
    optimizer = adam(net.parameters(), cfg.lr)
    if state is not None:
        optimizer.load_state_dict(state["optimizer"])
    resolved = resolved_settings(cfg, sampler, dataset, K, weights, present, run_phases)
    if spec.head == "regression" and not bounded:
        resolved["regression_output"] = "linear"
    _announce(rank, cfg, spec, device, world, len(dataset), present, sampler.batch_size, resolved, weights,
              fresh=state is None)
    workers = cfg.workers
    if workers > (os.cpu_count() or 1):
        workers = os.cpu_count() or 1
        _say(rank, f"--workers {cfg.workers}: this machine has {workers} CPUs; using {workers}", logging.WARNING)
    loader = make_loader(dataset, sampler, workers=workers, pin_memory=cuda)
    val_set, val_name = _validation(cfg, present) if rank == 0 else (None, None)
    average = WeightAverage(net, state["average"]) if state is not None and state.get("average") else None
    return Run(cfg, Path(cfg.out), net, model, optimizer, loader, sampler, dic, dictionary, device, rank, world,
               run_phases, resolved, domains=bool(len(dataset.real) and len(dataset.rendered)),
               val_set=val_set, val_name=val_name, best=(state or {}).get("best_val"), average=average)


def _wrap(net: PoseNet, device: torch.device, world: int) -> torch.nn.Module:
    """``net`` in DistributedDataParallel under torchrun (it syncs the gradients of the weights
    that train when it is made), else ``net`` itself."""
    if world == 1:
        return net
    return torch.nn.parallel.DistributedDataParallel(net, device_ids=[device.index] if device.type == "cuda" else None)


def frozen_stages(cfg: TrainConfig, phase: Phase) -> int:
    """The backbone stages ``phase`` keeps fixed: ``init_freeze_stages`` in the warm-up when
    given, else ``freeze_stages``."""
    if phase.name == "init" and cfg.init_freeze_stages is not None:
        return cfg.init_freeze_stages
    return cfg.freeze_stages


def _enter_phase(run: Run, phase: Phase) -> None:
    """Freeze what ``phase`` keeps fixed; under torchrun, wrap the network again when that
    changed, so that the gradient sync covers the weights that train now (the old wrapper's
    reducer, dropped first, takes its hooks with it; they would do nothing anyway, since only a
    wrapper's own forward arms them)."""
    n = frozen_stages(run.cfg, phase)
    if run.net.features.frozen_stages == n:
        return
    run.net.features.freeze(n)
    if run.world > 1:
        run.model = None
        gc.collect()
        run.model = _wrap(run.net, run.device, run.world)
    run.say(f"{phase.name} phase: " + _frozen_words(n))


def _frozen_words(n: int) -> str:
    return f"the backbone's stem and its first {n} stages (weights and BatchNorm statistics as loaded)" if n \
        else "nothing: every weight trains"


def _backbone(cfg: TrainConfig, state: dict | None):
    """(feature network, where its weights came from); under --preset paper, no ImageNet
    weights is an error (issue 22, point 2) unless --no-pretrained."""
    from bindelta.train.backbones import BackboneError, build

    try:
        features, weights_from = build(cfg.backbone, cfg.weights, pretrained=cfg.pretrained and state is None)
        if cfg.init_freeze_stages is not None:  # checked here; setup applies the starting phase's
            features.freeze(cfg.init_freeze_stages, option="--init-freeze-stages")
        features.freeze(cfg.freeze_stages)
    except BackboneError as exc:
        raise TrainingError(str(exc)) from exc
    if weights_from == "random" and state is None and cfg.pretrained and cfg.preset == "paper":
        raise TrainingError(missing_weights_message(cfg.backbone))
    return features, weights_from


def _dictionary(cfg: TrainConfig, spec: ModelSpec, rotations: np.ndarray):
    """The K-Means pose dictionary of the training rotations (None for regression models)."""
    from bindelta.data.dictionary import PoseDictionary
    from bindelta.geometry import so3_log

    if spec.head == "regression":
        return None
    K = cfg.kmeans or spec.K
    if len(rotations) < K:
        raise TrainingError(f"K-Means with K={K} needs at least {K} training poses, the data has {len(rotations)}: "
                            f"render more images, or pass a smaller --kmeans")
    return PoseDictionary.fit(so3_log(rotations), K=K, seed=cfg.seed, gamma=cfg.gamma)


def _announce(rank: int, cfg: TrainConfig, spec: ModelSpec, device, world: int, samples: int, present: list[str],
              batch: int, resolved: dict, weights: dict, fresh: bool) -> None:
    """The run's first log line: what trains on what, its weights (file, sha256), the loss
    reductions and the forward-pass rule; and a warning when the backbone starts from random."""
    named = f", torchvision {weights['torchvision']}" if weights["torchvision"] else ""
    _say(rank, f"training {cfg.model} ({spec.summary}) on {device}, {world} process(es): {samples} samples of "
         f"{', '.join(present)}; batches of {batch}; epoch = {resolved['epoch']}; "
         + (f"K {resolved['K']}, " if resolved["K"] else "")
         + (f"alpha {resolved['alpha']}, " if resolved["alpha"] is not None else "")
         + (f"gamma {resolved['gamma']:g}, " if resolved["gamma"] is not None else "")
         + f"backbone {cfg.backbone} (weights {weights['file']}"
         + (f", sha256 {weights['sha256']}{named}" if weights["sha256"] else "") + "); "
         + f"reductions: {REDUCTIONS}; forward: {resolved['forward']}")
    if weights["file"] == "random" and fresh:
        _say(rank, f"no ImageNet weights for {cfg.backbone} (pass --weights PATH, or bindelta train "
             f"--list-backbones): the feature network starts from RANDOM weights", logging.WARNING)


def _validation(cfg: TrainConfig, present: list[str]):
    """(validation set, its name) or (None, None), said in one line (rank 0 only)."""
    try:
        val_set, val_name = validation_set(cfg.val, cfg.rendered, cfg.pascal3d, present, cfg.size, cfg.val_limit)
    except ValidationError as exc:
        raise TrainingError(str(exc)) from exc
    _say(0, f"validation: {len(val_set)} {val_name} objects (at most {cfg.val_limit} a category) after each epoch"
         + (f" and every {cfg.val_every} steps" if cfg.val_every else "") if val_set is not None
         else "validation: off (--val none)" if cfg.val == "none"
         else "validation: none (the data has no held-out models' renders; --val pascal-val with --pascal3d)")
    return val_set, val_name


#: a lower bound on a training step's memory per input pixel of the batch: the backbone's
#: activations kept for the backward pass, in float32 (ResNet-50 at 224 px keeps about 100 MB
#: an image, some 2,000 bytes a pixel; EfficientNet-Lite0 as much again), so nothing that fits
#: is refused
TRAIN_BYTES_PER_PIXEL = 1000


def check_memory(cfg: TrainConfig, batch: int, rendered: int, device: torch.device) -> None:
    """TooBigError before the first step when a batch's activations (on the training device)
    or the decoded-image cache (in this process) cannot fit."""
    from bindelta.errors import available_memory_bytes, check_fits

    pixels = cfg.size ** 2
    if device.type == "cuda":
        have, where = torch.cuda.mem_get_info(device)[0], f"free memory on {device}"
    else:
        have, where = available_memory_bytes(), "available memory"
    check_fits(batch * pixels * TRAIN_BYTES_PER_PIXEL, have, f"a training step of {batch} images at {cfg.size} px",
               where, "give a smaller --size or fewer images per category (--rendered-per-category, "
                      "--real-per-category)")
    if cfg.cache_images:
        check_fits(rendered * 3 * pixels, available_memory_bytes(), f"caching {rendered} decoded renders at "
                   f"{cfg.size} px", "available memory", "give a smaller --size, or --no-cache-images")


def missing_weights_message(backbone: str) -> str:
    """The one line for a paper-preset run without ImageNet weights."""
    from bindelta.train.weights import hub_checkpoint_dir, torchvision_weights

    names = [Path(w.url).name for w in torchvision_weights(backbone)]
    want = f"torchvision's {names[0]} (IMAGENET1K_V1, what the paper started from)" if names else "a state_dict file"
    hub = f", or put it in the torch hub cache as {hub_checkpoint_dir() / names[0]}" if names else ""
    return (f"--preset paper starts {backbone} from ImageNet weights and none are here: give --weights FILE "
            f"({want}){hub}; --no-pretrained trains from random weights instead")


# --------------------------------------------------------------------------- #
# the loop
# --------------------------------------------------------------------------- #
def _lr(cfg: TrainConfig, phase: Phase, epoch: int, step: int) -> float:
    """The learning rate of a step: ``lr`` in the warm-up, ``lr * lr_decay ** epoch`` in the
    main phase, times (step + 1) / lr_ramp over the main phase's first ``lr_ramp`` steps.

    Why the ramp (not in the paper; the authors' ``learnGeodesicBDModel_multires.py`` keeps
    one Adam through both phases and no ramp): M_G / M_G+ switch from the warm-up's loss
    to their own (M_G+: alpha 10 on the geodesic loss) under one Adam, whose second-moment
    estimate (beta2 0.999: a memory of about 1000 steps) still holds the warm-up's smaller
    gradients, so the first main steps can be larger than lr intends (the likely reason;
    what was measured is the effect). At the quick preset's lr 1e-3 (10x the paper's 1e-4)
    the switch threw ``make transfer``'s M_G+ off course for seeds 1, 2 and 3 of 0-3 (seed
    1: its final geodesic loss rose from 0.66 to 1.0 over main steps 70-200), and a ramp of
    100 steps kept all four on course (README "Synthetic to real").
    """
    if phase.name == "init":
        return cfg.lr
    ramp = min(1.0, (step + 1) / cfg.lr_ramp) if cfg.lr_ramp and epoch == 0 else 1.0
    return cfg.lr * cfg.lr_decay ** epoch * ramp


def _state(run: Run, phase: int, epoch: int, step: int, weight: RegressionWeight | None, finished: bool) -> dict:
    dic = None
    if run.dictionary is not None:
        dic = {k: (torch.as_tensor(v) if isinstance(v, np.ndarray) else v) for k, v in run.dictionary.state_dict().items()}
    return {"model": run.net.state_dict(), "optimizer": run.optimizer.state_dict(), "phase": phase, "epoch": epoch,
            "step_in_epoch": step, "weight_s": weight.s if weight is not None else 0.0, "config": asdict(run.cfg),
            "resolved": run.resolved, "dictionary": dic, "versions": package_versions("torch", "torchvision", "timm"),
            "finished": bool(finished), "best_val": run.best,
            "average": run.average.state_dict() if run.average is not None else None,
            "categories": list(run.net.categories)}


def _checkpoint(run: Run, *position, weight, finished: bool = False) -> None:
    """Save the run (rank 0), refusing non-finite weights: the last finite checkpoint stays."""
    if run.rank != 0:
        return
    bad = [k for k, v in run.net.state_dict().items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise TrainingFailure(f"{len(bad)} weight tensors became non-finite (first: {bad[0]}); stopped, "
                              f"{_kept(run)}")
    save_checkpoint(run.out / "checkpoint.pt", _state(run, *position, weight, finished))


def _kept(run: Run) -> str:
    path = run.out / "checkpoint.pt"
    return f"the last good checkpoint is kept at {path}" if path.is_file() else "no checkpoint was written"


def train_one_epoch(run: Run, p_index: int, epoch: int, start_step: int, weight: RegressionWeight | None,
                    stop_after_steps: int | None = None) -> bool:
    """One epoch of phase ``p_index`` from batch ``start_step``; False when stopped early
    (``stop_after_steps``: as a killed run, without a final checkpoint). What it tells goes
    through ``run.log`` (:class:`bindelta.train.monitor.RunLog`, rank 0)."""
    cfg, phase = run.cfg, run.phases[p_index]
    run.sampler.batches = phase.steps
    # the data epoch counts the epochs of every phase, so the warm-up and the main epochs draw
    # their own batches and augmentation; it rides in the indices to the workers
    run.sampler.set_epoch(sum(p.epochs for p in run.phases[:p_index]) + epoch)
    run.net.train()
    t0, losses = time.perf_counter(), []
    if run.log:
        run.log.start_phase(phase.name, phase.model, epoch, phase.epochs, phase.steps, start_step)
    batches = iter(run.loader)
    for step in range(phase.steps):
        batch = next(batches)
        if step < start_step:
            continue  # resumed: these batches were trained on before the kill
        for g in run.optimizer.param_groups:
            g["lr"] = _lr(cfg, phase, epoch, step)
        value, parts, images = _train_step(run, phase, batch, weight, f"at epoch {epoch} step {step}")
        if cfg.average_from is not None and phase.name == "main" and epoch >= cfg.average_from:
            run.average = run.average or WeightAverage(run.net)
            run.average.update(run.net)
        losses.append(value)
        run.steps_done += 1
        if stop_after_steps is not None and run.steps_done >= stop_after_steps:
            return False
        g_step = run.global_step(p_index, epoch, step)
        if run.log:
            run.log.step({"phase": phase.name, "model": phase.model, "epoch": epoch, "step": step,
                          "loss": value, **parts, "lr": run.optimizer.param_groups[0]["lr"]},
                         g_step, images * run.world, step)
        if cfg.val_every and (g_step + 1) % cfg.val_every == 0 and step + 1 < phase.steps:
            validate(run, p_index, epoch, step + 1, weight, grid=False)
        if (step + 1) % cfg.checkpoint_every == 0 and step + 1 < phase.steps:
            _checkpoint(run, p_index, epoch, step + 1, weight=weight)
    if run.log:
        run.log.end_phase_epoch({"phase": phase.name, "model": phase.model, "epoch": epoch, "epoch_end": True,
                                 "mean_loss": float(np.mean(losses)) if losses else None,
                                 "seconds": round(time.perf_counter() - t0, 2)})
    return True


def _forward(run: Run, net: torch.nn.Module, batch: dict, sl: slice):
    """(the outputs of ``net`` on this rank's share ``sl`` of ``batch``, its images, its
    domains): real and rendered images in two passes when the batch holds both
    (:meth:`PoseNet.forward`; domains the per-image real flags, else None)."""
    images = batch["image"][sl].to(run.device, non_blocking=True).contiguous(memory_format=torch.channels_last)
    domains = batch["real"][sl].to(run.device) if run.domains else None
    return net(images, batch["category"][sl].to(run.device), domains), images, domains


def finish_average(run: Run) -> None:
    """The averaged network's BatchNorm statistics measured again on BN_BATCHES training
    batches (the main phase's last epoch's first ones), with a line and a validation of it."""
    if run.average is None:
        return
    run.sampler.batches = BN_BATCHES
    sl = slice(run.rank, None, run.world)
    run.average.update_batchnorm(iter(run.loader), lambda net, batch: _forward(run, net, batch, sl))
    run.say(f"weights: the mean of the last {run.average.n} steps', BatchNorm measured again on "
            f"{run.average.bn_batches} batches; the run's network is that mean")
    if run.rank == 0 and run.val_set is not None:
        t0 = time.perf_counter()
        R_pred, R_true, cats, _ = predict_all(run.average.net, run.phases[-1].spec, run.dic, run.val_set, 64, run.device)
        result = scores(R_pred, R_true, cats)
        if run.log:  # a metrics line of its own (val_average), not a candidate for best.pt
            run.log.average_validation({"val_average": run.val_name, "steps_averaged": run.average.n,
                                        "global_step": run.total_steps - 1, "n": len(cats), **result["mean"],
                                        "per_category": result["per_category"],
                                        "seconds": round(time.perf_counter() - t0, 2)})


def _train_step(run: Run, phase: Phase, batch: dict, weight: RegressionWeight | None, where: str):
    """One optimiser step of ``phase`` on this rank's share of ``batch``: (loss, its terms,
    images). A loss or gradient that is not finite stops the run (TrainingFailure, ``where``
    in its line) before the weights change."""
    pspec = phase.spec
    sl = slice(run.rank, None, run.world)
    with torch.autocast(run.device.type, dtype=torch.bfloat16, enabled=run.device.type == "cuda"):
        outputs, images, domains = _forward(run, run.model, batch, sl)
    t = make_targets(batch["rotation"][sl].to(run.device), batch["axis_angle"][sl].to(run.device), run.dic)
    total, parts = loss_over_domains(pspec, outputs, t, run.dic, weight if weight is not None else pspec.alpha,
                                     domains)
    value = float(total.detach())
    if not math.isfinite(value):
        raise TrainingFailure(f"the {phase.name} loss became {value} {where}; stopped, {_kept(run)}")
    run.optimizer.zero_grad(set_to_none=True)
    total.backward()
    grad_norm = float(torch.nn.utils.clip_grad_norm_(run.net.parameters(), float("inf")))
    if not math.isfinite(grad_norm):
        raise TrainingFailure(f"the {phase.name} gradients became {grad_norm} {where}; stopped, {_kept(run)}")
    run.optimizer.step()
    if weight is not None:
        weight.observe(parts.get("regression", 0.0))
    return value, parts, len(images)


#: validation images in TensorBoard's grid: this many a category, at most GRID_COLUMNS a row
GRID_PER_CATEGORY, GRID_COLUMNS = 4, 8


def validate(run: Run, p_index: int, epoch: int, step: int, weight, grid: bool = True) -> dict | None:
    """Validate the network where training stands (before the checkpoint of that point, so
    that a run killed during validation resumes to the same weights and validates again):
    a metrics line, one printed line, TensorBoard scalars (and with ``grid`` its image
    grid), and ``best.pt`` when the mean MedErr is the lowest so far. ``step``: the steps of
    the epoch done (the position a resumed run would continue from)."""
    if run.rank != 0 or run.val_set is None:
        return None
    t0 = time.perf_counter()
    pspec = run.phases[p_index].spec
    R_pred, R_true, cats, _ = predict_all(run.net, pspec, run.dic, run.val_set, 64, run.device)
    result = scores(R_pred, R_true, cats)
    g_step = run.global_step(p_index, epoch, step) - 1  # the last step taken
    better = run.best is None or result["mean"]["mederr_deg"] < run.best["mederr_deg"]
    record = {"val": run.val_name, "phase": run.phases[p_index].name, "epoch": epoch, "step": step,
              "global_step": g_step, "n": len(cats), **result["mean"], "per_category": result["per_category"],
              "seconds": round(time.perf_counter() - t0, 2), "best": better}
    if better:
        run.best = {**result["mean"], "phase": p_index, "epoch": epoch, "step": step, "global_step": g_step}
        save_checkpoint(run.out / "best.pt", {**_state(run, p_index, epoch, step, weight, False), "val": record})
    images = _pose_grid(run.val_set, cats, R_pred, R_true) if grid and run.log and run.log.tb is not None else None
    if run.log:
        run.log.validation(record, g_step, images)
    return record


def _pose_grid(dataset, cats, R_pred, R_true) -> np.ndarray:
    """(H, W, 3) uint8: the first GRID_PER_CATEGORY validation images of each category with
    the predicted and the true pose drawn (:func:`draw_axes`)."""
    picks = [i for c in CATEGORIES for i in [j for j, x in enumerate(cats) if x == c][:GRID_PER_CATEGORY]]
    tiles = []
    for i in picks:
        image = dataset[i]["image"].permute(1, 2, 0).numpy().astype(np.uint8)
        tiles.append(draw_axes(image, R_pred[i], R_true[i]))
    h, w = tiles[0].shape[:2]
    cols = min(GRID_COLUMNS, len(tiles))
    rows = -(-len(tiles) // cols)
    out = np.full((rows * h, cols * w, 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        out[k // cols * h:(k // cols + 1) * h, k % cols * w:(k % cols + 1) * w] = tile
    return out


#: the TrainConfig fields that name files or folders: compared as the places they name
PATH_FIELDS = ("rendered", "pascal3d", "weights")


def _same_setting(name: str, old, new) -> bool:
    """Whether a resumed run's setting is the one it was trained with. Paths are compared as
    the places they name (relative or absolute, through symlinks), not as spellings; the run
    folder itself is not a setting (a run copied or moved elsewhere resumes there)."""
    if old == new:
        return True
    if name in PATH_FIELDS and old is not None and new is not None:
        return os.path.realpath(old) == os.path.realpath(new)
    return False


def _resume_state(cfg: TrainConfig, resume: bool) -> tuple[dict | None, bool]:
    """(the checkpoint to continue from or None, whether the run is already finished)."""
    out = Path(cfg.out)
    ckpt_path = out / "checkpoint.pt"
    if not ckpt_path.is_file():
        return None, False
    if not resume:
        raise TrainingError(f"{out} already holds a run; pass --resume to continue it, or use another --out")
    try:
        state = read_checkpoint(ckpt_path)
    except CheckpointCorrupt:
        raise  # exit 1: the run's own checkpoint is damaged
    except CheckpointError as exc:
        raise TrainingError(str(exc)) from exc
    # a field this bindelta added since the run was made counts as its default there
    defaults = {f.name: f.default for f in fields(TrainConfig) if f.default is not MISSING}
    old, new = state["config"], asdict(cfg)
    diff = sorted(k for k in new if k != "out" and not _same_setting(k, old.get(k, defaults.get(k)), new[k]))
    if diff:
        raise TrainingError(f"{out} was trained with other settings ({', '.join(diff)}); resume with the same ones")
    if state.get("finished"):
        _say(int(os.environ.get("RANK", "0")), f"{out}: already finished")
        return state, True
    return state, False


def train(cfg: TrainConfig, resume: bool = False, stop_after_steps: int | None = None) -> Path:
    """Train ``cfg.model`` into ``cfg.out``; returns the checkpoint path. Its lines (set-up,
    progress off a terminal, validation) are logged at INFO by rank 0.

    stop_after_steps: leave after that many optimiser steps of this call, without a
    final checkpoint, as a killed run would (resume continues from the last one).
    """
    from contextlib import nullcontext

    out = Path(cfg.out)
    rank0 = int(os.environ.get("RANK", "0")) == 0
    if out.exists() and not out.is_dir():
        raise TrainingError(f"--out {out}: exists and is not a folder; give a folder for the run")
    with FolderLock(out, "bindelta train") if rank0 else nullcontext():  # one writer of a run folder
        try:
            return _train_locked(cfg, out, resume, stop_after_steps)
        except OSError as exc:  # config.json or metrics.jsonl refused by the machine (checkpoints say it themselves)
            if exc.errno not in LIMIT_ERRNOS:
                raise
            raise write_failure(getattr(exc, "filename", None) or out, exc, _kept_line(out)) from None


def _kept_line(out: Path) -> str:
    return "the last checkpoint is kept; resume with --resume" if (out / "checkpoint.pt").is_file() else \
        "no checkpoint was written"


def _train_locked(cfg: TrainConfig, out: Path, resume: bool, stop_after_steps) -> Path:
    state, finished = _resume_state(cfg, resume)
    if finished:
        return out / "checkpoint.pt"
    run = setup(cfg, state)
    start = (state["phase"], state["epoch"], state["step_in_epoch"]) if state else (0, 0, 0)
    if run.rank == 0:
        from bindelta.train.monitor import RunLog

        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps({**asdict(cfg), "resolved": run.resolved}, indent=1) + "\n")
        run.log = RunLog(out, run.total_steps, run.global_step(*start) if start[0] < len(run.phases) else 0,
                         cfg.tensorboard)
        if cfg.tensorboard and run.log.tb is None:
            run.say("note: tensorboard is not installed, so RUN/tb/ is not written (pip install 'bindelta[tensorboard]')")
    try:
        for p_index in range(start[0], len(run.phases)):
            phase = run.phases[p_index]
            _enter_phase(run, phase)
            pspec = phase.spec
            weight = None
            if pspec.head == "bindelta":
                # --alpha adaptive weighs the warm-up's regression term adaptively too, s reset to 0
                # at the main phase (the authors' HEAD learnGeodesicBDModel.py: line 128
                # "loss = Lc + 0.5*math.exp(-2*s)*Lr + s", 133 "s = 0.5*math.log(Lr)", 240
                # "s = 0  # reset", 180 "loss = Lc + math.exp(-s)*Lr + s"); a number
                # --alpha is the main phase's alone, the warm-up keeps its model's alpha
                adaptive = cfg.alpha == "adaptive"
                alpha = cfg.alpha if (adaptive or (cfg.alpha is not None and phase.name == "main")) else pspec.alpha
                weight = RegressionWeight(alpha, pspec.loss, state["weight_s"] if state and p_index == start[0] else 0.0)
            for epoch in range(start[1] if p_index == start[0] else 0, phase.epochs):
                first = start[2] if (p_index, epoch) == start[:2] else 0
                if not train_one_epoch(run, p_index, epoch, first, weight, stop_after_steps):
                    return out / "checkpoint.pt"
                validate(run, p_index, epoch, phase.steps, weight)
                last = p_index == len(run.phases) - 1 and epoch + 1 == phase.epochs
                if last:
                    finish_average(run)
                nxt = (p_index, epoch + 1, 0) if epoch + 1 < phase.epochs else (p_index + 1, 0, 0)
                _checkpoint(run, *nxt, weight=weight, finished=last)
        return out / "checkpoint.pt"
    finally:
        if run.log:
            run.log.close()


def train_trials(cfg: TrainConfig, trials: int = 1, resume: bool = False) -> list[Path]:
    """``trials`` runs with seeds seed, seed + 1, ... into OUT/trial-k (one run: OUT itself)."""
    if trials < 1:
        raise TrainingError(f"--trials must be at least 1 (got {trials})")
    if trials == 1:
        return [train(cfg, resume=resume)]
    paths = []
    for k in range(trials):
        sub = TrainConfig(**{**asdict(cfg), "out": str(Path(cfg.out) / f"trial-{k}"), "seed": cfg.seed + k})
        paths.append(train(sub, resume=resume))
    return paths


__all__ = ["TrainConfig", "TrainingError", "PRESETS", "train", "train_trials", "setup", "train_one_epoch"]
