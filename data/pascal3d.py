"""Pascal3D+ release 1.1 as released: locating a root, its layout, image lists and
annotation records (CONVENTIONS.md)."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from bindelta.errors import BindeltaError

ENV_VAR = "BINDELTA_PASCAL3D"

#: folders a release 1.1 root holds, relative to the root
LAYOUT = (
    "Annotations",
    "Images",
    "Image_sets",
    "PASCAL/VOCdevkit/VOC2012/ImageSets/Main",
    "CAD",
)

DOWNLOAD_HINT = (
    "Pascal3D+ release 1.1 comes from https://cvgl.stanford.edu/projects/pascal3d.html "
    "(PASCAL3D+_release1.1.zip); unpack it and pass --root or set " + ENV_VAR
)


def resolve_root(root: str | os.PathLike | None = None) -> Path | None:
    """The Pascal3D+ root to use: ``root`` if given, else ``$BINDELTA_PASCAL3D``, else None."""
    if root is not None and str(root) != "":
        return Path(root).expanduser()
    env = os.environ.get(ENV_VAR, "").strip()
    return Path(env).expanduser() if env else None


def check_layout(root: str | os.PathLike) -> dict[str, bool]:
    """For each folder of :data:`LAYOUT`, whether it exists under ``root``."""
    root = Path(root)
    return {rel: (root / rel).is_dir() for rel in LAYOUT}


# --------------------------------------------------------------------------- #
# annotations
# --------------------------------------------------------------------------- #
VIEWPOINT_FIELDS = ("azimuth", "elevation", "theta", "distance", "focal", "px", "py", "viewport",
                    "azimuth_coarse", "elevation_coarse")


class Pascal3DError(BindeltaError):
    """A Pascal3D+ file or folder cannot be read (one line naming it)."""


@dataclasses.dataclass
class Pascal3DObject:
    """One annotated object of a record.

    bbox: [x1, y1, x2, y2], 1-based inclusive pixels (MATLAB), as released.
    viewpoint: dict of VIEWPOINT_FIELDS (degrees; distance 0 = coarse only), or None.
    cad_index: 1-based index into CAD/{cls}.mat, or None.
    """

    cls: str
    bbox: np.ndarray
    truncated: bool
    occluded: bool
    difficult: bool
    cad_index: int | None
    viewpoint: dict | None

    @property
    def fine_viewpoint(self) -> bool:
        return self.viewpoint is not None and float(self.viewpoint.get("distance", 0.0)) != 0.0


@dataclasses.dataclass
class Pascal3DRecord:
    filename: str
    imgsize: tuple[int, ...]  # (width, height[, depth])
    objects: list[Pascal3DObject]


def _scalar(x, default=None):
    a = np.asarray(x)
    if a.size == 0:
        return default
    return a.ravel()[0].item() if a.dtype != object else a.ravel()[0]


def _as_list(x) -> list:
    if isinstance(x, np.ndarray):
        return list(x.ravel())
    return [x]


def read_annotation(path: str | os.PathLike) -> Pascal3DRecord:
    """Read one ``Annotations/{cls}_{pascal|imagenet}/{id}.mat`` (release 1.1 layout).

    Accepts 1x1 and 1xN object struct arrays, empty viewpoints and objects of other
    classes (all returned; callers filter). Raises Pascal3DError naming the file.
    """
    import scipy.io

    path = Path(path)
    try:
        mat = scipy.io.loadmat(str(path), squeeze_me=True, struct_as_record=False)
        rec = mat["record"]
    except Exception as exc:  # noqa: BLE001 - scipy raises many kinds for corrupt files
        raise Pascal3DError(f"{path}: unreadable annotation ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    try:
        objects = []
        raw_objects = getattr(rec, "objects", [])
        for o in (_as_list(raw_objects) if not isinstance(raw_objects, np.ndarray) or raw_objects.size else []):
            vp = getattr(o, "viewpoint", None)
            viewpoint = None
            if vp is not None and not (isinstance(vp, np.ndarray) and vp.size == 0):
                viewpoint = {f: float(_scalar(getattr(vp, f, np.nan), np.nan)) for f in VIEWPOINT_FIELDS
                             if hasattr(vp, f)}
            cad = _scalar(getattr(o, "cad_index", None))
            objects.append(Pascal3DObject(
                cls=str(getattr(o, "class")), bbox=np.asarray(getattr(o, "bbox"), dtype=np.float64).ravel()[:4],
                truncated=bool(_scalar(getattr(o, "truncated", 0), 0)), occluded=bool(_scalar(getattr(o, "occluded", 0), 0)),
                difficult=bool(_scalar(getattr(o, "difficult", 0), 0)),
                cad_index=int(cad) if cad is not None else None, viewpoint=viewpoint))
        size = tuple(int(v) for v in np.asarray(getattr(rec, "imgsize", [])).ravel())
        return Pascal3DRecord(filename=str(getattr(rec, "filename", "")), imgsize=size, objects=objects)
    except (AttributeError, TypeError, ValueError) as exc:
        raise Pascal3DError(f"{path}: not a Pascal3D+ record ({exc})") from None


def image_ids(root: str | os.PathLike, category: str, source: str, split: str) -> list[str]:
    """Image ids of a category's ``source`` ('pascal' or 'imagenet') ``split`` ('train'/'val').

    pascal: PASCAL/VOCdevkit/VOC2012/ImageSets/Main/{cls}_{split}.txt, lines with label 1;
    imagenet: Image_sets/{cls}_imagenet_{split}.txt, one id a line.
    """
    root = Path(root)
    if source == "pascal":
        path = root / "PASCAL/VOCdevkit/VOC2012/ImageSets/Main" / f"{category}_{split}.txt"
    elif source == "imagenet":
        path = root / "Image_sets" / f"{category}_imagenet_{split}.txt"
    else:
        raise ValueError(f"unknown source {source!r}")
    if not path.is_file():
        raise Pascal3DError(f"{path}: missing image list (is {root} a Pascal3D+ release 1.1 root? {DOWNLOAD_HINT})")
    ids = []
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if source == "pascal" and (len(parts) < 2 or parts[1] != "1"):
            continue
        ids.append(parts[0])
    return ids


def annotation_path(root: str | os.PathLike, category: str, source: str, image_id: str) -> Path:
    return Path(root) / "Annotations" / f"{category}_{source}" / f"{image_id}.mat"


# --------------------------------------------------------------------------- #
# splits, filters, samples
# --------------------------------------------------------------------------- #
#: split name -> the (source, image list) parts it is made of
SPLITS = {
    "imagenet-train": (("imagenet", "train"),),
    "imagenet-val": (("imagenet", "val"),),
    "pascal-train": (("pascal", "train"),),
    "pascal-val": (("pascal", "val"),),
    "train": (("imagenet", "train"), ("imagenet", "val"), ("pascal", "train")),  # the paper's training set
}
TEST_SPLITS = ("pascal-val",)

#: objects in the standard test set (pascal-val, filters of CONVENTIONS.md), full release 1.1
PASCAL_VAL_COUNTS = {
    "aeroplane": 275, "bicycle": 118, "boat": 232, "bottle": 251, "bus": 154, "car": 308, "chair": 244,
    "diningtable": 21, "motorbike": 136, "sofa": 39, "train": 113, "tvmonitor": 222,
}
IMAGE_SUFFIX = {"pascal": ".jpg", "imagenet": ".JPEG"}


@dataclasses.dataclass
class Pascal3DSample:
    """One object crop of a real photo.

    id: '{cls}_{source}/{image_id}#{k}' (k: the object's 0-based index in its record).
    bbox: [x1, y1, x2, y2] 1-based inclusive pixels, clipped to the image.
    rotation: (3, 3) object-to-camera R = Rz(theta) Rx(e - pi/2) Rz(-a).
    camera: focal, viewport, px, py (pixels of the full image, as annotated).
    cad_file, cad_index: the object's CAD model, ``CAD/{cls}.mat`` and its 1-based index
    (None when the release copy has no CAD file or the object no index).
    """

    id: str
    category: str
    image: Path
    imgsize: tuple[int, int]
    bbox: np.ndarray
    azimuth: float
    elevation: float
    theta: float
    distance: float
    rotation: np.ndarray
    camera: dict
    difficult: bool = False
    cad_file: Path | None = None
    cad_index: int | None = None

    def to_json(self) -> dict:
        return {"id": self.id, "category": self.category, "image": str(self.image), "imgsize": list(self.imgsize),
                "bbox": [round(float(v), 3) for v in self.bbox], "azimuth": self.azimuth,
                "elevation": self.elevation, "theta": self.theta, "distance": self.distance,
                "rotation": np.round(self.rotation, 8).tolist(), "camera": self.camera, "difficult": self.difficult,
                "cad": f"{self.cad_file}#{self.cad_index}" if self.cad_file and self.cad_index else None}


@dataclasses.dataclass
class SplitResult:
    samples: list[Pascal3DSample]
    skipped: list[str]  # one line per unreadable annotation or missing image


def check_root(root) -> Path:
    """The root, or Pascal3DError naming the folders expected and where the data comes from."""
    resolved = resolve_root(root)
    if resolved is None:
        raise Pascal3DError(f"no Pascal3D+ root given: pass --root or set {ENV_VAR}. {DOWNLOAD_HINT}")
    missing = [k for k, ok in check_layout(resolved).items() if not ok and k != "CAD"]
    if not resolved.is_dir() or missing:
        what = "no such folder" if not resolved.is_dir() else "missing " + ", ".join(missing)
        raise Pascal3DError(f"{resolved}: not a Pascal3D+ release 1.1 root ({what}; expected "
                            f"{', '.join(LAYOUT)}). {DOWNLOAD_HINT}")
    return resolved


def keep_object(obj: Pascal3DObject, category: str, test: bool, keep_difficult: bool = False) -> bool:
    """The paper's filters: the split's class only, not occluded, not truncated, a fine
    viewpoint; at test time also not difficult (unless keep_difficult)."""
    if obj.cls != category or obj.occluded or obj.truncated or not obj.fine_viewpoint:
        return False
    return not (test and obj.difficult and not keep_difficult)


def _image_problem(path: Path) -> str | None:
    """One line when the photo is missing or its header is unreadable, else None (cheap: no decode)."""
    if not path.is_file():
        return f"{path}: image missing"
    from PIL import Image

    try:
        with Image.open(path) as im:
            im.size  # noqa: B018 - parses the header
    except Exception as exc:  # noqa: BLE001 - PIL raises many kinds for bad files
        return f"{path}: unreadable image ({type(exc).__name__})"
    return None


def load_split(root, split: str, categories=None, keep_difficult: bool = False, strict: bool = False) -> SplitResult:
    """Every kept object of ``split`` for ``categories`` (default all 12).

    Unreadable annotations and missing images are named in ``skipped`` and left out,
    or raise Pascal3DError under ``strict``.
    """
    from bindelta import CATEGORIES
    from bindelta.geometry import viewpoint_to_rotation

    if split not in SPLITS:
        raise Pascal3DError(f"unknown split {split!r}; use one of {', '.join(SPLITS)}")
    root = check_root(root)
    cats = list(categories) if categories else list(CATEGORIES)
    test = split in TEST_SPLITS
    samples, skipped = [], []
    for cat in cats:
        if cat not in CATEGORIES:
            raise Pascal3DError(f"unknown category {cat!r}; valid: {', '.join(CATEGORIES)}")
        cad_file = root / "CAD" / f"{cat}.mat"
        cad_file = cad_file if cad_file.is_file() else None
        for source, part in SPLITS[split]:
            try:
                ids = image_ids(root, cat, source, part)
            except Pascal3DError as exc:  # a partial copy: this category's list is missing
                if strict:
                    raise
                skipped.append(str(exc).split(" (is ")[0])
                continue
            for image_id in ids:
                path = annotation_path(root, cat, source, image_id)
                try:
                    rec = read_annotation(path)
                except Pascal3DError as exc:
                    if strict:
                        raise
                    skipped.append(str(exc))
                    continue
                image = root / "Images" / f"{cat}_{source}" / f"{image_id}{IMAGE_SUFFIX[source]}"
                kept = [(k, o) for k, o in enumerate(rec.objects) if keep_object(o, cat, test, keep_difficult)]
                problem = _image_problem(image) if kept else None
                if problem:
                    if strict:
                        raise Pascal3DError(problem)
                    skipped.append(problem)
                    continue
                w, h = (rec.imgsize[0], rec.imgsize[1]) if len(rec.imgsize) >= 2 else (0, 0)
                for k, o in kept:
                    v = o.viewpoint
                    x1, y1, x2, y2 = o.bbox
                    if w and h:
                        x1, y1, x2, y2 = max(1.0, x1), max(1.0, y1), min(float(w), x2), min(float(h), y2)
                    samples.append(Pascal3DSample(
                        id=f"{cat}_{source}/{image_id}#{k}", category=cat, image=image, imgsize=(w, h),
                        bbox=np.array([x1, y1, x2, y2]), azimuth=v["azimuth"], elevation=v["elevation"],
                        theta=v["theta"], distance=v["distance"],
                        rotation=viewpoint_to_rotation(v["azimuth"], v["elevation"], v["theta"]),
                        camera={"focal": v["focal"], "viewport": v.get("viewport", 3000.0), "px": v["px"], "py": v["py"]},
                        difficult=o.difficult, cad_file=cad_file, cad_index=o.cad_index if cad_file else None))
    return SplitResult(samples, skipped)


def cad_model(sample: Pascal3DSample, cache: dict):
    """The sample's CAD model for 3D pose jitter (:class:`bindelta.data.jitter.CadModel`: the
    vertices of ``CAD/{cls}.mat`` entry ``cad_index`` and the annotated distance), or None
    when the release copy has no CAD file or the index does not exist. ``cache`` keeps each
    .mat read once."""
    from bindelta.assets.loaders import AssetError, read_pascal3d_mat
    from bindelta.data.jitter import CadModel

    if getattr(sample, "cad_file", None) is None or not sample.cad_index:
        return None
    if sample.cad_file not in cache:
        try:
            cache[sample.cad_file] = [v for v, _ in read_pascal3d_mat(sample.cad_file)]
        except AssetError:
            cache[sample.cad_file] = []
    models = cache[sample.cad_file]
    return CadModel(models[sample.cad_index - 1], sample.distance) if sample.cad_index <= len(models) else None
