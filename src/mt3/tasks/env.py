"""Gymnasium env `mt3/SimTabletop-v0` over the same task suite, world and robot.

Observation (dict): rgb (480,640,3) uint8, depth (480,640) float32 m, T_world_ee (4,4) float64,
gripper (1,) float32 0 open .. 1 closed. Action (7,) in [-1, 1]: world-frame EE translation
delta (scaled by `max_translation` m), rotation-vector delta (scaled by `max_rotation` rad)
applied to the current EE target, and gripper (> 0 close, <= 0 open). Reward 1 on success,
terminated on success, truncated after `max_steps` control periods (30 Hz).

`import mt3.tasks.env` registers the id; `gymnasium.make("mt3/SimTabletop-v0", task="open drawer/drawer-00")`.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mt3.errors import ConfigError
from mt3.geometry import se3, so3
from mt3.tasks.episode import Episode, make_episode
from mt3.tasks.suite import SuiteConfig, TaskSuite

ENV_ID = "mt3/SimTabletop-v0"


class SimTabletopEnv(gym.Env):
    """One task per episode, drawn from a `TaskSuite` by the reset seed (or `options["task"]`)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, suite: SuiteConfig | dict | None = None, task: str | None = None, max_steps: int = 300,
                 max_translation: float = 0.02, max_rotation: float = 0.1, render_mode: str | None = "rgb_array",
                 width: int = 640, height: int = 480):
        if isinstance(suite, dict):
            suite = SuiteConfig.from_dict(suite)
        self.suite = TaskSuite(suite)
        if task is not None:
            self.suite[task]  # raises UnknownTask early
        if max_steps < 1 or max_translation <= 0 or max_rotation <= 0:
            raise ConfigError("max_steps, max_translation and max_rotation must be positive")
        self.task_id, self.max_steps = task, int(max_steps)
        self.max_translation, self.max_rotation = float(max_translation), float(max_rotation)
        self.render_mode = render_mode
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
            "depth": spaces.Box(0.0, np.inf, (height, width), np.float32),
            "T_world_ee": spaces.Box(-np.inf, np.inf, (4, 4), np.float64),
            "gripper": spaces.Box(0.0, 1.0, (1,), np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)
        self.episode: Episode | None = None
        self._target: np.ndarray | None = None
        self._steps = 0
        self._last_rgb: np.ndarray | None = None

    def _obs(self) -> dict[str, np.ndarray]:
        ob = self.episode.robot.capture()
        self._last_rgb = ob.rgb
        return {"rgb": ob.rgb, "depth": ob.depth.astype(np.float32), "T_world_ee": ob.T_world_ee,
                "gripper": np.array([ob.gripper], np.float32)}

    def _info(self) -> dict[str, Any]:
        t = self.episode.task
        return {"task": t.id, "description": self.episode.command, "skill": t.skill.name, "split": t.split,
                "success": t.success(self.episode.world)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        task_id = (options or {}).get("task", self.task_id)
        task = self.suite[task_id] if task_id is not None else self.suite[int(self.np_random.integers(len(self.suite)))]
        if self.episode is not None:
            self.episode.world.close()
        self.episode = make_episode(task, np.random.default_rng(int(self.np_random.integers(2**31))), render=True)
        self._target = self.episode.robot.ee_pose()
        self._steps = 0
        return self._obs(), self._info()

    def step(self, action):
        if self.episode is None:
            raise ConfigError("call reset() before step()")
        a = np.clip(np.asarray(action, np.float64).reshape(7), -1.0, 1.0)
        delta = se3.make(so3.exp(a[3:6] * self.max_rotation), a[:3] * self.max_translation)
        # Translate in the world frame, rotate about the EE position.
        T = self._target.copy()
        T[:3, :3] = delta[:3, :3] @ T[:3, :3]
        T[:3, 3] += delta[:3, 3]
        self._target = T
        world = self.episode.world
        world.set_gripper(1.0 if a[6] > 0 else 0.0)
        self.episode.robot.servo(T)
        self._steps += 1
        info = self._info()
        terminated = bool(info["success"])
        truncated = self._steps >= self.max_steps and not terminated
        return self._obs(), float(terminated), terminated, truncated, info

    def render(self):
        return self._last_rgb

    def close(self):
        if self.episode is not None:
            self.episode.world.close()
            self.episode = None


def register() -> None:
    """Register `mt3/SimTabletop-v0` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="mt3.tasks.env:SimTabletopEnv")


register()
