"""Locating a Pascal3D+ release 1.1 root and checking its layout (CONVENTIONS.md)."""
from __future__ import annotations

import os
from pathlib import Path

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
