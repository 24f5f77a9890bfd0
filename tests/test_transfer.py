"""Trajectory transfer: alignment pose, EE-frame deltas and open-loop replay."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import InvalidTransform
from mt3.geometry import se3, so3
from mt3.policies.transfer import (
    ee_frame_deltas,
    replay_targets,
    resample_trajectory,
    transfer_alignment,
    transfer_trajectory,
)


def _demo_trajectory(rng: np.random.Generator, n: int = 40) -> np.ndarray:
    """A smooth random EE trajectory (n, 4, 4) built from small random twists."""
    T = [se3.make(so3.exp(rng.normal(size=3)), rng.uniform(-0.5, 0.5, size=3))]
    for _ in range(n - 1):
        T.append(T[-1] @ se3.exp(rng.normal(scale=[0.01, 0.01, 0.01, 0.05, 0.05, 0.05])))
    return np.stack(T)


def test_identity_delta_reproduces_demo() -> None:
    demo = _demo_trajectory(np.random.default_rng(0))
    align = transfer_alignment(np.eye(4), demo[0])
    np.testing.assert_allclose(align, demo[0], atol=1e-12)
    replay = replay_targets(align, ee_frame_deltas(demo))
    assert replay.shape == demo.shape
    np.testing.assert_allclose(replay, demo, atol=1e-9)


def test_known_delta_maps_trajectory_rigidly() -> None:
    rng = np.random.default_rng(1)
    demo = _demo_trajectory(rng)
    T_delta = se3.make_4dof(0.12, -0.05, 0.02, np.deg2rad(30.0))
    align = transfer_alignment(T_delta, demo[0])
    np.testing.assert_allclose(align, T_delta @ demo[0], atol=1e-12)
    replay = replay_targets(align, ee_frame_deltas(demo))
    np.testing.assert_allclose(replay, transfer_trajectory(T_delta, demo), atol=1e-9)
    # Rigid: distances between trajectory points and the EE-frame motion are preserved.
    d_demo = np.linalg.norm(demo[1:, :3, 3] - demo[:-1, :3, 3], axis=1)
    d_live = np.linalg.norm(replay[1:, :3, 3] - replay[:-1, :3, 3], axis=1)
    np.testing.assert_allclose(d_live, d_demo, atol=1e-9)
    np.testing.assert_allclose(ee_frame_deltas(replay), ee_frame_deltas(demo), atol=1e-9)


def test_replay_starts_from_pose_actually_reached() -> None:
    demo = _demo_trajectory(np.random.default_rng(2))
    reached = demo[0] @ se3.make(so3.rot_z(0.01), [0.003, 0.0, -0.002])  # planner stopped slightly off
    replay = replay_targets(reached, ee_frame_deltas(demo))
    np.testing.assert_allclose(replay[0], reached)
    # The relative motion is the demo's: replay_k = (reached @ inv(demo_0)) @ demo_k for every k.
    offset = replay @ se3.inverse(demo)
    np.testing.assert_allclose(offset, np.broadcast_to(offset[0], offset.shape), atol=1e-9)


def test_deltas_shape_and_single_pose() -> None:
    demo = _demo_trajectory(np.random.default_rng(3), n=5)
    assert ee_frame_deltas(demo).shape == (4, 4, 4)
    assert ee_frame_deltas(demo[:1]).shape == (0, 4, 4)
    assert replay_targets(demo[0], ee_frame_deltas(demo[:1])).shape == (1, 4, 4)


def test_bad_inputs_raise() -> None:
    with pytest.raises(InvalidTransform):
        ee_frame_deltas(np.eye(4))
    bad = _demo_trajectory(np.random.default_rng(4), n=3)
    bad[1, 0, 3] = np.nan
    with pytest.raises(InvalidTransform):
        ee_frame_deltas(bad)
    with pytest.raises(InvalidTransform):
        replay_targets(np.eye(3), np.zeros((0, 4, 4)))


def test_resample_to_robot_rate() -> None:
    demo = _demo_trajectory(np.random.default_rng(5), n=31)  # 1 s at 30 Hz
    gripper = (np.arange(31) >= 15).astype(float)
    t = np.arange(31) / 30.0
    T10, g10 = resample_trajectory(demo, gripper, t, 10.0)
    assert T10.shape == (11, 4, 4)
    np.testing.assert_allclose(T10, demo[::3], atol=1e-9)  # 10 Hz samples coincide with every third
    np.testing.assert_array_equal(g10, gripper[::3])
    T60, g60 = resample_trajectory(demo, gripper, t, 60.0)
    assert T60.shape == (61, 4, 4)
    np.testing.assert_allclose(T60[::2], demo, atol=1e-9)
    mid = se3.interpolate(demo[0], demo[1], 0.5)
    np.testing.assert_allclose(T60[1], mid, atol=1e-9)
    assert g60[29] == 0.0 and g60[30] == 1.0
    same, g_same = resample_trajectory(demo, gripper, t, 30.0)
    np.testing.assert_allclose(same, demo, atol=1e-9)
    with pytest.raises(InvalidTransform):
        resample_trajectory(demo, gripper[:-1], t, 30.0)
