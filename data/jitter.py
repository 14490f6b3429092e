"""3D pose jitter: new training views of a real photo, with their exact or fitted warps.

The authors' code (``setupDataAugmented_pascal3d.m``) makes up to 90 variants per object:
azimuth and elevation offsets in {-1, 0, 1} degrees, theta offsets in {-4, -2, 0, 2,
4}, each also mirrored ((a, e, theta) -> (-a, e, -theta)), warping the photo by a
homography fitted (``fitgeotrans(..., 'projective')``) to the projections of the
object's CAD vertices at the annotated and at the new viewpoint (the closest 25% of the
vertices to the camera, ``get_visibility``). Here:

* theta (in-plane rotation) only: the exact warp. Rotating the camera about its centre
  by R_d = R_new R^T moves every pixel by the homography H = K S R_d S K^-1,
  S = diag(1, -1, -1) (K the OpenCV intrinsics; S turns the Pascal3D+ / OpenGL camera
  axes of R into OpenCV's); for a theta offset this is the image rotation about the
  principal point, the same view under the new label. No CAD model is needed.
* azimuth or elevation offsets: the authors' fitted homography, from the object's CAD
  model (Pascal3D+ ``CAD/{cls}.mat``, the object's ``cad_index``; all its vertices, see
  :func:`viewpoint_homography`): the object turns
  about its own axes, so the warped crop shows (approximately) the new view. Rotating
  the camera instead would only slide the object across the photo: the crop would
  show the old view under the new label. Without a CAD model the camera rotation is
  the fallback, and it is said once (one line on stderr).

The full photo is warped (so the new crop has real pixels), the box moves with H (the
bounding box of its warped corners), and the crop is cut and resized in the same
resampling step.

Coordinates: images use PIL's pixel-edge coordinates (pixel i spans [i, i + 1)); K is
given in OpenCV's pixel-centre coordinates and shifted by +0.5 here. Pascal3D+
annotations are 1-based (MATLAB): :func:`pascal3d_intrinsics` and
:func:`pascal3d_box_edges` convert.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from PIL import Image

from bindelta.geometry import camera_centre, flip_rotation, project, viewpoint_to_rotation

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


@dataclass(frozen=True)
class CadModel:
    """An object's CAD model for the fitted warp: vertices (V, 3) in the Pascal3D+ object
    frame (as ``CAD/{cls}.mat`` holds them) and the annotated camera distance."""

    vertices: np.ndarray
    distance: float


def visible_vertices(vertices: np.ndarray, angles, distance: float, fraction: float = 0.25) -> np.ndarray:
    """The ``fraction`` of the vertices closest to the camera at viewpoint ``angles``
    (degrees), taken as the visible ones (the authors' ``get_visibility``)."""
    a, e, t = angles
    P = (vertices - camera_centre(a, e, distance)) @ viewpoint_to_rotation(a, e, t).T
    dist = np.linalg.norm(P, axis=1)
    th = np.sort(dist)[max(0, int(np.ceil(fraction * len(dist))) - 1)]
    keep = dist <= th
    return vertices[keep] if keep.sum() >= 4 else vertices


def fit_homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The 3x3 projective H (H[2, 2] = 1) minimising the algebraic error of dst ~ H src,
    by the normalised DLT (Hartley). src, dst: (N, 2), N >= 4."""
    def normaliser(p):
        c = p.mean(0)
        scale = np.sqrt(2.0) / max(np.mean(np.linalg.norm(p - c, axis=1)), 1e-12)
        return np.array([[scale, 0.0, -scale * c[0]], [0.0, scale, -scale * c[1]], [0.0, 0.0, 1.0]])

    Ts, Td = normaliser(src), normaliser(dst)
    hs = np.c_[src, np.ones(len(src))] @ Ts.T
    hd = np.c_[dst, np.ones(len(dst))] @ Td.T
    x, y = hs[:, 0], hs[:, 1]
    u, v = hd[:, 0], hd[:, 1]
    z, o = np.zeros(len(src)), np.ones(len(src))
    A = np.concatenate([np.stack([-x, -y, -o, z, z, z, u * x, u * y, u], 1),
                        np.stack([z, z, z, -x, -y, -o, v * x, v * y, v], 1)])
    Hn = np.linalg.svd(A)[2][-1].reshape(3, 3)
    H = np.linalg.inv(Td) @ Hn @ Ts
    return H / H[2, 2]


def viewpoint_homography(cad: CadModel, K: np.ndarray, angles, new_angles, fraction: float = 1.0) -> np.ndarray:
    """H in pixel-edge coordinates fitted to the projections of the CAD model's vertices at
    viewpoint ``angles`` and at ``new_angles`` (degrees), the camera distance and
    intrinsics K (OpenCV) unchanged, as the authors' jitter.

    fraction: the share of vertices closest to the camera that enter the fit. The authors
    keep 0.25 ("assumed to be visible"); bindelta fits all of them (1.0) because that
    matches a re-render of the new viewpoint better: on a bundled car at 3 units, IoU of
    the warped and the re-rendered mask 0.93 / 0.95 / 0.89 for (azimuth, elevation) offsets
    (10, 0) / (0, 8) / (-12, 6) degrees with all vertices, against 0.79 / 0.78 / 0.75 with
    the closest 25% (0.89 / 0.85 / 0.75 without any warp, 0.14 / 0.00 / 0.00 for the camera
    rotation; tests/test_data_jitter.py). At the paper's 1-degree offsets all fits agree.
    """
    pts = visible_vertices(np.asarray(cad.vertices, np.float64), angles, cad.distance, fraction)
    pp = np.array([K[0, 2] + 0.5, K[1, 2] + 0.5])  # pixel edges
    before = project(pts, *angles, cad.distance, K[0, 0], pp, 1.0)
    after = project(pts, *new_angles, cad.distance, K[0, 0], pp, 1.0)
    return fit_homography(before, after)


_FALLBACK_SAID: set = set()


def _say_fallback(what: str) -> None:
    if what not in _FALLBACK_SAID:
        _FALLBACK_SAID.add(what)
        print(f"note: {what}: no CAD model, so 3D pose jitter of azimuth and elevation rotates the camera instead "
              f"(the crop keeps its view under the new label)", file=sys.stderr)


def mirror(image: Image.Image, K: np.ndarray, R: np.ndarray, box, angles):
    """The left-right mirrored photo: (image, K, R, box, (a, e, theta)) mirrored."""
    W = image.width
    Km = K.copy()
    Km[0, 2] = (W - 1.0) - K[0, 2]
    x1, y1, x2, y2 = box
    a, e, t = angles
    return (image.transpose(Image.FLIP_LEFT_RIGHT), Km, flip_rotation(R), np.array([W - x2, y1, W - x1, y2]),
            ((-a) % 360.0, e, -t))


def jitter_homography(K: np.ndarray, R: np.ndarray, angles, spec: JitterSpec, cad: CadModel | None = None,
                      what: str = "this object"):
    """(H, R_new, new angles) of a variant (after any mirror, which the caller has applied
    to K, R and angles; ``cad`` is the un-mirrored model)."""
    a, e, t = angles
    new_angles = ((a + spec.d_azimuth) % 360.0, e + spec.d_elevation, t + spec.d_theta)
    R_new = viewpoint_to_rotation(*new_angles)
    if spec.d_azimuth or spec.d_elevation:
        if cad is not None:
            v = np.asarray(cad.vertices, np.float64) * ([-1.0, 1.0, 1.0] if spec.flip else 1.0)
            return viewpoint_homography(CadModel(v, cad.distance), K, angles, new_angles), R_new, new_angles
        _say_fallback(what)
    return rotation_homography(K, R_new @ R.T), R_new, new_angles


def apply_jitter(image: Image.Image, K: np.ndarray, R: np.ndarray, box, angles, spec: JitterSpec,
                 out_size: int = 224, cad: CadModel | None = None, what: str = "this object"):
    """A jittered, cropped view of a photo.

    Args:
        image: the full photo (PIL). K: its OpenCV intrinsics. R: the object's rotation
            (Pascal3D+ / OpenGL camera). box: the object's box, pixel edges. angles:
            (azimuth, elevation, theta) of R, degrees. cad: the object's CAD model for
            azimuth / elevation offsets (None: the camera-rotation fallback, said once
            per ``what``).
    Returns:
        (crop (out_size x out_size PIL), R_new (3, 3), (a, e, theta) new, box in the warped photo).
    """
    if spec.flip:
        image, K, R, box, angles = mirror(image, K, R, box, angles)
    H, R_new, new_angles = jitter_homography(K, R, angles, spec, cad, what)
    new_box = move_box(H, box)
    crop = warp_image(image, H, new_box, (out_size, out_size))
    return crop, R_new, new_angles, new_box
