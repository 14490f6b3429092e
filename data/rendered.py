"""Reading what ``bindelta render`` (or ``bindelta data jitter``) wrote: DATA/{category}/
manifest.json and shards (the format of :mod:`bindelta.shards`).

Samples are addressed by the manifest's member offsets, so nothing is unpacked and
a DataLoader worker reads one image with one seek. Every shard is checked against the
manifest's sha256 when it is listed; a shard that does not match is narrowed down to its
bad members, and those samples are skipped with one warning naming the shard and the
members (``strict``: an error instead). ``bindelta data verify DATA`` runs the same check
on its own.
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from bindelta import shards as sh
from bindelta.errors import BindeltaError

log = logging.getLogger(__name__)


class RenderedDataError(BindeltaError):
    """A rendered data folder cannot be read (one line)."""


@dataclasses.dataclass
class RenderedSample:
    """One rendered image: where its bytes are and its label (see render/'s label format)."""

    id: str
    category: str
    model_id: str
    split: str  # the model's split: train or test
    shard: Path
    image_offset: int
    image_size: int
    label: sh.Label

    @property
    def rotation(self) -> np.ndarray:
        return np.asarray(self.label.rotation, dtype=np.float64)

    def read_image_bytes(self) -> bytes:
        with open(self.shard, "rb") as f:
            f.seek(self.image_offset)
            return f.read(self.image_size)

    def to_json(self) -> dict:
        lab = self.label
        return {"id": self.id, "category": self.category, "model_id": self.model_id, "split": self.split,
                "image": f"{self.shard}@{self.image_offset}+{self.image_size}", "bbox": lab.crop,
                "azimuth": lab.azimuth, "elevation": lab.elevation, "theta": lab.theta,
                "distance": lab.distance, "rotation": lab.rotation}


def load_rendered(root, categories=None, models: str | None = None, strict: bool = False,
                  skipped: list[str] | None = None) -> list[RenderedSample]:
    """Samples of every category folder under ``root`` (or of ``categories``).

    models: 'train' or 'test' keeps samples of that model split only; None keeps all.
    strict: a damaged shard or label is an error instead of a warning and a skip.
    skipped: a list that also receives each skip's line (the warnings are logged).
    """
    skipped = [] if skipped is None else skipped
    root = Path(root)
    if not root.is_dir():
        raise RenderedDataError(f"{root}: no such folder (render one with: bindelta render --out {root})")
    if models not in (None, "train", "test"):
        raise RenderedDataError(f"unknown --models {models!r}; use train or test")
    cats = list(categories) if categories else sh.categories_present(root)
    if not cats:
        raise RenderedDataError(f"{root}: no DATA/{{category}}/manifest.json found (is it bindelta render's output?)")
    out = []
    for cat in cats:
        folder = root / cat
        try:
            manifest = sh.read_manifest(folder)
        except sh.ShardError as exc:
            raise RenderedDataError(str(exc)) from exc
        if manifest is None:
            raise RenderedDataError(f"{folder}: no manifest.json (render it first)")
        if "image_format" not in manifest.generation:
            raise RenderedDataError(f"{folder / sh.MANIFEST}: not a bindelta manifest (no image format); "
                                    f"re-render this category")
        splits = manifest.splits()
        for shard in manifest.shards:
            out += _shard_samples(folder, cat, manifest, splits, shard, models, strict, skipped)
    return out


def _damaged(message: str, strict: bool, skipped: list[str]) -> None:
    """A damaged shard or label: an error when ``strict``, else a logged warning and a skip."""
    if strict:
        raise RenderedDataError(message)
    log.warning("%s", message)
    skipped.append(message)


def _shard_samples(folder: Path, cat: str, manifest: sh.Manifest, splits: dict, shard: sh.ShardEntry, models,
                   strict, skipped) -> list[RenderedSample]:
    """The usable samples of one shard (checked against its checksums; damaged members skipped)."""
    path = folder / shard.file
    if not path.is_file():
        _damaged(f"{path}: missing; its {shard.count} samples " + ("are lost" if strict else "skipped"), strict,
                 skipped)
        return []
    bad: set[str] = set()
    if shard.sha256 is not sh.ABSENT and not sh.shard_is_intact(folder, shard):
        bad = set(sh.bad_members(folder, shard))
        _damaged(f"{path}: does not match its manifest checksum; {len(bad)} damaged member(s) "
                 f"({', '.join(sorted(bad)[:4])}{', ...' if len(bad) > 4 else ''}) "
                 + ("" if strict else "skipped ") + f"(bindelta data verify {folder.parent} lists them all)",
                 strict, skipped)
    fmt, out = manifest.image_format, []
    try:
        for _, members, label in sh.iter_samples(folder, manifest, [shard], skip=bad):
            image = f"{label.key}.{fmt}" if isinstance(label, sh.Label) else None
            if image is None or image not in members:
                why = str(label) if image is None else f"{path}: member {label.key}.json names no image {image}"
                _damaged(why + ("" if strict else "; sample skipped"), strict, skipped)
                continue
            if image in bad:
                continue
            split = splits.get(label.model_id, "train")
            if models and split != models:
                continue
            out.append(RenderedSample(label.key, cat, label.model_id, split, path, *members[image], label))
    except OSError as exc:
        _damaged(f"{path}: unreadable shard ({exc.strerror}); its {shard.count} samples "
                 + ("" if strict else "skipped"), strict, skipped)
        return []
    return out


def verify_data(root, categories=None) -> tuple[list[str], dict]:
    """(problems, {category: shards checked}) of every category folder under ``root``:
    each shard and member is checked against the manifest's checksums
    (:func:`bindelta.shards.verify_folder`); one line per problem, naming the shard and its
    bad members."""
    root = Path(root)
    if not root.is_dir():
        raise RenderedDataError(f"{root}: no such folder")
    cats = list(categories) if categories else sh.categories_present(root)
    if not cats:
        raise RenderedDataError(f"{root}: no DATA/{{category}}/manifest.json found (is it bindelta render's output?)")
    problems, checked = [], {}
    for c in cats:
        problems += sh.verify_folder(root / c)
        m = sh.read_manifest(root / c) if (root / c / sh.MANIFEST).is_file() else None
        checked[c] = len(m.shards) if m else 0
    return problems, checked
