"""Procedural textures for ``--materials textured`` (domain randomisation, issue 16).

Real CAD models are textured (wood grain, fabric, painted metal); the bundled library's
parts are one flat colour each. With ``--materials textured`` every part first gets its
``--materials random`` colour and then, with probability :data:`TEXTURE_PROBABILITY`, one
of these textures instead:

* ``noise``: fractal value noise between two colours (fabric, stone, worn paint);
* ``stripes``: warped sinusoidal stripes between two colours (wood grain, brushed metal);
* ``checker``: a checkerboard of two colours at a random scale (tiles, patterned cloth);
* ``photo``: a window of one of the ``--backgrounds`` photos (only when they are given).

Textures are mapped by box projection (:func:`box_uv`): a vertex's UV is its position on
the two axes across its normal's dominant axis times :data:`UV_REPEATS`, so the library's
meshes, which carry no UVs, need none; the feature size varies through the textures
themselves (stripe frequency, checker cells, noise octaves). Everything is drawn from the sample's
``material_seed`` on a stream of its own (the colours of ``--materials random`` do not
move) and is therefore deterministic per (seed, category, index).

Shapes: textures are (TEXTURE_SIDE, TEXTURE_SIDE, 3) uint8 RGB, repeated across the UV plane.
"""
from __future__ import annotations

import numpy as np

TEXTURE_SIDE = 64
TEXTURE_PROBABILITY = 0.5
UV_REPEATS = 2.0  # texture tiles per model unit (models fit a unit box diagonal)
KINDS = ("noise", "stripes", "checker", "photo")


def box_uv(positions: np.ndarray, normals: np.ndarray | None) -> np.ndarray:
    """(V, 2) float32 UVs of vertices ``positions`` (V, 3) with ``normals`` (V, 3): the two
    coordinates across each normal's dominant axis, in tiles (UV_REPEATS per model unit)."""
    p = np.asarray(positions, dtype=np.float64) * UV_REPEATS
    if normals is None or len(normals) != len(p):
        return p[:, :2].astype(np.float32)
    axis = np.argmax(np.abs(np.asarray(normals, dtype=np.float64)), axis=1)
    # across x: (y, z); across y: (x, z); across z: (x, y)
    first = np.where(axis == 0, p[:, 1], p[:, 0])
    second = np.where(axis == 2, p[:, 1], p[:, 2])
    return np.stack([first, second], 1).astype(np.float32)


def _two_colours(rng: np.random.Generator, base) -> tuple[np.ndarray, np.ndarray]:
    """The part's colour and a second one near it (darker or lighter, sometimes another hue)."""
    a = np.asarray(base[:3], dtype=np.float64)
    b = np.clip(a * rng.uniform(0.35, 1.6), 0.0, 1.0) if rng.uniform() < 0.7 else rng.uniform(0.0, 1.0, 3)
    return a, b


def _noise(rng: np.random.Generator, side: int) -> np.ndarray:
    """Fractal value noise in [0, 1], (side, side): octaves of bilinear-upsampled random grids."""
    out = np.zeros((side, side))
    weight, total = 1.0, 0.0
    cells = int(rng.integers(2, 5))
    while cells <= side:
        grid = rng.uniform(size=(cells + 1, cells + 1))
        x = np.linspace(0, cells, side, endpoint=False)
        i, f = x.astype(int), x - x.astype(int)
        g = grid[i][:, i] * (1 - f)[None, :] + grid[i][:, i + 1] * f[None, :]
        h = grid[i + 1][:, i] * (1 - f)[None, :] + grid[i + 1][:, i + 1] * f[None, :]
        out += weight * (g * (1 - f)[:, None] + h * f[:, None])
        total += weight
        weight *= 0.55
        cells *= 2
    out /= total
    return (out - out.min()) / max(out.max() - out.min(), 1e-9)


def make_texture(rng: np.random.Generator, kind: str, base, photos=None) -> np.ndarray:
    """One (TEXTURE_SIDE, TEXTURE_SIDE, 3) uint8 texture of ``kind`` around colour ``base`` (RGB in [0, 1])."""
    n = TEXTURE_SIDE
    if kind == "photo":
        if photos is None:
            raise ValueError("a photo texture needs --backgrounds photos")
        image, _ = photos.window(float(rng.uniform()), tuple(float(u) for u in rng.uniform(size=3)), (n, n))
        return np.asarray(image, dtype=np.uint8)
    a, b = _two_colours(rng, base)
    yy, xx = np.mgrid[0:n, 0:n] / n
    if kind == "noise":
        t = _noise(rng, n)
    elif kind == "stripes":
        phi = rng.uniform(0, np.pi)
        freq = int(rng.integers(2, 12))  # whole periods per tile: the texture repeats without a seam
        u = xx * np.cos(phi) + yy * np.sin(phi)
        warp = rng.uniform(0.0, 0.25) * _noise(rng, n)
        t = 0.5 + 0.5 * np.sin(2 * np.pi * (freq * u + warp))
    elif kind == "checker":
        cells = int(rng.integers(2, 9))
        t = ((np.floor(xx * cells) + np.floor(yy * cells)) % 2).astype(float)
    else:
        raise ValueError(f"unknown texture kind {kind!r}; one of {', '.join(KINDS)}")
    rgb = a[None, None, :] * (1 - t[..., None]) + b[None, None, :] * t[..., None]
    return np.clip(np.round(rgb * 255), 0, 255).astype(np.uint8)


def random_textures(seed: int, n_parts: int, have_photos: bool, keep=None) -> list[dict | None]:
    """The plan for ``n_parts`` parts: per part None (its flat colour) or {"kind", "seed"}
    (make the texture with ``make_texture(np.random.default_rng(seed), kind, colour, photos)``).
    Parts whose ``keep`` is true (recipe.MARKER_FINISHES) get none; the draws are the same."""
    rng = np.random.default_rng([int(seed), 1])  # a stream of its own: random_colours' draws do not move
    kinds = KINDS if have_photos else KINDS[:-1]
    keep = list(keep) if keep is not None else [False] * n_parts
    out = []
    for kept in keep:
        textured, kind, part_seed = rng.uniform(), int(rng.integers(len(kinds))), int(rng.integers(2 ** 31))
        out.append({"kind": kinds[kind], "seed": part_seed} if textured < TEXTURE_PROBABILITY and not kept else None)
    return out
