"""Pascal3D+ splits and filters as released, through the API and `bindelta data`."""
import json
import os

import numpy as np
import pytest

from bindelta import geometry as g
from bindelta.data.pascal3d import Pascal3DError, load_split
from cli_runner import run_cli



@pytest.mark.parametrize("split", ["pascal-val", "pascal-train", "imagenet-train", "imagenet-val", "train"])
def test_split_counts(pascal3d_release, split):
    root, expected = pascal3d_release
    result = load_split(root, split, ["car", "chair"])
    counts = {c: sum(s.category == c for s in result.samples) for c in ("car", "chair")}
    assert counts == expected[split]
    assert len(result.skipped) == (1 if split == "pascal-val" else 0)  # the corrupt v4.mat of car


def test_keep_difficult_and_train_is_the_union(pascal3d_release):
    root, expected = pascal3d_release
    kept = load_split(root, "pascal-val", ["car", "chair"], keep_difficult=True)
    assert sum(s.category == "car" for s in kept.samples) == expected["pascal-val-difficult"]["car"]
    ids = lambda split: {s.id for s in load_split(root, split, ["car"]).samples}  # noqa: E731
    assert ids("train") == ids("imagenet-train") | ids("imagenet-val") | ids("pascal-train")


def test_samples_carry_box_rotation_camera(pascal3d_release):
    root, _ = pascal3d_release
    by_id = {s.id: s for s in load_split(root, "pascal-val", ["car", "chair"]).samples}
    s = by_id["car_pascal/v1#0"]
    assert (s.azimuth, s.elevation, s.theta) == (30.0, 10.0, 5.0)
    np.testing.assert_allclose(s.rotation, g.viewpoint_to_rotation(30.0, 10.0, 5.0))
    assert s.camera == {"focal": 1.0, "viewport": 3000.0, "px": 32.0, "py": 24.0}
    assert s.image.name == "v1.jpg" and s.image.is_file()
    np.testing.assert_allclose(by_id["car_pascal/v3#0"].bbox, [1, 2, 64, 30])  # clipped to the 64 x 48 image
    assert by_id["chair_pascal/v1#3"].azimuth == 200.0  # the chair of a record full of cars


def test_bad_input(pascal3d_release, tmp_path):
    root, _ = pascal3d_release
    with pytest.raises(Pascal3DError, match="v4.mat: unreadable annotation"):
        load_split(root, "pascal-val", ["car"], strict=True)
    with pytest.raises(Pascal3DError, match="not a Pascal3D\\+ release 1.1 root .*Annotations.*cvgl.stanford.edu"):
        load_split(tmp_path / "nothing", "pascal-val")
    with pytest.raises(Pascal3DError, match="unknown split"):
        load_split(root, "val")
    os.remove(root / "Images" / "car_imagenet" / "n1.JPEG")
    result = load_split(root, "imagenet-train", ["car"])
    assert len(result.samples) == 1 and result.skipped == [f"{root}/Images/car_imagenet/n1.JPEG: image missing"]


def run(*args):
    return run_cli(["data", *args])


def test_cli_summary_and_list(pascal3d_release):
    root, _ = pascal3d_release
    out = run("summary", "--split", "pascal-val", "--root", str(root), "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["counts"]["car"] == 2 and summary["counts"]["chair"] == 1 and summary["total"] == 3
    # the corrupt v4.mat, and the image lists of the 10 categories this small tree lacks
    assert summary["skipped"] == 11 and "v4.mat" in out.stderr and "aeroplane_val.txt: missing image list" in out.stderr
    text = run("summary", "--split", "pascal-val", "--root", str(root)).stdout
    assert "2113" in text and "308" in text  # the release's standard counts beside ours
    out = run("list", "--split", "train", "--root", str(root), "--category", "car", "--json")
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(rows) == 5
    for r in rows:
        for k in ("id", "category", "image", "bbox", "azimuth", "elevation", "theta", "distance", "rotation"):
            assert k in r
        np.testing.assert_allclose(r["rotation"], g.viewpoint_to_rotation(r["azimuth"], r["elevation"], r["theta"]),
                                   atol=1e-7)
    env_out = run_cli(["data", "summary", "--split", "pascal-val"], {"BINDELTA_PASCAL3D": None})
    assert env_out.returncode == 2 and "pass --root or set BINDELTA_PASCAL3D" in env_out.stderr


def test_cli_rendered_split(library, tmp_path):
    from bindelta.render.job import RenderConfig, run_render_job

    run_render_job(RenderConfig(categories=["car", "bottle"], n=10, out=tmp_path / "D", size=32, library=str(library)),
                   progress_bar=False)
    counts = json.loads(run("summary", "--split", "rendered", "--root", str(tmp_path / "D"), "--json").stdout)["counts"]
    assert counts["car"] == 10 and counts["bottle"] == 10
    test_only = json.loads(run("summary", "--split", "rendered", "--root", str(tmp_path / "D"), "--models", "test",
                               "--json").stdout)["counts"]
    assert test_only["car"] == 3  # models 7, 8, 9 of 10: samples 7, 8, 9
    rows = [json.loads(l) for l in run("list", "--split", "rendered", "--root", str(tmp_path / "D"), "--json").stdout.splitlines()]
    assert len(rows) == 20 and all(len(r["rotation"]) == 3 for r in rows)
