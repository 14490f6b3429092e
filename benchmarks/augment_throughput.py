"""The cost of the renders' training augmentation, with and without Random Erasing.

    .venv/bin/python benchmarks/augment_throughput.py [--n 40] [--size 128] [--repeats 5]

Renders ``--n`` images of each of 4 categories of the bundled library at ``--size`` (make
transfer's 128 px, --materials textured), then times, in the same run and on the same decoded
images, ``RenderedImages.get`` (what a training step reads per sample) three ways: no
augmentation, ``--augment`` (data/augment.py's Augmentation(), make transfer's), and
``--augment --erase 0.5``. Prints images a second and each ratio against ``--augment`` alone,
and a training step's rate beside it for scale (benchmarks/results/train_step_quick_128px_batch72_freeze0.md:
M_G+ at 34.3 img/s). Writes benchmarks/results/augment_throughput.{json,md}.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import write_results  # noqa: E402

from bindelta.data.augment import Augmentation
from bindelta.data.datasets import RenderedImages
from bindelta.data.rendered import load_rendered
from bindelta.render.job import RenderConfig, run_render_job


def rate(dataset: RenderedImages, repeats: int) -> float:
    """Images a second of ``dataset.get`` over every sample, ``repeats`` epochs (each its own draws)."""
    t0 = time.perf_counter()
    for epoch in range(repeats):
        for i in range(len(dataset)):
            dataset.get(i, epoch)
    return repeats * len(dataset) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        run_render_job(RenderConfig(categories=["aeroplane", "boat", "car", "chair"], n=args.n, size=args.size,
                                    out=Path(tmp) / "D", materials="textured"), progress_bar=False)
        samples = load_rendered(Path(tmp) / "D")
        ways = {"none": None, "augment": Augmentation(), "augment + erase 0.5": Augmentation(erase_p=0.5)}
        sets = {k: RenderedImages(samples, args.size, cache=True, augment=a, seed=0) for k, a in ways.items()}
        for ds in sets.values():  # decode once, as --cache-images does, so that only the augmentation is timed
            for i in range(len(ds)):
                ds.image(i)
        rates = {k: rate(ds, args.repeats) for k, ds in sets.items()}
    base = rates["augment"]
    table = [(k, f"{r:.0f}", f"{r / base:.2f}x") for k, r in rates.items()]
    for row in table:
        print(" | ".join(row))
    write_results("augment_throughput", {"img_per_s": rates, "ratio_to_augment": {k: r / base for k, r in rates.items()},
                                         "images": len(samples), "repeats": args.repeats, "size": args.size},
                  table, ("augmentation", "img/s (one process)", "against --augment"), time.perf_counter() - start,
                  note=f"{len(samples)} renders of make transfer's kind ({args.size} px, --materials textured), decoded "
                       f"once, each read {args.repeats} times.")


if __name__ == "__main__":
    main()
