"""train/losses.py: every model's loss and prediction rule against hand-computed values.

A 3-bin dictionary with z_0 = 0, z_1 = (1, 0, 0), z_2 = (0, 1, 0); one sample whose
ground truth y* = (0.1, 0, 0) lies in bin l* = 0, and bin scores whose argmax is bin 2,
so that every term shows which bin it indexes. References use scipy's Rotation.

Reductions are the authors' (nn.MSELoss: mean over the 3 components; nn.KLDivLoss: mean
over the K bins; both then over the batch), so squared norms below are divided by 3 and
the KL divergence by K = 3.
"""
import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from bindelta.train.losses import DictionaryTensors, RegressionWeight, kl_divergence, loss, make_targets
from bindelta.train.models import MODELS
from bindelta.train.predict import predict, top_k_poses

Z = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
Y_TRUE = np.array([0.1, 0.0, 0.0])
LOGITS = torch.tensor([[0.0, 0.0, 2.0]], dtype=torch.float64)  # argmax: bin 2
CE = math.log(2.0 + math.exp(2.0))  # -log softmax(LOGITS)[0]: the cross-entropy with l* = 0
DELTAS = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.3, -0.1, 0.05]])  # per-bin deltas delta_0..2


def rot(v):
    return Rotation.from_rotvec(v).as_matrix()


def angle(R1, R2):
    return Rotation.from_matrix(R1.T @ R2).magnitude()


@pytest.fixture
def dic():
    c = torch.tensor(Z)
    return DictionaryTensors(c, torch.tensor(np.stack([rot(z) for z in Z])), 10.0)


@pytest.fixture
def targets(dic):
    R = torch.tensor(rot(Y_TRUE))[None]
    return make_targets(R, torch.tensor(Y_TRUE)[None], dic)


def out_for(name):
    per_bin = name.endswith("+")
    delta = torch.tensor(DELTAS)[None] if per_bin else torch.tensor(DELTAS[2])[None]
    return {"logits": LOGITS, "delta": delta}


def test_make_targets_equal_the_formulas_in_numpy(dic):
    rng = np.random.default_rng(0)
    y = rng.normal(scale=1.0, size=(50, 3))
    t = make_targets(torch.tensor(rot(y)), torch.tensor(y), dic)
    d2 = ((y[:, None] - Z[None]) ** 2).sum(-1)
    labels = d2.argmin(1)
    soft = np.exp(-10.0 * (d2 - d2.min(1, keepdims=True)))
    np.testing.assert_array_equal(t.labels.numpy(), labels)
    np.testing.assert_allclose(t.soft.numpy(), soft / soft.sum(1, keepdims=True), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(t.residual.numpy(), y - Z[labels], atol=1e-12)


def test_targets_of_the_sample(targets):
    assert targets.labels.tolist() == [0]
    np.testing.assert_allclose(targets.residual.numpy()[0], Y_TRUE - Z[0])
    d2 = ((Y_TRUE - Z) ** 2).sum(1)
    p = np.exp(-10.0 * d2) / np.exp(-10.0 * d2).sum()
    np.testing.assert_allclose(targets.soft.numpy()[0], p, rtol=1e-12)


def test_M_S_residual_target_is_the_ground_truth_bins_and_M_S_plus_uses_the_predicted_bins_delta(dic, targets):
    total, parts = loss(MODELS["M_S"], out_for("M_S"), targets, dic, 1.0)
    shared = DELTAS[2]  # the one shared delta
    assert total.item() == pytest.approx(CE + ((shared - (Y_TRUE - Z[0])) ** 2).sum() / 3, rel=1e-12)
    total, parts = loss(MODELS["M_S+"], out_for("M_S+"), targets, dic, 1.0)
    # delta_l^ = delta_2 (the argmax bin), target y* - z_l* = y* - z_0 (the ground-truth bin)
    assert parts["delta"] == pytest.approx(((DELTAS[2] - (Y_TRUE - Z[0])) ** 2).sum() / 3, rel=1e-12)
    assert parts["cross_entropy"] == pytest.approx(CE, rel=1e-12)


def test_M_G_geodesic_of_the_argmax_key_pose_plus_its_delta(dic, targets):
    for name, alpha in (("M_G", 1.0), ("M_G+", 10.0)):
        total, parts = loss(MODELS[name], out_for(name), targets, dic, alpha)
        expected = angle(rot(Z[2] + DELTAS[2]), rot(Y_TRUE))  # z_2 + delta_2, never z_l* = z_0
        assert parts["final_geodesic"] == pytest.approx(expected, rel=1e-9)
        assert total.item() == pytest.approx(CE + alpha * expected, rel=1e-9)


def test_M_R_tangent_target_is_taken_at_the_predicted_bin(dic, targets):
    tangent = Rotation.from_matrix(rot(Z[2]).T @ rot(Y_TRUE)).as_rotvec()  # log(R~_2^T R*)
    for name in ("M_R", "M_R+"):
        _, parts = loss(MODELS[name], out_for(name), targets, dic, 0.1)
        assert parts["tangent"] == pytest.approx(((DELTAS[2] - tangent) ** 2).sum() / 3, rel=1e-9)
        assert parts["alpha"] == 0.1


def test_M_P_expected_geodesic_and_kl(dic, targets):
    p = torch.softmax(LOGITS, 1).numpy()[0]
    p_true = targets.soft.numpy()[0]
    kl = float((p_true * (np.log(p_true) - np.log(p))).sum()) / 3  # KL(p* || p) / K
    for name, shared in (("M_P", True), ("M_P+", False)):
        deltas = np.repeat(DELTAS[2:3], 3, 0) if shared else DELTAS
        expected = sum(p[k] * angle(rot(Z[k] + deltas[k]), rot(Y_TRUE)) for k in range(3))
        total, parts = loss(MODELS[name], out_for(name), targets, dic, 1.0)
        assert parts["expected_geodesic"] == pytest.approx(expected, rel=1e-9)
        assert parts["kl"] == pytest.approx(kl, rel=1e-9)
        assert total.item() == pytest.approx(kl + expected, rel=1e-9)


def test_kl_direction_is_target_to_prediction():
    p_true = torch.tensor([[0.7, 0.2, 0.1]], dtype=torch.float64)
    logits = torch.tensor([[0.0, 1.0, 0.5]], dtype=torch.float64)
    p = torch.softmax(logits, 1)
    forward = (p_true * (p_true.log() - p.log())).sum()
    backward = (p * (p.log() - p_true.log())).sum()
    assert kl_divergence(p_true, logits).item() == pytest.approx(forward.item() / 3, rel=1e-12)
    assert abs(forward - backward) > 0.01  # the two directions differ here


def test_regression_baselines_and_C(dic, targets):
    y = torch.tensor([[0.0, 0.0, 0.3]], dtype=torch.float64)
    total, _ = loss(MODELS["R_E"], {"y": y}, targets, dic, 1.0)
    assert total.item() == pytest.approx(((y.numpy()[0] - Y_TRUE) ** 2).sum() / 3, rel=1e-12)
    total, _ = loss(MODELS["R_G"], {"y": y}, targets, dic, 1.0)
    assert total.item() == pytest.approx(angle(rot(y.numpy()[0]), rot(Y_TRUE)), rel=1e-9)
    total, _ = loss(MODELS["C"], {"logits": LOGITS}, targets, dic, 1.0)
    assert total.item() == pytest.approx(CE, rel=1e-12)


@pytest.mark.parametrize("name", list(MODELS))
def test_predict_rule(name, dic):
    spec = MODELS[name]
    if spec.head == "regression":
        y = torch.tensor([[0.0, 0.2, 0.3]], dtype=torch.float64)
        R, probs = predict(spec, {"y": y}, None)
        np.testing.assert_allclose(R.numpy()[0], rot(y.numpy()[0]), atol=1e-12)
        assert probs is None
        return
    out = out_for(name) if spec.head == "bindelta" else {"logits": LOGITS}
    R, probs = predict(spec, out, dic)
    d2 = DELTAS[2]  # the argmax bin's delta (the shared delta is DELTAS[2] too)
    expected = {"key": rot(Z[2]), "add": rot(Z[2] + d2), "exp": rot(Z[2]) @ rot(d2)}[spec.combine]
    np.testing.assert_allclose(R.numpy()[0], expected, atol=1e-12)
    np.testing.assert_allclose(probs.sum(1).numpy(), [1.0])
    bins, p, Rk = top_k_poses(spec, out, dic, k=2)
    assert bins.tolist() == [[2, 0]]  # scores 2 > 0 = 0: bin 2, then the first of the ties
    np.testing.assert_allclose(Rk.numpy()[0, 0], expected, atol=1e-12)


def test_the_papers_K_and_alpha_per_model():
    table = {name: (m.K, m.alpha if m.head == "bindelta" else None) for name, m in MODELS.items()}
    assert table == {"R_E": (0, None), "R_G": (0, None), "C": (100, None), "M_S": (100, 1.0), "M_G": (200, 1.0),
                     "M_R": (100, 0.1), "M_P": (100, 1.0), "M_S+": (16, 1.0), "M_G+": (16, 10.0), "M_R+": (16, 0.1),
                     "M_P+": (16, 1.0)}
    assert {n for n, m in MODELS.items() if m.init_from} == {"M_G", "M_G+"}
    assert MODELS["M_G"].init_from == "M_S" and MODELS["M_G+"].init_from == "M_S+"


def test_adaptive_weight_is_one_over_the_previous_loss():
    w = RegressionWeight("adaptive", "final_geodesic")
    assert w.value == 1.0  # s = 0 at the first step
    w.observe(0.25)
    assert w.value == pytest.approx(4.0) and w.s == pytest.approx(math.log(0.25))
    sq = RegressionWeight("adaptive", "delta")
    assert sq.value == 0.5
    sq.observe(0.04)
    assert sq.value == pytest.approx(0.5 / 0.04)
    fixed = RegressionWeight(10.0, "final_geodesic")
    fixed.observe(0.25)
    assert fixed.value == 10.0


def test_reductions_are_the_authors_hand_computed():
    """The squared and KL terms of two samples, by hand, equal the authors' torch modules
    (binDeltaLosses.py: nn.MSELoss(), nn.KLDivLoss() with their default element means)."""
    import warnings

    from bindelta.train.losses import euclidean

    a = torch.tensor([[0.0, 0.0, 0.3], [0.2, 0.0, 0.0]], dtype=torch.float64)
    b = torch.tensor([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    # (0.01 + 0.09 + 0.04) / (2 x 3): the mean over 6 elements, not over 2 samples (0.07)
    assert euclidean(a, b).item() == pytest.approx(0.14 / 6, rel=1e-12)
    assert euclidean(a, b).item() == pytest.approx(torch.nn.MSELoss()(a, b).item(), rel=1e-12)
    p_true = torch.tensor([[0.5, 0.5, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    logits = torch.zeros(2, 4, dtype=torch.float64)  # p = 1/4 everywhere
    # sample 0: 2 x 0.5 log(0.5 / 0.25) = log 2; sample 1: log 4 = 2 log 2; mean over 2 x 4 elements
    assert kl_divergence(p_true, logits).item() == pytest.approx(3 * math.log(2) / 8, rel=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torch warns that "mean" divides by the support size too
        authors = torch.nn.KLDivLoss()(torch.log_softmax(logits, 1), p_true).item()
    assert kl_divergence(p_true, logits).item() == pytest.approx(authors, rel=1e-12)


def test_mixed_batch_loss_is_the_sum_of_the_two_domain_means(dic):
    """loss_over_domains: real and rendered samples each averaged on their own, then added
    (the authors' loss_real + loss_render), not one mean over the mixed batch."""
    from bindelta.train.losses import loss_over_domains

    y_true = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]])
    t = make_targets(torch.tensor(rot(y_true)), torch.tensor(y_true), dic)
    y = torch.zeros(3, 3, dtype=torch.float64)
    domains = torch.tensor([True, False, False])
    total, parts = loss_over_domains(MODELS["R_E"], {"y": y}, t, dic, 1.0, domains)
    # real: 0.01 / 3; rendered: (0.04 + 0.09) / (2 x 3)
    assert total.item() == pytest.approx(0.01 / 3 + 0.13 / 6, rel=1e-12)
    single, _ = loss_over_domains(MODELS["R_E"], {"y": y}, t, dic, 1.0, torch.tensor([False] * 3))
    assert single.item() == pytest.approx(0.14 / 9, rel=1e-12)  # one domain: one mean


def test_fusion_takes_the_pose_both_passes_hold():
    """fuse_hypotheses: of each pass's top poses, the one with most of the passes' pooled mass
    near it; a pass split between two ends is settled by the other pass."""
    from bindelta.train.predict import fuse_hypotheses

    front, back, side = (torch.tensor(rot(v))[None] for v in ([0, 0, 0.05], [0, 0, math.pi - 0.05], [0, 0, 1.5]))
    poses = torch.cat([front, back, side])[None]  # (1, 3, 3, 3)
    split = torch.tensor([[0.45, 0.55, 0.0]], dtype=torch.float64)  # alone: the back
    sure = torch.tensor([[0.9, 0.05, 0.05]], dtype=torch.float64)
    fused = fuse_hypotheses([(split, poses), (sure, poses)])
    np.testing.assert_allclose(fused.numpy()[0], front.numpy()[0], atol=1e-12)
    # two passes that agree give their pose back; a pass alone gives its argmax
    np.testing.assert_allclose(fuse_hypotheses([(split, poses), (split, poses)]).numpy()[0], back.numpy()[0], atol=1e-12)
    np.testing.assert_allclose(fuse_hypotheses([(split, poses)]).numpy()[0], back.numpy()[0], atol=1e-12)
    # a near neighbour pools with a pose: 0.3 at the front and 0.3 at 10 degrees from it beat 0.4 at the back
    near = torch.cat([front, torch.tensor(rot([0, 0, 0.05 + math.radians(10)]))[None], back])[None]
    p = torch.tensor([[0.3, 0.3, 0.4]], dtype=torch.float64)
    assert angle(fuse_hypotheses([(p, near)]).numpy()[0], front.numpy()[0]) < math.radians(11)


def test_mirror_pooling_maps_the_mirror_pass_back(dic):
    """predict_mirrored: the mirror pass's poses are taken back by S R S before pooling, and
    rows marked not to use the mirror keep the image's own prediction."""
    from bindelta.geometry import flip_rotation, so3_log
    from bindelta.train.predict import hypotheses, predict_mirrored

    spec = MODELS["M_G+"]  # its rule: exp(the bin's centre z_k + its delta)
    out = {"logits": torch.tensor([[0.0, 2.0, 1.9]] * 2, dtype=torch.float64),  # argmax bin 1, bin 2 close
           "delta": torch.tensor(DELTAS)[None].repeat(2, 1, 1)}
    p, R = hypotheses(spec, out, dic)
    assert p.shape == (2, 3) and R.shape == (2, 3, 3, 3)
    np.testing.assert_allclose(R[0, 1].numpy(), predict(spec, out, dic)[0][0].numpy(), atol=1e-12)
    # the mirror pass, sure of bin 2, whose bin-2 pose is the mirror image S R_2 S of the image's bin-2 pose
    R2 = R[0, 2].numpy()
    d2 = so3_log(flip_rotation(R2)) - Z[2]
    delta_m = torch.zeros(2, 3, 3, dtype=torch.float64)
    delta_m[:, 2] = torch.tensor(d2)
    mirror_out = {"logits": torch.tensor([[0.0, 0.0, 9.0]] * 2, dtype=torch.float64), "delta": delta_m}
    R_fused = predict_mirrored(spec, out, mirror_out, dic, torch.tensor([True, False]))
    np.testing.assert_allclose(R_fused.numpy()[0], R2, atol=1e-9)  # pooled: bin 2, which both passes hold
    np.testing.assert_allclose(R_fused.numpy()[1], R[1, 1].numpy(), atol=1e-12)  # not pooled: the argmax
    # unmapped, the mirror pass's bin 2 would be S R_2 S, far from both of the image's answers
    assert angle(flip_rotation(R2), R2) > 0.5


def test_ensemble_pools_every_members_passes(dic):
    """predict_mirrored with ``members`` (eval --ensemble): another network's answers are pooled
    with the image's and the mirror's, and rows that do not use the mirror pool the networks'
    image passes (not the first network's argmax alone)."""
    from bindelta.train.predict import hypotheses, predict_mirrored

    spec = MODELS["M_G+"]
    out = {"logits": torch.tensor([[0.0, 2.0, 1.9]] * 2, dtype=torch.float64),  # argmax bin 1, bin 2 close
           "delta": torch.tensor(DELTAS)[None].repeat(2, 1, 1)}
    R = hypotheses(spec, out, dic)[1]
    sure = {"logits": torch.tensor([[0.0, 0.0, 9.0]] * 2, dtype=torch.float64),  # a member sure of bin 2
            "delta": torch.tensor(DELTAS)[None].repeat(2, 1, 1)}
    use = torch.tensor([True, False])
    alone = predict_mirrored(spec, out, None, dic, use)  # no mirror, no member: the argmax
    np.testing.assert_allclose(alone.numpy(), R[:, 1].numpy(), atol=1e-12)
    pooled = predict_mirrored(spec, out, None, dic, use, members=((sure, None, dic),))
    np.testing.assert_allclose(pooled.numpy(), R[:, 2].numpy(), atol=1e-12)  # both rows: bin 2, held by both
    # with mirror passes that both read bin 1's mirror image (taken back: bin 1): row 0 pools four passes,
    # three of them at bin 1; row 1 (no mirror) still pools the two image passes
    from bindelta.geometry import flip_rotation, so3_log

    d1 = so3_log(flip_rotation(R[0, 1].numpy())) - Z[0]
    delta_m = torch.zeros(2, 3, 3, dtype=torch.float64)
    delta_m[:, 0] = torch.tensor(d1)
    mirror_out = {"logits": torch.tensor([[9.0, 0.0, 0.0]] * 2, dtype=torch.float64), "delta": delta_m}
    both = predict_mirrored(spec, out, mirror_out, dic, use, members=((sure, mirror_out, dic),))
    np.testing.assert_allclose(both.numpy()[0], R[0, 1].numpy(), atol=1e-9)
    np.testing.assert_allclose(both.numpy()[1], R[1, 2].numpy(), atol=1e-12)
