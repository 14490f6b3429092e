"""How much a trained model tells an object's front from its back by colour rather than shape.

    .venv/bin/python benchmarks/one_colour.py --checkpoint runs/transfer/M_G+ [--work runs/one_colour]
                                              [--n 150] [--size 128] [--results benchmarks/results]
                                              [--name one_colour]

Renders the library's models of every category at every azimuth (``--viewpoints
azimuth``: azimuth uniform, elevation -5..35, theta N(0, 6)), ground-truth box crops over the
SUN photos of ../shared/reference/backgrounds when that folder is here (procedural backgrounds
otherwise), twice with the same seed and so the same poses: as the library colours them
(``--materials as-is``: the generator's part colours, lamps, glass and screens) and in one
colour (``--materials random --single-colour 1``: every part one grey or one colour, no
texture, as a CAD file without materials renders). It evaluates the checkpoint on both and
writes ``RESULTS/NAME.{md,json}``: per category, over the held-out models' renders (30 of each
category's 100 models), MedErr and the flip share (errors above 150 degrees) side by side.

Why (issue 23): a third of the real models tried render in one colour (ModelNet's .off files,
the OpenMATERIAL coupe, Quaternius' grey buses), and they are among those read from the wrong
end. A category whose flips rise in one colour reads its ends from its colours (a car's
headlights and tail lights), not from its shape. The renders resume; the evaluation is redone.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from provenance import commit, machine  # noqa: E402
from real_cad import REFERENCE, render  # noqa: E402

#: the two renderings: name -> render options (the same seed: the same models and poses)
COLOURINGS = {"as the library colours them": {"materials": "as-is"},
              "one colour": {"materials": "random", "single_colour": 1.0}}


def measure(checkpoint: Path, work: Path, n: int, size: int) -> dict:
    """{colouring: {category: {"mederr_deg", "flip", "n"}}} of the checkpoint on both renderings."""
    from bindelta import CATEGORIES
    from bindelta.evaluate.evaluator import evaluate_run

    out = {}
    photos = REFERENCE / "backgrounds"
    for k, (name, materials) in enumerate(COLOURINGS.items()):
        # the held-out library models of every category at every azimuth (resumable)
        data = render(work / f"test-{'as-is' if k == 0 else 'one-colour'}-{size}px", CATEGORIES, n, size, seed=1,
                      crop="box", viewpoints="azimuth", backgrounds=str(photos) if photos.is_dir() else None,
                      **materials)
        m = evaluate_run(checkpoint, "rendered", data, out=work / f"eval-{data.name}", models="test",
                         pictures=False, overwrite=True)
        out[name] = {c: {key: v[key] for key in ("mederr_deg", "flip", "n")} for c, v in m["per_category"].items()}
    return out


def write(results: Path, name: str, checkpoint: Path, figures: dict, n: int, size: int, note: str) -> None:
    cats = list(next(iter(figures.values())))
    a, b = COLOURINGS
    rows = [f"| {c} | {figures[a][c]['mederr_deg']:.1f} | {100 * figures[a][c]['flip']:.0f}% | "
            f"{figures[b][c]['mederr_deg']:.1f} | {100 * figures[b][c]['flip']:.0f}% |" for c in cats]
    mean = {k: sum(figures[k][c]["mederr_deg"] for c in cats) / len(cats) for k in figures}
    lines = [
        "# Colour or shape: the held-out library in its colours and in one colour",
        "",
        f"Command: `python benchmarks/one_colour.py --checkpoint {checkpoint} --n {n} --size {size}`",
        "",
        f"Commit: {commit()}",
        "",
        f"Machine: {machine()}",
        "",
        *([note, ""] if note else []),
        f"The library's held-out models of each category: of {n} renders a category over its 100 models, the "
        f"{figures[a][cats[0]]['n']} renders of its 30 held-out models; every azimuth, box crops, the same poses in both "
        "columns. flip: the share of errors above 150 degrees.",
        "",
        f"| category | MedErr, {a} | flip | MedErr, {b} | flip |",
        "|---|---|---|---|---|",
        *rows,
        f"| mean | {mean[a]:.2f} | | {mean[b]:.2f} | |",
        "",
    ]
    results.mkdir(parents=True, exist_ok=True)
    (results / f"{name}.md").write_text("\n".join(lines))
    (results / f"{name}.json").write_text(json.dumps({"checkpoint": str(checkpoint), "n": n, "size": size,
                                                      "commit": commit(), "note": note, "per_category": figures,
                                                      "mean_mederr_deg": mean}, indent=1) + "\n")
    print("\n".join(lines))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", type=Path, required=True, help="a trained run (bindelta train --out)")
    p.add_argument("--work", type=Path, default=Path("runs/one_colour"))
    p.add_argument("--n", type=int, default=150, help="renders per category")
    p.add_argument("--size", type=int, default=128, help="the size the checkpoint was trained at")
    p.add_argument("--results", type=Path, default=HERE / "results")
    p.add_argument("--name", default="one_colour")
    p.add_argument("--note", default="", help="a line for the header")
    a = p.parse_args(argv)
    write(a.results, a.name, a.checkpoint, measure(a.checkpoint, a.work, a.n, a.size), a.n, a.size, a.note)


if __name__ == "__main__":
    main()
