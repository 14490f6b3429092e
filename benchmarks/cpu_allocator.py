"""Training on the CPU with torch's tensors on 4 KB pages against transparent huge pages, on make transfer's recipe.

    .venv/bin/python benchmarks/cpu_allocator.py [--steps 40] [--init-steps 5] [--n 60] [--repeats 1]

The question: `make transfer`'s training spent a large share of its CPU time in the kernel
(time(1)'s system time beside its user time; this benchmark measures both). Every step
allocates the backbone's activations and the per-bin heads' gradients afresh (tens of
megabytes each); glibc hands blocks that large to the kernel as new mappings, and every 4 KB
page of them faults, zeroed, the first time it is touched. torch's CPU allocator (c10
``alloc_cpu``) madvises blocks of 2 MB and more MADV_HUGEPAGE when the environment variable
THP_MEM_ALLOC_ENABLE is 1, read at the first CPU allocation; ``import bindelta`` sets it (its
``__init__``), so every bindelta command trains that way unless the user set another value.

Both runs: `bindelta train M_G+` at make transfer's settings (the quick preset at 128 px, 6
renders a category a batch over all 12 categories, --augment, decoded images cached, lr 5e-4)
on the same renders (``--n`` a category, --materials textured, made here first), ``--init-steps``
warm-up steps and one main epoch of ``--steps`` steps, no validation; one with
THP_MEM_ALLOC_ENABLE=0 (torch's default), one with 1, alternating ``--repeats`` times.
Measured in the same run: the images a second of the main epoch (the trainer's img_per_s at its
last step), each run's wall time (start-up and the image cache included), its minor page
faults and its user and system CPU seconds (getrusage of the finished child), and whether the
two runs' final weights are the same bit for bit; with ``--repeats`` above 1, each pair's own
ratios too. On this VM the gain varies from run to run. Our reading, not measured apart: its
balloon device reports the pages the guest frees to the host (virtio free page reporting), and
a page the host took back costs a host fault as well when it is touched again, so how dear a
page fault is depends on what ran before. Writes benchmarks/results/cpu_allocator.{json,md}.
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import write_results  # noqa: E402
from train_processes import render, train  # noqa: E402

SETTINGS = {0: "4 KB pages (THP_MEM_ALLOC_ENABLE=0, torch's default)",
            1: "transparent huge pages (THP_MEM_ALLOC_ENABLE=1, bindelta's)"}


def measured_train(data: Path, out: Path, args, thp: int) -> dict:
    """One `bindelta train` run (train_processes.train) with the child's page faults and CPU seconds."""
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    env["THP_MEM_ALLOC_ENABLE"] = str(thp)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = train([], data, out, args, env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {**result, "minor_page_faults": after.ru_minflt - before.ru_minflt,
            "user_seconds": round(after.ru_utime - before.ru_utime, 1),
            "system_seconds": round(after.ru_stime - before.ru_stime, 1)}


def same_weights(a: Path, b: Path) -> bool:
    """Whether two runs' final checkpoints hold the same weights bit for bit."""
    import torch

    from bindelta.train.checkpoint import read_checkpoint

    wa, wb = read_checkpoint(a)["model"], read_checkpoint(b)["model"]
    return wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def mean(runs: list[dict], key: str) -> float:
    return sum(r[key] for r in runs) / len(runs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40, help="steps of the main epoch")
    ap.add_argument("--init-steps", type=int, default=5, help="M_S+ warm-up steps before it")
    ap.add_argument("--n", type=int, default=60, help="renders a category")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--per-category", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=1, help="pairs of runs, alternating the setting")
    args = ap.parse_args()
    t0 = time.perf_counter()
    runs: dict[int, list[dict]] = {0: [], 1: []}
    with tempfile.TemporaryDirectory(prefix="bindelta-cpu-allocator-") as tmp:
        work = Path(tmp)
        data = work / "data"
        render(data, args)
        for r in range(args.repeats):
            for thp in ((0, 1) if r % 2 == 0 else (1, 0)):
                runs[thp].append(measured_train(data, work / f"thp{thp}-{r}", args, thp))
        identical = all(same_weights(work / f"thp0-{r}", work / f"thp1-{r}") for r in range(args.repeats))
    speed = mean(runs[1], "img_per_s") / mean(runs[0], "img_per_s")
    wall = mean(runs[0], "wall_seconds") / mean(runs[1], "wall_seconds")
    faults = mean(runs[0], "minor_page_faults") / max(mean(runs[1], "minor_page_faults"), 1)
    # each pair's own ratio: how much a page fault costs varies on a VM from one minute to the next
    pairs = [(a["img_per_s"] / b["img_per_s"], b["wall_seconds"] / a["wall_seconds"]) for a, b in zip(runs[1], runs[0])]
    figures = {"runs": {SETTINGS[k]: v for k, v in runs.items()}, "img_per_s_ratio": round(speed, 3),
               "wall_ratio": round(wall, 3), "page_fault_ratio": round(faults, 1), "same_weights": identical,
               "pair_ratios": [{"img_per_s": round(i, 3), "wall": round(w, 3)} for i, w in pairs],
               "settings": vars(args)}
    table = [(SETTINGS[k], f"{mean(v, 'img_per_s'):.1f}", f"{mean(v, 'wall_seconds'):.0f}",
              f"{mean(v, 'minor_page_faults') / 1e6:.2f}", f"{mean(v, 'user_seconds'):.0f}",
              f"{mean(v, 'system_seconds'):.0f}") for k, v in runs.items()]
    table.append(("huge pages against 4 KB pages (above 1: faster)", f"{speed:.2f}", f"{wall:.2f}",
                  f"{faults:.1f}x fewer", "", ""))
    if args.repeats > 1:
        table += [(f"pair {r + 1}: huge pages against 4 KB pages", f"{i:.2f}", f"{w:.2f}", "", "", "")
                  for r, (i, w) in enumerate(pairs)]
    path = write_results("cpu_allocator", figures, table,
                         ("run", "img/s, main epoch", "wall seconds", "minor page faults (millions)",
                          "user CPU s", "system CPU s"), time.perf_counter() - t0,
                         note=f"bindelta train M_G+ at make transfer's settings, {args.init_steps} warm-up steps and "
                              f"{args.steps} main steps, on the same renders, {args.repeats} pair(s) of runs; img/s: "
                              f"the trainer's at the main epoch's last step, its rate over up to 50 steps; final weights the same bit for "
                              f"bit: {'yes' if identical else 'NO'}")
    print(f"huge pages against 4 KB pages (above 1: faster): img/s {speed:.2f}, wall time {wall:.2f}, "
          f"{faults:.1f}x fewer page faults, same weights: {identical} ({path})")


if __name__ == "__main__":
    main()
