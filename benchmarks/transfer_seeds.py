"""A lever judged over training seeds: ``make transfer``'s summaries of a recipe and of a
change to it, seed by seed, with the means over the seeds and a rule's verdict.

    .venv/bin/python benchmarks/transfer_seeds.py --name NAME \\
        --recipe transfer.json transfer_seed1.json ... --lever lever.json lever_seed1.json ... \\
        [--real-margin 0.5] [--held-out-margin 0.3] [--note "..."] [--results benchmarks/results] \
        [--recipe-labels 0 1 ... --lever-labels 0 1 ...]

Each file is a ``benchmarks/transfer_summary.py`` JSON (a path, or a name under --results),
the i-th of --recipe and of --lever at the same training seed (or, with the labels, any
pairing the rule is written for: an ensemble of seeds 0 and 1 twice as the lever, against
seed 0 and seed 1 as the recipe, judges the ensemble against its members' mean). A single run's figure for one
real model moves by tens of degrees between seeds (docs/synthetic-to-real.md), so a lever is
judged here on all of them. Per run, from the evaluations the summary's tables give (with
``--tta mirror``: the pooled ones), and the image alone beside them:

* the held-out library's mean MedErr (degrees) over its categories;
* the real-CAD set's means at the library's viewpoint prior and at every azimuth (over the
  categories it covers, each counted once), and the mean of the two;
* the cases of a real model with a distinct front above 45 degrees (issue 23's second target):
  one case per model and distribution, the real-CAD sets' models of the fronted categories
  (transfer_summary.FRONTED; every model of ../shared/reference/real_cad in those categories
  names its front) and the ShapeNet chair.

The rule (written before the lever's runs, as each of the docs' decisions): adopt the lever
when, over the seeds, it has fewer cases above 45 than the recipe, the mean over the seeds of
its two real-CAD means is at most the recipe's plus ``--real-margin``, and its held-out
library's mean over the seeds is at most the recipe's plus ``--held-out-margin``. Writes
``RESULTS/NAME.{md,json}``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from provenance import command_line  # noqa: E402
from transfer_summary import FRONTED, TARGET_MODEL  # noqa: E402

CHAIR_SETS = {"real-chair-prior": "prior", "real-chair-azimuth": "every azimuth"}
#: the figures averaged over the seeds: {key: the summary's set whose mean MedErr it is}
MEANS = {"held_out": "held-out-library", "real_prior": "real-prior", "real_azimuth": "real-azimuth"}


def means(sets: dict) -> dict:
    """The held-out library's and the two real-CAD sets' mean MedErr of one evaluation's sets."""
    return {key: sets[s]["mean"]["mederr_deg"] for key, s in MEANS.items()}


def figures(r: dict) -> dict:
    """One model's figures from a summary's ``results[model]`` (its sets, as the tables give them)."""
    out = means(r)
    cases = []
    for s, where in (("real-prior", "prior"), ("real-azimuth", "every azimuth")):
        cases += [f"{m} ({where}, {v['mederr_deg']:.1f})" for m, v in sorted(r[s]["per_model"].items())
                  if v["category"] in FRONTED and v["mederr_deg"] > TARGET_MODEL]
    cases += [f"the ShapeNet chair ({where}, {r[s]['mean']['mederr_deg']:.1f})" for s, where in CHAIR_SETS.items()
              if s in r and r[s]["mean"]["mederr_deg"] > TARGET_MODEL]
    out.update(real_both=(out["real_prior"] + out["real_azimuth"]) / 2, cases_above_45=cases)
    if r.get("image_alone"):
        out["image_alone"] = means(r["image_alone"])
    return out


def read(name: str, results: Path, model: str) -> dict:
    """The figures of one summary file, found as given or under ``results``."""
    path = Path(name) if Path(name).is_file() else results / name
    if not path.is_file():
        sys.exit(f"{name}: no such summary (give a benchmarks/transfer_summary.py JSON, a path or a name under {results})")
    d = json.loads(path.read_text())
    if model not in d.get("results", {}):
        sys.exit(f"{path}: holds no results of {model} (its models: {', '.join(d.get('results', {})) or 'none'})")
    missing = [t for t in MEANS.values() if t not in d["results"][model]]
    if missing:
        sys.exit(f"{path}: has no {', '.join(missing)} figures (make transfer without ../shared/reference?): "
                 f"give summaries of runs with the real-CAD sets")
    return {"file": str(path.relative_to(results)) if path.is_relative_to(results) else str(path),
            **figures(d["results"][model])}


def judge(recipe: list[dict], lever: list[dict], real_margin: float, held_out_margin: float) -> dict:
    """The means over the seeds of each side and the rule's three tests."""
    def mean(runs, key):
        return sum(r[key] for r in runs) / len(runs)

    sides = {side: {**{k: mean(runs, k) for k in (*MEANS, "real_both")},
                    "cases_above_45": sum(len(r["cases_above_45"]) for r in runs)}
             for side, runs in (("recipe", recipe), ("lever", lever))}
    rec, lev = sides["recipe"], sides["lever"]
    tests = {"fewer cases above 45": lev["cases_above_45"] < rec["cases_above_45"],
             f"real CAD within {real_margin:g}": lev["real_both"] <= rec["real_both"] + real_margin,
             f"held-out library within {held_out_margin:g}": lev["held_out"] <= rec["held_out"] + held_out_margin}
    return {"means": sides, "tests": tests, "adopt": all(tests.values())}


def markdown(name: str, recipe: list[dict], lever: list[dict], verdict: dict, note: str,
             command: str = "python benchmarks/transfer_seeds.py", labels: dict | None = None) -> str:
    """The per-seed table, the means, the rule's tests and the cases above 45 (``labels``: per
    side, each row's seed label; the row's index by default)."""
    labels = labels or {}
    rows = {side: list(zip(labels.get(side) or [str(i) for i in range(len(runs))], runs))
            for side, runs in (("recipe", recipe), ("lever", lever))}
    lines = [f"# A lever over training seeds: {name}", "", f"Command: `{command}`", ""]
    lines += ([note, ""] if note else []) + [
        "Mean MedErr in degrees from each summary's tables (with --tta mirror: pooled); image alone in brackets.", "",
        "| run | seed | summary | held-out library | real CAD, prior | real CAD, every azimuth | mean of the two | "
        f"distinct-front cases above {TARGET_MODEL:g} |", "|---|---|---|---|---|---|---|---|"]
    for side, runs in rows.items():
        for seed, r in runs:
            a = r.get("image_alone", {})
            br = {k: f" ({a[k]:.2f})" if k in a else "" for k in MEANS}
            lines.append(f"| {side} | {seed} | {r['file']} | {r['held_out']:.2f}{br['held_out']} | "
                         f"{r['real_prior']:.2f}{br['real_prior']} | {r['real_azimuth']:.2f}{br['real_azimuth']} | "
                         f"{r['real_both']:.2f} | {len(r['cases_above_45'])} |")
    for side, m in verdict["means"].items():
        over = f"{len(recipe)} {'runs' if labels else 'seeds'}"
        lines.append(f"| {side}, mean over {over} | | | {m['held_out']:.2f} | {m['real_prior']:.2f} | "
                     f"{m['real_azimuth']:.2f} | {m['real_both']:.2f} | {m['cases_above_45']} |")
    lines += ["", "The rule: " + "; ".join(f"{t}: {'yes' if ok else 'no'}" for t, ok in verdict["tests"].items())
              + f". Verdict: {'adopt' if verdict['adopt'] else 'not adopted'}.", "", "The cases above 45:", ""]
    for side, runs in rows.items():
        for seed, r in runs:
            lines.append(f"- {side}, seed {seed}: {', '.join(r['cases_above_45']) or 'none'}")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", required=True, help="the results files' name: RESULTS/NAME.{md,json}")
    ap.add_argument("--recipe", nargs="+", required=True, help="the recipe's summaries, one a training seed")
    ap.add_argument("--lever", nargs="+", required=True, help="the lever's summaries at the same seeds, in order")
    ap.add_argument("--model", default="M_G+")
    ap.add_argument("--real-margin", type=float, default=0.5)
    ap.add_argument("--held-out-margin", type=float, default=0.3)
    ap.add_argument("--note", default="")
    ap.add_argument("--results", default=str(HERE / "results"))
    ap.add_argument("--recipe-labels", nargs="+", help="each --recipe row's seed label (default: its index)")
    ap.add_argument("--lever-labels", nargs="+", help="each --lever row's seed label, e.g. 0+1 for an ensemble")
    args = ap.parse_args()
    if len(args.recipe) != len(args.lever):
        sys.exit(f"--recipe has {len(args.recipe)} summaries and --lever {len(args.lever)}: give one of each a seed")
    for flag, given, n in (("--recipe-labels", args.recipe_labels, len(args.recipe)),
                           ("--lever-labels", args.lever_labels, len(args.lever))):
        if given is not None and len(given) != n:
            sys.exit(f"{flag} has {len(given)} labels for {n} summaries: give one a summary")
    results = Path(args.results).resolve()
    recipe = [read(f, results, args.model) for f in args.recipe]
    lever = [read(f, results, args.model) for f in args.lever]
    verdict = judge(recipe, lever, args.real_margin, args.held_out_margin)
    command = command_line()
    labels = {side: v for side, v in (("recipe", args.recipe_labels), ("lever", args.lever_labels)) if v}
    md = markdown(args.name, recipe, lever, verdict, args.note, command, labels)
    results.mkdir(parents=True, exist_ok=True)
    (results / f"{args.name}.md").write_text(md)
    (results / f"{args.name}.json").write_text(json.dumps(
        {"command": command, "note": args.note, "model": args.model,
         "margins": {"real": args.real_margin, "held_out": args.held_out_margin},
         "labels": labels, "recipe": recipe, "lever": lever, **verdict}, indent=1) + "\n")
    print(md + f"wrote {results / args.name}.md and .json")


if __name__ == "__main__":
    main()
