"""bindelta: synthetic CAD renders and the bin & delta 3D pose estimators.

Mahendran, Ali, Vidal, "A mixed classification-regression framework for 3D pose
estimation from 2D images", BMVC 2018.

Stages (one sub-package each; each reads only what the stage before it wrote):
``bindelta.assets`` (CAD models) -> ``bindelta.render`` (synthetic images) ->
``bindelta.data`` (datasets) -> ``bindelta.train`` (models) -> ``bindelta.evaluate``
(metrics). ``bindelta.geometry`` holds the rotation and camera conventions they share.
"""
__version__ = "0.1.0"

CATEGORIES = (
    "aeroplane", "bicycle", "boat", "bottle", "bus", "car",
    "chair", "diningtable", "motorbike", "sofa", "train", "tvmonitor",
)
"""The 12 Pascal3D+ rigid categories, in the paper's table order."""


def package_versions(*dists: str) -> dict:
    """{name: version} of bindelta, Python and the given distributions that are installed
    (what manifests and checkpoints record)."""
    import sys
    from importlib.metadata import PackageNotFoundError, version

    out = {"bindelta": __version__, "python": sys.version.split()[0]}
    for dist in dists:
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "not installed"
    return out
