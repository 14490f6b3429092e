"""render/recipe.py: Render for CNN's numbers: viewpoints, outliers, lights, truncation, determinism."""
import numpy as np
import pytest

from bindelta import CATEGORIES
from bindelta.render.recipe import (OUTLIER_FRACTION, PRIORS, TruncationKDE, ViewpointKDE, draw_sample, sample_lights,
                                    sample_truncation, sample_viewpoint)


def test_a_sample_depends_only_on_seed_category_and_index():
    a = repr(draw_sample(0, "car", 17, 7))  # every field, floats exactly
    assert repr(draw_sample(0, "car", 17, 7)) == a
    assert repr(draw_sample(1, "car", 17, 7)) != a and repr(draw_sample(0, "chair", 17, 7)) != a
    assert draw_sample(0, "car", 17, 7).model == 17 % 7  # models take equal shares


def test_prior_viewpoints_have_the_recipes_character():
    rng = np.random.default_rng(0)
    for cat in ("car", "chair", "bottle"):
        v = np.array([sample_viewpoint(rng, cat) for _ in range(4000)])
        a, e, t, d = v.T
        assert np.all((a >= 0) & (a < 360)) and np.all(np.abs(e) <= 85)
        inliers = np.abs(e - PRIORS[cat].elev_mean) < 3 * PRIORS[cat].elev_std
        assert abs(np.median(e[inliers]) - PRIORS[cat].elev_mean) < 2  # seen from slightly above
        assert np.all((d >= PRIORS[cat].distance[0]) & (d <= PRIORS[cat].distance[1]))
        assert abs(np.median(t)) < 1.5  # tilt near 0
    uniform = np.array([sample_viewpoint(rng, "car", "uniform") for _ in range(4000)])
    assert abs(np.mean(np.sin(np.radians(uniform[:, 1])))) < 0.05  # uniform on the sphere: sin(e) ~ U(-1, 1)
    # 'azimuth' (issue 23's test protocol): every azimuth alike, elevation -5..35, theta N(0, 6)
    a, e, t, d = np.array([sample_viewpoint(rng, "car", "azimuth") for _ in range(4000)]).T
    counts = np.histogram(a, bins=12, range=(0, 360))[0]
    assert counts.min() > 250 and counts.max() < 420  # ~333 a bin: no direction favoured
    assert e.min() >= -5 and e.max() <= 35 and abs(e.mean() - 15) < 1
    assert abs(t.std() - 6) < 0.4 and abs(t.mean()) < 0.5


def test_lights_and_truncation_follow_the_recipe():
    rng = np.random.default_rng(1)
    lights = [sample_lights(rng) for _ in range(3000)]
    counts = np.bincount([len(l.points) for l in lights], minlength=7)
    assert len(counts) == 7 and counts.min() > 300  # 0-6 point lights, uniform
    assert 0 <= min(l.ambient for l in lights) and max(l.ambient for l in lights) <= 1
    energies = np.array([p.energy for l in lights for p in l.points])
    assert abs(energies.mean() - 2.0) < 0.15 and abs(energies.std() - 2.0) < 0.15  # N(2, 2)
    offsets = np.array([sample_truncation(rng) for _ in range(3000)])
    assert offsets.shape == (3000, 4) and np.all(np.abs(offsets) <= 0.5 + 1e-9)


def test_kdes_round_trip_through_their_file_format_and_keep_the_outliers():
    data = np.c_[np.full(50, 40.0), np.full(50, 10.0), np.zeros(50), np.full(50, 5.0)]
    kde = ViewpointKDE(data, np.array([1.0, 1.0, 1.0, 0.5]), 12.0, 0.0)
    back = ViewpointKDE.from_json(kde.to_json())
    np.testing.assert_array_equal(back.data, kde.data) and np.testing.assert_array_equal(back.bandwidth, kde.bandwidth)
    rng = np.random.default_rng(2)
    v = np.array([sample_viewpoint(rng, "car", "kde", back) for _ in range(5000)])
    near = np.abs(v[:, 0] - 40) < 5
    assert abs(near.mean() - (1 - OUTLIER_FRACTION)) < 0.03  # 20% outliers over the whole circle
    t = TruncationKDE.from_json(TruncationKDE(np.zeros((5, 4)), np.full(4, 0.01)).to_json())
    assert t.data.shape == (5, 4)
    with pytest.raises(ValueError, match="need a Pascal3D"):
        sample_viewpoint(rng, "car", "kde", None)


def test_every_category_has_a_prior():
    assert set(PRIORS) == set(CATEGORIES)


def test_composite_pastes_the_render_where_the_mask_is_set():
    """SampleRenderer._composite without supersampling is the blend at alpha 0 or 1: the
    render's pixels where the mask is set, the background's elsewhere (PIL's composite,
    bit for bit what numpy's where gives), over a background given as a PIL image."""
    from types import SimpleNamespace

    from PIL import Image

    from bindelta.render.engine import SampleRenderer

    rng = np.random.default_rng(2)
    color = np.flip(rng.integers(0, 256, (24, 24, 3), dtype=np.uint8), axis=0)  # a flipped read-back
    mask = rng.uniform(size=(24, 24)) < 0.6
    bg = rng.integers(0, 256, (24, 24, 3), dtype=np.uint8)
    image, alpha = SampleRenderer._composite(SimpleNamespace(ss=1, size=24), color, mask, Image.fromarray(bg))
    assert image.mode == "RGB" and image.size == (24, 24) and alpha is mask
    assert np.array_equal(np.asarray(image), np.where(mask[..., None], color, bg))
    # supersampled (k = 2): fully covered blocks keep the render's mean, empty ones the background
    image2, alpha2 = SampleRenderer._composite(SimpleNamespace(ss=2, size=12), color, mask, Image.fromarray(bg[::2, ::2]))
    full = mask.reshape(12, 2, 12, 2).all((1, 3))
    assert np.allclose(alpha2[full], 1.0) and np.asarray(image2).shape == (12, 12, 3)
    empty = ~mask.reshape(12, 2, 12, 2).any((1, 3))
    assert np.array_equal(np.asarray(image2)[empty], bg[::2, ::2][empty])
