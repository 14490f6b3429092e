"""train/trainer.py: the 11 models train on a tiny rendered set; losses at 0 and pi, phases, presets, DDP.
(Whole runs, resumed, guarded and watched: test_train_runs.py.)"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from bindelta import geometry as g
from bindelta.train.checkpoint import load_model, read_checkpoint
from bindelta.train.losses import DictionaryTensors, loss, make_targets
from bindelta.train.models import MODELS, PoseNet
from bindelta.train.predict import predict
from bindelta.train.trainer import TrainConfig, TrainingError, train
from cli_runner import run_cli
from tiny_runs import tiny_config

TORCHRUN = str(Path(sys.executable).parent / "torchrun")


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
    ckpt = train(cfg)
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

    train(tiny_config(tmp_path, "M_P+", tiny_data, epochs=1))
    net, dic, cfg = load_model(tmp_path / "M_P+")
    items = [RenderedImages(load_rendered(tiny_data, models="test"), 32)[i] for i in range(4)]
    with torch.no_grad():
        out = net(torch.stack([it["image"] for it in items]), torch.stack([it["category"] for it in items]))
    R, probs = predict(MODELS["M_P+"], out, dic)
    assert R.shape == (4, 3, 3) and probs.shape == (4, 8) and cfg["model"] == "M_P+"


def test_four_process_ddp_with_12_images_per_rank_lowers_the_loss(one_batch_data, tmp_path):
    """4 gloo ranks, each with 12 of a batch's 48 images (4 of each category): the heads'
    BatchNorm runs over each rank's 12, and the loss still falls."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([TORCHRUN, "--standalone", "--nproc_per_node=4", "-m", "bindelta.cli", "train", "M_S+",
                          "--rendered", str(one_batch_data), "--out", str(tmp_path / "ddp"), "--steps-per-epoch", "12",
                          "--epochs", "1", "--workers", "0", "--size", "32", "--kmeans", "4", "--backbone", "resnet18",
                          "--no-pretrained", "--rendered-per-category", "16", "--lr", "1e-3"],
                         capture_output=True, text=True, timeout=900, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "4 process(es)" in out.stderr and "batches of 48" in out.stderr
    state = read_checkpoint(tmp_path / "ddp")
    assert state["finished"]
    rows = [json.loads(l) for l in (tmp_path / "ddp" / "metrics.jsonl").read_text().splitlines() if '"loss"' in l]
    assert len(rows) == 12  # rank 0 alone writes the log
    losses = [r["loss"] for r in rows]
    assert np.mean(losses[-3:]) < np.mean(losses[:3]), losses


def test_two_process_ddp_with_a_frozen_warm_up_trains_every_stage_after_it(one_batch_data, tmp_path):
    """torchrun, 2 gloo ranks, M_G+ with --init-freeze-stages 4: DistributedDataParallel is
    made again at the main phase (trainer._enter_phase) and the run finishes there, the stem
    trained, every loss finite. (That both ranks' copies stay equal rests on DDP syncing the
    weights that train when it is made; only rank 0's copy is saved, so it is not compared.)"""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    run = tmp_path / "ddp"
    out = subprocess.run([TORCHRUN, "--standalone", "--nproc_per_node=2", "-m", "bindelta.cli", "train", "M_G+",
                          "--rendered", str(one_batch_data), "--out", str(run), "--steps-per-epoch", "3",
                          "--init-steps", "3", "--epochs", "1", "--workers", "0", "--size", "32", "--kmeans", "4",
                          "--backbone", "resnet18", "--no-pretrained", "--rendered-per-category", "4",
                          "--init-freeze-stages", "4", "--val", "none"],
                         capture_output=True, text=True, timeout=900, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "main phase: nothing: every weight trains" in out.stderr
    state = read_checkpoint(run)
    assert state["finished"]
    torch.manual_seed(0)
    from bindelta.train.backbones import build

    start = build("resnet18", pretrained=False)[0].state_dict()
    assert not torch.equal(start["net.conv1.weight"], state["model"]["features.net.conv1.weight"])
    rows = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines() if '"loss"' in l]
    assert len(rows) == 6 and all(math.isfinite(r["loss"]) for r in rows)


def test_the_m_g_phase_keeps_what_the_warm_up_taught_the_classifier(one_batch_data, tmp_path):
    cfg = tiny_config(tmp_path, "M_G+", one_batch_data, kmeans=4, init_steps=30, steps_per_epoch=15, epochs=2)
    train(cfg)
    rows = [json.loads(line) for line in (tmp_path / "M_G+" / "metrics.jsonl").read_text().splitlines()]
    ce = {ph: [r["cross_entropy"] for r in rows if r.get("phase") == ph and "loss" in r] for ph in ("init", "main")}
    assert len(ce["init"]) == 30 and len(ce["main"]) == 30
    warm = np.mean(ce["init"][-5:])
    assert warm < 0.5 * np.mean(ce["init"][:5])  # the warm-up taught the bin classifier
    assert np.mean(ce["main"][-5:]) <= warm + 0.1, (warm, ce["main"])  # and alpha 10 geodesic did not undo it
    cfg_json = json.loads((tmp_path / "M_G+" / "config.json").read_text())
    assert cfg_json["resolved"]["phases"] == [{"name": "init", "model": "M_S+", "epochs": 1, "steps": 30},
                                              {"name": "main", "model": "M_G+", "epochs": 2, "steps": 15}]


def test_paper_preset_resolves_the_authors_settings(pascal3d_release, library, tmp_path):
    """--preset paper: K, alpha, gamma of the paper / the authors, and the authors' epoch:
    90 jitter variants of every real object count, the largest category sets the length."""
    from bindelta.render.job import RenderConfig, run_render_job

    root, counts = pascal3d_release  # 5 real training cars, with photos
    run_render_job(RenderConfig(categories=["car"], n=20, size=32, out=tmp_path / "D", library=str(library)),
                   progress_bar=False)
    cfg = TrainConfig.resolve("M_P+", str(tmp_path / "run"), "paper", rendered=str(tmp_path / "D"),
                              pascal3d=str(root), backbone="resnet18", pretrained=False, size=32, workers=0,
                              kmeans=4, categories=["car"])
    train(cfg, stop_after_steps=2)
    resolved = json.loads((tmp_path / "run" / "config.json").read_text())["resolved"]
    n_rendered = resolved["samples"]["rendered"]
    assert resolved["samples"]["real"] == counts["train"]["car"] == 5 and resolved["real_variants"] == 90
    # min(ceil(90 x 5 / 4), ceil(n_rendered / 4)): the rendered source is the shorter here
    assert resolved["steps_per_epoch"] == min(-(-90 * 5 // 4), -(-n_rendered // 4)) == -(-n_rendered // 4)
    assert resolved["gamma"] == 10.0 and resolved["alpha"] == 1.0 and resolved["K"] == 4
    assert resolved["batch"] == 8 and "authors' epoch" in resolved["epoch"]
    cfg = TrainConfig.resolve("M_G", str(tmp_path / "mg"), "paper", rendered_only=True)
    assert cfg.kmeans is None and MODELS["M_G"].K == 200 and cfg.lr == 1e-4 and cfg.lr_decay == 0.1


def test_cli_list_and_errors(tmp_path):
    out = run_cli(["train", "--list"])
    assert out.returncode == 0 and len(out.stdout.strip().splitlines()) == 11
    out = run_cli(["train", "M_X", "--out", tmp_path / "r"])
    assert out.returncode == 2 and "unknown model 'M_X'" in out.stderr
    out = run_cli(["train", "R_G", "--out", tmp_path / "r"])
    assert out.returncode == 2 and "no training data" in out.stderr


def test_paper_preset_refuses_renders_only_and_missing_imagenet_weights(pascal3d_release, library, tmp_path,
                                                                       monkeypatch, log_lines):
    """--preset paper: without --pascal3d it stops (unless --rendered-only); without ImageNet
    weights it stops naming the file to give (unless --no-pretrained); with them, the first
    log line names the weights file and its sha256, the reductions and the forward rule."""
    import hashlib

    import torchvision

    from bindelta.render.job import RenderConfig, run_render_job

    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "hub"))  # an empty hub cache: no weights there
    with pytest.raises(TrainingError, match="--preset paper trains on real and rendered images.*--rendered-only"):
        TrainConfig.resolve("M_G", str(tmp_path / "a"), "paper", rendered=str(tmp_path / "D"))
    assert TrainConfig.resolve("M_G", str(tmp_path / "a"), "paper", rendered_only=True).rendered_only
    root, _ = pascal3d_release
    run_render_job(RenderConfig(categories=["car"], n=20, size=32, out=tmp_path / "D", library=str(library)),
                   progress_bar=False)
    kw = dict(rendered=str(tmp_path / "D"), pascal3d=str(root), size=32, workers=0, kmeans=4, categories=["car"])
    cfg = TrainConfig.resolve("M_S", str(tmp_path / "run"), "paper", **kw)  # ResNet-50, no weights here
    with pytest.raises(TrainingError, match=r"--weights FILE .*resnet50-0676ba61\.pth \(IMAGENET1K_V1.*--no-pretrained"):
        train(cfg)
    assert not (tmp_path / "run" / "checkpoint.pt").exists()
    weights = tmp_path / "resnet18-imagenet.pth"  # a torchvision resnet18 state_dict file, as users hold
    torch.save(torchvision.models.resnet18(weights=None).state_dict(), weights)
    cfg = TrainConfig.resolve("M_S", str(tmp_path / "run2"), "paper", backbone="resnet18", weights=str(weights), **kw)
    train(cfg, stop_after_steps=1)
    first = log_lines()[0]
    assert f"weights {weights}" in first and hashlib.sha256(weights.read_bytes()).hexdigest() in first, first
    assert "mean over batch x 3 (nn.MSELoss)" in first and "mean over batch x K (nn.KLDivLoss)" in first
    assert "real and rendered in two forward passes" in first
    resolved = json.loads((tmp_path / "run2" / "config.json").read_text())["resolved"]
    assert resolved["backbone_weights_sha256"] == hashlib.sha256(weights.read_bytes()).hexdigest()
    assert resolved["forward"].startswith("real and rendered in two") and resolved["dictionary_poses"] == "rendered"


def test_resnet_weights_prefer_imagenet1k_v1_in_the_hub_cache(tmp_path, monkeypatch):
    from bindelta.train.weights import cached_weights_file, weights_name

    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    hub = tmp_path / "hub" / "checkpoints"
    hub.mkdir(parents=True)
    assert cached_weights_file("resnet50") is None
    (hub / "resnet50-11ad3fa6.pth").write_bytes(b"v2")
    assert cached_weights_file("resnet50").name == "resnet50-11ad3fa6.pth"
    (hub / "resnet50-0676ba61.pth").write_bytes(b"v1")
    assert cached_weights_file("resnet50").name == "resnet50-0676ba61.pth"  # the paper's: V1 first
    assert weights_name("resnet50", hub / "resnet50-0676ba61.pth") == "IMAGENET1K_V1"


def test_a_mixed_batch_normalises_each_domain_on_its_own():
    """PoseNet.forward(..., domains): every BatchNorm (backbone and heads) sees one domain at
    a time, so each domain's outputs in a mixed batch equal that domain forwarded alone."""
    torch.manual_seed(0)
    net = PoseNet(MODELS["M_S+"], K=4, backbone="resnet18", categories=["car", "chair"]).train()
    images = torch.randint(0, 255, (8, 3, 32, 32), dtype=torch.uint8)
    cats = torch.tensor([5, 6] * 4)
    real = torch.tensor([True, True, False, False, True, False, True, False])
    seen = []
    bn = net.features.net.bn1  # the backbone's first BatchNorm
    bn.register_forward_hook(lambda m, inp, out: seen.append((len(inp[0]), inp[0].mean((0, 2, 3)).detach())))
    mixed = net(images, cats, real)
    assert [n for n, _ in seen] == [4, 4]  # two passes of 4, never one of 8
    for mask in (real, ~real):
        alone = net(images[mask], cats[mask])
        for k in ("logits", "delta"):
            torch.testing.assert_close(mixed[k][mask], alone[k], rtol=1e-5, atol=1e-5)
    # the passes run rendered (False) then real (True); then real alone, rendered alone: the same BN inputs
    torch.testing.assert_close(seen[1][1], seen[2][1])
    torch.testing.assert_close(seen[0][1], seen[3][1])
    pooled = net(images, cats)  # one pass over the 8: other statistics, other outputs
    assert not torch.allclose(pooled["logits"][real], mixed["logits"][real], atol=1e-4)


@pytest.mark.parametrize("name", ["R_E", "R_G"])
def test_regression_outputs_are_pi_tanh(name):
    """R_E / R_G end in pi tanh per component (the authors' axisAngle.py model_3layer): each
    component in (-pi, pi) even for huge features."""
    net = PoseNet(MODELS[name], backbone="resnet18", categories=["car"]).eval()
    f = torch.randn(16, net.features.dim) * 1e4
    with torch.no_grad():
        y = net.heads(f, torch.full((16,), 5))["y"]
        raw = net.pose(f.float(), net.slot[torch.full((16,), 5)])
    assert torch.isfinite(y).all() and bool((y.abs() < math.pi + 1e-6).all())
    assert float(y.abs().max()) > 3.0  # saturates near pi, so the bound is what holds it
    torch.testing.assert_close(y, math.pi * torch.tanh(raw))


def test_every_kth_keeps_each_category_evenly():
    from types import SimpleNamespace

    from bindelta.train.validation import every_kth

    samples = [SimpleNamespace(category="car", i=i) for i in range(10)] + [SimpleNamespace(category="sofa", i=0)]
    picked = every_kth(samples, 4)
    assert [s.i for s in picked if s.category == "car"] == [0, 3, 6, 9] and sum(s.category == "sofa" for s in picked) == 1
    assert np.isclose(len(picked), 5)


def test_a_run_with_frozen_stages_keeps_them_as_built_and_says_so(one_batch_data, tmp_path):
    """--freeze-stages 2 through the trainer: the checkpoint's stem and first two ResNet
    stages are the network the run started from (seed 0), later stages trained."""
    from bindelta.train.backbones import build

    cfg = tiny_config(tmp_path, "M_G+", one_batch_data, kmeans=4, epochs=1, freeze_stages=2)
    train(cfg)
    torch.manual_seed(cfg.seed)  # setup builds the backbone right after seeding
    start = build("resnet18", pretrained=False)[0].state_dict()
    model = read_checkpoint(tmp_path / "M_G+" / "checkpoint.pt")["model"]
    frozen = [k for k in start if k.startswith(("net.conv1", "net.bn1", "net.layer1", "net.layer2"))
              and "num_batches" not in k]
    assert frozen and all(torch.equal(start[k], model[f"features.{k}"]) for k in frozen)
    assert not torch.equal(start["net.layer4.1.conv2.weight"], model["features.net.layer4.1.conv2.weight"])
    resolved = json.loads((tmp_path / "M_G+" / "config.json").read_text())["resolved"]
    assert resolved["frozen"].startswith("the backbone's stem and its first 2 stages")
    out = run_cli(["train", "M_G+", "--rendered", str(one_batch_data), "--out", str(tmp_path / "bad"),
                   "--backbone", "resnet18", "--no-pretrained", "--freeze-stages", "5"])
    assert out.returncode == 2 and "--freeze-stages 5: resnet18 has 4 stages after its stem; give 0 to 4" in out.stderr
    assert not (tmp_path / "bad" / "checkpoint.pt").exists()


def test_a_warm_up_with_frozen_stages_fits_the_heads_then_the_main_phase_trains_them(one_batch_data, tmp_path):
    """--init-freeze-stages 4 (resnet18: every stage): the M_S+ warm-up of M_G+ leaves the
    backbone's stem and stages as built and trains the heads; the main phase, resumed after
    a kill right after the warm-up, trains the stages too; config.json says both."""
    from bindelta.train.backbones import build

    cfg = tiny_config(tmp_path, "M_G+", one_batch_data, kmeans=4, epochs=1, init_steps=4, init_freeze_stages=4)
    train(cfg, stop_after_steps=5)  # killed at the main phase's first step: the warm-up's checkpoint stays
    torch.manual_seed(cfg.seed)  # setup builds the backbone right after seeding
    start = build("resnet18", pretrained=False)[0].state_dict()
    warm = read_checkpoint(tmp_path / "M_G+" / "checkpoint.pt")
    assert (warm["phase"], warm["epoch"], warm["step_in_epoch"]) == (1, 0, 0)
    backbone = [k for k in start if k.startswith("net.") and "num_batches" not in k and not k.startswith("net.fc")]
    assert all(torch.equal(start[k], warm["model"][f"features.{k}"]) for k in backbone)
    one = tiny_config(tmp_path / "one", "M_G+", one_batch_data, kmeans=4, epochs=1, init_steps=4, init_freeze_stages=4,
                      checkpoint_every=1)
    train(one, stop_after_steps=2)  # killed at step 2: the checkpoint of step 1 stays
    first = read_checkpoint(tmp_path / "one" / "M_G+" / "checkpoint.pt")["model"]
    heads = [k for k in first if not k.startswith("features.") and first[k].is_floating_point()]
    assert heads and any(not torch.equal(first[k], warm["model"][k]) for k in heads)  # steps 2-4 trained the heads
    train(cfg, resume=True)
    done = read_checkpoint(tmp_path / "M_G+" / "checkpoint.pt")
    assert done["finished"]
    for k in ("net.conv1.weight", "net.layer1.0.conv1.weight", "net.layer4.1.conv2.weight"):
        assert not torch.equal(warm["model"][f"features.{k}"], done["model"][f"features.{k}"]), k
    resolved = json.loads((tmp_path / "M_G+" / "config.json").read_text())["resolved"]
    assert resolved["frozen_in_warm_up"].startswith("the backbone's stem and its first 4 stages")
    assert resolved["frozen"] == "nothing: every weight trains"
    out = run_cli(["train", "M_G+", "--rendered", str(one_batch_data), "--out", str(tmp_path / "bad"),
                   "--backbone", "resnet18", "--no-pretrained", "--init-freeze-stages", "5"])
    assert out.returncode == 2 and "--init-freeze-stages 5: resnet18 has 4 stages after its stem; give 0 to 4" \
        in out.stderr
    assert not (tmp_path / "bad" / "checkpoint.pt").exists()


def test_import_bindelta_puts_torch_on_huge_pages_unless_the_user_chose():
    """``import bindelta`` sets THP_MEM_ALLOC_ENABLE=1 before any stage makes a tensor
    (bindelta/__init__.py); a value the user set stays."""
    code = "import os, bindelta; print(os.environ['THP_MEM_ALLOC_ENABLE'])"
    env = {k: v for k, v in os.environ.items() if k != "THP_MEM_ALLOC_ENABLE"}
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip() == "1"
    assert subprocess.run([sys.executable, "-c", code], env={**env, "THP_MEM_ALLOC_ENABLE": "0"},
                          capture_output=True, text=True, check=True).stdout.strip() == "0"


def test_huge_pages_train_to_the_same_weights_bit_for_bit(one_batch_data, tmp_path):
    """The same `bindelta train` with torch's CPU tensors on 4 KB pages (THP_MEM_ALLOC_ENABLE=0)
    and on huge pages (1, bindelta's): only where the memory lies changes, not one weight."""
    states = []
    for thp in ("0", "1"):
        out = subprocess.run([sys.executable, "-m", "bindelta.cli", "train", "M_G+", "--rendered", str(one_batch_data),
                              "--out", str(tmp_path / thp), "--init-steps", "3", "--steps-per-epoch", "3", "--epochs", "1",
                              "--workers", "0", "--size", "32", "--kmeans", "4", "--backbone", "resnet18",
                              "--no-pretrained", "--rendered-per-category", "4", "--augment", "--val", "none"],
                             capture_output=True, text=True, timeout=600, env=dict(os.environ, THP_MEM_ALLOC_ENABLE=thp))
        assert out.returncode == 0, out.stderr[-3000:]
        states.append(read_checkpoint(tmp_path / thp)["model"])
    assert states[0].keys() == states[1].keys()
    assert all(torch.equal(states[0][k], states[1][k]) for k in states[0])


def test_after_import_bindelta_a_large_cpu_tensor_lies_on_huge_pages():
    """What the variable is for: a 64 MB CPU tensor made after ``import bindelta`` is backed by
    transparent huge pages (AnonHugePages of /proc/self/smaps), and, where the kernel gives them
    only on request ([madvise], this machine's), is not with the user's 0."""
    mode = Path("/sys/kernel/mm/transparent_hugepage/enabled")
    if not mode.is_file() or "[never]" in mode.read_text():
        pytest.skip("this kernel gives no transparent huge pages (/sys/kernel/mm/transparent_hugepage/enabled)")
    code = ("import bindelta, torch; x = torch.ones(16 * 1024 * 1024); x += 1; "
            "print(sum(int(l.split()[1]) for l in open('/proc/self/smaps') if l.startswith('AnonHugePages:')))")
    env = {k: v for k, v in os.environ.items() if k != "THP_MEM_ALLOC_ENABLE"}

    def huge_kb(extra):
        return int(subprocess.run([sys.executable, "-c", code], env={**env, **extra}, capture_output=True,
                                  text=True, check=True).stdout.split()[-1])

    fallback_before = _vmstat("thp_fault_fallback")
    on, off = huge_kb({}), huge_kb({"THP_MEM_ALLOC_ENABLE": "0"})
    if on == 0 and _vmstat("thp_fault_fallback") > fallback_before:
        pytest.skip("the kernel had no free huge page to give (thp_fault_fallback rose)")
    assert on >= 32 * 1024
    if "[madvise]" in mode.read_text():  # with [always] the kernel gives them to every large mapping
        assert off < on


def _vmstat(key: str) -> int:
    """One counter of /proc/vmstat (0 where the kernel does not keep it)."""
    for line in Path("/proc/vmstat").read_text().splitlines():
        name, _, value = line.partition(" ")
        if name == key:
            return int(value)
    return 0
