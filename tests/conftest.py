"""Shared test fixtures. Tests render with the real OSMesa backend (offscreen, CPU)."""
import atexit
import logging
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
if "BINDELTA_CACHE" not in os.environ:  # the model-check cache of this test process, not the user's ~/.cache
    os.environ["BINDELTA_CACHE"] = tempfile.mkdtemp(prefix="bindelta-test-cache-")
    atexit.register(shutil.rmtree, os.environ["BINDELTA_CACHE"], True)
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the tests' helpers (cli_runner) import by name

REPO = Path(__file__).resolve().parents[1]
REFERENCE = Path(os.environ.get("BINDELTA_REFERENCE", REPO.parent / "shared" / "reference"))


#: the test files that take longest (pytest --durations=0), run first: `make test`'s workers
#: take a file each at a time in this order (pytest-xdist --dist loadfile --no-loadscope-reorder),
#: so that no long file is met last while the other worker has nothing left to do
LONGEST_FIRST = ("test_train.py", "test_train_runs.py", "test_render_job.py", "test_reliability.py",
                 "test_evaluate.py", "test_assets_library.py")


def pytest_collection_modifyitems(items):
    """Order the tests by LONGEST_FIRST, the rest as collected (the same order on every worker)."""
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)

    items[:] = [item for _, item in sorted(enumerate(items), key=lambda p: (rank(p[1]), p[0]))]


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

    return build_library(tmp_path_factory.mktemp("library") / "lib", variants=10).parent


@pytest.fixture(scope="session")
def tiny_data(library, tmp_path_factory):
    """40 renders of each of car, bottle and chair (tests/tiny_runs.py)."""
    from tiny_runs import render_three_categories

    return render_three_categories(library, tmp_path_factory.mktemp("tiny") / "D", 40)


@pytest.fixture(scope="session")
def one_batch_data(library, tmp_path_factory):
    """4 images of each of 3 categories: every batch is the same 12 images (a fitting test)."""
    from tiny_runs import render_three_categories

    return render_three_categories(library, tmp_path_factory.mktemp("one") / "D", 4)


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


def write_pascal3d_release(root):
    """A Pascal3D+ tree covering the protocol's cases, with photos; returns the expected counts.

    car, pascal-val: image v1 holds a kept car, an occluded car, a truncated car and a chair;
    v2 a difficult car and a coarse-only car; v3 a car whose box runs past the image (clipped);
    v4 is a corrupt .mat. car, pascal-train: t1 and t2 each a kept car and an occluded one
    (t2's car is difficult: kept in training). car, imagenet-train: n1, n2 one car each;
    imagenet-val: n3 a car and a truncated car. chair, pascal-val: v1 again (its chair kept).
    """
    import numpy as np
    import scipy.io
    from PIL import Image

    dt = [("class", "O"), ("bbox", "O"), ("truncated", "O"), ("occluded", "O"), ("difficult", "O"),
          ("cad_index", "O"), ("viewpoint", "O")]

    def vp(a, e, t, d=5.0):
        return {"azimuth": float(a), "elevation": float(e), "theta": float(t), "distance": float(d), "focal": 1.0,
                "px": 32.0, "py": 24.0, "viewport": 3000.0, "azimuth_coarse": float(a), "elevation_coarse": float(e)}

    def obj(cls, box=(10, 8, 40, 30), trunc=0, occ=0, diff=0, view=None):
        return (cls, np.array(box, float), trunc, occ, diff, 1, view if view is not None else vp(30, 10, 0))

    records = {
        ("car", "pascal", "v1"): [obj("car", view=vp(30, 10, 5)), obj("car", occ=1), obj("car", trunc=1), obj("chair", view=vp(200, 20, -3))],
        ("car", "pascal", "v2"): [obj("car", diff=1, view=vp(90, 5, 0)), obj("car", view=vp(45, 5, 0, d=0.0))],
        ("car", "pascal", "v3"): [obj("car", box=(-5, 2, 70, 30), view=vp(300, 15, 2))],
        ("car", "pascal", "t1"): [obj("car"), obj("car", occ=1)],
        ("car", "pascal", "t2"): [obj("car", diff=1), obj("car", occ=1)],
        ("car", "imagenet", "n1"): [obj("car")],
        ("car", "imagenet", "n2"): [obj("car")],
        ("car", "imagenet", "n3"): [obj("car"), obj("car", trunc=1)],
        ("chair", "pascal", "v1"): [obj("car", view=vp(30, 10, 5)), obj("car", occ=1), obj("car", trunc=1), obj("chair", view=vp(200, 20, -3))],
    }
    rng = np.random.default_rng(0)
    for (cls, source, image_id), objs in records.items():
        ann = root / "Annotations" / f"{cls}_{source}"
        img = root / "Images" / f"{cls}_{source}"
        ann.mkdir(parents=True, exist_ok=True)
        img.mkdir(parents=True, exist_ok=True)
        arr = np.empty((1, len(objs)), dtype=dt)
        for j, o in enumerate(objs):
            arr[0, j] = o
        scipy.io.savemat(ann / f"{image_id}.mat", {"record": {"filename": f"{image_id}.jpg",
                                                               "imgsize": np.array([64.0, 48.0, 3.0]), "objects": arr}})
        suffix = ".jpg" if source == "pascal" else ".JPEG"
        Image.fromarray(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)).save(img / f"{image_id}{suffix}", format="JPEG")
    (root / "Annotations" / "car_pascal" / "v4.mat").write_bytes(b"corrupt")
    main = root / "PASCAL/VOCdevkit/VOC2012/ImageSets/Main"
    main.mkdir(parents=True, exist_ok=True)
    (main / "car_val.txt").write_text("v1  1\nv2  1\nv3  1\nv4  1\nx9 -1\n")
    (main / "car_train.txt").write_text("t1  1\nt2  1\nt9  0\n")
    (main / "chair_val.txt").write_text("v1  1\n")
    (main / "chair_train.txt").write_text("")
    sets = root / "Image_sets"
    sets.mkdir(exist_ok=True)
    (sets / "car_imagenet_train.txt").write_text("n1\nn2\n")
    (sets / "car_imagenet_val.txt").write_text("n3\n")
    (sets / "chair_imagenet_train.txt").write_text("")
    (sets / "chair_imagenet_val.txt").write_text("")
    (root / "CAD").mkdir(exist_ok=True)
    return {"pascal-val": {"car": 2, "chair": 1}, "pascal-val-difficult": {"car": 3, "chair": 1},
            "pascal-train": {"car": 2, "chair": 0}, "imagenet-train": {"car": 2, "chair": 0},
            "imagenet-val": {"car": 1, "chair": 0}, "train": {"car": 5, "chair": 0}}


@pytest.fixture
def pascal3d_release(tmp_path):
    root = tmp_path / "P3D"
    return root, write_pascal3d_release(root)


@pytest.fixture
def log_lines(caplog):
    """The bindelta library's log lines of this test (INFO and up), as the CLI's handler prints
    their messages: call it to read them."""
    caplog.set_level(logging.INFO, logger="bindelta")
    return lambda: [r.getMessage() for r in caplog.records if r.name.startswith("bindelta")]
