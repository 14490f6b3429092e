"""train/backbones.py: the registry, and the bundled EfficientNet-Lite0 is the ImageNet network."""
from pathlib import Path

import numpy as np
import pytest
import torch

from bindelta.train.backbones import BACKBONES, BackboneError, build, describe, get_backbone, lite_state_dict, stages
from cli_runner import run_cli

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"


def reference_lite0():
    """The 2020 efficientnet-lite-pytorch implementation the checkpoint was made for."""
    ref = pytest.importorskip("efficientnet_lite_pytorch", reason="the reference implementation (dev extra)")
    path = get_backbone("efficientnet_lite0").weights_here()
    return ref.EfficientNet.from_pretrained("efficientnet-lite0", weights_path=str(path)).eval()


def bundled_lite0_classifier():
    """timm's tf_efficientnet_lite0 with the bundled weights, classifier kept."""
    import timm

    spec = get_backbone("efficientnet_lite0")
    net = timm.create_model("tf_efficientnet_lite0", pretrained=False).eval()
    state = torch.load(spec.weights_here(), map_location="cpu", weights_only=True)
    net.load_state_dict(lite_state_dict(state, net))
    return net


def test_lite0_weights_are_bundled_and_listed():
    row = {r["name"]: r for r in describe()}["efficientnet_lite0"]
    assert row["features"] == 1280 and row["mean"] == (0.5, 0.5, 0.5) and row["std"] == (0.5, 0.5, 0.5)
    assert "ImageNet, bundled" in row["weights"] and row["here"] and Path(row["here"]).is_file()
    out = run_cli(["train", "--list-backbones"])
    assert out.returncode == 0
    line = [l for l in out.stdout.splitlines() if l.startswith("efficientnet_lite0 ")][0]
    assert "ImageNet, bundled" in line and "here:" in line


def test_lite0_logits_equal_the_reference_implementation():
    ref = reference_lite0()
    net = bundled_lite0_classifier()
    torch.manual_seed(0)
    x = torch.randn(2, 3, 224, 224)
    with torch.no_grad():
        a, b = net(x), ref(x)
    torch.testing.assert_close(a, b, atol=1e-4, rtol=0)
    assert a.abs().max() > 1.0  # real logits, not an untrained network's


def test_lite0_top1_on_a_real_photo_equals_the_reference(reference_dir):
    from PIL import Image

    ref = reference_lite0()
    net = bundled_lite0_classifier()
    for photo in sorted((reference_dir / "backgrounds").glob("*.jpg"))[:3]:
        img = Image.open(photo).convert("RGB").resize((224, 224), Image.BICUBIC)
        x = torch.from_numpy((np.asarray(img, np.float32) / 255 - 0.5) / 0.5).permute(2, 0, 1)[None]
        with torch.no_grad():
            pa, pb = net(x).softmax(1), ref(x).softmax(1)
        assert pa.argmax() == pb.argmax()
        torch.testing.assert_close(pa, pb, atol=1e-5, rtol=0)


def test_build_feature_network_and_normalisation():
    net, source = build("efficientnet_lite0")
    assert source.endswith(".pth") and net.dim == 1280
    clf = bundled_lite0_classifier()
    images = torch.randint(0, 255, (2, 3, 64, 64), dtype=torch.uint8)
    with torch.no_grad():
        f = net.eval()(images)
        expected = clf.forward_head(clf.forward_features((images.float() / 255 - 0.5) / 0.5), pre_logits=True)
    assert f.shape == (2, 1280)
    torch.testing.assert_close(f, expected)
    _, source = build("efficientnet_lite0", pretrained=False)
    assert source == "random"


def test_resnet_weights_from_a_file_never_downloaded(tmp_path, monkeypatch):
    import torchvision

    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "empty-torch-home"))  # no cached weights
    assert get_backbone("resnet18").weights_here() is None
    net, source = build("resnet18")
    assert source == "random"
    ref = torchvision.models.resnet18(weights=None)
    torch.save(ref.state_dict(), tmp_path / "r18.pth")
    net, source = build("resnet18", weights=tmp_path / "r18.pth")
    assert source == str(tmp_path / "r18.pth")
    torch.testing.assert_close(net.net.conv1.weight, ref.conv1.weight)
    torch.save(torchvision.models.resnet34(weights=None).state_dict(), tmp_path / "r34.pth")
    with pytest.raises(BackboneError, match="does not match resnet18"):
        build("resnet18", weights=tmp_path / "r34.pth")
    torch.save({"model": [1, 2]}, tmp_path / "list.pth")
    with pytest.raises(BackboneError, match="not a state_dict"):
        build("resnet18", weights=tmp_path / "list.pth")
    with pytest.raises(BackboneError, match="unknown --backbone 'vgg'"):
        build("vgg")


def test_registry_names():
    assert {"efficientnet_lite0", "resnet18", "resnet50"} <= set(BACKBONES)
    assert get_backbone("resnet50").features == 2048


@pytest.mark.parametrize("name,count", [("efficientnet_lite0", 7), ("resnet18", 4)])
def test_frozen_stages_keep_their_weights_and_batchnorm_statistics(name, count):
    """One SGD step on a frozen network: the stem and its first 2 stages (weights, BatchNorm
    running statistics) are as built, the rest moved; train() leaves their BatchNorm in eval."""
    torch.manual_seed(0)
    features = build(name, pretrained=False)[0].freeze(2)
    assert features.frozen_stages == 2
    before = {k: v.clone() for k, v in features.state_dict().items()}
    features.train()
    frozen = {id(m) for m in features.frozen_modules()}
    norms = [m for m in features.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    frozen_norms = [m for m in norms if any(m is n for f in features.frozen_modules() for n in f.modules())]
    assert frozen_norms and all(not m.training for m in frozen_norms)
    assert any(m.training for m in norms if m not in frozen_norms)
    trainable = [p for p in features.parameters() if p.requires_grad]
    assert 0 < len(trainable) < len(list(features.parameters()))
    opt = torch.optim.SGD(trainable, lr=0.1)
    features(torch.randint(0, 256, (4, 3, 64, 64), dtype=torch.uint8)).pow(2).mean().backward()
    opt.step()
    after = features.state_dict()
    stem_and_two = tuple(f"net.{n}" for n in (["conv_stem", "bn1", "blocks.0.", "blocks.1."] if name.startswith("eff")
                                              else ["conv1", "bn1", "layer1.", "layer2."]))
    kept = [k for k in after if k.startswith(stem_and_two) and "num_batches" not in k]
    moved = [k for k in after if not k.startswith(stem_and_two) and after[k].is_floating_point()]
    assert kept and all(torch.equal(before[k], after[k]) for k in kept)
    assert any(not torch.equal(before[k], after[k]) for k in moved)
    assert len(frozen) == len(features.frozen_modules()) and len(stages(features.net)) == count + 1


def test_freezing_more_stages_than_the_network_has_is_one_line():
    features = build("efficientnet_lite0", pretrained=False)[0]
    with pytest.raises(BackboneError, match=r"--freeze-stages 8: efficientnet_lite0 has 7 stages after its stem; "
                                            r"give 0 to 7"):
        features.freeze(8)
    assert all(p.requires_grad for p in features.parameters())  # nothing half frozen
    assert features.freeze(0).frozen_modules() == []
    features.freeze(3).freeze(1)  # a second freeze replaces the first
    assert features.frozen_stages == 1 and features.net.blocks[0][0].conv_dw.weight.requires_grad is False
    assert features.net.blocks[1][0].conv_pw.weight.requires_grad and features.net.blocks[2].training
