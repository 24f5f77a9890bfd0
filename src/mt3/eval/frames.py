"""The shifted-world benchmark: the simulator's robot and demos re-expressed in another world frame.

`T_new_world` (4, 4) maps the simulator's world frame to the frame the methods see: every pose a
method reads (camera, end effector, demos) is `T_new_world @ pose`, and every pose it commands is
mapped back. It is as if the robot base, its camera and its table stood elsewhere in the user's
world frame; a method with no coordinate of the home scene built in decides the same in both.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mt3.geometry import se3
from mt3.robot.protocol import MotionReport, Observation


def world_shift(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    """T_new_world (4, 4): a translation (m) and a turn about z (degrees)."""
    return se3.make_4dof(x, y, z, np.radians(yaw_deg))


class ShiftedRobot:
    """A Robot whose poses are those of `robot` in the frame `T_new_world @ world`."""

    def __init__(self, robot: Any, T_new_world: np.ndarray):
        self.robot, self.G, self.G_inv = robot, np.asarray(T_new_world, float), se3.inverse(T_new_world)
        self.control_hz = robot.control_hz

    def ee_pose(self) -> np.ndarray:
        return self.G @ self.robot.ee_pose()

    def servo(self, T_world_ee: np.ndarray) -> None:
        self.robot.servo(self.G_inv @ T_world_ee)

    def gripper(self, command: str) -> None:
        self.robot.gripper(command)

    def capture(self) -> Observation:
        return shifted_observation(self.robot.capture(), self.G)

    def plan_to(self, T_world_ee: np.ndarray) -> MotionReport:
        report = self.robot.plan_to(self.G_inv @ T_world_ee)
        path = None if report.T_world_ee_path is None else self.G @ report.T_world_ee_path
        return dataclasses.replace(report, T_world_ee_reached=self.G @ report.T_world_ee_reached, T_world_ee_path=path)

    def joint_positions(self) -> np.ndarray:
        return self.robot.joint_positions()

    def reachability(self) -> Any:
        """The robot's reachability check, for poses in the new frame."""
        return self.robot.reachability().in_frame(self.G_inv)


def shifted_observation(obs: Observation, T_new_world: np.ndarray) -> Observation:
    """The observation's camera and end-effector poses in the new frame (images unchanged)."""
    return dataclasses.replace(obs, T_world_cam=T_new_world @ obs.T_world_cam, T_world_ee=T_new_world @ obs.T_world_ee)


def shifted_track(track: Any, T_new_world: np.ndarray) -> Any:
    """An `ObjectTrack`'s world-frame clouds in the new frame."""
    return type(track)(track.steps, [se3.apply(T_new_world, c) for c in track.clouds])


def shifted_demo(demo: Any, T_new_world: np.ndarray) -> Any:
    """The demo's world-frame poses (camera, end effector, the recorded object truth) in the new frame."""
    meta = dict(demo.metadata)
    if "T_world_obj" in meta:
        meta["T_world_obj"] = (T_new_world @ np.asarray(meta["T_world_obj"])).tolist()
    return dataclasses.replace(demo, T_world_cam=T_new_world @ demo.T_world_cam,
                               T_world_ee=T_new_world @ demo.T_world_ee, metadata=meta)
