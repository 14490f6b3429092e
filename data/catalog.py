"""Every split by one name: the Pascal3D+ splits as released and rendered data, as JSON rows.

What ``bindelta data summary`` and ``bindelta data list`` show: one row per object (id,
category, image, box, viewpoint, rotation), and per-category counts beside the release's
standard pascal-val counts.
"""
from __future__ import annotations

import logging

from bindelta import CATEGORIES
from bindelta.data.pascal3d import PASCAL_VAL_COUNTS, SPLITS, Pascal3DError, load_split

log = logging.getLogger(__name__)

SPLIT_NAMES = (*SPLITS, "rendered")


def load_samples(split: str, root, categories=None, keep_difficult: bool = False, strict: bool = False,
                 models: str | None = None) -> tuple[list[dict], list[str]]:
    """(rows, skipped lines) of ``split``: a Pascal3D+ split of the root, or ``rendered``
    (``root`` = bindelta render's output, ``models`` train / test / None). Each skip is also
    logged (a damaged shard as a warning; a Pascal3D+ object as ``skipped: ...``)."""
    if split == "rendered":
        from bindelta.data.rendered import RenderedDataError, load_rendered

        if root is None:
            raise RenderedDataError("--split rendered needs --root DATA (the folder bindelta render wrote)")
        skipped: list[str] = []
        return [s.to_json() for s in load_rendered(root, categories, models, strict=strict, skipped=skipped)], skipped
    if split not in SPLITS:
        raise Pascal3DError(f"unknown --split {split!r}; use one of {', '.join(SPLIT_NAMES)}")
    result = load_split(root, split, categories, keep_difficult=keep_difficult, strict=strict)
    for line in result.skipped:
        log.info("skipped: %s", line)
    return [s.to_json() for s in result.samples], result.skipped


def count_by_category(rows: list[dict], categories=None) -> dict:
    """{category: objects} over ``categories`` (default all 12), zeros included."""
    counts = {c: 0 for c in (categories or CATEGORIES)}
    for r in rows:
        counts[r["category"]] = counts.get(r["category"], 0) + 1
    return counts


def standard_counts(split: str, keep_difficult: bool) -> dict | None:
    """The release's standard object counts to print beside (pascal-val without difficult), else None."""
    return PASCAL_VAL_COUNTS if split == "pascal-val" and not keep_difficult else None
