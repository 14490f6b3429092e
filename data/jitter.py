"""3D pose jitter: new training views of a real photo by rotating the camera about its centre.

The authors' code (setupDataAugmented_pascal3d.m) makes up to 90 variants per object:
azimuth and elevation offsets in {-1, 0, 1} degrees, theta offsets in {-4, -2, 0, 2,
4}, each also mirrored ((a, e, theta) -> (-a, e, -theta)), warping the photo by a
homography fitted to projected CAD vertices. Here the warp is exact and needs no CAD
model: rotating the camera about its centre by R_d = R_new R^T moves every pixel by
the homography

    H = K S R_d S K^-1,   S = diag(1, -1, -1)

(K the OpenCV intrinsics; S turns the Pascal3D+ / OpenGL camera axes of R into
OpenCV's), after which the object's rotation relative to the camera is exactly R_new.
The full photo is warped (so the new crop has real pixels), the box moves with H (the
bounding box of its warped corners), and the crop is cut and resized in the same
resampling step.

Coordinates: images use PIL's pixel-edge coordinates (pixel i spans [i, i + 1)); K is
given in OpenCV's pixel-centre coordinates and shifted by +0.5 here. Pascal3D+
annotations are 1-based (MATLAB): :func:`pascal3d_intrinsics` and
:func:`pascal3d_box_edges` convert.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from bindelta.geometry import flip_rotation, viewpoint_to_rotation

PAPER_AZIMUTH = (-1.0, 0.0, 1.0)
PAPER_ELEVATION = (-1.0, 0.0, 1.0)
PAPER_THETA = (-4.0, -2.0, 0.0, 2.0, 4.0)
_S = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class JitterSpec:
    """Offsets in degrees, applied after the optional mirror."""

    d_azimuth: float = 0.0
    d_elevation: float = 0.0
    d_theta: float = 0.0
    flip: bool = False


def paper_grid() -> list[JitterSpec]:
    """The authors' 90 variants: 3 x 3 x 5 offsets, each plain and mirrored."""
    return [JitterSpec(a, e, t, f) for f in (False, True) for a in PAPER_AZIMUTH for e in PAPER_ELEVATION
            for t in PAPER_THETA]


def sample_jitter(rng: np.random.Generator, mode: str = "grid", flip_probability: float = 0.5,
                  ranges: tuple[float, float, float] = (1.0, 1.0, 4.0)) -> JitterSpec:
    """One random variant: 'grid' (the paper's offsets) or 'continuous' (uniform in +-ranges)."""
    flip = bool(rng.uniform() < flip_probability)
    if mode == "grid":
        return JitterSpec(float(rng.choice(PAPER_AZIMUTH)), float(rng.choice(PAPER_ELEVATION)),
                          float(rng.choice(PAPER_THETA)), flip)
    if mode == "continuous":
        a, e, t = (float(rng.uniform(-r, r)) for r in ranges)
        return JitterSpec(a, e, t, flip)
    raise ValueError(f"unknown jitter mode {mode!r}: use grid or continuous")


def pascal3d_intrinsics(camera: dict) -> np.ndarray:
    """OpenCV K (0-based pixel centres) of a Pascal3D+ camera (focal, viewport, 1-based px, py)."""
    f = float(camera["focal"]) * float(camera.get("viewport", 3000.0))
    return np.array([[f, 0.0, float(camera["px"]) - 1.0], [0.0, f, float(camera["py"]) - 1.0], [0.0, 0.0, 1.0]])


def pascal3d_box_edges(bbox) -> np.ndarray:
    """A 1-based inclusive Pascal3D+ box [x1, y1, x2, y2] as pixel edges [x1 - 1, y1 - 1, x2, y2]."""
    x1, y1, x2, y2 = (float(v) for v in bbox)
    return np.array([x1 - 1.0, y1 - 1.0, x2, y2])


def rotation_homography(K: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    """H in pixel-edge coordinates for a camera rotated about its centre by R_d (OpenGL axes).

    K: OpenCV intrinsics (pixel centres at integers).
    """
    shift = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
    Ke = shift @ K
    return Ke @ (_S @ R_d @ _S) @ np.linalg.inv(Ke)


def move_box(H: np.ndarray, box) -> np.ndarray:
    """Bounding box of the four corners of ``box`` (pixel edges) mapped by H."""
    x1, y1, x2, y2 = box
    corners = np.array([[x1, y1, 1], [x2, y1, 1], [x2, y2, 1], [x1, y2, 1]], dtype=np.float64)
    p = corners @ H.T
    p = p[:, :2] / p[:, 2:]
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


def warp_image(image: Image.Image, H: np.ndarray, out_box, out_size: tuple[int, int],
               resample=Image.BILINEAR) -> Image.Image:
    """The region ``out_box`` (pixel edges, in the warped image's frame) of ``image`` warped by
    H, resampled to ``out_size`` (width, height) in one step."""
    bx1, by1, bx2, by2 = out_box
    w, h = out_size
    A = np.array([[(bx2 - bx1) / w, 0.0, bx1], [0.0, (by2 - by1) / h, by1], [0.0, 0.0, 1.0]])
    M = np.linalg.inv(H) @ A  # output pixel -> source pixel
    M = M / M[2, 2]
    return image.transform((w, h), Image.PERSPECTIVE, tuple(M.ravel()[:8]), resample=resample)


def mirror(image: Image.Image, K: np.ndarray, R: np.ndarray, box, angles):
    """The left-right mirrored photo: (image, K, R, box, (a, e, theta)) mirrored."""
    W = image.width
    Km = K.copy()
    Km[0, 2] = (W - 1.0) - K[0, 2]
    x1, y1, x2, y2 = box
    a, e, t = angles
    return (image.transpose(Image.FLIP_LEFT_RIGHT), Km, flip_rotation(R), np.array([W - x2, y1, W - x1, y2]),
            ((-a) % 360.0, e, -t))


def apply_jitter(image: Image.Image, K: np.ndarray, R: np.ndarray, box, angles, spec: JitterSpec,
                 out_size: int = 224):
    """A jittered, cropped view of a photo.

    Args:
        image: the full photo (PIL). K: its OpenCV intrinsics. R: the object's rotation
            (Pascal3D+ / OpenGL camera). box: the object's box, pixel edges. angles:
            (azimuth, elevation, theta) of R, degrees.
    Returns:
        (crop (out_size x out_size PIL), R_new (3, 3), (a, e, theta) new, box in the warped photo).
    """
    if spec.flip:
        image, K, R, box, angles = mirror(image, K, R, box, angles)
    a, e, t = angles
    new_angles = ((a + spec.d_azimuth) % 360.0, e + spec.d_elevation, t + spec.d_theta)
    R_new = viewpoint_to_rotation(*new_angles)
    H = rotation_homography(K, R_new @ R.T)
    new_box = move_box(H, box)
    crop = warp_image(image, H, new_box, (out_size, out_size))
    return crop, R_new, new_angles, new_box
