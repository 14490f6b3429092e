"""train/models.py: the network of a ModelSpec, its category heads, float32 heads under autocast."""
import numpy as np
import pytest
import torch

from bindelta import CATEGORIES
from bindelta.geometry import geodesic_distance
from bindelta.train.losses import DictionaryTensors
from bindelta.train.models import MODELS, PoseNet
from bindelta.train.predict import predict


def test_heads_only_for_the_trained_categories_and_selected_by_category():
    net = PoseNet(MODELS["M_G+"], K=16, backbone="resnet18", categories=["chair", "car"]).eval()
    assert net.categories == ["car", "chair"]  # CATEGORIES order
    f = torch.randn(4, 512)
    cats = torch.tensor([CATEGORIES.index(c) for c in ("car", "chair", "chair", "car")])
    out = net.heads(f, cats)
    assert out["logits"].shape == (4, 16) and out["delta"].shape == (4, 16, 3)
    with torch.no_grad():
        net.bin.last_bias[1] += 10.0  # the chair head's (slot 1) output bias
    changed = ((net.heads(f, cats)["logits"] - out["logits"]).abs().sum(1) > 0).tolist()
    assert changed == [False, True, True, False]
    with pytest.raises(ValueError, match="no head for aeroplane: this network was trained on car, chair"):
        net.heads(f[:1], torch.tensor([0]))


def test_heads_run_in_float32_under_bf16_autocast():
    torch.manual_seed(0)
    spec = MODELS["M_G+"]
    net = PoseNet(spec, K=16, backbone="resnet18", categories=["car", "chair"]).eval()
    images = torch.randint(0, 255, (6, 3, 32, 32), dtype=torch.uint8)
    cats = torch.tensor([5, 6] * 3)
    c = torch.randn(16, 3)
    from bindelta.geometry import so3_exp

    dic = DictionaryTensors(c, so3_exp(c), 10.0)
    with torch.no_grad():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out = net(images, cats)
            f = net.features(images)
        assert all(v.dtype == torch.float32 for v in out.values())
        ref = net.heads(f.float(), cats)  # the same features, heads without autocast
        R, _ = predict(spec, out, dic)
        R_ref, _ = predict(spec, ref, dic)
    err = np.degrees(geodesic_distance(R.double(), R_ref.double()).numpy())
    assert err.max() < 0.01, err


def test_uint8_and_unit_float_images_give_the_same_features():
    net = PoseNet(MODELS["R_G"], backbone="efficientnet_lite0", categories=["car"]).eval()
    images = torch.randint(0, 255, (2, 3, 32, 32), dtype=torch.uint8)
    with torch.no_grad():
        torch.testing.assert_close(net.features(images), net.features(images.float() / 255))
