"""Pose regressor: target encoding, hypotheses compose to T_delta, overfits one batch, round trip."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mt3.perception.models.pointnet2 import PointNet2Config
from mt3.perception.models.pose_regressor import (PoseRegressor, PoseRegressorConfig, compose_delta,
                                                  pose_loss, pose_targets, translation_residual)


pytestmark = pytest.mark.usefixtures("torch_one_thread")


TINY = PointNet2Config(n_points=128, sa_npoints=(32, 8), sa_radii=(0.3, 0.8), sa_nsamples=(8, 8),
                       sa_mlps=((16, 32), (32, 64)), global_dim=64)


def rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def l_shape(rng: np.random.Generator, n: int) -> np.ndarray:
    """An asymmetric L of two bars (so yaw is unambiguous), object frame."""
    a = rng.uniform([-0.06, -0.01, 0], [0.06, 0.01, 0.03], (n // 2, 3))
    b = rng.uniform([0.04, 0.0, 0], [0.06, 0.05, 0.03], (n - n // 2, 3))
    return np.concatenate([a, b])


def pair_batch(rng: np.random.Generator, yaws: list[float]):
    demos, lives, Ts = [], [], []
    for yaw in yaws:
        obj = l_shape(rng, 128)
        demo = obj + [0.5, 0.0, 0.0]
        T = np.eye(4)
        T[:3, :3] = rotz(yaw)
        T[:3, 3] = [0.5, 0.0, 0.0] - rotz(yaw) @ [0.5, 0.0, 0.0] + rng.uniform(-0.1, 0.1, 3) * [1, 1, 0]
        live = demo @ T[:3, :3].T + T[:3, 3]
        demos.append(demo)
        lives.append(live[rng.permutation(128)])
        Ts.append(T)
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    return f(demos), f(lives), torch.as_tensor(np.asarray(Ts))


def test_targets_and_compose_round_trip():
    cfg = PoseRegressorConfig(backbone=TINY, n_yaw_bins=12)
    yaw = torch.tensor([-math.pi, -0.1, 0.0, 1.0, 3.1])
    idx, res = pose_targets(cfg, yaw)
    back = -math.pi + (idx.float() + 0.5 + res) * cfg.bin_width
    assert torch.allclose(back, yaw, atol=1e-5) and res.abs().max() <= 0.5
    rng = np.random.default_rng(0)
    _, _, T = pair_batch(rng, [0.7, -2.0])
    c_demo, c_live = torch.rand(2, 3, dtype=torch.float64), torch.rand(2, 3, dtype=torch.float64)
    r = translation_residual(T, c_demo, c_live)
    yaws = torch.atan2(T[:, 1, 0], T[:, 0, 0]).unsqueeze(1)
    assert torch.allclose(compose_delta(yaws, c_demo, c_live, r)[:, 0], T, atol=1e-9)


def test_tiny_regressor_overfits_one_batch(tmp_path):
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    yaws = [-2.5, -1.2, -0.3, 0.4, 1.3, 2.8]
    demo, live, T = pair_batch(rng, yaws)
    cfg = PoseRegressorConfig(backbone=TINY, n_yaw_bins=12, fusion_widths=(64,))
    model = PoseRegressor(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    r_true = translation_residual(T, demo.double().mean(1), live.double().mean(1))
    for _ in range(100):
        losses = pose_loss(cfg, model(demo, live), torch.tensor(yaws), r_true)
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
    assert losses["loss"].item() < 0.1
    model.eval()
    with torch.no_grad():
        hyp, probs = model.hypotheses(demo, live, k=3)
    assert hyp.shape == (6, 3, 4, 4) and probs.shape == (6, 3)
    yaw_pred = torch.atan2(hyp[:, 0, 1, 0], hyp[:, 0, 0, 0])
    err = torch.remainder(yaw_pred - torch.tensor(yaws, dtype=torch.float64) + math.pi, 2 * math.pi) - math.pi
    assert err.abs().max() < math.radians(8)
    mapped = torch.einsum("bij,bnj->bni", hyp[:, 0, :3, :3], demo.double()) + hyp[:, 0, None, :3, 3]
    assert (mapped.mean(1) - live.double().mean(1)).norm(dim=-1).max() < 0.01
    loaded = PoseRegressor.from_pretrained(model.save(tmp_path / "pose.pt"))
    with torch.no_grad():
        assert torch.equal(loaded.hypotheses(demo, live, k=3)[0], hyp)


def test_learned_estimator_refines_hypotheses_with_gicp():
    """With every yaw bin as a hypothesis, GICP from the nearest bin recovers a known 4-DoF transform."""
    import pytest

    from mt3.errors import RegistrationFailed
    from mt3.perception.learned import LearnedPoseConfig, LearnedPoseEstimator

    rng = np.random.default_rng(3)
    obj = l_shape(rng, 3000).astype(np.float32)
    demo = obj + np.array([0.55, 0.05, -0.1], np.float32)
    T = np.eye(4)
    T[:3, :3] = rotz(2.2)
    T[:3, 3] = [0.6, -0.1, -0.1] - rotz(2.2) @ [0.55, 0.05, -0.1]
    live = (demo @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
    cfg = PoseRegressorConfig(backbone=TINY, n_yaw_bins=12)
    est = LearnedPoseEstimator(PoseRegressor(cfg), LearnedPoseConfig(n_hypotheses=12))
    result = est.estimate(demo, live)
    assert np.abs(result.T_delta - T).max() < 2e-3 and result.fitness > 0.9
    assert est.regress(demo, live).shape == (12, 4, 4)
    blob = rng.normal([0.6, 0, 0], 0.05, (2000, 3)).astype(np.float32)
    with pytest.raises(RegistrationFailed):
        est.estimate(demo, blob)
