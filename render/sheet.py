"""Labelled contact sheets: many small images on one canvas, each with a caption."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont


def contact_sheet(
    images: Sequence[np.ndarray],
    labels: Sequence[str] | None = None,
    columns: int = 8,
    pad: int = 4,
    label_height: int = 14,
    background: tuple[int, int, int] = (255, 255, 255),
) -> Image.Image:
    """Tile (H, W, 3) uint8 images into a grid, with an optional caption under each.

    Images may differ in size; each cell is as large as the largest image.
    """
    if len(images) == 0:
        raise ValueError("contact_sheet needs at least one image")
    labels = list(labels) if labels is not None else [""] * len(images)
    if len(labels) != len(images):
        raise ValueError(f"{len(images)} images but {len(labels)} labels")
    cell_h = max(im.shape[0] for im in images)
    cell_w = max(im.shape[1] for im in images)
    text_h = label_height if any(labels) else 0
    columns = max(1, min(columns, len(images)))
    rows = (len(images) + columns - 1) // columns
    sheet = Image.new(
        "RGB", (pad + columns * (cell_w + pad), pad + rows * (cell_h + text_h + pad)), background
    )
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default()
    for i, (im, label) in enumerate(zip(images, labels)):
        r, c = divmod(i, columns)
        x, y = pad + c * (cell_w + pad), pad + r * (cell_h + text_h + pad)
        sheet.paste(Image.fromarray(np.asarray(im, dtype=np.uint8)[..., :3]), (x, y))
        if label:
            draw.text((x + 1, y + cell_h + 1), label, fill=(0, 0, 0), font=font)
    return sheet
