"""Gymnasium env `mt3/SimTabletop-v0` over the same task suite, world and robot as the bench.

Observation (dict): rgb (H, W, 3) uint8, depth (H, W) float32 m, K (3, 3), T_world_cam (4, 4) (OpenCV
camera in the world), T_world_ee (4, 4) float64, gripper (1,) float32 0 open .. 1 closed, mask (H, W)
uint8 (the target's ground-truth mask: privileged, for `GroundTruthSegmenter`), target (its label, the
category noun the mask belongs to) and instruction (the episode's command).

Two action modes:
- "delta" (7,) in [-1, 1]: world-frame EE translation delta (scaled by `max_translation` m), rotation
  vector delta (scaled by `max_rotation` rad) applied to the current EE target, and gripper (> 0 close,
  <= 0 open); reward 1 and terminated on success, checked every step.
- "pose": {"position": (3,) m, "rotation": (3,) rotation vector (rad) of the EE target in the world,
  "gripper": (1,) in [0, 1], "mode": 0 servo | 1 plan, "done": 0 | 1} (every element of the space is a
  valid pose; an unreachable one fails like on the bench), a `mt3.policies.base.Action` as `mt3.eval.rollout.run_policy` executes it (plan: collision-free motion
  planning). done ends the episode after the action: the robot holds still 1 s and the task's check is
  read, as in the bench; a pipeline error (no plan, a safety stop) ends it unsuccessfully, with
  `info["error_stage"]`. `mt3.policies.gym_agent.PolicyAgent` turns any Policy's actions into these
  (the safety monitor then checks each command; `run_policy` also vets an open-loop plan whole first).

Truncated after `max_steps` control periods (30 Hz). `reset(options={"task": id, "rollout": k})` builds the
bench's evaluation scene k of that task (`mt3.eval.evaluation.evaluation_episode`); with `workspace`
every command goes through the bench's safety monitor. `import mt3.tasks.env` registers the id;
`gymnasium.make("mt3/SimTabletop-v0", task="open drawer/drawer-00")`.
"""
from __future__ import annotations

import string
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mt3.errors import ConfigError, MT3Error
from mt3.geometry import se3, so3
from mt3.retrieval.language import MAX_COMMAND_CHARS
from mt3.robot.protocol import GRIPPER_CLOSED, GRIPPER_OPEN
from mt3.sim.camera import CameraConfig
from mt3.tasks.episode import Episode, make_episode
from mt3.tasks.suite import SuiteConfig, TaskSuite

ENV_ID = "mt3/SimTabletop-v0"
ACTION_MODES = ("delta", "pose")
SERVO, PLAN = 0, 1
REACH_BOX = 2.0   # m: the "pose" action's position bounds (world frame), well beyond the arm's reach
_TEXT = spaces.Text(max_length=MAX_COMMAND_CHARS, min_length=0, charset=string.printable)


class SimTabletopEnv(gym.Env):
    """One task per episode, drawn from a `TaskSuite` by the reset seed (or `options["task"]`)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, suite: SuiteConfig | dict | None = None, task: str | None = None, max_steps: int = 300,
                 max_translation: float = 0.02, max_rotation: float = 0.1, render_mode: str | None = "rgb_array",
                 action_mode: str = "delta", depth_noise: bool = False,
                 planning_scene: str = "truth", workspace: Any = None):
        if isinstance(suite, dict):
            suite = SuiteConfig.from_dict(suite)
        self.suite = TaskSuite(suite)
        if task is not None:
            self.suite[task]  # raises UnknownTask early
        if max_steps < 1 or max_translation <= 0 or max_rotation <= 0:
            raise ConfigError("max_steps, max_translation and max_rotation must be positive")
        if action_mode not in ACTION_MODES:
            raise ConfigError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
        self.task_id, self.max_steps = task, int(max_steps)
        self.max_translation, self.max_rotation = float(max_translation), float(max_rotation)
        self.render_mode, self.action_mode = render_mode, action_mode
        self.depth_noise, self.planning_scene, self.workspace = bool(depth_noise), planning_scene, workspace
        camera = CameraConfig()   # the head camera every episode's world renders with
        height, width = camera.height, camera.width
        pose = spaces.Box(-np.inf, np.inf, (4, 4), np.float64)
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
            "depth": spaces.Box(0.0, np.inf, (height, width), np.float32),
            "K": spaces.Box(-np.inf, np.inf, (3, 3), np.float64), "T_world_cam": pose, "T_world_ee": pose,
            "gripper": spaces.Box(0.0, 1.0, (1,), np.float32),
            "mask": spaces.Box(0, 1, (height, width), np.uint8), "target": _TEXT, "instruction": _TEXT,
        })
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32) if action_mode == "delta" else spaces.Dict({
            "position": spaces.Box(-REACH_BOX, REACH_BOX, (3,), np.float64),
            "rotation": spaces.Box(-np.pi, np.pi, (3,), np.float64),
            "gripper": spaces.Box(0.0, 1.0, (1,), np.float32), "mode": spaces.Discrete(2), "done": spaces.Discrete(2)})
        self.episode: Episode | None = None
        self.robot: Any = None
        self._target: np.ndarray | None = None
        self._steps = 0
        self._gripper = GRIPPER_OPEN
        self._last_rgb: np.ndarray | None = None

    def _obs(self) -> dict[str, Any]:
        ob = self.robot.capture()
        self._last_rgb = ob.rgb
        label = self.episode.task.target
        return {"rgb": ob.rgb, "depth": ob.depth.astype(np.float32), "K": ob.K, "T_world_cam": ob.T_world_cam,
                "T_world_ee": ob.T_world_ee, "gripper": np.array([ob.gripper], np.float32),
                "mask": ob.masks[label].astype(np.uint8), "target": label, "instruction": self.episode.command}

    def _info(self, success: bool | None = None, **extra: Any) -> dict[str, Any]:
        t = self.episode.task
        return {"task": t.id, "description": self.episode.command, "skill": t.skill.name, "split": t.split,
                "success": t.success(self.episode.world) if success is None else success, **extra}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        task_id = options.get("task", self.task_id)
        task = self.suite[task_id] if task_id is not None else self.suite[int(self.np_random.integers(len(self.suite)))]
        if self.episode is not None:
            self.episode.world.close()
        if "rollout" in options:   # the bench's evaluation scene of this task
            from mt3.eval.evaluation import evaluation_episode

            self.episode = evaluation_episode(self.suite, task, int(options["rollout"]), self.depth_noise,
                                              self.planning_scene)[0]
        else:
            self.episode = make_episode(task, np.random.default_rng(int(self.np_random.integers(2**31))),
                                        depth_noise=self.depth_noise, planning_scene=self.planning_scene)
        self.robot = self.episode.robot
        if self.workspace is not None:
            from mt3.eval.evaluation import guarded

            self.robot = guarded(self.robot, self.workspace, float(self.episode.world.table_height))
        self._target = self.robot.ee_pose()
        self._steps = 0
        self._gripper = GRIPPER_OPEN
        return self._obs(), self._info()

    def step(self, action):
        if self.episode is None:
            raise ConfigError("call reset() before step()")
        self._steps += 1
        if self.action_mode == "pose":
            return self._step_pose(action)
        a = np.clip(np.asarray(action, np.float64).reshape(7), -1.0, 1.0)
        delta = se3.make(so3.exp(a[3:6] * self.max_rotation), a[:3] * self.max_translation)
        # Translate in the world frame, rotate about the EE position.
        T = self._target.copy()
        T[:3, :3] = delta[:3, :3] @ T[:3, :3]
        T[:3, 3] += delta[:3, 3]
        self._target = T
        self.episode.world.set_gripper(1.0 if a[6] > 0 else 0.0)
        self.robot.servo(T)
        info = self._info()
        terminated = bool(info["success"])
        truncated = self._steps >= self.max_steps and not terminated
        return self._obs(), float(terminated), terminated, truncated, info

    def _step_pose(self, action: dict):
        """Execute one Action like `run_policy`: motion, then a gripper change; done settles and judges."""
        from mt3.eval.rollout import _stage_of

        T = se3.make(so3.exp(np.asarray(action["rotation"], np.float64).reshape(3)),
                     np.asarray(action["position"], np.float64).reshape(3))
        mode = int(np.asarray(action["mode"]).reshape(()))
        try:
            if mode == PLAN:
                self.robot.plan_to(T)
            else:
                self.robot.servo(T)
            wanted = GRIPPER_CLOSED if float(np.asarray(action["gripper"]).reshape(-1)[0]) >= 0.5 else GRIPPER_OPEN
            if wanted != self._gripper:
                self.robot.gripper("close" if wanted == GRIPPER_CLOSED else "open")
                self._gripper = wanted
        except MT3Error as exc:
            stage = _stage_of(exc)
            if stage is None:
                raise
            return (self._obs(), 0.0, True, False,
                    self._info(False, error_stage=stage, error=f"{type(exc).__name__}: {exc}"))
        if int(np.asarray(action["done"]).reshape(())):
            success = self.episode.settle_and_check()
            return self._obs(), float(success), True, False, self._info(success)
        return self._obs(), 0.0, False, self._steps >= self.max_steps, self._info(False)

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
