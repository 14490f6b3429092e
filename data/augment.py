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

    def to_dict(self) -> dict:
        return asdict(self)

    def __call__(self, image: Image.Image, rng: np.random.Generator) -> Image.Image:
        """The augmented image (RGB, the same size)."""
        image = self.box_jitter(image, rng)
        for enhance in (ImageEnhance.Brightness, ImageEnhance.Contrast, ImageEnhance.Color):
            image = enhance(image).enhance(float(rng.uniform(1 - self.colour, 1 + self.colour)))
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
