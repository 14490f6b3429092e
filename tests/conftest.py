"""Shared test fixtures. Tests render with the real OSMesa backend (offscreen, CPU)."""
import os
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

REPO = Path(__file__).resolve().parents[1]
REFERENCE = Path(os.environ.get("BINDELTA_REFERENCE", REPO.parent / "shared" / "reference"))


@pytest.fixture(scope="session")
def reference_dir():
    """../shared/reference (real files made elsewhere; or $BINDELTA_REFERENCE); skip when absent."""
    if not REFERENCE.is_dir():
        pytest.skip(f"reference data not found at {REFERENCE} (only present beside the development checkout)")
    return REFERENCE


@pytest.fixture(scope="session")
def library(tmp_path_factory):
    """The procedural library, built once per test session into a temporary folder."""
    from bindelta.assets.library import build_library

    return build_library(tmp_path_factory.mktemp("library") / "lib").parent


def write_pascal3d_root(root, objects_per_category=None, seed=0):
    """A small Pascal3D+ release 1.1 tree made here (layout of CONVENTIONS.md).

    objects_per_category: {category: n}; each image holds one object of its class with a
    fine viewpoint, plus (every third image) a coarse-only object and an object of another
    class. CAD/{cls}.mat holds two box models; ground-truth boxes are the projected CAD
    box grown by 5% of its size on every side. Returns the list of written objects.
    """
    import numpy as np
    import scipy.io

    from bindelta import geometry as g

    rng = np.random.default_rng(seed)
    objects_per_category = objects_per_category or {"car": 12}
    main = root / "PASCAL/VOCdevkit/VOC2012/ImageSets/Main"
    main.mkdir(parents=True, exist_ok=True)
    (root / "Image_sets").mkdir(exist_ok=True)
    (root / "CAD").mkdir(exist_ok=True)
    (root / "Images").mkdir(exist_ok=True)
    box_v = np.array([[x, y, z] for x in (-0.4, 0.4) for y in (-1.0, 1.0) for z in (0.0, 0.6)])
    box_f = np.array([[1, 2, 3]], float)
    written = []
    dt = [("class", "O"), ("bbox", "O"), ("truncated", "O"), ("occluded", "O"), ("difficult", "O"),
          ("cad_index", "O"), ("viewpoint", "O")]
    for cls, n in objects_per_category.items():
        cad = np.empty((1, 2), dtype=[("vertices", "O"), ("faces", "O")])
        cad[0, 0] = (box_v, box_f)
        cad[0, 1] = (box_v * [1.2, 1.0, 1.1], box_f)
        scipy.io.savemat(root / "CAD" / f"{cls}.mat", {cls: cad})
        (root / "Annotations" / f"{cls}_pascal").mkdir(parents=True, exist_ok=True)
        lines = []
        for i in range(n):
            image_id = f"2008_{i:06d}"
            a, e, t, d = rng.uniform(0, 360), rng.uniform(0, 30), rng.normal(0, 3), rng.uniform(4, 8)
            vp = {"azimuth": a, "elevation": e, "theta": t, "distance": d, "focal": 1.0, "px": 250.0, "py": 180.0,
                  "viewport": 3000.0, "azimuth_coarse": a, "elevation_coarse": e}
            cad_index = 1 + i % 2
            uv = g.project(cad[0, cad_index - 1][0], a, e, t, d, 1.0, np.array([250.0, 180.0]), 3000.0)
            (x1, y1), (x2, y2) = uv.min(0), uv.max(0)
            w, h = x2 - x1, y2 - y1
            bbox = np.array([x1 - 0.05 * w, y1 - 0.05 * h, x2 + 0.05 * w, y2 + 0.05 * h])
            rows = [(cls, bbox, 0, 0, 0, cad_index, vp)]
            if i % 3 == 0:
                coarse = dict(vp, distance=0.0)
                other = "bottle" if cls != "bottle" else "car"
                rows += [(cls, bbox, 0, 0, 0, cad_index, coarse), (other, bbox, 0, 0, 0, 1, vp)]
            objs = np.empty((1, len(rows)), dtype=dt)
            for j, r in enumerate(rows):
                objs[0, j] = r
            record = {"filename": f"{image_id}.jpg", "imgsize": np.array([500.0, 375.0, 3.0]), "objects": objs}
            scipy.io.savemat(root / "Annotations" / f"{cls}_pascal" / f"{image_id}.mat", {"record": record})
            lines.append(f"{image_id}  1")
            written.append({"class": cls, "id": image_id, "viewpoint": vp, "bbox": bbox})
        lines.append("2008_999999 -1")
        (main / f"{cls}_train.txt").write_text("\n".join(lines) + "\n")
    return written


@pytest.fixture
def pascal3d_root(tmp_path):
    """A small Pascal3D+ root (cars) made by write_pascal3d_root; returns (root, objects)."""
    root = tmp_path / "PASCAL3D+_release1.1"
    return root, write_pascal3d_root(root)
