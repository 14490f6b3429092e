"""Checkpoints: written atomically, read safely, and turned back into a network.

A checkpoint (``RUN/checkpoint.pt``) holds tensors and plain values only (model,
optimiser, phase, epoch, step, the regression weight's state, config, resolved
settings, pose dictionary, categories, versions), so ``torch.load(weights_only=True)``
reads it: nothing in it is unpickled as code.

Each checkpoint carries ``sha256``, a digest of everything else in it (every tensor's
name, dtype, shape and bytes, and every other value's repr, in key order), computed when
it is saved and checked on every load: a flipped bit in a weight is one line and exit 1
(:class:`CheckpointCorrupt`), never a quietly worse network. The digest lives inside the
file, so writing stays one atomic rename. Checkpoints of an older bindelta, without it,
still load.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import torch

from bindelta import CATEGORIES
from bindelta.errors import BindeltaError, BindeltaFailure, remove_quietly, write_failure


class CheckpointError(BindeltaError):
    """A checkpoint cannot be read or used (one line)."""


class CheckpointCorrupt(CheckpointError, BindeltaFailure):
    """A checkpoint's contents do not match the digest it was saved with (exit code 1)."""


def state_digest(state: dict) -> str:
    """sha256 (hex) over a checkpoint's contents but its own ``sha256``: tensors by name,
    dtype, shape and bytes, other values by repr, dict keys in sorted order."""
    h = hashlib.sha256()

    def walk(prefix: str, value) -> None:
        if isinstance(value, dict):
            for k in sorted(value, key=str):
                if not (prefix == "" and k == "sha256"):
                    walk(f"{prefix}/{k}", value[k])
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                walk(f"{prefix}/{i}", v)
        elif torch.is_tensor(value):
            t = value.detach().cpu().contiguous()
            h.update(f"{prefix}:{t.dtype}:{tuple(t.shape)}".encode())
            h.update(t.reshape(-1).view(torch.uint8).numpy())
        else:
            h.update(f"{prefix}={value!r}".encode())

    walk("", state)
    return h.hexdigest()


def save_checkpoint(path: Path, state: dict) -> None:
    """Write ``state`` and its digest to ``path`` through a temporary file and a rename
    (never half-written)."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save({**state, "sha256": state_digest(state)}, tmp)
        os.replace(tmp, path)
    except (OSError, RuntimeError) as exc:  # torch.save reports a full disk as a RuntimeError of its zip writer
        remove_quietly(tmp)
        kept = "the last checkpoint is kept" if path.is_file() else "no checkpoint was written"
        if isinstance(exc, RuntimeError):
            exc = OSError(None, f"torch.save failed: {str(exc).splitlines()[0][:120]}; is the disk full?")
        raise write_failure(path, exc, kept) from None


def read_checkpoint(path: str | Path) -> dict:
    """A checkpoint's contents, loaded safely (weights_only=True); ``path`` a run folder or file."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint (train one with: bindelta train MODEL --out RUN)")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for foreign files
        raise CheckpointError(f"{path}: not a bindelta checkpoint that loads safely ({type(exc).__name__}; "
                              f"bindelta reads only checkpoints it wrote, with weights_only=True)") from None
    missing = [k for k in ("model", "config") if not isinstance(state, dict) or k not in state]
    if missing:
        raise CheckpointError(f"{path}: not a bindelta checkpoint (no {', '.join(missing)})")
    if "sha256" in state and state_digest(state) != state["sha256"]:
        raise CheckpointCorrupt(f"{path}: its contents do not match the checksum bindelta saved with it (the file was "
                                f"changed or damaged after it was written); restore it from a copy or retrain")
    return state


def network_weights(ck: dict) -> dict:
    """The weights a checkpoint's network predicts with: a finished run's average of its
    last steps when it trained with --average-from (:mod:`bindelta.train.averaging`), else
    its last weights (``model``, which training resumes from)."""
    average = ck.get("average")
    if ck.get("finished") and isinstance(average, dict) and isinstance(average.get("model"), dict):
        return average["model"]
    return ck["model"]


def regression_bounded(resolved: dict) -> bool:
    """Whether a run's regression output is pi tanh(.): every run that records
    ``regression_output`` (all since the authors' bound came in); older runs were linear."""
    return resolved.get("regression_output", "linear") != "linear"


def load_model(path: str | Path, device: str = "cpu"):
    """(PoseNet in eval mode, DictionaryTensors or None, config dict) from a run folder or checkpoint.

    The config dict is the training config plus ``categories`` (those the network has
    heads for) and ``resolved`` (K, alpha, gamma, epoch length, ... as trained).
    """
    from bindelta.data.dictionary import PoseDictionary
    from bindelta.train.losses import DictionaryTensors
    from bindelta.train.models import PoseNet, get_spec

    ck = read_checkpoint(path)
    if not isinstance(ck["config"], dict) or not isinstance(ck["model"], dict):
        raise CheckpointError(f"{path}: not a bindelta checkpoint (its config or model is not a mapping)")
    cfg = dict(ck["config"])
    try:
        spec = get_spec(cfg["model"])
        dic = None
        if ck.get("dictionary") is not None:
            d = PoseDictionary.from_state_dict({k: (v.numpy() if torch.is_tensor(v) else v)
                                                for k, v in ck["dictionary"].items()})
            dic = DictionaryTensors.from_dictionary(d, device)
        cats = list(ck.get("categories") or CATEGORIES)
        net = PoseNet(spec, K=dic.centres.shape[0] if dic is not None else None, backbone=cfg["backbone"],
                      categories=cats, bounded=regression_bounded(ck.get("resolved") or {}))
        weights = network_weights(ck)
        net.load_state_dict(weights)
    except (KeyError, ValueError, RuntimeError, TypeError, AttributeError, BindeltaError) as exc:
        raise CheckpointError(f"{path}: checkpoint does not fit this bindelta ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0][:200] if str(exc) else 'missing entries'})") from None
    bad = [k for k, v in weights.items() if torch.is_tensor(v) and v.is_floating_point()
           and not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(f"{path}: {len(bad)} weight tensors are not finite (first: {bad[0]}); this network "
                              f"cannot predict: retrain it")
    cfg["categories"] = net.categories
    cfg["resolved"] = ck.get("resolved", {})
    return net.to(device, memory_format=torch.channels_last).eval(), dic, cfg
