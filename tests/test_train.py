"""The 11 models: heads, losses, training on a tiny rendered set, resume, NaN guard, DDP."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from bindelta import geometry as g
from bindelta.train.heads import GroupedMLP, Packing
from bindelta.train.losses import DictionaryTensors, loss, make_targets, predict
from bindelta.train.models import MODELS, PoseNet
from bindelta.train.trainer import TrainConfig, TrainingError, load_model, read_checkpoint, train

TORCHRUN = str(Path(sys.executable).parent / "torchrun")


def render_three_categories(library, out, n):
    from bindelta.render.job import RenderConfig, run_render_job

    run_render_job(RenderConfig(categories=["car", "bottle", "chair"], n=n, size=32, out=out, library=str(library),
                                shard_size=n), progress_bar=False)
    return out


@pytest.fixture(scope="module")
def tiny_data(library, tmp_path_factory):
    return render_three_categories(library, tmp_path_factory.mktemp("tiny") / "D", 40)


@pytest.fixture(scope="module")
def one_batch_data(library, tmp_path_factory):
    """4 images of each of 3 categories: every batch is the same 12 images (a fitting test)."""
    return render_three_categories(library, tmp_path_factory.mktemp("one") / "D", 4)


def tiny_config(tmp_path, model, data, **kw):
    base = dict(rendered=str(data), backbone="resnet18", size=32, steps_per_epoch=6, epochs=2, lr=1e-3, lr_decay=1.0,
                workers=0, kmeans=8, checkpoint_every=3, categories=["car", "bottle", "chair"])
    base.update(kw)
    return TrainConfig.resolve(model, str(tmp_path / model), "quick", **base)


def test_grouped_heads_equal_one_network_per_category():
    torch.manual_seed(0)
    mlp = GroupedMLP(3, [8, 6, 5, 2]).eval()
    for bn in mlp.norms:  # non-trivial running statistics
        bn.running_mean.uniform_(-1, 1)
        bn.running_var.uniform_(0.5, 2)
    x = torch.randn(10, 8)
    cats = torch.tensor([2, 0, 0, 1, 2, 2, 0, 1, 1, 2])
    p = Packing(cats, 3)
    out = p.unpack(mlp(p.pack(x), p.mask))
    for i in range(10):
        c = cats[i]
        h = x[i]
        for k, bn in enumerate(mlp.norms):
            h = h @ mlp.linears[k].weight[c]
            h = (h - bn.running_mean[c]) / torch.sqrt(bn.running_var[c] + bn.eps) * bn.weight[c] + bn.bias[c]
            h = torch.relu(h)
        h = h @ mlp.linears[-1].weight[c] + mlp.linears[-1].bias[c, 0]
        torch.testing.assert_close(out[i], h)


def test_training_batchnorm_is_per_category():
    torch.manual_seed(0)
    mlp = GroupedMLP(2, [4, 3, 1]).train()
    x = torch.randn(6, 4)
    cats = torch.tensor([0, 0, 0, 1, 1, 1])
    p = Packing(cats, 2)
    mlp(p.pack(x), p.mask)
    lin = x @ mlp.linears[0].weight[0]
    torch.testing.assert_close(mlp.norms[0].running_mean[0], 0.1 * lin[:3].mean(0))


def test_head_selection_by_category():
    spec = MODELS["M_G+"]
    net = PoseNet(spec, K=16, backbone="resnet18").eval()
    f = torch.randn(4, 512)
    cats = torch.tensor([0, 5, 5, 11])
    out = net.heads(f, cats)
    assert out["logits"].shape == (4, 16) and out["delta"].shape == (4, 16, 3)
    with torch.no_grad():
        net.bin.linears[-1].bias[5] += 10.0  # change only the car head
    out2 = net.heads(f, cats)
    changed = (out2["logits"] - out["logits"]).abs().sum(1) > 0
    assert changed.tolist() == [False, True, True, False]


@pytest.mark.parametrize("name", list(MODELS))
def test_losses_and_gradients_finite_at_0_and_pi(name):
    spec = MODELS[name]
    K = 16 if name.endswith("+") else 12
    torch.manual_seed(0)
    net = PoseNet(spec, K=K if spec.head != "regression" else None, backbone="resnet18").train()
    B = 6
    R = torch.from_numpy(np.stack([np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, -1, 1]),
                                   *g.viewpoint_to_rotation(np.array([10.0, 100, 250]), 5.0, 0.0)])).float()
    y = g.so3_log(R)
    centres = torch.cat([y[:3], torch.randn(K - 3, 3) * 0.5])  # key poses at 0 and pi too
    dic = DictionaryTensors(centres, g.so3_exp(centres), 1.0) if spec.head != "regression" else None
    out = net.heads(torch.randn(B, 512), torch.tensor([0, 1, 2, 0, 1, 2]))
    total, parts = loss(spec, out, make_targets(R, y, dic), dic, spec.alpha)
    total.backward()
    assert torch.isfinite(total) and all(np.isfinite(v) for v in parts.values())
    for p in net.parameters():
        if p.grad is not None:
            assert torch.isfinite(p.grad).all()
    Rp, probs = predict(spec, {k: v.detach() for k, v in out.items()}, dic)
    assert Rp.shape == (B, 3, 3)
    torch.testing.assert_close(Rp @ Rp.transpose(1, 2), torch.eye(3).expand(B, 3, 3), atol=1e-5, rtol=0)


@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_trains_with_a_falling_loss(name, one_batch_data, tmp_path):
    """All models of the 3 categories' 12 images (the renders of train models 0-3)."""
    cfg = tiny_config(tmp_path, name, one_batch_data, epochs=3, kmeans=4)
    ckpt = train(cfg, log=lambda m: None)
    rows = [json.loads(line) for line in (tmp_path / name / "metrics.jsonl").read_text().splitlines()]
    steps = [r["loss"] for r in rows if "loss" in r and r["phase"] == "main"]
    assert all(np.isfinite(steps))
    assert np.mean(steps[-3:]) < np.mean(steps[:3]), steps
    state = read_checkpoint(ckpt)  # weights_only=True
    assert state["finished"] and state["config"]["model"] == name
    if MODELS[name].init_from:
        assert any(r["phase"] == "init" and r["model"] == MODELS[name].init_from for r in rows)


def test_checkpoint_loads_and_predicts(tiny_data, tmp_path):
    from bindelta.data.datasets import RenderedImages
    from bindelta.data.rendered import load_rendered

    train(tiny_config(tmp_path, "M_P+", tiny_data, epochs=1), log=lambda m: None)
    net, dic, cfg = load_model(tmp_path / "M_P+")
    items = [RenderedImages(load_rendered(tiny_data, models="test"), 32)[i] for i in range(4)]
    with torch.no_grad():
        out = net(torch.stack([it["image"] for it in items]), torch.stack([it["category"] for it in items]))
    R, probs = predict(MODELS["M_P+"], out, dic)
    assert R.shape == (4, 3, 3) and probs.shape == (4, 8) and cfg["model"] == "M_P+"


def test_resume_equals_an_uninterrupted_run(tiny_data, tmp_path):
    a = tiny_config(tmp_path / "a", "M_G", tiny_data)
    train(a, log=lambda m: None)
    b = tiny_config(tmp_path / "b", "M_G", tiny_data)
    train(b, log=lambda m: None, stop_after_steps=10)  # "killed" in the main phase after a checkpoint at step 9
    with pytest.raises(TrainingError, match="already holds a run; pass --resume"):
        train(b, log=lambda m: None)
    train(b, resume=True, log=lambda m: None)
    sa, sb = read_checkpoint(tmp_path / "a" / "M_G")["model"], read_checkpoint(tmp_path / "b" / "M_G")["model"]
    for k in sa:
        torch.testing.assert_close(sa[k], sb[k], rtol=0, atol=0, msg=k)


def test_nan_loss_stops_and_keeps_the_last_good_checkpoint(tiny_data, tmp_path, monkeypatch):
    import bindelta.train.trainer as trainer

    calls = {"n": 0}
    real_loss = trainer.loss

    def poisoned(*args, **kw):
        total, parts = real_loss(*args, **kw)
        calls["n"] += 1
        return (total * float("nan") if calls["n"] == 5 else total), parts

    monkeypatch.setattr(trainer, "loss", poisoned)
    cfg = tiny_config(tmp_path, "R_G", tiny_data)
    with pytest.raises(TrainingError, match="loss became nan at epoch 0 step 4; stopped, the last good checkpoint"):
        train(cfg, log=lambda m: None)
    state = read_checkpoint(tmp_path / "R_G")
    assert state["step_in_epoch"] == 3 and not state["finished"]
    assert all(torch.isfinite(v).all() for v in state["model"].values() if v.is_floating_point())


def test_two_process_ddp_on_the_cpu(tiny_data, tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([TORCHRUN, "--standalone", "--nproc_per_node=2", "-m", "bindelta.cli", "train", "M_S",
                          "--rendered", str(tiny_data), "--out", str(tmp_path / "ddp"), "--steps-per-epoch", "3",
                          "--epochs", "1", "--workers", "0", "--size", "32", "--kmeans", "8"],
                         capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "2 process(es)" in out.stderr
    state = read_checkpoint(tmp_path / "ddp")
    assert state["finished"]
    rows = [json.loads(l) for l in (tmp_path / "ddp" / "metrics.jsonl").read_text().splitlines() if '"loss"' in l]
    assert len(rows) == 3  # rank 0 alone writes the log


def test_cli_list_and_errors(tmp_path):
    bindelta = str(Path(sys.executable).parent / "bindelta")
    out = subprocess.run([bindelta, "train", "--list"], capture_output=True, text=True)
    assert out.returncode == 0 and len(out.stdout.strip().splitlines()) == 11
    out = subprocess.run([bindelta, "train", "M_X", "--out", str(tmp_path / "r")], capture_output=True, text=True)
    assert out.returncode == 1 and "unknown model 'M_X'" in out.stderr
    out = subprocess.run([bindelta, "train", "R_G", "--out", str(tmp_path / "r")], capture_output=True, text=True)
    assert out.returncode == 1 and "no training data" in out.stderr


def test_trials_use_their_own_seeds(tiny_data, tmp_path):
    from bindelta.train.trainer import train_trials

    cfg = tiny_config(tmp_path, "R_G", tiny_data, epochs=1, steps_per_epoch=2)
    paths = train_trials(cfg, trials=2, log=lambda m: None)
    assert [p.parent.name for p in paths] == ["trial-0", "trial-1"]
    seeds = [read_checkpoint(p)["config"]["seed"] for p in paths]
    assert seeds == [0, 1]
    a, b = (read_checkpoint(p)["model"] for p in paths)
    assert any(not torch.equal(a[k], b[k]) for k in a if a[k].is_floating_point())


def test_backbone_weights_from_a_file_never_downloaded(tmp_path, monkeypatch):
    import torchvision

    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "empty-torch-home"))  # no cached weights

    from bindelta.train.trainer import load_backbone_weights

    ref = torchvision.models.resnet18(weights=None)
    torch.save(ref.state_dict(), tmp_path / "r18.pth")
    net = PoseNet(MODELS["R_G"], backbone="resnet18")
    cfg = TrainConfig.resolve("R_G", str(tmp_path / "run"), "quick", weights=str(tmp_path / "r18.pth"))
    assert load_backbone_weights(net, cfg, log=lambda m: None) == str(tmp_path / "r18.pth")
    torch.testing.assert_close(net.features.conv1.weight, ref.conv1.weight)
    torch.save(torchvision.models.resnet34(weights=None).state_dict(), tmp_path / "r34.pth")
    with pytest.raises(TrainingError, match="does not match resnet18"):
        load_backbone_weights(net, TrainConfig.resolve("R_G", "x", "quick", weights=str(tmp_path / "r34.pth")), print)
    said = []
    assert load_backbone_weights(net, TrainConfig.resolve("R_G", "x", "quick"), said.append) == "random"
    assert "RANDOM weights" in said[0]
