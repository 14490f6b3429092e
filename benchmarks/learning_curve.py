"""The regression baselines' verdict: R_E, R_G, C and M_G+ over a learning curve.

    .venv/bin/python benchmarks/learning_curve.py [--budgets 300,1000,3000] [--trials-longest 3]
        [--models R_E,R_G,C,M_G+] [--work ~/.cache/bindelta/learning_curve]

The question (issue 22, point 9): on the synthetic benchmark R_G was the worst model at 300
steps, so the paper's findings (3) "R_G beats C on MedErr" and (4) "R_G beats R_E" did not
hold there. Does R_G close on C with more steps?

Data: the synthetic benchmark's (``benchmarks/synthetic_table.py``: seed 0, ``--n`` renders per
category of the demo's four categories at the quick preset's 64 px over the bundled library;
train on its train models, test on the held-out ones). Each run: the quick preset (the bundled
ImageNet EfficientNet-Lite0, 16 images per category a batch, Adam 1e-3 x 0.3 per epoch) with
``B`` optimiser steps in all for every model: 3 epochs of B/3 steps, and for M_G+ the paper's
proportions in the same B steps (one warm-up epoch of M_S+ and 3 epochs of its own, B/4 each;
appendix: "1 epoch of training over the models M_S and M_S+"). One trial (seed 0) at every
budget but the longest, ``--trials-longest`` (seeds 0, 1, ...) there.

Resumable: every run lives under ``--work`` (outside the checkout by default, so that a later
session on the same machine can continue); a finished run is skipped, an interrupted one
resumes exactly (bindelta train --resume). Each invocation rewrites
``benchmarks/results/learning_curve.{md,json,png}`` with what is finished so far, the command,
the commit, the machine and the wall time summed over invocations; ``complete`` says whether
every planned run is in.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import torch

from bindelta.evaluate.evaluator import evaluate_run
from bindelta.evaluate.report import references
from bindelta.render.job import RenderConfig, run_render_job
from bindelta.train.models import get_spec
from bindelta.train.trainer import TrainConfig, train_trials

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from provenance import commit  # noqa: E402
RESULTS = HERE / "results"


def schedule(name: str, budget: int) -> dict:
    """Epochs, steps per epoch and warm-up of a run of ``budget`` optimiser steps in all."""
    if get_spec(name).init_from:
        per = budget // 4
        return {"epochs": 3, "steps_per_epoch": per, "init_steps": budget - 3 * per, "total": budget}
    per = budget // 3
    return {"epochs": 3, "steps_per_epoch": per, "init_steps": None, "total": 3 * per}


def finished(run: Path, trials: int) -> bool:
    """Whether every trial of ``run`` has trained to its end."""
    from bindelta.train.checkpoint import CheckpointError, read_checkpoint

    paths = [run] if trials == 1 else [run / f"trial-{k}" for k in range(trials)]
    try:
        return all(read_checkpoint(p).get("finished") for p in paths)
    except CheckpointError:
        return False


def plot(results: dict, refs: dict, budgets: list, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    for name, rows in results.items():
        xs = [b for b in budgets if str(b) in rows]
        ys = [rows[str(b)]["mean"]["mederr_deg"] for b in xs]
        es = [rows[str(b)]["mean"].get("mederr_deg_std", 0.0) for b in xs]
        ax.errorbar(xs, ys, yerr=es, marker="o", capsize=3, label=name)
    ax.axhline(refs["constant"]["mean"]["mederr_deg"], color="grey", ls="--", lw=1, label="best image-independent guess")
    ax.set_xscale("log")
    ax.minorticks_off()
    ax.set_xticks(budgets)
    ax.set_xticklabels([str(b) for b in budgets])
    ax.set_xlabel("optimiser steps per run (batches of 64 renders)")
    ax.set_ylabel("mean MedErr on held-out models (degrees)")
    ax.set_title("Learning curve, quick preset, 4 categories (± std over trials)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write(args, results: dict, refs: dict, budgets: list, plan: list, seconds: float, commits: list) -> None:
    done = sum(1 for b, n, k in plan if str(b) in results.get(n, {}) and results[n][str(b)]["trials"] > k)
    complete = done == len(plan)
    cmd = " ".join([Path(sys.executable).name, *sys.argv])
    machine = (torch.cuda.get_device_name(0) if torch.cuda.is_available()
               else f"{platform.platform()}, {os.cpu_count()} cores, no GPU")
    md = ["# Learning curve: R_E, R_G, C and M_G+ (benchmarks/learning_curve.py)", "",
          f"Command: `{cmd}`", "", f"Commits (one per invocation, as each started): {', '.join(commits)}", "",
          f"Machine: {machine}, torch {torch.__version__}", "",
          f"Wall time: {seconds / 60:.1f} minutes over all invocations so far. "
          f"Runs finished: {done} of {len(plan)} planned" + ("" if complete else " (PARTIAL: the missing cells are "
                                                              "runs not made yet)") + ".", "",
          "Mean MedErr (degrees) / mean Acc_pi/6 over the 4 categories on the held-out models' renders; "
          "± the std over trials where there are several.", ""]
    header = "| model | " + " | ".join(f"{b} steps" for b in budgets) + " |"
    md += [header, "|---|" + "---|" * len(budgets)]
    for name in args.models.split(","):
        cells = []
        for b in budgets:
            r = results.get(name, {}).get(str(b))
            if r is None:
                cells.append("-")
                continue
            m = r["mean"]
            std = f" ± {m['mederr_deg_std']:.1f}" if r["trials"] > 1 else ""
            cells.append(f"{m['mederr_deg']:.1f}{std} / {m['acc']:.3f} ({r['trials']} trial{'s' if r['trials'] > 1 else ''})")
        md.append(f"| {name} | " + " | ".join(cells) + " |")
    c = refs["constant"]["mean"]
    md += ["", f"Reference: the best image-independent guess {c['mederr_deg']:.1f} / {c['acc']:.3f}; a random "
               f"rotation {refs['random']['mean']['mederr_deg']:.1f} / {refs['random']['mean']['acc']:.3f}.", "",
           "![learning curve](learning_curve.png)", ""]
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "learning_curve.md").write_text("\n".join(md) + "\n")
    (RESULTS / "learning_curve.json").write_text(json.dumps(
        {"command": cmd, "commits": commits, "machine": machine, "wall_seconds": round(seconds, 1),
         "complete": complete, "runs_done": done, "runs_planned": len(plan), "budgets": budgets, "args": vars(args),
         "results": results, "references": refs}, indent=1) + "\n")
    plot(results, refs, budgets, RESULTS / "learning_curve.png")
    print(f"wrote {RESULTS / 'learning_curve.md'}: {done} of {len(plan)} runs", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budgets", default="300,1000,3000", help="optimiser steps per run, comma-separated")
    ap.add_argument("--trials-longest", type=int, default=3, help="trials at the longest budget (1 elsewhere)")
    ap.add_argument("--models", default="R_E,R_G,C,M_G+")
    ap.add_argument("--categories", default="aeroplane,car,chair,sofa")
    ap.add_argument("--n", type=int, default=1500, help="renders per category")
    ap.add_argument("--work", default="~/.cache/bindelta/learning_curve",
                    help="where the renders and runs are kept (outside the checkout; ~ is expanded)")
    ap.add_argument("--report-only", action="store_true",
                    help="train nothing: rewrite the results from the runs already finished")
    args = ap.parse_args()
    budgets = sorted(int(b) for b in args.budgets.split(","))
    names = args.models.split(",")
    cats = args.categories.split(",")
    work = Path(args.work).expanduser()
    timing_file = work / "seconds.json"
    t0 = time.perf_counter()
    run_render_job(RenderConfig(categories=cats, n=args.n, size=64, seed=0, shard_size=min(args.n, 1000),
                                out=work / "data", workers=min(os.cpu_count() or 1, 16)), progress_bar=False)
    state = json.loads(timing_file.read_text()) if timing_file.is_file() else {}
    before = state.get("seconds", 0.0)
    commits = state.get("commits", []) + [commit()]

    def elapsed() -> float:
        return before + time.perf_counter() - t0

    plan = [(b, n, k) for b in budgets for n in names
            for k in range(args.trials_longest if b == budgets[-1] else 1)]
    refs = None
    results: dict = {}
    for b in budgets:
        trials = args.trials_longest if b == budgets[-1] else 1
        for name in names:
            s = schedule(name, b)
            run = work / f"steps-{b}" / name
            cfg = TrainConfig.resolve(name, str(run), "quick", rendered=str(work / "data"), categories=cats,
                                      epochs=s["epochs"], steps_per_epoch=s["steps_per_epoch"],
                                      init_steps=s["init_steps"], rendered_per_category=16, workers=0,
                                      cache_images=True)
            t = time.perf_counter()
            if args.report_only and not finished(run, trials):
                continue
            train_trials(cfg, trials=trials, resume=True)
            m = evaluate_run(run, "rendered", work / "data", pictures=False)
            m.pop("table", None)
            results.setdefault(name, {})[str(b)] = {"mean": m["mean"], "per_category": m["per_category"],
                                                   "trials": trials, "schedule": s}
            refs = refs or references(run, "rendered")
            timing_file.write_text(json.dumps({"seconds": elapsed(), "commits": commits}))
            print(f"{b} steps {name}: MedErr {m['mean']['mederr_deg']:.2f} Acc {m['mean']['acc']:.4f} "
                  f"({time.perf_counter() - t:.0f} s)", flush=True)
            write(args, results, refs, budgets, plan, elapsed(), commits)


if __name__ == "__main__":
    main()
