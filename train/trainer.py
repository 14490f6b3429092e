"""One trainer for all 11 models: data, pose dictionary, loop, checkpoints, resume, DDP.

A run folder holds ``config.json`` (the resolved configuration), ``checkpoint.pt``
(model, optimiser, scheduler, phase, epoch, step, config, pose dictionary, versions;
tensors and plain values only, so ``torch.load(weights_only=True)`` reads it),
``metrics.jsonl`` (one line per step and per epoch) and, with trials, ``trial-k/``
folders. Training order is a function of the seed (batches by epoch, augmentation by
(seed, epoch, index)), so ``--resume`` after a kill reaches the same weights as an
uninterrupted run.

Phases: M_G and M_G+ first train one epoch of M_S / M_S+ (the same network) and then
their own epochs with a fresh optimiser, as the paper initialises them.

Multi-GPU / multi-node: under ``torchrun`` (WORLD_SIZE > 1) each rank takes its share
of every balanced batch and DistributedDataParallel averages the gradients (gloo on
the CPU, NCCL on CUDA); rank 0 writes the run folder.
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch

from bindelta import CATEGORIES, __version__
from bindelta.train.losses import DictionaryTensors, loss, make_targets, predict
from bindelta.train.models import PoseNet, get_spec

PRESETS = {
    # the paper: ResNet-50 at 224 px, 4 real + 4 rendered per category, Adam 1e-4 x 0.1 per epoch
    "paper": {"backbone": "resnet50", "size": 224, "real_per_category": 4, "rendered_per_category": 4,
              "epochs": 3, "lr": 1e-4, "lr_decay": 0.1, "workers": 4, "steps_per_epoch": None},
    # a 2-core CPU in minutes: ResNet-18 at 64 px, rendered data only, a few short epochs.
    # Without ImageNet weights on these machines it starts from random weights, hence lr 1e-3.
    "quick": {"backbone": "resnet18", "size": 64, "real_per_category": 0, "rendered_per_category": 4,
              "epochs": 3, "lr": 1e-3, "lr_decay": 0.3, "workers": 2, "steps_per_epoch": 60},
}


class TrainingError(RuntimeError):
    """Training cannot go on (one line: what happened and what was kept)."""


@dataclass
class TrainConfig:
    model: str
    out: str
    rendered: str | None = None
    pascal3d: str | None = None
    preset: str = "quick"
    backbone: str = "resnet18"
    weights: str | None = None
    size: int = 64
    epochs: int = 3
    steps_per_epoch: int | None = None
    lr: float = 1e-3
    lr_decay: float = 0.3
    alpha: float | None = None
    kmeans: int | None = None
    gamma: float = 1.0
    real_per_category: int = 0
    rendered_per_category: int = 4
    jitter: str = "grid"
    workers: int = 2
    seed: int = 0
    checkpoint_every: int = 50
    device: str | None = None
    categories: list[str] = field(default_factory=lambda: list(CATEGORIES))

    @classmethod
    def resolve(cls, model: str, out: str, preset: str = "quick", **overrides) -> "TrainConfig":
        """Preset values, then every override that is not None."""
        if preset not in PRESETS:
            raise TrainingError(f"unknown --preset {preset!r}; use {', '.join(PRESETS)}")
        get_spec(model)
        values = dict(PRESETS[preset])
        values.update({k: v for k, v in overrides.items() if v is not None})
        names = {f.name for f in fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise TrainingError(f"unknown options {sorted(unknown)}")
        return cls(model=model, out=str(out), preset=preset, **values)


# --------------------------------------------------------------------------- #
# data
# --------------------------------------------------------------------------- #
def build_data(cfg: TrainConfig):
    """(TrainingSet, sampler, all training rotations (N, 3, 3))."""
    from bindelta.data.datasets import CategoryBalancedBatchSampler, Pascal3DCrops, RenderedImages, TrainingSet

    real, rendered = [], []
    if cfg.pascal3d and cfg.real_per_category > 0:
        from bindelta.data.pascal3d import Pascal3DError, load_split

        try:
            result = load_split(cfg.pascal3d, "train", cfg.categories)
        except Pascal3DError as exc:
            raise TrainingError(str(exc)) from None
        real = result.samples
    if cfg.rendered:
        from bindelta.data.rendered import RenderedDataError, load_rendered

        present = [c for c in cfg.categories if (Path(cfg.rendered) / c / "manifest.json").is_file()]
        if not present:
            raise TrainingError(f"--rendered {cfg.rendered}: no DATA/{{category}}/manifest.json of the categories "
                                f"{', '.join(cfg.categories)} (render them with: bindelta render --out {cfg.rendered})")
        try:
            rendered = load_rendered(cfg.rendered, present, models="train")
        except RenderedDataError as exc:
            raise TrainingError(str(exc)) from None
    if not real and not rendered:
        raise TrainingError("no training data: give --rendered DATA (bindelta render's output) and/or --pascal3d ROOT")
    dataset = TrainingSet(Pascal3DCrops(real, cfg.size, train=True, jitter=cfg.jitter, seed=cfg.seed),
                          RenderedImages(rendered, cfg.size))
    sampler = CategoryBalancedBatchSampler(
        [CATEGORIES.index(s.category) for s in real], [CATEGORIES.index(s.category) for s in rendered],
        real_per_category=cfg.real_per_category if real else 0, rendered_per_category=cfg.rendered_per_category,
        batches=cfg.steps_per_epoch, seed=cfg.seed, encode_epoch=True)
    rotations = np.array([s.rotation for s in real] + [s.rotation for s in rendered])
    return dataset, sampler, rotations


def load_backbone_weights(net: PoseNet, cfg: TrainConfig, log) -> str:
    """ImageNet weights from --weights or the torch hub cache; never downloaded."""
    from bindelta.train.weights import cached_weights_file

    path = Path(cfg.weights) if cfg.weights else cached_weights_file(cfg.backbone)
    if path is None:
        msg = (f"WARNING: no ImageNet weights for {cfg.backbone} (pass --weights PATH, a torchvision state_dict, or put "
               f"them in the torch hub cache): the feature network starts from RANDOM weights")
        log(msg)
        return "random"
    if not path.is_file():
        raise TrainingError(f"--weights {path}: no such file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for foreign files
        raise TrainingError(f"--weights {path}: not a state_dict that loads safely ({type(exc).__name__})") from None
    state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    missing, unexpected = net.features.load_state_dict(state, strict=False)
    if [m for m in missing if not m.startswith("fc.")] or unexpected:
        raise TrainingError(f"--weights {path}: does not match {cfg.backbone} "
                            f"({len(missing)} missing, {len(unexpected)} unexpected keys)")
    return str(path)


# --------------------------------------------------------------------------- #
# checkpoints
# --------------------------------------------------------------------------- #
def _versions() -> dict:
    import torchvision

    return {"bindelta": __version__, "torch": str(torch.__version__), "torchvision": str(torchvision.__version__)}


def save_checkpoint(path: Path, state: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def read_checkpoint(path: str | Path) -> dict:
    """A checkpoint's contents, loaded safely (weights_only=True)."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.is_file():
        raise TrainingError(f"{path}: no checkpoint (train one with: bindelta train MODEL --out RUN)")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001
        raise TrainingError(f"{path}: not a bindelta checkpoint that loads safely ({type(exc).__name__}: {exc})") from None


def load_model(path: str | Path, device: str = "cpu"):
    """(PoseNet in eval mode, DictionaryTensors or None, config dict) from a run folder or checkpoint."""
    from bindelta.data.dictionary import PoseDictionary

    ck = read_checkpoint(path)
    cfg = ck["config"]
    spec = get_spec(cfg["model"])
    dic = None
    if ck.get("dictionary") is not None:
        d = PoseDictionary.from_state_dict({k: (v.numpy() if torch.is_tensor(v) else v) for k, v in ck["dictionary"].items()})
        dic = DictionaryTensors.from_dictionary(d, device)
    net = PoseNet(spec, K=dic.centres.shape[0] if dic is not None else None, backbone=cfg["backbone"])
    net.load_state_dict(ck["model"])
    return net.to(device).eval(), dic, cfg


# --------------------------------------------------------------------------- #
# the loop
# --------------------------------------------------------------------------- #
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


def _phases(cfg: TrainConfig) -> list[tuple[str, str, int]]:
    spec = get_spec(cfg.model)
    phases = [("init", spec.init_from, 1)] if spec.init_from else []
    return phases + [("main", cfg.model, cfg.epochs)]


def train(cfg: TrainConfig, resume: bool = False, log=None, stop_after_steps: int | None = None) -> Path:
    """Train ``cfg.model`` into ``cfg.out``; returns the checkpoint path.

    stop_after_steps: leave after that many optimiser steps of this call, without a
    final checkpoint, as a killed run would (resume continues from the last one).
    """
    from bindelta.data.datasets import make_loader
    from bindelta.data.dictionary import PoseDictionary

    rank, world = _distributed()
    out = Path(cfg.out)
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    say = log if rank == 0 else (lambda msg: None)
    ckpt_path = out / "checkpoint.pt"
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
    state = None
    if ckpt_path.is_file():
        if not resume:
            raise TrainingError(f"{out} already holds a run; pass --resume to continue it, or use another --out")
        state = read_checkpoint(ckpt_path)
        if state["config"] != asdict(cfg):
            old, new = state["config"], asdict(cfg)
            diff = sorted(k for k in new if old.get(k) != new.get(k))
            raise TrainingError(f"{out} was trained with other settings ({', '.join(diff)}); resume with the same ones")
        if state.get("finished"):
            say(f"{out}: already finished")
            return ckpt_path
    if rank == 0:
        (out / "config.json").write_text(json.dumps(asdict(cfg), indent=1) + "\n")
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    device = _device(cfg, rank)
    spec = get_spec(cfg.model)

    dataset, sampler, rotations = build_data(cfg)
    K = cfg.kmeans or spec.K
    dictionary = None
    if spec.head != "regression":
        from bindelta.geometry import so3_log

        dictionary = PoseDictionary.fit(so3_log(rotations), K=K, seed=cfg.seed, gamma=cfg.gamma)
    dic = DictionaryTensors.from_dictionary(dictionary, device) if dictionary is not None else None
    net = PoseNet(spec, K=K if dictionary is not None else None, backbone=cfg.backbone)
    weights_from = load_backbone_weights(net, cfg, say)
    net.to(device)
    cuda = device.type == "cuda"
    if cuda:
        net = net.to(memory_format=torch.channels_last)
    model = net
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(net, device_ids=[device.index] if cuda else None)
    if state is not None:
        net.load_state_dict(state["model"])
    say(f"training {cfg.model} ({spec.summary}) on {device}, {world} process(es): "
        f"{len(dataset)} samples, batches of {sampler.batch_size}, {len(sampler)} steps/epoch, "
        f"backbone {cfg.backbone} ({weights_from})")

    loader = make_loader(dataset, sampler, workers=cfg.workers, pin_memory=cuda)
    metrics = open(out / "metrics.jsonl", "a") if rank == 0 else None
    try:
        phases = _phases(cfg)
        start_phase = state["phase"] if state else 0
        steps_done = 0
        for p_index in range(start_phase, len(phases)):
            phase, model_name, epochs = phases[p_index]
            pspec = get_spec(model_name)
            alpha = cfg.alpha if (cfg.alpha is not None and phase == "main") else pspec.alpha
            optimizer = torch.optim.Adam(net.parameters(), lr=cfg.lr)
            scheduler = torch.optim.lr_scheduler.StepLR(optimizer, step_size=1, gamma=cfg.lr_decay)
            epoch0, step0 = 0, 0
            if state is not None and state["phase"] == p_index:
                optimizer.load_state_dict(state["optimizer"])
                scheduler.load_state_dict(state["scheduler"])
                epoch0, step0 = state["epoch"], state["step_in_epoch"]
            state = None
            for epoch in range(epoch0, epochs):
                sampler.set_epoch(epoch)  # the epoch rides in the indices to the workers
                net.train()
                t_epoch, seen, losses = time.perf_counter(), 0, []
                batches = iter(loader)
                for step in range(len(sampler)):
                    batch = next(batches)
                    if step < step0:
                        continue  # resumed: these batches were trained on before the kill
                    sl = slice(rank, None, world)
                    images = batch["image"][sl].to(device, non_blocking=True)
                    if cuda:
                        images = images.to(memory_format=torch.channels_last)
                    cats = batch["category"][sl].to(device)
                    R = batch["rotation"][sl].to(device)
                    y = batch["axis_angle"][sl].to(device)
                    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=cuda):
                        outputs = model(images, cats)
                    outputs = {k: v.float() for k, v in outputs.items()}
                    total, parts_log = loss(pspec, outputs, make_targets(R, y, dic), dic, alpha)
                    value = float(total.detach())
                    if not np.isfinite(value):
                        raise TrainingError(
                            f"the {phase} loss became {value} at epoch {epoch} step {step}; stopped, the last "
                            f"good checkpoint is kept at {ckpt_path}")
                    optimizer.zero_grad(set_to_none=True)
                    total.backward()
                    optimizer.step()
                    seen += len(images) * world
                    losses.append(value)
                    steps_done += 1
                    if stop_after_steps is not None and steps_done >= stop_after_steps:
                        return ckpt_path
                    if metrics:
                        metrics.write(json.dumps({"phase": phase, "model": model_name, "epoch": epoch, "step": step,
                                                  "loss": value, **parts_log,
                                                  "lr": scheduler.get_last_lr()[0]}) + "\n")
                    if rank == 0 and (step + 1) % cfg.checkpoint_every == 0 and step + 1 < len(sampler):
                        save_checkpoint(ckpt_path, _state(net, optimizer, scheduler, p_index, epoch, step + 1, cfg,
                                                          dictionary, False))
                    if rank == 0 and (step % 10 == 0 or step + 1 == len(sampler)):
                        rate = seen / max(time.perf_counter() - t_epoch, 1e-9)
                        say(f"  [{phase} {model_name}] epoch {epoch + 1}/{epochs} step {step + 1}/{len(sampler)} "
                            f"loss {value:.4f}  {rate:.1f} img/s")
                step0 = 0
                scheduler.step()
                if metrics:
                    metrics.write(json.dumps({"phase": phase, "model": model_name, "epoch": epoch, "epoch_end": True,
                                              "mean_loss": float(np.mean(losses)) if losses else None,
                                              "seconds": round(time.perf_counter() - t_epoch, 2)}) + "\n")
                    metrics.flush()
                last = p_index == len(phases) - 1 and epoch + 1 == epochs
                if rank == 0:
                    nxt = (p_index, epoch + 1, 0) if epoch + 1 < epochs else (p_index + 1, 0, 0)
                    save_checkpoint(ckpt_path, _state(net, optimizer, scheduler, *nxt, cfg, dictionary, last))
        return ckpt_path
    finally:
        if metrics:
            metrics.close()


def _state(net, optimizer, scheduler, phase, epoch, step, cfg, dictionary, finished) -> dict:
    dic = None
    if dictionary is not None:
        dic = {k: (torch.as_tensor(v) if isinstance(v, np.ndarray) else v) for k, v in dictionary.state_dict().items()}
    return {"model": net.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
            "phase": phase, "epoch": epoch, "step_in_epoch": step, "config": asdict(cfg), "dictionary": dic,
            "versions": _versions(), "finished": bool(finished), "categories": list(CATEGORIES)}


def train_trials(cfg: TrainConfig, trials: int = 1, resume: bool = False, log=None) -> list[Path]:
    """``trials`` runs with seeds seed, seed + 1, ... into OUT/trial-k (one run: OUT itself)."""
    if trials <= 1:
        return [train(cfg, resume=resume, log=log)]
    paths = []
    for k in range(trials):
        sub = TrainConfig(**{**asdict(cfg), "out": str(Path(cfg.out) / f"trial-{k}"), "seed": cfg.seed + k})
        paths.append(train(sub, resume=resume, log=log))
    return paths


__all__ = ["TrainConfig", "TrainingError", "PRESETS", "train", "train_trials", "load_model", "read_checkpoint",
           "predict"]
