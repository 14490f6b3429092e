"""Offline 3D pose jitter: write the variants of real objects to disk, as the authors did.

``write_jitter_variants`` renders each object's variants (the paper's 90, or N drawn
from the continuous range) as JPEG crops with labels into the shard format of
:mod:`bindelta.shards` (``OUT/{category}/shard-*.tar`` + ``manifest.json``, written by
its ShardWriter, which locks the folder), so that ``--split rendered --root OUT`` and
the rendered dataset read them. Labels hold the new angles and rotation, the source
object's id and the variant. Azimuth and elevation offsets use each object's CAD model
(:func:`bindelta.data.pascal3d.cad_model`), as in training.
"""
from __future__ import annotations

import io
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np
from PIL import Image

from bindelta import package_versions
from bindelta import shards as sh
from bindelta.data.jitter import apply_jitter, paper_grid, pascal3d_box_edges, pascal3d_intrinsics, sample_jitter
from bindelta.data.pascal3d import cad_model
from bindelta.geometry import so3_log

SOURCE_MODEL = "pascal3d"


def write_jitter_variants(samples, out, variants: str | int = "paper", size: int = 224, seed: int = 0,
                          shard_size: int = 1000, progress_bar: bool = True) -> dict:
    """Write every sample's variants; returns {category: number written}. A category folder
    written before by this function is replaced (its shards rewritten from the first).
    progress_bar: a tqdm bar of the objects done on stderr."""
    from tqdm import tqdm

    out = Path(out)
    by_cat: dict[str, list] = {}
    for s in samples:
        by_cat.setdefault(s.category, []).append(s)
    written = {}
    cad_cache: dict = {}
    with tqdm(total=len(samples), unit="obj", file=sys.stderr, disable=not progress_bar) as bar:
        for cat, items in by_cat.items():
            written[cat] = _write_category(out / cat, cat, items, variants, size, seed, shard_size, cad_cache, bar)
    return written


def _write_category(folder: Path, cat: str, items, variants, size: int, seed: int, shard_size: int, cad_cache,
                    bar) -> int:
    """One category's variants into ``folder`` (replaced); returns how many were written."""
    manifest = sh.Manifest(category=cat, versions=package_versions(),
                           generation={"format_version": sh.FORMAT_VERSION, "image_format": "jpg",
                                       "kind": "pascal3d-jitter", "variants": variants, "seed": seed,
                                       "size": size, "shard_size": shard_size},
                           models={SOURCE_MODEL: sh.ModelEntry(split="train", path=None, to_object=None)})
    index = 0
    with sh.ShardWriter(folder, manifest, "bindelta data jitter") as writer:
        for old in folder.glob("shard-*.tar"):
            old.unlink()  # a fresh set: no shard of an earlier, larger run stays behind
        for j, s in enumerate(items):
            with Image.open(s.image) as im:
                image = im.convert("RGB")
            specs = paper_grid() if variants == "paper" else [
                sample_jitter(np.random.default_rng([seed, j, v]), "continuous") for v in range(int(variants))]
            K, box = pascal3d_intrinsics(s.camera), pascal3d_box_edges(s.bbox)
            cad = cad_model(s, cad_cache)
            for v, spec in enumerate(specs):
                crop, R_new, (a, e, t), new_box = apply_jitter(image, K, s.rotation, box,
                                                              (s.azimuth, s.elevation, s.theta), spec, size,
                                                              cad=cad, what=f"{cat} {s.id}")
                key = sh.sample_key(cat, index)
                label = sh.Label(key=key, category=cat, model_id=SOURCE_MODEL, source=s.id, variant=v,
                                 jitter=asdict(spec), azimuth=a, elevation=e, theta=t, distance=s.distance,
                                 rotation=np.round(R_new, 8).tolist(),
                                 axis_angle=np.round(so3_log(R_new), 8).tolist(),
                                 crop=np.round(new_box, 3).tolist(), size=[size, size])
                buf = io.BytesIO()
                crop.save(buf, format="JPEG", quality=90)
                writer.write(key, {"jpg": buf.getvalue(), "json": label.encode()})
                index += 1
            bar.update(1)
    return index
