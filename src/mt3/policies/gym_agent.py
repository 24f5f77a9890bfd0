"""Run any `Policy` (MT3 or a BC baseline) through a plain Gymnasium loop on `mt3/SimTabletop-v0`.

    env = gymnasium.make("mt3/SimTabletop-v0", action_mode="pose", ...)
    agent = PolicyAgent(policy)
    obs, info = env.reset(options={"task": task_id, "rollout": 0})
    action = agent.reset(obs)                  # the decision; a pipeline error raises (nothing moved)
    while True:
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
        action = agent.act(obs)

The env's observation carries what the policies need (images, K, T_world_cam, the EE state, the
instruction, and the target's ground-truth mask for `GroundTruthSegmenter`); its "pose" actions are the
policy's `Action`s, executed as `mt3.eval.rollout.run_policy` executes them.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mt3.geometry import so3
from mt3.policies.base import Action, Plan, Policy
from mt3.robot.protocol import Observation

MODES = {"servo": 0, "plan": 1}


def observation_of(obs: dict[str, Any]) -> Observation:
    """The env's observation dict as an `Observation` (the mask keyed by the target's label)."""
    return Observation(rgb=obs["rgb"], depth=obs["depth"], K=obs["K"], T_world_cam=obs["T_world_cam"],
                       T_world_ee=obs["T_world_ee"], gripper=float(np.asarray(obs["gripper"]).reshape(-1)[0]),
                       masks={str(obs["target"]): np.asarray(obs["mask"]).astype(bool)})


def env_action(action: Action) -> dict[str, Any]:
    """A policy `Action` as the env's "pose" action (the pose as position and rotation vector)."""
    T = np.asarray(action.T_world_ee, np.float64)
    return {"position": T[:3, 3].copy(), "rotation": so3.log(T[:3, :3]), "gripper": np.array([action.gripper], np.float32),
            "mode": MODES[action.mode], "done": int(action.done)}


class PolicyAgent:
    """A `Policy` behind the env's observation and action dicts. `plan` is the decision of the last reset."""

    def __init__(self, policy: Policy):
        self.policy = policy
        self.plan: Plan | None = None

    def reset(self, obs: dict[str, Any]) -> dict[str, Any]:
        """Decide for the episode's instruction and return the first action (raises the policy's pipeline
        errors: UnknownSkillError, SegmentationFailed, RegistrationFailed, ...)."""
        observation = observation_of(obs)
        self.plan = self.policy.reset(observation, str(obs["instruction"]))
        return env_action(self.policy.act(observation))

    def act(self, obs: dict[str, Any]) -> dict[str, Any]:
        return env_action(self.policy.act(observation_of(obs)))
