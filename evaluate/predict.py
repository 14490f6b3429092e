"""`bindelta predict`: the pose of one object in one photo, with the top-k hypotheses.

The crop is the given box (default: the whole image), resized to the checkpoint's
input size as in training. For bin models the top-k bins come with their
probabilities and refined poses: for a symmetric object several bins are likely, and
that multimodal answer is printed, not hidden. ``--overlay`` draws the category's CAD
model (the bundled library's first model) at the predicted pose over the box.
``--tta mirror`` and ``--ensemble RUN`` pool answers as ``eval`` does (the crop's mirror
image; other runs of the same model), not the paper's prediction.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from bindelta import CATEGORIES
from bindelta.errors import BindeltaError
from bindelta.geometry import rotation_to_viewpoint, so3_log

log = logging.getLogger(__name__)


class PredictInputError(BindeltaError):
    """Bad input to predict (one line; exit code 2)."""


#: the largest photo predict decodes (its pixels are decoded once; a larger one is refused)
MAX_PIXELS = 100_000_000
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def read_box(spec: str | None, size: tuple[int, int]) -> tuple[float, float, float, float]:
    """'x1,y1,x2,y2' (pixel edges, 0-based) against the image size; None: the whole image.

    A box that lies partly outside the image is clipped to it (and a line says so); one
    with no area inside is an error."""
    w, h = size
    if spec is None:
        return (0.0, 0.0, float(w), float(h))
    try:
        x1, y1, x2, y2 = (float(v) for v in spec.split(","))
    except ValueError:
        raise PredictInputError(f"--bbox {spec!r}: give four numbers x1,y1,x2,y2") from None
    if not all(np.isfinite([x1, y1, x2, y2])) or x1 >= x2 or y1 >= y2:
        raise PredictInputError(f"--bbox {spec}: give x1 < x2 and y1 < y2 (pixels)")
    clipped = (max(0.0, x1), max(0.0, y1), min(float(w), x2), min(float(h), y2))
    if clipped[0] >= clipped[2] or clipped[1] >= clipped[3]:
        raise PredictInputError(f"--bbox {spec}: entirely outside the {w}x{h} image")
    if clipped != (x1, y1, x2, y2):
        log.info("--bbox %s reaches outside the %dx%d image: clipped to %s", spec, w, h,
                 ",".join(f"{v:g}" for v in clipped))
    return clipped


def check_image_out(option: str, path) -> None:
    """PredictInputError unless ``path`` names a PNG or JPEG file to write."""
    if Path(path).suffix.lower() not in IMAGE_SUFFIXES:
        raise PredictInputError(f"{option} {path}: give a .png or .jpg file name")


def open_photo(image_path) -> Image.Image:
    """The photo, opened lazily (decoded by the crop), after checking it is a readable image
    of at most MAX_PIXELS pixels."""
    try:
        image = Image.open(image_path)
        image.size  # noqa: B018 - parses the header
    except FileNotFoundError:
        raise PredictInputError(f"{image_path}: no such file") from None
    except IsADirectoryError:
        raise PredictInputError(f"{image_path}: a folder, not an image") from None
    except Exception as exc:  # noqa: BLE001 - PIL raises many kinds
        raise PredictInputError(f"{image_path}: not an image ({type(exc).__name__})") from None
    w, h = image.size
    if w * h > MAX_PIXELS:
        raise PredictInputError(f"{image_path}: {w}x{h} pixels is more than {MAX_PIXELS // 1_000_000} megapixels; "
                                f"cut or shrink the photo around the object first")
    return image


def predict_image(image_path, category: str, checkpoint, bbox: str | None = None, top_k: int = 3,
                  device: str = "cpu", tta: str = "none", ensemble=()) -> dict:
    """The prediction as a JSON-able dict. tta: none, or mirror (the crop and its left-right
    mirror image pooled, :func:`bindelta.train.predict.predict_mirrored`; bin models; a
    category of MIRROR_ASYMMETRIC keeps the crop's own answer); the top-k stay the crop's.

    ensemble: other run folders of the checkpoint's model (e.g. other training seeds), as
    ``eval --ensemble``: every trial's answers on the crop (and, with tta mirror, on its
    mirror image) pooled with the checkpoint's (bin models; not the paper's); the top-k stay
    the checkpoint's own. The result's ``ensemble`` lists the members' checkpoint files."""
    from bindelta.train.checkpoint import load_model
    from bindelta.train.predict import top_k_poses

    if top_k < 1:
        raise PredictInputError(f"--top-k must be at least 1 (got {top_k})")
    if tta not in ("none", "mirror"):
        raise PredictInputError(f"--tta {tta!r}: use none or mirror")
    image = open_photo(image_path)
    net, dic, cfg = load_model(checkpoint, device)
    trained = cfg.get("categories", list(CATEGORIES))
    if category not in trained:
        raise PredictInputError(f"--category {category!r}: the checkpoint was trained on {', '.join(trained)}")
    spec = net.spec
    if spec.head == "regression" and (tta == "mirror" or ensemble):
        raise PredictInputError(f"--{'tta mirror' if tta == 'mirror' else 'ensemble'} pools the bins of bin models' "
                                f"answers; {spec.name} regresses one pose (predict without it)")
    members, member_files = _members(checkpoint, cfg, ensemble, device)
    box = read_box(bbox, image.size)
    crop = _crop(image, image_path, box, cfg["size"])
    R, out = _pose(net, dic, members, crop, category, tta == "mirror", device)
    R = R[0].double().cpu().numpy()
    a, e, t = (float(v) for v in rotation_to_viewpoint(R))
    result = {"image": str(image_path), "category": category, "model": cfg["model"], "bbox": list(box),
              "tta": tta, "azimuth": a, "elevation": e, "theta": t, "axis_angle": so3_log(R).tolist(), "rotation": R.tolist()}
    if member_files:
        result["ensemble"] = member_files
    if spec.head != "regression":
        bins, p, Rk = top_k_poses(spec, out, dic, top_k)
        result["top_k"] = []
        for j in range(bins.shape[1]):
            Rj = Rk[0, j].double().cpu().numpy()
            aj, ej, tj = (float(v) for v in rotation_to_viewpoint(Rj))
            result["top_k"].append({"bin": int(bins[0, j]), "probability": float(p[0, j]),
                                    "azimuth": aj, "elevation": ej, "theta": tj, "rotation": Rj.tolist()})
    return result


def _members(checkpoint, cfg: dict, ensemble, device: str) -> tuple[list, list[str]]:
    """([(net, dic)], checkpoint files) of ``--ensemble``'s run folders, each checked to be the
    checkpoint's model at its size on its categories (one line otherwise, as eval says it)."""
    from bindelta.evaluate.evaluator import check_members, ensemble_members

    if not ensemble:
        return [], []
    members, files = ensemble_members(ensemble, "last", device)
    check_members(Path(checkpoint), cfg, members)
    return [(m, d) for m, d, _ in members], files


def _crop(image: Image.Image, image_path, box, size: int) -> Image.Image:
    """The box of the photo resized to the network's input (size x size, RGB), as in training."""
    try:
        if image.mode not in ("RGB", "L"):
            image = image.convert("RGB")
        return image.resize((size, size), Image.BILINEAR, box=box).convert("RGB")
    except Exception as exc:  # noqa: BLE001 - a truncated file fails only when decoded
        raise PredictInputError(f"{image_path}: the image data is damaged ({type(exc).__name__})") from None


@torch.no_grad()
def _pose(net, dic, members: list, crop: Image.Image, category: str, mirror: bool, device: str):
    """((1, 3, 3) pose, the checkpoint's own outputs on the crop): the paper's prediction, or,
    with ``mirror`` or ``members``, every network's passes pooled (predict_mirrored)."""
    from bindelta.data.datasets import to_tensor
    from bindelta.train.predict import MIRROR_ASYMMETRIC, predict, predict_mirrored

    x, c = to_tensor(crop)[None].to(device), torch.tensor([CATEGORIES.index(category)], device=device)

    def answer(model):  # (out, out_mirror or None) of one network
        out = {k: v.float() for k, v in model(x, c).items()}
        return out, ({k: v.float() for k, v in model(x.flip(-1), c).items()} if mirror else None)

    out, out_mirror = answer(net)
    if not (mirror or members):
        return predict(net.spec, out, dic)[0], out
    use_mirror = torch.tensor([category not in MIRROR_ASYMMETRIC])
    return predict_mirrored(net.spec, out, out_mirror, dic, use_mirror,
                            tuple((*answer(m), d) for m, d in members)), out


def overlay(image_path, result: dict, out_path, backend: str | None = None) -> None:
    """The category's CAD model at the predicted pose, blended over the box (``out_path``:
    a .png or .jpg file)."""
    check_image_out("--overlay", out_path)
    from bindelta.assets.library import default_model_path
    from bindelta.assets.loaders import load_model as load_cad
    from bindelta.evaluate.plots import model_figure
    from bindelta.render.offscreen import OffscreenRenderer
    from bindelta.render.scene import display_scene

    image = Image.open(image_path).convert("RGB")
    x1, y1, x2, y2 = (int(round(v)) for v in result["bbox"])
    side = max(64, min(512, max(x2 - x1, y2 - y1)))
    scene = display_scene(load_cad(default_model_path(result["category"])).scene, ambient=0.5, backend=backend)
    with OffscreenRenderer(side, side, backend=backend) as r:
        fig, m = model_figure(r, scene, np.asarray(result["rotation"]), with_mask=True)
    # the model's own tight box is fitted to the object's box, as a crop is fitted in training
    ys, xs = np.nonzero(m)
    tight = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    size = (x2 - x1, y2 - y1)
    drawn = Image.fromarray(fig).resize(size, box=tight)
    mask = Image.fromarray((m * 160).astype(np.uint8)).resize(size, box=tight)  # 60% opaque over the photo
    image.paste(drawn, (x1, y1), mask)
    try:
        image.save(out_path)
    except OSError as exc:
        raise PredictInputError(f"--overlay {out_path}: cannot write it ({exc.strerror or type(exc).__name__})") from None
