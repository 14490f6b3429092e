"""One training process on every core against one process a core (torchrun, gloo), on make transfer's recipe.

    .venv/bin/python benchmarks/train_processes.py [--steps 40] [--processes 2] [--n 120]

The question: on this project's 2-core CPU one training process makes little use of torch's
second thread (benchmarks/results/learning_curve.md, per trial: two one-thread trials at once
took about as long a step as one two-thread trial alone), so half the machine idles through
`make transfer`'s training, its longest stage. Does `torchrun --nproc_per_node 2`, each process
one torch thread and half of every batch (DistributedDataParallel averaging the gradients over
gloo), train the same run faster?

Both runs: `bindelta train M_G+` with the settings make transfer had then (the quick preset at 96 px, 8
renders a category a batch over all 12 categories, --augment, decoded images cached in each
process) on the same renders (``--n`` a category, --materials textured, made here first), a few
warm-up steps and one main epoch of ``--steps`` steps, no validation. Measured in the same run:
the images a second of the main epoch (the trainer's img_per_s at its last step: the mean over
its last 50 steps, every process's share counted) and each `bindelta train`'s wall time, start-up
and the image cache included. Writes benchmarks/results/train_processes.{json,md}.

What changes besides the speed (docs/training.md): the heads' and the backbone's BatchNorm
normalise over each process's share of the batch (half of it here), as they would on two GPUs.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import write_results  # noqa: E402

BIN = Path(sys.executable).parent


def render(data: Path, args) -> None:
    """``args.n`` textured renders a category of all 12 at ``args.size`` px into ``data``."""
    subprocess.run([str(BIN / "bindelta"), "render", "--category", "all", "--n", str(args.n), "--size",
                    str(args.size), "--materials", "textured", "--workers", str(os.cpu_count() or 1),
                    "--shard-size", "500", "--out", str(data)], check=True, stdout=subprocess.DEVNULL)


def train(cmd_prefix: list[str], data: Path, out: Path, args, env: dict) -> dict:
    """Wall seconds and the main epoch's last img_per_s of one `bindelta train` run."""
    cmd = [*cmd_prefix, str(BIN / "bindelta"), "train", "M_G+", "--rendered", str(data), "--out", str(out),
           "--preset", "quick", "--size", str(args.size), "--rendered-per-category", str(args.per_category),
           "--workers", "0", "--cache-images", "--augment", "--lr", "5e-4", "--init-steps", str(args.init_steps),
           "--steps-per-epoch", str(args.steps), "--epochs", "1", "--val", "none"]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
    seconds = time.perf_counter() - t
    main = [r for r in map(json.loads, (out / "metrics.jsonl").read_text().splitlines())
            if r.get("phase") == "main" and "img_per_s" in r]
    return {"wall_seconds": round(seconds, 1), "img_per_s": main[-1]["img_per_s"], "steps": len(main)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40, help="steps of the main epoch")
    ap.add_argument("--init-steps", type=int, default=5, help="M_S+ warm-up steps before it")
    ap.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--n", type=int, default=120, help="renders a category")
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--per-category", type=int, default=8)
    args = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bindelta-train-processes-") as tmp:
        work = Path(tmp)
        data = work / "data"
        render(data, args)
        env = dict(os.environ)
        env.pop("OMP_NUM_THREADS", None)
        one = train([], data, work / "one", args, env)
        # torchrun sets OMP_NUM_THREADS=1 for every process when it runs more than one (its own
        # default); said here so that the run does not rest on it
        many = train([str(BIN / "torchrun"), "--standalone", f"--nproc_per_node={args.processes}"], data,
                     work / "many", args, {**env, "OMP_NUM_THREADS": "1"})
    ratio = many["img_per_s"] / one["img_per_s"]
    wall = one["wall_seconds"] / many["wall_seconds"]
    figures = {"one_process": one, "processes": args.processes, "many_processes": many,
               "img_per_s_ratio": round(ratio, 3), "wall_ratio": round(wall, 3),
               "settings": vars(args)}
    table = [("1 process, torch's threads", f"{one['img_per_s']:.1f}", f"{one['wall_seconds']:.0f}"),
             (f"{args.processes} processes (torchrun), 1 thread each", f"{many['img_per_s']:.1f}",
              f"{many['wall_seconds']:.0f}"),
             (f"{args.processes} processes against 1 (above 1: faster)", f"{ratio:.2f}", f"{wall:.2f}")]
    path = write_results("train_processes", figures, table, ("run", "img/s, main epoch", "wall seconds"),
                         time.perf_counter() - t0,
                         note=f"bindelta train M_G+ at make transfer's settings, {args.init_steps} warm-up steps and "
                              f"{args.steps} main steps, on the same renders; img/s: the trainer's over the main "
                              f"epoch's last 50 steps")
    print(f"{args.processes} processes against 1 (above 1: faster): img/s {ratio:.2f}, wall time {wall:.2f} ({path})")


if __name__ == "__main__":
    main()
