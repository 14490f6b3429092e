"""train/trainer.py over whole runs: resume equals an uninterrupted run, the NaN guard, trials,
the learning-rate ramp, adaptive alpha, and a run a researcher watches (validation while
training, best.pt, TensorBoard events, progress lines)."""
import json

import pytest
import torch

from bindelta.train.checkpoint import read_checkpoint
from bindelta.train.trainer import TrainingError, train
from tiny_runs import tiny_config


def test_resume_equals_an_uninterrupted_run(tiny_data, tmp_path):
    a = tiny_config(tmp_path / "a", "M_G", tiny_data, checkpoint_every=3)
    train(a)
    b = tiny_config(tmp_path / "b", "M_G", tiny_data, checkpoint_every=3)
    train(b, stop_after_steps=10)  # "killed" in the main phase after a checkpoint at step 9
    with pytest.raises(TrainingError, match="already holds a run; pass --resume"):
        train(b)
    train(b, resume=True)
    sa, sb = read_checkpoint(tmp_path / "a" / "M_G")["model"], read_checkpoint(tmp_path / "b" / "M_G")["model"]
    for k in sa:
        torch.testing.assert_close(sa[k], sb[k], rtol=0, atol=0, msg=k)


def test_nan_loss_stops_and_keeps_the_last_good_checkpoint(tiny_data, tmp_path, monkeypatch):
    import bindelta.train.trainer as trainer

    calls = {"n": 0}
    real_loss = trainer.loss_over_domains

    def poisoned(*args, **kw):
        total, parts = real_loss(*args, **kw)
        calls["n"] += 1
        return (total * float("nan") if calls["n"] == 5 else total), parts

    monkeypatch.setattr(trainer, "loss_over_domains", poisoned)
    cfg = tiny_config(tmp_path, "R_G", tiny_data, checkpoint_every=3)
    with pytest.raises(TrainingError, match="loss became nan at epoch 0 step 4; stopped, the last good checkpoint"):
        train(cfg)
    state = read_checkpoint(tmp_path / "R_G")
    assert state["step_in_epoch"] == 3 and not state["finished"]
    assert all(torch.isfinite(v).all() for v in state["model"].values() if v.is_floating_point())


def test_trials_use_their_own_seeds(tiny_data, tmp_path):
    from bindelta.train.trainer import train_trials

    cfg = tiny_config(tmp_path, "R_G", tiny_data, epochs=1, steps_per_epoch=2)
    paths = train_trials(cfg, trials=2)
    assert [p.parent.name for p in paths] == ["trial-0", "trial-1"]
    seeds = [read_checkpoint(p)["config"]["seed"] for p in paths]
    assert seeds == [0, 1]
    a, b = (read_checkpoint(p)["model"] for p in paths)
    assert any(not torch.equal(a[k], b[k]) for k in a if a[k].is_floating_point())


def test_lr_ramp_rises_over_the_first_main_steps_and_resumes(tiny_data, tmp_path):
    """--lr-ramp N: lr x (step + 1) / N over the main phase's first N steps, the warm-up at
    lr, later epochs lr x decay^epoch; a run killed inside the ramp resumes to the same weights."""
    kw = dict(lr_ramp=4, lr_decay=0.5)
    a = tiny_config(tmp_path / "a", "M_G", tiny_data, **kw)
    train(a)
    rows = [json.loads(l) for l in (tmp_path / "a" / "M_G" / "metrics.jsonl").read_text().splitlines() if '"loss"' in l]
    lrs = {ph: [r["lr"] for r in rows if r["phase"] == ph] for ph in ("init", "main")}
    assert lrs["init"] == pytest.approx([1e-3] * 6)
    assert lrs["main"] == pytest.approx([2.5e-4, 5e-4, 7.5e-4, 1e-3, 1e-3, 1e-3] + [5e-4] * 6)
    b = tiny_config(tmp_path / "b", "M_G", tiny_data, **kw)
    train(b, stop_after_steps=8)  # killed 2 steps into the ramp; resumes from the warm-up's end
    train(b, resume=True)
    sa, sb = read_checkpoint(tmp_path / "a" / "M_G")["model"], read_checkpoint(tmp_path / "b" / "M_G")["model"]
    for k in sa:
        torch.testing.assert_close(sa[k], sb[k], rtol=0, atol=0, msg=k)


def test_adaptive_alpha_weighs_the_warm_up_too(tiny_data, tmp_path):
    """--alpha adaptive: the M_S warm-up weighs its squared term by 0.5 exp(-2 s), s = 0.5 log
    of the previous step's term (so 0.5 / L_prev), and the main phase by exp(-s) = 1 / L_prev
    with s reset to 0 (the authors' HEAD learnGeodesicBDModel.py)."""
    cfg = tiny_config(tmp_path, "M_G", tiny_data, alpha="adaptive")
    train(cfg)
    rows = [json.loads(l) for l in (tmp_path / "M_G" / "metrics.jsonl").read_text().splitlines() if '"loss"' in l]
    init = [r for r in rows if r["phase"] == "init"]
    main = [r for r in rows if r["phase"] == "main"]
    assert init[0]["alpha"] == pytest.approx(0.5)
    for prev, cur in zip(init, init[1:]):
        assert cur["alpha"] == pytest.approx(0.5 / prev["delta"], rel=1e-6)
    assert main[0]["alpha"] == pytest.approx(1.0)  # s reset at the main phase
    for prev, cur in zip(main, main[1:]):
        assert cur["alpha"] == pytest.approx(1.0 / prev["final_geodesic"], rel=1e-6)


# --------------------------------------------------------------------------- #
# watching a run: validation during training, best.pt, TensorBoard events, curves, progress


def val_lines(run):
    return [json.loads(li) for li in (run / "metrics.jsonl").read_text().splitlines() if '"val"' in li]


def test_validation_writes_metrics_best_pt_and_tensorboard_events(tiny_data, tmp_path, log_lines):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cfg = tiny_config(tmp_path, "M_G+", tiny_data, val_every=4)
    train(cfg)
    lines = log_lines()
    run = tmp_path / "M_G+"
    vals = val_lines(run)
    # after each of the 3 epochs (1 warm-up + 2 main) and at global steps 4, 8, 12, 16 inside them
    assert [v["global_step"] for v in vals] == [3, 5, 7, 11, 15, 17]
    assert all(v["val"] == "rendered" and v["n"] == 36 and 0 <= v["mederr_deg"] <= 180 for v in vals)
    assert set(vals[0]["per_category"]) == {"car", "bottle", "chair"}
    assert sum("validation on rendered (36 objects" in li for li in lines) == len(vals)
    best = min(vals, key=lambda v: v["mederr_deg"])
    state = read_checkpoint(run / "best.pt")
    assert state["val"]["mederr_deg"] == best["mederr_deg"] and state["val"]["global_step"] == best["global_step"]
    assert read_checkpoint(run / "checkpoint.pt")["best_val"]["mederr_deg"] == best["mederr_deg"]
    # TensorBoard's own reader sees every step's loss terms, the validations and the pose grid
    acc = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    tags = acc.Tags()
    assert len(acc.Scalars("loss/total")) == 18 and len(acc.Scalars("lr")) == 18
    assert {"loss/cross_entropy", "img_per_s", "val/acc", "val/mederr_deg/car"} <= set(tags["scalars"])
    got = [(e.step, round(e.value, 4)) for e in acc.Scalars("val/mederr_deg")]
    assert got == [(v["global_step"], round(v["mederr_deg"], 4)) for v in vals]
    assert len(acc.Images(tags["images"][0])) == 3  # one grid an epoch


def test_eval_which_best_and_the_training_figure(tiny_data, tmp_path):
    from bindelta.evaluate.evaluator import EvaluationError, evaluate_run
    from bindelta.evaluate.report import write_report

    train(tiny_config(tmp_path, "M_P+", tiny_data, epochs=2))
    run = tmp_path / "M_P+"
    best = evaluate_run(run, "rendered", tiny_data, which="best")
    last = evaluate_run(run, "rendered", tiny_data)
    assert (run / "eval-rendered-best" / "metrics.json").is_file() and (run / "eval-rendered" / "training.png").is_file()
    assert best["mean"]["mederr_deg"] > 0 and last["mean"]["mederr_deg"] > 0
    path, _ = write_report([run], "rendered", tmp_path / "report.md")
    assert "![training](M_P+/eval-rendered/training.png)" in path.read_text()
    plain = tiny_config(tmp_path / "none", "R_G", tiny_data, epochs=1, val="none")
    train(plain)
    assert not (tmp_path / "none" / "R_G" / "best.pt").exists()
    with pytest.raises(EvaluationError, match="no best.pt .*validate during training"):
        evaluate_run(tmp_path / "none" / "R_G", "rendered", tiny_data, which="best")


def test_a_kill_during_validation_resumes_to_the_same_weights_and_best_pt(tiny_data, tmp_path, monkeypatch):
    import bindelta.train.trainer as trainer

    train(tiny_config(tmp_path / "a", "M_S", tiny_data, checkpoint_every=3))
    real = trainer.predict_all
    calls = {"n": 0}

    def dies_in_the_second_validation(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt  # the process stops here: nothing after it is written
        return real(*args, **kw)

    monkeypatch.setattr(trainer, "predict_all", dies_in_the_second_validation)
    b = tiny_config(tmp_path / "b", "M_S", tiny_data, checkpoint_every=3)
    with pytest.raises(KeyboardInterrupt):
        train(b)
    monkeypatch.setattr(trainer, "predict_all", real)
    train(b, resume=True)
    for name in ("checkpoint.pt", "best.pt"):
        sa, sb = (read_checkpoint(tmp_path / x / "M_S" / name) for x in ("a", "b"))
        for k in sa["model"]:
            torch.testing.assert_close(sa["model"][k], sb["model"][k], rtol=0, atol=0, msg=f"{name} {k}")
    # the validations of the resumed run are those of the uninterrupted one (the repeated one once)
    from bindelta.evaluate.plots import read_training_log

    va = read_training_log(tmp_path / "a" / "M_S")[1]
    vb = read_training_log(tmp_path / "b" / "M_S")[1]
    assert [(v["global_step"], v["mederr_deg"]) for v in va] == [(v["global_step"], v["mederr_deg"]) for v in vb]


def test_validation_does_not_change_what_is_trained(tiny_data, tmp_path):
    train(tiny_config(tmp_path / "on", "M_P", tiny_data, val_every=2))
    train(tiny_config(tmp_path / "off", "M_P", tiny_data, val="none", tensorboard=False))
    sa, sb = (read_checkpoint(tmp_path / x / "M_P")["model"] for x in ("on", "off"))
    for k in sa:
        torch.testing.assert_close(sa[k], sb[k], rtol=0, atol=0, msg=k)
    assert not (tmp_path / "off" / "M_P" / "tb").exists()


def test_progress_lines_say_the_time_left_and_bad_options_are_one_line(tiny_data, tmp_path, log_lines):
    train(tiny_config(tmp_path, "C", tiny_data, epochs=1))
    lines = log_lines()
    steps = [li for li in lines if "step " in li and "img/s" in li]
    assert steps and all("left in the phase" in li and "in the run" in li for li in steps)
    for kw, match in ((dict(val="test"), "--val 'test': use one of"), (dict(val_every=-1), "--val-every"),
                      (dict(val_limit=0), "--val-limit")):
        with pytest.raises(TrainingError, match=match):
            tiny_config(tmp_path, "C", tiny_data, **kw)
    with pytest.raises(TrainingError, match="--val pascal-val needs --pascal3d"):
        train(tiny_config(tmp_path / "p", "C", tiny_data, val="pascal-val"))


def test_weight_average_is_the_mean_of_the_steps_and_resumes(tiny_data, tmp_path, log_lines):
    """--average-from 1: the mean of the weights after every step of main epoch 1 (6 steps),
    BatchNorm measured again; a finished run predicts with it, and a run killed while
    averaging resumes to the same average."""
    import bindelta.train.trainer as trainer
    from bindelta.train.checkpoint import load_model

    seen = []
    real_update = trainer.WeightAverage.update

    def recording(self, net):
        seen.append({k: v.detach().clone() for k, v in net.state_dict().items() if v.is_floating_point()})
        real_update(self, net)

    trainer.WeightAverage.update = recording
    try:
        a = tiny_config(tmp_path / "a", "M_G+", tiny_data, checkpoint_every=2, average_from=1)
        train(a)
    finally:
        trainer.WeightAverage.update = real_update
    state = read_checkpoint(tmp_path / "a" / "M_G+")
    assert state["finished"] and state["average"]["n"] == 6 == len(seen) and state["average"]["bn_batches"] == 50
    avg = state["average"]["model"]
    for k in [k for k in seen[0] if "running" not in k]:  # weights: the plain mean of the six steps'
        torch.testing.assert_close(avg[k], torch.stack([s[k] for s in seen]).mean(0), rtol=1e-5, atol=1e-6, msg=k)
    bn = next(k for k in avg if k.endswith("running_var"))
    assert not torch.equal(avg[bn], torch.stack([s[bn] for s in seen]).mean(0))  # measured again, not averaged
    assert not torch.equal(avg[bn], state["model"][bn])
    net, _, cfg = load_model(tmp_path / "a" / "M_G+")
    for k, v in net.state_dict().items():
        torch.testing.assert_close(v, avg[k], rtol=0, atol=0, msg=k)
    assert "stochastic weight averaging" in cfg["resolved"]["weights"]
    lines = [json.loads(l) for l in (tmp_path / "a" / "M_G+" / "metrics.jsonl").read_text().splitlines()]
    assert any(l.get("val_average") == "rendered" and l["steps_averaged"] == 6 and l["mederr_deg"] >= 0 for l in lines)
    from bindelta.evaluate.plots import read_training_log, training_figure

    assert all("val_average" not in v for v in read_training_log(tmp_path / "a" / "M_G+")[1])
    assert training_figure({"M_G+": tmp_path / "a" / "M_G+"}, tmp_path / "t.png")  # the curves read it
    assert any("the mean of the last 6 steps'" in l for l in log_lines())
    b = tiny_config(tmp_path / "b", "M_G+", tiny_data, checkpoint_every=2, average_from=1)
    train(b, stop_after_steps=16)  # the warm-up's 6, main epoch 0's 6, 4 of epoch 1 (a checkpoint after 2)
    assert read_checkpoint(tmp_path / "b" / "M_G+")["average"]["n"] == 2
    train(b, resume=True)
    sb = read_checkpoint(tmp_path / "b" / "M_G+")["average"]["model"]
    for k in avg:
        torch.testing.assert_close(avg[k], sb[k], rtol=0, atol=0, msg=k)
    with pytest.raises(TrainingError, match="--average-from must be a main-phase epoch from 0 to 1"):
        tiny_config(tmp_path / "c", "M_G+", tiny_data, average_from=2)
