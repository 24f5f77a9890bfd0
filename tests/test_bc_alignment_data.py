"""Synthetic alignment trajectories: starts in the 30 x 80 x 80 cm cuboid, 1 cm waypoints, end at the
demo's first EE pose; near-target samples; the alignment dataset's labels."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError
from mt3.geometry import se3, so3
from mt3.policies.bc import alignment_data
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.dataset import BCDataset, DemoSource
from mt3.policies.bc.processor import vec_to_pose

CFG = BCConfig(phase="alignment", start_lo=(0.40, -0.40, 0.05), start_hi=(0.70, 0.40, 0.85))
LO, HI = np.array(CFG.start_lo), np.array(CFG.start_hi)
R_DOWN = np.diag([1.0, -1.0, -1.0])


def test_default_cuboid_is_30_by_80_by_80_cm():
    np.testing.assert_allclose(HI - LO, [0.3, 0.8, 0.8])


def test_trajectories_stay_in_cuboid_and_end_at_demo_pose():
    rng = np.random.default_rng(0)
    goal = se3.make(so3.rot_z(0.7) @ R_DOWN, [0.5, 0.1, 0.3])  # inside the cuboid
    trajs = alignment_data.alignment_trajectories(goal, 25, rng, CFG.start_lo, CFG.start_hi, 0.01, np.deg2rad(90),
                                                  np.deg2rad(15))
    assert len(trajs) == 25
    for traj in trajs:
        p = traj[:, :3, 3]
        assert np.all(p >= LO - 1e-9) and np.all(p <= HI + 1e-9)
        np.testing.assert_array_equal(traj[-1], goal)
        steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
        assert steps.max() <= 0.01 + 1e-9
        np.testing.assert_allclose(steps, steps.mean(), atol=1e-9)  # uniform spacing
        assert steps.mean() > 0.01 * (1 - 1 / len(steps)) - 1e-9  # as close to 1 cm as the length allows
        # straight line: every waypoint on the segment start -> goal
        d = p[-1] - p[0]
        off = np.cross(p - p[0], d / np.linalg.norm(d))
        assert np.abs(off).max() < 1e-9
        # orientation turns monotonically to the goal's, from within 90 deg of yaw + 15 deg of tilt
        rot = se3.rotation_distance(traj, goal)
        assert rot[0] <= np.deg2rad(105) + 1e-9 and np.all(np.diff(rot) <= 1e-9)
        assert all(so3.is_rotation(R) for R in traj[:, :3, :3])


def test_starts_cover_the_cuboid():
    goal = se3.make(R_DOWN, [0.5, 0.0, 0.1])
    starts = alignment_data.sample_start_poses(goal, 2000, CFG.start_lo, CFG.start_hi, np.pi, np.deg2rad(10),
                                               np.random.default_rng(1))
    # gripper-down starts at every yaw (tilt <= 10 deg from straight down)
    down = starts[:, :3, 2] @ np.array([0.0, 0.0, -1.0])
    assert down.min() >= np.cos(np.deg2rad(10)) - 1e-9
    yaw = np.arctan2(starts[:, 1, 0], starts[:, 0, 0])
    assert np.histogram(yaw, bins=8, range=(-np.pi, np.pi))[0].min() > 150
    p = starts[:, :3, 3]
    assert np.all(p >= LO) and np.all(p <= HI)
    np.testing.assert_allclose(p.min(0), LO, atol=0.02)
    np.testing.assert_allclose(p.max(0), HI, atol=0.02)


def test_goal_below_the_cuboid_is_reached_on_a_straight_line():
    goal = se3.make(R_DOWN, [0.5, 0.0, -0.02])  # near the table, under the cuboid
    traj = alignment_data.alignment_trajectories(goal, 1, np.random.default_rng(2), CFG.start_lo, CFG.start_hi)[0]
    assert np.all(traj[0, :3, 3] >= LO) and np.all(traj[0, :3, 3] <= HI)
    np.testing.assert_array_equal(traj[-1], goal)
    assert traj[:, 2, 3].min() == pytest.approx(-0.02)


def test_linear_trajectory_edge_cases():
    T = se3.make(np.eye(3), [0.1, 0.2, 0.3])
    same = alignment_data.linear_trajectory(T, T)
    assert same.shape == (2, 4, 4) and np.allclose(same, T)
    exact = alignment_data.linear_trajectory(np.eye(4), se3.make(np.eye(3), [0.05, 0, 0]), 0.01)
    assert exact.shape == (6, 4, 4)
    with pytest.raises(ConfigError):
        alignment_data.linear_trajectory(np.eye(4), T, 0.0)


def test_near_target_poses_within_paper_ranges():
    goal = se3.make(R_DOWN, [0.4, 0.0, 0.2])
    poses = alignment_data.near_target_poses(goal, 200, (0.001, 0.01), (np.deg2rad(0.5), np.deg2rad(5)),
                                             np.random.default_rng(3))
    dt, dr = se3.translation_distance(poses, goal), se3.rotation_distance(poses, goal)
    assert dt.min() >= 0.001 - 1e-9 and dt.max() <= 0.01 + 1e-9
    assert dr.min() >= np.deg2rad(0.5) - 1e-9 and dr.max() <= np.deg2rad(5) + 1e-9


def test_alignment_dataset_reuses_first_frame_cloud_and_points_at_the_goal():
    goal = se3.make(R_DOWN, [0.4, 0.0, 0.2])
    T_demo = np.stack([goal, se3.make(R_DOWN, [0.4, 0.0, 0.15])])
    cloud = np.random.default_rng(0).uniform([0.35, -0.05, 0.0], [0.45, 0.05, 0.1], (400, 3)).astype(np.float32)
    cfg = BCConfig(phase="alignment", start_lo=CFG.start_lo, start_hi=CFG.start_hi, trajectories_per_demo=3, chunk=3, history=4, n_points=400)
    ds = BCDataset([DemoSource(T_demo, np.zeros(2), cloud, "open")], cfg, np.ones((1, 384)), ["open"],
                   np.random.default_rng(0))
    b = ds.batch(np.arange(len(ds)), np.random.default_rng(0), augment=False)
    T_cur = ds.poses[ds.cur]
    # the same world cloud at every waypoint, seen from the virtual EE pose
    world = np.einsum("nij,npj->npi", T_cur[:, :3, :3], b["points"].astype(np.float64)) + T_cur[:, None, :3, 3]
    np.testing.assert_allclose(world.mean(1), np.broadcast_to(cloud.mean(0), world.mean(1).shape), atol=1e-5)
    # the end of every chunk lies at the goal (chunks never go past it); terminal only at the goal itself
    ends = np.einsum("nij,njk->nik", T_cur, vec_to_pose(b["actions"][:, -1].astype(np.float64)))
    at_goal = se3.translation_distance(ends, goal) < 1e-5
    last_steps = se3.translation_distance(T_cur, goal) <= 0.03 + 1e-6
    assert np.all(at_goal[last_steps])
    done = b["terminal"][:, 0] == 1
    assert done.sum() == 3 and np.allclose(T_cur[done], goal)
    # near-target samples: one per waypoint, 1 mm - 1 cm from the goal, chunk = [goal, goal, goal]
    near = (~np.isclose(se3.translation_distance(T_cur, goal), 0)) & (se3.translation_distance(T_cur, goal) <= 0.01 + 1e-9) \
        & (b["terminal"][:, 0] == 0) & (b["terminal"][:, 1] == 1)
    assert near.sum() >= len(ds) // 2 - 3
    assert np.all(b["gripper"] == 0)


def test_start_region_is_the_paper_cuboid_cut_to_the_workspace():
    from mt3.robot.workspace import Workspace

    roomy = Workspace((1.2, 0.0, 0.6), (1.8, 1.4, 2.0))        # a world whose table is far from the origin
    lo, hi = alignment_data.start_region(roomy)
    assert np.allclose(np.subtract(hi, lo), alignment_data.START_SIZE_M)
    assert np.allclose((np.add(lo, hi) / 2)[:2], roomy.centre[:2]) and np.isclose(lo[2], 0.6 + alignment_data.START_LIFT_M)
    # a workspace lower than the cuboid: cut to it, so a BC episode's entry motion stays where the robot may go
    low = Workspace((1.2, 0.3, 0.6), (1.8, 1.1, 1.0))
    lo, hi = alignment_data.start_region(low)
    assert low.contains(np.array([lo, hi])).all()
    assert np.allclose(lo, (1.35, 0.3, 0.9)) and np.allclose(hi, (1.65, 1.1, 1.0))
    flat = Workspace((0.0, 0.0, 0.0), (0.2, 0.2, 0.1))        # too low for the lift: the top 5 cm
    lo, hi = alignment_data.start_region(flat)
    assert np.isclose(hi[2], 0.1) and np.isclose(lo[2], 0.1 - alignment_data.MIN_START_HEIGHT_M)
    assert flat.contains(np.array([lo, hi])).all()