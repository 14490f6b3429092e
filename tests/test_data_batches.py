"""Category-balanced batches, and the datasets that feed them."""
import numpy as np
import pytest
import torch

from bindelta import geometry as g
from bindelta.data.datasets import CategoryBalancedBatchSampler, Pascal3DCrops, RenderedImages, make_loader
from bindelta.data.pascal3d import load_split


def test_each_batch_has_4_real_and_4_rendered_per_category():
    real = np.repeat(np.arange(12), [30, 8, 20, 20, 20, 20, 20, 5, 20, 20, 20, 20])
    rendered = np.repeat(np.arange(12), 100)
    s = CategoryBalancedBatchSampler(real, rendered, seed=1)
    assert s.batch_size == 96
    # the authors' epoch: the largest category (30 real, 100 rendered) over 4 per batch, the
    # shorter source: ceil(30 / 4) = 8 batches
    assert len(s) == 8
    batches = list(s)
    for batch in batches:
        assert len(batch) == 96
        idx = np.asarray(batch)
        is_real = idx < len(real)
        cats = np.where(is_real, real[np.minimum(idx, len(real) - 1)], rendered[np.maximum(idx - len(real), 0)])
        for c in range(12):
            assert (is_real & (cats == c)).sum() == 4 and (~is_real & (cats == c)).sum() == 4
    # a pool is drawn in full before anything repeats: 8 batches x 4 of the 5 real dining
    # tables use every table 6 or 7 times
    dt = np.bincount([i for b in batches for i in b if i < len(real) and real[i] == 7], minlength=len(real))
    assert sorted(dt[real == 7]) == [6, 6, 6, 7, 7]
    # with 90 variants per real object (the authors' offline jitter set) the real source is
    # ceil(90 x 30 / 4) = 675 batches, the rendered ceil(100 / 4) = 25: the rendered sets the epoch
    assert len(CategoryBalancedBatchSampler(real, rendered, real_variants=90)) == 25
    assert len(CategoryBalancedBatchSampler(real, np.repeat(np.arange(12), 5000), real_variants=90)) == 675
    s.set_epoch(1)
    assert list(s)[0] != batches[0]
    s.set_epoch(0)
    assert list(s)[0] == batches[0]


def test_rendered_only_and_missing_real_categories():
    s = CategoryBalancedBatchSampler([], np.repeat(np.arange(3), 10), real_per_category=4, rendered_per_category=8)
    assert s.batch_size == 24 and len(s) == 2  # ceil(10 per category / 8)
    s = CategoryBalancedBatchSampler(np.zeros(10, int), np.repeat([0, 1], 50), batches=3)
    batch = next(iter(s))
    assert len(batch) == 4 + 4 + 4 and len(s) == 3
    with pytest.raises(ValueError):
        CategoryBalancedBatchSampler([], [])


def test_pascal3d_crops_test_and_train(pascal3d_release):
    root, _ = pascal3d_release
    samples = load_split(root, "train", ["car"]).samples
    test = Pascal3DCrops(samples, size=32, train=False)
    item = test[0]
    assert item["image"].shape == (3, 32, 32) and item["image"].dtype == torch.uint8
    np.testing.assert_allclose(item["rotation"].numpy(), samples[0].rotation, atol=1e-6)
    assert item["real"] and item["category"].item() == 5
    train = Pascal3DCrops(samples, size=32, train=True, jitter="grid", seed=0)
    rots = []
    for epoch in range(4):
        train.set_epoch(epoch)
        spec = train.spec(0)
        it = train[0]
        s = samples[0]
        a, e, t = (-s.azimuth, s.elevation, -s.theta) if spec.flip else (s.azimuth, s.elevation, s.theta)
        expected = g.viewpoint_to_rotation(a + spec.d_azimuth, e + spec.d_elevation, t + spec.d_theta)
        np.testing.assert_allclose(it["rotation"].numpy(), expected, atol=1e-6)
        np.testing.assert_allclose(g.so3_exp(it["axis_angle"].double().numpy()), expected, atol=1e-5)
        rots.append(it["rotation"])
    assert any(not torch.equal(rots[0], r) for r in rots[1:])  # a fresh variant per epoch


def test_loader_over_real_and_rendered(pascal3d_release, library, tmp_path):
    from torch.utils.data import ConcatDataset

    from bindelta.data.rendered import load_rendered
    from bindelta.render.job import RenderConfig, run_render_job

    root, _ = pascal3d_release
    run_render_job(RenderConfig(categories=["car"], n=12, out=tmp_path / "D", size=48, library=str(library)),
                   progress_bar=False)
    real = load_split(root, "train", ["car"]).samples
    rendered = load_rendered(tmp_path / "D", models="train")
    ds = ConcatDataset([Pascal3DCrops(real, size=32, train=True), RenderedImages(rendered, size=32)])
    sampler = CategoryBalancedBatchSampler([5] * len(real), [5] * len(rendered), real_per_category=2,
                                           rendered_per_category=2)
    loader = make_loader(ds, sampler, workers=1)
    batch = next(iter(loader))
    assert batch["image"].shape == (4, 3, 32, 32) and batch["real"].tolist() == [True, True, False, False]
    assert batch["image"].dtype == torch.uint8 and batch["rotation"].shape == (4, 3, 3)


def test_offline_jitter_writes_the_papers_90_variants(pascal3d_release, tmp_path):
    from bindelta.data.offline import write_jitter_variants
    from bindelta.data.rendered import load_rendered

    root, _ = pascal3d_release
    samples = load_split(root, "pascal-train", ["car"]).samples
    written = write_jitter_variants(samples, tmp_path / "J", "paper", size=32)
    assert written == {"car": 90 * len(samples)}
    back = load_rendered(tmp_path / "J")
    assert len(back) == 180
    lab = back[0].label
    np.testing.assert_allclose(back[0].rotation, g.viewpoint_to_rotation(lab.azimuth, lab.elevation, lab.theta),
                               atol=1e-7)


def test_grid_jitter_draws_walk_through_the_90_variants(pascal3d_release):
    from bindelta.data.datasets import TrainingSet
    from bindelta.data.jitter import paper_grid

    root, _ = pascal3d_release
    samples = load_split(root, "train", ["car"]).samples
    train = Pascal3DCrops(samples, size=32, train=True, jitter="grid", seed=0)
    assert train.variants == 90
    specs = [train.spec(0, epoch=3, draw=d) for d in range(90)]
    assert set(specs) == set(paper_grid())  # an epoch of 90 draws uses each variant once
    assert [train.spec(1, epoch=3, draw=d) for d in range(90)] != specs  # in each object's own order
    # the draw rides in the sampler's codes to TrainingSet
    s = CategoryBalancedBatchSampler([5] * len(samples), [], real_per_category=4, batches=3, encode_epoch=True)
    s.set_epoch(2)
    ds = TrainingSet(train, RenderedImages([], 32))
    codes = [c for b in s for c in b]
    decoded = [(divmod(divmod(c, len(samples))[0], 1 << 20), divmod(c, len(samples))[1]) for c in codes]
    assert {ep for (ep, _), _ in decoded} == {2}
    draws = [d for (_, d), _ in decoded]
    assert draws[:len(samples)] == [0] * len(samples) and max(draws) == (12 - 1) // len(samples)
    assert ds[codes[0]]["image"].shape == (3, 32, 32)
