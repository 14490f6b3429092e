"""Validation during training: MedErr and Acc_pi/6 on a held-out set after each epoch.

The set (``train --val``):

* ``rendered``: the held-out models' renders of ``--rendered`` (models 7, 8, 9 of every
  ten: never trained on);
* ``pascal-val``: Pascal3D+'s pascal-val objects of ``--pascal3d`` (the paper's test set;
  with it the curve is the test curve the authors printed after every epoch);
* ``auto`` (the default): ``rendered`` when the rendered set has held-out models, else none;
* ``none``.

At most ``--val-limit`` objects a category are used (evenly spaced through the set, the
same ones every time), so that a validation costs a small share of an epoch. The metric
is the evaluation's (docs/conventions.md): the geodesic error in degrees, its median per
category (MedErr), the share below 30 degrees (Acc_pi/6) and their plain means over the
categories present, and the share of errors above 150 degrees (``flip``: seen from the
wrong end; not a metric of the paper). ``bindelta eval`` computes the same on the whole set,
with these same functions (:func:`summarize`, :func:`angle_errors_deg`, :func:`predict_all`).
"""
from __future__ import annotations

import numpy as np
import torch

from bindelta import CATEGORIES
from bindelta.errors import BindeltaError
from bindelta.geometry import geodesic_distance

VAL_CHOICES = ("auto", "rendered", "pascal-val", "none")
ACC_THRESHOLD_DEG = 30.0
FLIP_THRESHOLD_DEG = 150.0  # an error above this: the object taken for its own back view (issue 23)


class ValidationError(BindeltaError):
    """The validation set cannot be made as asked (one line)."""


def every_kth(samples: list, limit: int) -> list:
    """At most ``limit`` of each category's ``samples``, evenly spaced, in their order."""
    out = []
    for c in CATEGORIES:
        own = [s for s in samples if s.category == c]
        if len(own) > limit:
            own = [own[i] for i in np.linspace(0, len(own) - 1, limit).round().astype(int)]
        out += own
    return out


def validation_set(val: str, rendered, pascal3d, categories, size: int, limit: int):
    """(the dataset, its name) for ``val`` (see the module docstring), or (None, None)."""
    if val not in VAL_CHOICES:
        raise ValidationError(f"--val {val!r}: use one of {', '.join(VAL_CHOICES)}")
    if val == "none":
        return None, None
    if val == "pascal-val" or (val == "auto" and pascal3d and not rendered):
        if not pascal3d:
            raise ValidationError("--val pascal-val needs --pascal3d ROOT (a Pascal3D+ release 1.1 folder)")
        from bindelta.data.datasets import Pascal3DCrops
        from bindelta.data.pascal3d import Pascal3DError, load_split

        try:
            samples = load_split(pascal3d, "pascal-val", categories).samples
        except Pascal3DError as exc:
            raise ValidationError(str(exc)) from exc
        return Pascal3DCrops(every_kth(samples, limit), size, train=False), "pascal-val"
    if not rendered:
        if val == "rendered":
            raise ValidationError("--val rendered needs --rendered DATA (with held-out models)")
        return None, None
    from bindelta.data.datasets import RenderedImages
    from bindelta.data.rendered import RenderedDataError, load_rendered
    from bindelta.shards import categories_present

    try:
        samples = load_rendered(rendered, categories_present(rendered, categories), models="test")
    except RenderedDataError as exc:
        raise ValidationError(str(exc)) from exc
    if not samples:
        if val == "rendered":
            raise ValidationError(f"--val rendered: {rendered} has no renders of held-out models")
        return None, None
    return RenderedImages(every_kth(samples, limit), size), "rendered"


@torch.no_grad()
def predict_all(net, spec, dic, dataset, batch: int = 64, device="cpu", top_k: int = 0, mirror: bool = False,
                mirror_asymmetric: tuple[str, ...] | None = None, members: tuple = ()):
    """(R_pred (N, 3, 3), R_true (N, 3, 3), categories (N,), top-k list or None) of the
    network over ``dataset`` in its order (the network in eval mode; its mode and torch's
    random state are restored, so a validation leaves training exactly as it was).

    mirror: also forward each image flipped left-right and pool the two answers
    (:func:`bindelta.train.predict.predict_mirrored`; bin models; not for the categories of
    MIRROR_ASYMMETRIC, or ``mirror_asymmetric`` when given); the top-k hypotheses stay the
    image's own.

    members: an ensemble's other networks, ``(net, dic)`` pairs of the same model (eval
    --ensemble): each forwards the same images (and mirror images) and every answer is pooled
    (:func:`~bindelta.train.predict.predict_mirrored`); the top-k stay ``net``'s."""
    from torch.utils.data import DataLoader

    from bindelta.train.predict import MIRROR_ASYMMETRIC, predict, predict_mirrored, top_k_poses

    if mirror and spec.head == "regression":
        raise ValidationError(f"--tta mirror pools the bins of a bin model's two answers; {spec.name} regresses "
                              f"one pose (evaluate it without --tta)")
    if members and spec.head == "regression":
        raise ValidationError(f"--ensemble pools the bins of bin models' answers; {spec.name} regresses one pose")
    left_alone = MIRROR_ASYMMETRIC if mirror_asymmetric is None else mirror_asymmetric
    asymmetric = torch.tensor([c in left_alone for c in CATEGORIES])

    was_training = net.training
    net.eval()
    for m, _ in members:
        m.eval()
    rng = torch.random.get_rng_state()  # a DataLoader draws its base seed from it: training must not notice
    preds, truths, cats, tops = [], [], [], []

    def answer(model, images, category):  # (out, out_mirror or None) of one network
        out = _float(model(images.contiguous(memory_format=torch.channels_last), category))
        return out, (_float(model(images.flip(-1).contiguous(memory_format=torch.channels_last), category))
                     if mirror else None)

    try:
        for b in DataLoader(dataset, batch_size=batch, shuffle=False, num_workers=0):
            images, category = b["image"].to(device), b["category"].to(device)
            out, out_mirror = answer(net, images, category)
            if mirror or members:
                R = predict_mirrored(spec, out, out_mirror, dic, ~asymmetric[b["category"]],
                                     tuple((*answer(m, images, category), d) for m, d in members))
            else:
                R, _ = predict(spec, out, dic)
            preds.append(R.cpu().double().numpy())
            truths.append(b["rotation"].double().numpy())
            cats += [CATEGORIES[int(c)] for c in b["category"]]
            if top_k and spec.head != "regression":
                bins, p, Rk = top_k_poses(spec, out, dic, top_k)
                tops += [{"bins": bins[i].tolist(), "probabilities": np.round(p[i].cpu().numpy(), 6).tolist(),
                          "rotations": np.round(Rk[i].cpu().numpy(), 6).tolist()} for i in range(len(bins))]
    finally:
        net.train(was_training)
        torch.random.set_rng_state(rng)
    return np.concatenate(preds), np.concatenate(truths), cats, (tops or None)


def _float(out: dict) -> dict:
    return {k: v.float() for k, v in out.items()}


def scores(R_pred, R_true, categories) -> dict:
    """:func:`summarize` of the predictions' errors (the module docstring)."""
    return summarize(angle_errors_deg(R_pred, R_true), categories)


def angle_errors_deg(R_pred, R_true) -> np.ndarray:
    """(N,) geodesic errors in degrees of (N, 3, 3) prediction and ground-truth rotations."""
    return np.degrees(np.asarray(geodesic_distance(np.asarray(R_pred, np.float64), np.asarray(R_true, np.float64))))


def _cell_stats(e: np.ndarray) -> dict:
    return {"n": int(len(e)), "mederr_deg": float(np.median(e)), "acc": float(np.mean(e < ACC_THRESHOLD_DEG)),
            "flip": float(np.mean(e > FLIP_THRESHOLD_DEG))}


def summarize(errors_deg, categories, models=None) -> dict:
    """{'per_category': {c: {n, mederr_deg, acc, flip}}, 'mean': {mederr_deg, acc, flip}} over
    the categories present; ``flip`` is the share of errors above FLIP_THRESHOLD_DEG (150
    degrees: the object seen from the wrong end, issue 23), not a metric of the paper.
    With ``models`` (a model id per error), also 'per_model': {id: {category, n, ...}}."""
    e = np.asarray(errors_deg, dtype=np.float64)
    cats = np.asarray(categories)
    per = {}
    for c in CATEGORIES:
        m = cats == c
        if m.any():
            per[c] = _cell_stats(e[m])
    mean = {k: float(np.mean([v[k] for v in per.values()])) if per else float("nan")
            for k in ("mederr_deg", "acc", "flip")}
    out = {"per_category": per, "mean": mean}
    if models is not None:
        ids = np.asarray([str(x) for x in models])
        out["per_model"] = {}
        for mid in sorted(set(ids.tolist())):
            m = ids == mid
            out["per_model"][mid] = {"category": str(cats[m][0]), **_cell_stats(e[m])}
    return out


def draw_axes(image: np.ndarray, R_pred: np.ndarray, R_true: np.ndarray) -> np.ndarray:
    """``image`` (H, W, 3) uint8 with the object's axes drawn from its centre at the true pose
    (thin) and the predicted one (thick): x red, y green, z (up) blue, each axis as the camera
    sees it (the first two entries of each column of R: camera x right, y up; orthographic)."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(image).convert("RGB")
    h, w = image.shape[:2]
    draw = ImageDraw.Draw(im)
    c = np.array([w / 2, h / 2])
    length = 0.35 * min(w, h)
    for R, width in ((R_true, 1), (R_pred, 3)):
        for axis, colour in enumerate(((230, 40, 40), (40, 200, 40), (50, 90, 240))):
            d = np.asarray(R)[:2, axis] * np.array([1.0, -1.0]) * length  # image y points down
            draw.line([tuple(c), tuple(c + d)], fill=colour, width=width)
    return np.asarray(im)
