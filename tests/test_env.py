"""Gymnasium env mt3/SimTabletop-v0: spaces, reset by seed, EE-delta actions, reward on success."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mt3.tasks.env  # noqa: F401  (registers the id)
from mt3.errors import UnknownTask
from mt3.tasks.env import ENV_ID


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID, suite={"seed": 0, "n_instances": 2, "distractors": [5, 6], "skills": ["press button", "open drawer"]}, max_steps=5)
    yield e
    e.close()


def test_reset_gives_observation_in_space_and_task_info(env):
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["task"] in env.unwrapped.suite.ids() and info["description"]
    _, info2 = env.reset(seed=3)
    assert info2["task"] == info["task"]


def test_step_moves_the_end_effector_by_the_action(env):
    obs, _ = env.reset(seed=1, options={"task": "press button/button-00"})
    p0 = obs["T_world_ee"][:3, 3].copy()
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(np.array([0, 0, 1.0, 0, 0, 0, -1.0], np.float32))
    assert obs["T_world_ee"][2, 3] - p0[2] > 0.05       # 5 x 2 cm commanded upwards
    assert reward == 0.0 and not terminated and truncated  # max_steps=5, nothing pressed
    assert env.action_space.shape == (7,)


def test_success_gives_reward_and_terminates(env):
    env.reset(seed=0, options={"task": "open drawer/drawer-00"})
    world = env.unwrapped.episode.world
    world.data.joint("drawer/slide").qpos[0] = world.model.joint("drawer/slide").range[1]
    world.forward()
    _, reward, terminated, _, info = env.step(np.zeros(7, np.float32))
    assert info["success"] and reward == 1.0 and terminated


def test_unknown_task_is_refused():
    with pytest.raises(UnknownTask):
        gym.make(ENV_ID, task="open drawr/drawer-00")
