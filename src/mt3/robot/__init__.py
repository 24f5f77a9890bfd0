"""mt3.robot: the Robot protocol, IK and motion planning."""
from mt3.robot.protocol import GRIPPER_CLOSED, GRIPPER_OPEN, MotionReport, Observation, Robot

__all__ = ["Robot", "Observation", "MotionReport", "GRIPPER_OPEN", "GRIPPER_CLOSED"]
