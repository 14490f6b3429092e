"""torch Datasets of real crops and rendered images, and the category-balanced batches.

Every item is a dict:
    image: (3, size, size) float32, ImageNet-normalised; rotation: (3, 3) float32 (R of
    CONVENTIONS.md); axis_angle: (3,) float32; category: int64 (index in CATEGORIES);
    real: bool; index: int64 (the sample's index in its dataset).

Real crops (Pascal3D+): in training, the mirror and 3D pose jitter of
:mod:`bindelta.data.jitter` (online, a fresh variant per sample and epoch: call
``set_epoch``); at test, the ground-truth box crop resized to size x size.
Rendered images are used as rendered (resized if their size differs).
"""
from __future__ import annotations

import io

import numpy as np
import torch
from PIL import Image
from torch.utils.data import Dataset, Sampler

from bindelta import CATEGORIES
from bindelta.data.jitter import JitterSpec, apply_jitter, pascal3d_box_edges, pascal3d_intrinsics, sample_jitter
from bindelta.geometry import so3_log

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)


def to_tensor(image: Image.Image) -> torch.Tensor:
    """PIL RGB -> (3, H, W) float32, ImageNet-normalised."""
    a = np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0
    a = (a - IMAGENET_MEAN) / IMAGENET_STD
    return torch.from_numpy(np.ascontiguousarray(a.transpose(2, 0, 1)))


def _item(image: Image.Image, R: np.ndarray, category: str, real: bool, index: int) -> dict:
    R = np.asarray(R, dtype=np.float64)
    return {"image": to_tensor(image), "rotation": torch.from_numpy(R.astype(np.float32)),
            "axis_angle": torch.from_numpy(so3_log(R).astype(np.float32)),
            "category": torch.tensor(CATEGORIES.index(category)), "real": torch.tensor(real),
            "index": torch.tensor(index)}


class Pascal3DCrops(Dataset):
    """Crops of Pascal3D+ objects (:class:`bindelta.data.pascal3d.Pascal3DSample`).

    train: apply mirror + jitter. jitter: 'grid' (the paper's offsets), 'continuous' or
    None (mirror only, or nothing with flip=False).
    """

    def __init__(self, samples, size: int = 224, train: bool = False, jitter: str | None = "grid",
                 flip: bool = True, seed: int = 0):
        self.samples, self.size, self.train = list(samples), int(size), train
        self.jitter, self.flip, self.seed, self.epoch = jitter, flip, int(seed), 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self):
        return len(self.samples)

    def spec(self, index: int, epoch: int | None = None) -> JitterSpec:
        """The variant of sample ``index`` in ``epoch`` (default: the set epoch); none at test."""
        if not self.train:
            return JitterSpec()
        rng = np.random.default_rng([self.seed, self.epoch if epoch is None else epoch, index])
        if self.jitter is None:
            return JitterSpec(flip=bool(self.flip and rng.uniform() < 0.5))
        return sample_jitter(rng, self.jitter, flip_probability=0.5 if self.flip else 0.0)

    def __getitem__(self, index: int) -> dict:
        return self.get(index, self.epoch)

    def get(self, index: int, epoch: int) -> dict:
        s = self.samples[index]
        try:
            with Image.open(s.image) as im:
                image = im.convert("RGB")
        except Exception as exc:  # noqa: BLE001 - PIL raises many kinds for bad files
            raise RuntimeError(f"{s.image}: unreadable image ({type(exc).__name__})") from None
        box = pascal3d_box_edges(s.bbox)
        spec = self.spec(index, epoch)
        if spec == JitterSpec():
            crop = image.resize((self.size, self.size), Image.BILINEAR, box=tuple(box))
            return _item(crop, s.rotation, s.category, True, index)
        crop, R_new, _, _ = apply_jitter(image, pascal3d_intrinsics(s.camera), s.rotation, box,
                                         (s.azimuth, s.elevation, s.theta), spec, self.size)
        return _item(crop, R_new, s.category, True, index)


class RenderedImages(Dataset):
    """Rendered samples (:class:`bindelta.data.rendered.RenderedSample`), read by offset."""

    def __init__(self, samples, size: int = 224):
        self.samples, self.size = list(samples), int(size)

    def __len__(self):
        return len(self.samples)

    def __getitem__(self, index: int) -> dict:
        return self.get(index, 0)

    def get(self, index: int, epoch: int) -> dict:
        s = self.samples[index]
        image = Image.open(io.BytesIO(s.read_image_bytes())).convert("RGB")
        if image.size != (self.size, self.size):
            image = image.resize((self.size, self.size), Image.BILINEAR)
        return _item(image, s.rotation, s.category, False, index)


class TrainingSet(Dataset):
    """Real and rendered samples as one dataset indexed by ``epoch * len + i``.

    The epoch travels inside the index (see CategoryBalancedBatchSampler's
    ``encode_epoch``), so DataLoader workers, which hold copies of the datasets, draw
    each epoch's own augmentation even when they persist between epochs. Index i < len(real)
    is real sample i, otherwise rendered sample i - len(real).
    """

    def __init__(self, real: Pascal3DCrops, rendered: RenderedImages):
        self.real, self.rendered = real, rendered
        self.n = len(real) + len(rendered)

    def __len__(self):
        return self.n

    def __getitem__(self, code: int) -> dict:
        epoch, i = divmod(int(code), self.n)
        if i < len(self.real):
            return self.real.get(i, epoch)
        return self.rendered.get(i - len(self.real), epoch)


class CategoryBalancedBatchSampler(Sampler):
    """Batches of indices into ``ConcatDataset([real, rendered])`` with, for each category,
    ``real_per_category`` real and ``rendered_per_category`` rendered samples (the
    paper's 4 + 4 x 12 = 96).

    With ``encode_epoch`` the indices are ``epoch * (number of samples) + index``, for
    :class:`TrainingSet`.

    Within a (source, category) pool samples are drawn without replacement in a fresh
    order each pass, cycling when the pool runs out. A category with no real samples
    contributes rendered ones only. Epoch length: ``batches``, else as the authors' code,
    the shorter source sets it: min over sources of (its samples / its samples per batch).
    """

    def __init__(self, real_categories, rendered_categories, real_per_category: int = 4,
                 rendered_per_category: int = 4, batches: int | None = None, seed: int = 0,
                 encode_epoch: bool = False):
        self.real = self._pools(real_categories, 0)
        self.rendered = self._pools(rendered_categories, len(real_categories))
        self.rpc, self.spc = int(real_per_category), int(rendered_per_category)
        if not self.real and not self.rendered:
            raise ValueError("the sampler needs real or rendered samples")
        self.seed, self.epoch = int(seed), 0
        self.total = len(real_categories) + len(rendered_categories)
        self.encode_epoch = encode_epoch
        if batches is None:
            lengths = []
            for pools, per in ((self.real, self.rpc), (self.rendered, self.spc)):
                if pools and per:
                    lengths.append(sum(len(p) for p in pools.values()) // (per * len(pools)))
            batches = max(1, min(lengths))
        self.batches = int(batches)

    @staticmethod
    def _pools(categories, offset: int) -> dict:
        cats = np.asarray(categories, dtype=np.int64)
        return {int(c): np.nonzero(cats == c)[0] + offset for c in np.unique(cats)}

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self):
        return self.batches

    @property
    def batch_size(self) -> int:
        cats = set(self.real) | set(self.rendered)
        return sum((self.rpc if c in self.real else 0) + (self.spc if c in self.rendered else 0) for c in cats)

    def __iter__(self):
        rng = np.random.default_rng([self.seed, self.epoch])
        streams = {}
        for source, pools in (("real", self.real), ("rendered", self.rendered)):
            for c, pool in pools.items():
                streams[(source, c)] = self._cycle(rng, pool)
        cats = sorted(set(self.real) | set(self.rendered))
        offset = self.epoch * self.total if self.encode_epoch else 0
        for _ in range(self.batches):
            batch = []
            for c in cats:
                for source, per in (("real", self.rpc), ("rendered", self.spc)):
                    if (source, c) in streams:
                        batch += [offset + int(next(streams[(source, c)])) for _ in range(per)]
            yield batch

    @staticmethod
    def _cycle(rng, pool):
        while True:
            yield from rng.permutation(pool)


def make_loader(dataset, batch_sampler, workers: int = 2, pin_memory: bool | None = None):
    """A DataLoader over ``batch_sampler`` with worker processes, pinned memory (on CUDA) and
    persistent workers."""
    from torch.utils.data import DataLoader

    pin = torch.cuda.is_available() if pin_memory is None else pin_memory
    return DataLoader(dataset, batch_sampler=batch_sampler, num_workers=workers, pin_memory=pin,
                      persistent_workers=workers > 0, prefetch_factor=4 if workers > 0 else None)


