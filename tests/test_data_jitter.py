"""3D pose jitter checked against the renderer: warping an image by H = K S R_d S K^-1 equals
rendering with the camera rotated by R_d about its centre."""
import numpy as np
import pytest
from PIL import Image

from bindelta import geometry as g
from bindelta.data.jitter import (JitterSpec, apply_jitter, mirror, move_box, paper_grid, rotation_homography,
                                  sample_jitter, warp_image)

SIZE = 256
K = np.array([[420.0, 0.0, 131.5], [0.0, 420.0, 121.5], [0.0, 0.0, 1.0]])  # off-centre principal point


@pytest.fixture(scope="module")
def car_renderer(library):
    from bindelta.assets.library import library_models
    from bindelta.assets.loaders import load_model
    from bindelta.render.offscreen import OffscreenRenderer
    from bindelta.render.scene import model_scene

    scene = model_scene(load_model(library_models(library, category="car")[0].path).scene)
    with OffscreenRenderer(SIZE, SIZE) as r:
        def render_mask(R_obj_to_cam, C):
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = R_obj_to_cam.T, C
            _, depth = r.render_intrinsics(scene, pose, K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5, 0.1, 20.0)
            return depth > 0
        yield render_mask


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


@pytest.mark.parametrize("delta", [(1, 1, 4), (-1, 0, -2), (6, -4, 12), (0, 0, 30)])
def test_warp_equals_rendering_the_rotated_camera(car_renderer, delta):
    a, e, t, d = 40.0, 12.0, 3.0, 3.0
    R = g.viewpoint_to_rotation(a, e, t)
    C = g.camera_centre(a, e, d)
    before = car_renderer(R, C)
    R_new = g.viewpoint_to_rotation(a + delta[0], e + delta[1], t + delta[2])
    direct = car_renderer(R_new, C)
    H = rotation_homography(K, R_new @ R.T)
    warped = np.asarray(warp_image(Image.fromarray(before.astype(np.uint8) * 255), H, (0, 0, SIZE, SIZE),
                                   (SIZE, SIZE))) > 127
    assert direct.sum() > 1000
    assert iou(warped, direct) > 0.95, iou(warped, direct)
    assert iou(before, direct) < iou(warped, direct)  # the warp did something


def test_mirror_equals_rendering_the_flipped_viewpoint(car_renderer):
    """Cars are left-right symmetric: the mirrored image is the flipped viewpoint's render."""
    a, e, t, d = 40.0, 12.0, 8.0, 3.0
    before = car_renderer(g.viewpoint_to_rotation(a, e, t), g.camera_centre(a, e, d))
    img, Km, Rm, _, (fa, fe, ft) = mirror(Image.fromarray(before.astype(np.uint8) * 255), K,
                                          g.viewpoint_to_rotation(a, e, t), np.array([0, 0, SIZE, SIZE]), (a, e, t))
    np.testing.assert_allclose(Rm, g.viewpoint_to_rotation(fa, fe, ft), atol=1e-12)
    assert Km[0, 2] == pytest.approx(SIZE - 1 - K[0, 2])
    # render the flipped viewpoint through the mirrored camera and compare
    direct_K = K.copy()
    K[0, 2] = Km[0, 2]
    try:
        direct = car_renderer(Rm, g.camera_centre(fa, fe, d))
    finally:
        K[:] = direct_K
    assert iou(np.asarray(img) > 127, direct) > 0.95


def test_apply_jitter_label_and_box(car_renderer):
    a, e, t, d = 120.0, 8.0, -2.0, 3.0
    R = g.viewpoint_to_rotation(a, e, t)
    mask = car_renderer(R, g.camera_centre(a, e, d))
    ys, xs = np.nonzero(mask)
    box = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)
    spec = JitterSpec(1.0, -1.0, 4.0, flip=False)
    crop, R_new, angles, new_box = apply_jitter(Image.fromarray(mask.astype(np.uint8) * 255), K, R, box, (a, e, t),
                                                spec, out_size=64)
    assert crop.size == (64, 64)
    assert angles == pytest.approx((121.0, 7.0, 2.0))
    np.testing.assert_allclose(R_new, g.viewpoint_to_rotation(*angles))
    np.testing.assert_allclose(new_box, move_box(rotation_homography(K, R_new @ R.T), box))
    m = np.asarray(crop) > 127
    ys, xs = np.nonzero(m)
    # the moved box frames the object: it spans most of the crop (the box of the warped
    # corners is a little larger than the object once theta turns it)
    assert m.mean() > 0.3 and np.ptp(xs) > 0.75 * 64 and np.ptp(ys) > 0.75 * 64


def test_paper_grid_and_sampling():
    grid = paper_grid()
    assert len(grid) == 90 and len(set(grid)) == 90 and sum(s.flip for s in grid) == 45
    rng = np.random.default_rng(0)
    for mode in ("grid", "continuous"):
        specs = [sample_jitter(rng, mode) for _ in range(500)]
        assert max(abs(s.d_azimuth) for s in specs) <= 1 and max(abs(s.d_theta) for s in specs) <= 4
        assert 0.4 < np.mean([s.flip for s in specs]) < 0.6
    with pytest.raises(ValueError, match="unknown jitter mode"):
        sample_jitter(rng, "random")
