"""Evaluation in the paper's terms: the metric, eval/compare/predict on rendered and Pascal3D+ data."""
import json

import numpy as np
import pytest
from PIL import Image

from bindelta import geometry as g
from bindelta.evaluate.metrics import angle_errors_deg
from cli_runner import run_cli

CATS = ["car", "bottle", "chair"]


@pytest.fixture(scope="module")
def trained(library, tmp_path_factory):
    """Tiny M_P+ (2 trials) and R_G runs on renders of three categories."""
    from bindelta.render.job import RenderConfig, run_render_job
    from bindelta.train.trainer import TrainConfig, train, train_trials

    base = tmp_path_factory.mktemp("eval")
    data = base / "D"
    run_render_job(RenderConfig(categories=CATS, n=20, size=32, out=data, library=str(library), shard_size=20),
                   progress_bar=False)
    kw = dict(rendered=str(data), backbone="resnet18", pretrained=False, size=32, steps_per_epoch=3, epochs=1,
              workers=0, kmeans=8, rendered_per_category=4, categories=CATS)
    train_trials(TrainConfig.resolve("M_P+", str(base / "mp"), "quick", **kw), trials=2)
    train(TrainConfig.resolve("R_G", str(base / "rg"), "quick", **kw))
    return base, data


def test_eval_rendered_writes_everything(trained):
    from bindelta.evaluate.evaluator import evaluate_run

    base, data = trained
    m = evaluate_run(base / "mp", "rendered", data)
    out = base / "mp" / "eval-rendered"
    assert m["trials"] == 2 and len(m["per_trial"]) == 2 and "mederr_deg_std" in m["mean"]
    assert set(m["per_category"]) == set(CATS) and m["per_category"]["car"]["n"] == 6  # models 7-9: 2 samples each
    lines = [json.loads(l) for l in (out / "predictions.jsonl").read_text().splitlines()]
    assert len(lines) == 2 * 18
    first = lines[0]
    for k in ("id", "category", "rotation", "rotation_gt", "error_deg", "top_k"):
        assert k in first
    assert len(first["top_k"]["bins"]) == 3 and 0 < sum(first["top_k"]["probabilities"]) <= 1 + 1e-5
    err = np.degrees(g.geodesic_distance(np.array(first["rotation"]), np.array(first["rotation_gt"])))
    assert err == pytest.approx(first["error_deg"], abs=1e-3)
    assert "MedErr" in (out / "table.md").read_text() and (out / "table.csv").read_text().startswith("metric,bottle,car,chair,Mean")
    # the flip share (issue 23): per category in metrics.json and a note under the table, and
    # each model's own figures (the first trial's)
    errors = np.array([l["error_deg"] for l in lines if l["trial"] == 0 and l["category"] == "car"])
    assert m["per_trial"][0]["per_category"]["car"]["flip"] == pytest.approx(np.mean(errors > 150))
    assert "Errors above 150 degrees" in (out / "table.md").read_text()
    per_model = m["per_trial"][0]["per_model"]
    assert {v["category"] for v in per_model.values()} == set(CATS) and sum(v["n"] for v in per_model.values()) == 18
    assert m["per_model"] == per_model
    for png in ["per_category.png", "error_cdf.png"] + [f"gallery_{c}.png" for c in CATS]:
        im = Image.open(out / png)
        assert im.size[0] > 100 and np.asarray(im.convert("L")).std() > 5  # not blank


def test_eval_pascal_val_prints_the_papers_row(trained, pascal3d_release):
    base, _ = trained
    root, _ = pascal3d_release
    out = run_cli(["eval", "--split", "pascal-val", "--root", str(root), "--checkpoint",
                  str(base / "rg"), "--no-pictures"])
    assert out.returncode == 0, out.stderr
    paper_row = [l for l in out.stdout.splitlines() if l.startswith("MedErr (paper)")][0]
    assert paper_row.split()[2:4] == ["5.2", "11.6"]  # R_G's published car and chair MedErr
    assert [l for l in out.stdout.splitlines() if l.startswith("MedErr (authors' R)")]  # the Table-1-comparable row
    m = json.loads((base / "rg" / "eval-pascal-val" / "metrics.json").read_text())
    assert set(m["authors_convention"]["per_category"]) == {"car", "chair"}
    assert m["per_category"]["car"]["n"] == 2 and m["per_category"]["chair"]["n"] == 1
    assert m["paper"]["mederr"][5] == 5.2


def test_compare_and_bad_eval_input(trained, tmp_path):
    base, data = trained
    for run in ("mp", "rg"):
        run_cli(["eval", "--split", "rendered", "--root", str(data), "--checkpoint", str(base / run),
                "--no-pictures"]).check_returncode()
    out = run_cli(["compare", str(base / "mp"), str(base / "rg"), "--split", "rendered", "--out",
                  str(tmp_path / "cmp")])
    assert out.returncode == 0, out.stderr
    assert "M_P+" in out.stdout and "R_G" in out.stdout and "±" in out.stdout
    assert (tmp_path / "cmp" / "models.png").is_file()
    out = run_cli(["eval", "--split", "rendered", "--root", str(data), "--checkpoint",
                  str(tmp_path / "nothing")])
    assert out.returncode == 2 and "no checkpoint.pt" in out.stderr


class Mirrored:
    """A test set with its images flipped left-right."""

    def __init__(self, d):
        self.d = d

    def __len__(self):
        return len(self.d)

    def __getitem__(self, i):
        return {**self.d[i], "image": self.d[i]["image"].flip(-1)}


def test_eval_and_predict_with_mirror_pooling(trained, tmp_path):
    """--tta mirror: the image and its mirror image pooled (bin models), said in metrics.json
    and the table. Pooled, the answer on a mirror image is the mirror of the answer on the
    image (S R S, exactly: the two pools are mirrors of each other), which neither pass alone
    is; a regression model and an unknown --tta are refused in one line."""
    from bindelta import CATEGORIES
    from bindelta.data.rendered import load_rendered
    from bindelta.evaluate.evaluator import _load_trial, evaluate_run, test_set
    from bindelta.geometry import flip_rotation
    from bindelta.train.validation import predict_all

    base, data = trained
    m = evaluate_run(base / "mp" / "trial-0", "rendered", data, out=tmp_path / "e", pictures=False, tta="mirror")
    plain = evaluate_run(base / "mp" / "trial-0", "rendered", data, out=tmp_path / "p", pictures=False)
    assert m["tta"] == "mirror" and plain["tta"] == "none"
    assert "--tta mirror" in (tmp_path / "e" / "table.md").read_text()
    lines = [json.loads(l) for l in (tmp_path / "e" / "predictions.jsonl").read_text().splitlines()]
    plain_lines = [json.loads(l) for l in (tmp_path / "p" / "predictions.jsonl").read_text().splitlines()]
    assert [l["id"] for l in lines] == [l["id"] for l in plain_lines]
    assert all(l["top_k"] == p["top_k"] for l, p in zip(lines, plain_lines))  # the image's own hypotheses

    net, dic, cfg = _load_trial(base / "mp" / "trial-0" / "checkpoint.pt", "cpu")
    dataset = test_set("rendered", data, cfg["size"], categories=cfg["categories"])[0]
    R = predict_all(net, net.spec, dic, dataset, mirror=True)[0]
    np.testing.assert_allclose(R, [l["rotation"] for l in lines], atol=1e-5)
    np.testing.assert_allclose(flip_rotation(predict_all(net, net.spec, dic, Mirrored(dataset), mirror=True)[0]), R,
                               atol=1e-5)
    alone, alone_mirror = (predict_all(net, net.spec, dic, d)[0] for d in (dataset, Mirrored(dataset)))
    assert np.abs(flip_rotation(alone_mirror) - alone).max() > 0.1  # the image alone: not mirror-consistent
    # a category left to the image alone (as eval leaves boats) keeps the image's own answers
    cars = np.array([CATEGORIES[int(dataset[i]["category"])] == "car" for i in range(len(dataset))])
    kept = predict_all(net, net.spec, dic, dataset, mirror=True, mirror_asymmetric=("car",))[0]
    np.testing.assert_allclose(kept[cars], alone[cars], atol=1e-6)
    np.testing.assert_allclose(kept[~cars], R[~cars], atol=1e-6)
    out = run_cli(["eval", "--split", "rendered", "--root", str(data), "--checkpoint", str(base / "rg"),
                   "--tta", "mirror", "--out", str(tmp_path / "r"), "--no-pictures"])
    assert out.returncode == 2 and "regresses one pose" in out.stderr and out.stderr.count("\n") == 1
    out = run_cli(["eval", "--split", "rendered", "--root", str(data), "--checkpoint", str(base / "mp"),
                   "--tta", "flip", "--out", str(tmp_path / "f"), "--no-pictures"])
    assert out.returncode == 2 and "--tta 'flip'" in out.stderr
    s = load_rendered(data, ["car"], models="test")[0]
    photo = tmp_path / "car.jpg"
    photo.write_bytes(s.read_image_bytes())
    out = run_cli(["predict", str(photo), "--category", "car", "--checkpoint", str(base / "mp" / "trial-0"),
                   "--tta", "mirror", "--json"])
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["tta"] == "mirror"
    np.testing.assert_allclose(g.viewpoint_to_rotation(r["azimuth"], r["elevation"], r["theta"]), r["rotation"], atol=1e-6)


def test_eval_pools_an_ensemble_of_runs(trained, tmp_path):
    """eval --ensemble: the trials of other runs of the same model pooled with the run's, said
    in metrics.json and the table. An ensemble of a model with itself answers as the model
    alone (every pass twice: the same pool); the pool does not depend on which member comes
    first, and with --tta mirror it stays mirror-consistent; a member of another model is
    refused in one line."""
    from bindelta.evaluate.evaluator import _load_trial, evaluate_run, test_set
    from bindelta.geometry import flip_rotation
    from bindelta.train.validation import predict_all

    base, data = trained
    t0, t1 = base / "mp" / "trial-0", base / "mp" / "trial-1"

    def rotations(folder):
        return np.array([json.loads(l)["rotation"] for l in (folder / "predictions.jsonl").read_text().splitlines()])

    m = evaluate_run(t0, "rendered", data, out=tmp_path / "e01", pictures=False, tta="mirror", ensemble=[t1])
    assert m["ensemble"] == [str(t1 / "checkpoint.pt")] and "--ensemble" in (tmp_path / "e01" / "table.md").read_text()
    evaluate_run(t1, "rendered", data, out=tmp_path / "e10", pictures=False, tta="mirror", ensemble=[t0])
    np.testing.assert_allclose(rotations(tmp_path / "e01"), rotations(tmp_path / "e10"), atol=1e-5)
    evaluate_run(t0, "rendered", data, out=tmp_path / "self", pictures=False, tta="mirror", ensemble=[t0])
    evaluate_run(t0, "rendered", data, out=tmp_path / "m0", pictures=False, tta="mirror")
    np.testing.assert_allclose(rotations(tmp_path / "self"), rotations(tmp_path / "m0"), atol=1e-6)
    assert np.abs(rotations(tmp_path / "e01") - rotations(tmp_path / "m0")).max() > 0.1  # the member counts

    net, dic, cfg = _load_trial(t0 / "checkpoint.pt", "cpu")
    other = _load_trial(t1 / "checkpoint.pt", "cpu")[:2]
    dataset = test_set("rendered", data, cfg["size"], categories=cfg["categories"])[0]

    R = predict_all(net, net.spec, dic, dataset, mirror=True, members=(other,))[0]
    np.testing.assert_allclose(R, rotations(tmp_path / "e01"), atol=1e-5)
    R_m = predict_all(net, net.spec, dic, Mirrored(dataset), mirror=True, members=(other,))[0]
    np.testing.assert_allclose(flip_rotation(R_m), R, atol=1e-5)
    out = run_cli(["eval", "--split", "rendered", "--root", str(data), "--checkpoint", str(t0),
                   "--ensemble", str(base / "rg"), "--out", str(tmp_path / "x"), "--no-pictures"])
    assert out.returncode == 2 and "--ensemble: a R_G" in out.stderr and out.stderr.count("\n") == 1


def test_predict_pools_an_ensemble_as_eval_does(trained, tmp_path):
    """predict --ensemble: one photo's answer is the pool eval --ensemble gives the same image
    (over members and, with --tta mirror, mirror images), whichever member comes first; an
    ensemble of a model with itself answers as the model alone; the top-k stay the
    checkpoint's own and the members are named; a member of another model and a regression
    model are refused in one line."""
    from bindelta.data.rendered import load_rendered
    from bindelta.evaluate.evaluator import evaluate_run
    from bindelta.evaluate.predict import predict_image

    base, data = trained
    t0, t1 = base / "mp" / "trial-0", base / "mp" / "trial-1"
    evaluate_run(t0, "rendered", data, out=tmp_path / "e01", pictures=False, tta="mirror", ensemble=[t1])
    pooled = {l["id"]: l["rotation"] for l in map(json.loads, (tmp_path / "e01" / "predictions.jsonl").read_text().splitlines())}
    cars = load_rendered(data, ["car"], models="test")
    for s in cars[:3]:
        photo = tmp_path / f"{s.id}.jpg"
        photo.write_bytes(s.read_image_bytes())
        r01 = predict_image(photo, "car", t0, tta="mirror", ensemble=[t1])
        np.testing.assert_allclose(r01["rotation"], pooled[s.id], atol=1e-5)
        np.testing.assert_allclose(predict_image(photo, "car", t1, tta="mirror", ensemble=[t0])["rotation"],
                                   r01["rotation"], atol=1e-5)
    alone = predict_image(photo, "car", t0, tta="mirror")
    np.testing.assert_allclose(predict_image(photo, "car", t0, tta="mirror", ensemble=[t0])["rotation"],
                               alone["rotation"], atol=1e-6)  # every pass twice: the same pool
    assert r01["ensemble"] == [str(t1 / "checkpoint.pt")] and r01["top_k"] == alone["top_k"] and "ensemble" not in alone
    images_only = predict_image(photo, "car", t0, ensemble=[t1])  # no mirror pass: the two networks' image passes
    assert images_only["tta"] == "none" and np.isfinite(images_only["rotation"]).all()
    out = run_cli(["predict", str(photo), "--category", "car", "--checkpoint", str(t0), "--ensemble", str(t1)])
    assert out.returncode == 0 and "pooled with 1 more model(s)" in out.stdout, out.stderr
    out = run_cli(["predict", str(photo), "--category", "car", "--checkpoint", str(t0), "--ensemble", str(base / "rg")])
    assert out.returncode == 2 and "--ensemble: a R_G" in out.stderr and out.stderr.count("\n") == 1
    out = run_cli(["predict", str(photo), "--category", "car", "--checkpoint", str(base / "rg"),
                   "--ensemble", str(base / "rg")])
    assert out.returncode == 2 and "regresses one pose" in out.stderr and out.stderr.count("\n") == 1


def test_predict_with_top_k_and_overlay(trained, tmp_path):
    from bindelta.data.rendered import load_rendered

    base, data = trained
    s = load_rendered(data, ["car"], models="test")[0]
    photo = tmp_path / "car.jpg"
    photo.write_bytes(s.read_image_bytes())
    out = run_cli(["predict", str(photo), "--category", "car", "--checkpoint", str(base / "mp" / "trial-0"),
                  "--top-k", "3", "--overlay", str(tmp_path / "o.png"), "--json"])
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    np.testing.assert_allclose(g.viewpoint_to_rotation(r["azimuth"], r["elevation"], r["theta"]), r["rotation"], atol=1e-6)
    assert len(r["top_k"]) == 3 and r["top_k"][0]["probability"] >= r["top_k"][1]["probability"]
    assert Image.open(tmp_path / "o.png").size == (32, 32)
    text = run_cli(["predict", str(photo), "--category", "car", "--checkpoint",
                   str(base / "rg")]).stdout
    assert "azimuth" in text and "axis-angle" in text and "R " in text


@pytest.mark.parametrize("args,match", [
    (["missing.jpg", "--category", "car"], "no such file"),
    (["notimage.jpg", "--category", "car"], "not an image"),
    (["photo.jpg", "--category", "car", "--bbox", "100,0,500,10"], "entirely outside the 32x32 image"),
    (["photo.jpg", "--category", "sofa"], "trained on bottle, car, chair"),
])
def test_predict_bad_input_exits_2(trained, tmp_path, args, match):
    base, _ = trained
    Image.new("RGB", (32, 32)).save(tmp_path / "photo.jpg")
    (tmp_path / "notimage.jpg").write_text("hello")
    args = [str(tmp_path / args[0])] + args[1:]
    out = run_cli(["predict", *args, "--checkpoint", str(base / "rg")])
    assert out.returncode == 2 and match in out.stderr and out.stderr.count("\n") == 1


def test_report_against_the_two_references(trained, tmp_path):
    from bindelta.evaluate.evaluator import evaluate_run
    from bindelta.evaluate.reference import best_constant_pose, training_rotations
    from bindelta.evaluate.report import references, write_report

    base, data = trained
    evaluate_run(base / "rg", "rendered", data, pictures=True)
    path, margins = write_report([base / "rg"], "rendered", tmp_path / "r" / "report.md")
    assert len(margins) == 1 and margins[0].startswith("- R_G: mean MedErr")
    text = path.read_text()
    assert "## R_G" in text and "uniformly random rotation" in text and "best image-independent guess" in text
    assert "## Against the references" in text and ("x lower) and" in text or "x higher: no better" in text)
    refs = references(base / "rg", "rendered")
    # the constant guess: the training pose of each category with the smallest median error to the others
    train = training_rotations(json.loads((base / "rg" / "config.json").read_text()))
    assert set(train) == set(CATS) and all(len(v) == 14 for v in train.values())  # 7 train models x 2 renders
    rows = [json.loads(l) for l in (base / "rg" / "eval-rendered" / "predictions.jsonl").read_text().splitlines()]
    car = [r for r in rows if r["category"] == "car"]
    guess = best_constant_pose(train["car"])
    errs = angle_errors_deg(np.repeat(guess[None], len(car), 0), np.array([r["rotation_gt"] for r in car]))
    assert refs["constant"]["per_category"]["car"]["mederr_deg"] == pytest.approx(np.median(errs))
    assert refs["random"]["mean"]["mederr_deg"] > 90
    for link in [l.split("](")[1].rstrip(")") for l in text.splitlines() if l.startswith("![")]:
        assert (path.parent / link).is_file(), link


def test_compare_and_predict_on_a_pascal3d_tree(trained, pascal3d_release, tmp_path):
    from bindelta.data.pascal3d import load_split

    base, _ = trained
    root, _ = pascal3d_release
    for run in ("mp", "rg"):
        out = run_cli(["eval", "--split", "pascal-val", "--root", str(root), "--checkpoint",
                      str(base / run), "--no-pictures", "--json"])
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout)["split"] == "pascal-val"
    out = run_cli(["compare", str(base / "mp"), str(base / "rg")])
    assert out.returncode == 0 and "M_P+" in out.stdout and "car" in out.stdout
    s = load_split(root, "pascal-val", ["car"]).samples[0]
    x1, y1, x2, y2 = s.bbox
    box = f"{x1 - 1:g},{y1 - 1:g},{x2:g},{y2:g}"
    out = run_cli(["predict", str(s.image), "--category", "car", "--checkpoint",
                  str(base / "mp" / "trial-1"), "--bbox", box, "--json", "--overlay", str(tmp_path / "o.png")])
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["bbox"] == [x1 - 1, y1 - 1, x2, y2]
    assert Image.open(tmp_path / "o.png").size == (64, 48)


def test_eval_uses_the_categories_the_data_has(trained, library, tmp_path):
    """A checkpoint of three categories evaluated on data of one of them."""
    from bindelta.evaluate.evaluator import evaluate_run
    from bindelta.render.job import RenderConfig, run_render_job

    base, _ = trained
    run_render_job(RenderConfig(categories=["bottle"], n=10, size=32, out=tmp_path / "B", library=str(library)),
                   progress_bar=False)
    m = evaluate_run(base / "rg", "rendered", tmp_path / "B", out=tmp_path / "e", pictures=False)
    assert list(m["per_category"]) == ["bottle"] and m["per_category"]["bottle"]["n"] == 3


def test_margin_line_says_which_way():
    from bindelta.evaluate.report import margin_line

    refs = {"constant": {"mean": {"mederr_deg": 80.0, "acc": 0.2}}, "random": {"mean": {"mederr_deg": 130.0, "acc": 0.01}}}
    better = margin_line("M_G+", {"mederr_deg": 20.0, "acc": 0.7}, refs)
    worse = margin_line("R_G", {"mederr_deg": 100.0, "acc": 0.1}, refs)
    assert "(4.0x lower)" in better and "against 80.0" in better and "130.0 for a random rotation" in better
    assert "(1.2x higher: no better than ignoring the image)" in worse
