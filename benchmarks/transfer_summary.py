"""The figures of ``make transfer``: synthetic to real on every category, per model, at two
viewpoint distributions.

    .venv/bin/python benchmarks/transfer_summary.py [--work runs/transfer] [--models "M_G+"]
                                                    [--results benchmarks/results]

Reads what ``make transfer`` evaluated (``WORK/{model}/eval-{set}/metrics.json``, the sets
``held-out-library``, ``real-prior``, ``real-azimuth``, ``real-chair-prior`` and
``real-chair-azimuth``) and writes ``RESULTS/transfer.{md,json}``:

* per category: the held-out library's MedErr, and the real-CAD set's MedErr and flip share
  (errors above 150 degrees) at the library's viewpoint prior and at every azimuth alike,
  with the mean over the categories the real set covers (the paper's mean: every category
  counts once, symmetric ones too);
* per real model: the same, and whether it has a distinct front (its ``source.txt`` frame
  line names one, and its category is one with a front: car, bus, train, aeroplane,
  motorbike, bicycle, sofa, chair);
* the ShapeNet chair at both distributions;
* the references (the best image-independent guess and a random rotation) on each set;
* issue 23's targets (mean MedErr <= 25 at both distributions, no model with a distinct
  front above 45) as measured, met or not;
* the command, the commit, the machine, and the wall time from ``WORK/.started`` (written
  by ``make transfer`` when it began) to the newest evaluation.

With ``--tta mirror`` the tables are those of the evaluations with ``bindelta eval --tta
mirror`` (``WORK/{model}/eval-{set}-mirror``: each image and its mirror image pooled), and a
table of the per-category figures without it (the paper's prediction from the image alone)
stands beside them.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from provenance import commit  # noqa: E402
#: categories whose objects have a distinct front (issue 23, point 4)
FRONTED = ("car", "bus", "train", "aeroplane", "motorbike", "bicycle", "sofa", "chair")
TARGET_MEAN, TARGET_MODEL = 25.0, 45.0
SETS = ("held-out-library", "real-prior", "real-azimuth", "real-chair-prior", "real-chair-azimuth")


def has_front(model_path: str | None, category: str) -> bool:
    """A distinct front: a fronted category and a frame that names a front (not ``none``)."""
    from bindelta.assets.loaders import frame_file

    if category not in FRONTED:
        return False
    stated = frame_file(Path(model_path)) if model_path else None
    return stated is None or not stated[1].endswith(",none")


def model_paths(data: Path) -> dict:
    """{model id: its file} from the test set's manifests."""
    out = {}
    for manifest in sorted(data.glob("*/manifest.json")):
        for mid, entry in json.loads(manifest.read_text()).get("models", {}).items():
            out[mid] = entry.get("path")
    return out


def summarise_model(work: Path, model: str, suffix: str = "") -> dict:
    """{set: its figures} of RUN/eval-{set}{suffix} (suffix "-mirror": with --tta mirror)."""
    from bindelta.evaluate.report import references, run_training_rotations

    run = work / model
    out = {}
    training = run_training_rotations(run)  # read once: every test set's references use it
    for s in SETS:
        path = run / f"eval-{s}{suffix}" / "metrics.json"
        if not path.is_file():
            continue
        m = json.loads(path.read_text())
        refs = references(run, s + suffix, training)
        out[s] = {"mean": m["mean"], "per_category": m["per_category"], "per_model": m.get("per_model", {}),
                  "references": {k: v["mean"] for k, v in refs.items()}, "written": path.stat().st_mtime}
    return out


def first_trial(run: Path, test: str) -> list[dict]:
    """The first trial's lines of RUN/eval-TEST/predictions.jsonl (none when it is missing)."""
    path = run / f"eval-{test}" / "predictions.jsonl"
    if not path.is_file():
        return []
    return [p for p in map(json.loads, path.read_text().splitlines()) if p.get("trial", 0) == 0]


QUARTERS = ("front", "right", "back", "left")  # the true azimuth's quarter: 315-45, 45-135, 135-225, 225-315


def quarter_of(azimuth: float) -> str:
    """The QUARTERS name of an azimuth in degrees (0 = seen from the front)."""
    return QUARTERS[int(((float(azimuth) + 45.0) % 360.0) // 90.0)]


def flip_analysis(run: Path, test: str) -> dict:
    """What the flipped predictions (error > 150 degrees) of a test set have in common, per
    category: how many, the true azimuth's quarter (front 315-45, right 45-135, back
    135-225, left 225-315; azimuth 0 = seen from the front), and how often one of the
    top-k hypotheses (M_G+'s bins after their deltas) lies within 30 degrees of the truth."""
    from bindelta import geometry as g
    from bindelta.evaluate.metrics import FLIP_THRESHOLD_DEG

    out: dict = {}
    for p in first_trial(run, test):
        c = out.setdefault(p["category"], {"n": 0, "flips": 0, "quarters": dict.fromkeys(QUARTERS, 0), "topk_right": 0})
        c["n"] += 1
        if p["error_deg"] <= FLIP_THRESHOLD_DEG:
            continue
        c["flips"] += 1
        R_true = np.asarray(p["rotation_gt"])
        c["quarters"][quarter_of(g.rotation_to_viewpoint(R_true)[0])] += 1
        tops = p.get("top_k", {}).get("rotations", [])
        if any(np.degrees(g.geodesic_distance(np.asarray(R), R_true)) < 30.0 for R in tops):
            c["topk_right"] += 1
    return out


def end_analysis(run: Path, test: str, data: Path) -> dict:
    """{real model: {n, right, wrong, across, quarters}}: of its renders in ``data`` (the test
    set's labels give each image's model), how many M_G+ reads with its azimuth within 45
    degrees of the truth (the right end), within 45 degrees of the truth's half turn (the
    wrong end: the object seen front for back) and in between (across); the first trial of
    RUN/eval-TEST/predictions.jsonl. ``quarters`` holds the same counts per quarter of the
    true azimuth (QUARTERS; azimuth 0 = seen from the front), which says from where the
    wrong end is seen. Tells a front-back confusion, which an error of 150 degrees or more
    counts only in part, from an object that is not read at all."""
    from bindelta import geometry as g
    from bindelta.data.rendered import load_rendered

    if not data.is_dir():
        return {}
    model_of = {r.id: r.model_id for r in load_rendered(data)}
    out: dict = {}
    for p in first_trial(run, test):
        mid = model_of.get(p["id"])
        if mid is None:
            continue
        c = out.setdefault(mid, {"n": 0, "right": 0, "wrong": 0, "across": 0,
                                 "quarters": {q: {"n": 0, "right": 0, "wrong": 0, "across": 0} for q in QUARTERS}})
        a_true = g.rotation_to_viewpoint(np.asarray(p["rotation_gt"]))[0]
        a_pred = g.rotation_to_viewpoint(np.asarray(p["rotation"]))[0]
        off = abs((float(a_pred - a_true) + 180.0) % 360.0 - 180.0)
        end = "right" if off <= 45.0 else "wrong" if off >= 135.0 else "across"
        quarter = c["quarters"][quarter_of(a_true)]
        for counts in (c, quarter):
            counts["n"] += 1
            counts[end] += 1
    return out


def ends_markdown(ends: dict) -> list[str]:
    """The tables of :func:`end_analysis` for the real sets ({test: {model: counts}})."""
    md = ["### Which end each real model is read from", "",
          "Per real model and viewpoint distribution: the share of its renders whose predicted azimuth is "
          "within 45 degrees of the truth (right end), within 45 degrees of the truth's half turn (wrong "
          "end: front for back) or in between (across).", "",
          "| model | prior: right end | wrong end | across | every azimuth: right end | wrong end | across |",
          "|---|---|---|---|---|---|---|"]
    models = sorted(set(ends["real-prior"]) | set(ends["real-azimuth"]))
    for mid in models:
        row = []
        for t in ("real-prior", "real-azimuth"):
            v = ends[t].get(mid)
            row += [fmt(v[k] / v["n"], pct=True) if v else "-" for k in ("right", "wrong", "across")]
        md.append(f"| {mid} | " + " | ".join(row) + " |")
    md += ["", "At every azimuth, from where the wrong end is seen: per quarter of the true azimuth (front "
           "315-45, right 45-135, back 135-225, left 225-315), the renders read from the wrong end / the "
           "renders seen from that quarter.", "",
           "| model | " + " | ".join(QUARTERS) + " |", "|---|" + "---|" * len(QUARTERS)]
    for mid in models:
        v = ends["real-azimuth"].get(mid)
        if v:
            md.append(f"| {mid} | " + " | ".join(f"{v['quarters'][q]['wrong']} / {v['quarters'][q]['n']}"
                                                  for q in QUARTERS) + " |")
    return md + [""]


#: the turns about the object's up axis (degrees) that leave a category's shape as it is:
#: a bottle (a solid of revolution) every turn, a dining table (front-back symmetric) a half turn
SYMMETRIES = {"bottle": np.arange(0.0, 360.0, 1.0), "diningtable": np.array([0.0, 180.0])}


def symmetric_mederr(run: Path, test: str) -> dict:
    """{category: MedErr} of the symmetric categories with each error taken to the nearest
    rotation the shape cannot tell apart (min over R_true Rz(phi), phi in SYMMETRIES): how much
    of their MedErr is the symmetry. A diagnostic, not the paper's metric (which counts it)."""
    from bindelta import geometry as g

    errors: dict = {}
    for p in first_trial(run, test):
        turns = SYMMETRIES.get(p["category"])
        if turns is None:
            continue
        R_pred, R_true = np.asarray(p["rotation"]), np.asarray(p["rotation_gt"])
        Rz = np.stack([g.rot_z(np.radians(t)) for t in turns])
        errors.setdefault(p["category"], []).append(
            float(np.degrees(g.geodesic_distance(np.broadcast_to(R_pred, Rz.shape), R_true @ Rz)).min()))
    return {c: float(np.median(v)) for c, v in errors.items()}


def training_curve(run: Path, every: int = 50) -> list[dict]:
    """The main phase's training losses from RUN/metrics.jsonl, as means over ``every`` steps:
    [{from_step, final_geodesic (radians), cross_entropy, lr (at the block's first step)}]."""
    path = run / "metrics.jsonl"
    if not path.is_file():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    main = [r for r in rows if r.get("phase") == "main" and "final_geodesic" in r]
    out = []
    for i in range(0, len(main), every):
        block = main[i:i + every]
        out.append({"from_step": i, "final_geodesic": round(float(np.mean([r["final_geodesic"] for r in block])), 3),
                    "cross_entropy": round(float(np.mean([r["cross_entropy"] for r in block])), 3),
                    "lr": block[0]["lr"]})
    return out


def fmt(v, spec=".1f", pct=False) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f}%" if pct else format(v, spec)


def markdown(model: str, r: dict, paths: dict, work: Path, suffix: str = "") -> tuple[list[str], dict]:
    """The tables of one trained model (its evaluations RUN/eval-{set}{suffix}), and the targets as measured."""
    from bindelta import CATEGORIES
    from bindelta.evaluate.metrics import SHORT

    lines = [f"## {model}", ""]
    lib, prior, azi = r.get("held-out-library"), r.get("real-prior"), r.get("real-azimuth")
    targets = {}
    if prior and azi:
        cats = [c for c in CATEGORIES if c in prior["per_category"]]
        lines += ["Per category (MedErr in degrees; flip: the share of errors above 150 degrees). The real set's "
                  "means are over the categories it covers, each counted once.", "",
                  "| | " + " | ".join(SHORT.get(c, c) for c in cats) + " | Mean |",
                  "|---|" + "---|" * (len(cats) + 1)]

        def cells(res, key, pct=False):
            return [fmt(res["per_category"].get(c, {}).get(key), pct=pct) for c in cats]

        def mean_over(res, key):
            vals = [res["per_category"][c][key] for c in cats if c in res["per_category"]]
            return sum(vals) / len(vals) if vals else None

        if lib:
            lines.append("| held-out library, prior | " + " | ".join(cells(lib, "mederr_deg")) + " | "
                         + fmt(mean_over(lib, "mederr_deg"), ".2f") + " |")
        for name, res in (("real CAD, prior", prior), ("real CAD, every azimuth", azi)):
            lines.append(f"| {name} | " + " | ".join(cells(res, "mederr_deg")) + " | "
                         + fmt(mean_over(res, "mederr_deg"), ".2f") + " |")
            lines.append(f"| flip, {name} | " + " | ".join(cells(res, "flip", True)) + " | "
                         + fmt(mean_over(res, "flip"), pct=True) + " |")
        if lib:
            every = [c for c in CATEGORIES if c in lib["per_category"]]
            lines += ["", f"The held-out library over all its {len(every)} categories: mean MedErr "
                      f"{lib['mean']['mederr_deg']:.2f}, Acc_pi/6 {lib['mean']['acc']:.3f}, flip "
                      f"{fmt(lib['mean'].get('flip'), pct=True)}; per category: "
                      + ", ".join(f"{SHORT.get(c, c)} {lib['per_category'][c]['mederr_deg']:.1f}" for c in every) + "."]
        lines += ["", "Per real model:", "", "| model | category | distinct front | prior MedErr | flip | "
                  "every azimuth MedErr | flip |", "|---|---|---|---|---|---|---|"]
        worst = []
        for mid, p in sorted(prior["per_model"].items(), key=lambda kv: (kv[1]["category"], kv[0])):
            a = azi["per_model"].get(mid, {})
            front = has_front(paths.get(mid), p["category"])
            lines.append(f"| {mid} | {p['category']} | {'yes' if front else 'no'} | {fmt(p['mederr_deg'])} | "
                         f"{fmt(p['flip'], pct=True)} | {fmt(a.get('mederr_deg'))} | {fmt(a.get('flip'), pct=True)} |")
            if front:
                worst.append((max(p["mederr_deg"], a.get("mederr_deg", 0.0)), mid))
        worst.sort(reverse=True)
        mp, ma = mean_over(prior, "mederr_deg"), mean_over(azi, "mederr_deg")
        targets = {"mean_mederr_prior": mp, "mean_mederr_azimuth": ma,
                   "mean_met": bool(mp <= TARGET_MEAN and ma <= TARGET_MEAN),
                   "fronted_models_above_45": [m for e, m in worst if e > TARGET_MODEL],
                   "worst_fronted": worst[0] if worst else None}
        sym = {name: symmetric_mederr(work / model, t + suffix) for name, t in (("prior", "real-prior"), ("every azimuth", "real-azimuth"))}
        if any(sym.values()):
            lines += ["", "The symmetric categories with each error taken to the nearest rotation their shape cannot tell "
                      "apart (a bottle: any turn about its axis; a dining table: a half turn): "
                      + "; ".join(f"{name}: " + ", ".join(f"{c} {v:.1f}" for c, v in per.items())
                                  for name, per in sym.items() if per)
                      + ". A diagnostic of how much of their MedErr is the symmetry; the paper's metric, in the "
                        "table and the means, counts it."]
            targets["symmetric_mederr"] = sym
        lines += ["", f"Issue 23's targets as measured: mean MedErr {mp:.1f} (prior) and {ma:.1f} (every azimuth) "
                  f"against <= {TARGET_MEAN:g}: {'met' if targets['mean_met'] else 'not met'}; models with a "
                  f"distinct front above {TARGET_MODEL:g} degrees at either distribution: "
                  f"{', '.join(targets['fronted_models_above_45']) or 'none'}.", ""]
    chair = [(s, r[s]) for s in ("real-chair-prior", "real-chair-azimuth") if s in r]
    if chair:
        lines += ["The ShapeNet chair (../shared/reference/shapenet_chair): "
                  + "; ".join(f"{s.replace('real-chair-', '')}: MedErr {fmt(v['mean']['mederr_deg'])}, "
                              f"Acc_pi/6 {fmt(v['mean']['acc'], '.3f')}, flip {fmt(v['mean']['flip'], pct=True)}"
                              for s, v in chair) + ".", ""]
    lines += ["References on the same test sets (mean MedErr / Acc_pi/6 over the set's categories): "
              + "; ".join(f"{s}: best image-independent guess {v['references']['constant']['mederr_deg']:.1f} / "
                          f"{v['references']['constant']['acc']:.3f}, random rotation "
                          f"{v['references']['random']['mederr_deg']:.1f} / {v['references']['random']['acc']:.3f}"
                          for s, v in r.items()) + ".", ""]
    return lines, targets


def tta_markdown(r: dict, plain: dict, tta: str) -> list[str]:
    """The figures with ``--tta`` (r) beside those of the image alone (plain), per category
    and per real model, from the same model's two sets of evaluations."""
    from bindelta import CATEGORIES
    from bindelta.evaluate.metrics import SHORT

    sets = [s for s in ("real-prior", "real-azimuth") if s in r and s in plain]
    if not sets:
        return []
    cats = [c for c in CATEGORIES if c in r[sets[0]]["per_category"]]
    md = [f"### With --tta {tta} and from the image alone", "",
          f"The same model evaluated twice: with `bindelta eval --tta {tta}` (the tables above) and without it (the "
          "paper's prediction, from the image alone). MedErr in degrees; the means over the categories the set "
          "covers.", "",
          "| | " + " | ".join(SHORT.get(c, c) for c in cats) + " | Mean |", "|---|" + "---|" * (len(cats) + 1)]
    for s in sets:
        for name, res in ((f"--tta {tta}", r[s]), ("image alone", plain[s])):
            vals = [res["per_category"].get(c, {}).get("mederr_deg") for c in cats]
            mean = sum(v for v in vals if v is not None) / max(1, sum(v is not None for v in vals))
            md.append(f"| {s.replace('real-', 'real CAD, ').replace('azimuth', 'every azimuth')}, {name} | "
                      + " | ".join(fmt(v) for v in vals) + f" | {mean:.2f} |")
    md += ["", "| model | prior, --tta | prior, image alone | every azimuth, --tta | every azimuth, image alone |",
           "|---|---|---|---|---|"]
    for mid in sorted(r[sets[0]]["per_model"]):
        row = [fmt(res[s]["per_model"].get(mid, {}).get("mederr_deg")) for s in sets for res in (r, plain)]
        md.append(f"| {mid} | " + " | ".join(row) + " |")
    others = [s for s in ("held-out-library", "real-chair-prior", "real-chair-azimuth") if s in r and s in plain]
    if others:
        md += ["", "Mean MedErr with --tta / from the image alone: " + "; ".join(
            f"{s}: {r[s]['mean']['mederr_deg']:.2f} / {plain[s]['mean']['mederr_deg']:.2f}" for s in others) + "."]
    return md + [""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="runs/transfer")
    ap.add_argument("--models", default="M_G+", help="the trained runs under --work, space-separated")
    ap.add_argument("--results", default=str(HERE / "results"))
    ap.add_argument("--tta", default="", help="mirror: the tables of the evaluations with bindelta eval --tta "
                                              "mirror (RUN/eval-SET-mirror), the image-alone figures beside them")
    ap.add_argument("--note", default="", help="a line for the header (e.g. the commit and wall time of a run "
                                               "summarised again later)")
    args = ap.parse_args()
    import torch

    work = Path(args.work)
    suffix = f"-{args.tta}" if args.tta else ""
    results, md = {}, []
    paths = model_paths(work / "test-real-prior")
    newest = 0.0
    for model in args.models.split():
        r = summarise_model(work, model, suffix)
        if not r:
            sys.exit(f"{work / model}: no evaluations{' with --tta ' + args.tta if suffix else ''} "
                     f"(run make transfer first)")
        plain = summarise_model(work, model) if suffix else {}
        newest = max([newest] + [v.pop("written") for v in list(r.values()) + list(plain.values())])
        lines, targets = markdown(model, r, paths, work, suffix)
        md += lines + (tta_markdown(r, plain, args.tta) if suffix else [])
        curve = training_curve(work / model)
        if curve:
            md += ["### Training (the main phase, RUN/metrics.jsonl: means over 50 steps)", "",
                   "| main steps from | final geodesic loss (rad) | cross-entropy | lr at the first step |",
                   "|---|---|---|---|"] + [f"| {c['from_step']} | {c['final_geodesic']:.3f} | {c['cross_entropy']:.3f} | "
                                           f"{c['lr']:.2g} |" for c in curve] + [""]
        flips = {t: flip_analysis(work / model, t + suffix) for t in ("held-out-library", "real-prior", "real-azimuth")}
        md += ["### The flipped predictions (error above 150 degrees)", "",
               "Per category with flips: flips / objects, the true azimuth's quarter of each flip "
               "(front 315-45, right 45-135, back 135-225, left 225-315), and how many flips have a top-3 "
               "hypothesis within 30 degrees of the truth.", "",
               "| test set | category | flips | front | right | back | left | top-3 holds the truth |",
               "|---|---|---|---|---|---|---|---|"]
        for t, per in flips.items():
            for c, v in per.items():
                if v["flips"]:
                    q = v["quarters"]
                    md.append(f"| {t} | {c} | {v['flips']} / {v['n']} | {q['front']} | {q['right']} | {q['back']} | "
                              f"{q['left']} | {v['topk_right']} |")
        md.append("")
        ends = {t: end_analysis(work / model, t + suffix, work / f"test-{t}") for t in ("real-prior", "real-azimuth")}
        if any(ends.values()):
            md += ends_markdown(ends)
        results[model] = {**r, "image_alone": plain or None, "targets": targets, "flips": flips, "ends": ends, "training_curve": curve}
    started = work / ".started"
    seconds = newest - float(started.read_text().strip()) if started.is_file() else None
    machine = (torch.cuda.get_device_name(0) if torch.cuda.is_available()
               else f"{platform.platform()}, {os.cpu_count()} cores, no GPU")
    wall = f"{seconds / 60:.1f} minutes" if seconds is not None else "unknown (no WORK/.started)"
    head = ["# Synthetic to real on every category: make transfer", "",
            "Command: `make transfer` (then `python benchmarks/transfer_summary.py"
            + (f" --tta {args.tta}" if args.tta else "") + "`)", "",
            f"Commit: {commit()}", "", f"Machine: {machine}, torch {torch.__version__}", "",
            f"Wall time of make transfer, from its start to the last evaluation: {wall}", ""] \
        + ([args.note, ""] if args.note else [])
    out = Path(args.results)
    out.mkdir(parents=True, exist_ok=True)
    (out / "transfer.md").write_text("\n".join(head + md))
    (out / "transfer.json").write_text(json.dumps({"command": "make transfer", "commit": commit(), "machine": machine,
                                                   "note": args.note, "tta": args.tta or None,
                                                   "wall_seconds": round(seconds, 1) if seconds else None,
                                                   "results": results}, indent=1) + "\n")
    print("\n".join(head + md))
    print(f"wrote {out / 'transfer.md'} and {out / 'transfer.json'}")


if __name__ == "__main__":
    main()
