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


def test_the_env_passes_gymnasiums_checker_in_both_action_modes():
    from gymnasium.utils.env_checker import check_env

    suite = {"seed": 0, "indices": [0], "distractors": [5, 5], "skills": ["press button"]}
    for mode in ("delta", "pose"):
        env = gym.make(ENV_ID, suite=suite, max_steps=3, action_mode=mode).unwrapped
        try:
            check_env(env, skip_render_check=True)
            obs, _ = env.reset(seed=0)
            assert obs["instruction"] and obs["target"] == "button" and obs["mask"].sum() > 20
            assert obs["K"].shape == (3, 3) and obs["T_world_cam"].shape == (4, 4)
        finally:
            env.close()


GYM_SUITE = {"seed": 0, "indices": [0], "distractors": [5, 8], "skills": ["open drawer"]}


@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    """The bench's pose-action env over one task, a store with its scripted demo, and the components."""
    from mt3.api import default_components, derived_workspace, embed_store
    from mt3.data.store import DemoStore
    from mt3.tasks.demonstrator import record_demo

    env = gym.make(ENV_ID, suite=GYM_SUITE, action_mode="pose", max_steps=900, depth_noise=True,
                   planning_scene="observed").unwrapped
    task = env.suite[0]
    store = DemoStore(tmp_path_factory.mktemp("gym") / "store")
    store.add(record_demo(task, env.suite.scene_rng(task, 0), depth_noise=True))
    parts = default_components(workspace=derived_workspace(store))
    embed_store(store, parts["encoder"])
    yield env, task, store, parts
    env.close()


class Logged:
    """A policy that logs its actions (to compare two loops action by action)."""

    def __init__(self, policy):
        self.policy, self.actions = policy, []
        self.name, self.closed_loop = policy.name, policy.closed_loop

    def reset(self, observation, command):
        return self.policy.reset(observation, command)

    def act(self, observation):
        action = self.policy.act(observation)
        self.actions.append((action.T_world_ee.copy(), action.gripper, action.mode, action.done))
        return action


def gym_loop(env, agent, task_id: str, rollout: int = 0):
    """One episode through reset/step; returns (reward, info, steps)."""
    obs, _ = env.reset(options={"task": task_id, "rollout": rollout})
    action, steps = agent.reset(obs), 0
    while True:
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        if terminated or truncated:
            return reward, info, steps
        action = agent.act(obs)


def _same_actions(a, b) -> bool:
    """The same actions, poses within 1 mm (the pose action's rotation vector round trip, then the
    physics, move the arm by ~1e-5 m over an episode)."""
    return len(a) == len(b) and all(np.allclose(x[0], y[0], atol=1e-3) and x[1:] == y[1:] for x, y in zip(a, b))


def test_mt3_through_the_gym_loop_decides_and_succeeds_as_on_the_bench(taught):
    """The same demos, task and evaluation scene: the gym loop retrieves the same demo with the same
    T_delta, sends the same actions and ends in the bench's success."""
    from mt3.eval.evaluation import EpisodeSetup, evaluate_episode
    from mt3.policies.gym_agent import PolicyAgent
    from mt3.policies.registry import make_policy

    env, task, store, parts = taught
    bench = Logged(make_policy("mt3", store, **parts))
    record = evaluate_episode(bench, "mt3", env.suite, task, 0, store, EpisodeSetup())
    agent = PolicyAgent(Logged(make_policy("mt3", store, **parts)))
    reward, info, steps = gym_loop(env, agent, task.id)
    assert agent.plan.demo_id == record["plan"]["demo_id"] and record["command"] == env.episode.command
    assert np.allclose(agent.plan.T_delta, record["plan"]["T_delta"], atol=1e-6)
    assert bool(reward) == record["success"] == info["success"] and record["success"]
    assert steps == record["n_steps"] and _same_actions(agent.policy.actions, bench.actions)


def test_a_closed_loop_bc_policy_runs_through_the_gym_loop_as_on_the_bench(taught, tmp_path):
    """BC-BC (a tiny model on the one demo) sees a fresh frame every step in both loops: same actions."""
    from mt3.eval.evaluation import EpisodeSetup, evaluate_episode
    from mt3.policies.bc.config import BCConfig
    from mt3.policies.bc.train import train_methods
    from mt3.policies.gym_agent import PolicyAgent
    from mt3.policies.registry import make_policy

    env, task, store, parts = taught
    tiny = BCConfig(n_points=64, d_model=32, n_heads=2, enc_layers=1, dec_layers=1, vae_enc_layers=1,
                    dim_feedforward=64, latent_dim=8, dropout=0.0, batch_size=8, steps=4, log_every=2,
                    checkpoint_every=4, trajectories_per_demo=2)
    checkpoint = train_methods(["bc-bc"], store, tmp_path / "bc", tiny, progress=False)["bc-bc"]
    bench = Logged(make_policy("bc-bc", store, checkpoint=checkpoint, **parts))
    record = evaluate_episode(bench, "bc-bc", env.suite, task, 0, store, EpisodeSetup(max_steps=25))
    env.max_steps = 25
    try:
        agent = PolicyAgent(Logged(make_policy("bc-bc", store, checkpoint=checkpoint, **parts)))
        reward, info, steps = gym_loop(env, agent, task.id)
    finally:
        env.max_steps = 900
    assert len(bench.actions) >= 2
    assert bool(reward) == record["success"] and _same_actions(agent.policy.actions, bench.actions)
