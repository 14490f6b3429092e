"""bindelta: synthetic CAD renders and the bin & delta 3D pose estimators.

Mahendran, Ali, Vidal, "A mixed classification-regression framework for 3D pose
estimation from 2D images", BMVC 2018.

Stages (one sub-package each; each reads only what the stage before it wrote):
``bindelta.assets`` (CAD models) -> ``bindelta.render`` (synthetic images) ->
``bindelta.data`` (datasets) -> ``bindelta.train`` (models) -> ``bindelta.evaluate``
(metrics). ``bindelta.geometry`` holds the rotation and camera conventions they share.
"""
import os as _os

__version__ = "0.1.0"

# Transparent huge pages for torch's CPU tensors of 2 MB and more: c10's CPU allocator
# madvises them MADV_HUGEPAGE when THP_MEM_ALLOC_ENABLE is 1, read once, at the process's first
# CPU allocation (of any size; importing torch makes none), so it is set here, before any stage
# makes a tensor (a value the user set is kept; in a process that made a CPU tensor before
# importing bindelta it no longer applies). Without it every step of training takes its activations
# and gradients as fresh 4 KB pages: 14 million page faults in 45 steps of make transfer's
# M_G+, a fifth of the CPU time in the kernel. With it the same steps ran 1.13-1.21x faster
# (three pairs of runs; 1.14-1.29x in wall time) on this project's 2-core CPU VM, to the same
# weights bit for bit
# (benchmarks/results/cpu_allocator.md, benchmarks/cpu_allocator.py). CUDA memory is not
# affected.
_os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")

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
