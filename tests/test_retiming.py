"""Re-timing a replay to the robot's limits: a jolt or a sharp corner is slowed along the same path until
the safety monitor passes it; a motion within the limits replays exactly as recorded."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mt3.errors import InvalidTransform, SafetyViolation
from mt3.geometry import se3
from mt3.policies.base import Plan
from mt3.policies.retiming import retime_within_limits
from mt3.policies.retrieval_phases import ReplayInteraction
from mt3.robot.safety import SafetyLimits, SafetyMonitor
from mt3.robot.workspace import Workspace

HZ = 30.0
LIMITS = SafetyLimits(check_reach=False)


class _Arm:
    """Just enough of a Robot for the monitor to vet a whole motion (no IK: reach is not judged here)."""

    control_hz = HZ


def _monitor() -> SafetyMonitor:
    return SafetyMonitor(_Arm(), Workspace((0.0, -1.0, -0.5), (1.5, 1.0, 1.0)), LIMITS)


def _jolty(n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """A slow line along x (0.18 m/s) with a one-step 3 cm jolt forward and back at step 30, a 0.12 rad
    turn per step (3.6 rad/s) from step 40 on, and the gripper closing at step 45."""
    T = np.stack([se3.make_4dof(0.5 + 0.006 * i, 0.0, 0.1, 0.0) for i in range(n)])
    T[30, 0, 3] += 0.03
    for i in range(40, n):
        T[i] = T[i] @ se3.make_4dof(0, 0, 0, 0.12 * (i - 39))
    gripper = np.zeros(n)
    gripper[45:] = 1.0
    return T, gripper


def _distance_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Each point's (M, 3) distance to the polyline through `path` (N, 3)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("mnk,nk->mn", points[:, None] - a, ab) / np.maximum((ab ** 2).sum(1), 1e-18), 0, 1)
    nearest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None] - nearest, axis=2).min(1)


def test_a_motion_within_the_limits_is_returned_as_it_is() -> None:
    T, gripper = _jolty()
    calm, calm_gripper = T[:25], gripper[:25]
    out, out_gripper = retime_within_limits(calm, calm_gripper, HZ, LIMITS)
    assert out is calm and out_gripper is calm_gripper
    _monitor().check_trajectory(calm, calm_gripper)


def test_a_jolt_and_a_fast_turn_are_slowed_along_the_same_path_until_the_monitor_passes_them() -> None:
    T, gripper = _jolty()
    with pytest.raises(SafetyViolation, match="speed|acceleration"):   # the near miss: the demo's own timing
        _monitor().check_trajectory(T, gripper)
    out, out_gripper = retime_within_limits(T, gripper, HZ, LIMITS)
    _monitor().check_trajectory(out, out_gripper)
    assert len(T) < len(out) < 3 * len(T)
    np.testing.assert_allclose(out[0], T[0], atol=1e-12)
    np.testing.assert_allclose(out[-1], T[-1], atol=1e-12)
    assert _distance_to_path(out[:, :3, 3], T[:, :3, 3]).max() < 1e-9
    # the slow stretch before the jolt is replayed sample for sample
    np.testing.assert_allclose(out[:25], T[:25], atol=1e-12)
    # the gripper closes once, at the first step that reaches the demo's closing sample (45)
    closes = np.flatnonzero(np.diff(out_gripper) > 0)
    assert len(closes) == 1 and set(out_gripper) == {0.0, 1.0}
    x_closed, x_open = out[closes[0] + 1, 0, 3], out[closes[0], 0, 3]
    assert x_open < T[45, 0, 3] <= x_closed < T[46, 0, 3]


def test_tighter_limits_slow_the_motion_more() -> None:
    T, gripper = _jolty()
    slow, _ = retime_within_limits(T, gripper, HZ, dataclasses.replace(LIMITS, max_speed=0.1))
    fast, _ = retime_within_limits(T, gripper, HZ, LIMITS)
    assert len(slow) > len(fast)
    speeds = np.linalg.norm(np.diff(slow[:, :3, 3], axis=0), axis=1) * HZ
    assert speeds.max() <= 0.1 + 1e-9


def test_a_motion_no_slowing_can_save_is_left_to_the_monitor() -> None:
    T, gripper = _jolty()
    T[50:, 0, 3] += 5.0   # a 5 m jump in one period: 50 times slower is still 3 m/s
    out, _ = retime_within_limits(T, gripper, HZ, LIMITS)
    assert len(out) < 60 * len(T)
    with pytest.raises(SafetyViolation, match="speed"):
        _monitor().check_trajectory(out)
    still, _ = retime_within_limits(T, gripper, HZ, dataclasses.replace(LIMITS, max_speed=0.0))
    assert still is T


def test_bad_motions_raise() -> None:
    T, gripper = _jolty()
    with pytest.raises(InvalidTransform):
        retime_within_limits(T[:, :3], gripper, HZ, LIMITS)
    with pytest.raises(InvalidTransform):
        retime_within_limits(T, gripper[:-1], HZ, LIMITS)
    with pytest.raises(InvalidTransform):
        retime_within_limits(T, gripper, 0.0, LIMITS)


class _Demos:
    def __init__(self, demo):
        self.demo = demo

    def get(self, demo_id):
        return self.demo


def test_the_replay_keeps_within_its_limits_and_replays_the_demos_timing_without_them() -> None:
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic_rgbd import box_object, make_demo

    T, gripper = _jolty()
    base = make_demo("pick up box", "box", box_object((0.08, 0.06, 0.07)), se3.make_4dof(0.6, 0.0, 0.0, 0.0))
    demo = dataclasses.replace(base, T_world_ee=T, gripper=gripper, timestamps=np.arange(len(T)) / HZ, rate_hz=HZ)
    start = se3.make_4dof(0.55, 0.1, 0.12, 0.3)
    obs = dataclasses.replace(_observation(base), T_world_ee=start)
    for limits, check in ((LIMITS, lambda m, t, g: m.check_trajectory(t, g)), (None, None)):
        replay, plan = ReplayInteraction(None, demos=_Demos(demo), limits=limits), Plan("mt3", "pick up the box")
        plan.demo_id, plan.T_delta = "d", se3.make_4dof(0.02, -0.01, 0.0, 0.4)
        replay.reset(obs, "pick up the box", plan)
        targets = [start] + [a.T_world_ee for a in iter(lambda: replay.act(obs), None)]
        motion = replay.planned_motion(plan)
        assert len(motion.T_world_ee) == len(targets)
        if limits is None:   # exactly the demo's deltas, and the monitor stops them
            assert plan.extras["replay_slowed_steps"] == 0 and len(targets) == len(T)
            with pytest.raises(SafetyViolation):
                _monitor().check_trajectory(np.stack(targets), gripper)
        else:
            assert plan.extras["replay_slowed_steps"] == len(targets) - len(T) > 0
            check(_monitor(), np.stack(targets), motion.gripper)
            check(_monitor(), motion.T_world_ee, motion.gripper)


def _observation(demo):
    from mt3.robot.protocol import Observation

    return Observation(rgb=demo.rgb, depth=demo.depth, K=demo.K, T_world_cam=demo.T_world_cam,
                       T_world_ee=demo.T_world_ee[0])
