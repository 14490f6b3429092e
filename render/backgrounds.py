"""Backgrounds behind the rendered object: photo windows, uniform grey, procedural clutter.

Render for CNN composites its renders on random windows of SUN2012 photos (80%) or a
uniform grey (20%). ``PhotoBackgrounds`` reads a SUN397-style folder (any tree of
.jpg/.jpeg/.png files); an unreadable photo is skipped with one warning naming it and
the next one is used. Without photos, ``procedural_background`` paints clutter
(smooth colour fields, soft blobs, stripes and rectangles) so that the default works
offline; it is a documented departure from Render for CNN, for users without SUN.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from PIL import Image

from bindelta.errors import BindeltaError

log = logging.getLogger(__name__)

PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png")


class BackgroundError(BindeltaError):
    """The background folder cannot be used (one line: what and what to do)."""


def list_photos(folder: str | Path) -> list[Path]:
    """All photo files under ``folder``, sorted (so choices are reproducible)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise BackgroundError(f"--backgrounds {folder}: no such folder")
    photos = sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in PHOTO_SUFFIXES)
    if not photos:
        raise BackgroundError(f"--backgrounds {folder}: no .jpg/.jpeg/.png photos found")
    return photos


class PhotoBackgrounds:
    """Random windows of photos, resized to the output size.

    ``window(choice, window, size)``: photo number floor(choice * n); a window of
    50-100% of the photo's shorter side (``window[0]``) with the output's aspect
    ratio at a position given by ``window[1:]``, resized to ``size``.
    """

    def __init__(self, photos: list[Path]):
        self.photos = list(photos)
        self.bad: set[int] = set()
        self._cache: dict[int, np.ndarray] = {}

    def _load(self, k: int) -> np.ndarray | None:
        if k in self._cache:
            return self._cache[k]
        try:
            with Image.open(self.photos[k]) as im:
                arr = np.asarray(im.convert("RGB"))
        except Exception as exc:  # noqa: BLE001 - PIL raises many kinds for bad files
            self.bad.add(k)
            log.warning("background %s is unreadable (%s); skipped", self.photos[k], type(exc).__name__)
            return None
        if len(self._cache) > 64:  # photos can be many: keep a bounded cache
            self._cache.pop(next(iter(self._cache)))
        self._cache[k] = arr
        return arr

    def _pick(self, choice: float) -> tuple[int, np.ndarray]:
        """(index, pixels) of photo number floor(choice * n), or of the next readable one."""
        n = len(self.photos)
        k = int(choice * n) % n
        for step in range(n):
            j = (k + step) % n
            if j in self.bad:
                continue
            img = self._load(j)
            if img is not None:
                return j, img
        raise BackgroundError("every background photo is unreadable")

    def window(self, choice: float, window: tuple[float, float, float], size: tuple[int, int]) -> tuple[Image.Image, dict]:
        """The background (an RGB PIL image of ``size`` = (width, height); ``np.asarray`` of it is
        (height, width, 3) uint8) for an output of that size, and its description."""
        j, img = self._pick(choice)
        x0, y0, x1, y1 = window_box(img.shape[1], img.shape[0], size, window)
        crop = Image.fromarray(img[y0:y1, x0:x1]).resize(size, Image.BILINEAR)
        return crop, {"kind": "photo", "file": str(self.photos[j]), "window": [x0, y0, x1, y1]}


def window_box(w: int, h: int, size: tuple[int, int], window: tuple[float, float, float]) -> tuple[int, int, int, int]:
    """The integer window [x0, y0, x1, y1) of a w x h image that ``window`` = (scale, x, y) in
    [0, 1)^3 picks: 50-100% of the shorter side (scale), with the aspect ratio of ``size`` =
    (width, height), at position (x, y) of the room left."""
    out_w, out_h = size
    aspect = out_w / out_h
    scale = 0.5 + 0.5 * window[0]
    win_h = max(1, int(round(min(h, w / aspect) * scale)))
    win_w = max(1, int(round(win_h * aspect)))
    win_w, win_h = min(win_w, w), min(win_h, h)
    x0 = int(round((w - win_w) * window[1]))
    y0 = int(round((h - win_h) * window[2]))
    return x0, y0, x0 + win_w, y0 + win_h


def grey_background(level: float, size: tuple[int, int]) -> tuple[Image.Image, dict]:
    """A uniform grey RGB PIL image of ``size`` = (width, height) at ``level`` (0-255), and its description."""
    v = int(np.clip(round(level), 0, 255))
    return Image.new("RGB", tuple(size), (v, v, v)), {"kind": "grey", "level": v}


def procedural_background(seed: int, category_index: int, pattern: int, size: tuple[int, int]) -> np.ndarray:
    """Clutter from its own generator (seed, category, pattern): a smooth colour field,
    soft blobs, a few rectangles and stripes. (H, W, 3) uint8."""
    rng = np.random.default_rng([int(seed), int(category_index), int(pattern), 7])
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    xx /= max(w - 1, 1)
    yy /= max(h - 1, 1)
    c0, c1 = rng.uniform(0, 255, 3), rng.uniform(0, 255, 3)
    ang = rng.uniform(0, 2 * np.pi)
    tcoord = np.clip((np.cos(ang) * (xx - 0.5) + np.sin(ang) * (yy - 0.5)) + 0.5, 0, 1)[..., None]
    img = c0 * (1 - tcoord) + c1 * tcoord
    for _ in range(int(rng.integers(3, 9))):  # soft blobs
        cx, cy, r = rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0.05, 0.35)
        a = np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * r * r))[..., None] * rng.uniform(0.4, 0.9)
        img = img * (1 - a) + rng.uniform(0, 255, 3) * a
    for _ in range(int(rng.integers(1, 6))):  # hard-edged rectangles (furniture, windows)
        x0, y0 = rng.uniform(0, 1, 2)
        x1, y1 = x0 + rng.uniform(0.05, 0.5), y0 + rng.uniform(0.05, 0.5)
        m = ((xx >= x0) & (xx <= x1) & (yy >= y0) & (yy <= y1))[..., None]
        img = np.where(m, img * 0.3 + rng.uniform(0, 255, 3) * 0.7, img)
    if rng.uniform() < 0.5:  # stripes
        freq, phase, ang2 = rng.uniform(4, 30), rng.uniform(0, 2 * np.pi), rng.uniform(0, np.pi)
        s = (np.sin(2 * np.pi * freq * (np.cos(ang2) * xx + np.sin(ang2) * yy) + phase) > 0)[..., None]
        img = np.where(s, img * rng.uniform(0.6, 0.9), img)
    img += rng.normal(0, rng.uniform(2, 10), img.shape)  # sensor-like noise
    return np.clip(img, 0, 255).astype(np.uint8)


class ProceduralBackgrounds(PhotoBackgrounds):
    """A bank of ``patterns`` procedural clutter images (made on first use), used like photos:
    random windows of a random pattern.

    Each pattern is painted at 1/4 of ``side`` (``procedural_background``) and stands for a
    ``side`` x ``side`` image: a window is chosen in ``side`` pixels (``window_box``, as for a
    photo, and so named in the label) and resampled once, bilinearly, straight from the
    small pattern to the output size (an enlargement of 2-4x). Until issue 28 the pattern
    was first enlarged to ``side`` and the window then shrunk from it: two resamplings of
    the same smooth field (0.5 grey levels apart on average) at twice the cost."""

    def __init__(self, seed: int, category_index: int, side: int, patterns: int = 32):
        super().__init__([Path(f"procedural-{k:02d}") for k in range(patterns)])
        self.seed, self.category_index, self.side = int(seed), int(category_index), int(side)
        self.small = max(16, self.side // 4)

    def _load(self, k: int) -> Image.Image:
        if k not in self._cache:
            img = procedural_background(self.seed, self.category_index, k, (self.small, self.small))
            self._cache[k] = Image.fromarray(img)
        return self._cache[k]

    def window(self, choice, window, size):
        j, pattern = self._pick(choice)
        x0, y0, x1, y1 = window_box(self.side, self.side, size, window)
        f = self.small / self.side  # side pixels -> pattern pixels (edges: 0 -> 0, side -> small)
        image = pattern.resize(size, Image.BILINEAR, box=(x0 * f, y0 * f, x1 * f, y1 * f))
        return image, {"kind": "procedural", "pattern": str(self.photos[j]), "window": [x0, y0, x1, y1]}
