"""The `Robot` protocol every embodiment implements, and the `Observation` it captures.

Frames: `world` is the robot base (z up). `cam` is the OpenCV camera frame
(x right, y down, z forward). `ee` is the end-effector (tool) frame.
Gripper state is a float in [0, 1]: 0 open, 1 closed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Mapping, Protocol, runtime_checkable

import numpy as np

from mt3.errors import InvalidObservation
from mt3.geometry import arrays

GripperCommand = Literal["open", "close"]
GRIPPER_OPEN = 0.0
GRIPPER_CLOSED = 1.0


def invalid_observation(field_name: str, problem: str) -> InvalidObservation:
    """The InvalidObservation for one field: "observation.<field> <problem>"."""
    return InvalidObservation(f"observation.{field_name} {problem}")


@dataclass
class Observation:
    """One RGB-D capture from the calibrated head camera plus proprioception.

    rgb: (H, W, 3) uint8. depth: (H, W) float32 metres, 0 where invalid.
    K: (3, 3) float64 intrinsics. T_world_cam: (4, 4) float64, OpenCV camera frame.
    T_world_ee: (4, 4) float64 current end-effector pose. gripper: 0 open .. 1 closed.
    masks: optional instance masks {label: (H, W) bool}, for example the simulator's
    ground truth keyed by object name; real robots leave it empty and use a segmenter.

    Validated on construction (call `validate()` again after editing arrays in place); a bad field
    raises InvalidObservation naming it and the fix. Depth must be float metres: integer depth, or
    float depth whose valid median exceeds 20 m, is millimetres and is refused (divide by 1,000);
    negative depth is refused. NaN/inf depth pixels (sensor holes) are not an error: they are set to
    0 (= invalid, never back-projected) and counted in `n_invalid_depth`. Float64 depth becomes
    float32. Poses must be rigid (rotation in SO(3) within 1e-5), K needs fx, fy > 0 and last row
    [0, 0, 1], gripper a finite value in [0, 1]. Costs ~0.2 ms at 640x480 (measured), so every
    control step can afford it.
    """

    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    T_world_ee: np.ndarray
    gripper: float = GRIPPER_OPEN
    masks: dict[str, np.ndarray] = field(default_factory=dict)
    timestamp: float = 0.0
    #: NaN/inf depth pixels that validation set to 0 (each validate() adds what it finds; dataclasses.replace
    #: starts again from the depth it is given).
    n_invalid_depth: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every field, normalise dtypes in place; raises InvalidObservation."""
        fail = invalid_observation
        self.rgb = arrays.rgb_image(self.rgb, fail)
        hw = self.rgb.shape[:2]
        self.depth, n_invalid = arrays.depth_image(self.depth, hw, fail)
        self.n_invalid_depth += n_invalid
        self.K = arrays.intrinsics(self.K, fail)
        self.T_world_cam = arrays.rigid_poses(self.T_world_cam, "T_world_cam", fail, single=True)
        self.T_world_ee = arrays.rigid_poses(self.T_world_ee, "T_world_ee", fail, single=True)
        self.gripper = float(arrays.unit_interval(self.gripper, "gripper", fail))
        self.timestamp = float(arrays.real_array(self.timestamp, "timestamp", fail, ()))
        masks = {} if self.masks is None else self.masks
        if not isinstance(masks, Mapping):
            raise fail("masks", f"must be a dict {{label: (H, W) bool}}, got {type(masks).__name__}")
        for label in masks:
            if not isinstance(label, str):
                raise fail("masks", f"labels must be str object names, got {label!r:.80}")
        self.masks = {label: arrays.bool_mask(m, hw, fail, f"masks[{label!r:.80}]") for label, m in masks.items()}


@dataclass
class MotionReport:
    """What `Robot.plan_to` did: planning time, joint waypoints executed, pose reached, and (when the robot
    reports it) the EE pose after each executed waypoint, (n, 4, 4)."""

    planning_time_s: float
    execution_time_s: float
    n_waypoints: int
    T_world_ee_reached: np.ndarray
    T_world_ee_path: np.ndarray | None = None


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
