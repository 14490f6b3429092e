"""Pascal3D+ release 1.1 as released: locating a root, its layout, image lists and
annotation records (CONVENTIONS.md)."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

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


class Pascal3DError(RuntimeError):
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
