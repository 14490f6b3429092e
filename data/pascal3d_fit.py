"""Fitting Render for CNN's viewpoint and truncation KDEs to a Pascal3D+ root.

Viewpoints: (azimuth, elevation, theta, distance) of the category's PASCAL VOC 2012
*train* objects with a fine viewpoint (distance != 0), as Render for CNN did. The
outliers' elevation and theta means are taken over every category found in the root.

Truncation: how each such object's ground-truth box deviates from the box of its CAD
model (``CAD/{cls}.mat``, ``cad_index``) projected with its annotated camera
(``geometry.project``): (left, right, top, bottom) as fractions of the projected
box's width and height, positive where the real box is larger. Without the CAD file
the built-in truncation prior is kept (and the job says so).

Both are product-Gaussian KDEs with Render for CNN's bandwidth 1.06 std n^(-1/5) per
dimension. :func:`write_kde_files` hands them to the render stage as files,
``FOLDER/{category}.json`` = ``{"viewpoint": {data, bandwidth, elev_mean_all,
theta_mean_all}, "truncation": {data, bandwidth} or null, "source": ...}``, which
``bindelta render --kde FOLDER`` (``render.recipe.ViewpointKDE.from_json``) reads: the
stages share files, not code.
"""
from __future__ import annotations

import functools
import sys
from pathlib import Path

import numpy as np

from bindelta import CATEGORIES
from bindelta.errors import BindeltaError
from bindelta.geometry import project


class Pascal3DFitError(BindeltaError):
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


def kde(samples: np.ndarray, **extra) -> dict:
    """{data, bandwidth, **extra} of a KDE over ``samples`` (n, d): bandwidth 1.06 std n^(-1/5)."""
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim != 2 or len(x) < 2:
        raise Pascal3DFitError("a KDE needs at least two samples")
    bw = np.maximum(1.06 * x.std(0) * len(x) ** (-0.2), 1e-6)
    return {"data": x.tolist(), "bandwidth": bw.tolist(), **extra}


def fit_kdes(root: str | Path, category: str) -> tuple[dict, dict | None]:
    """The category's viewpoint KDE and (when CAD/{cls}.mat is there) truncation KDE, as
    the JSON dicts of the KDE file."""
    from bindelta.assets.loaders import AssetError, read_pascal3d_mat
    from bindelta.data.pascal3d import Pascal3DError

    root = Path(root)
    try:
        objs = _objects(root, category)
    except Pascal3DError as exc:
        raise Pascal3DFitError(str(exc)) from exc
    if len(objs) < 2:
        raise Pascal3DFitError(f"{root}: fewer than 2 {category} VOC train objects with a fine viewpoint to fit a KDE")
    vp = np.array([[o.viewpoint[k] for k in ("azimuth", "elevation", "theta", "distance")] for o, _ in objs])
    elev_all, theta_all = _all_class_means(str(root))
    vkde = kde(vp, elev_mean_all=elev_all, theta_mean_all=theta_all)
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
    return vkde, kde(np.asarray(offsets))


def write_kde_files(root: str | Path, categories, folder: str | Path) -> Path:
    """Fit each category's KDEs and write ``folder/{category}.json``; returns the folder."""
    import json

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for c in categories:
        vkde, tkde = fit_kdes(root, c)
        doc = {"category": c, "source": f"Pascal3D+ {Path(root).resolve()}: VOC train objects with a fine viewpoint",
               "viewpoint": vkde, "truncation": tkde}
        tmp = folder / f".{c}.json.tmp"
        tmp.write_text(json.dumps(doc) + "\n")
        tmp.replace(folder / f"{c}.json")
    return folder
