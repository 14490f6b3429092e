"""torch Datasets of real crops and rendered images, and the category-balanced batches.

Every item is a dict:
    image: (3, size, size) uint8 RGB (the network normalises it for its backbone,
    :mod:`bindelta.train.backbones`); rotation: (3, 3) float32 (R of CONVENTIONS.md);
    axis_angle: (3,) float32; category: int64 (index in CATEGORIES); real: bool;
    index: int64 (the sample's index in its dataset).

Real crops (Pascal3D+): in training, the mirror and 3D pose jitter of
:mod:`bindelta.data.jitter` (online: a variant per sample and draw, see
:meth:`Pascal3DCrops.spec`); at test, the ground-truth box crop resized to size x size.
Rendered images are used as rendered (resized if their size differs); ``cache=True``
keeps them decoded in memory after their first read.
"""
from __future__ import annotations

import io
import math

import numpy as np
import torch
from PIL import Image
from torch.utils.data import Dataset, Sampler

from bindelta import CATEGORIES
from bindelta.data.jitter import (JitterSpec, apply_jitter, paper_grid, pascal3d_box_edges, pascal3d_intrinsics,
                                  sample_jitter)
from bindelta.data.pascal3d import cad_model
from bindelta.geometry import so3_log

#: draws of one sample within an epoch that get their own augmentation (TrainingSet codes)
MAX_DRAWS = 1 << 20


def to_tensor(image: Image.Image) -> torch.Tensor:
    """PIL image -> (3, H, W) uint8 RGB."""
    a = np.asarray(image.convert("RGB"), dtype=np.uint8)
    return torch.from_numpy(np.ascontiguousarray(a.transpose(2, 0, 1)))


def _item(image, R: np.ndarray, category: str, real: bool, index: int) -> dict:
    R = np.asarray(R, dtype=np.float64)
    return {"image": image if torch.is_tensor(image) else to_tensor(image),
            "rotation": torch.from_numpy(R.astype(np.float32)),
            "axis_angle": torch.from_numpy(so3_log(R).astype(np.float32)),
            "category": torch.tensor(CATEGORIES.index(category)), "real": torch.tensor(real),
            "index": torch.tensor(index)}


class Pascal3DCrops(Dataset):
    """Crops of Pascal3D+ objects (:class:`bindelta.data.pascal3d.Pascal3DSample`).

    train: apply mirror + jitter. jitter: 'grid' (the paper's offsets), 'continuous' or
    None (mirror only, or nothing with flip=False). Azimuth and elevation offsets use the
    object's CAD model (``cad_file``, ``cad_index``) when the sample names one.
    """

    def __init__(self, samples, size: int = 224, train: bool = False, jitter: str | None = "grid",
                 flip: bool = True, seed: int = 0):
        self.samples, self.size, self.train = list(samples), int(size), train
        self.jitter, self.flip, self.seed, self.epoch = jitter, flip, int(seed), 0
        self._cad: dict = {}

    @property
    def variants(self) -> int:
        """Training variants per object, counted in the authors' epoch length: the grid's 90
        (45 without the mirror; the authors' offline set holds all 90), "continuous"
        counted like the grid, the mirror alone 2."""
        if not self.train:
            return 1
        per_view = 45 if self.jitter in ("grid", "continuous") else 1
        return per_view * (2 if self.flip else 1)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self):
        return len(self.samples)

    def spec(self, index: int, epoch: int | None = None, draw: int = 0) -> JitterSpec:
        """The variant of sample ``index`` at its ``draw``-th use in ``epoch`` (default: the
        set epoch); none at test. 'grid': the draws of an epoch walk through the 90 variants
        of the authors' grid in a random order (so an epoch of 90 draws uses each once, as
        the authors' offline set); 'continuous': a fresh random variant per draw."""
        if not self.train:
            return JitterSpec()
        epoch = self.epoch if epoch is None else epoch
        if self.jitter == "grid" and self.flip:
            order = np.random.default_rng([self.seed, epoch, index]).permutation(90)
            return paper_grid()[order[draw % 90]]
        rng = np.random.default_rng([self.seed, epoch, index, draw])
        if self.jitter is None:
            return JitterSpec(flip=bool(self.flip and rng.uniform() < 0.5))
        return sample_jitter(rng, self.jitter, flip_probability=0.5 if self.flip else 0.0)

    def __getitem__(self, index: int) -> dict:
        return self.get(index, self.epoch)

    def get(self, index: int, epoch: int, draw: int = 0) -> dict:
        s = self.samples[index]
        try:
            with Image.open(s.image) as im:
                image = im.convert("RGB")
        except Exception as exc:  # noqa: BLE001 - PIL raises many kinds for bad files
            raise RuntimeError(f"{s.image}: unreadable image ({type(exc).__name__})") from None
        box = pascal3d_box_edges(s.bbox)
        spec = self.spec(index, epoch, draw)
        if spec == JitterSpec():
            crop = image.resize((self.size, self.size), Image.BILINEAR, box=tuple(box))
            return _item(crop, s.rotation, s.category, True, index)
        crop, R_new, _, _ = apply_jitter(image, pascal3d_intrinsics(s.camera), s.rotation, box,
                                         (s.azimuth, s.elevation, s.theta), spec, self.size,
                                         cad=cad_model(s, self._cad), what=f"{s.category} {s.id}")
        return _item(crop, R_new, s.category, True, index)


class RenderedImages(Dataset):
    """Rendered samples (:class:`bindelta.data.rendered.RenderedSample`), read by offset.

    cache: keep each decoded image (uint8) in memory after its first read (each
    DataLoader worker process has its own cache). augment: an
    :class:`bindelta.data.augment.Augmentation` applied per (seed, epoch, index, draw)
    in training (None: the images as rendered).
    """

    def __init__(self, samples, size: int = 224, cache: bool = False, augment=None, seed: int = 0):
        self.samples, self.size, self.cache = list(samples), int(size), cache
        self.augment, self.seed = augment, int(seed)
        self._decoded: dict[int, torch.Tensor] = {}

    def __len__(self):
        return len(self.samples)

    def __getitem__(self, index: int) -> dict:
        return self.get(index, 0)

    def image(self, index: int) -> torch.Tensor:
        """(3, size, size) uint8 of sample ``index``."""
        if index in self._decoded:
            return self._decoded[index]
        image = Image.open(io.BytesIO(self.samples[index].read_image_bytes())).convert("RGB")
        if image.size != (self.size, self.size):
            image = image.resize((self.size, self.size), Image.BILINEAR)
        t = to_tensor(image)
        if self.cache:
            self._decoded[index] = t
        return t

    def get(self, index: int, epoch: int, draw: int = 0) -> dict:
        s = self.samples[index]
        image = self.image(index)
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, epoch, index, draw, 1])
            image = self.augment(Image.fromarray(image.numpy().transpose(1, 2, 0)), rng)
        return _item(image, s.rotation, s.category, False, index)


class TrainingSet(Dataset):
    """Real and rendered samples as one dataset indexed by a code that carries the epoch
    and the draw: ``code = (epoch * MAX_DRAWS + draw) * len + i``.

    DataLoader workers hold copies of the datasets, so the epoch and the draw travel
    inside the index (see CategoryBalancedBatchSampler's ``encode_epoch``): every worker
    draws each epoch's and each draw's own augmentation, even when it persists between
    epochs. Index i < len(real) is real sample i, otherwise rendered sample i - len(real).
    """

    def __init__(self, real: Pascal3DCrops, rendered: RenderedImages):
        self.real, self.rendered = real, rendered
        self.n = len(real) + len(rendered)

    def __len__(self):
        return self.n

    def __getitem__(self, code: int) -> dict:
        key, i = divmod(int(code), self.n)
        epoch, draw = divmod(key, MAX_DRAWS)
        if i < len(self.real):
            return self.real.get(i, epoch, draw)
        return self.rendered.get(i - len(self.real), epoch, draw)


class CategoryBalancedBatchSampler(Sampler):
    """Batches of indices into ``[real..., rendered...]`` with, for each category,
    ``real_per_category`` real and ``rendered_per_category`` rendered samples (the
    paper's 4 + 4 x 12 = 96).

    Within a (source, category) pool samples are drawn without replacement in a fresh
    order each pass, cycling when the pool runs out. A category with no real samples
    contributes rendered ones only.

    Epoch length: ``batches`` when given, else the authors': their loaders give one
    image of every category per item and hold ``max over categories`` items (a category
    with fewer images wraps around), 4 items a batch, and an epoch ends when the shorter
    of the real and rendered loaders does (``zip``). So the epoch is
    ``min over sources of ceil(max_c n_c * variants / per_category)`` batches, where the
    real source counts ``real_variants`` variants per object (the authors' offline set
    holds all 90 jitter variants of every object; ``dataGenerators.py`` ``ImagesAll``,
    ``learnGeodesicBDModel.py`` ``max_iterations``).

    With ``encode_epoch`` the indices are the codes of :class:`TrainingSet`: the epoch and
    how many times the sample was drawn before in the epoch ride along.
    """

    def __init__(self, real_categories, rendered_categories, real_per_category: int = 4,
                 rendered_per_category: int = 4, batches: int | None = None, seed: int = 0,
                 encode_epoch: bool = False, real_variants: int = 1):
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
            for pools, per, variants in ((self.real, self.rpc, real_variants), (self.rendered, self.spc, 1)):
                if pools and per:
                    lengths.append(math.ceil(max(len(p) for p in pools.values()) * variants / per))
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
        for _ in range(self.batches):
            batch = []
            for c in cats:
                for source, per in (("real", self.rpc), ("rendered", self.spc)):
                    if (source, c) in streams:
                        batch += [self._code(*next(streams[(source, c)])) for _ in range(per)]
            yield batch

    def _code(self, index: int, draw: int) -> int:
        if not self.encode_epoch:
            return int(index)
        return (self.epoch * MAX_DRAWS + min(draw, MAX_DRAWS - 1)) * self.total + int(index)

    @staticmethod
    def _cycle(rng, pool):
        """(index, draw): the pool in a fresh order each pass; draw = the pass number."""
        draw = 0
        while True:
            for i in rng.permutation(pool):
                yield int(i), draw
            draw += 1


def make_loader(dataset, batch_sampler, workers: int = 2, pin_memory: bool | None = None):
    """A DataLoader over ``batch_sampler`` with worker processes, pinned memory (on CUDA) and
    persistent workers."""
    from torch.utils.data import DataLoader

    pin = torch.cuda.is_available() if pin_memory is None else pin_memory
    return DataLoader(dataset, batch_sampler=batch_sampler, num_workers=workers, pin_memory=pin,
                      persistent_workers=workers > 0, prefetch_factor=4 if workers > 0 else None)
