"""A scripted "person" teaching a SimRobot: the factory `mt3 demos record --robot scripted_person:make_robot` loads.

`make_robot()` builds an "open drawer" scene with the arm at home. The person waits for the first frame
(the first `capture`), then brings the arm to the alignment pose and demonstrates the scripted motion,
one control period each time the arm's pose is read: the recorder only reads the robot.
"""
from __future__ import annotations

import numpy as np

from mt3.tasks.demonstrator import drive, go_to_start, world_keyframes
from mt3.tasks.episode import make_episode
from mt3.tasks.suite import SuiteConfig, TaskSuite

TASK = "open drawer/drawer-00"


class PersonMovedRobot:
    """The episode's SimRobot, moved by the scripted person (see the module docstring)."""

    def __init__(self, episode):
        self.episode, self.robot = episode, episode.robot
        self.control_hz = self.robot.control_hz
        self._motion = None

    def capture(self):
        obs = self.robot.capture()
        if self._motion is None:   # after the first frame: to the start pose, then the demonstration
            task, world = self.episode.task, self.episode.world
            traj = world_keyframes(task, world.object_pose(task.target), self.episode.T_tcp_held)
            go_to_start(self.episode, traj)
            self._motion = drive(self.episode, traj)
        return obs

    def ee_pose(self) -> np.ndarray:
        if self._motion is not None:
            next(self._motion, None)
        return self.robot.ee_pose()

    def gripper_state(self) -> float:
        return self.robot.gripper_state()

    def servo(self, T):
        self.robot.servo(T)

    def gripper(self, command):
        self.robot.gripper(command)

    def plan_to(self, T):
        return self.robot.plan_to(T)


def make_robot() -> PersonMovedRobot:
    suite = TaskSuite(SuiteConfig(seed=0, indices=(0,), skills=("open drawer",), distractors=(5, 6)))
    task = suite[TASK]
    return PersonMovedRobot(make_episode(task, suite.scene_rng(task, 0), phrasing=0))
