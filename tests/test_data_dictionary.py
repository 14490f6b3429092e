"""The K-Means pose dictionary: centres, hard and soft labels, residuals, saving."""
import io

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from bindelta import geometry as g
from bindelta.data.dictionary import PoseDictionary


def clustered_poses(n_per=200, k=5, spread=0.02, seed=0):
    rng = np.random.default_rng(seed)
    centres = Rotation.random(k, random_state=seed).as_rotvec() * 0.7  # away from the pi boundary
    y = np.concatenate([c + rng.normal(0, spread, (n_per, 3)) for c in centres])
    return y, centres


def targets(d: PoseDictionary, y: np.ndarray):
    """The training targets of poses y under dictionary d (train/losses.py, the one implementation)."""
    from bindelta.train.losses import DictionaryTensors, make_targets

    dic = DictionaryTensors(torch.tensor(d.centres), torch.tensor(d.key_rotations), d.gamma)
    return dic, make_targets(torch.tensor(g.so3_exp(y)), torch.tensor(y), dic)


def test_kmeans_recovers_the_key_poses_and_labels():
    y, centres = clustered_poses()
    d = PoseDictionary.fit(y, K=5, seed=0)
    match = ((d.centres[:, None] - centres[None]) ** 2).sum(-1).argmin(0)
    np.testing.assert_allclose(d.centres[match], centres, atol=0.01)
    _, t = targets(d, y)
    labels = t.labels.numpy()
    # the formula, here: l* = argmin_k ||y - z_k||, residual y - z_l*
    np.testing.assert_array_equal(labels, ((y[:, None] - d.centres[None]) ** 2).sum(-1).argmin(1))
    assert len(np.unique(labels)) == 5
    np.testing.assert_allclose(t.residual.numpy() + d.centres[labels], y, atol=1e-12)
    assert np.all(np.linalg.norm(t.residual.numpy(), axis=1) < 0.1)


def test_riemannian_residual_composes_back():
    from bindelta.train.losses import tangent_residual

    y, _ = clustered_poses()
    d = PoseDictionary.fit(y, K=5, seed=0)
    dic, t = targets(d, y)
    r = tangent_residual(dic, t.R, t.labels).numpy()
    np.testing.assert_allclose(d.key_rotations[t.labels.numpy()] @ g.so3_exp(r), g.so3_exp(y), atol=1e-10)


def test_soft_assignment():
    y, _ = clustered_poses()
    d = PoseDictionary.fit(y, K=5, seed=0, gamma=10.0)
    _, t = targets(d, y)
    p = t.soft.numpy()
    d2 = ((y[:, None] - d.centres[None]) ** 2).sum(-1)
    np.testing.assert_allclose(p, np.exp(-10.0 * d2) / np.exp(-10.0 * d2).sum(1, keepdims=True), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(p.sum(1), 1.0)
    assert np.all(p.argmax(1) == t.labels.numpy())
    assert p.max(1).mean() > p.max(1).min()  # sharper near the centres
    far, _ = clustered_poses(n_per=1)
    _, t_far = targets(PoseDictionary(d.centres, gamma=1e4), far[:1] * 100.0)  # huge distances: no NaN
    assert np.all(np.isfinite(t_far.soft.numpy())) and float(t_far.soft.sum()) == pytest.approx(1.0)


def test_full_kmeans_above_20k_poses_deterministic_and_checkpoint_round_trip():
    """48k poses: full K-Means as the authors' learnKmeansDictionary.py (no MiniBatchKMeans
    above 20k poses any more): the same centres as scikit-learn's KMeans with their defaults."""
    from sklearn.cluster import KMeans

    y, _ = clustered_poses(n_per=3000, k=16, spread=0.05)
    a = PoseDictionary.fit(y, K=16, seed=3)
    b = PoseDictionary.fit(y, K=16, seed=3)
    ref = KMeans(n_clusters=16, n_init=10, max_iter=300, random_state=3).fit(y)
    np.testing.assert_allclose(a.centres, ref.cluster_centers_, atol=1e-12)
    np.testing.assert_array_equal(a.centres, b.centres)
    buf = io.BytesIO()
    torch.save({"dictionary": {k: torch.as_tensor(v) if isinstance(v, np.ndarray) else v
                               for k, v in a.state_dict().items()}}, buf)
    buf.seek(0)
    state = torch.load(buf, weights_only=True)["dictionary"]
    c = PoseDictionary.from_state_dict({k: v.numpy() if torch.is_tensor(v) else v for k, v in state.items()})
    np.testing.assert_array_equal(c.centres, a.centres)
    assert c.gamma == a.gamma and c.K == 16
    with pytest.raises(ValueError, match="needs at least 100 poses"):
        PoseDictionary.fit(y[:50], K=100)

