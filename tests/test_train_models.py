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


def test_to_device_keeps_the_heads_as_built_and_the_backbone_channels_last():
    torch.manual_seed(0)
    net = PoseNet(MODELS["M_G+"], K=16, backbone="resnet18", categories=["car", "chair"]).to_device("cpu").train()
    assert tuple(net.delta.first.shape) == (512, 2, 16, 100)
    heads = {n: p for n, p in net.named_parameters() if not n.startswith("features.")}
    assert heads and all(p.is_contiguous() for p in heads.values()), [n for n, p in heads.items()
                                                                      if not p.is_contiguous()]
    convs = [p for n, p in net.features.named_parameters() if p.dim() == 4]
    assert convs and all(p.is_contiguous(memory_format=torch.channels_last) for p in convs)
    images = torch.randint(0, 255, (4, 3, 32, 32), dtype=torch.uint8).contiguous(memory_format=torch.channels_last)
    cats = torch.tensor([5, 6, 6, 5])
    out = net(images, cats)
    sum(v.sum() for v in out.values()).backward()
    # each gradient in its weight's layout, so Adam's moments (created like the weights) match too
    assert all(p.grad.stride() == p.stride() for p in net.parameters())


def test_adam_moments_loaded_in_another_layout_take_their_weights_layout():
    from bindelta.train.trainer import adam, match_layouts

    torch.manual_seed(0)
    w = torch.nn.Parameter(torch.randn(8, 3, 4, 5))
    opt = adam([w], 1e-3)
    w.grad = torch.randn_like(w)
    opt.step()
    saved = opt.state_dict()
    # a checkpoint of a run that kept this weight channels_last, its moments with it
    old = {"state": {0: {k: (v.contiguous(memory_format=torch.channels_last) if v.dim() == 4 else v.clone())
                         for k, v in saved["state"][0].items()}}, "param_groups": saved["param_groups"]}
    g = torch.randn_like(w)
    after = []
    for state in (saved, old):
        v = torch.nn.Parameter(w.detach().clone())
        o = adam([v], 1e-3)
        o.load_state_dict(state)
        match_layouts(o)
        assert all(m.stride() == v.stride() for m in o.state[v].values() if m.dim() == 4)
        v.grad = g.clone()
        o.step()
        after.append((v.detach().clone(), o.state[v]["exp_avg"].clone()))
    assert torch.equal(after[0][0], after[1][0]) and torch.equal(after[0][1], after[1][1])
