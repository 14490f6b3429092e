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
