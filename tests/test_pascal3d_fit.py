"""Pascal3D+ annotations as released, and the viewpoint / truncation KDEs fitted to them."""
import numpy as np
import pytest

from bindelta.data.pascal3d import Pascal3DError, image_ids, read_annotation
from bindelta.data.pascal3d_fit import fit_kdes, write_kde_files
from bindelta.render.recipe import TruncationKDE, ViewpointKDE, sample_truncation, sample_viewpoint


def test_read_annotation_keeps_every_object(pascal3d_root):
    root, written = pascal3d_root
    rec = read_annotation(root / "Annotations/car_pascal/2008_000000.mat")
    assert rec.filename == "2008_000000.jpg" and rec.imgsize == (500, 375, 3)
    assert [o.cls for o in rec.objects] == ["car", "car", "bottle"]
    assert [o.fine_viewpoint for o in rec.objects] == [True, False, True]
    assert rec.objects[0].viewpoint["azimuth"] == pytest.approx(written[0]["viewpoint"]["azimuth"])
    np.testing.assert_allclose(rec.objects[0].bbox, written[0]["bbox"])
    single = read_annotation(root / "Annotations/car_pascal/2008_000001.mat")  # a 1x1 struct array
    assert len(single.objects) == 1 and single.objects[0].cad_index == 2


def test_image_lists_and_bad_files(pascal3d_root, tmp_path):
    root, _ = pascal3d_root
    ids = image_ids(root, "car", "pascal", "train")
    assert len(ids) == 12 and "2008_999999" not in ids  # label -1 is not the class
    bad = tmp_path / "bad.mat"
    bad.write_bytes(b"garbage")
    with pytest.raises(Pascal3DError, match="bad.mat: unreadable annotation"):
        read_annotation(bad)
    with pytest.raises(Pascal3DError, match="missing image list"):
        image_ids(tmp_path, "car", "pascal", "train")


def test_fitted_kdes_follow_the_annotations(pascal3d_root):
    root, written = pascal3d_root
    vjson, tjson = fit_kdes(root, "car")
    vkde, tkde = ViewpointKDE.from_json(vjson), TruncationKDE.from_json(tjson)  # the file format render reads
    vp = np.array([[w["viewpoint"][k] for k in ("azimuth", "elevation", "theta", "distance")] for w in written])
    assert len(vkde.data) == 12  # the coarse-only and the other-class objects are left out
    np.testing.assert_allclose(vkde.bandwidth, 1.06 * vp.std(0) * 12 ** -0.2)
    # ground-truth boxes are the projected CAD boxes grown by 5% a side
    np.testing.assert_allclose(tkde.data, 0.05, atol=1e-6)
    rng = np.random.default_rng(0)
    draws = np.array([sample_viewpoint(rng, "car", "kde", vkde) for _ in range(4000)])
    assert np.all((draws[:, 3] >= 1) & (draws[:, 3] <= 29))
    inliers = draws[np.abs(draws[:, 1] - vp[:, 1].mean()) < 3 * vp[:, 1].std() + 5]
    assert abs(np.median(inliers[:, 3]) - np.median(vp[:, 3])) < 1.0
    offs = np.array([sample_truncation(rng, tkde) for _ in range(2000)])
    assert abs(np.median(offs) - 0.05) < 0.01


def test_render_with_pascal3d_kde(pascal3d_root, library, tmp_path):


    from bindelta.render.job import RenderConfig, run_render_job

    root, _ = pascal3d_root
    kde = write_kde_files(root, ["car"], tmp_path / "kde")  # the data stage hands render a file
    assert (kde / "car.json").is_file()
    m = run_render_job(RenderConfig(categories=["car"], n=4, out=tmp_path / "d", size=32, viewpoints="kde",
                                    kde=str(kde), library=str(library)), progress_bar=False)["car"]
    assert m.generation["viewpoint_kde"]["n"] == 12 and m.generation["truncation_kde"]["n"] == 12

