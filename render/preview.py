"""Contact sheets of CAD models: the library sheet and a check of any model's frame."""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Sequence

import numpy as np

from bindelta.errors import BindeltaError

log = logging.getLogger(__name__)


class PreviewError(BindeltaError):
    """A sheet or preview cannot be drawn as asked (one line)."""


#: named views for sheets: (azimuth, elevation, theta) in degrees
VIEWS = {
    "default": (30.0, 15.0, 0.0),
    "front": (0.0, 10.0, 0.0),
    "side": (90.0, 10.0, 0.0),
    "back": (180.0, 10.0, 0.0),
    "above": (30.0, 65.0, 0.0),
}

SHEET_DISTANCE = 1.6  # unit-diagonal models fit a 40-degree field of view from here
SHEET_YFOV_DEG = 40.0


def parse_views(spec: str) -> list[tuple[float, float, float]]:
    """'front,side' or '30:15' or '30:15:5' (azimuth:elevation[:theta]) -> list of views."""
    views = []
    for token in spec.split(","):
        token = token.strip()
        if token in VIEWS:
            views.append(VIEWS[token])
            continue
        try:
            nums = [float(x) for x in token.split(":")]
        except ValueError:
            nums = []
        if len(nums) not in (2, 3):
            raise PreviewError(f"bad view {token!r}: use {', '.join(VIEWS)} or AZIMUTH:ELEVATION[:THETA]")
        views.append((nums[0], nums[1], nums[2] if len(nums) == 3 else 0.0))
    return views


def render_models(loaded_models: Sequence, views, size: int = 112, background=(236, 236, 236),
                  backend: str | None = None) -> list[np.ndarray]:
    """Render every model (LoadedModel) at every view: a flat list, model-major, (size, size, 3) uint8."""
    from bindelta.assets.library import in_library
    from bindelta.render.offscreen import OffscreenRenderer
    from bindelta.render.scene import display_scene

    bg = np.asarray(background, dtype=np.float32)
    images = []
    with OffscreenRenderer(size, size, backend=backend) as renderer:
        for lm in loaded_models:
            scene = display_scene(lm.scene, backend=backend, double_sided=not in_library(lm.path))
            for a, e, t in views:
                v = renderer.render(scene, a, e, t, SHEET_DISTANCE, SHEET_YFOV_DEG)
                m = v.mask[..., None]
                images.append(np.where(m, v.color, bg).astype(np.uint8))
    return images


def models_sheet(loaded_models: Sequence, labels: Sequence[str], out: str | Path, views=None,
                 size: int = 112, columns: int | None = None, backend: str | None = None) -> Path:
    """Save a labelled sheet of ``loaded_models`` at ``views`` (default: azimuth 30, elevation 15)."""
    from bindelta.render.sheet import contact_sheet

    views = list(views) if views else [VIEWS["default"]]
    images = render_models(loaded_models, views, size=size, backend=backend)
    if len(views) == 1:
        tile_labels = list(labels)
    else:
        # the model's name under its first view, the angles under every view
        tile_labels = [f"{lab}" if i == 0 else f"a{a:g} e{e:g}" + (f" t{t:g}" if t else "")
                       for lab in labels for i, (a, e, t) in enumerate(views)]
    if columns is None:
        columns = 10 if len(views) == 1 else len(views) * max(1, 8 // len(views))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    contact_sheet(images, tile_labels, columns=columns).save(out)
    return out


def dataset_preview(folder: str | Path, out: str | Path, n: int = 64, columns: int = 8) -> Path:
    """A labelled contact sheet of the first ``n`` samples of a rendered category folder."""
    import io

    from PIL import Image

    from bindelta.render.sheet import contact_sheet
    from bindelta.shards import Label, iter_samples, read_manifest, read_member

    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is None:
        raise PreviewError(f"{folder}: no manifest.json (not a rendered category folder)")
    images, labels = [], []
    for shard, _, label in iter_samples(folder, manifest):
        if len(images) >= n:
            break
        if not isinstance(label, Label):
            raise PreviewError(str(label))
        data = read_member(folder, shard, f"{label.key}.{manifest.image_format}")
        images.append(np.asarray(Image.open(io.BytesIO(data)).convert("RGB")))
        labels.append(f"{label.model_id} a{label.azimuth:.0f} e{label.elevation:.0f} t{label.theta:.0f}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    contact_sheet(images, labels, columns=columns).save(out)
    return out


def sheet(out: str | Path, models: str | Path | None = None, frame: str | None = None, library=None,
          category: str | None = None, per_category: int | None = None, views: str = "default", size: int = 112,
          backend: str | None = None) -> tuple[Path, int, int]:
    """The contact sheet of ``bindelta assets sheet``: every file under ``models`` (read in
    ``frame``; unusable ones skipped with a warning each), or the library's models (of a
    category, the first ``per_category`` of each). Returns (path, models drawn, views)."""
    from bindelta.assets.library import ensure_library, library_models
    from bindelta.assets.loaders import AssetError, list_models, load_model

    view_list = parse_views(views)
    if models is not None:
        loaded = []
        for ref in list_models(models):
            try:
                loaded.append(load_model(ref, frame=frame))
            except AssetError as exc:
                log.warning("skipped: %s", exc)
        for lm in loaded:
            for w in lm.warnings:
                log.warning("%s", w)
        labels = [Path(lm.path).stem if "#" not in lm.path else Path(lm.path).name for lm in loaded]
    else:
        entries = library_models(ensure_library(library), category=category, variants=per_category)
        loaded = [load_model(e.path, frame="pascal3d") for e in entries]
        from bindelta.assets.categories import kind_of

        # each model's kind under it (assets.categories.KINDS), so a sheet shows the spread
        labels = [f"{e.id} {kind_of(e.params)}{' (test)' if e.split == 'test' else ''}".replace("  ", " ")
                  for e in entries]
    if not loaded:
        raise PreviewError("no usable models to draw")
    return models_sheet(loaded, labels, out, views=view_list, size=size, backend=backend), len(loaded), len(view_list)
