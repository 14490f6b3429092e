"""The benchmark scripts' own bookkeeping (benchmarks/): what makes their results resumable.

benchmarks/learning_curve.py keeps its per-trial results in benchmarks/results/learning_curve.json
as the state a later session resumes from: trials on the same renders are kept, trials on other
renders (another library or recipe) are dropped, several trials of a cell are combined as
bindelta eval combines --trials.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import learning_curve  # noqa: E402


def _record(budget, model, trial, mederr, acc):
    per_cat = {c: {"n": 10, "mederr_deg": mederr + d, "acc": acc, "flip": 0.1} for c, d in (("car", -1.0), ("chair", 1.0))}
    return {"budget": budget, "model": model, "trial": trial, "seed": trial, "commit": "abc1234", "seconds": 60.0,
            "schedule": {"total": budget}, "mean": {"mederr_deg": mederr, "acc": acc, "flip": 0.1},
            "per_category": per_cat}


def _manifest(folder: Path, category: str, shas: list[str]) -> None:
    (folder / category).mkdir(parents=True)
    (folder / category / "manifest.json").write_text(json.dumps({"shards": [{"sha256": s} for s in shas]}))


def test_the_data_fingerprint_follows_every_shards_bytes(tmp_path):
    _manifest(tmp_path / "a", "car", ["11", "22"])
    _manifest(tmp_path / "b", "car", ["11", "23"])
    fa = learning_curve.data_fingerprint(tmp_path / "a", ["car"])
    assert len(fa) == 16 and fa != learning_curve.data_fingerprint(tmp_path / "b", ["car"])


def test_trials_on_other_renders_or_in_the_old_format_are_not_kept():
    recs = [_record(300, "C", 0, 30.0, 0.5)]
    same = {"data": "f" * 16, "trial_results": recs, "wall_seconds": 120.0, "commits": ["abc1234"]}
    assert learning_curve.kept_trials(same, "f" * 16) == (recs, 120.0, ["abc1234"])
    assert learning_curve.kept_trials(same, "e" * 16) == ([], 0.0, [])
    old_format = {"results": {"C": {"300": {}}}, "wall_seconds": 5000.0, "commits": ["7ac703b"]}
    assert learning_curve.kept_trials(old_format, "f" * 16) == ([], 0.0, [])
    assert learning_curve.kept_trials(None, "f" * 16) == ([], 0.0, [])


def test_a_cells_trials_are_combined_as_mean_and_std():
    cells = learning_curve.cells([_record(3000, "R_G", 1, 20.0, 0.6), _record(3000, "R_G", 0, 10.0, 0.8),
                                  _record(300, "R_G", 0, 50.0, 0.2)])
    long = cells["R_G"]["3000"]
    assert long["trials"] == 2 and long["mean"]["mederr_deg"] == pytest.approx(15.0)
    assert long["mean"]["mederr_deg_std"] == pytest.approx(5.0) and long["mean"]["acc"] == pytest.approx(0.7)
    assert long["per_category"]["car"]["mederr_deg"] == pytest.approx(14.0)
    assert cells["R_G"]["300"]["trials"] == 1 and cells["R_G"]["300"]["mean"]["mederr_deg"] == 50.0


def test_the_colour_benchmark_sets_each_category_in_colour_beside_one_colour(tmp_path):
    """benchmarks/one_colour.py writes one row a category: MedErr and flips as the library colours
    its models, then in one colour, and the means over the categories (as evaluated)."""
    import one_colour

    a, b = one_colour.COLOURINGS
    figures = {a: {"car": {"mederr_deg": 7.5, "flip": 0.02, "n": 45}, "bus": {"mederr_deg": 10.3, "flip": 0.11, "n": 45}},
               b: {"car": {"mederr_deg": 11.0, "flip": 0.27, "n": 45}, "bus": {"mederr_deg": 13.2, "flip": 0.22, "n": 45}}}
    one_colour.write(tmp_path, "oc", Path("runs/x/M_G+"), figures, 150, 128, "a note")
    md = (tmp_path / "oc.md").read_text()
    assert "| car | 7.5 | 2% | 11.0 | 27% |" in md and "| bus | 10.3 | 11% | 13.2 | 22% |" in md
    assert "| mean | 8.90 | | 12.10 | |" in md and "the 45 renders of its 30 held-out models" in md and "a note" in md
    saved = json.loads((tmp_path / "oc.json").read_text())
    assert saved["per_category"] == figures and saved["mean_mederr_deg"] == pytest.approx({a: 8.9, b: 12.1})


def test_the_mirror_benchmark_compares_each_answer_with_its_mirror_images(tmp_path):
    """benchmarks/mirror_consistency.py: per group, MedErr and flips of the answers on the images and
    on their mirror images mirrored back, and the share of renders whose two answers disagree."""
    import mirror_consistency

    from bindelta.geometry import flip_rotation, viewpoint_to_rotation

    true = np.stack([viewpoint_to_rotation(a, 10.0, 0.0) for a in (30.0, 60.0, 90.0, 120.0)])
    answer = np.stack([viewpoint_to_rotation(a, 10.0, 0.0) for a in (30.0, 60.0, 270.0, 122.0)])  # one flip
    # the mirror images' answers (in the mirror image's own frame): right, right, right, wrong end
    on_mirror = np.stack([viewpoint_to_rotation(-a, 10.0, 0.0) for a in (30.0, 60.0, 90.0, 302.0)])
    pooled = np.stack([viewpoint_to_rotation(a, 10.0, 0.0) for a in (30.0, 60.0, 90.0, 302.0)])  # one flip left
    figures = mirror_consistency.summarise(answer, flip_rotation(on_mirror), true, ["car", "car", "bus", "bus"], pooled)
    assert figures["car"] == pytest.approx({"n": 2, "mederr_deg": 0.0, "mederr_mirror_deg": 0.0, "flip": 0.0,
                                            "flip_mirror": 0.0, "disagree": 0.0, "mederr_pooled_deg": 0.0,
                                            "flip_pooled": 0.0}, abs=1e-4)
    bus = figures["bus"]
    assert bus["flip"] == 0.5 and bus["flip_mirror"] == 0.5 and bus["disagree"] == 1.0 and bus["flip_pooled"] == 0.5
    mirror_consistency.write(tmp_path, "mc", Path("runs/x/M_G+"), {"runs/x/test-library": figures}, "a note")
    md = (tmp_path / "mc.md").read_text()
    assert "| car | 2 | 0.0 | 0% | 0.0 | 0% | 0% | 0.0 | 0% |" in md and "| bus | 2 |" in md and "a note" in md
    assert json.loads((tmp_path / "mc.json").read_text())["per_folder"]["runs/x/test-library"]["bus"]["disagree"] == 1.0


def test_the_transfer_summary_sets_the_pooled_figures_beside_the_image_alone():
    """benchmarks/transfer_summary.py --tta mirror: per category and per real model, the figures
    with --tta beside those of the image alone, the means over the categories the set covers."""
    import transfer_summary

    def result(car, chair, coupe):
        per = {"car": {"mederr_deg": car}, "chair": {"mederr_deg": chair}}
        return {"per_category": per, "per_model": {"car_x_coupe": {"mederr_deg": coupe}}, "mean": {"mederr_deg": 0.0}}

    pooled = {"real-prior": result(10.0, 20.0, 30.0), "real-azimuth": result(12.0, 22.0, 32.0),
              "held-out-library": {"mean": {"mederr_deg": 9.5}}}
    alone = {"real-prior": result(14.0, 26.0, 150.0), "real-azimuth": result(16.0, 28.0, 40.0),
             "held-out-library": {"mean": {"mederr_deg": 11.25}}}
    md = "\n".join(transfer_summary.tta_markdown(pooled, alone, "mirror"))
    assert "| real CAD, prior, --tta mirror | 10.0 | 20.0 | 15.00 |" in md
    assert "| real CAD, every azimuth, image alone | 16.0 | 28.0 | 22.00 |" in md
    assert "| car_x_coupe | 30.0 | 150.0 | 32.0 | 40.0 |" in md
    assert "held-out-library: 9.50 / 11.25" in md
    assert transfer_summary.tta_markdown(pooled, {}, "mirror") == []


def test_a_lever_is_judged_over_the_seeds(tmp_path):
    """benchmarks/transfer_seeds.py: the means over the seeds, the distinct-front cases above 45
    (per model and distribution, the fronted categories and the ShapeNet chair; a bottle never
    counts), and the rule's three tests against the recipe at the same seeds."""
    import transfer_seeds

    def summary(held, coupe, bottle, chair):
        per = {"car_x_coupe": {"category": "car", "mederr_deg": coupe},
               "bottle_x_wine": {"category": "bottle", "mederr_deg": bottle}}
        real = {"mean": {"mederr_deg": (coupe + bottle) / 2}, "per_model": per}
        r = {"held-out-library": {"mean": {"mederr_deg": held}}, "real-prior": real, "real-azimuth": real,
             "real-chair-prior": {"mean": {"mederr_deg": chair}}}
        return {"results": {"M_G+": {**r, "image_alone": r}}}

    files = {"r0": summary(10.0, 50.0, 10.0, 20.0), "r1": summary(10.0, 20.0, 10.0, 60.0),
             "l0": summary(10.2, 30.0, 90.0, 20.0), "l1": summary(10.4, 20.0, 10.0, 20.0)}
    for name, d in files.items():
        (tmp_path / f"{name}.json").write_text(json.dumps(d))
    recipe = [transfer_seeds.read(f"{n}.json", tmp_path, "M_G+") for n in ("r0", "r1")]
    lever = [transfer_seeds.read(f"{n}.json", tmp_path, "M_G+") for n in ("l0", "l1")]
    assert [len(r["cases_above_45"]) for r in recipe] == [2, 1] and lever[0]["cases_above_45"] == []
    verdict = transfer_seeds.judge(recipe, lever, real_margin=0.5, held_out_margin=0.3)
    assert verdict["means"]["recipe"]["real_both"] == pytest.approx(22.5)
    assert verdict["means"]["lever"]["real_both"] == pytest.approx(37.5) and verdict["means"]["lever"]["cases_above_45"] == 0
    assert verdict["tests"] == {"fewer cases above 45": True, "real CAD within 0.5": False,
                                "held-out library within 0.3": True} and not verdict["adopt"]
    md = transfer_seeds.markdown("x", recipe, lever, verdict, "")
    assert "| lever, mean over 2 seeds | | | 10.30 | 37.50 | 37.50 | 37.50 | 0 |" in md
    assert "car_x_coupe (prior, 50.0)" in md and "the ShapeNet chair (prior, 60.0)" in md and "Verdict: not adopted" in md
    # an ensemble judged against its members: its rows labelled by the seeds it pools
    md = transfer_seeds.markdown("x", recipe, lever, verdict, "", labels={"lever": ["0+1", "0+1"]})
    assert "| lever | 0+1 | l0.json |" in md and "| recipe | 1 | r1.json |" in md and "mean over 2 runs" in md
    assert "- lever, seed 0+1: none" in md
    with pytest.raises(SystemExit, match="no such summary"):
        transfer_seeds.read("absent.json", tmp_path, "M_G+")
    with pytest.raises(SystemExit, match="holds no results of C"):
        transfer_seeds.read("r0.json", tmp_path, "C")
    del files["r0"]["results"]["M_G+"]["real-azimuth"]
    (tmp_path / "bare.json").write_text(json.dumps(files["r0"]))
    with pytest.raises(SystemExit, match="has no real-azimuth figures"):
        transfer_seeds.read("bare.json", tmp_path, "M_G+")


def test_ensemble_agreement_groups_renders_by_the_members_that_miss():
    """benchmarks/ensemble_agreement.py: each render grouped by how many of the two members read
    it above 45 degrees, and of each group how many the ensemble reads above 45; renders one of
    them did not answer, or of no known model, are left out."""
    import ensemble_agreement

    a = {"r1": 170.0, "r2": 10.0, "r3": 60.0, "r4": 5.0, "r5": 90.0}
    b = {"r1": 160.0, "r2": 100.0, "r3": 20.0, "r4": 4.0}
    ens = {"r1": 150.0, "r2": 12.0, "r3": 70.0, "r4": 3.0, "r5": 80.0, "r6": 1.0}
    model_of = {"r1": "x", "r2": "x", "r3": "x", "r4": "y", "r5": "y"}
    got = ensemble_agreement.agreement([a, b], ens, model_of)
    assert got == {"x": {"both": [1, 1], "one": [2, 1], "neither": [0, 0]},
                   "y": {"both": [0, 0], "one": [0, 0], "neither": [1, 0]}}
