"""Fitting Render for CNN's viewpoint and truncation KDEs to a Pascal3D+ root.

Viewpoints: (azimuth, elevation, theta, distance) of the category's PASCAL VOC 2012
*train* objects with a fine viewpoint (distance != 0), as Render for CNN did. The
outliers' elevation and theta means are taken over every category found in the root.

Truncation: how each such object's ground-truth box deviates from the box of its CAD
model (``CAD/{cls}.mat``, ``cad_index``) projected with its annotated camera
(``geometry.project``): (left, right, top, bottom) as fractions of the projected
box's width and height, positive where the real box is larger. Without the CAD file
the built-in truncation prior is kept (and the job says so).
"""
from __future__ import annotations

import functools
import sys
from pathlib import Path

import numpy as np

from bindelta import CATEGORIES
from bindelta.geometry import project
from bindelta.render.recipe import TruncationKDE, ViewpointKDE


class Pascal3DFitError(RuntimeError):
    """No usable annotations to fit (one line)."""


def _objects(root: Path, category: str):
    """(object, annotation path) of the category's VOC train objects with a fine viewpoint."""
    from bindelta.data.pascal3d import Pascal3DError, annotation_path, image_ids, read_annotation

    out, skipped = [], 0
    for image_id in image_ids(root, category, "pascal", "train"):
        path = annotation_path(root, category, "pascal", image_id)
        try:
            rec = read_annotation(path)
        except Pascal3DError as exc:
            print(f"warning: {exc}; skipped", file=sys.stderr)
            skipped += 1
            continue
        out += [(o, path) for o in rec.objects if o.cls == category and o.fine_viewpoint]
    return out


@functools.lru_cache(maxsize=8)
def _all_class_means(root: str) -> tuple[float, float]:
    """Mean elevation and theta over every category's VOC train objects in the root."""
    from bindelta.data.pascal3d import Pascal3DError

    e, t = [], []
    for c in CATEGORIES:
        try:
            objs = _objects(Path(root), c)
        except Pascal3DError:
            continue
        e += [o.viewpoint["elevation"] for o, _ in objs]
        t += [o.viewpoint["theta"] for o, _ in objs]
    return (float(np.mean(e)), float(np.mean(t))) if e else (0.0, 0.0)


def fit_kdes(root: str | Path, category: str) -> tuple[ViewpointKDE, TruncationKDE | None]:
    """The category's viewpoint KDE and (when CAD/{cls}.mat is there) truncation KDE."""
    from bindelta.assets.loaders import AssetError, read_pascal3d_mat
    from bindelta.data.pascal3d import Pascal3DError

    root = Path(root)
    try:
        objs = _objects(root, category)
    except Pascal3DError as exc:
        raise Pascal3DFitError(str(exc)) from None
    if len(objs) < 2:
        raise Pascal3DFitError(f"{root}: fewer than 2 {category} VOC train objects with a fine viewpoint to fit a KDE")
    vp = np.array([[o.viewpoint[k] for k in ("azimuth", "elevation", "theta", "distance")] for o, _ in objs])
    elev_all, theta_all = _all_class_means(str(root))
    vkde = ViewpointKDE.fit(vp, elev_mean_all=elev_all, theta_mean_all=theta_all)
    cad_file = root / "CAD" / f"{category}.mat"
    if not cad_file.is_file():
        print(f"warning: {cad_file} not found: truncation uses the built-in prior", file=sys.stderr)
        return vkde, None
    try:
        cads = read_pascal3d_mat(cad_file)
    except AssetError as exc:
        print(f"warning: {exc}: truncation uses the built-in prior", file=sys.stderr)
        return vkde, None
    offsets = []
    for o, _ in objs:
        if o.cad_index is None or not 1 <= o.cad_index <= len(cads):
            continue
        v = o.viewpoint
        uv = project(cads[o.cad_index - 1][0], v["azimuth"], v["elevation"], v["theta"], v["distance"], v["focal"],
                     np.array([v["px"], v["py"]]), v.get("viewport", 3000.0))
        (x1, y1), (x2, y2) = uv.min(0), uv.max(0)
        w, h = x2 - x1, y2 - y1
        if w <= 1 or h <= 1:
            continue
        g = o.bbox
        offsets.append([(x1 - g[0]) / w, (g[2] - x2) / w, (y1 - g[1]) / h, (g[3] - y2) / h])
    if len(offsets) < 2:
        print(f"warning: too few {category} objects with a CAD model to fit truncation: built-in prior", file=sys.stderr)
        return vkde, None
    return vkde, TruncationKDE.fit(np.asarray(offsets))
