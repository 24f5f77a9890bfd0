"""The shifted-world benchmark's frame change: a robot and its demos seen from another world frame."""
from __future__ import annotations

import numpy as np

from mt3.eval.frames import ShiftedRobot, shifted_demo, world_shift
from mt3.geometry import se3
from mt3.robot.protocol import MotionReport, Observation


class PoseRobot:
    """The simplest Robot: its EE goes where it is told (what ShiftedRobot wraps)."""

    control_hz = 30.0

    def __init__(self):
        self.T, self.grip = np.eye(4), "open"

    def ee_pose(self):
        return self.T.copy()

    def servo(self, T):
        self.T = np.array(T)

    def gripper(self, command):
        self.grip = command

    def capture(self):
        return Observation(rgb=np.zeros((4, 4, 3), np.uint8), depth=np.ones((4, 4), np.float32), K=np.eye(3),
                           T_world_cam=se3.make_4dof(0.1, 0.0, 0.8, 0.0), T_world_ee=self.T.copy())

    def plan_to(self, T):
        self.T = np.array(T)
        return MotionReport(0.0, 0.0, 2, self.T.copy())


def test_the_shifted_robot_reports_and_takes_poses_in_the_new_frame():
    G = world_shift(1.3, -0.8, 0.45, 90.0)
    inner = PoseRobot()
    robot = ShiftedRobot(inner, G)
    target = se3.make_4dof(1.0, 0.2, 0.6, 0.3)              # in the new frame
    robot.servo(target)
    assert np.allclose(robot.ee_pose(), target) and np.allclose(inner.T, se3.inverse(G) @ target)
    assert np.allclose(robot.plan_to(target).T_world_ee_reached, target)
    obs = robot.capture()
    assert np.allclose(obs.T_world_cam, G @ inner.capture().T_world_cam) and np.allclose(obs.T_world_ee, target)
    robot.gripper("close")
    assert inner.grip == "close" and robot.control_hz == inner.control_hz


def test_a_shifted_demo_moves_every_world_pose_and_keeps_the_images():
    from mt3.data.synthetic import synthetic_demo

    demo = synthetic_demo(0, skill="pick up mug")
    demo.metadata["T_world_obj"] = np.eye(4).tolist()
    G = world_shift(-0.5, 2.0, -0.3, -45.0)
    moved = shifted_demo(demo, G)
    assert np.allclose(moved.T_world_ee, G @ demo.T_world_ee) and np.allclose(moved.T_world_cam, G @ demo.T_world_cam)
    assert np.allclose(moved.metadata["T_world_obj"], G) and np.array_equal(moved.depth, demo.depth)
    assert np.allclose(moved.points_world(None), se3.apply(G, demo.points_world(None).astype(np.float64)), atol=1e-5)
