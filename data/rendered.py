"""Reading what ``bindelta render`` wrote: DATA/{category}/manifest.json and shards.

Samples are addressed by the manifest's member offsets, so nothing is unpacked and
a DataLoader worker reads one image with one seek.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from bindelta import CATEGORIES
from bindelta.render.shards import read_manifest


class RenderedDataError(RuntimeError):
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


def load_rendered(root, categories=None, models: str | None = None) -> list[RenderedSample]:
    """Samples of every category folder under ``root`` (or of ``categories``).

    models: 'train' or 'test' keeps samples of that model split only; None keeps all.
    """
    root = Path(root)
    if not root.is_dir():
        raise RenderedDataError(f"{root}: no such folder (render one with: bindelta render --out {root})")
    if models not in (None, "train", "test"):
        raise RenderedDataError(f"unknown --models {models!r}; use train or test")
    cats = list(categories) if categories else [c for c in CATEGORIES if (root / c / "manifest.json").is_file()]
    if not cats:
        raise RenderedDataError(f"{root}: no DATA/{{category}}/manifest.json found (is it bindelta render's output?)")
    out = []
    for cat in cats:
        folder = root / cat
        try:
            manifest = read_manifest(folder)
        except RuntimeError as exc:
            raise RenderedDataError(str(exc)) from None
        if manifest is None:
            raise RenderedDataError(f"{folder}: no manifest.json (render it first)")
        fmt = manifest["generation"]["image_format"]
        splits = {mid: m["split"] for mid, m in manifest["models"].items()}
        for shard in manifest["shards"]:
            members = {name: (off, size) for name, off, size in shard["members"]}
            path = folder / shard["file"]
            with open(path, "rb") as f:
                for name, (off, size) in members.items():
                    if not name.endswith(".json"):
                        continue
                    f.seek(off)
                    label = json.loads(f.read(size))
                    split = splits.get(label["model_id"], "train")
                    if models and split != models:
                        continue
                    ioff, isize = members[f"{label['key']}.{fmt}"]
                    out.append(RenderedSample(label["key"], cat, label["model_id"], split, path, ioff, isize, label))
    return out
