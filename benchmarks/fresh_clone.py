"""`make demo` or `make test` on a fresh clone of this checkout's HEAD, timed, into a results file.

    .venv/bin/python benchmarks/fresh_clone.py demo    # writes benchmarks/results/demo.json (and demo/)
    .venv/bin/python benchmarks/fresh_clone.py test    # writes benchmarks/results/suite.json

Clones HEAD into a temporary folder beside this checkout (so that `../shared`, when the
development checkout has it, is *not* beside the clone: a fresh clone as a user or CI
without it has it), runs the Make target there with the wall time measured from outside
(the venv's install and the library build included), and writes what it printed last
and, for `demo`, the README's table: the mean MedErr and Acc_pi/6 of M_G+ and R_G on the
held-out models' renders beside the two references of `bindelta report` (the best
image-independent guess and a random rotation), read from the clone's `runs/demo/`.
The clone is removed afterwards (`--keep` keeps it). Run it on an idle machine: the
times are wall times.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import commit, machine  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"


def demo_table(clone: Path) -> dict:
    """{row: {"mederr_deg", "acc"}} of the demo's report: M_G+, R_G and the two references."""
    demo = clone / "runs" / "demo"
    rows = {}
    for name in ("M_G+", "R_G"):
        mean = json.loads((demo / name / "eval-rendered" / "metrics.json").read_text())["mean"]
        rows[name] = {"mederr_deg": round(mean["mederr_deg"], 2), "acc": round(mean["acc"], 3)}
    # the references as report.md states them (its margin lines: "... against C for the best
    # image-independent guess ... and R for a random rotation; mean Acc_pi/6 a against c and r.")
    report = (demo / "report.md").read_text()
    m = re.search(r"against (\d+(?:\.\d+)?) for the best image-independent guess .*? and (\d+(?:\.\d+)?) for a random rotation; "
                  r"mean Acc_pi/6 [\d.]+ against (\d+(?:\.\d+)?) and (\d+(?:\.\d+)?)", report)
    if not m:
        sys.exit(f"{demo / 'report.md'}: no reference line found")
    rows["the best image-independent guess"] = {"mederr_deg": float(m.group(1)), "acc": float(m.group(3))}
    rows["a uniformly random rotation"] = {"mederr_deg": float(m.group(2)), "acc": float(m.group(4))}
    for name in ("M_G+", "R_G"):
        shutil.copy(demo / name / "eval-rendered" / "metrics.json", RESULTS / "demo" / f"{name}.metrics.json")
        if (demo / name / "eval-rendered" / "training.png").is_file():
            shutil.copy(demo / name / "eval-rendered" / "training.png", RESULTS / "demo" / f"{name}.training.png")
        shutil.copy(demo / name / "metrics.jsonl", RESULTS / "demo" / f"{name}.metrics.jsonl")  # the curves' data
    if (RESULTS / "demo" / "M_G+.training.png").is_file():  # the picture of docs/training.md
        shutil.copy(RESULTS / "demo" / "M_G+.training.png", ROOT / "docs" / "img" / "training.png")
    shutil.copy(demo / "report.md", RESULTS / "demo" / "report.md")
    return rows


def validation_share(run: Path) -> dict:
    """What validating during training cost a run of the demo: its validations' seconds
    against its epochs' (both from RUN/metrics.jsonl), and the validation MedErr in order."""
    lines = [json.loads(li) for li in (run / "metrics.jsonl").read_text().splitlines() if li.strip()]
    vals = [li for li in lines if "val" in li]
    train_s = sum(li["seconds"] for li in lines if li.get("epoch_end"))
    val_s = sum(v["seconds"] for v in vals)
    return {"validations": len(vals), "validation_seconds": round(val_s, 1), "training_seconds": round(train_s, 1),
            "validation_share": round(val_s / max(train_s + val_s, 1e-9), 3),
            "validation_mederr_deg": [round(v["mederr_deg"], 2) for v in vals]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("target", choices=["demo", "test"])
    ap.add_argument("--keep", action="store_true", help="keep the clone (its path is printed)")
    args = ap.parse_args()
    head = commit()
    if "uncommitted" in head:
        print(f"note: {head}; the clone has HEAD only", file=sys.stderr)
    clone = Path(tempfile.mkdtemp(prefix="bindelta-fresh-", dir=ROOT.parent)) / "bindelta"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    t0 = time.perf_counter()
    run = subprocess.run(["make", args.target], cwd=clone, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    tail = run.stdout.strip().splitlines()[-15:]  # (pytest's summary is its stdout's last line)
    errors = run.stderr.strip().splitlines()[-15:] if run.returncode else []
    record = {"target": f"make {args.target}", "returncode": run.returncode, "wall_seconds": round(wall, 1),
              "wall": f"{int(wall // 60)} min {wall % 60:.0f} s", "commit": head.split()[0],
              "machine": machine(), "date": time.strftime("%Y-%m-%d"),
              "command": f"benchmarks/fresh_clone.py {args.target}", "last_lines": tail, "stderr_tail": errors}
    if args.target == "test":
        summary = next((li for li in reversed(tail) if re.search(r"\d+ passed", li)), "")
        record["summary"] = summary.strip("= ")
        for key in ("passed", "skipped", "failed"):
            m = re.search(rf"(\d+) {key}", summary)
            record[key] = int(m.group(1)) if m else 0
        m = re.search(r"in ([\d.]+)s", summary)
        record["suite_seconds"] = float(m.group(1)) if m else None
    elif run.returncode == 0:
        (RESULTS / "demo").mkdir(parents=True, exist_ok=True)
        record["table"] = demo_table(clone)
        record["validation"] = {name: validation_share(clone / "runs" / "demo" / name) for name in ("M_G+", "R_G")}
    name = "demo" if args.target == "demo" else "suite"
    (RESULTS / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps(record, indent=1))
    if args.keep:
        print(f"clone kept at {clone}")
    else:
        shutil.rmtree(clone.parent, ignore_errors=True)
    sys.exit(run.returncode)


if __name__ == "__main__":
    main()
