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
import json
import sys
from pathlib import Path

import numpy as np

from bindelta import shards as sh
from bindelta.errors import BindeltaError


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
    label: dict

    @property
    def rotation(self) -> np.ndarray:
        return np.asarray(self.label["rotation"], dtype=np.float64)

    def read_image_bytes(self) -> bytes:
        with open(self.shard, "rb") as f:
            f.seek(self.image_offset)
            return f.read(self.image_size)

    def to_json(self) -> dict:
        lab = self.label
        return {"id": self.id, "category": self.category, "model_id": self.model_id, "split": self.split,
                "image": f"{self.shard}@{self.image_offset}+{self.image_size}", "bbox": lab["crop"],
                "azimuth": lab["azimuth"], "elevation": lab["elevation"], "theta": lab["theta"],
                "distance": lab["distance"], "rotation": lab["rotation"]}


def load_rendered(root, categories=None, models: str | None = None, strict: bool = False,
                  warn=None) -> list[RenderedSample]:
    """Samples of every category folder under ``root`` (or of ``categories``).

    models: 'train' or 'test' keeps samples of that model split only; None keeps all.
    strict: a damaged shard or label is an error instead of a warning and a skip.
    """
    warn = warn or (lambda msg: print(f"warning: {msg}", file=sys.stderr))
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
        try:
            fmt = manifest["generation"]["image_format"]
            splits = {mid: m["split"] for mid, m in manifest["models"].items()}
        except (KeyError, TypeError, AttributeError):
            raise RenderedDataError(f"{folder / sh.MANIFEST}: not a bindelta manifest (no image format or models); "
                                    f"re-render this category") from None
        for shard in manifest["shards"]:
            out += _shard_samples(folder, cat, shard, fmt, splits, models, strict, warn)
    return out


def _damaged(message: str, strict: bool, warn) -> None:
    if strict:
        raise RenderedDataError(message)
    warn(message)


def _shard_samples(folder: Path, cat: str, shard: dict, fmt: str, splits: dict, models, strict, warn) -> list:
    path = folder / shard["file"]
    if not path.is_file():
        _damaged(f"{path}: missing; its {shard['count']} samples " + ("are lost" if strict else "skipped"), strict, warn)
        return []
    bad: set[str] = set()
    if "sha256" in shard and not sh.shard_is_intact(folder, shard):
        bad = set(sh.bad_members(folder, shard))
        _damaged(f"{path}: does not match its manifest checksum; {len(bad)} damaged member(s) "
                 f"({', '.join(sorted(bad)[:4])}{', ...' if len(bad) > 4 else ''}) "
                 + ("" if strict else "skipped ") + f"(bindelta data verify {folder.parent} lists them all)",
                 strict, warn)
    members = {m[0]: (m[1], m[2]) for m in shard["members"]}
    out = []
    try:
        f = open(path, "rb")
    except OSError as exc:
        _damaged(f"{path}: unreadable shard ({exc.strerror}); its {shard['count']} samples "
                 + ("" if strict else "skipped"), strict, warn)
        return out
    with f:
        for name, (off, size) in members.items():
            if not name.endswith(".json") or name in bad:
                continue
            f.seek(off)
            try:
                label = json.loads(f.read(size).decode("utf-8"))
                key = label["key"]
                image = f"{key}.{fmt}"
                ioff, isize = members[image]
            except (ValueError, KeyError, TypeError) as exc:
                _damaged(f"{path}: member {name} is not a readable label ({type(exc).__name__}); "
                         + ("" if strict else "sample skipped"), strict, warn)
                continue
            if image in bad:
                continue
            split = splits.get(label.get("model_id"), "train")
            if models and split != models:
                continue
            out.append(RenderedSample(key, cat, label["model_id"], split, path, ioff, isize, label))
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
        checked[c] = len(m["shards"]) if m else 0
    return problems, checked
