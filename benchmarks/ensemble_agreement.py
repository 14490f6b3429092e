"""Where an ensemble's members disagree, which of them the pool follows: per real model, its
renders by how many of two members read them above 45 degrees, and how many of each the
ensemble reads above 45.

    .venv/bin/python benchmarks/ensemble_agreement.py --data runs/s0 --sets real-prior real-azimuth \\
        --members runs/s0/M_G+ runs/s1/M_G+ --ensemble runs/ens01/M_G+ --suffix -mirror \\
        --name transfer_earlier/ensemble_seeds01_agreement [--results benchmarks/results]

Reads ``RUN/eval-SET{suffix}/predictions.jsonl`` of each (the first trial; ``bindelta eval``'s
lines) and the models of ``DATA/test-SET`` (bindelta render's labels). If the members' wrong
readings were noise, the pool would side with the member that is right; if the wrong member is
the surer one, the pool follows it. Writes ``RESULTS/NAME.{md,json}``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from provenance import command_line  # noqa: E402
from transfer_summary import FRONTED, TARGET_MODEL, first_trial  # noqa: E402

GROUPS = ("both", "one", "neither")  # how many of the two members read a render above TARGET_MODEL


def agreement(members: list[dict], ensemble: dict, model_of: dict) -> dict:
    """{model: {group: [renders, of them above 45 pooled]}} of the renders both members and the
    ensemble answered (``members``, ``ensemble``: {render id: error in degrees})."""
    out: dict = {}
    for rid, err in ensemble.items():
        if rid not in model_of or any(rid not in m for m in members):
            continue
        group = GROUPS[2 - sum(m[rid] > TARGET_MODEL for m in members)]  # two members
        counts = out.setdefault(model_of[rid], {g: [0, 0] for g in GROUPS})[group]
        counts[0] += 1
        counts[1] += err > TARGET_MODEL
    return out


def errors(run: Path, test: str) -> dict:
    """{render id: error in degrees} of RUN/eval-TEST (its first trial); exits when it is missing."""
    lines = first_trial(run, test)
    if not lines:
        sys.exit(f"{run / ('eval-' + test)}: no predictions.jsonl (run bindelta eval --out there first)")
    return {p["id"]: p["error_deg"] for p in lines}


def main() -> None:
    from bindelta.data.rendered import load_rendered

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="the work folder whose test-SET renders were evaluated")
    ap.add_argument("--sets", nargs="+", default=["real-prior", "real-azimuth"])
    ap.add_argument("--members", nargs=2, required=True, help="the two members' run folders")
    ap.add_argument("--ensemble", required=True, help="the run folder holding the ensemble's evaluations")
    ap.add_argument("--suffix", default="-mirror", help="the evaluations' folder suffix (-mirror: --tta mirror)")
    ap.add_argument("--name", required=True)
    ap.add_argument("--results", default=str(HERE / "results"))
    args = ap.parse_args()
    command = command_line()
    lines = [f"# Where two members disagree, which one the ensemble follows: {args.name}", "",
             f"Command: `{command}`", "",
             f"Renders of each real model with a distinct front: read above {TARGET_MODEL:g} degrees by both members, "
             "by one or by neither, and of them how many the ensemble reads above it.", "",
             "| set | model | both | pooled above | one | pooled above | neither | pooled above |",
             "|---|---|---|---|---|---|---|---|"]
    table = {}
    for s in args.sets:
        test = s + args.suffix
        renders = load_rendered(Path(args.data) / f"test-{s}")
        model_of, cat_of = {r.id: r.model_id for r in renders}, {r.model_id: r.category for r in renders}
        got = agreement([errors(Path(m), test) for m in args.members], errors(Path(args.ensemble), test), model_of)
        table[s] = {m: v for m, v in sorted(got.items()) if cat_of[m] in FRONTED}
        lines += [f"| {s} | {m} | " + " | ".join(f"{v[g][0]} | {v[g][1]}" for g in GROUPS) + " |"
                  for m, v in table[s].items()]
    results = Path(args.results)
    (results / f"{args.name}.md").parent.mkdir(parents=True, exist_ok=True)
    (results / f"{args.name}.md").write_text("\n".join(lines) + "\n")
    (results / f"{args.name}.json").write_text(json.dumps({"command": command, "groups": GROUPS, "table": table},
                                                          indent=1) + "\n")
    print("\n".join(lines) + f"\nwrote {results / args.name}.md and .json")


if __name__ == "__main__":
    main()
