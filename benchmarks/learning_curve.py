"""The regression baselines' verdict: R_E, R_G, C and M_G+ over a learning curve.

    .venv/bin/python benchmarks/learning_curve.py [--budgets 300,1000,3000] [--trials-longest 3]
        [--models R_E,R_G,C,M_G+] [--work ~/.cache/bindelta/learning_curve] [--max-minutes M]
        [--jobs N] [--report-only]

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

Resumable across sessions and machines: each trial (a budget, a model, a seed) is a unit. Its
result (the mean and per-category MedErr and Acc_pi/6 on the held-out renders, its commit and its
wall time) is written into ``benchmarks/results/learning_curve.json`` as soon as it is in, with a
fingerprint of the training data (the sha256 of every rendered shard), so a later invocation,
on a fresh checkout too, keeps every trial made on the same renders and trains only the missing
ones; a trial made on other renders (another library, another recipe) is dropped, not mixed in.
An interrupted trial resumes exactly from its ``--work`` folder while that folder is there
(bindelta train --resume). ``--max-minutes`` starts no trial that would end later than that,
by the time per step of the trials already in. ``--jobs 2`` runs two trials at once, each in its
own process with half the cores' torch threads (a trial's numbers depend on its seed, not on
how many ran beside it, but for float rounding: the record says its threads). Each invocation rewrites
``benchmarks/results/learning_curve.{md,json,png}`` with what is finished so far, the commits, the
machine and the wall time summed over invocations; ``complete`` says whether every planned trial
is in.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import platform
import sys
import time
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import torch

from bindelta.evaluate.evaluator import evaluate_run
from bindelta.evaluate.metrics import combine_trials
from bindelta.evaluate.report import references
from bindelta.render.job import RenderConfig, run_render_job
from bindelta.train.models import get_spec
from bindelta.train.trainer import TrainConfig, train

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from provenance import commit, machine as provenance_machine  # noqa: E402
RESULTS = HERE / "results"


def schedule(name: str, budget: int) -> dict:
    """Epochs, steps per epoch and warm-up of a run of ``budget`` optimiser steps in all."""
    if get_spec(name).init_from:
        per = budget // 4
        return {"epochs": 3, "steps_per_epoch": per, "init_steps": budget - 3 * per, "total": budget}
    per = budget // 3
    return {"epochs": 3, "steps_per_epoch": per, "init_steps": None, "total": 3 * per}


def data_fingerprint(data: Path, categories: list[str]) -> str:
    """16 hex digits of the sha256 over every shard's sha256 of the renders (each category's
    manifest.json): two trials with the same fingerprint trained and tested on the same bytes."""
    h = hashlib.sha256()
    for c in categories:
        for shard in json.loads((data / c / "manifest.json").read_text())["shards"]:
            h.update(shard["sha256"].encode())
    return h.hexdigest()[:16]


def kept_trials(previous: dict | None, fingerprint: str) -> tuple[list[dict], float, list[str]]:
    """(trial records, wall seconds, commits) of an earlier results file made on the same renders;
    nothing from a file made on other renders or without per-trial records (an older format)."""
    if not previous or previous.get("data") != fingerprint or "trial_results" not in previous:
        return [], 0.0, []
    return list(previous["trial_results"]), float(previous.get("wall_seconds", 0.0)), list(previous.get("commits", []))


def cells(records: list[dict]) -> dict:
    """{model: {str(budget): cell}} from the trial records: one trial as it is, several as their
    mean and std (evaluate.metrics.combine_trials, as bindelta eval combines --trials)."""
    by: dict = {}
    for r in sorted(records, key=lambda r: r["trial"]):
        by.setdefault(r["model"], {}).setdefault(str(r["budget"]), []).append(r)
    out: dict = {}
    for name, budgets in by.items():
        for b, rs in budgets.items():
            c = combine_trials(rs) if len(rs) > 1 else {"mean": rs[0]["mean"], "per_category": rs[0]["per_category"]}
            out.setdefault(name, {})[b] = {"mean": c["mean"], "per_category": c["per_category"], "trials": len(rs),
                                           "schedule": rs[0]["schedule"]}
    return out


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


def write(args, records: list[dict], refs: dict, budgets: list, plan: list, seconds: float, commits: list,
          fingerprint: str, cmd: str) -> None:
    """learning_curve.{md,json,png} from the trial records (the json holds them: the resume state)."""
    results = cells(records)
    have = {(r["budget"], r["model"], r["trial"]) for r in records}
    done = sum(1 for unit in plan if unit in have)
    complete = done == len(plan)
    planned = Counter((b, n) for b, n, _ in plan)  # trials planned per cell
    machine = f"{provenance_machine()}, {platform.platform()}"
    per_trial = sorted(records, key=lambda r: (r["budget"], r["model"], r["trial"]))
    md = ["# Learning curve: R_E, R_G, C and M_G+ (benchmarks/learning_curve.py)", "",
          f"Command: `{cmd}`", "", f"Commits (one per invocation, as each started): {', '.join(commits)}", "",
          f"Machine: {machine}, torch {torch.__version__}", "",
          f"Training data: {args.n} renders per category of {args.categories} (seed 0, 64 px), "
          f"fingerprint {fingerprint} (the sha256 over its shards' sha256).", "",
          f"Wall time: {seconds / 60:.1f} minutes over all invocations so far. "
          f"Trials finished: {done} of {len(plan)} planned" + ("" if complete else " (PARTIAL: the missing cells are "
                                                                "trials not made yet)") + ".", "",
          "Mean MedErr (degrees) / mean Acc_pi/6 over the 4 categories on the held-out models' renders; "
          "± the std over trials where there are several.", ""]
    header = "| model | " + " | ".join(f"{b} steps" for b in budgets) + " |"
    md += [header, "|---|" + "---|" * len(budgets)]
    for name in args.models.split(","):
        row = []
        for b in budgets:
            r = results.get(name, {}).get(str(b))
            if r is None:
                row.append("-")
                continue
            m, n, want = r["mean"], r["trials"], planned.get((b, name), r["trials"])
            std = f" ± {m['mederr_deg_std']:.1f}" if n > 1 else ""
            count = f"{n} trial{'s' if n > 1 else ''}" + (f" of {want}" if n < want else "")
            row.append(f"{m['mederr_deg']:.1f}{std} / {m['acc']:.3f} ({count})")
        md.append(f"| {name} | " + " | ".join(row) + " |")
    if refs:
        c = refs["constant"]["mean"]
        md += ["", f"Reference: the best image-independent guess {c['mederr_deg']:.1f} / {c['acc']:.3f}; a random "
                   f"rotation {refs['random']['mean']['mederr_deg']:.1f} / {refs['random']['mean']['acc']:.3f}."]
    md += ["", "Every trial (seed = trial; the commit it was made at; its wall time, training and evaluation; "
           "its torch threads, default: torch's own, the machine's cores, one trial at a time):", "",
           "| steps | model | trial | MedErr | Acc_pi/6 | commit | minutes | torch threads |",
           "|---|---|---|---|---|---|---|---|"]
    md += [f"| {r['budget']} | {r['model']} | {r['trial']} | {r['mean']['mederr_deg']:.1f} | {r['mean']['acc']:.3f} | "
           f"{r['commit']} | {r['seconds'] / 60:.1f} | {r.get('threads', 'default')} |" for r in per_trial]
    md += ["", "![learning curve](learning_curve.png)", ""]
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "learning_curve.md").write_text("\n".join(md) + "\n")
    (RESULTS / "learning_curve.json").write_text(json.dumps(
        {"command": cmd, "commits": commits, "machine": machine, "wall_seconds": round(seconds, 1),
         "complete": complete, "runs_done": done, "runs_planned": len(plan), "budgets": budgets, "args": vars(args),
         "data": fingerprint, "results": results, "references": refs, "trial_results": per_trial}, indent=1) + "\n")
    if results and refs:
        plot(results, refs, budgets, RESULTS / "learning_curve.png")
    print(f"wrote {RESULTS / 'learning_curve.md'}: {done} of {len(plan)} trials", flush=True)


def run_trial(b: int, name: str, k: int, s: dict, work: str, cats: list[str], threads: int, code: str) -> dict:
    """Train and evaluate one trial (a budget, a model, seed ``k``) in this process with ``threads``
    torch threads; its record. ``code``: the commit this invocation started at, whose code the
    trial runs (HEAD may have moved on by the time it ends)."""
    torch.set_num_threads(threads)
    data = Path(work) / "data"
    run = Path(work) / f"steps-{b}" / name / f"trial-{k}"
    # trial k has seed k, as bindelta train --trials gives OUT/trial-k the seed seed + k
    cfg = TrainConfig.resolve(name, str(run), "quick", rendered=str(data), categories=cats,
                              epochs=s["epochs"], steps_per_epoch=s["steps_per_epoch"],
                              init_steps=s["init_steps"], rendered_per_category=16, workers=0,
                              cache_images=True, seed=k)
    t = time.perf_counter()
    train(cfg, resume=True)
    m = evaluate_run(run, "rendered", data, pictures=False)
    return {"budget": b, "model": name, "trial": k, "seed": k, "commit": code,
            "seconds": round(time.perf_counter() - t, 1), "schedule": s, "threads": threads,
            "mean": m["mean"], "per_category": m["per_category"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budgets", default="300,1000,3000", help="optimiser steps per run, comma-separated")
    ap.add_argument("--trials-longest", type=int, default=3, help="trials at the longest budget (1 elsewhere)")
    ap.add_argument("--models", default="R_E,R_G,C,M_G+")
    ap.add_argument("--categories", default="aeroplane,car,chair,sofa")
    ap.add_argument("--n", type=int, default=1500, help="renders per category")
    ap.add_argument("--work", default="~/.cache/bindelta/learning_curve",
                    help="where the renders and runs are kept (outside the checkout; ~ is expanded)")
    ap.add_argument("--max-minutes", type=float, default=None,
                    help="start no trial expected to end later than this many minutes after the start "
                         "(by the seconds per step of the trials already in)")
    ap.add_argument("--jobs", type=int, default=1,
                    help="trials at once, each in its own process with cores / jobs torch threads (on this "
                         "project's 2-core CPU two 1-thread trials each step about as fast as one 2-thread "
                         "trial alone: benchmarks/results/learning_curve.md, per trial)")
    ap.add_argument("--report-only", action="store_true",
                    help="train nothing: rewrite the report from the trials already in the results file")
    args = ap.parse_args()
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: give 1 or more trials at once")
    budgets = sorted(int(b) for b in args.budgets.split(","))
    names = args.models.split(",")
    cats = args.categories.split(",")
    work = Path(args.work).expanduser()
    t0 = time.perf_counter()
    data = work / "data"
    run_render_job(RenderConfig(categories=cats, n=args.n, size=64, seed=0, shard_size=min(args.n, 1000),
                                out=data, workers=min(os.cpu_count() or 1, 16)), progress_bar=False)
    fingerprint = data_fingerprint(data, cats)
    previous_file = RESULTS / "learning_curve.json"
    previous = json.loads(previous_file.read_text()) if previous_file.is_file() else None
    records, before, commits = kept_trials(previous, fingerprint)
    if previous and not records:
        print(f"note: {previous_file} holds no trials on these renders (fingerprint {fingerprint}): starting over",
              flush=True)
    refs = previous.get("references") if records else None
    if not args.report_only:
        commits = commits + [commit()]
    # the command that made the trials (a report-only invocation keeps the last one's)
    cmd = (previous["command"] if args.report_only and records and previous.get("command")
           else " ".join([Path(sys.executable).name, *sys.argv]))

    def elapsed() -> float:  # a report-only invocation adds no time
        return before + (0.0 if args.report_only else time.perf_counter() - t0)

    # the plan: every budget's models, the longest budget's trials last, so that each session adds whole columns
    plan = [(b, n, k) for b in budgets for k in range(args.trials_longest if b == budgets[-1] else 1) for n in names]
    have = {(r["budget"], r["model"], r["trial"]) for r in records}
    todo = [] if args.report_only else [c for c in plan if c not in have]
    threads = max(1, (os.cpu_count() or 1) // args.jobs)
    # a trial a process (spawned, so that each sets its own torch threads before any work)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=context) as pool:
        running: dict = {}
        while todo or running:
            while todo and len(running) < args.jobs:
                b, name, k = todo[0]
                s = schedule(name, b)
                if args.max_minutes is not None and records:
                    per_step = sum(r["seconds"] for r in records) / sum(r["schedule"]["total"] for r in records)
                    if time.perf_counter() - t0 + per_step * s["total"] > 60 * args.max_minutes:
                        print(f"stopping: {b} steps {name} trial {k} (about {per_step * s['total'] / 60:.0f} minutes) "
                              f"would end after --max-minutes {args.max_minutes:g}", flush=True)
                        todo = []
                        break
                todo.pop(0)
                running[pool.submit(run_trial, b, name, k, s, str(work), cats, threads, commits[-1])] = (b, name, k)
            if not running:
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                b, name, k = running.pop(fut)
                rec = fut.result()
                refs = refs or references(work / f"steps-{b}" / name / f"trial-{k}", "rendered")
                records.append(rec)
                print(f"{b} steps {name} trial {k}: MedErr {rec['mean']['mederr_deg']:.2f} "
                      f"Acc {rec['mean']['acc']:.4f} ({rec['seconds']:.0f} s, {threads} threads)", flush=True)
                write(args, records, refs, budgets, plan, elapsed(), commits, fingerprint, cmd)
    if not records:  # an earlier file on other renders is replaced only by a trial on these
        print(f"no trial on these renders yet: {previous_file} is left as it is", flush=True)
        return
    write(args, records, refs, budgets, plan, elapsed(), commits, fingerprint, cmd)


if __name__ == "__main__":
    main()
