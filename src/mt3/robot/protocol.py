"""The `Robot` protocol every embodiment implements, and the `Observation` it captures.

Frames: `world` is the robot base (z up). `cam` is the OpenCV camera frame
(x right, y down, z forward). `ee` is the end-effector (tool) frame.
Gripper state is a float in [0, 1]: 0 open, 1 closed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np

GripperCommand = Literal["open", "close"]
GRIPPER_OPEN = 0.0
GRIPPER_CLOSED = 1.0


@dataclass
class Observation:
    """One RGB-D capture from the calibrated head camera plus proprioception.

    rgb: (H, W, 3) uint8. depth: (H, W) float32 metres, 0 where invalid.
    K: (3, 3) float64 intrinsics. T_world_cam: (4, 4) float64, OpenCV camera frame.
    T_world_ee: (4, 4) float64 current end-effector pose. gripper: 0 open .. 1 closed.
    masks: optional instance masks {label: (H, W) bool}, for example the simulator's
    ground truth keyed by object name; real robots leave it empty and use a segmenter.
    """

    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    T_world_ee: np.ndarray
    gripper: float = GRIPPER_OPEN
    masks: dict[str, np.ndarray] = field(default_factory=dict)
    timestamp: float = 0.0


@dataclass
class MotionReport:
    """What `Robot.plan_to` did: planning time, joint waypoints executed, pose reached."""

    planning_time_s: float
    execution_time_s: float
    n_waypoints: int
    T_world_ee_reached: np.ndarray


@runtime_checkable
class Robot(Protocol):
    """What MT3 and the BC policies need from a robot, simulated or real."""

    control_hz: float

    def ee_pose(self) -> np.ndarray:
        """Current T_world_ee, (4, 4) float64."""

    def servo(self, T_world_ee: np.ndarray) -> None:
        """Track the Cartesian target for one control period (1 / control_hz seconds)."""

    def gripper(self, command: GripperCommand) -> None:
        """Open or close the gripper."""

    def capture(self) -> Observation:
        """One RGB-D observation from the head camera, with the current EE pose."""

    def plan_to(self, T_world_ee: np.ndarray) -> MotionReport:
        """Plan a collision-free motion to the pose and execute it.

        Raises mt3.errors.PlanningFailed (the robot does not move) when the goal is
        unreachable or in collision.
        """
