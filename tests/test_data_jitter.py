"""3D pose jitter checked against the renderer: warping an image by H = K S R_d S K^-1 equals
rendering with the camera rotated by R_d about its centre."""
import numpy as np
import pytest
from PIL import Image

from bindelta import geometry as g
from bindelta.data.jitter import (CadModel, JitterSpec, apply_jitter, fit_homography, jitter_homography, mirror,
                                  move_box, paper_grid, rotation_homography, sample_jitter, viewpoint_homography,
                                  warp_image)

SIZE = 256
K = np.array([[420.0, 0.0, 131.5], [0.0, 420.0, 121.5], [0.0, 0.0, 1.0]])  # off-centre principal point


@pytest.fixture(scope="module")
def car_model(library):
    from bindelta.assets.library import library_models
    from bindelta.assets.loaders import load_model

    return load_model(library_models(library, category="car")[0].path).scene


@pytest.fixture(scope="module")
def car_renderer(car_model):
    from bindelta.render.offscreen import OffscreenRenderer
    from bindelta.render.scene import model_scene

    scene = model_scene(car_model)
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


def test_fit_homography_recovers_a_projective_map():
    rng = np.random.default_rng(0)
    H = np.array([[1.1, 0.05, 3.0], [-0.02, 0.95, -4.0], [1e-4, -2e-4, 1.0]])
    src = rng.uniform(0, 200, (30, 2))
    dst = np.c_[src, np.ones(30)] @ H.T
    dst = dst[:, :2] / dst[:, 2:]
    np.testing.assert_allclose(fit_homography(src, dst), H, atol=1e-9)


@pytest.mark.parametrize("delta", [(10, 0), (0, 8), (-12, 6)])
def test_cad_fitted_warp_shows_the_new_view_where_the_camera_pan_only_slides_the_object(car_renderer, car_model,
                                                                                         delta):
    """Azimuth / elevation jitter with the object's CAD model (the authors' fitted homography)
    against the re-rendered new viewpoint: a much better match than rotating the camera."""
    a, e, t, d = 40.0, 12.0, 3.0, 3.0
    R = g.viewpoint_to_rotation(a, e, t)
    before = car_renderer(R, g.camera_centre(a, e, d))
    new = (a + delta[0], e + delta[1], t)
    direct = car_renderer(g.viewpoint_to_rotation(*new), g.camera_centre(new[0], new[1], d))
    cad = CadModel(car_model.to_geometry().vertices, d)
    img = Image.fromarray(before.astype(np.uint8) * 255)

    def warped(H):
        return np.asarray(warp_image(img, H, (0, 0, SIZE, SIZE), (SIZE, SIZE))) > 127

    fitted = iou(warped(viewpoint_homography(cad, K, (a, e, t), new)), direct)
    pan = iou(warped(rotation_homography(K, g.viewpoint_to_rotation(*new) @ R.T)), direct)
    assert fitted > 0.85 and fitted > pan + 0.1, (fitted, pan)
    assert fitted > iou(before, direct)  # it also beats leaving the photo as it is
    # apply_jitter takes the fitted warp whenever a CAD model is given for such offsets ...
    spec = JitterSpec(float(delta[0]), float(delta[1]), 0.0)
    H, R_new, angles = jitter_homography(K, R, (a, e, t), spec, cad)
    np.testing.assert_allclose(H, viewpoint_homography(cad, K, (a, e, t), new))
    np.testing.assert_allclose(R_new, g.viewpoint_to_rotation(*new))


def test_theta_only_keeps_the_exact_warp_and_no_cad_falls_back_once(car_model, capsys):
    a, e, t, d = 40.0, 12.0, 3.0, 3.0
    R = g.viewpoint_to_rotation(a, e, t)
    cad = CadModel(car_model.to_geometry().vertices, d)
    H, R_new, _ = jitter_homography(K, R, (a, e, t), JitterSpec(0.0, 0.0, 4.0), cad)
    np.testing.assert_allclose(H, rotation_homography(K, R_new @ R.T))
    # for a theta offset the fitted homography is that exact warp too
    np.testing.assert_allclose(viewpoint_homography(cad, K, (a, e, t), (a, e, t + 4.0)), H / H[2, 2], atol=1e-6)
    for _ in range(3):
        H, R_new, _ = jitter_homography(K, R, (a, e, t), JitterSpec(1.0, 0.0, 0.0), None, what="car test#0")
        np.testing.assert_allclose(H, rotation_homography(K, R_new @ R.T))
    err = capsys.readouterr().err
    assert err.count("car test#0: no CAD model") == 1
