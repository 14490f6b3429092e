"""Training-side augmentation of rendered images: what a photo does that a render does not.

Renders are sharp, noise-free, saved once as JPEG at one quality, and (with Render for
CNN's truncation crops) often cut off; test crops of real photos (Pascal3D+ boxes) are
whole objects in ground-truth boxes, blurred, noisy, compressed and colour-shifted by a
camera. :class:`Augmentation` draws, per sample and draw, from (probabilities and ranges
are the fields):

* box jitter: the crop window moved by up to ``shift`` of its side and scaled by
  1 +- ``scale`` (a window larger than the image is filled by the image's edge colours),
  so that the network sees loose and tight boxes of whole objects, not one exact framing;
* colour: brightness, contrast and saturation factors in 1 +- ``colour``;
* erasing (off unless ``erase_p`` > 0; ``train --erase P``): with probability ``erase_p``, one
  rectangle of U(``erase_area``) of the image's area and aspect ratio (width / height)
  log-uniform in ``erase_ratio`` is filled with uniform random grey levels, each pixel and
  channel its own: Zhong et al.'s Random Erasing (AAAI 2020, arXiv 1708.04896; their best
  filling, "random"; the area and ratio ranges are torchvision's RandomErasing defaults), so
  that no one part of an object decides its pose: where a real model's end lacks the cue the
  library's ends carry (a lamp, a deck outline), the rest must still read it. Drawn before the
  blur, noise and JPEG, as an occluder in a photo is;
* blur: a Gaussian of sigma U(0.2, ``blur_sigma``) pixels, with probability ``blur_p``;
* noise: Gaussian noise of sigma U(0, ``noise_sigma``) grey levels, probability ``noise_p``;
* JPEG: re-encoded at quality U(``jpeg_quality``), probability ``jpeg_p``.

The label is kept: a shift of a few percent of the box and a zoom change the pose by a
fraction of a degree, the approximation Render for CNN's truncation crops make too.
Deterministic in (seed, epoch, index, draw), like every augmentation of the datasets.
"""
from __future__ import annotations

import io
from dataclasses import asdict, dataclass

import numpy as np
from PIL import Image, ImageEnhance, ImageFilter


@dataclass(frozen=True)
class Augmentation:
    shift: float = 0.06
    scale: float = 0.10
    colour: float = 0.3
    blur_p: float = 0.3
    blur_sigma: float = 1.0
    noise_p: float = 0.3
    noise_sigma: float = 8.0
    jpeg_p: float = 0.3
    jpeg_quality: tuple[int, int] = (30, 90)
    erase_p: float = 0.0
    erase_area: tuple[float, float] = (0.02, 0.33)
    erase_ratio: tuple[float, float] = (0.3, 3.3)

    def to_dict(self) -> dict:
        return asdict(self)

    def __call__(self, image: Image.Image, rng: np.random.Generator) -> Image.Image:
        """The augmented image (RGB, the same size)."""
        image = self.box_jitter(image, rng)
        for enhance in (ImageEnhance.Brightness, ImageEnhance.Contrast, ImageEnhance.Color):
            image = enhance(image).enhance(float(rng.uniform(1 - self.colour, 1 + self.colour)))
        if self.erase_p > 0 and rng.uniform() < self.erase_p:  # no draw when off: the draws after it stay as they were
            image = self.erase(image, rng)
        if rng.uniform() < self.blur_p:
            image = image.filter(ImageFilter.GaussianBlur(float(rng.uniform(0.2, self.blur_sigma))))
        if rng.uniform() < self.noise_p:
            a = np.asarray(image, dtype=np.float32)
            a = a + rng.normal(0.0, rng.uniform(0.0, self.noise_sigma), a.shape)
            image = Image.fromarray(np.clip(a, 0, 255).astype(np.uint8))
        if rng.uniform() < self.jpeg_p:
            buf = io.BytesIO()
            image.save(buf, format="JPEG", quality=int(rng.integers(*self.jpeg_quality)))
            image = Image.open(io.BytesIO(buf.getvalue())).convert("RGB")
        return image

    def erase(self, image: Image.Image, rng: np.random.Generator) -> Image.Image:
        """``image`` with one random rectangle of random grey levels (the module docstring);
        a rectangle that does not fit is drawn again, up to 10 times (as torchvision's RandomErasing), then none.
        Not torchvision's transform itself: it draws from torch's global generator, and every draw
        here comes from ``rng`` (deterministic in (seed, epoch, index, draw))."""
        a = np.array(image)
        h, w = a.shape[:2]
        for _ in range(10):
            area = float(rng.uniform(*self.erase_area)) * h * w
            ratio = float(np.exp(rng.uniform(np.log(self.erase_ratio[0]), np.log(self.erase_ratio[1]))))
            eh, ew = int(round(np.sqrt(area / ratio))), int(round(np.sqrt(area * ratio)))
            if 0 < eh < h and 0 < ew < w:
                y, x = int(rng.integers(0, h - eh + 1)), int(rng.integers(0, w - ew + 1))
                a[y:y + eh, x:x + ew] = rng.integers(0, 256, (eh, ew, a.shape[2]), dtype=np.uint8)
                return Image.fromarray(a)
        return image

    def box_jitter(self, image: Image.Image, rng: np.random.Generator) -> Image.Image:
        w, h = image.size
        s = float(rng.uniform(1 - self.scale, 1 + self.scale))
        cx = w / 2 + float(rng.uniform(-self.shift, self.shift)) * w
        cy = h / 2 + float(rng.uniform(-self.shift, self.shift)) * h
        box = (cx - s * w / 2, cy - s * h / 2, cx + s * w / 2, cy + s * h / 2)
        pad = int(np.ceil(max(0.0, -box[0], -box[1], box[2] - w, box[3] - h))) + 1
        if pad:
            a = np.pad(np.asarray(image), ((pad, pad), (pad, pad), (0, 0)), mode="edge")
            image = Image.fromarray(a)
            box = tuple(v + pad for v in box)
        return image.resize((w, h), Image.BILINEAR, box=box)
