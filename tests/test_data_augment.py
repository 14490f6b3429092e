"""data/augment.py: photo-like augmentation of renders, deterministic per draw, label kept."""
import numpy as np
import torch
from PIL import Image

from bindelta.data.augment import Augmentation


def image():
    a = np.zeros((64, 64, 3), np.uint8)
    a[16:48, 20:44] = (200, 120, 40)  # an object on a dark background
    return Image.fromarray(a)


def test_same_draw_same_image_other_draw_other_image():
    aug = Augmentation()
    a = np.asarray(aug(image(), np.random.default_rng([0, 1, 2])))
    b = np.asarray(aug(image(), np.random.default_rng([0, 1, 2])))
    c = np.asarray(aug(image(), np.random.default_rng([0, 1, 3])))
    assert a.shape == (64, 64, 3) and np.array_equal(a, b) and not np.array_equal(a, c)


def test_box_jitter_moves_and_scales_the_object_a_little():
    aug = Augmentation(colour=0.0, blur_p=0.0, noise_p=0.0, jpeg_p=0.0)
    centres, areas = [], []
    for k in range(60):
        out = np.asarray(aug(image(), np.random.default_rng(k)))
        ys, xs = np.nonzero(out[..., 0] > 100)
        centres.append((xs.mean(), ys.mean()))
        areas.append(len(xs))
    centres, areas = np.array(centres), np.array(areas)
    assert np.abs(centres - [31.5, 31.5]).max() < 0.06 * 64 / 0.9 + 2  # within the shift range
    assert centres.std(0).min() > 0.5 and np.ptp(areas) > 0.1 * np.mean(areas)  # it does move and scale


def test_rendered_images_are_augmented_only_when_asked(library, tmp_path):
    from bindelta.data.datasets import RenderedImages
    from bindelta.data.rendered import load_rendered
    from bindelta.render.job import RenderConfig, run_render_job

    run_render_job(RenderConfig(categories=["car"], n=4, size=32, out=tmp_path / "D", library=str(library)),
                   progress_bar=False)
    samples = load_rendered(tmp_path / "D")
    plain = RenderedImages(samples, 32)
    aug = RenderedImages(samples, 32, augment=Augmentation(), seed=0)
    assert torch.equal(plain.get(0, 0, 0)["image"], plain.get(0, 5, 3)["image"])
    a, b = aug.get(0, 0, 0), aug.get(0, 0, 1)
    assert a["image"].dtype == torch.uint8 and not torch.equal(a["image"], b["image"])
    assert torch.equal(a["rotation"], plain.get(0, 0, 0)["rotation"])  # the label is kept
    assert torch.equal(aug.get(0, 0, 0)["image"], a["image"])  # deterministic


def test_random_erasing_fills_one_rectangle_with_noise_and_is_off_by_default():
    flat = Image.fromarray(np.full((64, 64, 3), 128, np.uint8))
    quiet = dict(shift=0.0, scale=0.0, colour=0.0, blur_p=0.0, noise_p=0.0, jpeg_p=0.0)
    # off (the default): no draw is made for it, so every other draw is as before
    assert np.array_equal(np.asarray(Augmentation(**quiet)(flat, np.random.default_rng(3))), np.asarray(flat))
    assert np.array_equal(np.asarray(Augmentation()(image(), np.random.default_rng(5))),
                          np.asarray(Augmentation(erase_p=0.0)(image(), np.random.default_rng(5))))
    aug = Augmentation(erase_p=1.0, **quiet)
    shares = []
    for k in range(40):
        out = np.asarray(aug(flat, np.random.default_rng(k)))
        changed = np.nonzero((out != 128).any(-1))
        ys, xs = changed
        # one axis-aligned rectangle: the changed pixels' bounding box is (nearly) all changed
        box = (ys.max() - ys.min() + 1) * (xs.max() - xs.min() + 1)
        assert len(ys) > 0.97 * box
        shares.append(box / 64 ** 2)
        assert out[changed].std() > 50  # random grey levels, not one colour
    assert 0.015 < min(shares) and max(shares) < 0.35 and np.ptp(shares) > 0.1


def test_erase_needs_augment_and_a_probability():
    import pytest

    from bindelta.errors import BindeltaError
    from bindelta.train.trainer import TrainConfig

    with pytest.raises(BindeltaError, match="add --augment"):
        TrainConfig.resolve("M_G+", "out", erase=0.5)
    with pytest.raises(BindeltaError, match=r"--erase must be a probability in \[0, 1\]"):
        TrainConfig.resolve("M_G+", "out", erase=1.5, augment=True)
    assert TrainConfig.resolve("M_G+", "out", erase=0.5, augment=True).erase == 0.5
