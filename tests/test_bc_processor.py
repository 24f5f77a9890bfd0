"""BC data processing: 1 cm subsampling, action-chunk / history labels (hand-computed), MT-ACT+
boundary, and augmentation that relabels consistently."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError, InvalidDemo
from mt3.geometry import se3, so3
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.dataset import BCDataset, DemoSource
from mt3.policies.bc.processor import (
    chunk_indices,
    drop_clusters,
    history_indices,
    perturb_pose,
    pose_to_vec,
    relative_vecs,
    subsample_indices,
    vec_to_pose,
)

TEXT = "pick up the mug"


def _line(n: int, step_m: float) -> np.ndarray:
    return np.stack([se3.make(np.eye(3), np.array([i * step_m, 0.0, 0.0])) for i in range(n)])


def _cloud(n: int = 300, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform([-0.05, -0.05, 0.0], [0.05, 0.05, 0.08], size=(n, 3)).astype(np.float32)


def _dataset(T: np.ndarray, g: np.ndarray, **cfg) -> BCDataset:
    config = BCConfig(**{"chunk": 3, "history": 2, **cfg})
    return BCDataset([DemoSource(T, g, _cloud(), TEXT)], config, np.ones((1, 384), np.float32), [TEXT],
                     np.random.default_rng(0))


def test_pose_vector_round_trip():
    rng = np.random.default_rng(1)
    v = np.concatenate([rng.normal(size=(20, 3)) * 0.1, rng.normal(size=(20, 3))], axis=1)
    v[:, 3:] *= (np.pi - 0.1) / np.maximum(np.linalg.norm(v[:, 3:], axis=1, keepdims=True), np.pi)
    np.testing.assert_allclose(pose_to_vec(vec_to_pose(v)), v, atol=1e-9)


def test_subsample_keeps_1cm_spacing_and_gripper_events():
    T = _line(26, 0.002)  # 2 mm per sample, 5 cm in all
    g = np.r_[np.zeros(12), np.ones(14)]  # closes at sample 12
    keep = subsample_indices(T, g, spacing_m=0.01)
    # every 1 cm from the last kept; 11 and 12 straddle the gripper event; the last is always kept
    assert keep.tolist() == [0, 5, 10, 11, 12, 17, 22, 25]
    no_event = subsample_indices(T, np.zeros(26), spacing_m=0.01)
    assert no_event.tolist() == [0, 5, 10, 15, 20, 25]
    steps = np.linalg.norm(np.diff(T[no_event, :3, 3], axis=0), axis=1)
    np.testing.assert_allclose(steps, 0.01, atol=1e-12)


def test_subsample_keeps_rotation_only_motion():
    R = so3.rot_z(np.linspace(0, 1.0, 21))  # 0.05 rad per sample, no translation
    T = se3.make(R, np.zeros((21, 3)))
    keep = subsample_indices(T, np.zeros(21), spacing_m=0.01, rot_spacing_rad=0.1)
    assert keep.tolist() == list(range(0, 21, 2))


def test_subsample_rejects_bad_shapes():
    with pytest.raises(InvalidDemo, match="T_world_ee"):
        subsample_indices(np.eye(4), np.zeros(1))
    with pytest.raises(InvalidDemo, match="gripper"):
        subsample_indices(_line(5, 0.01), np.zeros(4))


def test_chunk_and_history_indices():
    fut, term = chunk_indices(5, 3, 3)
    assert fut.tolist() == [4, 4, 4] and term.tolist() == [0, 1, 1]
    fut, term = chunk_indices(5, 0, 3)
    assert fut.tolist() == [1, 2, 3] and term.tolist() == [0, 0, 0]
    assert history_indices(3, 4).tolist() == [2, 1, 0, 0]
    assert history_indices(7, 3, start=5).tolist() == [6, 5, 5]


def test_labels_match_hand_computed_example():
    # waypoints: origin; +1 cm in x; +2 cm in x and turned 90 deg about z. Gripper closes at the last.
    T = np.stack([np.eye(4), se3.make(np.eye(3), [0.01, 0, 0]), se3.make(so3.rot_z(np.pi / 2), [0.02, 0, 0])])
    g = np.array([0.0, 0.0, 1.0])
    ds = _dataset(T, g, phase="interaction")
    assert len(ds) == 3
    b = ds.batch(np.arange(3), np.random.default_rng(0), augment=False)
    # step 0: chunk = waypoints 1, 2, 2 (padded, terminal); history = the start repeated (identity)
    np.testing.assert_allclose(b["actions"][0], [[0.01, 0, 0, 0, 0, 0], [0.02, 0, 0, 0, 0, np.pi / 2],
                                                 [0.02, 0, 0, 0, 0, np.pi / 2]], atol=1e-6)
    assert b["terminal"][0].tolist() == [0, 0, 1] and b["gripper"][0].tolist() == [0, 1, 1]
    np.testing.assert_allclose(b["history"][0], 0.0, atol=1e-7)
    # step 2 (the last): chunk = itself (identity, all terminal); history = waypoints 1, 0 seen from
    # the turned pose: inv(T2) @ T1 = (Rz(-90), Rz(-90) (-0.01, 0, 0)) = (Rz(-90), (0, 0.01, 0))
    np.testing.assert_allclose(b["actions"][2], 0.0, atol=1e-7)
    assert b["terminal"][2].tolist() == [1, 1, 1]
    np.testing.assert_allclose(b["history"][2], [[0, 0.01, 0, 0, 0, -np.pi / 2], [0, 0.02, 0, 0, 0, -np.pi / 2]], atol=1e-6)
    # the cloud is the demo's first-frame cloud expressed in each EE frame
    np.testing.assert_allclose(se3.apply(T[2], b["points"][2]).mean(0), _cloud().mean(0), atol=5e-3)


def test_mtact_boundary_joins_alignment_and_interaction():
    T_int = np.stack([se3.make(np.eye(3), [0.0, 0.0, 0.1 - 0.01 * i]) for i in range(4)])  # 4 waypoints down
    ds = _dataset(T_int, np.zeros(4), phase="full", trajectories_per_demo=1, start_lo=(-0.1, -0.1, 0.2),
                  start_hi=(0.1, 0.1, 0.3), start_yaw_range_deg=0.0, start_tilt_deg=0.0)
    # the first trajectory in the pose table: alignment waypoints (goal excluded) then the interaction
    n_align = int(np.argmax(np.all(np.isclose(ds.poses, T_int[0], atol=1e-12), axis=(1, 2))))
    assert n_align >= 10  # starts >= 10 cm above the goal, 1 cm apart
    traj = ds.poses[: n_align + 4]
    np.testing.assert_allclose(traj[n_align:], T_int)
    rows = {int(c): r for r, c in enumerate(ds.cur) if c < n_align + 4}
    acts, hist = ds.raw_labels(np.array([rows[n_align - 1], rows[n_align]]))
    # one step before the goal, the chunk crosses the boundary: goal, then interaction waypoints 1 and 2
    np.testing.assert_allclose(acts[0], relative_vecs(traj[n_align - 1], T_int[:3]), atol=1e-9)
    # at the goal (first interaction waypoint), the history reaches back into the alignment trajectory
    np.testing.assert_allclose(hist[1], relative_vecs(T_int[0], traj[[n_align - 1, n_align - 2]]), atol=1e-9)
    assert np.linalg.norm(hist[1][0, :3]) == pytest.approx(np.linalg.norm(traj[n_align - 1, :3, 3] - T_int[0, :3, 3]))
    # only the interaction part ends the episode
    assert ds.term[rows[n_align]].tolist() == [0, 0, 0]
    assert ds.term[rows[n_align + 3]].tolist() == [1, 1, 1]
    # the interaction rows (and only they) get the EE perturbation augmentation
    assert ds.demonstrated[rows[n_align]] and not ds.demonstrated[rows[n_align - 1]]


def test_synthetic_rows_get_their_own_history_noise():
    """The synthetic alignment rows' history (a straight line, which alone gives the next step) is noised
    with synthetic_history_noise_*; the demonstrated rows' with history_noise_* (here none)."""
    T_int = np.stack([se3.make(np.eye(3), [0.0, 0.0, 0.1 - 0.01 * i]) for i in range(4)])
    ds = _dataset(T_int, np.zeros(4), phase="full", trajectories_per_demo=1, start_lo=(-0.1, -0.1, 0.2),
                  start_hi=(0.1, 0.1, 0.3), start_yaw_range_deg=0.0, start_tilt_deg=0.0, perturb_trans_m=0.0,
                  perturb_rot_deg=0.0, history_noise_m=0.0, history_noise_rad=0.0, synthetic_history_noise_m=0.004,
                  synthetic_history_noise_rad=0.04)
    synthetic, demonstrated = np.flatnonzero(~ds.demonstrated), np.flatnonzero(ds.demonstrated)
    for rows, noise in ((synthetic, (0.004, 0.04)), (demonstrated, (0.0, 0.0))):
        _, raw = ds.raw_labels(rows)
        diff = ds.batch(rows, np.random.default_rng(0))["history"] - raw
        assert diff[..., :3].std() == pytest.approx(noise[0], rel=0.2, abs=1e-6)
        assert diff[..., 3:].std() == pytest.approx(noise[1], rel=0.2, abs=1e-6)


def test_perturbation_relabels_consistently():
    T = _line(6, 0.01)
    ds = _dataset(T, np.zeros(6), phase="interaction", drop_prob=0.0, point_noise_m=0.0, history_noise_m=0.0,
                  history_noise_rad=0.0, n_points=300)
    clean = ds.batch(np.array([2]), np.random.default_rng(0), augment=False)
    aug = ds.batch(np.array([2]), np.random.default_rng(3), augment=True)
    assert not np.allclose(aug["actions"], clean["actions"], atol=1e-4)  # the current pose moved
    # The world is unchanged: the cloud seen from the predicted future pose is the same either way.
    for b in (clean, aug):
        T_cur_fut = vec_to_pose(b["actions"][0, 0].astype(np.float64))
        seen = se3.apply(se3.inverse(T_cur_fut), b["points"][0].astype(np.float64)).mean(0)
        np.testing.assert_allclose(seen, se3.apply(se3.inverse(T[3]), _cloud().astype(np.float64)).mean(0), atol=1e-5)
    # perturbation bounded by 0.9 cm and 5 deg: recover the perturbed pose from the first action
    T_pert = T[3] @ se3.inverse(vec_to_pose(aug["actions"][0, 0].astype(np.float64)))
    assert se3.translation_distance(T_pert, T[2]) <= 0.009 + 1e-6
    assert se3.rotation_distance(T_pert, T[2]) <= np.deg2rad(5.0) + 1e-6


def test_perturb_pose_within_ranges():
    rng = np.random.default_rng(0)
    T = se3.make(so3.rot_z(0.3), [0.4, 0.1, 0.2])
    for _ in range(50):
        P = perturb_pose(T, (0.001, 0.01), (np.deg2rad(0.5), np.deg2rad(5)), rng)
        assert 0.001 - 1e-9 <= se3.translation_distance(T, P) <= 0.01 + 1e-9
        assert np.deg2rad(0.5) - 1e-9 <= se3.rotation_distance(T, P) <= np.deg2rad(5) + 1e-9


def test_drop_clusters_removes_whole_regions():
    pts = _cloud(2000)
    rng = np.random.default_rng(0)
    kept = drop_clusters(pts, 10, 4, rng)
    assert 0.2 * len(pts) < len(kept) < 0.9 * len(pts)
    assert np.all(np.isin(kept.view([("", kept.dtype)] * 3), pts.view([("", pts.dtype)] * 3)))
    assert drop_clusters(pts, 10, 0, rng) is pts


def test_config_validation():
    with pytest.raises(ConfigError, match="phase"):
        BCConfig(phase="both")
    with pytest.raises(ConfigError, match="n_drop_clusters"):
        BCConfig(n_clusters=4, n_drop_clusters=4)
    with pytest.raises(ConfigError, match="cuboid"):
        BCConfig(start_lo=(0, 0, 1), start_hi=(1, 1, 0.5))
    cfg = BCConfig(phase="alignment", steps=7)
    assert BCConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="unknown"):
        BCConfig.from_dict({"phase": "alignment", "stepz": 3})
