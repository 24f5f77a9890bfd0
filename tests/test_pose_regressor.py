"""Pose regressor: yaw equivariance, target encoding (symmetric equivalents included), hypotheses
compose to T_delta, overfits one batch, round trip, training on views."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mt3.geometry import pointcloud, symmetry
from mt3.perception.models.pose_regressor import (PoseRegressor, PoseRegressorConfig, compose_delta,
                                                  pose_loss, pose_targets, symmetric_targets,
                                                  translation_residual)


pytestmark = pytest.mark.usefixtures("torch_one_thread")


TINY = dict(n_yaw_bins=12, radial_bins=4, height_bins=4, n_points=128, widths=(16, 16), kernels=(3, 3),
            feature_dim=8)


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


def test_logits_turn_with_the_live_cloud():
    """Turning the live cloud by one bin about its centroid axis shifts every yaw score by one bin."""
    torch.manual_seed(0)
    model = PoseRegressor(PoseRegressorConfig(**TINY)).eval()
    rng = np.random.default_rng(1)
    demo = torch.as_tensor(l_shape(rng, 128) + [0.5, 0.1, -0.1], dtype=torch.float64)[None]
    live = torch.as_tensor(l_shape(rng, 128) + [0.6, -0.1, -0.1], dtype=torch.float64)[None]
    c = live.mean(1, keepdim=True)
    turned = (live - c) @ torch.as_tensor(rotz(model.config.bin_width)).T + c
    with torch.no_grad():
        model.double()
        a, b = model(demo, live).yaw_logits, model(demo, turned).yaw_logits
    assert torch.allclose(torch.roll(a, 1, dims=1), b, atol=1e-6) and not torch.allclose(a, b, atol=1e-3)


def test_targets_and_compose_round_trip():
    cfg = PoseRegressorConfig(**TINY)
    yaw = torch.tensor([-math.pi, -0.1, 0.0, 1.0, 3.1])
    idx, res = pose_targets(cfg, yaw)
    back = torch.remainder((idx.float() + res) * cfg.bin_width + math.pi, 2 * math.pi) - math.pi
    assert torch.allclose(back, yaw, atol=1e-5) and res.abs().max() <= 0.5 and idx.tolist()[2] == 0
    rng = np.random.default_rng(0)
    _, _, T = pair_batch(rng, [0.7, -2.0])
    c_demo, c_live = torch.rand(2, 3, dtype=torch.float64), torch.rand(2, 3, dtype=torch.float64)
    r = translation_residual(T, c_demo, c_live)
    yaws = torch.atan2(T[:, 1, 0], T[:, 0, 0]).unsqueeze(1)
    assert torch.allclose(compose_delta(yaws, c_demo, c_live, r)[:, 0], T, atol=1e-9)


def test_symmetric_targets_spread_over_equivalent_bins():
    """A 4-fold symmetric object: four target bins of weight 1/4, each composing to a correct T_delta;
    an asymmetric one: one bin with the exact residuals."""
    cfg = PoseRegressorConfig(**TINY)
    T_obj = np.eye(4)
    T_obj[:3, :3], T_obj[:3, 3] = rotz(0.3), [0.6, 0.1, -0.1]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotz(1.0), [0.02, -0.05, 0.0]
    c_demo = torch.tensor([[0.61, 0.12, -0.08]], dtype=torch.float64)
    c_live = c_demo + torch.tensor([[0.01, -0.03, 0.0]], dtype=torch.float64)
    four = torch.as_tensor(symmetry.equivalent_deltas(T, T_obj, symmetry.equivalent_turns(4)))[None]
    tg = symmetric_targets(cfg, four, c_demo, c_live)
    bins = torch.nonzero(tg.weight[0]).flatten()
    assert len(bins) == 4 and torch.allclose(tg.weight[0, bins], torch.full((4,), 0.25))
    centres = (bins.double() + tg.residual[0, bins].double()) * cfg.bin_width
    Ts = compose_delta(centres[None], c_demo, c_live, tg.translation[0, bins].double()[None])[0]
    for Tk in Ts.numpy():  # each target bin's answer puts the object exactly where an equivalent does
        assert min(np.abs(Tk - E).max() for E in four[0].numpy()) < 1e-5
    one = symmetric_targets(cfg, torch.as_tensor(T)[None, None], c_demo, c_live)
    idx, res = pose_targets(cfg, torch.tensor([1.0]))
    assert one.weight[0].nonzero().flatten().tolist() == idx.tolist()
    assert torch.isclose(one.residual[0, idx], res.float()).all()


def test_tiny_regressor_overfits_one_batch(tmp_path):
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    yaws = [-2.5, -1.2, -0.3, 0.4, 1.3, 2.8]
    demo, live, T = pair_batch(rng, yaws)
    cfg = PoseRegressorConfig(**TINY)
    model = PoseRegressor(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    targets = symmetric_targets(cfg, T.unsqueeze(1), demo.double().mean(1), live.double().mean(1))
    for _ in range(300):
        losses = pose_loss(cfg, model(demo, live), targets)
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


def l_shape_pair(rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(demo (3000, 3) float32, live (3000, 3) float32, T_delta (4, 4)): an L-shaped object at
    (0.55, 0.05, -0.1) m, turned 2.2 rad about z and moved to (0.6, -0.1, -0.1) m."""
    demo = (l_shape(rng, 3000) + [0.55, 0.05, -0.1]).astype(np.float32)
    T = np.eye(4)
    T[:3, :3] = rotz(2.2)
    T[:3, 3] = [0.6, -0.1, -0.1] - rotz(2.2) @ [0.55, 0.05, -0.1]
    return demo, (demo @ T[:3, :3].T + T[:3, 3]).astype(np.float32), T


def test_learned_estimator_refines_hypotheses_with_gicp():
    """With every yaw bin as a hypothesis, GICP from the nearest bin recovers a known 4-DoF transform."""
    import pytest

    from mt3.errors import RegistrationFailed
    from mt3.perception.learned import LearnedPoseConfig, LearnedPoseEstimator

    rng = np.random.default_rng(3)
    demo, live, T = l_shape_pair(rng)
    cfg = PoseRegressorConfig(**TINY)
    est = LearnedPoseEstimator(PoseRegressor(cfg), LearnedPoseConfig(n_hypotheses=12))
    result = est.estimate(demo, live)
    assert np.abs(result.T_delta - T).max() < 2e-3 and result.fitness > 0.9
    assert est.regress(demo, live).shape == (12, 4, 4)
    blob = rng.normal([0.6, 0, 0], 0.05, (2000, 3)).astype(np.float32)
    with pytest.raises(RegistrationFailed):
        est.estimate(demo, blob)
    # trust region: GICP may correct a 4 deg-off hypothesis within 10 deg, not within 1 deg
    from mt3.geometry import registration, se3

    init = T.copy()
    init[:3, :3] = rotz(2.2 + math.radians(4))
    init[:3, 3] = T[:3, 3] + T[:3, :3] @ demo.mean(0) - init[:3, :3] @ demo.mean(0)
    src, tgt = (registration.prepare(p) for p in (demo, live))
    fixed = est.refine(init, src, tgt, demo.mean(0).astype(np.float64))
    assert np.degrees(abs(se3.yaw_of(fixed) - 2.2)) < 0.5
    strict = LearnedPoseEstimator(est.model, LearnedPoseConfig(max_yaw_correction_deg=1.0))
    assert np.array_equal(strict.refine(init, src, tgt, demo.mean(0).astype(np.float64)), init)


def test_train_pose_runs_on_views_with_symmetry_orders(tmp_path):
    """train_pose on two objects (an asymmetric L and a 4-fold square) logs the symmetric-target losses
    and validates against symmetric equivalents."""
    import csv
    from types import SimpleNamespace

    from mt3.perception.training import PoseTrainConfig, TrainConfig, train_pose

    rng = np.random.default_rng(2)
    square = rng.uniform([-0.03, -0.03, 0], [0.03, 0.03, 0.03], (128, 3))
    shapes, pts, Ts, idx = [l_shape(rng, 128), square], [], [], []
    for o, shape in enumerate(shapes):
        for _ in range(3):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = rotz(rng.uniform(-math.pi, math.pi)), [*rng.uniform([0.45, -0.2], [0.75, 0.2]), -0.1]
            pts.append(shape @ T[:3, :3].T + T[:3, 3])
            Ts.append(T)
            idx.append(o)
    views = SimpleNamespace(points_world=np.asarray(pts, np.float32), T_world_obj=np.asarray(Ts),
                            object_index=np.asarray(idx), symmetry_orders=[1, 4])
    cfg = PoseTrainConfig(model=PoseRegressorConfig(**TINY),
                          train=TrainConfig(steps=4, batch_size=4, eval_every=2, checkpoint_every=2))
    result = train_pose(cfg, tmp_path / "run", views, {"val": views}, progress=False)
    assert result.steps == 4 and 0 <= result.metrics["val/within_30deg"] <= 1
    names = {r["name"] for r in csv.DictReader(open(tmp_path / "run" / "log.csv"))}
    assert {"yaw_kl", "yaw_ce", "translation", "val/yaw_err_deg_median"} <= names
    assert PoseRegressor.from_pretrained(result.path).metadata["steps"] == 4


def test_learned_estimator_falls_back_to_registration_when_its_proposals_fail():
    """Proposals 90 deg off (as from a regressor that never saw this viewpoint) fail the overlap check;
    the fallback search answers instead, and without it the estimator refuses."""
    import pytest

    from mt3.errors import RegistrationFailed
    from mt3.perception.learned import LearnedPoseConfig, LearnedPoseEstimator

    class OffBy90(LearnedPoseEstimator):
        def regress(self, points_demo_world, points_live_world, k=None):
            c = points_demo_world.mean(0).astype(np.float64)
            init = np.eye(4)
            init[:3, :3] = rotz(2.2 + math.pi / 2)
            init[:3, 3] = points_live_world.mean(0) - init[:3, :3] @ c
            return init[None]

    rng = np.random.default_rng(5)
    demo, live, T = l_shape_pair(rng)
    model = PoseRegressor(PoseRegressorConfig(**TINY))
    result = OffBy90(model).estimate(demo, live)
    assert result.source == "registration" and result.fitness > 0.9
    assert np.abs(result.T_delta[:3, 3] - T[:3, 3]).max() < 5e-3
    with pytest.raises(RegistrationFailed):
        OffBy90(model, LearnedPoseConfig(fallback=False)).estimate(demo, live)


def test_learned_estimator_caps_large_clouds_for_gicp():
    """With gicp_max_points=2048 a large object (an L three times the size: over 2,048 voxels at 5 mm)
    reaches GICP as a 2,048-point subset of each cloud, and its known transform is still recovered; by
    default GICP sees every voxel."""
    from mt3.perception.learned import LearnedPoseConfig, LearnedPoseEstimator

    rng = np.random.default_rng(8)
    demo = (3 * l_shape(rng, 40000) + [0.55, 0.05, -0.1]).astype(np.float32)
    T = np.eye(4)
    T[:3, :3] = rotz(2.2)
    T[:3, 3] = [0.6, -0.1, -0.1] - rotz(2.2) @ [0.55, 0.05, -0.1]
    live = (demo @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
    voxels = [len(pointcloud.voxel_downsample(c, 0.005)) for c in (demo, live)]
    assert min(voxels) > 2048

    class Near(LearnedPoseEstimator):   # the regressor's proposal: the true pose, turned by 3 degrees
        refined: list = []

        def regress(self, points_demo_world, points_live_world, k=None):
            near = T.copy()
            near[:3, :3] = rotz(2.2 + math.radians(3))
            near[:3, 3] = live.mean(0) - near[:3, :3] @ demo.mean(0)
            return near[None]

        def refine(self, init, src_o3d, tgt_o3d, center):
            self.refined.append((len(src_o3d.points), len(tgt_o3d.points)))
            return super().refine(init, src_o3d, tgt_o3d, center)

    model = PoseRegressor(PoseRegressorConfig(**TINY))
    capped, whole = Near(model, LearnedPoseConfig(gicp_max_points=2048)), Near(model)
    capped.refined, whole.refined = [], []
    for est, sizes in ((capped, (2048, 2048)), (whole, tuple(voxels))):
        result = est.estimate(demo, live)
        assert est.refined == [sizes] and result.source == "learned"
        moved = demo @ result.T_delta[:3, :3].T + result.T_delta[:3, 3]
        assert np.linalg.norm(moved - live, axis=1).mean() < 3e-3 and result.fitness > 0.9, sizes


def test_learned_estimator_speed_ups_take_the_first_hypothesis_that_fits_and_cap_the_clouds():
    """With accept_fitness, a first hypothesis that overlaps well is taken without refining the second;
    a poor first one (90 deg off) gets the second refined, which wins. With gicp_max_points, GICP sees at
    most that many points per cloud. By default both hypotheses are refined and GICP sees every voxel."""
    from mt3.perception.learned import LearnedPoseConfig, LearnedPoseEstimator

    rng = np.random.default_rng(6)
    demo, live, T = l_shape_pair(rng)
    wrong = T.copy()
    wrong[:3, :3] = rotz(2.2 + math.pi / 2)
    wrong[:3, 3] = live.mean(0) - wrong[:3, :3] @ demo.mean(0)

    class Scripted(LearnedPoseEstimator):
        order: tuple = ()
        refined: list = []

        def regress(self, points_demo_world, points_live_world, k=None):
            return np.stack(self.order)

        def refine(self, init, src_o3d, tgt_o3d, center):
            self.refined.append((len(src_o3d.points), len(tgt_o3d.points)))
            return super().refine(init, src_o3d, tgt_o3d, center)

    model = PoseRegressor(PoseRegressorConfig(**TINY))
    default = Scripted(model)
    default.order, default.refined = (T, wrong), []
    assert default.estimate(demo, live).fitness > 0.9 and len(default.refined) == 2
    voxels = [len(pointcloud.voxel_downsample(c, 0.005)) for c in (demo, live)]
    assert default.refined == [tuple(voxels)] * 2
    est = Scripted(model, LearnedPoseConfig(gicp_max_points=300, accept_fitness=0.8))
    est.order, est.refined = (T, wrong), []
    first = est.estimate(demo, live)
    assert len(est.refined) == 1 and first.fitness > 0.9 and first.source == "learned"
    assert max(max(n) for n in est.refined) <= 300
    est.order, est.refined = (wrong, T), []
    second = est.estimate(demo, live)
    assert len(est.refined) == 2 and second.source == "learned"
    assert np.abs(second.T_delta[:3, 3] - T[:3, 3]).max() < 5e-3
    import pytest

    from mt3.errors import ConfigError
    with pytest.raises(ConfigError, match="accept_fitness"):
        LearnedPoseConfig(accept_fitness=float("nan"))
    with pytest.raises(ConfigError, match="gicp_max_points"):
        LearnedPoseConfig(gicp_max_points=0)
